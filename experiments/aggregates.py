"""Aggregates a reviewer trusts: IQM and mean with stratified bootstrap intervals, probability
of improvement, performance profiles, paired effect sizes (Agarwal et al., *Deep Reinforcement
Learning at the Edge of the Statistical Precipice*, NeurIPS 2021).

Every function starts from **run scores**: each run reduced to one number, its mean ``value``
over an episode window (:func:`run_scores`), in a tidy frame with the columns ``variant``,
the strata columns (if any), ``run`` and ``score``. A *stratum* is rliable's *task*: an
environment or a condition whose runs are resampled on their own; with no strata columns every
variant is one stratum. The point estimates are rliable's (``rliable.metrics``; the tests check
them against it):

* **IQM**: the interquartile mean, :func:`scipy.stats.trim_mean` of all the variant's scores
  (every stratum's runs together) with 25 % cut from each end (``⌊n/4⌋`` scores each side);
* **mean**: the mean over strata of each stratum's mean score;
* **probability of improvement** P(X > Y): for each stratum the share of (run of X, run of Y)
  pairs where X's score is better, ties counting one half (the Mann-Whitney U statistic over
  ``n_X n_Y``), averaged over strata;
* **performance profile**: at each threshold τ, the share of the variant's runs whose score is
  better than τ (above it, or below it when lower is better).

Intervals are **stratified bootstrap** percentile intervals from :func:`scipy.stats.bootstrap`:
every stratum's runs of every variant are resampled with replacement on their own
(``paired=False`` over one sample per stratum and variant), which is rliable's
``StratifiedBootstrap``. The **paired effect sizes** compare two variants run by run (their runs
share seeds, so run i of a is paired with run i of b): the mean difference d̄, Cohen's
d_z = d̄ / s_d and d_av = d̄ / ((s_a + s_b) / 2) (Lakens 2013), the first two with a bootstrap
interval that resamples the pairs.

Direction: ``better="higher"`` (cart-pole: steps balanced, returns) or ``"lower"`` (the grid
world: steps to the goal). Resampling draws from ``numpy.random.SeedSequence(seed)`` with a spawn
key of the variant's name, so a variant's interval does not depend on the other variants.
"""

from __future__ import annotations

import itertools
import math
import re
import warnings
import zlib
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd
from scipy import stats

from experiments.statistics import (
    WindowSpec,
    check_fraction,
    check_frame,
    episodes_of,
    variants_of,
    window_episodes,
)

__all__ = [
    "BETTER",
    "effect_sizes",
    "interval_estimates",
    "iqm",
    "performance_profiles",
    "probability_of_improvement",
    "run_scores",
    "window_spec",
]

Better = Literal["higher", "lower"]
#: The two directions of a score.
BETTER = ("higher", "lower")
#: Statistics of :func:`interval_estimates`.
STATISTICS = ("IQM", "mean")


# ----------------------------------------------------------------------------- checks


def _check_better(better: object) -> str:
    if better not in BETTER:
        raise ValueError(f"better must be 'higher' or 'lower' (which scores are better); got "
                         f"{better!r}")
    return str(better)


def _check_reps(reps: object) -> int:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 100:
        raise ValueError(f"reps must be an integer >= 100 (bootstrap resamples); got {reps!r}")
    return int(reps)


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0; got {seed!r}")
    return int(seed)


def _check_bootstrap(confidence: object, reps: object, seed: object) -> tuple[float, int, int]:
    """The bootstrap's ``confidence`` (in (0, 1)), ``reps`` (>= 100) and ``seed`` (>= 0),
    checked."""
    return check_fraction("confidence", confidence), _check_reps(reps), _check_seed(seed)


def _two_variants(scores: pd.DataFrame, who_needs: str) -> list:
    """The variants of ``scores``; ValueError ("<who_needs> two variants") if fewer than two."""
    variants = variants_of(scores)
    if len(variants) < 2:
        raise ValueError(f"{who_needs} two variants; got {variants}")
    return variants


