"""Tuning studies on Optuna: any config fields of any result, one record per trial, resumable.

A study takes a result of :data:`experiments.results.RESULTS`, a base configuration, a *search
space* (config fields with a range or a list of choices) and an *objective* computed from a
trial's records. Each trial is one point of the space run exactly as a sweep runs a point
(:func:`experiments.sweep.run_point`, through :func:`experiments.parallel.run_tasks` on any
backend), and its records are saved as one record of a :class:`experiments.store.ResultStore`
(``records/trial-NNNN.csv``) before Optuna is told its value. The Optuna study itself lives in
a journal file in the result directory (``study.journal``, Optuna's ``JournalFileBackend``: an
append-only log several processes can share). So a killed study resumes where it stopped:
finished trials are kept as they are, a trial whose record was saved but not yet told is told
from its record, and a trial that was running is marked failed and run again with the same
parameters.

Space (``--space``, :func:`parse_space`)::

    FIELD=LOW:HIGH          a float or int field in [LOW, HIGH]
    FIELD=LOW:HIGH:log      the same, sampled on a log scale
    FIELD=A,B,C             choices, parsed by the field's type (true/false, a+b for a tuple)
    F1,F2=LOW:HIGH          one parameter setting several fields (a tuple field: every item)

A tuple-of-numbers field alone with a range (``best_gammas=0.3:0.999``) gets one parameter per
item (``best_gammas[0]``, ...), as long as its base value.

Objective (``--objective``, :class:`Objective`), on each run's mean ``value`` over a window
(``overall``, ``final`` = the last 10 %, ``first-N``, ``last-N``), averaged over runs:

    WINDOW:A                the score of variant A (its id, like dynamic-pb-vf, or label)
    gap:WINDOW:A,B          A's score minus B's
    margin:WINDOW:A         A's score minus the best other variant's, in the worst of the
                            comparison groups (Table 1's two columns for table-1; otherwise
                            the conditions such as γ), so > 0 (maximising) means A is best
                            everywhere

``A@gamma=0.8`` picks A's rows at one condition where A runs under several. The direction
(``maximize``/``minimize``) defaults to the result's: more steps are better on the cart-pole,
fewer on the grid (:func:`experiments.report.default_better`).

Every trial runs on the base configuration's seeds (common random numbers, so trials differ
only by their parameters); the best trial is then **confirmed on fresh seeds** (``seed`` + 1 by
default) with ``confirm_runs`` runs (50), in ``confirm-trial-NNNN/`` (the best trial's number), a
result directory of its own with its report, figures and aggregates.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.aggregates import run_scores, window_spec
from experiments.config import describe_type
from experiments.files import check_no_links, read_bytes
from experiments.grids import (
    SWEPT_SUFFIX,
    format_value,
    grid_value,
    point_config,
    point_label,
    unknown_field,
)
from experiments.labels import method_labels
from experiments.plots import plot_importance, plot_tuning_history
from experiments.report import (
    MEASURES,
    NOT_CONDITIONS,
    default_better,
    plot_results,
    report_results,
)
from experiments.results import MOVED_RUNNERS, RESULTS, load_target, result_spec, run_result
from experiments.store import atomic_write_text
from experiments.studies.table_1 import column_tasks
from experiments.sweep import SweepConfig, collect_records, run_point
from experiments.tables import team_frame, to_markdown

__all__ = [
    "DIRECTIONS",
    "Objective",
    "Param",
    "TuneConfig",
    "objective_value",
    "parse_space",
    "run_trial",
    "trial_name",
    "tune",
]

#: Directions of a study.
DIRECTIONS = ("maximize", "minimize")
_JOURNAL = "study.journal"
#: Largest tuning journal read (bytes; a trial takes about a kilobyte).
MAX_JOURNAL = 2**30


# ----------------------------------------------------------------------------- space


@dataclass(frozen=True)
class Param:
    """One parameter of a search space: a range or choices, and the config fields it sets."""

    name: str
    """Optuna's name of the parameter: the field, ``field[i]`` for an item, ``f1,f2`` for a tie."""
    fields: tuple[str, ...]
    """The config fields it sets."""
    kind: str
    """"float", "int" or "categorical"."""
    low: float | None = None
    """Lower end of a range."""
    high: float | None = None
    """Upper end of a range."""
    log: bool = False
    """Sample the range on a log scale."""
    choices: tuple[str, ...] = ()
    """The choices, as written on the command line (parsed by the field's type)."""
    item: int | None = None
    """The item of a tuple field this parameter sets (None: the whole field)."""

    def distribution(self):
        """The parameter's Optuna distribution."""
        import optuna

        if self.kind == "float":
            return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log)
        if self.kind == "int":
            return optuna.distributions.IntDistribution(int(self.low), int(self.high),
                                                        log=self.log)
        return optuna.distributions.CategoricalDistribution(self.choices)


def _item_type(hint):
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        return args[0] if len(args) == 2 and args[1] is Ellipsis else None
    return None


def _range_kind(field: str, hint) -> str | None:
    """"float" or "int" if ``field`` of type ``hint`` takes a range, else None."""
    base = _item_type(hint) if _item_type(hint) is not None else hint
    if base is bool:
        return None
    return {float: "float", int: "int"}.get(base)


