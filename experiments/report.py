"""Tables, tests and figures of any result directory, written next to its data.

:func:`report_results` and :func:`plot_results` read any result directory (whichever
experiment wrote it, a sweep or a tuning study included: they read its manifest) and write
``report.md``, ``report.tex``, ``report.csv``, ``report-tests.csv``, the aggregates of
:mod:`experiments.aggregates` (``report-aggregates.csv``, ``report-improvement.csv``,
``report-effects.csv``, ``report-profiles.csv``), ``curves.png``, ``profiles.png``,
``improvement.png``, ``distribution.png`` and, where there is more than one condition to
compare (sweep points, γ, advice, ...), ``points.png``; for records with per-advisor columns
(:mod:`experiments.advisors`) also ``report-advisors.csv`` and ``advisors.png``. Numeric
columns that change within a record are measures, not conditions, so records with extra value
columns work too. The variants, which records name by id, are labelled as their result labels
them (:attr:`experiments.results.ResultSpec.labels`, from the manifest's config). A study's
own summary (``summary.md``) is its report's (:mod:`experiments.studies`).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from experiments.advisors import advisor_columns, advisor_table, plot_advisors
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
from experiments.latex import latex_text, to_latex
from experiments.plots import (
    figure_format,
    plot_distribution,
    plot_improvement,
    plot_improvement_against,
    plot_learning_curves,
    plot_points,
    plot_profiles,
)
from experiments.points import paired_points, point_kind
from experiments.results import STEP_MEASURES, result_spec, spec_of_experiment
from experiments.statistics import check_fraction, holm, paired_tests, summary_table
from experiments.store import atomic_write_text, load_results
from experiments.tables import format_mean_se, team_frame, to_markdown

__all__ = [
    "MATRIX_VARIANTS",
    "MEASURES",
    "NOT_CONDITIONS",
    "aggregate_results",
    "declared_tests",
    "default_better",
    "plot_results",
    "prepare_results",
    "reference_variant",
    "report_results",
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


def _label(groups, key) -> str:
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


def _title(manifest: dict) -> str:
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


def _items(frame: pd.DataFrame, groups):
    if not groups:
        yield (), frame
        return
    for key, sub in frame.groupby(groups, sort=False, dropna=False):
        yield (key if isinstance(key, tuple) else (key,)), sub


def _report_tests(frame: pd.DataFrame, groups, value: str, paired_across: bool, alpha: float,
                  declared=None):
    rows = []
    wanted = None if declared is None else {frozenset(p) for p in declared}
    for key, sub in _items(frame, groups):
        if sub["variant"].nunique() >= 2 and sub["run"].nunique() >= 2:
            for r in paired_tests(sub, value=value).itertuples(index=False):
                if wanted is not None and frozenset((r.variant_a, r.variant_b)) not in wanted:
                    continue
                rows.append({"comparison": "variants", "at": _label(groups, key),
                             "a": r.variant_a, "b": r.variant_b, "test": "paired t",
                             "of": f"per-run sum of {value}", "mean_diff": r.mean_diff,
                             "t": r.t, "p": r.p, "n": r.n})
    if groups:
        for variant, sub in frame.groupby("variant", sort=False):
            per_run = {_label(groups, key): part.groupby("run")[value].mean().astype(float)
                       for key, part in _items(sub, groups)}
            for a, b in itertools.combinations(per_run, 2):
                xa, xb = per_run[a], per_run[b]
                if paired_across and xa.index.equals(xb.index) and len(xa) >= 2:
                    res, test, n = stats.ttest_rel(xa, xb), "paired t", len(xa)
                    diff = float(np.mean(xa.to_numpy() - xb.to_numpy()))
                elif len(xa) >= 2 and len(xb) >= 2:
                    res, test, n = stats.ttest_ind(xa, xb, equal_var=False), "Welch t", len(xa)
                    diff = float(xa.mean() - xb.mean())
                else:
                    continue
                rows.append({"comparison": "points", "at": str(variant), "a": a, "b": b,
                             "test": test, "of": f"per-run mean of {value}", "mean_diff": diff,
                             "t": float(res.statistic), "p": float(res.pvalue), "n": n})
    columns = ["comparison", "at", "a", "b", "test", "of", "mean_diff", "t", "p", "p_holm",
               "significant", "n"]
    tests = pd.DataFrame(rows, columns=[c for c in columns if c not in ("p_holm", "significant")])
    tests["p_holm"] = holm(tests["p"].to_numpy()) if len(tests) else []
    tests["significant"] = tests["p_holm"] < alpha
    return tests[columns]


def _shown_tests(tests: pd.DataFrame) -> pd.DataFrame:
    return tests.drop(columns=["comparison", "of", "significant"]).assign(
        mean_diff=tests.mean_diff.map(lambda x: f"{x:.1f}"),
        t=tests.t.map(lambda x: f"{x:.2f}"),
        p=tests.p.map(lambda x: f"{x:.2g}"),
        p_holm=tests.p_holm.map(lambda x: f"{x:.2g}"),
    ).rename(columns={"p_holm": "p (Holm)"})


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


_WINDOW_WORDS = {"overall": "all episodes", "final": "the last 10% of the episodes"}


def _window_words(score: str) -> str:
    if score in _WINDOW_WORDS:
        return _WINDOW_WORDS[score]
    first, _, n = score.partition("-")
    return f"the {first} {n} episodes"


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


def _tagged(table: pd.DataFrame, groups, key) -> pd.DataFrame:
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
    for key, sub in _items(frame, groups):
        scores = run_scores(sub, value, window)
        parts["scores"].append(_tagged(scores, groups, key))
        est = interval_estimates(scores, confidence=confidence, reps=reps, seed=seed)
        parts["aggregates"].append(_tagged(est.reset_index(), groups, key))
        profiles = performance_profiles(scores, better=better, confidence=confidence,
                                        reps=reps, seed=seed,
                                        log=log_taus and bool((scores["score"] > 0).all()))
        parts["profiles"].append(_tagged(profiles, groups, key))
        if scores["variant"].nunique() >= 2:
            poi = probability_of_improvement(scores, better=better, confidence=confidence,
                                             reps=reps, seed=seed)
            parts["improvement"].append(_tagged(poi, groups, key))
            try:
                effects = effect_sizes(scores, confidence=confidence, reps=reps, seed=seed)
            except ValueError:  # runs that differ between variants cannot be paired
                continue
            parts["effects"].append(_tagged(effects, groups, key))
    out = {k: (pd.concat(v, ignore_index=True) if v else pd.DataFrame()) for k, v in
           parts.items()}
    out["better"] = pd.DataFrame({"better": [better], "score": [score], "value": [value]})
    return out


def _interval(x, low, high, digits: int) -> str:
    if pd.isna(low):
        return f"{x:.{digits}f} [n/a]"
    return f"{x:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _shown_aggregates(agg: dict, groups) -> dict[str, pd.DataFrame]:
    """The aggregate tables as strings, for markdown and LaTeX."""
    shown = {}
    a = agg["aggregates"]
    shown["aggregates"] = pd.DataFrame({
        **{c: a[c].map(_fmt) for c in groups}, "variant": a["variant"],
        "IQM [95% CI]": [_interval(*r, 1) for r in a[["IQM", "IQM low", "IQM high"]].to_numpy()],
        "mean [95% CI]": [_interval(*r, 1) for r in a[["mean", "mean low", "mean high"]]
                          .to_numpy()],
        "runs": a["runs"].astype(str),
    })
    poi = agg["improvement"]
    if len(poi):
        order = {}
        for r in agg["aggregates"].itertuples(index=False):
            order.setdefault(tuple(getattr(r, c) for c in groups) if groups else (), []).append(
                r.variant)
        keep = [order[tuple(r[c] for c in groups) if groups else ()].index(r.x)
                < order[tuple(r[c] for c in groups) if groups else ()].index(r.y)
                for _, r in poi.iterrows()]
        poi = poi[keep]
        shown["improvement"] = pd.DataFrame({
            **{c: poi[c].map(_fmt) for c in groups}, "X": poi["x"], "Y": poi["y"],
            "P(X better than Y) [95% CI]": [_interval(*r, 2) for r in
                                            poi[["probability", "low", "high"]].to_numpy()],
        })
    eff = agg["effects"]
    if len(eff):
        shown["effects"] = pd.DataFrame({
            **{c: eff[c].map(_fmt) for c in groups}, "a": eff["a"], "b": eff["b"],
            "mean a − b [95% CI]": [_interval(*r, 1) for r in
                                    eff[["mean_diff", "mean_diff low", "mean_diff high"]]
                                    .to_numpy()],
            "d_z [95% CI]": [_interval(*r, 2) for r in eff[["d_z", "d_z low", "d_z high"]]
                             .to_numpy()],
            "d_av": eff["d_av"].map(lambda x: f"{x:.2f}"), "n": eff["n"].astype(str),
        })
    return shown


def report_results(
    path: str | Path, out: str | Path | None = None, value: str = "steps", windows=None,
    alpha: float = 0.05, score: str = "overall", better: str | None = None,
    reps: int = 2000, seed: int = 0, on_invalid: str = "raise", variants=None,
) -> str:
    """Write the tables and tests of any result directory: ``report.md``, ``report.tex``,
    ``report.csv``, ``report-tests.csv`` and the aggregates' CSVs.

    ``report.csv`` has one row per (group, variant) (see :func:`prepare_results`): mean and
    standard error over runs of each run's mean ``value`` per episode window
    (:func:`experiments.statistics.summary_table`). ``report-tests.csv`` holds the paired
    t-tests between the variants of each group on per-run sums (the paper's test), and between
    the groups (sweep points) for each variant on per-run means: paired t where the runs share
    their seeds, Welch's t where a point changes ``seed`` or ``runs``. A study that declares
    its tests (:attr:`experiments.results.ResultSpec.comparisons`: the combining study's each
    condition against the base learner and each rule against the sum) gets those between its
    variants, not every pair. ``p_holm`` is Holm's adjustment over all tests of the report,
    and ``significant`` is ``p_holm < alpha``; the report says how many there are.

    Beside them, the aggregates of :func:`aggregate_results` on each run's mean over the
    ``score`` window: ``report-aggregates.csv`` (IQM and mean, stratified bootstrap 95%
    intervals), ``report-improvement.csv`` (probability of improvement of every ordered pair),
    ``report-effects.csv`` (paired effect sizes) and ``report-profiles.csv`` (performance
    profiles). ``report.tex`` holds the markdown's tables as LaTeX (:func:`experiments.latex.
    to_latex`: ± and Greek letters as math).

    Args:
        path: The result directory.
        out: Where to write (default: ``path``; the runners' own files keep their names).
        value: The measure summarised (``steps``, ``return``, ``shaping``).
        windows: Episode windows (default: overall, first 10, last 10).
        alpha: Significance level (family-wise, by Holm's method).
        score: The window of each run's score for the aggregates (``overall``, ``final``,
            ``first-N``, ``last-N``).
        better: ``"higher"`` or ``"lower"`` scores are better (default:
            :func:`default_better`).
        reps, seed: Bootstrap resamples and their root seed.
        on_invalid: "raise" (default) refuses a directory with a record that does not verify,
            is not the directory's or is missing; "skip" leaves such records out with a
            warning (:func:`experiments.store.load_results`).
        variants: Only these variants (ids, as the records name them); None: all.

    Returns:
        The markdown text of ``report.md``.
    """
    frame, groups, manifest = prepare_results(path, value, on_invalid, variants)
    check_score(frame, groups, score)
    out = output_directory(path if out is None else out)
    config = manifest.get("config") or {}
    kind = point_kind(manifest.get("experiment"))
    parts = []
    if kind is not None:
        parts += kind.heading(config, value, path)
        paired = paired_points(kind.fields(config, path))
    else:
        parts += [f"# {_title(manifest)}: {value} per episode", ""]
        parts += ["Configuration: " + ", ".join(f"{k} = {v}" for k, v in config.items()), ""]
        paired = True
    tables = []
    for key, sub in _items(frame, groups):
        table = summary_table(sub, value=value, windows=windows).reset_index()
        tables.append(_tagged(table, groups, key))
    summary = pd.concat(tables, ignore_index=True)
    atomic_write_text(out / "report.csv", summary.to_csv(index=False))
    declared = declared_tests(manifest)
    tests = _report_tests(frame, groups, value, paired, alpha, declared)
    atomic_write_text(out / "report-tests.csv", tests.to_csv(index=False))
    agg = aggregate_results(path, value=value, score=score, better=better, reps=reps, seed=seed,
                            on_invalid=on_invalid, variants=variants)
    better = agg["better"]["better"].item()
    for name in ("aggregates", "improvement", "effects", "profiles"):
        atomic_write_text(out / f"report-{name}.csv", agg[name].to_csv(index=False))
    latex = [f"% {latex_text(parts[0].lstrip('# '))}", "% Written by `advice report`; "
             r"needs \usepackage{booktabs}.", ""]
    title = f"{value.capitalize()} per episode (mean ± standard error over runs)"
    parts += [f"## {title}", ""]
    shown = format_mean_se(summary)
    for c in groups:
        shown[c] = summary[c].map(_fmt)
    parts += [to_markdown(shown, index=False), ""]
    latex += [f"% {latex_text(title)}", to_latex(shown, index=False)]
    words = _window_words(score)
    parts += [f"## Aggregates of each run's mean {value} over {words} ({better} is better)", "",
              f"Interquartile mean (IQM) and mean over runs, with 95% stratified bootstrap "
              f"percentile intervals ({reps} resamples, seed {seed}); Agarwal et al. (2021).", ""]
    table_names = {"aggregates": "IQM and mean", "improvement": "Probability of improvement "
                   "(a run of X scores better than a run of Y; ties count one half)",
                   "effects": "Paired effect sizes (a − b run by run; d_z = mean / sd of the "
                   "differences, d_av = mean / average sd)"}
    for name, shown_table in _shown_aggregates(agg, groups).items():
        if name != "aggregates":
            parts += [f"### {table_names[name]}", ""]
        parts += [to_markdown(shown_table, index=False), ""]
        latex += [f"% {latex_text(table_names[name])}", to_latex(shown_table, index=False)]
    within = tests[tests.comparison == "variants"]
    across = tests[tests.comparison == "points"]
    what = kind.item if kind is not None else ("condition" if groups else "directory")
    if len(within):
        head = (f"Paired t-tests between the variants of each {what} (per-run sums of {value})")
        parts += [f"## {head}", "", to_markdown(_shown_tests(within), index=False), ""]
        latex += [f"% {latex_text(head)}", to_latex(_shown_tests(within), index=False)]
    if len(across):
        kind = "paired" if paired else "Welch's"
        head = (f"{kind.capitalize()} t-tests between the {what}s, per variant (per-run "
                f"means of {value})")
        parts += [f"## {head}", "", to_markdown(_shown_tests(across), index=False), ""]
        latex += [f"% {latex_text(head)}", to_latex(_shown_tests(across), index=False)]
    advisors = advisor_table(frame, groups)
    if len(advisors):
        atomic_write_text(out / "report-advisors.csv", advisors.to_csv(index=False))
        head = ("Per advisor: its shaping per episode and the share of its preferred actions "
                "taken (mean ± standard error over runs of each run's mean)")
        shown_adv = advisors.assign(**{"mean ± se": [
            f"{m:.3g} ± {e:.2g}" if pd.notna(e) else f"{m:.3g}"
            for m, e in zip(advisors["mean"], advisors["se"], strict=True)]}).drop(
            columns=["mean", "se"])
        for c in groups:
            shown_adv[c] = shown_adv[c].map(_fmt)
        shown_adv["runs"] = shown_adv["runs"].astype(str)
        parts += [f"## {head}", "", to_markdown(shown_adv, index=False), ""]
        latex += [f"% {latex_text(head)}", to_latex(shown_adv, index=False)]
    if manifest.get("other_rows"):
        parts += [f"({manifest['other_rows']} rows of records without run and episode left "
                  "out.)", ""]
    if len(tests):
        which = (f"the {len(tests)} tests the study declares" if declared is not None
                 else f"all {len(tests)} tests")
        parts += [f"p (Holm): Holm's adjustment over {which}; "
                  f"{int(tests.significant.sum())} significant at {alpha:g}.", ""]
    else:
        parts += ["(No tests: they need two runs and two variants or points to compare.)", ""]
    text = "\n".join(parts)
    atomic_write_text(out / "report.md", text)
    atomic_write_text(out / "report.tex", "\n".join(latex))
    return text


#: Above this many variants, ``advice plot`` shows each against a reference, not a matrix.
MATRIX_VARIANTS = 8


def reference_variant(frame: pd.DataFrame, manifest: dict) -> str:
    """The variant the others are shown against: the base learner, else the one the study's
    declared tests compare with most, else the first."""
    shown = list(dict.fromkeys(frame["variant"].astype(str)))
    base = variant_labels(manifest).get("base", "base")
    if "base" in manifest.get("variant_ids", []) and base in shown:
        return base
    declared = declared_tests(manifest) or []
    counts = pd.Series([b for _, b in declared if b in shown], dtype=object).value_counts()
    return str(counts.index[0]) if len(counts) else shown[0]


def plot_results(
    path: str | Path, out: str | Path | None = None, value: str = "steps", logy: bool = False,
    score: str = "overall", better: str | None = None, reps: int = 2000, seed: int = 0,
    on_invalid: str = "raise", smooth: int = 10, confidence: float = 0.95, fmt: str = "png",
    variants=None,
) -> list[Path]:
    """Write the figures of any result directory: ``curves.png``, ``profiles.png``,
    ``distribution.png``, ``improvement.png`` (two variants or more) and, where it has more
    than one group to compare (sweep points, γ, ...), ``points.png``; ``fmt`` ``"pdf"`` or
    ``"svg"`` writes them in that format instead.

    ``curves.png`` holds every (group, variant)'s learning curve
    (:func:`experiments.plots.plot_learning_curves`), each run smoothed by a running average
    over ``smooth`` episodes, with a ``confidence`` band; ``points.png`` each variant's mean
    with its ``confidence`` interval per group (:func:`experiments.plots.plot_points`). The
    others show the
    aggregates of :func:`aggregate_results` (each run scored by its mean over the ``score``
    window), one panel per group: the performance profiles
    (:func:`experiments.plots.plot_profiles`), the probability-of-improvement matrix
    (:func:`experiments.plots.plot_improvement`) and every run's score over a box plot
    (:func:`experiments.plots.plot_distribution`). ``logy`` makes the value axes logarithmic:
    the curves' and points' y, the profiles' τ and the distribution's y.

    With more than :data:`MATRIX_VARIANTS` variants, ``improvement.png`` shows each variant
    against a reference (the first variant: the base learner in the studies) instead of the
    full matrix (:func:`experiments.plots.plot_improvement_against`).

    ``on_invalid`` and ``variants`` as in :func:`report_results`.

    Returns:
        The paths written.
    """
    figure_format(f"figure.{fmt}")  # a format this writes, before any work
    check_fraction("confidence", confidence)
    frame, groups, manifest = prepare_results(path, value, on_invalid, variants)
    check_score(frame, groups, score)
    out = output_directory(path if out is None else out)
    level = f"{confidence:.0%}" if round(confidence * 100, 6).is_integer() else f"{confidence:g}"
    name = _title(manifest)
    keys = [k for k, _ in _items(frame, groups)]
    curves = frame
    if len(keys) > 1:
        labels = [_label(groups, k) for k in keys]
        where = {k: lab for k, lab in zip(keys, labels, strict=True)}
        group_label = pd.Series([where[tuple(r)] for r in
                                 frame[groups].itertuples(index=False, name=None)],
                                index=frame.index)
        curves = frame.assign(variant=group_label + " | " + frame["variant"])
    written = [out / f"curves.{fmt}"]
    plot_learning_curves(curves, path=written[0], value=value, logy=logy, smooth=smooth,
                         confidence=confidence,
                         title=f"{name}: {value} per episode ({level} bands"
                         + (f", running mean of {smooth})" if smooth > 1 else ")"),
                         ylabel=f"{value} per episode")
    if len(keys) > 1:
        written.append(out / f"points.{fmt}")
        plot_points(frame, groups, path=written[-1], value=value, logy=logy,
                    confidence=confidence,
                    title=f"{name}: mean {value} per episode, {level} interval",
                    ylabel=f"mean {value} per episode")
    agg = aggregate_results(path, value=value, score=score, better=better, reps=reps,
                            seed=seed, log_taus=logy, on_invalid=on_invalid,
                            confidence=confidence, variants=variants)
    better = agg["better"]["better"].item()

    def panels(table: pd.DataFrame) -> pd.DataFrame:
        if not groups or table.empty:
            return table
        label = [_label(groups, tuple(r)) for r in table[groups].itertuples(index=False,
                                                                             name=None)]
        return table.assign(panel=label)

    what = f"mean {value} per episode ({score})"
    written.append(out / f"profiles.{fmt}")
    plot_profiles(panels(agg["profiles"]), path=written[-1], better=better, logx=logy,
                  xlabel=f"τ (a run's {what})",
                  title=f"{name}: performance profiles ({better} is better), {level} bands")
    written.append(out / f"distribution.{fmt}")
    plot_distribution(panels(agg["scores"]), path=written[-1], ylabel=f"a run's {what}",
                      title=f"{name}: every run's {what}", seed=seed, logy=logy)
    if len(agg["improvement"]):
        written.append(out / f"improvement.{fmt}")
        improvement = panels(agg["improvement"])
        title = (f"{name}: probability of improvement, {what}, {better} is better ({level} "
                 "intervals)")
        if frame["variant"].nunique() > MATRIX_VARIANTS:
            plot_improvement_against(improvement, reference_variant(frame, manifest),
                                     path=written[-1], title=title)
        else:
            plot_improvement(improvement, path=written[-1], title=title)
    if advisor_columns(frame.columns):
        written.append(out / f"advisors.{fmt}")
        plot_advisors(curves, path=written[-1], title=f"{name}: per advisor")
    return written
