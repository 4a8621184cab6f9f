"""Agent-steps per second of several agents on the multi-agent grid, in the compiled joint
loop (:func:`advice.joint_loop.run_joint`) and in the Python runner it replaces
(:func:`experiments.studies.multi_agent.run_independent_learners`), beside the single-agent
grid loop's.

Run as ``advice benchmark --task multi-agent`` (``python -m experiments.benchmarks.multi_agent``):
``--agents`` independent learners (default 3) on :class:`envs.multi_grid.MultiGridVectorEnv`,
``--runs`` runs (default 50), one thread, each agent with the variant's advisors; one
agent-step is one agent's transition (a step of an agent still in its episode). The
single-agent figure is :func:`experiments.benchmarks.timing.time_library` on the same grid,
runs and episodes, one thread, in both tiers (the joint loop runs the generic one).
"""

from __future__ import annotations

import argparse
import functools
import time
from collections.abc import Sequence

from advice import StepSize, one_hot
from envs.multi_grid import MultiGridVectorEnv
from experiments.benchmarks.reference import VARIANTS
from experiments.benchmarks.task_options import parse_task_options
from experiments.benchmarks.timing import ALPHA0, EPSILON, GAMMA, TAU, make_advisors, time_library
from experiments.studies.multi_agent import (
    independent_learners,
    run_independent_learners,
    run_joint_learners,
)

__all__ = ["learners", "time_joint", "time_python", "measure", "format_rows", "main",
           "TARGET_SHARE"]

#: The target: the joint loop's agent-steps per second at least this share of the
#: single-agent loop's.
TARGET_SHARE = 0.5


def learners(variant: str, n_agents: int, runs: int, size: int, seed: int):
    """The vector env and one learner per agent, each with ``variant``'s advisors."""
    venv = MultiGridVectorEnv(num_envs=runs, n_agents=n_agents, size=size)
    advisors = {name: [a for a in make_advisors(variant) if a.method.id != "base"]
                for name in venv.possible_agents}
    agents = independent_learners(
        venv.possible_agents, advisors, n_actions=4, features=one_hot((size, size)),
        runs=runs, seed=seed, gamma=GAMMA, epsilon=EPSILON, alpha=StepSize(ALPHA0, TAU),
    )
    return venv, agents


def _timed(runner, variant, n_agents, runs, episodes, size, seed) -> dict:
    venv, agents = learners(variant, n_agents, runs, size, seed)
    start = time.perf_counter()
    log = runner(venv, agents, episodes)
    seconds = time.perf_counter() - start
    steps = int(log.steps.sum())
    return {"steps": steps, "seconds": seconds, "rate": steps / seconds, "log": log}


def time_joint(variant: str = "base", n_agents: int = 3, runs: int = 50, episodes: int = 100,
               size: int = 20, seed: int = 0, threads: int = 1) -> dict:
    """The joint loop's ``steps`` (agent-steps), ``seconds`` (wall) and ``rate`` on
    ``threads`` threads (1: as the single-agent loop is timed), after a warm-up run of 2 runs
    x 2 episodes (which compiles or loads the loop: the same types)."""
    runner = functools.partial(run_joint_learners, threads=threads)
    _timed(runner, variant, n_agents, 2, 2, size, seed)
    return _timed(runner, variant, n_agents, runs, episodes, size, seed)


def time_python(variant: str = "base", n_agents: int = 3, runs: int = 50, episodes: int = 2,
                size: int = 20, seed: int = 0) -> dict:
    """The Python runner's ``steps``, ``seconds`` and ``rate`` over its first ``episodes``
    (its rate per agent-step hardly depends on the episode), after a warm-up."""
    _timed(run_independent_learners, variant, n_agents, 2, 1, size, seed)
    return _timed(run_independent_learners, variant, n_agents, runs, episodes, size, seed)