def parse_space(cls, specs: Sequence[str], base=None, result: str | None = None) -> tuple:
    """Parse ``--space`` specs into :class:`Param` s (see the module's docstring).

    Args:
        cls: The config dataclass.
        specs: ``"FIELD=LOW:HIGH[:log]"``, ``"FIELD=A,B"`` or ``"F1,F2=LOW:HIGH"`` each.
        base: The base configuration (for the length of a tuple field given a range).
        result: The result's name, for error messages.

    Raises:
        ValueError: An unknown field (naming the closest), a field given twice, a bad range
            (LOW not below HIGH, log with LOW <= 0, a value not of the field's type) or choice.
    """
    hints = typing.get_type_hints(cls)
    if isinstance(specs, str):
        specs = [specs]
    if not specs:
        raise ValueError("space: give at least one --space FIELD=LOW:HIGH[:log] or "
                         "FIELD=A,B,... (like alpha=0.01:0.5:log)")
    params, seen = [], set()
    for spec in specs:
        left, sep, right = str(spec).partition("=")
        fields = [f.strip().replace("-", "_") for f in left.split(",")]
        if not sep or not all(fields) or not right.strip():
            raise ValueError(f"space: expected FIELD=LOW:HIGH[:log] or FIELD=A,B,... (like "
                             f"alpha=0.01:0.5:log); got {spec!r}")
        for f in fields:
            if f not in hints:
                raise ValueError(str(unknown_field(cls, f, result)).replace("grid:", "space:", 1))
            if f in seen:
                raise ValueError(f"space: field {f!r} is given twice; give it once")
            seen.add(f)
        parts = [p.strip() for p in right.split(":")]
        is_range = len(parts) in (2, 3) and (len(parts) == 2 or parts[2] == "log")
        if is_range:
            params += _range_params(hints, fields, parts, base, spec)
        else:
            choices = [c.strip() for c in right.split(",")]
            if not all(choices):
                raise ValueError(f"space: {left.strip()}: an empty choice in {spec!r}")
            if len(set(choices)) != len(choices):
                raise ValueError(f"space: {left.strip()}: a choice is given twice in {spec!r}")
            for f in fields:
                for c in choices:
                    grid_value(f, hints[f], c)  # raises naming the field and what is allowed
            params.append(Param(name=",".join(fields), fields=tuple(fields),
                                kind="categorical", choices=tuple(choices)))
    return tuple(params)


def _range_params(hints, fields, parts, base, spec) -> list[Param]:
    name = ",".join(fields)
    kinds = {f: _range_kind(f, hints[f]) for f in fields}
    bad = [f for f, k in kinds.items() if k is None]
    if bad:
        raise ValueError(f"space: {bad[0]} takes no range (it is "
                         f"{describe_type(hints[bad[0]], '+')}); give its choices instead, like "
                         f"{bad[0]}=A,B")
    kind = "int" if all(k == "int" for k in kinds.values()) else "float"
    if kind == "float" and "int" in kinds.values():
        raise ValueError(f"space: {name}: a range cannot set integer and float fields at once")
    item_type = int if kind == "int" else float
    try:
        low, high = (grid_value(fields[0], item_type, p) for p in parts[:2])
    except ValueError:
        what = "integers" if kind == "int" else "numbers"
        raise ValueError(f"space: {name}: bad range {':'.join(parts[:2])!r} in {spec!r}; "
                         f"allowed: LOW:HIGH[:log], two {what}") from None
    log = len(parts) == 3
    if not low < high:
        raise ValueError(f"space: {name}: LOW must be below HIGH; got {parts[0]}:{parts[1]}")
    if log and low <= 0:
        raise ValueError(f"space: {name}: a log range needs LOW > 0; got {parts[0]}")
    only = fields[0]
    if len(fields) == 1 and _item_type(hints[only]) is not None:
        length = len(getattr(base, only)) if base is not None else 1
        return [Param(name=f"{only}[{i}]", fields=(only,), kind=kind, low=low, high=high,
                      log=log, item=i) for i in range(length)]
    return [Param(name=name, fields=tuple(fields), kind=kind, low=low, high=high, log=log)]


def _point(config_cls, base, space: Sequence[Param], params: dict) -> tuple:
    """The ``((field, value), ...)`` point of a trial's parameters, fields in space order."""
    hints = typing.get_type_hints(config_cls)
    values: dict[str, Any] = {}
    for p in space:
        raw = params[p.name]
        for f in p.fields:
            hint = hints[f]
            if p.kind == "categorical":
                values[f] = grid_value(f, hint, raw)
            elif p.item is not None:
                items = list(values.get(f, getattr(base, f)))
                items[p.item] = grid_value(f, _item_type(hint), raw)
                values[f] = tuple(items)
            elif _item_type(hint) is not None:
                values[f] = tuple(grid_value(f, _item_type(hint), raw)
                                  for _ in getattr(base, f))
            else:
                values[f] = grid_value(f, hint, raw)
    return tuple(values.items())


# ----------------------------------------------------------------------------- objective


