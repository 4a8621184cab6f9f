"""Speed of the learning loops: the compiled library against plain Python, grid and cart-pole.

For each variant of the grid world experiment (paper, Fig. 1a), and of the cart-pole
experiment (paper, Table 1) at its best γ, this measures agent-steps per second (one
agent-step = one transition of one run, learnt from) of

* **the library**: the compiled loop of :class:`advice.SarsaAgent` (set up as the studies set
  it up, :mod:`experiments.studies.table_1` for the cart-pole), timed twice: with
  ``threads=1`` and with the default threads (all cores; the loop splits the runs over
  threads, and its results do not depend on how many). Compilation is excluded: a warm-up
  call on a tiny run with the same advisor types comes first, then a fresh agent is timed;
* **a plain baseline**: the *same* agent written as straightforward per-step Python, the
  readable reference of :mod:`experiments.benchmarks.reference` (:class:`PlainSarsa`,
  :class:`PlainCartPoleSarsa`; why they are not straw men is said there).

Their random numbers differ from the library's (xoshiro streams), so the baselines' episode
lengths match the library's in distribution, not bit for bit; the benchmark prints both
agents' mean episode lengths so a reader can see that. Because the baselines are slow they run
on a budget: whole episodes of all runs until at least ``baseline_steps`` agent-steps have been
taken. The library runs the full ``episodes`` (the cart-pole: then more, in blocks of
``episodes``, until it has taken ``min_steps`` agent-steps, as variants whose episodes stay
short would otherwise be timed over a few hundredths of a second).

The whole Table 1's wall time and memory are :mod:`experiments.benchmarks.table_1`'s; the
command line is :mod:`experiments.benchmarks.cli` (``advice benchmark``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Callable, Sequence

import numpy as np

from advice import Advisor, SarsaAgent, StepSize, one_hot
from envs import GridWorldEnv
from experiments.benchmarks.reference import (
    ALPHA0,
    BETA,
    CART_POLE_VARIANTS,
    EPSILON,
    GAMMA,
    TAU,
    VARIANTS,
    C,
    PlainCartPoleSarsa,
    PlainSarsa,
)
from experiments.studies.table_1 import CartPoleConfig, cart_pole_agent

__all__ = [
    "CART_POLE_TARGET_SPEEDUP",
    "FIGURE_VARIANTS",
    "TARGET_SPEEDUP",
    "VARIANTS",
    "best_gammas",
    "cart_pole_library_agent",
    "format_cart_pole_table",
    "format_table",
    "library_agent",
    "make_advisors",
    "run_benchmark",
    "run_cart_pole_benchmark",
    "sanity_check",
    "time_baseline",
    "time_cart_pole_baseline",
    "time_cart_pole_library",
    "time_figure",
    "time_library",
]

#: The variants of the Figure 1a reproduction.
FIGURE_VARIANTS = ("base", "non-pb-advice", "dynamic-pb-vf", "static-pb")
#: The speed-up the compiled loop is meant to reach on the grid's dynamic PB VF advice.
TARGET_SPEEDUP = 10.0
#: The speed-up the compiled loop is meant to reach on the cart-pole's dynamic PB VF advice.
CART_POLE_TARGET_SPEEDUP = 25.0
#: Baseline/base ratio of mean episode lengths under which dynamic advice counts as "far below".
FAR_BELOW = 0.5

_SIGNAL = "grid/right-down-v0"
_POTENTIAL = "grid/x-plus-y-v0"


# -- the grid world ----------------------------------------------------------------------------
def make_advisors(variant: str) -> list[Advisor]:
    """The library's advisors of a grid variant (paper settings: c = 1, β = 0.1).

    Args:
        variant: One of :data:`VARIANTS`.

    Returns:
        A fresh list of advisors for :class:`advice.SarsaAgent`.

    Raises:
        ValueError: If the variant is unknown.
    """
    if variant == "base":
        return [Advisor("base")]
    if variant == "non-pb-advice":
        return [Advisor("non-pb-advice", signal=_SIGNAL, c=C)]
    if variant == "dynamic-pb-vf":
        return [Advisor("dynamic-pb-vf", signal=_SIGNAL, c=C, beta=BETA)]
    if variant == "static-pb":
        return [Advisor("static-pb", potential=_POTENTIAL)]
    if variant == "myopic-pb":
        return [Advisor("myopic-pb", signal=_SIGNAL, c=C)]
    raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")


@contextlib.contextmanager
def tier(jit: str):
    """Agents built inside run the compiled step of tier ``jit`` (``ADVICE_JIT``, see
    :mod:`advice.tiers`): the speed of long runs is the specialised step's."""
    before = os.environ.get("ADVICE_JIT")
    os.environ["ADVICE_JIT"] = jit
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("ADVICE_JIT", None)
        else:
            os.environ["ADVICE_JIT"] = before


