"""Behboudian et al.'s invariance study on the 20 × 20 grid (``invariance-grid``).

Every method under good advice (the paper's right/down, ``grid/right-down-v0``) and bad
advice (its mirror left/up, ``grid/left-up-v0``, which pays forever in the top-left corner);
the methods, overrides, runner and report are the counterexample's
(:mod:`experiments.studies.counterexample`). A run counts as successful when none of its last
10 episodes was cut off.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import pandas as pd

from advice import StepSize, one_hot
from advice.features import FeatureKernel
from advice.validation import check_int, check_number
from envs import GridWorldEnv
from experiments.resources import Footprint, grid_learner
from experiments.studies.counterexample import (
    INVARIANCE_VARIANTS,
    check_common,
    report_invariance,
    run_invariance,
)

__all__ = ["GridInvarianceConfig", "report_invariance_grid", "reproduce_invariance_grid",
           "run_invariance_grid"]


@dataclass(frozen=True)
class GridInvarianceConfig:
    """Behboudian et al.'s invariance study on the 20 × 20 grid, under good and bad advice."""

    runs: int = 20
    """Independent runs per task (Behboudian et al.: 20)."""
    episodes: int = 100
    """Episodes per run (the paper's Figure 1a: 100; Behboudian et al.: 400)."""
    size: int = 20
    """Side of the grid (20)."""
    max_steps: int = 10000
    """Steps after which an episode is cut off (10000)."""
    goal_reward: float = 1.0
    """Reward for entering the goal (the paper's grid: 1; Behboudian et al.'s: 100)."""
    gamma: float = 0.99
    """Discount γ (0.99)."""
    epsilon: float = 0.1
    """Initial ε; it falls linearly to epsilon_final over the episodes."""
    epsilon_final: float = 0.1
    """ε in the last episode (0.1: constant ε, as the paper and Behboudian et al.)."""
    alpha: float = 0.05
    """Initial step size α_0 of Q (0.05)."""
    tau: float = 0.999
    """Decay of α per episode, α_e = α_0 τ^e (the paper: 0.999; Behboudian et al.: 1)."""
    beta: float = 0.2
    """Step size β of Φ (the paper: 0.1; 0.2 here so that β ≠ α)."""
    c: float = 1.0
    """Scale of the advice (1)."""
    xi_episodes: int = 50
    """PIES: episodes over which ξ falls from 1 to 0."""
    variants: tuple[str, ...] = INVARIANCE_VARIANTS
    """Methods to compare."""
    overrides: tuple[str, ...] = ()
    """Per-method parameters, like "pies: alpha=0.05 beta=0.5 xi_episodes=100" (fields alpha,
    beta, xi_episodes; "ADVICE/VARIANT: ..." for one advice)."""
    seed: int = 0
    """Root seed; run i of every task uses the i-th spawned SeedSequence."""

    #: The advice signal of each advice: the paper's right/down, and its mirror left/up.
    ADVICE: ClassVar[dict[str, str]] = {"bad": "grid/left-up-v0", "good": "grid/right-down-v0"}

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, self.episodes, (grid_learner(self.size),),
                         tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_int("size", self.size, low=2)
        check_number("goal_reward", self.goal_reward)
        check_number("tau", self.tau, 0.0, 1.0, low_open=True)
        check_common(self)

    def env(self) -> GridWorldEnv:
        """The grid of this config."""
        return GridWorldEnv(size=self.size, max_steps=self.max_steps,
                            goal_reward=self.goal_reward)

    def features(self) -> FeatureKernel:
        """One feature per cell."""
        return one_hot((self.size, self.size))

    def step_size(self, alpha: float) -> StepSize:
        """Q's step size: α_0 = ``alpha`` decaying by τ per episode (constant if τ = 1)."""
        return StepSize(alpha, self.tau, "episode",
                        "exponential" if self.tau < 1 else "constant")


def run_invariance_grid(
    config: GridInvarianceConfig | None = None,
    out: str | Path = "results/invariance-grid",
    progress=None,
) -> None:
    """Run (or resume) the grid's records: every method under both advices."""
    run_invariance(config or GridInvarianceConfig(), out, "invariance-grid")


def report_invariance_grid(config: GridInvarianceConfig | None = None,
                           out: str | Path = "results/invariance-grid") -> pd.DataFrame:
    """Write the grid study's summary and figures from its records."""
    config = config or GridInvarianceConfig()
    last = config.episodes - 10

    def reached(sub):
        tail = sub[sub.episode >= last].groupby("run").steps.max()
        return (tail < config.max_steps).sum()

    return report_invariance(
        config, out, "invariance-grid",
        f"Grid world {config.size}x{config.size} under good and bad advice: steps per episode",
        "reaching the goal in the last 10 episodes", reached)


def reproduce_invariance_grid(
    config: GridInvarianceConfig | None = None,
    out: str | Path = "results/invariance-grid",
    progress=None,
) -> pd.DataFrame:
    """The invariance study on the grid: every method under good and bad advice.

    Returns:
        As :func:`experiments.studies.counterexample.reproduce_counterexample`; a run counts
        as successful when none of its last 10 episodes was cut off.
    """
    config = config or GridInvarianceConfig()
    run_invariance_grid(config, out, progress)
    return report_invariance_grid(config, out)