@dataclass(frozen=True)
class Objective:
    """What a trial scores: one variant, the gap between two, or one's margin over the rest."""

    kind: str
    """"score", "gap" or "margin"."""
    window: str
    """Episode window of each run's score: overall, final, first-N, last-N."""
    variants: tuple[str, ...]
    """The variant(s), each optionally with ``@field=value`` selectors."""

    @classmethod
    def parse(cls, spec: str) -> Objective:
        """``WINDOW:A``, ``gap:WINDOW:A,B`` or ``margin:WINDOW:A`` (see the module docstring)."""
        text = str(spec).strip()
        head, _, rest = text.partition(":")
        kind = head if head in ("gap", "margin") else "score"
        if kind != "score":
            window, _, names = rest.partition(":")
        else:
            window, names = head, rest
        variants = tuple(v.strip() for v in names.split(",")) if names.strip() else ()
        want = {"score": 1, "gap": 2, "margin": 1}[kind]
        if len(variants) != want or not all(variants):
            raise ValueError(
                f"objective: expected WINDOW:VARIANT, gap:WINDOW:A,B or margin:WINDOW:A (like "
                f"overall:dynamic-pb-vf); got {spec!r}")
        try:
            window_spec(window)
        except ValueError as exc:
            raise ValueError(f"objective: {exc}") from None
        return cls(kind=kind, window=window, variants=variants)

    def __str__(self) -> str:
        names = ",".join(self.variants)
        return f"{self.window}:{names}" if self.kind == "score" else \
            f"{self.kind}:{self.window}:{names}"

    def describe(self, value: str = "steps") -> str:
        """The objective in words."""
        what = f"mean {value} per episode ({self.window})"
        if self.kind == "gap":
            return f"{what} of {self.variants[0]} minus that of {self.variants[1]}"
        if self.kind == "margin":
            return (f"{what} of {self.variants[0]} minus the best other variant's, in the "
                    "worst comparison group")
        return f"{what} of {self.variants[0]}"


def _labels(result: str, config, frame: pd.DataFrame) -> dict:
    """Variant id -> label: the result's at ``config``, else the methods' own labels."""
    spec = RESULTS.get(result)
    if spec is not None and config is not None:
        return spec.variant_labels(config)
    return method_labels(pd.unique(frame["variant"]).tolist())


def _arms(frame: pd.DataFrame, value: str, point_fields: Sequence[str]):
    """The frame as (variant, run, episode, value) rows and its condition columns."""
    if "agent" in frame.columns:
        frame = team_frame(frame)
    if value not in frame.columns:
        raise ValueError(f"value: {value!r} is not a measure of these records; columns: "
                         f"{list(frame.columns)}")
    skip = {*MEASURES, *NOT_CONDITIONS, value, "trial", "variant", *point_fields,
            *(f + SWEPT_SUFFIX for f in point_fields)}
    conditions = [c for c in frame.columns if c not in skip]
    frame = frame[frame["run"].notna() & frame["episode"].notna()]
    return frame, conditions


def _select(frame, conditions, name: str, labels: dict):
    """The rows of variant ``name`` (id or label, ``@field=value`` selectors); the variant as
    the records name it, and its rows."""
    variant, *selectors = name.split("@")
    known = list(pd.unique(frame["variant"]))
    label = next((v for v in known if v == variant), None)
    label = label or next((v for v in known if str(v).lower() == variant.lower()), None)
    label = label or next((v for v in known if str(labels.get(v, "")).lower()
                           == variant.lower()), None)
    if label is None:
        shown = [labels[v] for v in known if labels.get(v, v) != v]
        raise ValueError(f"objective: no variant {variant!r} in the trial's records; variants: "
                         f"{', '.join(map(repr, known + shown))}")
    rows = frame[frame["variant"] == label]
    for sel in selectors:
        field, _, want = sel.partition("=")
        if field not in rows.columns:
            raise ValueError(f"objective: {name}: no condition {field!r}; conditions: "
                             f"{conditions}")
        col = rows[field]
        try:
            keep = np.isclose(col.astype(float), float(want))
        except (TypeError, ValueError):
            keep = col.astype(str) == want
        rows = rows[keep]
        if rows.empty:
            raise ValueError(f"objective: {name}: no rows at {field}={want}; values: "
                             f"{sorted(map(str, pd.unique(col)))}")
    return label, rows


def _score(rows: pd.DataFrame, value: str, window: str) -> float:
    return float(run_scores(rows, value, window)["score"].mean())


def _one_arm(rows, conditions, name):
    if conditions:
        combos = rows[conditions].drop_duplicates()
        if len(combos) > 1:
            shown = "; ".join(", ".join(f"{c}={format_value(v)}" for c, v in r.items())
                              for _, r in combos.iterrows())
            raise ValueError(
                f"objective: variant {name!r} runs under several conditions ({shown}); pick one "
                f"with {name}@{conditions[0]}=VALUE (or, for table-1, tie best_gammas and "
                "base_gamma in the space)")
    return rows


def _comparison_groups(frame, conditions, result: str, config):
    """(name, rows) of the groups a margin compares within."""
    if result == "table-1":
        out = []
        for column, tasks in column_tasks(config).items():
            keep = np.zeros(len(frame), dtype=bool)
            for v, g in tasks:
                keep |= ((frame["variant"] == v) & np.isclose(frame["gamma"], g)).to_numpy()
            out.append((column, frame[keep]))
        return out
    if not conditions:
        return [("all", frame)]
    return [(str(k), part) for k, part in frame.groupby(conditions, sort=False)]


