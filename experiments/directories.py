"""A result directory as the reports read it: its tidy frame and groups, its variants'
labels, its declared tests, which way is better, its aggregates.

:func:`prepare_results` reads any result directory (whichever experiment wrote it, a sweep or
a tuning study included, through its :mod:`experiments.points` kind) into the frame the
tables, tests and figures of :mod:`experiments.report` and :mod:`experiments.figures` are
made from.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from experiments.advisors import advisor_columns
from experiments.aggregates import (
    effect_sizes,
    interval_estimates,
    performance_profiles,
    probability_of_improvement,
    run_scores,
    window_spec,
)
from experiments.config import from_dict
from experiments.grids import SWEPT_SUFFIX
from experiments.labels import method_label, relabel
from experiments.points import point_kind
from experiments.results import STEP_MEASURES, result_spec, spec_of_experiment
from experiments.store import load_results
from experiments.tables import team_frame

__all__ = [
    "MEASURES",
    "NOT_CONDITIONS",
    "TABLE_COLUMNS",
    "aggregate_results",
    "check_score",
    "declared_tests",
    "default_better",
    "directory_title",
    "group_items",
    "group_label",
    "output_directory",
    "tagged",
    "prepare_results",
    "variant_labels",
]

#: Record columns that are measurements of an episode; every other column (but
#: :data:`NOT_CONDITIONS`) is a condition: the variant, a swept field, γ, ...
MEASURES = ("steps", "return", "shaping", "truncated", "team_steps")
#: Record columns that are neither measures nor conditions.
NOT_CONDITIONS = ("record", "point", "run", "episode", "agent", "trial")
#: Columns of the report's own tables (summary, aggregates, profiles, improvement, effects),
#: which a group column must not take.
TABLE_COLUMNS = frozenset({
    "variant", "run", "runs", "runs_x", "runs_y", "score", "n", "tau", "fraction", "low",
    "high", "mean", "IQM", "probability", "x", "y", "a", "b", "d_av", "d_z", "mean_diff",
    "comparison", "at", "of", "t", "p", "p_holm", "significant",
})


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def group_label(groups, key) -> str:
    """``"gamma=0.8, size=4"``: a group's key under its group columns."""
    return ", ".join(f"{c}={_fmt(v)}" for c, v in zip(groups, key, strict=True))