def _compiled_count(agent, env) -> int:
    """Signatures numba has compiled of the agent's ``run_episodes`` (of its tier)."""
    if agent.jit == "generic":
        module = agent._generic(env.kernel())._module
        return sum(len(getattr(module, name).signatures) for name in dir(module)
                   if name.startswith("run_episodes"))
    return len(agent.specialised_step(env).run_episodes.signatures)


def library_agent(
    variant: str, runs: int, size: int, seed: int, threads: int | None = None
) -> SarsaAgent:
    """The library's agent of a grid variant (:func:`make_advisors`), ``runs`` runs."""
    return SarsaAgent(
        4, one_hot((size, size)), make_advisors(variant), runs=runs, gamma=GAMMA,
        epsilon=EPSILON, alpha=StepSize(ALPHA0, TAU), threads=threads, seed=seed,
    )


def _warm_up(variant: str, size: int) -> None:
    """Compile the library loop for ``variant`` on a tiny run (2 runs x 2 episodes).

    The loop writes into full (runs, episodes) output arrays at an episode offset, so the
    tiny run's arrays have the layout of the timed run's and compile the specialisation the
    timed run uses.
    """
    library_agent(variant, 2, size, 0).run(
        GridWorldEnv(size=size, max_steps=50), 2, progress=False
    )


def time_library(
    variant: str,
    runs: int = 50,
    episodes: int = 100,
    size: int = 20,
    seed: int = 0,
    threads: int | None = None,
    jit: str = "specialised",
) -> dict:
    """Time the compiled loop on one variant, after a warm-up call.

    Args:
        variant: One of :data:`VARIANTS`.
        runs: Runs of the timed agent.
        episodes: Episodes of the timed agent.
        size: Side of the grid.
        seed: Root seed of the timed agent.
        threads: Threads of the loop (default: all cores, or ``ADVICE_THREADS``).
        jit: The tier of compiled step timed (:mod:`advice.tiers`; ``specialised``, the
            step of long runs, or ``generic``).

    Returns:
        ``steps`` (agent-steps), ``seconds``, ``rate`` (agent-steps/s), ``threads`` (used),
        ``lengths`` (the (runs, episodes) episode lengths) and ``compiled`` (whether numba
        compiled anything during the timed call, which would make the rate too low).
    """
    with tier(jit):
        _warm_up(variant, size)
        agent = library_agent(variant, runs, size, seed, threads)
    env = GridWorldEnv(size=size)
    n_signatures = _compiled_count(agent, env)
    start = time.perf_counter()
    log = agent.run(env, episodes, progress=False)
    seconds = time.perf_counter() - start
    steps = int(log.steps.sum())
    return {
        "steps": steps,
        "seconds": seconds,
        "rate": steps / seconds,
        "threads": agent.threads,
        "lengths": log.steps,
        "compiled": _compiled_count(agent, env) != n_signatures,
    }