def objective_value(
    frame: pd.DataFrame, objective: Objective | str, result: str, config=None,
    direction: str = "maximize", value: str = "steps", point_fields: Sequence[str] = (),
) -> float:
    """The objective of one trial's records (or any records of ``result``).

    Args:
        frame: The records (a trial's, or a result directory's :func:`load_results`).
        objective: An :class:`Objective` or its text.
        result: The result whose records these are (for its variant ids and, for table-1,
            its columns).
        config: The configuration that made them (table-1's margins need its γs).
        direction: ``"maximize"`` or ``"minimize"``: which other variant is "best" in a margin,
            and which comparison group is "worst".
        value: The measure.
        point_fields: Columns that hold the trial's fields (not conditions).

    Raises:
        ValueError: An unknown variant, an ambiguous one (several conditions), or a margin with
            nothing to compare.
    """
    if isinstance(objective, str):
        objective = Objective.parse(objective)
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'maximize' or 'minimize'; got {direction!r}")
    frame, conditions = _arms(frame, value, point_fields)
    labels = _labels(result, config, frame)
    if objective.kind in ("score", "gap"):
        scores = []
        for name in objective.variants:
            _, rows = _select(frame, conditions, name, labels)
            scores.append(_score(_one_arm(rows, conditions, name), value, objective.window))
        return scores[0] if objective.kind == "score" else scores[0] - scores[1]
    name = objective.variants[0]
    label, _ = _select(frame, conditions, name, labels)
    best, worst = (max, min) if direction == "maximize" else (min, max)
    margins = []
    for _, rows in _comparison_groups(frame, conditions, result, config):
        if label not in set(rows["variant"]) or rows["variant"].nunique() < 2:
            continue
        mine = _score(rows[rows["variant"] == label], value, objective.window)
        others = [_score(part, value, objective.window)
                  for v, part in rows.groupby("variant", sort=False) if v != label]
        margins.append(mine - best(others))
    if not margins:
        raise ValueError(f"objective: margin of {name!r}: no comparison group holds it and "
                         "another variant")
    return float(worst(margins))


# ----------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class TuneConfig:
    """A tuning study: one result, its base configuration, the space and the objective."""

    result: str
    """The result tuned, a name of :data:`experiments.results.RESULTS`."""
    base: Any
    """The result's configuration that every trial overrides."""
    space: tuple[Param, ...]
    """The parameters searched."""
    objective: str
    """The objective (see :class:`Objective`)."""
    direction: str
    """"maximize" or "minimize"."""
    value: str = "steps"
    """The measure the objective averages."""
    sampler_seed: int = 0
    """Root seed of Optuna's sampler (TPE)."""
    runner: str = ""
    """The runner as "module:function" (default: the result's own)."""

    @property
    def seed(self):
        """The base configuration's root seed (the manifest's ``root_seed``)."""
        return getattr(self.base, "seed", None)

    def fields(self) -> list[str]:
        """The config fields the space sets, in order."""
        return list(dict.fromkeys(f for p in self.space for f in p.fields))


def trial_name(number: int) -> str:
    """The record name of trial ``number``."""
    return f"trial-{number:04d}"


def run_trial(study: TuneConfig, number: int, *point) -> pd.DataFrame:
    """Run trial ``number`` at ``point``: the sweep's point with a leading ``trial`` column."""
    sweep = SweepConfig(result=study.result, base=study.base, grid=(), runner=study.runner)
    frame = run_point(sweep, *point)
    frame.insert(0, "trial", number)
    return frame


def _owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(owner: str | None) -> bool:
    """Whether the driver ``host:pid`` that owns a running trial still runs (here)."""
    if not owner:
        return False
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname():
        return True  # another machine's driver: settled when that machine resumes
    if not pid.isdigit() or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _repair_journal(path: Path) -> str | None:
    """Cut a partial last line (a driver killed while appending) off the journal; what is
    wrong with the rest (a line that is not JSON), or None.

    Raises:
        experiments.files.UnsafeFileError: The journal is a link, not a regular file, or
            larger than :data:`MAX_JOURNAL`.
    """
    check_no_links(path, path.parent)
    if not os.path.lexists(path):
        return None
    data = read_bytes(path, MAX_JOURNAL, what="tuning journal")
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)
        data = data[:data.rfind(b"\n") + 1]
    for k, line in enumerate(data.splitlines(), 1):
        try:
            if line.strip():
                json.loads(line)
        except ValueError as exc:
            return f"its line {k} is not JSON ({exc})"
    return None


def _trial_records(store) -> dict[int, dict]:
    """Trial number -> the check of its verified record, for every ``trial-NNNN.csv``."""
    out = {}
    for record in sorted((store.root / "records").glob("trial-*.csv")):
        number = record.stem.removeprefix("trial-")
        if number.isdigit():
            info = store.verified(trial_name(int(number)))
            if info is not None:
                out[int(number)] = info
    return out