def measure(variants: Sequence[str] = ("base", "dynamic-pb-vf"), n_agents: int = 3,
            runs: int = 50, episodes: int = 100, size: int = 20, seed: int = 0,
            python_episodes: int = 2, log=print, joint_threads: int = 0) -> list[dict]:
    """One row per variant: the joint loop's, the Python runner's and the single-agent loop's
    agent-steps per second (one thread; the single-agent loop in both tiers); with
    ``joint_threads`` > 1, the joint loop's on that many threads too (``joint_threaded_rate``,
    wall-clock)."""
    rows = []
    for variant in variants:
        log(f"  {variant}: joint loop ...")
        joint = time_joint(variant, n_agents, runs, episodes, size, seed)
        python = None
        if python_episodes > 0:
            log(f"  {variant}: Python runner ({python_episodes} episodes) ...")
            python = time_python(variant, n_agents, runs, python_episodes, size, seed)
        log(f"  {variant}: single-agent loop ...")
        single = {jit: time_library(variant, runs, episodes, size, seed, threads=1, jit=jit)
                  for jit in ("generic", "specialised")}
        threaded = None
        if joint_threads > 1:
            log(f"  {variant}: joint loop on {joint_threads} threads ...")
            threaded = time_joint(variant, n_agents, runs, episodes, size, seed,
                                  joint_threads)["rate"]
        rows.append({
            "joint_threads": joint_threads, "joint_threaded_rate": threaded,
            "variant": variant, "agents": n_agents, "runs": runs, "episodes": episodes,
            "joint_steps": joint["steps"], "joint_seconds": joint["seconds"],
            "joint_rate": joint["rate"],
            "python_rate": None if python is None else python["rate"],
            "single_generic_rate": single["generic"]["rate"],
            "single_specialised_rate": single["specialised"]["rate"],
        })
    return rows


def format_rows(rows: Sequence[dict]) -> str:
    """The rows as a markdown table, rates in millions of agent-steps per second."""

    def m(x):
        return "n/a" if x is None else f"{x / 1e6:.2f}"

    lines = [
        "| variant | agents x runs x episodes | joint loop (M/s) | Python runner (M/s) | "
        "single-agent generic (M/s) | single-agent specialised (M/s) | joint / single "
        "generic | joint / single specialised |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['agents']} x {r['runs']} x {r['episodes']} | "
            f"{m(r['joint_rate'])} | {m(r['python_rate'])} | {m(r['single_generic_rate'])} | "
            f"{m(r['single_specialised_rate'])} | "
            f"{r['joint_rate'] / r['single_generic_rate']:.2f} | "
            f"{r['joint_rate'] / r['single_specialised_rate']:.2f} |"
        )
    for r in rows:
        if r.get("joint_threaded_rate"):
            lines.append(f"\n{r['variant']}: the joint loop on {r['joint_threads']} threads: "
                         f"{m(r['joint_threaded_rate'])} M agent-steps/s (wall), "
                         f"{r['joint_threaded_rate'] / r['joint_rate']:.2f}x one thread's")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="advice benchmark --task multi-agent",
        description="Agent-steps per second of independent learners on the multi-agent grid: "
        "the compiled joint loop, the Python runner, and the single-agent grid loop, one "
        "thread.",
    )
    parser.add_argument("--task", default="multi-agent", help=argparse.SUPPRESS)
    parser.add_argument("--agents", type=int, default=3, help="agents (default 3)")
    parser.add_argument("--runs", type=int, default=50, help="runs (default 50)")
    parser.add_argument("--episodes", type=int, default=100,
                        help="episodes of the joint and single-agent loops (default 100)")
    parser.add_argument("--size", type=int, default=20, help="side of the grid (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    parser.add_argument("--multi-variants", nargs="+", choices=VARIANTS,
                        default=["base", "dynamic-pb-vf"],
                        help="variants (every agent advised; default base dynamic-pb-vf)")
    parser.add_argument("--python-episodes", type=int, default=2,
                        help="episodes of the timed Python runner (0: not timed; default 2)")
    parser.add_argument("--joint-threads", type=int, default=0,
                        help="also time the joint loop on this many threads (0: not; "
                        "default 0)")
    return parser


def main(argv: Sequence[str] | None = None) -> list[dict]:
    """Command line: parse ``argv`` (the ``advice benchmark`` options it knows), print the
    table and the verdict against the target; return the rows."""
    args = parse_task_options(_parser(), argv)
    print(f"Multi-agent grid {args.size}x{args.size}: {args.agents} agents x {args.runs} runs "
          f"x {args.episodes} episodes, one thread ...")
    rows = measure(args.multi_variants, args.agents, args.runs, args.episodes, args.size,
                   args.seed, args.python_episodes, joint_threads=args.joint_threads)
    print()
    print(format_rows(rows))
    for r in rows:
        share = r["joint_rate"] / r["single_specialised_rate"]
        verdict = "reaches" if share >= TARGET_SHARE else "does NOT reach"
        print(f"{r['variant']}: the joint loop runs at {share:.2f}x the single-agent "
              f"(specialised) loop's agent-steps per second -> {verdict} the "
              f"{TARGET_SHARE}x target")
    return rows


if __name__ == "__main__":
    main()