def prepare_results(path: str | Path, value: str = "steps", on_invalid: str = "raise",
                    variants=None):
    """A result directory's tidy frame, ready for the statistics, and its condition columns.

    The variants are labelled as the directory's result labels them (:func:`variant_labels`).
    Multi-agent records (an ``agent`` column) become team rows
    (:func:`experiments.tables.team_frame`). The *groups* are the columns whose values
    make a condition to compare across: a sweep's swept fields (from its manifest), otherwise
    every condition but the variant (γ, advice, ...). Conditions that are neither (e.g. γ
    inside a sweep's point) join the ``variant`` label, ``"Base (gamma=0.8)"``.

    Rows of records of another kind (without ``run`` and ``episode``) are left out; the
    manifest's ``other_rows`` counts them.

    Args:
        path: The result directory.
        value: The measure (``steps``, ``return``, ``shaping``).
        on_invalid: Records that do not verify, are not the directory's or are missing:
            "raise" or "skip" them with a warning (:func:`experiments.store.load_results`).
        variants: Only these variants (their ids, as the records name them); None: all.

    Returns:
        ``(frame, groups, manifest)``: the frame with columns groups, ``variant``, ``run``,
        ``episode`` and the measures; the group columns; the manifest (``experiment``,
        ``config``, ...).

    Raises:
        experiments.store.NotAResultDirectoryError: ``path`` is not a result directory.
        ValueError: ``value`` is not a numeric column of the records.
    """
    frame = load_results(path, on_invalid=on_invalid)
    manifest = dict(frame.attrs)
    if variants is not None:
        frame = _only_variants(frame, variants, path)
    manifest["variant_ids"] = list(dict.fromkeys(frame["variant"])) if "variant" in frame else []
    frame = relabel(frame, variant_labels(manifest, frame))
    frame.attrs = dict(manifest)
    if {"run", "episode"} <= set(frame.columns):
        # Records of another kind (no run and episode, or no value, e.g. a learned Φ's
        # per-episode change) are left out.
        episodes = frame["run"].notna() & frame["episode"].notna()
        if value in frame.columns:
            episodes &= frame[value].notna()
        manifest["other_rows"] = int((~episodes).sum())
        frame = frame[episodes].dropna(axis=1, how="all").astype({"run": int, "episode": int})
    else:
        frame = frame.iloc[:0]
    if frame.empty:
        raise ValueError(f"{path} holds no finished per-run, per-episode records yet; run the "
                         "command that wrote it")
    if "agent" in frame.columns:
        frame = team_frame(frame)
    if value not in frame.columns or not pd.api.types.is_numeric_dtype(frame[value]):
        numeric = [c for c in frame.columns if _is_measure(frame, c)]
        raise ValueError(f"value: {value!r} is not a measure of these records; known: {numeric}")
    conditions = [c for c in frame.columns
                  if not _is_measure(frame, c) and c not in NOT_CONDITIONS and c != value]
    kind = point_kind(manifest.get("experiment"))
    if kind is not None:  # a sweep's points, a tuning study's trials
        groups = kind.groups(frame.columns, manifest.get("config"), path)
    else:
        groups = [c for c in conditions if c != "variant"]
    inner = [c for c in conditions if c not in groups and c != "variant"]
    label = frame["variant"].astype(str) if "variant" in frame.columns else pd.Series(
        "all", index=frame.index)
    for c in inner:
        label = label + f" ({c}=" + frame[c].map(_fmt) + ")"
    measures = [c for c in frame.columns if _is_measure(frame, c) or c == value]
    out = frame[groups].copy()
    out["variant"] = label
    for c in ("run", "episode", *measures):
        out[c] = frame[c]
    # A swept field named as a column of the tables (tau, runs, score, ...) keeps its values
    # under "<field> (swept)", as a record's column of that name does.
    shown = {c: c + SWEPT_SUFFIX for c in groups if c in TABLE_COLUMNS}
    out = out.rename(columns=shown)
    return out, [shown.get(c, c) for c in groups], manifest


def _only_variants(frame: pd.DataFrame, variants, path) -> pd.DataFrame:
    """The rows of ``variants`` (ids); an unknown one is an error listing the directory's."""
    variants = [variants] if isinstance(variants, str) else list(variants)
    known = list(dict.fromkeys(frame["variant"])) if "variant" in frame.columns else []
    unknown = [v for v in variants if v not in known]
    if unknown or not variants:
        raise ValueError(f"variants: {path} has no variant {', '.join(map(repr, unknown))}; "
                         f"its variants: {', '.join(map(str, known))}")
    out = frame[frame["variant"].isin(variants)]
    out.attrs = dict(frame.attrs)
    return out


def declared_tests(manifest: dict) -> list[tuple[str, str]] | None:
    """The tests the directory's study declares (its
    :attr:`experiments.results.ResultSpec.comparisons`) among its variants, as pairs of
    labels; None where it declares none (every pair of variants is then tested)."""
    spec = spec_of_experiment(manifest.get("experiment"))
    if spec is None or spec.comparisons is None:
        return None
    try:
        config = from_dict(spec.config, manifest.get("config") or {})
    except (ValueError, TypeError):
        return None
    labels = variant_labels(manifest)
    pairs = spec.comparisons(config, manifest.get("variant_ids", []))
    return [(labels.get(a, a), labels.get(b, b)) for a, b in pairs]