def _disagreement(optuna_study, records: dict, store, study: TuneConfig) -> str | None:
    """Why the journal's trials are not the records' (None if they agree).

    A finished trial of the journal must have its verified record, the one it was told (its
    ``record`` attribute: the record's sha256; journals without it: the same objective
    value), and every verified record must be a finished or still running trial of the
    journal with the record's parameters.
    """
    from optuna.trial import TrialState

    if optuna_study.direction.name.lower() != study.direction:
        return f"it is a study to {optuna_study.direction.name.lower()}, this one to " \
               f"{study.direction}"
    trials = {t.number: t for t in optuna_study.get_trials(deepcopy=False)}
    for number, t in sorted(trials.items()):
        info = records.get(number)
        if t.state == TrialState.COMPLETE:
            if info is None:
                return (f"its trial {number} finished, but {trial_name(number)}.csv is missing "
                        "or does not verify")
            told = t.user_attrs.get("record")
            if told is not None and told != info["sha256"]:
                return f"its trial {number} was told another record than {trial_name(number)}.csv"
            if told is None and t.value != _value_of(store, study, number, t.params):
                return (f"its trial {number} has the value {t.value!r}, its record "
                        f"{trial_name(number)}.csv another")
    for number, info in sorted(records.items()):
        t = trials.get(number)
        if t is None or t.state not in (TrialState.COMPLETE, TrialState.RUNNING):
            state = "no" if t is None else f"a {t.state.name.lower()}"
            return (f"it has {state} trial {number}, whose record {trial_name(number)}.csv "
                    "verifies (a journal deleted, emptied, truncated or copied in?)")
        params = (info.get("meta") or {}).get("params")
        if params is not None and params != t.params:
            return (f"its trial {number} has other parameters than its record "
                    f"{trial_name(number)}.csv")
    return None


def _tied_study(out: Path, store, study: TuneConfig, sampler_offset: int):
    """The Optuna study of ``out``, its journal tied to the records beside it.

    A journal that disagrees with the verified trial records (another study's copied in;
    deleted, emptied or truncated; a line that is not JSON) is set aside
    (``study.journal.disagreed-N``) and rebuilt from the records, with a
    :class:`experiments.store.RecordWarning` naming it; the records are never overwritten.

    Raises:
        ValueError: It disagrees and the records, written before they carried their
            parameters, cannot rebuild it.
    """
    path = out / _JOURNAL
    problem = _repair_journal(path)
    records = _trial_records(store)
    if problem is None:
        try:
            optuna_study = open_study(out, study, sampler_offset)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            problem = f"Optuna cannot read it ({type(exc).__name__}: {exc})"
        else:
            problem = _disagreement(optuna_study, records, store, study)
            if problem is None:
                return optuna_study
    return _rebuilt_study(out, store, study, sampler_offset, records, problem)


def _rebuilt_study(out: Path, store, study: TuneConfig, sampler_offset: int, records: dict,
                   problem: str):
    """A new journal at ``out`` holding the verified trial records (see :func:`_tied_study`)."""
    import warnings

    import optuna
    from optuna.trial import TrialState

    from experiments.store import RecordWarning

    path = out / _JOURNAL
    if any("params" not in (info.get("meta") or {}) for info in records.values()):
        raise ValueError(
            f"{path} disagrees with the trial records beside it: {problem}; the records were "
            "written before they carried their parameters, so the journal cannot be rebuilt "
            "from them: restore the study's own journal, or use another output directory")
    k = 1
    while os.path.lexists(path.with_name(f"{_JOURNAL}.disagreed-{k}")):
        k += 1
    aside = path.with_name(f"{_JOURNAL}.disagreed-{k}")
    if os.path.lexists(path):
        os.replace(path, aside)
    optuna_study = open_study(out, study, sampler_offset)
    distributions = {p.name: p.distribution() for p in study.space}
    for number in range(max(records) + 1 if records else 0):
        info = records.get(number)
        if info is None:  # a trial that failed or never finished keeps its number
            optuna_study.add_trial(optuna.trial.create_trial(
                state=TrialState.FAIL, user_attrs={"rebuilt": True}))
            continue
        params = info["meta"]["params"]
        optuna_study.add_trial(optuna.trial.create_trial(
            params=params, distributions=distributions,
            value=_value_of(store, study, number, params),
            user_attrs={"record": info["sha256"], "rebuilt": True}))
    kept = f"; the old one is kept as {aside.name}" if aside.exists() else ""
    warnings.warn(f"{path} disagreed with the trial records beside it ({problem}): it was "
                  f"rebuilt from the {len(records)} verified trial records{kept}",
                  RecordWarning, stacklevel=3)
    return optuna_study


