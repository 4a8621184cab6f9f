"""What a trial scores (``--objective``): one variant, the gap between two, or one's margin
over the rest in the worst comparison group, on each run's mean over an episode window.

See :mod:`experiments.tune` for the syntax. The comparison groups of a margin are the
result's own where it declares them (:attr:`experiments.results.ResultSpec.comparison_groups`),
otherwise the conditions of the records (such as γ).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from experiments.aggregates import run_scores, window_spec
from experiments.grids import SWEPT_SUFFIX, format_value
from experiments.labels import method_labels
from experiments.report import MEASURES, NOT_CONDITIONS
from experiments.results import RESULTS
from experiments.tables import team_frame

__all__ = ["DIRECTIONS", "Objective", "objective_value"]

#: Directions of a study.
DIRECTIONS = ("maximize", "minimize")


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
    spec = RESULTS.get(result)
    if spec is not None and spec.comparison_groups is not None:  # the result's own groups
        return spec.comparison_groups(config, frame)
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
        result: The result whose records these are (for its variant ids and its comparison
            groups, :attr:`experiments.results.ResultSpec.comparison_groups`).
        config: The configuration that made them (a result's comparison groups may need it).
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