def _check_scores(scores: pd.DataFrame) -> list[str]:
    """The strata columns of a run-score frame (every column but variant, run and score)."""
    if not isinstance(scores, pd.DataFrame):
        raise ValueError(f"scores must be a DataFrame of run_scores(); got {type(scores).__name__}")
    missing = [c for c in ("variant", "run", "score") if c not in scores.columns]
    if missing:
        raise ValueError(f"scores is missing the column(s) {missing}; make it with run_scores() "
                         f"(present: {list(scores.columns)})")
    if scores.empty:
        raise ValueError("scores is empty; it needs one row per (variant, run)")
    if not np.isfinite(scores["score"].to_numpy(dtype=float)).all():
        raise ValueError("scores: the score column holds NaN or infinite values")
    return [c for c in scores.columns if c not in ("variant", "run", "score")]


def _rng(seed: int, *names: object) -> np.random.Generator:
    """A generator of ``SeedSequence(seed)`` keyed by ``names`` (stable across runs)."""
    key = tuple(zlib.crc32(str(n).encode("utf-8")) for n in names)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


# ----------------------------------------------------------------------------- windows


def window_spec(name: str) -> WindowSpec:
    """An episode window by name: ``overall`` (all episodes), ``final`` (the last 10 %, the
    paper's), ``first-N`` or ``last-N`` (the first or last N episodes).

    Raises:
        ValueError: Any other name.
    """
    if name == "overall":
        return None
    if name == "final":
        return 0.1
    match = re.fullmatch(r"(first|last)-([1-9][0-9]*)", str(name))
    if match is None:
        raise ValueError(f"window: unknown window {name!r}; allowed: overall, final (the last "
                         "10% of the episodes), first-N, last-N (e.g. last-10)")
    n = int(match.group(2))
    return (0, n) if match.group(1) == "first" else (-n, None)


def run_scores(
    df: pd.DataFrame, value: str = "steps", window: WindowSpec | str = None,
    strata: Sequence[str] = (),
) -> pd.DataFrame:
    """Each run's score: its mean ``value`` over the episode ``window``.

    Args:
        df: Tidy frame, one row per (variant, [strata], run, episode)
            (see :mod:`experiments.statistics`).
        value: The column averaged.
        window: An episode window (:data:`experiments.statistics.WindowSpec`, or a name of
            :func:`window_spec`); resolved per variant and stratum. Default: all episodes.
        strata: Columns whose values are separate strata (rliable's tasks).

    Returns:
        Frame with columns ``variant``, the strata, ``run`` and ``score``, variants in order of
        first appearance.

    Raises:
        ValueError: A malformed frame, an unknown column or window.
    """
    strata = list(strata)
    missing = [c for c in strata if not isinstance(df, pd.DataFrame) or c not in df.columns]
    if missing:
        raise ValueError(f"strata: no column(s) {missing} in df")
    if isinstance(window, str):
        window = window_spec(window)
    keys = ["variant", *strata]
    rows = []
    for variant in variants_of(df) if isinstance(df, pd.DataFrame) and "variant" in df else []:
        sub = df[df["variant"] == variant]
        for key, part in (sub.groupby(strata, sort=False) if strata else [((), sub)]):
            key = key if isinstance(key, tuple) else (key,)
            check_frame(part.drop(columns=strata), value)
            chosen = window_episodes("window", window, episodes_of(part))
            means = part[part["episode"].isin(chosen)].groupby("run", sort=True)[value].mean()
            rows.append(pd.DataFrame({**dict(zip(keys, (variant, *key), strict=True)),
                                      "run": means.index.to_numpy(),
                                      "score": means.to_numpy(dtype=float)}))
    if not rows:
        check_frame(df, value)  # raises on what is wrong
    return pd.concat(rows, ignore_index=True)


def _samples(scores: pd.DataFrame, strata: list[str], variant) -> list[np.ndarray]:
    """One array of run scores per stratum of ``variant``, strata in order of appearance."""
    sub = scores[scores["variant"] == variant]
    if not strata:
        return [sub["score"].to_numpy(dtype=float)]
    return [part["score"].to_numpy(dtype=float)
            for _, part in sub.groupby(strata, sort=True)]


# ----------------------------------------------------------------------------- statistics