def open_study(out: Path, study: TuneConfig, sampler_offset: int = 0):
    """The Optuna study of ``out`` (created if new), on its journal file."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    path = out / _JOURNAL
    lock = JournalFileSymlinkLock(str(path), grace_period=10)
    storage = JournalStorage(JournalFileBackend(str(path), lock_obj=lock))
    # A sampler seeded by the trials so far: a resumed study does not repeat its first draws.
    seed = np.random.SeedSequence(study.sampler_seed, spawn_key=(sampler_offset,))
    sampler = optuna.samplers.TPESampler(seed=int(seed.generate_state(1)[0]),
                                         constant_liar=True)
    return optuna.create_study(study_name="advice-tune", storage=storage, sampler=sampler,
                               direction=study.direction, load_if_exists=True)


def _value_of(store, study: TuneConfig, number: int, params: dict) -> float:
    cls = result_spec(study.result).config if study.result in RESULTS else type(study.base)
    config = point_config(study.base, _point(cls, study.base, study.space, params))
    return objective_value(store.load(trial_name(number)), study.objective, study.result,
                           config, study.direction, study.value, study.fields())


def _reconcile(optuna_study, store, study: TuneConfig) -> list[int]:
    """Settle trials a killed driver left running; the numbers re-enqueued."""
    from optuna.trial import TrialState

    requeued = []
    for t in optuna_study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if _alive(t.user_attrs.get("owner")):
            continue  # another driver's, still running
        if store.has(trial_name(t.number)):  # saved, killed before Optuna heard
            optuna_study.tell(t.number, _value_of(store, study, t.number, t.params))
            continue
        optuna_study.tell(t.number, state=TrialState.FAIL)
        optuna_study.enqueue_trial(t.params, user_attrs={"rerun_of": t.number})
        requeued.append(t.number)
    return requeued


def tune(
    result: str,
    space,
    objective: str,
    trials: int,
    base=None,
    out: str | Path | None = None,
    direction: str | None = None,
    value: str = "steps",
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress=None,
    confirm_runs: int = 50,
    confirm_seed: int | None = None,
    sampler_seed: int = 0,
    report: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a tuning study of ``result`` until it has ``trials`` finished trials.

    Args:
        result: A name of :data:`experiments.results.RESULTS`.
        space: ``--space`` specs (see :func:`parse_space`) or :class:`Param` s.
        objective: The objective's text (see :class:`Objective`).
        trials: Finished trials wanted in all (a resumed study runs only the rest; a larger
            number extends it).
        base: The configuration each trial overrides (default: the result's shipped TOML).
        out: The study's directory (default ``results/tune-<result>``).
        direction: ``"maximize"`` or ``"minimize"`` (default: the result's, from
            :func:`experiments.report.default_better`).
        value: The measure.
        workers, backend, address: Where trials run (:func:`experiments.parallel.run_tasks`);
            ``workers`` trials are asked of Optuna at a time and run in parallel.
        progress: Progress output (default: only on a terminal); False for none.
        confirm_runs: Runs of the confirmation of the best trial on fresh seeds (0: none).
        confirm_seed: Root seed of the confirmation (default: the base seed + 1).
        sampler_seed: Root seed of the TPE sampler.
        report: Write ``tune.md``, ``trials.csv`` and the figures at the end.

    Returns:
        The trials (:func:`trials_frame`): number, state, value, parameters.

    Raises:
        ValueError: A bad space, objective, direction or trials (before anything runs).
        experiments.store.ConfigMismatchError: ``out`` holds another study.
    """
    from advice.validation import check_int
    from experiments.parallel import run_tasks
    from experiments.store import ResultStore

    spec = result_spec(result)
    cls, runner = spec.config, spec.target
    if base is None:
        base = spec.default_config()
    if not isinstance(base, cls):
        raise ValueError(f"base: {result} takes a {cls.__name__}; got {type(base).__name__}")
    trials = check_int("trials", trials, low=1)
    confirm_runs = check_int("confirm_runs", confirm_runs, low=0)
    if isinstance(space, str) or (isinstance(space, Sequence) and space
                                  and all(isinstance(s, str) for s in space)):
        space = parse_space(cls, space, base, result)
    space = tuple(space)
    if not space or not all(isinstance(p, Param) for p in space):
        raise ValueError("space: give at least one parameter (FIELD=LOW:HIGH, FIELD=A,B)")
    parsed = Objective.parse(objective)
    if direction is None:
        better = default_better({"experiment": result}, value)
        direction = "maximize" if better == "higher" else "minimize"
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'maximize' or 'minimize'; got {direction!r}")
    sampler_seed = check_int("sampler_seed", sampler_seed, low=0, high=2**64 - 1)
    _check_value(value)
    ends = []
    for p in space:  # the ends of every range and every choice make a valid config
        for end in p.choices if p.kind == "categorical" else (p.low, p.high):
            params = {q.name: (end if q is p else (q.choices[0] if q.kind == "categorical"
                                                    else q.low)) for q in space}
            ends.append(point_config(base, _point(cls, base, space, params)))
    _check_objective_variants(spec, parsed, [base, *ends])
    window = window_spec(parsed.window)
    if isinstance(window, tuple):  # first-N, last-N: no longer than any trial's runs
        n = abs(window[0]) if window[1] is None else window[1]
        for config in [base, *ends]:
            episodes = getattr(config, "episodes", None)
            if isinstance(episodes, int) and n > episodes:
                raise ValueError(f"objective: {parsed.window} takes {n} episodes of each run, "
                                 f"but a trial runs {episodes}; give at most "
                                 f"{parsed.window.split('-')[0]}-{episodes}, or overall or final")
    if confirm_runs:  # the confirmation's config, checked now rather than after every trial
        seed = base.seed + 1 if confirm_seed is None else confirm_seed
        for config in ends[:1] or [base]:
            try:
                point_config(config, (("runs", confirm_runs), ("seed", seed)))
            except ValueError as exc:
                raise ValueError(f"confirm: the confirmation (--confirm-runs {confirm_runs}, "
                                 f"--confirm-seed {seed}) is not a valid configuration: "
                                 f"{exc}") from None
    study = TuneConfig(result=result, base=base, space=space, objective=str(parsed),
                       direction=direction, value=value, sampler_seed=sampler_seed,
                       runner=runner)
    run_tasks(run_trial, study, [], lambda key, frame: None, workers=workers, backend=backend,
              address=address)  # checks backend, address, workers before the directory
    out = Path(out or f"results/tune-{result}")
    store = ResultStore(out, study, experiment="tune", renamed=MOVED_RUNNERS)
    from optuna.trial import TrialState

    optuna_study = _tied_study(out, store, study, sampler_offset=len(
        list((out / "records").glob("trial-*.csv"))))
    _reconcile(optuna_study, store, study)
    distributions = {p.name: p.distribution() for p in space}
    say = _printer(progress)
    owner = _owner()
    rejected = 0
    while True:
        done = optuna_study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        running = optuna_study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        todo = trials - len(done) - len(running)
        if todo <= 0:
            break
        asked = []
        for _ in range(min(todo, workers or 1)):
            trial = optuna_study.ask(distributions)
            trial.set_user_attr("owner", owner)
            asked.append(trial)
        by_number = {t.number: t for t in asked}
        keys = []
        for t in asked:
            point = _point(cls, base, space, t.params)
            try:
                point_config(base, point)
            except ValueError as exc:
                t.set_user_attr("error", str(exc))
                optuna_study.tell(t, state=TrialState.FAIL)
                say(f"trial {t.number}: {exc}; failed")
                rejected += 1
                if rejected > trials:
                    raise ValueError(f"space: {rejected} trials drew a configuration the "
                                     f"result rejects, the last: {exc}") from None
                continue
            keys.append((t.number, *point))

        def finished(key, frame, by_number=by_number):
            number, *point = key
            trial = by_number[number]
            if store.verified(trial_name(number)) is not None:  # never overwritten
                raise RuntimeError(f"{out}: trial {number}'s record exists and verifies, but "
                                   "the journal asked for the trial again; re-run to resume")
            check = store.save(trial_name(number), frame,  # the record first: then Optuna
                               meta={"params": trial.params})
            config = point_config(base, tuple(point))
            v = objective_value(frame, parsed, result, config, direction, value,
                                study.fields())
            trial.set_user_attr("record", check["sha256"])  # ties the journal to the record
            optuna_study.tell(trial, v)
            say(f"trial {number}: {point_label(point)} -> {v:.6g}")

        run_tasks(run_trial, study, keys, finished, workers=workers, progress=False,
                  backend=backend, address=address)
    table = trials_frame(optuna_study)
    if report:
        best = _best(optuna_study)
        confirmed = None
        if best is not None and confirm_runs:
            confirmed = confirm(study, best.params, out / f"confirm-{trial_name(best.number)}",
                                runs=confirm_runs,
                                seed=(base.seed + 1 if confirm_seed is None else confirm_seed),
                                workers=workers, backend=backend, address=address,
                                progress=progress)
        write_tune_report(out, study, optuna_study, confirmed)
    return table


