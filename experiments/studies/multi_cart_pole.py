"""Independent learners pushing one cart (``multi-cart-pole``, and
``multi-cart-pole-one-advised``: ``agent_0`` advised only); see
:mod:`experiments.studies.multi_agent` for the learners, their seeds and their runner.

One task (record ``<variant>@<γ>``) per variant, at its γ (``gammas``). Advice for an agent is
computed from its own push, so the single-agent cart-pole's signals apply unchanged; any
registered signal, potential and method (``signal``, ``potential``, ``variants``), and advisors
of their own for single agents (``agents``: :mod:`experiments.studies.agent_tables`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from advice import StepSize
from advice.validation import check_choice, check_gammas, check_int
from envs.difference import difference_kernel
from envs.multi_cart_pole import MultiCartPoleVectorEnv
from experiments.config import check_bounds, check_methods
from experiments.labels import method_labels
from experiments.resources import Footprint, tiled_learner
from experiments.store import ResultStore
from experiments.studies.agent_tables import agent_items, check_agents, variant_team
from experiments.studies.multi_agent import (
    ADVISED,
    STUDY_VARIANTS,
    check_bool,
    independent_learners,
    run_joint_learners,
    shared_fields,
    write_report,
)
from experiments.studies.table_1 import (
    CartPoleConfig,
    cart_pole_advisors,
    cart_pole_features,
    run_missing,
    task_name,
)

__all__ = ["MULTI_CART_POLE_VARIANTS", "MultiCartPoleConfig", "labels",
           "report_multi_cart_pole", "reproduce_multi_cart_pole", "run_multi_cart_pole",
           "run_multi_cart_pole_task"]

#: Shaping variants of the multi-agent cart-pole (the paper's five, corrected DPBA and PIES).
MULTI_CART_POLE_VARIANTS = (
    "base", "non-pb-advice", "myopic-pb", "static-pb", "dynamic-pb-vf", "corrected-dpba", "pies",
)

_CART = CartPoleConfig()


@dataclass(frozen=True)
class MultiCartPoleConfig:
    """Independent learners pushing one cart, with the paper's cart-pole parameters."""

    runs: int = _CART.runs
    """Independent runs per variant (the paper's cart-pole: 50)."""
    episodes: int = _CART.episodes
    """Episodes per run (the paper: 100)."""
    n_agents: int = 2
    """Number of agents pushing the cart (≥ 1); the cart feels the sum of their pushes."""
    variants: tuple[str, ...] = STUDY_VARIANTS
    """Shaping methods to compare, any registered (default the grid study's: the lean rule's
    variants and the base)."""
    gammas: tuple[float, ...] = (_CART.base_gamma,) * len(STUDY_VARIANTS)
    """γ of each variant, in the order of ``variants`` (all 0.8: Table 1's fixed-γ column, the
    base learner's best γ, so the paired tests compare methods, not discounts)."""
    signal: str = _CART.signal
    """Advice signal of the methods that read one, any registered (the paper's lean advice)."""
    potential: str = _CART.potential
    """State potential of the methods that read one (static PB: −ξ²), any registered."""
    method_params: tuple[str, ...] = ()
    """Parameters of the variants' methods, "ID:KEY=VALUE" items ("pies:phi_epsilon=0.05"; a
    list's items joined by ";"), for any registered method."""
    advised: str = "all"
    """Who gets the variant's advice: "all" agents, or "first" (agent_0 only)."""
    agents: tuple[str, ...] = field(default=(), metadata={"table": agent_items})
    """Advisors of their own for some agents: in TOML a table per agent ([agents.agent_1] with
    method, signal, potential, static_scale, c, beta, nu, lam, phi_init, xi_episodes), here
    "AGENT:KEY=VALUE" items ("agent_1:c=0.05"); a table's method holds in every variant (see
    experiments.studies.agent_tables)."""
    lam: float = _CART.lam
    """λ of every agent's Q traces (the paper: 0.9)."""
    epsilon: float = _CART.epsilon
    """ε of ε-greedy selection (the paper: 0.1)."""
    alpha: float = _CART.alpha
    """Initial step size α_0 of Q (the paper: 0.05)."""
    tau: float = _CART.tau
    """Decay of α per episode, α_e = α_0 τ^e (the paper: 0.999)."""
    beta: float = _CART.beta
    """Step size β of Φ (the paper: 0.2)."""
    c: float = _CART.c
    """Scale c of the lean advice R† = c·o(s, a) of the agent's own push (the paper: 0.1)."""
    phi_lambda: float = _CART.phi_lambda
    """λ^Φ of Φ's traces; 0 learns Φ by Eq. 11 as written."""
    xi_episodes: int = _CART.xi_episodes
    """PIES only: episodes over which its advice weight ξ falls from 1 to 0."""
    static_scale: float = _CART.static_scale
    """Static potential Φ(s) = −scale·ξ²."""
    tiling: tuple[str, ...] = _CART.tiling
    """State variables tiled (the paper: two, not named)."""
    n_tilings: int = _CART.n_tilings
    """Number of tilings (the paper: 10)."""
    tiles_per_dim: int = _CART.tiles_per_dim
    """Tiles across each variable's range (the paper: 10)."""
    hash_size: int = _CART.hash_size
    """Hash the tiles into this many features (0: no hashing)."""
    divide_by_tilings: bool = _CART.divide_by_tilings
    """Divide α and β by the number of tilings."""
    traces: str = _CART.traces
    """Trace type: "replacing" or "accumulating"."""
    integrator: str = _CART.integrator
    """Cart-pole integrator: "semi-implicit" or "euler" (default: the single-agent study's)."""
    time_step: float = _CART.time_step
    """Seconds per step (default: the single-agent study's)."""
    force: float = _CART.force
    """Each agent's push in newtons (10); two agents pushing the same way push with 20."""
    drop_penalty: float = _CART.drop_penalty
    """Reward −drop_penalty to every agent when the pole falls."""
    max_steps: int = _CART.max_steps
    """Steps after which the pole counts as balanced (the paper: 10000)."""
    difference_rewards: bool = False
    """Pay each agent its difference reward D_i = G(z) − G(z_{−i} + c_i) instead, G the sum of
    the step's rewards (:mod:`envs.difference`); with a potential-based variant
    (``static-pb``) each agent learns on D_i + F_i, Devlin et al.'s (2014) DRiP."""
    default_action: int = 0
    """Difference rewards only: the counterfactual push c_i, 0 (left) or 1 (right); the
    cart-pole's agents always push, so there is no "stay"."""
    seed: int = _CART.seed
    """Root seed; run r of agent k uses the seeds of :func:`agent_seeds` in every task."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, self.episodes, (tiled_learner(
            self.n_tilings, self.tiles_per_dim, len(self.tiling), self.hash_size),),
            agents=self.n_agents, tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_int("n_agents", self.n_agents, low=1)
        object.__setattr__(self, "variants", check_methods("variants", self.variants))
        object.__setattr__(self, "tiling", tuple(self.tiling))
        object.__setattr__(self, "gammas", check_gammas("gammas", self.gammas, self.variants))
        check_choice("advised", self.advised, ADVISED)
        check_bool("difference_rewards", self.difference_rewards)
        check_int("default_action", self.default_action, low=0, high=1)
        check_bounds(self)  # before the shared fields' checks, which name CartPoleConfig
        self.single_agent_config()  # the shared fields, checked as the single-agent study does
        object.__setattr__(self, "agents", check_agents(self))

    def single_agent_config(self) -> CartPoleConfig:
        """The single-agent cart-pole study with this config's shared parameters."""
        kwargs = shared_fields(self, CartPoleConfig,
                               exclude={"variants", "best_gammas", "base_gamma"})
        for g in self.gammas:  # checked through the single-agent config's base γ
            CartPoleConfig(base_gamma=g, **kwargs)
        return CartPoleConfig(**kwargs)

    def advisor_values(self) -> dict:
        """What a variant's advisors are made with (as :func:`cart_pole_advisors` makes them),
        the defaults of an agent's table."""
        return {"signal": self.signal, "potential": self.potential,
                "static_scale": self.static_scale, "xi_episodes": self.xi_episodes,
                "c": self.c, "beta": self.beta, "lam": self.phi_lambda}

    def env(self) -> MultiCartPoleVectorEnv:
        """The vectorised multi-agent cart-pole of this config, one sub-env per run."""
        return MultiCartPoleVectorEnv(
            num_envs=self.runs, n_agents=self.n_agents, force=self.force, tau=self.time_step,
            integrator=self.integrator, drop_penalty=self.drop_penalty,
            max_steps=self.max_steps,
        )