def _time_plain(agent, min_steps: int) -> dict:
    """Time ``agent.run(min_steps=min_steps)`` of a plain Python learner of
    :mod:`experiments.benchmarks.reference`: ``steps``, ``seconds``, ``rate``, ``lengths``."""
    start = time.perf_counter()
    lengths = agent.run(min_steps=min_steps)
    seconds = time.perf_counter() - start
    steps = int(lengths.sum())
    return {"steps": steps, "seconds": seconds, "rate": steps / seconds, "lengths": lengths}


def time_baseline(
    variant: str, runs: int = 50, min_steps: int = 200_000, size: int = 20, seed: int = 0
) -> dict:
    """Time the plain baseline on one variant, on a budget of agent-steps.

    Args:
        variant: One of :data:`VARIANTS`.
        runs: Runs of the baseline agent.
        min_steps: Whole episodes of all runs are played until this many agent-steps.
        size: Side of the grid.
        seed: Root seed.

    Returns:
        ``steps``, ``seconds``, ``rate`` and ``lengths`` ((runs, episodes played)).
    """
    return _time_plain(PlainSarsa(variant, runs=runs, size=size, seed=seed), min_steps)


def time_figure(
    runs: int = 50,
    episodes: int = 100,
    size: int = 20,
    seed: int = 0,
    variants: Sequence[str] = FIGURE_VARIANTS,
) -> dict:
    """Wall time of the Figure 1a reproduction's learning with the library loop.

    Compilation is included: whatever the process has not compiled yet (or loaded from numba's
    on-disk cache) is compiled on the way, so call this before anything else runs the loop.

    Args:
        runs: Runs per variant (the paper: 50).
        episodes: Episodes per run (the paper: 100).
        size: Side of the grid.
        seed: Root seed of each variant's agent.
        variants: The variants learnt (default: base, non-PB advice, dynamic PB VF, static PB).

    Returns:
        ``seconds`` (total wall time), of which ``compile_seconds`` went to a warm-up call per
        variant (compilation, on a tiny run) and ``learn_seconds`` to the learning itself;
        ``steps`` (agent-steps of all variants), ``variants`` and ``mean_steps`` (each
        variant's mean episode length).
    """
    compile_seconds = learn_seconds = 0.0
    steps = 0
    means = {}
    for variant in variants:
        start = time.perf_counter()
        _warm_up(variant, size)
        compile_seconds += time.perf_counter() - start
        start = time.perf_counter()
        log = library_agent(variant, runs, size, seed).run(
            GridWorldEnv(size=size), episodes, progress=False
        )
        learn_seconds += time.perf_counter() - start
        steps += int(log.steps.sum())
        means[variant] = float(log.steps.mean())
    return {
        "seconds": compile_seconds + learn_seconds,
        "compile_seconds": compile_seconds,
        "learn_seconds": learn_seconds,
        "steps": steps,
        "variants": list(variants),
        "mean_steps": means,
    }