def _check_value(value) -> None:
    """Refuse a ``value`` that no record has: a measure, or a per-advisor column."""
    if not isinstance(value, str) or not (
            value in MEASURES or value.startswith(("shaping/", "followed/"))):
        raise ValueError(f"value: {value!r} is not a measure of the records; allowed: "
                         f"{', '.join(MEASURES)} (or a per-advisor shaping/NAME, followed/NAME)")


def _check_objective_variants(spec, objective: Objective, configs) -> None:
    """Refuse an objective naming a variant that none of ``configs`` runs (where the result
    can tell its variants: :meth:`experiments.results.ResultSpec.variant_labels`)."""
    known: dict[str, str] = {}
    for config in configs:
        known.update(spec.variant_labels(config))
    if not known:
        return
    names = {n.lower() for n in (*known, *known.values())}
    for name in objective.variants:
        variant = name.split("@")[0]
        if variant.lower() not in names:
            raise ValueError(f"objective: no variant {variant!r} in this study's configurations; "
                             f"variants: {', '.join(map(repr, known))}")


def _printer(progress):
    import sys

    quiet = progress is False or (progress is None and not sys.stdout.isatty())
    return (lambda text: None) if quiet else (lambda text: print(text, flush=True))


def _best(optuna_study):
    from optuna.trial import TrialState

    if not optuna_study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    return optuna_study.best_trial


def trials_frame(optuna_study) -> pd.DataFrame:
    """One row per trial: ``number``, ``state``, ``value``, one column per parameter,
    ``seconds`` (its duration) and ``rerun_of`` (the killed trial it repeats, if any)."""
    rows = []
    for t in optuna_study.get_trials(deepcopy=False):
        seconds = (t.datetime_complete - t.datetime_start).total_seconds() \
            if t.datetime_complete and t.datetime_start else math.nan
        rows.append({"number": t.number, "state": t.state.name,
                     "value": math.nan if t.value is None else t.value, **t.params,
                     "seconds": seconds, "rerun_of": t.user_attrs.get("rerun_of")})
    table = pd.DataFrame(rows)
    if "rerun_of" in table:
        table["rerun_of"] = table["rerun_of"].astype("Int64")
    return table


