"""The figures of any result directory (``advice plot``), from the frame and aggregates of
:mod:`experiments.directories`."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from experiments.advisors import advisor_columns, plot_advisors
from experiments.directories import (
    aggregate_results,
    check_score,
    declared_tests,
    directory_title,
    group_items,
    group_label,
    output_directory,
    prepare_results,
    variant_labels,
)
from experiments.plots import (
    figure_format,
    plot_distribution,
    plot_improvement,
    plot_improvement_against,
    plot_learning_curves,
    plot_points,
    plot_profiles,
)
from experiments.statistics import check_fraction

__all__ = ["MATRIX_VARIANTS", "plot_results", "reference_variant"]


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
    name = directory_title(manifest)
    keys = [k for k, _ in group_items(frame, groups)]
    curves = frame
    if len(keys) > 1:
        labels = [group_label(groups, k) for k in keys]
        where = {k: lab for k, lab in zip(keys, labels, strict=True)}
        shown_groups = pd.Series([where[tuple(r)] for r in
                                  frame[groups].itertuples(index=False, name=None)],
                                 index=frame.index)
        curves = frame.assign(variant=shown_groups + " | " + frame["variant"])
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
        label = [group_label(groups, tuple(r)) for r in table[groups].itertuples(index=False,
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
