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

This module writes the tables and tests; a directory is read by :mod:`experiments.directories`
and its figures drawn by :mod:`experiments.figures`, whose public names it re-exports.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from experiments.advisors import advisor_table
from experiments.directories import (
    MEASURES,
    NOT_CONDITIONS,
    aggregate_results,
    check_score,
    declared_tests,
    default_better,
    directory_title,
    group_items,
    group_label,
    output_directory,
    prepare_results,
    tagged,
    variant_labels,
)
from experiments.figures import MATRIX_VARIANTS, plot_results, reference_variant
from experiments.latex import latex_text, to_latex
from experiments.points import paired_points, point_kind
from experiments.statistics import holm, paired_tests, summary_table
from experiments.store import atomic_write_text
from experiments.tables import format_mean_se, to_markdown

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


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _report_tests(frame: pd.DataFrame, groups, value: str, paired_across: bool, alpha: float,
                  declared=None):
    rows = []
    wanted = None if declared is None else {frozenset(p) for p in declared}
    for key, sub in group_items(frame, groups):
        if sub["variant"].nunique() >= 2 and sub["run"].nunique() >= 2:
            for r in paired_tests(sub, value=value).itertuples(index=False):
                if wanted is not None and frozenset((r.variant_a, r.variant_b)) not in wanted:
                    continue
                rows.append({"comparison": "variants", "at": group_label(groups, key),
                             "a": r.variant_a, "b": r.variant_b, "test": "paired t",
                             "of": f"per-run sum of {value}", "mean_diff": r.mean_diff,
                             "t": r.t, "p": r.p, "n": r.n})
    if groups:
        for variant, sub in frame.groupby("variant", sort=False):
            per_run = {group_label(groups, key): part.groupby("run")[value].mean().astype(float)
                       for key, part in group_items(sub, groups)}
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


_WINDOW_WORDS = {"overall": "all episodes", "final": "the last 10% of the episodes"}


def _window_words(score: str) -> str:
    if score in _WINDOW_WORDS:
        return _WINDOW_WORDS[score]
    first, _, n = score.partition("-")
    return f"the {first} {n} episodes"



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
        parts += [f"# {directory_title(manifest)}: {value} per episode", ""]
        parts += ["Configuration: " + ", ".join(f"{k} = {v}" for k, v in config.items()), ""]
        paired = True
    tables = []
    for key, sub in group_items(frame, groups):
        table = summary_table(sub, value=value, windows=windows).reset_index()
        tables.append(tagged(table, groups, key))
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