def run_benchmark(
    variants: Sequence[str] = VARIANTS,
    runs: int = 50,
    episodes: int = 100,
    baseline_steps: int = 200_000,
    size: int = 20,
    seed: int = 0,
    threads: int | None = None,
    log: Callable[[str], None] | None = None,
    jit: str = "specialised",
) -> list[dict]:
    """Time the library loop (1 thread and ``threads``) and the plain baseline on each variant.

    Args:
        variants: Variants to time (:data:`VARIANTS`).
        runs: Runs of both agents (the paper: 50).
        episodes: Episodes of the timed library agent.
        baseline_steps: Agent-step budget of the baseline (whole episodes of all runs).
        size: Side of the grid (the paper: 20).
        seed: Root seed of both agents.
        threads: Threads of the multi-threaded library timing (default: all cores).
        log: Called with a progress line after each variant (e.g. ``print``).
        jit: The tier timed as "the library" (``specialised``, the one long runs use; the
            generic step is timed beside it in every case, ``generic_1_rate``).

    Returns:
        One row per variant: ``variant``; ``library_steps``; ``library_1_rate`` and
        ``library_n_rate`` (agent-steps/s with 1 and ``threads`` threads), ``threads`` (the
        number used), ``library_1_seconds``, ``library_n_seconds``, ``library_compiled``,
        ``identical`` (both timings learnt the same episode lengths, as they must);
        ``baseline_steps``, ``baseline_seconds``, ``baseline_rate``, ``baseline_episodes``;
        ``speedup_1`` and ``speedup_n`` (library over baseline rate); ``baseline_mean_steps``
        and ``library_mean_steps``, both agents' mean episode length over the baseline's
        episodes (the library's over the same episode indices, or all of its own if it ran
        fewer), with ``baseline_se_steps`` and ``library_se_steps`` their standard errors
        over runs; ``library_mean_steps_all`` over all the library's episodes.
    """
    rows = []
    for variant in variants:
        one = time_library(variant, runs, episodes, size, seed, threads=1, jit=jit)
        lib = time_library(variant, runs, episodes, size, seed, threads=threads, jit=jit)
        generic = time_library(variant, runs, episodes, size, seed, threads=1, jit="generic")
        base = time_baseline(variant, runs=runs, min_steps=baseline_steps, size=size, seed=seed)
        k = base["lengths"].shape[1]
        row = {
            "variant": variant,
            "generic_1_rate": generic["rate"],
            "threads": lib["threads"],
            "library_steps": lib["steps"],
            "library_1_seconds": one["seconds"],
            "library_n_seconds": lib["seconds"],
            "library_1_rate": one["rate"],
            "library_n_rate": lib["rate"],
            "library_compiled": one["compiled"] or lib["compiled"],
            "identical": bool(np.array_equal(one["lengths"], lib["lengths"])
                              and np.array_equal(one["lengths"], generic["lengths"])),
            "baseline_steps": base["steps"],
            "baseline_seconds": base["seconds"],
            "baseline_rate": base["rate"],
            "baseline_episodes": k,
            "speedup_1": one["rate"] / base["rate"],
            "speedup_n": lib["rate"] / base["rate"],
            "baseline_mean_steps": float(base["lengths"].mean()),
            "baseline_se_steps": _se_over_runs(base["lengths"]),
            "library_mean_steps": float(lib["lengths"][:, :k].mean()),
            "library_se_steps": _se_over_runs(lib["lengths"][:, :k]),
            "library_mean_steps_all": float(lib["lengths"].mean()),
            "_baseline_lengths": base["lengths"],
            "_library_lengths": lib["lengths"],
        }
        rows.append(row)
        if log is not None:
            log(
                f"  {variant}: library {row['library_1_rate']:,.0f} steps/s (1 thread), "
                f"{row['library_n_rate']:,.0f} steps/s ({row['threads']} threads) over "
                f"{row['library_steps']:,} steps; baseline {row['baseline_rate']:,.0f} steps/s "
                f"({row['baseline_steps']:,} steps, {k} episode{'s' if k > 1 else ''})"
            )
    return rows


def _se_over_runs(lengths: np.ndarray) -> float:
    """Standard error of the mean episode length, over the runs' own means."""
    means = lengths.mean(axis=1)
    return float(means.std(ddof=1) / np.sqrt(means.size)) if means.size > 1 else float("nan")


def sanity_check(rows: Sequence[dict]) -> dict | None:
    """Do both agents find dynamic PB VF advice far faster than no advice?

    Compares mean episode lengths over the first ``k`` episodes, ``k`` the fewer episodes the
    baseline played on either variant, for the baseline and the library alike.

    Args:
        rows: Rows of :func:`run_benchmark`.

    Returns:
        None if ``base`` or ``dynamic-pb-vf`` was not timed; else ``episodes`` (k),
        ``baseline`` and ``library`` (each: ``{"base": mean, "dynamic-pb-vf": mean}``) and
        ``ok``: dynamic's mean is below :data:`FAR_BELOW` times base's for both agents.
    """
    by_name = {row["variant"]: row for row in rows}
    if "base" not in by_name or "dynamic-pb-vf" not in by_name:
        return None
    k = min(by_name[v]["_baseline_lengths"].shape[1] for v in ("base", "dynamic-pb-vf"))
    out: dict = {"episodes": k}
    for agent, key in (("baseline", "_baseline_lengths"), ("library", "_library_lengths")):
        out[agent] = {v: float(by_name[v][key][:, :k].mean()) for v in ("base", "dynamic-pb-vf")}
    out["ok"] = all(
        out[agent]["dynamic-pb-vf"] < FAR_BELOW * out[agent]["base"]
        for agent in ("baseline", "library")
    )
    return out