def variant_labels(manifest: dict, frame: pd.DataFrame | None = None) -> dict[str, str]:
    """How a result directory's variants are labelled: ``{id: label}``.

    From the labels of the directory's result (:attr:`experiments.results.ResultSpec.labels`)
    at the config of its manifest. A sweep's or a tuning study's come from every point's config
    (a tuning study's trials are read off ``frame``); a variant labelled differently at two
    points (static PB at two scales, say) gets its method's own label, the points' columns
    telling them apart. Empty (variants shown by id) where the result or its config is not
    known to this version.
    """
    experiment = manifest.get("experiment")
    config = manifest.get("config") or {}
    kind = point_kind(experiment)
    try:
        if kind is not None:
            spec = result_spec(kind.result(config))
            base = from_dict(spec.config, config["base"])
            configs = kind.configs(spec, base, config, frame)
        else:
            spec = spec_of_experiment(experiment)
            if spec is None:
                return {}
            configs = [from_dict(spec.config, config)]
    except (ValueError, TypeError, KeyError):
        return {}
    seen: dict[str, set[str]] = {}
    for c in configs:
        for variant, label in spec.variant_labels(c).items():
            seen.setdefault(variant, set()).add(label)
    return {v: next(iter(ls)) if len(ls) == 1 else method_label(v) for v, ls in seen.items()}


def directory_title(manifest: dict) -> str:
    """The name reports and figures give a directory: its kind's, its result's, else its
    manifest's ``experiment``."""
    experiment = manifest.get("experiment")
    kind = point_kind(experiment)
    if kind is not None:
        return kind.title(manifest.get("config") or {})
    spec = spec_of_experiment(experiment)
    return spec.title if spec is not None and spec.title else str(experiment or "result")


def _is_measure(frame: pd.DataFrame, column) -> bool:
    """Whether ``column`` is a measurement of an episode rather than a condition.

    The known measures (:data:`MEASURES`), the per-advisor ones (``shaping/<advisor>``, ...,
    :mod:`experiments.advisors`), and any other numeric column whose value changes within a
    record (a condition is one value per record: the variant, a swept field, γ, ...).
    """
    if column in MEASURES or column in advisor_columns([column]):
        return True
    if column in NOT_CONDITIONS or not pd.api.types.is_numeric_dtype(frame[column]):
        return False
    if "record" not in frame.columns:
        return False
    return bool((frame.groupby("record", sort=False)[column].nunique(dropna=False) > 1).any())


def group_items(frame: pd.DataFrame, groups):
    """``(key, rows)`` of each group of ``frame`` by ``groups`` (one, keyed ``()``, if none)."""
    if not groups:
        yield (), frame
        return
    for key, sub in frame.groupby(groups, sort=False, dropna=False):
        yield (key if isinstance(key, tuple) else (key,)), sub




def default_better(manifest: dict, value: str = "steps") -> str:
    """Which scores are better for a result directory: ``"higher"`` or ``"lower"``.

    Returns are better higher; steps are better higher in the results whose episodes are to
    be long (:attr:`experiments.results.ResultSpec.longer_is_better`: the cart-pole, where the
    pole balances longer) and lower elsewhere (the grid worlds: the goal is reached sooner). A
    sweep or a tuning study takes its result's direction.
    """
    name = manifest.get("experiment")
    kind = point_kind(name)
    if kind is not None:
        name = kind.result(manifest.get("config") or {})
    spec = spec_of_experiment(name)
    if spec is None:
        return "higher" if value not in STEP_MEASURES else "lower"
    return spec.better(value)



def check_score(frame: pd.DataFrame, groups, score: str) -> None:
    """Refuse a ``first-N`` or ``last-N`` score longer than the shortest run of ``frame``.

    Raises:
        ValueError: The window is unknown, or takes more episodes than a run has.
    """
    window = window_spec(score)
    if not isinstance(window, tuple):
        return
    n = abs(window[0]) if window[1] is None else window[1]
    keys = [*groups, "variant", "run"]
    shortest = int(frame.groupby(keys, sort=False, dropna=False)["episode"].nunique().min())
    if n > shortest:
        raise ValueError(f"score: {score} takes {n} episodes of each run, but the shortest run "
                         f"here has {shortest}; give at most {score.split('-')[0]}-{shortest}, "
                         "or overall or final")


