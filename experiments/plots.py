"""Plots of learning runs: the paper's Fig. 1 (mean learning curves with confidence bands),
the points of a sweep side by side, and the aggregates of :mod:`experiments.aggregates`
(performance profiles, the probability-of-improvement matrix, per-run score distributions).

Figures are built with :class:`matplotlib.figure.Figure` directly, not with ``pyplot``: this
works headless (no display or backend set-up needed to save a file), leaves pyplot's global
figure registry alone, and a returned figure still displays in a notebook. Every figure is
written in the format its file name says: ``.png``, ``.pdf`` or ``.svg`` (:func:`save_figure`).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from experiments.files import atomic_write_bytes
from experiments.statistics import learning_curves

__all__ = [
    "FORMATS",
    "figure_format",
    "plot_distribution",
    "plot_importance",
    "plot_improvement",
    "plot_improvement_against",
    "plot_learning_curves",
    "plot_points",
    "plot_profiles",
    "plot_tuning_history",
    "save_figure",
]


def plot_learning_curves(
    df: pd.DataFrame,
    path: str | os.PathLike[str] | None = None,
    value: str = "steps",
    smooth: int = 10,
    confidence: float = 0.95,
    title: str | None = None,
    ylabel: str = "steps per episode",
    logy: bool = False,
    dpi: int = 150,
) -> Figure:
    """Plot each variant's mean learning curve with a shaded confidence band.

    Args:
        df: Tidy frame, one row per (variant, run, episode) (see :mod:`experiments.statistics`).
        path: Where to save the figure (parent directories are created), as PNG, PDF or SVG
            by its suffix (:func:`save_figure`); None: not saved.
        value: Column to plot.
        smooth: Running-average window in episodes, as in
            :func:`experiments.statistics.learning_curves`.
        confidence: Confidence level of the shaded band, in (0, 1).
        title: Axes title; None for none.
        ylabel: Y-axis label.
        logy: Use a logarithmic y axis.
        dpi: Resolution of the saved figure (of its raster parts, in PDF and SVG).

    Returns:
        The figure: one line per variant (order of first appearance, labelled by the variant)
        against the 1-based episode number, each with its band.

    Raises:
        ValueError: As :func:`experiments.statistics.learning_curves`.
    """
    curves = learning_curves(df, value=value, smooth=smooth, confidence=confidence)
    n = curves["variant"].nunique()
    columns = -(-n // LEGEND_ROWS) if n > MANY_LINES else 0
    fig = Figure(figsize=(7.0 + 3.2 * columns, max(4.5, 0.16 * min(n, LEGEND_ROWS) + 1.0)),
                 layout="constrained")
    ax = fig.add_subplot()
    for k, (variant, curve) in enumerate(curves.groupby("variant", sort=False)):
        x = curve["episode"].to_numpy() + 1
        (line,) = ax.plot(x, curve["mean"].to_numpy(), label=str(variant), linewidth=1.5,
                          **_line_style(k))
        ax.fill_between(
            x,
            curve["lower"].to_numpy(),
            curve["upper"].to_numpy(),
            color=line.get_color(),
            alpha=0.2,
            linewidth=0,
        )
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    if title is not None:
        ax.set_title(title)
    _legend(ax, n)
    ax.grid(True, alpha=0.3)
    save_figure(fig, path, dpi)
    return fig


def plot_points(
    df: pd.DataFrame,
    points: list[str],
    path: str | os.PathLike[str] | None = None,
    value: str = "steps",
    confidence: float = 0.95,
    title: str | None = None,
    ylabel: str = "mean steps per episode",
    logy: bool = False,
    dpi: int = 150,
) -> Figure:
    """Compare the points of a sweep: each variant's mean over runs, with its interval, per point.

    Each run is reduced to its mean ``value`` over all episodes; the marker is the mean of those
    over runs and the bar its Student-t confidence interval (as in
    :func:`experiments.statistics.learning_curves`). The x axis is the first numeric point
    column that takes several values (e.g. γ); one line per variant and value of the other point
    columns. With no such column the points are categories in order of appearance. The lines
    are shifted sideways by 1% of the x range each, so that their bars do not hide each other.

    Args:
        df: Tidy frame with ``variant``, ``run``, ``value`` and the ``points`` columns.
        points: The columns that define a point, e.g. ``["gamma", "variants"]``.
        path: Where to save the figure (PNG, PDF or SVG by its suffix); None: not saved.
        value, confidence, title, ylabel, logy, dpi: As :func:`plot_learning_curves`.

    Returns:
        The figure: one line with error bars per variant (and other point values).

    Raises:
        ValueError: A missing column, or ``confidence`` outside (0, 1).
    """
    from scipy import stats

    points = list(points)
    missing = [c for c in ["variant", "run", value, *points] if c not in df.columns]
    if missing or not points:
        raise ValueError(
            f"df needs the columns variant, run, {value!r} and the point columns {points!r}; "
            f"missing {missing}, present {list(df.columns)}"
        )
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be strictly between 0 and 1; got {confidence!r}")
    varying = [c for c in points if df[c].nunique(dropna=False) > 1]
    numeric = [c for c in varying if pd.api.types.is_numeric_dtype(df[c])
               and not pd.api.types.is_bool_dtype(df[c])]
    if numeric:
        x_col = numeric[0]
        x_of = df[x_col].astype(float)
        others = [c for c in varying if c != x_col]
    else:
        combos = pd.Series(
            ["\n".join(f"{c}={v}" for c, v in zip(points, row, strict=True))
             for row in df[points].astype(str).itertuples(index=False, name=None)],
            index=df.index,
        )
        categories = list(pd.unique(combos))
        x_col, others = None, []
        x_of = combos.map({c: float(i) for i, c in enumerate(categories)})
    line = df["variant"].astype(str)
    for c in others:
        line = line + f" ({c}=" + df[c].astype(str) + ")"
    work = pd.DataFrame({"line": line, "x": x_of, "run": df["run"], "y": df[value]})
    per_run = work.groupby(["line", "x", "run"], sort=False)["y"].mean().reset_index()
    stat = per_run.groupby(["line", "x"], sort=False)["y"].agg(["mean", "std", "count"])
    stat = stat.reset_index()
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    lines = list(pd.unique(stat["line"]))
    span = float(np.ptp(stat["x"].to_numpy())) or 1.0
    for i, (name, rows) in enumerate(stat.groupby("line", sort=False)):
        rows = rows.sort_values("x", kind="stable")
        n = rows["count"].to_numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            crit = stats.t.ppf((1.0 + confidence) / 2.0, np.where(n > 1, n - 1, np.nan))
            half = crit * rows["std"].to_numpy() / np.sqrt(n)
        dodge = (i - (len(lines) - 1) / 2) * 0.01 * span  # bars side by side, not on top
        ax.errorbar(rows["x"].to_numpy() + dodge, rows["mean"].to_numpy(), yerr=half,
                    marker="o", capsize=3, linewidth=1.5, label=str(name))
    if x_col is not None:
        ax.set_xlabel(x_col)
    else:
        ax.set_xticks(range(len(categories)))
        ax.set_xticklabels(categories, fontsize="small")
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    if title is not None:
        ax.set_title(title)
    ax.legend(loc="best", frameon=False, fontsize="small")
    ax.grid(True, alpha=0.3)
    save_figure(fig, path, dpi)
    return fig


# ----------------------------------------------------------------------------- aggregates


#: Past this many lines in one axes, the legend goes beside it, in columns of
#: :data:`LEGEND_ROWS`, and the lines repeat the ten colours with other dash patterns.
MANY_LINES = 8
LEGEND_ROWS = 30


def _line_style(k: int) -> dict:
    """Line ``k``'s colour and dashes: ten colours, then the same with other dashes."""
    return {"color": f"C{k % 10}", "linestyle": ("-", "--", ":", "-.")[(k // 10) % 4]}


def _legend(ax, n: int, fontsize: str | None = None) -> None:
    """The legend of ``n`` lines: inside the axes, or beside it when there are many."""
    if n > MANY_LINES:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
                  fontsize="x-small", ncol=-(-n // LEGEND_ROWS))
    else:
        ax.legend(loc="best", frameon=False, fontsize=fontsize)


def _panel_items(df: pd.DataFrame):
    """(title, rows) per panel: the ``panel`` column's values in order, or one untitled."""
    if "panel" not in df.columns:
        return [(None, df)]
    return [(str(k), part) for k, part in df.groupby("panel", sort=False)]


def _finish(fig: Figure, title: str | None, path, dpi: int) -> Figure:
    """``fig`` with its ``title`` (if any), saved to ``path`` (:func:`save_figure`)."""
    if title is not None:
        fig.suptitle(title, fontsize="medium")
    save_figure(fig, path, dpi)
    return fig


def _panel_axes(n: int, width: float = 4.6, height: float = 3.6):
    cols = min(n, 3)
    rows = -(-n // cols)
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n)]
    return fig, axes


#: The file formats a figure is written in, by the path's suffix.
FORMATS = ("png", "pdf", "svg")


def figure_format(path: str | os.PathLike[str]) -> str:
    """The format of a figure written to ``path``: its suffix, one of :data:`FORMATS`.

    Raises:
        ValueError: a suffix that is none of them (or no suffix), naming the path.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise ValueError(f"path: a figure is written as {', '.join(FORMATS)}, named by the "
                         f"file's suffix; got {str(path)!r}")
    return suffix


def save_figure(fig: Figure, path: str | os.PathLike[str] | None, dpi: int = 150) -> None:
    """Write ``fig`` to ``path`` (parent directories made) in the format its suffix names
    (:func:`figure_format`: PNG, PDF or SVG); nothing if ``path`` is None.

    The file is written whole through a rename (:func:`experiments.files.atomic_write_bytes`):
    a link in its place is refused, never written through.
    """
    if path is None:
        return
    path = Path(path)
    kind = figure_format(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, format=kind, dpi=dpi)
    atomic_write_bytes(path, buffer.getvalue())  # never through a link in the figure's place


def plot_profiles(
    profiles: pd.DataFrame,
    path: str | os.PathLike[str] | None = None,
    better: str = "higher",
    xlabel: str = "τ (mean steps per episode of a run)",
    title: str | None = None,
    logx: bool = False,
    dpi: int = 150,
) -> Figure:
    """Performance profiles with their bootstrap bands (Agarwal et al. 2021, Fig. 5).

    Args:
        profiles: :func:`experiments.aggregates.performance_profiles`, with an optional
            ``panel`` column (one subplot per value, e.g. per sweep point).
        path: Where to save the figure (PNG, PDF or SVG by its suffix); None: not saved.
        better: ``"higher"``: the y axis is the share of runs scoring above τ; ``"lower"``:
            below τ.
        xlabel, title, dpi: Axis label, figure title, resolution.
        logx: A logarithmic τ axis (for scores over orders of magnitude).

    Returns:
        The figure: one line per variant and panel, its band the stratified bootstrap interval.
    """
    items = _panel_items(profiles)
    n = max(rows["variant"].nunique() for _, rows in items)
    columns = -(-n // LEGEND_ROWS) if n > MANY_LINES else 0
    fig, axes = _panel_axes(len(items), width=4.6 + 3.2 * columns,
                            height=max(3.6, 0.16 * min(n, LEGEND_ROWS) + 1.0))
    word = "above" if better == "higher" else "below"
    for ax, (panel, rows) in zip(axes, items, strict=True):
        for k, (variant, curve) in enumerate(rows.groupby("variant", sort=False)):
            (line,) = ax.plot(curve["tau"], curve["fraction"], label=str(variant), linewidth=1.5,
                              **_line_style(k))
            ax.fill_between(curve["tau"], curve["low"], curve["high"], color=line.get_color(),
                            alpha=0.2, linewidth=0)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"fraction of runs with score {word} τ")
        ax.set_ylim(-0.02, 1.02)
        if logx:
            ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
        if panel is not None:
            ax.set_title(panel, fontsize="medium")
        _legend(ax, rows["variant"].nunique(), fontsize="small")
    return _finish(fig, title, path, dpi)


def plot_improvement(
    improvement: pd.DataFrame,
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
    dpi: int = 150,
) -> Figure:
    """The probability-of-improvement matrix: cell (row X, column Y) is P(X better than Y).

    Args:
        improvement: :func:`experiments.aggregates.probability_of_improvement` (all ordered
            pairs), with an optional ``panel`` column (one matrix per value).
        path, title, dpi: As :func:`plot_profiles`.

    Returns:
        The figure: per panel a matrix coloured from 0 (blue) through 0.5 to 1 (red), each cell
        with its probability and interval.
    """
    items = _panel_items(improvement)
    n = max(len(pd.unique(rows[["x", "y"]].to_numpy().ravel())) for _, rows in items)
    fig, axes = _panel_axes(len(items), width=1.4 * n + 2.4, height=1.1 * n + 1.6)
    image = None
    for ax, (panel, rows) in zip(axes, items, strict=True):
        names = list(pd.unique(rows[["x", "y"]].to_numpy().ravel()))
        where = {v: i for i, v in enumerate(names)}
        matrix = np.full((len(names), len(names)), np.nan)
        for r in rows.itertuples(index=False):
            i, j = where[r.x], where[r.y]
            matrix[i, j] = r.probability
            ax.text(j, i, f"{r.probability:.2f}\n[{r.low:.2f}, {r.high:.2f}]", ha="center",
                    va="center", fontsize="x-small")
        image = ax.imshow(matrix, cmap="RdBu_r", vmin=0.0, vmax=1.0)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=30, ha="right", fontsize="small")
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names, fontsize="small")
        ax.set_xlabel("Y")
        ax.set_ylabel("X")
        if panel is not None:
            ax.set_title(panel, fontsize="medium")
    if image is not None:
        fig.colorbar(image, ax=axes, label="P(X better than Y)", shrink=0.8)
    return _finish(fig, title, path, dpi)


def plot_improvement_against(
    improvement: pd.DataFrame,
    reference: str,
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
    dpi: int = 150,
) -> Figure:
    """Each variant's probability of improvement over one ``reference`` variant, with its
    interval: one row per variant, so that the figure grows with the variants, not with their
    square (what :func:`plot_improvement`'s matrix does).

    Args:
        improvement: :func:`experiments.aggregates.probability_of_improvement` (it needs the
            pairs (X, ``reference``)), with an optional ``panel`` column.
        reference: The variant every other is compared with (Y).
        path, title, dpi: As :func:`plot_profiles`.

    Raises:
        ValueError: no pair has ``reference`` as Y (the message lists the variants).
    """
    rows_of = [(panel, rows[rows["y"] == reference]) for panel, rows in
               _panel_items(improvement)]
    if not any(len(rows) for _, rows in rows_of):
        known = ", ".join(map(str, pd.unique(improvement["y"])))
        raise ValueError(f"reference: no variant is compared with {reference!r}; the "
                         f"variants: {known}")
    n = max(len(rows) for _, rows in rows_of)
    fig, axes = _panel_axes(len(rows_of), width=7.5, height=0.26 * n + 1.4)
    for ax, (panel, rows) in zip(axes, rows_of, strict=True):
        y = np.arange(len(rows))[::-1]
        p = rows["probability"].to_numpy(float)
        err = np.vstack([p - rows["low"].to_numpy(float), rows["high"].to_numpy(float) - p])
        ax.errorbar(p, y, xerr=err, fmt="o", color="C3", capsize=2, markersize=3)
        ax.axvline(0.5, color="0.6", lw=0.8, ls="--")
        ax.set_yticks(y, [str(v) for v in rows["x"]], fontsize="x-small")
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel(f"P(X better than {reference})")
        if panel is not None:
            ax.set_title(panel, fontsize="medium")
    return _finish(fig, title, path, dpi)


def plot_distribution(
    scores: pd.DataFrame,
    path: str | os.PathLike[str] | None = None,
    ylabel: str = "mean steps per episode of a run",
    title: str | None = None,
    seed: int = 0,
    logy: bool = False,
    dpi: int = 150,
) -> Figure:
    """Every run's score as a point over a box plot of each variant's scores.

    Args:
        scores: :func:`experiments.aggregates.run_scores`, with an optional ``panel`` column.
        path, title, dpi: As :func:`plot_profiles`.
        ylabel: Y-axis label.
        seed: Seed of the sideways jitter of the points (``numpy.random.SeedSequence``).
        logy: A logarithmic y axis.

    Returns:
        The figure: per panel one box (quartiles, whiskers at 1.5 IQR) per variant, and its
        runs as points jittered sideways.
    """
    items = _panel_items(scores)
    fig, axes = _panel_axes(len(items))
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    for ax, (panel, rows) in zip(axes, items, strict=True):
        names = list(pd.unique(rows["variant"]))
        data = [rows.loc[rows["variant"] == v, "score"].to_numpy(dtype=float) for v in names]
        ax.boxplot(data, positions=range(len(names)), widths=0.5, showfliers=False,
                   medianprops={"color": "black"})
        for i, values in enumerate(data):
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(values)), values, s=12, alpha=0.6,
                       zorder=3)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=20, ha="right", fontsize="small")
        ax.set_ylabel(ylabel)
        if logy:
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
        if panel is not None:
            ax.set_title(panel, fontsize="medium")
    return _finish(fig, title, path, dpi)


# ----------------------------------------------------------------------------- tuning


def plot_tuning_history(
    trials: pd.DataFrame,
    path: str | os.PathLike[str] | None = None,
    direction: str = "maximize",
    title: str | None = None,
    dpi: int = 150,
) -> Figure:
    """Optimisation history of a tuning study: each finished trial's objective, and the best
    so far.

    Args:
        trials: :func:`experiments.tune.trials_frame` (``number``, ``state``, ``value``).
        path, title, dpi: As :func:`plot_profiles`.
        direction: ``"maximize"`` or ``"minimize"`` (what "best so far" means).

    Returns:
        The figure: a point per finished trial against its number, a step line of the best.
    """
    done = trials[trials["state"] == "COMPLETE"].sort_values("number")
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    x, y = done["number"].to_numpy(), done["value"].to_numpy(dtype=float)
    ax.scatter(x, y, s=18, label="trial", zorder=3)
    if len(y):
        best = np.maximum.accumulate(y) if direction == "maximize" else np.minimum.accumulate(y)
        ax.step(x, best, where="post", color="C3", label="best so far")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("objective")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", frameon=False)
    if title is not None:
        ax.set_title(title, fontsize="medium")
    save_figure(fig, path, dpi)
    return fig


def plot_importance(
    importances: dict[str, float],
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
    dpi: int = 150,
) -> Figure:
    """Parameter importances of a tuning study as horizontal bars (largest on top).

    Args:
        importances: Parameter -> importance (``optuna.importance.get_param_importances``).
        path, title, dpi: As :func:`plot_profiles`.

    Returns:
        The figure: one bar per parameter.
    """
    names = list(importances)[::-1]
    fig = Figure(figsize=(6.0, 1.0 + 0.45 * max(1, len(names))), layout="constrained")
    ax = fig.add_subplot()
    ax.barh(names, [importances[n] for n in names])
    ax.set_xlabel("importance")
    ax.grid(True, axis="x", alpha=0.3)
    if title is not None:
        ax.set_title(title, fontsize="medium")
    save_figure(fig, path, dpi)
    return fig