def labels(config: MultiCartPoleConfig) -> dict[str, str]:
    """The variants' labels: the methods' own, static PB's with its potential at its scale."""
    return method_labels(config.variants, config.single_agent_config())


def run_multi_cart_pole_task(
    config: MultiCartPoleConfig, variant: str, gamma: float, progress: bool | None = False
) -> pd.DataFrame:
    """Run one variant at one γ for all runs on the multi-agent cart-pole; per-agent frame."""
    check_methods("variant", (variant,))
    venv = config.env()
    learners = independent_learners(
        venv.possible_agents,
        variant_team(config, variant, cart_pole_advisors(variant, config.single_agent_config())),
        n_actions=int(venv.agent_action_space.n),
        features=cart_pole_features(config),
        runs=config.runs,
        seed=config.seed,
        gamma=gamma,
        epsilon=config.epsilon,
        alpha=StepSize(config.alpha, config.tau),
        divide_by_active=config.divide_by_tilings,
        lam=config.lam,
        traces=config.traces,
    )
    kernel = (difference_kernel(venv.joint_kernel(), config.default_action)
              if config.difference_rewards else None)
    log = run_joint_learners(venv, learners, config.episodes, config.seed, progress, kernel)
    return log.to_frame(variant=variant, gamma=gamma)



