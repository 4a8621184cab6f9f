"""The paper's grid-world experiment (Harutyunyan et al. 2015, Figure 1a): ``figure-1a``.

Every variant is run with the same per-run seeds (``SeedSequence(seed).spawn(runs)``), so the
paired tests compare runs that share their random streams at the start. One record per variant
(its method id); :func:`report_figure_1a` writes the tables, tests, findings and figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from advice import Advisor, SarsaAgent, StepSize, one_hot
from advice.advisor import check_advisor_parameter, variant_advisors
from advice.schedules import EVERY, FORMS
from advice.validation import check_choice, check_int, check_number
from envs import GridWorldEnv
from experiments.config import check_bounds, check_methods, check_plugin, plugin_params
from experiments.labels import method_labels, relabel
from experiments.plots import plot_learning_curves
from experiments.resources import Footprint, grid_learner
from experiments.statistics import findings, paired_tests, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, format_tests, to_markdown

__all__ = [
    "GridFigureConfig",
    "grid_advisors",
    "labels",
    "report_figure_1a",
    "reproduce_figure_1a",
    "run_figure_1a",
    "run_grid_variant",
]


@dataclass(frozen=True)
class GridFigureConfig:
    """The paper's grid-world experiment (Figure 1a) and its parameters."""

    runs: int = 50
    """Independent runs per variant (the paper: 50)."""
    episodes: int = 100
    """Episodes per run (the paper: 100)."""
    size: int = 20
    """Side of the grid (the paper: 20)."""
    max_steps: int = 10000
    """Steps after which an episode is cut off (the paper: 10000)."""
    gamma: float = 0.99
    """Discount γ (the paper: 0.99)."""
    epsilon: float = 0.1
    """ε of ε-greedy selection (the paper: 0.1)."""
    alpha: float = 0.05
    """Initial step size α_0 of Q (the paper: 0.05)."""
    tau: float = 0.999
    """Decay of α: α_e = α_0 τ^e per episode (the paper: 0.999)."""
    alpha_every: str = "episode"
    """When α decays: "episode" (default reading) or "step"."""
    alpha_form: str = "exponential"
    """α decay: "exponential" α ← τα, "literal" α_{t+1} = τ^t α_t, or "constant"."""
    beta: float = 0.1
    """Step size β of the advice value function Φ (the paper: 0.1)."""
    c: float = 1.0
    """Scale c of the advice R†(s, right) = R†(s, down) = c (the paper: 1)."""
    nu: float = 1.0
    """Φ's discount is γ^Φ = νγ (the paper: ν = 1)."""
    xi_episodes: int = 50
    """PIES only: episodes over which its advice weight ξ falls from 1 to 0."""
    static_scale: float = 1.0 / 38.0
    """Static potential Φ(x, y) = scale (x + y); 1/38 makes Φ(goal) = 1 on the 20 x 20 grid."""
    variants: tuple[str, ...] = ("base", "non-pb-advice", "dynamic-pb-vf", "static-pb")
    """Shaping methods to compare, any registered (the paper's Figure 1a plus static PB)."""
    signal: str = "grid/right-down-v0"
    """Advice signal of the methods that read one, any registered (the paper's right/down)."""
    potential: str = "grid/x-plus-y-v0"
    """State potential of the methods that read one (static PB), any registered."""
    method_params: tuple[str, ...] = ()
    """Parameters of the variants' methods, "ID:KEY=VALUE" items ("pies:phi_epsilon=0.05"; a
    list's items joined by ";"), for any registered method."""
    combination: str = "sum"
    """How a variant's advisors combine: any registered combination rule (advice.combinations)."""
    seed: int = 0
    """Root seed; run i of every variant uses the i-th spawned SeedSequence."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, self.episodes, (grid_learner(self.size),),
                         tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_int("runs", self.runs, low=1)
        check_int("episodes", self.episodes, low=1)
        check_int("size", self.size, low=2)
        check_int("max_steps", self.max_steps, low=1)
        check_number("gamma", self.gamma, 0.0, 1.0)
        check_number("epsilon", self.epsilon, 0.0, 1.0)
        check_number("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_number("tau", self.tau, 0.0, 1.0, low_open=True)
        check_advisor_parameter("beta", self.beta)
        check_advisor_parameter("c", self.c)
        check_advisor_parameter("nu", self.nu)
        check_number("static_scale", self.static_scale)
        check_int("xi_episodes", self.xi_episodes, low=1)
        check_int("seed", self.seed, low=0)
        check_choice("alpha_every", self.alpha_every, EVERY)
        check_choice("alpha_form", self.alpha_form, FORMS)
        object.__setattr__(self, "variants", check_methods("variants", self.variants))
        check_plugin("signal", self.signal, "signal")
        check_plugin("potential", self.potential, "potential")
        object.__setattr__(self, "method_params", tuple(self.method_params))
        plugin_params("method_params", self.method_params, ("method",))
        check_plugin("combination", self.combination, "combination rule")
        check_bounds(self)


def labels(config: GridFigureConfig) -> dict[str, str]:
    """The variants' labels: the methods' own, static PB's with its potential at its scale."""
    return method_labels(config.variants, config)