def confirm(study: TuneConfig, params: dict, out: Path, runs: int, seed: int, workers=None,
            backend="local", address=None, progress=None) -> dict:
    """Run ``params`` again on fresh seeds with ``runs`` runs into ``out`` (resumable).

    Returns:
        ``{"config", "value", "out"}``: the configuration run, the objective on its records,
        the directory (which also gets ``advice report`` and ``advice plot``'s files).
    """
    import inspect

    spec = RESULTS.get(study.result)
    cls = spec.config if spec is not None else type(study.base)
    point = _point(cls, study.base, study.space, params)
    config = point_config(point_config(study.base, point), (("runs", runs), ("seed", seed)))
    own = spec is not None and study.runner in ("", spec.target)  # with its own report
    runner = spec.runner if own else load_target(study.runner)
    accepts = inspect.signature(runner).parameters
    where = {}
    if "workers" in accepts and workers is not None:
        where["workers"] = workers
    if "backend" in accepts:
        where.update(backend=backend, address=address)
    run_result(study.result, config, out=out, progress=progress,
               runner=None if own else study.runner, **where)
    frame = collect_records(out)
    value = objective_value(frame, study.objective, study.result, config, study.direction,
                            study.value)
    try:
        report_results(out, value=study.value)
        plot_results(out, value=study.value)
    except ValueError:  # records of another kind only: the runner's own files remain
        pass
    return {"config": config, "value": value, "out": out}


# ----------------------------------------------------------------------------- report


def write_tune_report(out: Path, study: TuneConfig, optuna_study, confirmed: dict | None) -> str:
    """Write ``tune.md``, ``trials.csv``, ``best.json``, ``tune-history.png`` and
    ``tune-importance.png``."""
    table = trials_frame(optuna_study)
    atomic_write_text(out / "trials.csv", table.to_csv(index=False))
    objective = Objective.parse(study.objective)
    complete = table[table.state == "COMPLETE"]
    parts = [f"# Tuning study of {study.result}: {objective.describe(study.value)}", "",
             f"Direction: {study.direction}. Objective `{study.objective}`. "
             f"{len(complete)} trials finished, {int((table.state == 'FAIL').sum())} failed "
             "(a failed trial killed while running is run again with the same parameters).", "",
             "Space: " + "; ".join(_describe_param(p) for p in study.space), "",
             "Base configuration: " + ", ".join(
                 f"{k} = {v}" for k, v in dataclasses.asdict(study.base).items()), ""]
    importances = {}
    if len(complete):
        best = optuna_study.best_trial
        parts += [f"## Best trial: {best.number}, objective {best.value:.6g}", "",
                  "Parameters: " + ", ".join(f"{k} = {_show(v)}" for k, v in best.params.items()),
                  ""]
        ascending = study.direction == "minimize"
        top = complete.sort_values("value", ascending=ascending, kind="stable").head(10)
        shown = top.drop(columns=["state", "rerun_of"]).copy()
        shown["value"] = shown["value"].map(lambda x: f"{x:.6g}")
        shown["seconds"] = shown["seconds"].map(lambda x: f"{x:.1f}")
        for c in shown.columns:
            if pd.api.types.is_float_dtype(shown[c]):
                shown[c] = shown[c].map(lambda x: f"{x:.4g}")
        parts += [f"## The {len(top)} best trials", "", to_markdown(shown, index=False), ""]
        importances = _importances(optuna_study)
        if importances:
            parts += ["## Parameter importances (PED-ANOVA, Optuna)", "",
                      to_markdown(pd.DataFrame({"parameter": list(importances),
                                                "importance": [f"{v:.3f}" for v in
                                                               importances.values()]}),
                                  index=False), ""]
        else:
            parts += ["(Parameter importances need more finished trials.)", ""]
    if confirmed is not None:
        rel = Path(confirmed["out"]).name
        parts += [f"## Confirmation on fresh seeds ({confirmed['config'].runs} runs, seed "
                  f"{confirmed['config'].seed})", "",
                  f"Objective {confirmed['value']:.6g} (in the search: "
                  f"{optuna_study.best_value:.6g}). Its report, tests and aggregates: "
                  f"[{rel}/report.md]({rel}/report.md).", ""]
    figures = [out / "tune-history.png"]
    plot_tuning_history(table, path=figures[0], direction=study.direction,
                        title=f"Tuning {study.result}: {study.objective}")
    parts += ["![optimisation history](tune-history.png)", ""]
    if importances:
        plot_importance(importances, path=out / "tune-importance.png",
                        title=f"Tuning {study.result}: parameter importances")
        parts += ["![parameter importances](tune-importance.png)", ""]
    text = "\n".join(parts)
    atomic_write_text(out / "tune.md", text)
    atomic_write_text(out / "best.json", json.dumps(
        {"number": optuna_study.best_trial.number, "value": optuna_study.best_value,
         "params": optuna_study.best_params,
         "confirmed": None if confirmed is None else confirmed["value"]}, indent=1)
        if len(complete) else "{}")
    return text


def _importances(optuna_study) -> dict:
    import warnings

    import optuna
    from optuna.importance import PedAnovaImportanceEvaluator

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return optuna.importance.get_param_importances(
                optuna_study, evaluator=PedAnovaImportanceEvaluator())
    except (ValueError, RuntimeError, ZeroDivisionError):
        return {}


def _show(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _describe_param(p: Param) -> str:
    where = ",".join(p.fields) if p.item is None else f"item {p.item} of {p.fields[0]}"
    if p.kind == "categorical":
        return f"{p.name} in {{{', '.join(p.choices)}}}"
    scale = " (log)" if p.log else ""
    name = p.name if p.name == where else f"{p.name} ({where})"
    return f"{name} in [{_show(p.low)}, {_show(p.high)}]{scale}"