def output_directory(out: str | Path) -> Path:
    """``out`` as the directory a report or figures go to, made if missing.

    Raises:
        ValueError: ``out``, or a directory on its way, is a file.
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        on_way = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), out)
        raise ValueError(f"out: {out} cannot be a directory: {on_way} is a file; give --out "
                         "a directory (made if missing)") from None
    return out


def tagged(table: pd.DataFrame, groups, key) -> pd.DataFrame:
    """``table`` with the group columns ``groups`` set to ``key`` in front."""
    table = table.copy()
    for i, (c, v) in enumerate(zip(groups, key, strict=True)):
        table.insert(i, c, v)
    return table


def aggregate_results(
    path: str | Path, value: str = "steps", score: str = "overall", better: str | None = None,
    confidence: float = 0.95, reps: int = 2000, seed: int = 0, log_taus: bool = False,
    on_invalid: str = "raise", variants=None,
) -> dict[str, pd.DataFrame]:
    """The aggregates of :mod:`experiments.aggregates` for each group of a result directory.

    Every run is scored by its mean ``value`` over the ``score`` window; then, within each
    group (see :func:`prepare_results`), IQM and mean with stratified bootstrap intervals,
    probability of improvement for every ordered pair of variants, paired effect sizes (where
    the variants share their runs) and performance profiles.

    Args:
        path: The result directory.
        value: The measure.
        score: The episode window of a run's score (:func:`experiments.aggregates.window_spec`:
            ``overall``, ``final``, ``first-N``, ``last-N``).
        better: ``"higher"`` or ``"lower"``; default :func:`default_better`.
        confidence, reps, seed: Of the bootstrap intervals.
        log_taus: The profiles' thresholds evenly spaced on a log scale (if all scores > 0).
        on_invalid, variants: As in :func:`report_results`.

    Returns:
        ``{"scores", "aggregates", "improvement", "effects", "profiles"}``, each a frame with
        the group columns first (see the functions of :mod:`experiments.aggregates`), and
        ``"better"``: a one-row frame holding the direction used.
    """
    frame, groups, manifest = prepare_results(path, value, on_invalid, variants)
    window = window_spec(score)
    better = default_better(manifest, value) if better is None else better
    parts: dict[str, list] = {k: [] for k in ("scores", "aggregates", "improvement", "effects",
                                              "profiles")}
    for key, sub in group_items(frame, groups):
        scores = run_scores(sub, value, window)
        parts["scores"].append(tagged(scores, groups, key))
        est = interval_estimates(scores, confidence=confidence, reps=reps, seed=seed)
        parts["aggregates"].append(tagged(est.reset_index(), groups, key))
        profiles = performance_profiles(scores, better=better, confidence=confidence,
                                        reps=reps, seed=seed,
                                        log=log_taus and bool((scores["score"] > 0).all()))
        parts["profiles"].append(tagged(profiles, groups, key))
        if scores["variant"].nunique() >= 2:
            poi = probability_of_improvement(scores, better=better, confidence=confidence,
                                             reps=reps, seed=seed)
            parts["improvement"].append(tagged(poi, groups, key))
            try:
                effects = effect_sizes(scores, confidence=confidence, reps=reps, seed=seed)
            except ValueError:  # runs that differ between variants cannot be paired
                continue
            parts["effects"].append(tagged(effects, groups, key))
    out = {k: (pd.concat(v, ignore_index=True) if v else pd.DataFrame()) for k, v in
           parts.items()}
    out["better"] = pd.DataFrame({"better": [better], "score": [score], "value": [value]})
    return out