def iqm(x, axis=None):
    """Interquartile mean: the mean of ``x`` with ⌊n/4⌋ values cut from each end (rliable's)."""
    return stats.trim_mean(np.asarray(x, dtype=float), proportiontocut=0.25, axis=axis)


def _iqm_of(*samples, axis=-1):
    return iqm(np.concatenate(samples, axis=axis), axis=axis)


def _mean_of(*samples, axis=-1):
    return np.mean([np.mean(s, axis=axis) for s in samples], axis=0)


_FUNCTIONS = {"IQM": _iqm_of, "mean": _mean_of}


def _bootstrap(samples, statistic, confidence, reps, rng, paired=False):
    """Percentile interval of ``statistic`` over ``samples`` resampled independently."""
    if min(len(s) for s in samples) < 2:
        return math.nan, math.nan
    with warnings.catch_warnings():  # identical scores: a degenerate, zero-width interval
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        res = stats.bootstrap(tuple(samples), statistic, n_resamples=reps, vectorized=True,
                              paired=paired, confidence_level=confidence, method="percentile",
                              rng=rng, batch=200)  # memory: 200 resamples at a time
    return res.confidence_interval.low, res.confidence_interval.high


def interval_estimates(
    scores: pd.DataFrame, statistics: Sequence[str] = STATISTICS, confidence: float = 0.95,
    reps: int = 2000, seed: int = 0,
) -> pd.DataFrame:
    """IQM and mean of each variant's run scores, with stratified bootstrap intervals.

    Args:
        scores: Run scores (:func:`run_scores`).
        statistics: Some of ``"IQM"`` and ``"mean"``.
        confidence: Coverage of the percentile intervals, in (0, 1).
        reps: Bootstrap resamples (rliable's default is 2000; at least 100).
        seed: Root seed of the resampling.

    Returns:
        Frame indexed by variant (order of first appearance) with ``<stat>``, ``<stat> low``,
        ``<stat> high`` per statistic, then ``runs`` (all strata's runs). An interval is NaN
        where a stratum has a single run.
    """
    strata = _check_scores(scores)
    bad = [s for s in statistics if s not in STATISTICS] if not isinstance(statistics, str) \
        else [statistics]
    if bad or not statistics:
        raise ValueError(f"statistics must be some of {list(STATISTICS)}; got {statistics!r}")
    confidence, reps, seed = _check_bootstrap(confidence, reps, seed)
    rows = {}
    for variant in variants_of(scores):
        samples = _samples(scores, strata, variant)
        row: dict[str, float | int] = {}
        for name in statistics:
            fn = _FUNCTIONS[name]
            row[name] = float(fn(*samples))
            row[f"{name} low"], row[f"{name} high"] = map(float, _bootstrap(
                samples, fn, confidence, reps, _rng(seed, name, variant)))
        row["runs"] = int(sum(len(s) for s in samples))
        rows[variant] = row
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "variant"
    return table


def _improvement(x, y, axis=-1):
    """P(X > Y) + P(X = Y) / 2 over all (x, y) pairs, along ``axis`` (last)."""
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y, dtype=float), axis, -1)[..., None, :]
    return (x > y).mean(axis=(-2, -1)) + 0.5 * (x == y).mean(axis=(-2, -1))