def grid_advisors(variant: str, config: GridFigureConfig) -> list[Advisor]:
    """The advisors of one variant: the config's signal (the paper's right/down), or its
    potential for a method that reads one (static PB: x + y, scaled by ``static_scale``)."""
    return variant_advisors(
        variant, config.signal, config.potential, config.static_scale,
        config.xi_episodes, c=config.c, beta=config.beta, nu=config.nu,
        method_params=plugin_params("method_params", config.method_params, ("method",)).get(
            variant),
    )


def run_grid_variant(variant: str, config: GridFigureConfig, progress=None) -> pd.DataFrame:
    """Run one variant for all runs; the tidy per-run, per-episode frame (``variant``: its id)."""
    env = GridWorldEnv(size=config.size, max_steps=config.max_steps)
    agent = SarsaAgent(
        n_actions=int(env.action_space.n),
        features=one_hot((config.size, config.size)),
        advisors=grid_advisors(variant, config),
        runs=config.runs,
        gamma=config.gamma,
        epsilon=config.epsilon,
        alpha=StepSize(config.alpha, config.tau, config.alpha_every, config.alpha_form),
        seed=np.random.SeedSequence(config.seed).spawn(config.runs),
        combination=config.combination,
    )
    log = agent.run(env, config.episodes, progress=progress)
    return log.to_frame(variant=variant)


def _store(config: GridFigureConfig, out) -> ResultStore:
    return ResultStore(out, config, experiment="figure-1a", tasks=config.variants)


def run_figure_1a(
    config: GridFigureConfig | None = None,
    out: str | Path = "results/figure-1a",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) the records of Figure 1a in ``out``: one per variant.

    Variants whose record is already in ``out`` (same config) are not run again.

    Returns:
        The tidy frame of all variants (columns variant, run, episode, steps, return, shaping).
    """
    config = config or GridFigureConfig()
    store = _store(config, out)
    for variant in config.variants:
        if not store.has(variant):
            store.save(variant, run_grid_variant(variant, config, progress=progress))
    return store.load_all(config.variants)


def report_figure_1a(config: GridFigureConfig | None = None,
                     out: str | Path = "results/figure-1a") -> str:
    """Write Figure 1a's files from its records in ``out``: ``episodes.csv`` (the records),
    ``summary.csv``, ``tests.csv``, ``summary.md`` (tables, paired tests, the paper's findings)
    and ``figure-1a.png``.

    Returns:
        The markdown summary.
    """
    config = config or GridFigureConfig()
    frame = _store(config, out).load_all(config.variants)
    out = Path(out)
    names = labels(config)
    atomic_write_text(out / "episodes.csv", frame.to_csv(index=False))
    shown = relabel(frame, names)
    title = f"Grid world {config.size}x{config.size} (Figure 1a): steps per episode"
    table = summary_table(shown)
    atomic_write_text(out / "summary.csv", table.to_csv())
    n_runs = int(frame["run"].nunique())
    tests = paired_tests(shown) if n_runs >= 2 else pd.DataFrame(
        columns=["variant_a", "variant_b", "mean_diff", "t", "p", "significant", "n"])
    atomic_write_text(out / "tests.csv", tests.to_csv(index=False))
    plot_learning_curves(shown, path=out / "figure-1a.png", title=title)
    parts = [f"# {title}", "", config_line(config), ""]
    parts += ["## Steps per episode (mean ± standard error over runs)", ""]
    parts += [to_markdown(format_mean_se(table)), ""]
    parts += ["## Paired t-tests on the per-run sums of steps", ""]
    if n_runs < 2:
        parts += [f"(none: a paired test needs at least 2 runs; this result has {n_runs})", ""]
    else:
        parts += [to_markdown(format_tests(tests), index=False), ""]
    variants = set(config.variants)
    worsening = names["non-pb-advice"] if "non-pb-advice" in variants else None
    faster = ((names["dynamic-pb-vf"], names["base"])
              if {"dynamic-pb-vf", "base"} <= variants else None)
    claims = findings(shown, worsening, faster) if n_runs >= 2 else []
    if claims:
        parts += ["## Findings", ""] + [f"- {c}" for c in claims] + [""]
    parts += [f"![{title}](figure-1a.png)", ""]
    text = "\n".join(parts)
    atomic_write_text(out / "summary.md", text)
    return text


def reproduce_figure_1a(
    config: GridFigureConfig | None = None,
    out: str | Path = "results/figure-1a",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) Figure 1a and write its data, figure and summary into ``out``
    (:func:`run_figure_1a`, then :func:`report_figure_1a`).

    Returns:
        The tidy frame of all variants (columns variant, run, episode, steps, return, shaping).
    """
    config = config or GridFigureConfig()
    frame = run_figure_1a(config, out, progress)
    report_figure_1a(config, out)
    return frame