def _fmt_se(se: float) -> str:
    return f"{se:.0f}" if se >= 10 else f"{se:.1f}"


def format_table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table: rates (agent-steps/s), speed-ups, mean episode lengths."""
    n = rows[0]["threads"] if rows else "N"
    lines = [
        f"| variant | library 1 thread | library {n} threads | generic step, 1 thread "
        f"| baseline | speed-up 1 thread | speed-up {n} threads "
        "| mean steps/episode ± SE over runs: baseline / library, same episodes |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in rows:
        k = row["baseline_episodes"]
        episodes = "episode 1" if k == 1 else f"episodes 1-{k}"
        lines.append(
            f"| {row['variant']} | {row['library_1_rate']:,.0f} | {row['library_n_rate']:,.0f} "
            f"| {row['generic_1_rate']:,.0f} "
            f"| {row['baseline_rate']:,.0f} | {row['speedup_1']:.1f}x | {row['speedup_n']:.1f}x "
            f"| {row['baseline_mean_steps']:.0f} "
            f"± {_fmt_se(row['baseline_se_steps'])} / {row['library_mean_steps']:.0f} "
            f"± {_fmt_se(row['library_se_steps'])} ({episodes}) |"
        )
    return "\n".join(lines)


# -- the cart-pole ----------------------------------------------------------------------------
def best_gammas(config: CartPoleConfig | None = None) -> dict[str, float]:
    """Each variant's best γ in ``config`` (the paper's: base 0.8, dynamic 0.4, others 0.99)."""
    config = config or CartPoleConfig()
    return dict(zip(config.variants, config.best_gammas, strict=True))


def cart_pole_library_agent(
    config: CartPoleConfig, variant: str, gamma: float, runs: int, threads: int | None
) -> SarsaAgent:
    """The library's agent of :func:`experiments.studies.table_1.run_cart_pole_task`, ``runs``
    runs (:func:`experiments.studies.table_1.cart_pole_agent`)."""
    return cart_pole_agent(config, variant, gamma, runs, threads)


def _cart_pole_warm_up(config: CartPoleConfig, variant: str, gamma: float) -> None:
    """Compile the library loop for ``variant`` on a tiny run (2 runs x 2 episodes)."""
    tiny = dataclasses.replace(config, max_steps=50)
    cart_pole_library_agent(config, variant, gamma, 2, 1).run(tiny.env(), 2, progress=False)


def time_cart_pole_library(
    variant: str,
    gamma: float | None = None,
    runs: int = 50,
    episodes: int = 20,
    min_steps: int = 500_000,
    max_episodes: int = 200,
    threads: int | None = None,
    config: CartPoleConfig | None = None,
    jit: str = "specialised",
) -> dict:
    """Time the compiled loop on one cart-pole variant, after a warm-up call (``jit``: the
    tier timed, as :func:`time_library`).

    Args:
        variant: One of :data:`experiments.benchmarks.reference.CART_POLE_VARIANTS`.
        gamma: Discount (default: the variant's best γ in ``config``).
        runs: Runs of the timed agent.
        episodes: Episodes per call of the loop: at least this many are timed.
        min_steps: Further calls of ``episodes`` episodes until this many agent-steps.
        max_episodes: ... but no more episodes than this.
        threads: Threads of the loop (default: all cores, or ``ADVICE_THREADS``).
        config: The experiment's settings (default :class:`CartPoleConfig`).

    Returns:
        ``steps`` (agent-steps), ``seconds``, ``rate`` (agent-steps/s), ``threads`` (used),
        ``lengths`` ((runs, episodes played)) and ``compiled`` (whether numba compiled anything
        during the timed calls, which would make the rate too low).
    """
    config = config or CartPoleConfig()
    gamma = best_gammas(config)[variant] if gamma is None else float(gamma)
    with tier(jit):
        _cart_pole_warm_up(config, variant, gamma)
        agent = cart_pole_library_agent(config, variant, gamma, runs, threads)
    env = config.env()
    n_signatures = _compiled_count(agent, env)
    blocks = []
    steps = played = 0
    start = time.perf_counter()
    while True:
        n = min(episodes, max_episodes - played)
        log = agent.run(env, n, progress=False)
        blocks.append(log.steps)
        steps += int(log.steps.sum())
        played += n
        if steps >= min_steps or played >= max_episodes:
            break
    seconds = time.perf_counter() - start
    return {
        "steps": steps,
        "seconds": seconds,
        "rate": steps / seconds,
        "threads": agent.threads,
        "lengths": np.concatenate(blocks, axis=1),
        "compiled": _compiled_count(agent, env) != n_signatures,
    }


def time_cart_pole_baseline(
    variant: str,
    gamma: float | None = None,
    runs: int = 50,
    min_steps: int = 100_000,
    config: CartPoleConfig | None = None,
) -> dict:
    """Time the plain baseline on one cart-pole variant, on a budget of agent-steps.

    Args:
        variant: One of :data:`experiments.benchmarks.reference.CART_POLE_VARIANTS`.
        gamma: Discount (default: the variant's best γ in ``config``).
        runs: Runs of the baseline agent.
        min_steps: Whole episodes are played, episode by episode, until this many agent-steps.
        config: The experiment's settings (default :class:`CartPoleConfig`).

    Returns:
        ``steps``, ``seconds``, ``rate`` and ``lengths`` ((runs, episodes begun), 0 for the
        episodes of the last column not played).
    """
    config = config or CartPoleConfig()
    gamma = best_gammas(config)[variant] if gamma is None else float(gamma)
    return _time_plain(PlainCartPoleSarsa(variant, gamma, runs=runs, config=config), min_steps)


def run_cart_pole_benchmark(
    variants: Sequence[str] = CART_POLE_VARIANTS,
    runs: int = 50,
    episodes: int = 20,
    min_steps: int = 500_000,
    baseline_steps: int = 100_000,
    threads: int | None = None,
    config: CartPoleConfig | None = None,
    log: Callable[[str], None] | None = None,
    jit: str = "specialised",
) -> list[dict]:
    """Time the library loop (1 thread and ``threads``) and the plain baseline on each variant.

    Each variant runs at its best γ in ``config`` (the paper's).

    Args:
        variants: Variants to time.
        runs: Runs of both agents (the paper: 50).
        episodes: Episodes per library call (:func:`time_cart_pole_library`).
        min_steps: Agent-steps the library is timed on at least, if it can within
            ``max(200, 10 * episodes)`` episodes.
        baseline_steps: Agent-step budget of the baseline (whole episodes).
        threads: Threads of the multi-threaded library timing (default: all cores).
        config: The experiment's settings (default :class:`CartPoleConfig`); its ``runs``
            is replaced by ``runs``.
        log: Called with a progress line after each variant (e.g. ``print``).
        jit: The tier timed as "the library" (as :func:`run_benchmark` takes it).

    Returns:
        One row per variant: ``variant``, ``gamma``; ``library_1_rate`` and
        ``library_n_rate`` (agent-steps/s with 1 and ``threads`` threads), ``threads`` (the
        number used), ``library_steps``, ``library_episodes``, ``library_1_seconds``,
        ``library_n_seconds``, ``library_compiled``, ``identical`` (both timings learnt the
        same episode lengths, as they must); ``baseline_rate``, ``baseline_steps``,
        ``baseline_seconds``, ``baseline_episodes`` (episodes played, all runs);
        ``speedup_1`` and ``speedup_n`` (library over baseline rate); ``baseline_mean_steps``
        and ``library_mean_steps``, both agents' mean episode length over the (run, episode)
        pairs the baseline played.
    """
    config = dataclasses.replace(config or CartPoleConfig(), runs=runs)
    gammas = best_gammas(config)
    rows = []
    for variant in variants:
        gamma = gammas[variant]
        kwargs = dict(
            runs=runs, episodes=episodes, min_steps=min_steps,
            max_episodes=max(200, 10 * episodes), config=config,
        )
        one = time_cart_pole_library(variant, gamma, threads=1, jit=jit, **kwargs)
        many = time_cart_pole_library(variant, gamma, threads=threads, jit=jit, **kwargs)
        generic = time_cart_pole_library(variant, gamma, threads=1, jit="generic", **kwargs)
        base = time_cart_pole_baseline(
            variant, gamma, runs=runs, min_steps=baseline_steps, config=config
        )
        played = base["lengths"] > 0
        k = base["lengths"].shape[1]
        library_lengths = one["lengths"][:, :k]
        same = played[:, : library_lengths.shape[1]]
        row = {
            "variant": variant,
            "gamma": gamma,
            "threads": many["threads"],
            "library_1_rate": one["rate"],
            "library_n_rate": many["rate"],
            "generic_1_rate": generic["rate"],
            "library_1_seconds": one["seconds"],
            "library_n_seconds": many["seconds"],
            "library_steps": one["steps"],
            "library_episodes": one["lengths"].shape[1],
            "library_compiled": one["compiled"] or many["compiled"],
            "identical": bool(np.array_equal(one["lengths"], many["lengths"])
                              and np.array_equal(one["lengths"], generic["lengths"])),
            "baseline_rate": base["rate"],
            "baseline_steps": base["steps"],
            "baseline_seconds": base["seconds"],
            "baseline_episodes": int(played.sum()),
            "speedup_1": one["rate"] / base["rate"],
            "speedup_n": many["rate"] / base["rate"],
            "baseline_mean_steps": float(base["lengths"][played].mean()),
            "library_mean_steps": float(library_lengths[same].mean()),
        }
        rows.append(row)
        if log is not None:
            log(
                f"  {variant} (γ = {gamma:g}): library {row['library_1_rate']:,.0f} steps/s "
                f"(1 thread), {row['library_n_rate']:,.0f} steps/s ({row['threads']} threads) "
                f"over {row['library_steps']:,} steps, {row['library_episodes']} episodes; "
                f"baseline {row['baseline_rate']:,.0f} steps/s ({row['baseline_steps']:,} "
                f"steps, {_episodes(row['baseline_episodes'])})"
            )
    return rows


def _episodes(n: int) -> str:
    return f"{n} episode" if n == 1 else f"{n} episodes"


def format_cart_pole_table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table: rates, speed-ups and both agents' mean episode lengths."""
    n = rows[0]["threads"] if rows else "N"
    lines = [
        f"| variant | γ | library 1 thread | library {n} threads | generic step, 1 thread "
        f"| baseline | speed-up 1 thread | speed-up {n} threads "
        "| mean steps/episode: baseline / library, same episodes |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['variant']} | {row['gamma']:g} | {row['library_1_rate']:,.0f} "
            f"| {row['library_n_rate']:,.0f} | {row['generic_1_rate']:,.0f} "
            f"| {row['baseline_rate']:,.0f} "
            f"| {row['speedup_1']:.1f}x | {row['speedup_n']:.1f}x "
            f"| {row['baseline_mean_steps']:.0f} / {row['library_mean_steps']:.0f} "
            f"({_episodes(row['baseline_episodes'])}) |"
        )
    return "\n".join(lines)