def probability_of_improvement(
    scores: pd.DataFrame, better: Better = "higher", confidence: float = 0.95,
    reps: int = 2000, seed: int = 0,
) -> pd.DataFrame:
    """Probability of improvement of each variant over each other, with its interval.

    P(X > Y) is the chance that a run of X scores better than a run of Y (ties count one half),
    averaged over strata; P(Y > X) = 1 − P(X > Y). The interval resamples the runs of X and of
    Y in every stratum independently (rliable's stratified bootstrap).

    Args:
        scores: Run scores (:func:`run_scores`).
        better: ``"higher"`` or ``"lower"``: which scores are better.
        confidence, reps, seed: As :func:`interval_estimates`.

    Returns:
        One row per ordered pair of distinct variants (X before Y in order of first appearance
        first, then the reverse pairs), columns ``x``, ``y``, ``probability``, ``low``,
        ``high``, ``runs_x``, ``runs_y``.

    Raises:
        ValueError: Fewer than two variants, or a stratum one variant lacks.
    """
    strata = _check_scores(scores)
    better = _check_better(better)
    confidence, reps, seed = _check_bootstrap(confidence, reps, seed)
    variants = _two_variants(scores, "probability of improvement needs")
    sign = 1.0 if better == "higher" else -1.0
    if strata:
        keys = {v: set(map(tuple, scores.loc[scores.variant == v, strata].to_numpy()))
                for v in variants}
        for v in variants[1:]:
            if keys[v] != keys[variants[0]]:
                raise ValueError(f"variants {variants[0]!r} and {v!r} have different strata "
                                 f"({strata}); every variant needs every stratum")
    samples = {v: [sign * s for s in _samples(scores, strata, v)] for v in variants}
    k = len(samples[variants[0]])

    def statistic(*data, axis=-1):
        return np.mean([_improvement(data[i], data[k + i], axis=axis) for i in range(k)], axis=0)

    rows = []
    for x, y in itertools.combinations(variants, 2):
        p = float(statistic(*samples[x], *samples[y]))
        low, high = _bootstrap([*samples[x], *samples[y]], statistic, confidence, reps,
                               _rng(seed, "improvement", x, y))
        nx, ny = sum(map(len, samples[x])), sum(map(len, samples[y]))
        rows.append({"x": x, "y": y, "probability": p, "low": float(low), "high": float(high),
                     "runs_x": nx, "runs_y": ny})
    rows += [{"x": r["y"], "y": r["x"], "probability": 1.0 - r["probability"],
              "low": 1.0 - r["high"], "high": 1.0 - r["low"], "runs_x": r["runs_y"],
              "runs_y": r["runs_x"]} for r in list(rows)]
    return pd.DataFrame(rows, columns=["x", "y", "probability", "low", "high", "runs_x",
                                       "runs_y"])


def performance_profiles(
    scores: pd.DataFrame, taus: Sequence[float] | None = None, better: Better = "higher",
    confidence: float = 0.95, reps: int = 2000, seed: int = 0, points: int = 101,
    log: bool = False,
) -> pd.DataFrame:
    """Performance profiles: the share of each variant's runs scoring better than τ.

    "Better than τ" is ``score > τ`` for ``better="higher"`` (rliable's score distribution)
    and ``score < τ`` for ``"lower"``. Every run counts once, whichever stratum it is in.

    Args:
        scores: Run scores (:func:`run_scores`).
        taus: Thresholds (default: ``points`` evenly spaced from the lowest to the highest
            score of all variants).
        better: ``"higher"`` or ``"lower"``.
        confidence, reps, seed: As :func:`interval_estimates`.
        points: Number of default thresholds.
        log: Space the default thresholds evenly on a log scale (all scores must be > 0).

    Returns:
        Frame with columns ``variant``, ``tau``, ``fraction``, ``low``, ``high`` (the
        stratified bootstrap interval at each τ).
    """
    strata = _check_scores(scores)
    better = _check_better(better)
    confidence, reps, seed = _check_bootstrap(confidence, reps, seed)
    if taus is None:
        if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
            raise ValueError(f"points must be an integer >= 2; got {points!r}")
        lo, hi = float(scores["score"].min()), float(scores["score"].max())
        if log and lo <= 0:
            raise ValueError(f"log: log-spaced thresholds need scores > 0; the lowest is {lo}")
        space = np.geomspace if log else np.linspace
        taus = space(lo, hi, int(points)) if hi > lo else np.array([lo])
    taus = np.asarray(taus, dtype=float).ravel()
    if taus.size == 0 or not np.isfinite(taus).all():
        raise ValueError(f"taus must be a non-empty sequence of finite numbers; got {taus!r}")
    sign = 1.0 if better == "higher" else -1.0
    signed = sign * taus

    def statistic(*data, axis=-1):
        runs = np.concatenate(data, axis=axis)
        share = (np.moveaxis(runs, axis, -1)[..., None, :] > signed[:, None]).mean(axis=-1)
        return np.moveaxis(share, -1, 0)  # (taus, batch): scipy wants the statistic axis first

    parts = []
    for variant in variants_of(scores):
        samples = [sign * s for s in _samples(scores, strata, variant)]
        fraction = statistic(*[s[None, :] for s in samples])[:, 0]
        low, high = _bootstrap(samples, statistic, confidence, reps,
                               _rng(seed, "profile", variant))
        nan = np.full(taus.size, np.nan)
        parts.append(pd.DataFrame({
            "variant": variant, "tau": taus, "fraction": fraction,
            "low": nan if np.isscalar(low) else low, "high": nan if np.isscalar(high) else high,
        }))
    return pd.concat(parts, ignore_index=True)