def _tasks(config: MultiCartPoleConfig) -> list[tuple[str, float]]:
    return list(zip(config.variants, config.gammas, strict=True))


def _store(config: MultiCartPoleConfig, out) -> ResultStore:
    return ResultStore(out, config, experiment="multi-cart-pole",
                       tasks=[task_name(*t) for t in _tasks(config)])


def run_multi_cart_pole(
    config: MultiCartPoleConfig | None = None,
    out: str | Path = "results/multi-cart-pole",
    progress=None,
    workers: int | None = 1,
) -> pd.DataFrame:
    """Run (or resume) the records of the multi-agent cart-pole study, one per variant at its
    γ; finished tasks in ``out`` are not run again.

    Returns:
        The tidy per-agent frame of all variants (with a ``gamma`` column).
    """
    config = config or MultiCartPoleConfig()
    store = _store(config, out)
    tasks = _tasks(config)
    run_missing(store, config, tasks, workers, progress, runner=run_multi_cart_pole_task)
    return store.load_all([task_name(*t) for t in tasks])


def report_multi_cart_pole(config: MultiCartPoleConfig | None = None,
                           out: str | Path = "results/multi-cart-pole") -> str:
    """Write the study's files from its records (see :func:`reproduce_multi_cart_pole`)."""
    config = config or MultiCartPoleConfig()
    frame = _store(config, out).load_all([task_name(*t) for t in _tasks(config)])
    return write_report(
        frame, Path(out),
        f"Multi-agent cart-pole, {config.n_agents} agents pushing one cart"
        + (" (agent_0 advised only)" if config.advised == "first" else "")
        + (f", difference rewards (c_i = {config.default_action})"
           if config.difference_rewards else ""),
        config, config.variants, labels(config), agents_differ=False, logy=False,
        longer_is_better=True,
    )


def reproduce_multi_cart_pole(
    config: MultiCartPoleConfig | None = None,
    out: str | Path = "results/multi-cart-pole",
    progress=None,
    workers: int | None = 1,
) -> pd.DataFrame:
    """Run (or resume) the multi-agent cart-pole study and write its data, tables and curves.

    One task per variant, at its γ (``gammas``); finished tasks in ``out`` are not run again.
    Writes the same files as :func:`reproduce_multi_grid` (no between-agent tests: the agents
    share the episode, so their steps are equal).

    Returns:
        The tidy per-agent frame of all variants (with a ``gamma`` column).
    """
    config = config or MultiCartPoleConfig()
    frame = run_multi_cart_pole(config, out, progress, workers)
    report_multi_cart_pole(config, out)
    return frame