def _dz(d, axis=-1):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.mean(d, axis=axis) / np.std(d, axis=axis, ddof=1)


def effect_sizes(
    scores: pd.DataFrame, confidence: float = 0.95, reps: int = 2000, seed: int = 0,
) -> pd.DataFrame:
    """Paired effect sizes of each pair of variants, run by run.

    Runs pair by their ``run`` index (and stratum): the differences d = score_a − score_b.
    ``mean_diff`` is d̄, ``d_z`` Cohen's d_z = d̄ / s_d (s: standard deviation, ddof = 1) and
    ``d_av`` = d̄ / ((s_a + s_b) / 2), d̄ over the average of the two variants' standard
    deviations (Lakens 2013: comparable with an unpaired Cohen's d). The intervals of d̄ and
    d_z resample the pairs (within each stratum). The sign follows a − b whatever the
    direction: with ``steps`` in the grid world a negative d means a is faster.

    Args:
        scores: Run scores (:func:`run_scores`).
        confidence, reps, seed: As :func:`interval_estimates`.

    Returns:
        One row per pair (a before b in order of first appearance): ``a``, ``b``,
        ``mean_diff``, ``mean_diff low``, ``mean_diff high``, ``d_z``, ``d_z low``,
        ``d_z high``, ``d_av``, ``n`` (pairs). d_z and d_av are NaN without variation.

    Raises:
        ValueError: Two variants whose runs differ (they cannot be paired), or fewer than
            two variants.
    """
    strata = _check_scores(scores)
    confidence, reps, seed = _check_bootstrap(confidence, reps, seed)
    variants = _two_variants(scores, "effect sizes need")
    keys = [*strata, "run"]
    indexed = {v: scores[scores.variant == v].set_index(keys)["score"].sort_index()
               for v in variants}
    rows = []
    for a, b in itertools.combinations(variants, 2):
        sa, sb = indexed[a], indexed[b]
        if not sa.index.equals(sb.index):
            only_a = sorted(set(sa.index) - set(sb.index))
            only_b = sorted(set(sb.index) - set(sa.index))
            raise ValueError(f"variants {a!r} and {b!r} have different runs, so they cannot be "
                             f"paired: only in {a!r}: {only_a}, only in {b!r}: {only_b}")
        d = (sa - sb).to_numpy(dtype=float)
        if strata:
            groups = sa.index.droplevel("run")
            samples = [d[groups == g] for g in pd.unique(groups)]
        else:
            samples = [d]
        row = {"a": a, "b": b}
        for name, fn in (("mean_diff", lambda *s, axis=-1: np.mean(
                np.concatenate(s, axis=axis), axis=axis)),
                         ("d_z", lambda *s, axis=-1: _dz(np.concatenate(s, axis=axis),
                                                         axis=axis))):
            row[name] = float(fn(*samples))
            if name == "d_z" and not np.isfinite(row[name]):
                row[f"{name} low"] = row[f"{name} high"] = math.nan
                continue
            low, high = _bootstrap(samples, fn, confidence, reps, _rng(seed, name, a, b))
            row[f"{name} low"], row[f"{name} high"] = float(low), float(high)
        spread = (np.std(sa.to_numpy(), ddof=1) + np.std(sb.to_numpy(), ddof=1)) / 2 \
            if len(d) > 1 else math.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            row["d_av"] = float(np.float64(np.mean(d)) / spread)
        row["n"] = len(d)
        rows.append(row)
    return pd.DataFrame(rows, columns=["a", "b", "mean_diff", "mean_diff low", "mean_diff high",
                                       "d_z", "d_z low", "d_z high", "d_av", "n"])
