"""The paper's cart-pole experiment: Table 1 and Figure 1b (``table-1``).

The physics default to semi-implicit Euler with a 0.005 s step, not the Barto, Sutton &
Anderson (1983) explicit Euler at 0.02 s that :class:`envs.cart_pole.CartPoleEnv` defaults to:
of the settings swept in ``docs/cart-pole.md`` it reproduces most of the paper's claims (the
paper does not give its physics).

A *task* is one shaping variant at one γ, all runs (record ``<variant>@<γ>``); tasks are
independent and run in parallel (``workers``). Every task uses the same per-run seeds, so
paired tests pair runs that share their random streams. The γ sweep behind "best γ"
(:mod:`experiments.studies.gamma_sweep`) and the sensitivity study
(:mod:`experiments.studies.sensitivity`) run the same tasks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from pathlib import Path

import numpy as np
import pandas as pd

from advice import Advisor, SarsaAgent, StepSize
from advice.advisor import check_advisor_parameter, variant_advisors
from advice.features import FeatureKernel
from advice.validation import check_choice, check_gammas, check_int, check_number
from envs.cart_pole import INTEGRATORS, CartPoleEnv
from envs.cart_pole_plugins import CART_POLE_RANGES, CART_POLE_VARIABLES, cart_pole_tiling
from experiments.config import check_bounds, check_methods, check_plugin, plugin_params
from experiments.labels import method_labels, relabel
from experiments.parallel import run_tasks
from experiments.plots import plot_learning_curves
from experiments.resources import Footprint, tiled_learner
from experiments.statistics import PAPER_WINDOWS, paired_tests, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, format_tests, to_markdown

__all__ = [
    "CART_POLE_VARIANTS",
    "CartPoleConfig",
    "PAPER_TABLE_1",
    "cart_pole_advisors",
    "cart_pole_agent",
    "cart_pole_features",
    "comparison_groups",
    "column_tasks",
    "labels",
    "report_table_1",
    "reproduce_table_1",
    "run_cart_pole_task",
    "run_missing",
    "run_table_1",
    "task_name",
]

#: The paper's five variants (Table 1's rows).
CART_POLE_VARIANTS = ("base", "non-pb-advice", "myopic-pb", "static-pb", "dynamic-pb-vf")
#: Table 1 of the paper: (best-γ final, best-γ overall, γ=0.8 final, γ=0.8 overall) means.
#: (nan for the variants the paper does not have.)
PAPER_TABLE_1 = {
    "corrected-dpba": (float("nan"),) * 4,
    "pies": (float("nan"),) * 4,
    "base": (5114.7, 3121.8, 5114.7, 3121.8),
    "non-pb-advice": (9511.0, 6820.6, 6357.1, 3405.2),
    "myopic-pb": (8618.4, 3962.5, 80.1, 65.8),
    "static-pb": (9860.0, 8292.3, 3744.6, 2117.5),
    "dynamic-pb-vf": (9982.4, 9180.5, 8662.2, 5228.0),
}
_NOT_IN_PAPER = (float("nan"),) * 4




@dataclass(frozen=True)
class CartPoleConfig:
    """The paper's cart-pole experiment (Table 1, Figure 1b) and the details it leaves open."""

    runs: int = 50
    """Independent runs per task (the paper: 50)."""
    episodes: int = 100
    """Episodes per run (the paper: 100)."""
    variants: tuple[str, ...] = CART_POLE_VARIANTS
    """Shaping methods to compare, any registered (the paper's five variants)."""
    best_gammas: tuple[float, ...] = (0.8, 0.99, 0.99, 0.99, 0.4)
    """γ of each variant in the "best γ" column, in the order of ``variants`` (the paper's)."""
    base_gamma: float = 0.8
    """γ of every variant in the second column (the paper: 0.8, the base learner's best)."""
    lam: float = 0.9
    """λ of Q's eligibility traces (the paper: 0.9)."""
    epsilon: float = 0.1
    """ε of ε-greedy selection (the paper: 0.1)."""
    alpha: float = 0.05
    """Initial step size α_0 of Q (the paper: 0.05)."""
    tau: float = 0.999
    """Decay of α per episode, α_e = α_0 τ^e (the paper: 0.999)."""
    beta: float = 0.2
    """Step size β of Φ (the paper: 0.2)."""
    c: float = 0.1
    """Scale c of the lean advice R† = c·o(s, a) (the paper: 0.1)."""
    phi_lambda: float = 0.0
    """λ^Φ of Φ's traces; 0 learns Φ by Eq. 11 as written."""
    xi_episodes: int = 50
    """PIES only: episodes over which its advice weight ξ falls from 1 to 0."""
    static_scale: float = 1.0
    """Static potential Φ(s) = −scale·ξ² (the paper: Φ ∼ −|ξ|², scale not given)."""
    tiling: tuple[str, ...] = ("xi", "xi_dot")
    """State variables tiled (the paper: 10 tilings of 10×10 over two, not named)."""
    n_tilings: int = 10
    """Number of tilings (the paper: 10)."""
    tiles_per_dim: int = 10
    """Tiles across each variable's range (the paper: 10)."""
    tile_ranges: tuple[tuple[float, float], ...] = tuple(
        CART_POLE_RANGES[v] for v in CART_POLE_VARIABLES)
    """(low, high) of x, ẋ, ξ, ξ̇ in this order, used for those ``tiling`` names; values
    outside are clipped (the paper: not given; default ``CART_POLE_RANGES``)."""
    tile_range_scale: float = 1.0
    """Factor on every (low, high) of ``tile_ranges`` (one number ``advice tune`` can search)."""
    hash_size: int = 0
    """Hash the tiles into this many features (0: no hashing; for tilings of 3-4 variables)."""
    divide_by_tilings: bool = True
    """Divide α and β by the number of tilings (Sutton & Barto's convention)."""
    traces: str = "replacing"
    """Trace type: "replacing" or "accumulating"."""
    integrator: str = "semi-implicit"
    """Cart-pole integrator: "semi-implicit" (default, see docs/cart-pole.md) or "euler"."""
    time_step: float = 0.005
    """Seconds per step (default 0.005, see docs/cart-pole.md; Barto et al.: 0.02)."""
    force: float = 10.0
    """Magnitude of each push in newtons (Barto, Sutton & Anderson: 10)."""
    drop_penalty: float = 1.0
    """Reward −drop_penalty when the pole falls."""
    max_steps: int = 10000
    """Steps after which the pole counts as balanced (the paper: 10000)."""
    seed: int = 0
    """Root seed; run i of every task uses the i-th spawned SeedSequence."""
    signal: str = "cart-pole/lean-v0"
    """Advice signal of the methods that read one, any registered (the paper's lean advice)."""
    potential: str = "cart-pole/angle-squared-v0"
    """State potential of the methods that read one (static PB: −ξ²), any registered."""
    method_params: tuple[str, ...] = ()
    """Parameters of the variants' methods, "ID:KEY=VALUE" items ("pies:phi_epsilon=0.05"; a
    list's items joined by ";"), for any registered method."""
    combination: str = "sum"
    """How a variant's advisors combine: any registered combination rule (advice.combinations)."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, self.episodes, (tiled_learner(
            self.n_tilings, self.tiles_per_dim, len(self.tiling), self.hash_size),),
            tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_int("runs", self.runs, low=1)
        check_int("episodes", self.episodes, low=1)
        object.__setattr__(self, "variants", check_methods("variants", self.variants))
        check_plugin("signal", self.signal, "signal")
        check_plugin("potential", self.potential, "potential")
        object.__setattr__(self, "method_params", tuple(self.method_params))
        plugin_params("method_params", self.method_params, ("method",))
        check_plugin("combination", self.combination, "combination rule")
        object.__setattr__(
            self, "best_gammas", check_gammas("best_gammas", self.best_gammas, self.variants)
        )
        object.__setattr__(self, "tiling", tuple(self.tiling))
        check_number("base_gamma", self.base_gamma, 0.0, 1.0)
        check_number("lam", self.lam, 0.0, 1.0)
        check_advisor_parameter("lam", self.phi_lambda, "phi_lambda")
        check_int("xi_episodes", self.xi_episodes, low=1)
        check_number("epsilon", self.epsilon, 0.0, 1.0)
        check_number("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_number("tau", self.tau, 0.0, 1.0, low_open=True)
        check_advisor_parameter("beta", self.beta)
        check_advisor_parameter("c", self.c)
        check_number("static_scale", self.static_scale)
        for v in self.tiling:
            check_choice("tiling", v, CART_POLE_VARIABLES)
        check_int("n_tilings", self.n_tilings, low=1)
        check_int("tiles_per_dim", self.tiles_per_dim, low=1)
        object.__setattr__(self, "tile_ranges", _check_ranges(self.tile_ranges))
        check_number("tile_range_scale", self.tile_range_scale, 0.0, None, low_open=True)
        if not all(math.isfinite(x) for pair in self.ranges().values() for x in pair):
            raise ValueError(f"tile_range_scale: {self.tile_range_scale!r} makes a range "
                             "infinite; allowed: a factor that keeps tile_ranges finite")
        check_int("hash_size", self.hash_size, low=0)
        check_choice("traces", self.traces, ("replacing", "accumulating"))
        check_choice("integrator", self.integrator, INTEGRATORS)
        check_number("time_step", self.time_step, 0.0, None, low_open=True)
        check_number("force", self.force, 0.0, None, low_open=True)
        check_number("drop_penalty", self.drop_penalty)
        if not isinstance(self.divide_by_tilings, (bool, np.bool_)):
            raise ValueError(
                f"divide_by_tilings must be True or False; got {self.divide_by_tilings!r}"
            )
        check_int("max_steps", self.max_steps, low=1)
        check_int("seed", self.seed, low=0)
        check_bounds(self)

    def ranges(self) -> dict[str, tuple[float, float]]:
        """The tiled ranges by variable name: ``tile_ranges`` times ``tile_range_scale``."""
        s = self.tile_range_scale
        return {v: (lo * s, hi * s)
                for v, (lo, hi) in zip(CART_POLE_VARIABLES, self.tile_ranges, strict=True)}

    def env(self) -> CartPoleEnv:
        """The cart-pole of this configuration."""
        return CartPoleEnv(
            force=self.force, tau=self.time_step, integrator=self.integrator,
            drop_penalty=self.drop_penalty, max_steps=self.max_steps,
        )


def labels(config: CartPoleConfig) -> dict[str, str]:
    """The variants' labels: the methods' own, static PB's with its potential at its scale."""
    return method_labels(config.variants, config)
def _check_ranges(value) -> tuple[tuple[float, float], ...]:
    """``value`` as one finite (low, high) pair with low < high per cart-pole variable."""
    allowed = (f"allowed: {len(CART_POLE_VARIABLES)} (low, high) pairs of finite numbers, "
               f"low < high, for {', '.join(CART_POLE_VARIABLES)} in this order")
    try:
        pairs = [tuple(pair) for pair in value]
    except TypeError:
        raise ValueError(f"tile_ranges: bad value {value!r}; {allowed}") from None
    if len(pairs) != len(CART_POLE_VARIABLES):
        raise ValueError(f"tile_ranges: {len(pairs)} pairs given ({value!r}); {allowed}")
    out = []
    for name, pair in zip(CART_POLE_VARIABLES, pairs, strict=True):
        ok = len(pair) == 2 and all(
            isinstance(x, Real) and not isinstance(x, bool) and math.isfinite(x)
            for x in pair)
        if not ok or not pair[0] < pair[1]:
            raise ValueError(f"tile_ranges: bad range {pair!r} of {name}; {allowed}")
        out.append((float(pair[0]), float(pair[1])))
    return tuple(out)


def cart_pole_advisors(variant: str, config: CartPoleConfig) -> list[Advisor]:
    """The advisors of one variant: the config's signal (the paper's lean advice), or its
    potential for a method that reads one (static PB: −ξ², scaled by ``static_scale``)."""
    return variant_advisors(
        variant, config.signal, config.potential, config.static_scale,
        config.xi_episodes, c=config.c, beta=config.beta, lam=config.phi_lambda,
        method_params=plugin_params("method_params", config.method_params, ("method",)).get(
            variant),
    )


def cart_pole_features(config) -> FeatureKernel:
    """The tile coding of ``config`` (its ``tiling``, ``n_tilings``, ``tiles_per_dim``,
    ``hash_size`` and, where it has them, the ``ranges()`` of its tiled variables)."""
    ranges = config.ranges() if hasattr(config, "ranges") else None  # multi-agent: defaults
    return cart_pole_tiling(config.tiling, config.n_tilings, config.tiles_per_dim,
                            ranges=ranges, hash_size=config.hash_size or None)


def task_name(variant: str, gamma: float) -> str:
    """The record name of one (variant, γ) task."""
    return f"{variant}@{gamma:g}"


def cart_pole_agent(
    config: CartPoleConfig, variant: str, gamma: float, runs: int | None = None,
    threads: int | None = None,
) -> SarsaAgent:
    """The agent of one variant at one γ: ``runs`` runs (default ``config.runs``) seeded from
    ``config.seed``, on ``threads`` threads (default: all cores, or ``ADVICE_THREADS``)."""
    runs = config.runs if runs is None else runs
    return SarsaAgent(
        n_actions=int(config.env().action_space.n),
        features=cart_pole_features(config),
        advisors=cart_pole_advisors(variant, config),
        runs=runs,
        gamma=gamma,
        epsilon=config.epsilon,
        alpha=StepSize(config.alpha, config.tau),
        divide_by_active=config.divide_by_tilings,
        lam=config.lam,
        traces=config.traces,
        threads=threads,
        seed=np.random.SeedSequence(config.seed).spawn(runs),
        combination=config.combination,
    )


def run_cart_pole_task(config: CartPoleConfig, variant: str, gamma: float) -> pd.DataFrame:
    """Run one variant at one γ for all runs; the tidy per-run, per-episode frame."""
    log = cart_pole_agent(config, variant, gamma).run(config.env(), config.episodes,
                                                      progress=False)
    return log.to_frame(variant=variant, gamma=gamma)


def run_missing(
    store: ResultStore, config, tasks, workers=None, progress=None, backend="local",
    address=None, runner=run_cart_pole_task,
) -> None:
    """Run the (variant, γ) ``tasks`` whose records ``store`` lacks, saving each as it ends
    (:func:`experiments.parallel.run_tasks`: any backend), each by ``runner(config, variant,
    γ)`` (a module-level function; default :func:`run_cart_pole_task`)."""
    missing = [(v, g) for v, g in tasks if not store.has(task_name(v, g))]

    def save(key, frame):
        store.save(task_name(*key), frame)

    run_tasks(
        runner, config, missing, save, workers=workers, progress=progress, backend=backend,
        address=address,
    )


def column_tasks(config: CartPoleConfig) -> dict[str, list[tuple[str, float]]]:
    """Table 1's two columns: name -> its (variant, γ) tasks, in the order of ``variants``."""
    return {
        "best γ": list(zip(config.variants, config.best_gammas, strict=True)),
        f"γ = {config.base_gamma:g}": [(v, config.base_gamma) for v in config.variants],
    }


def comparison_groups(config: CartPoleConfig,
                      frame: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """Table 1's two columns as groups of ``frame``'s rows (each variant at the column's γ),
    which a tuning margin compares within."""
    out = []
    for column, tasks in column_tasks(config).items():
        keep = np.zeros(len(frame), dtype=bool)
        for v, g in tasks:
            keep |= ((frame["variant"] == v) & np.isclose(frame["gamma"], g)).to_numpy()
        out.append((column, frame[keep]))
    return out


def _tasks(config: CartPoleConfig) -> list[tuple[str, float]]:
    return sorted({t for ts in column_tasks(config).values() for t in ts})


def _store(config: CartPoleConfig, out) -> ResultStore:
    return ResultStore(out, config, experiment="table-1",
                       tasks=[task_name(*t) for t in _tasks(config)])


def run_table_1(
    config: CartPoleConfig | None = None,
    out: str | Path = "results/table-1",
    workers: int | None = None,
    progress=None,
    backend: str = "local",
    address: str | None = None,
) -> None:
    """Run (or resume) the records of Table 1 in ``out``: one per distinct (variant, γ) task.

    ``workers``, ``backend`` and ``address`` choose where the tasks run
    (:func:`experiments.parallel.run_tasks`); the records are the same on every backend.
    """
    config = config or CartPoleConfig()
    run_missing(_store(config, out), config, _tasks(config), workers, progress, backend,
                address)


def report_table_1(config: CartPoleConfig | None = None,
                   out: str | Path = "results/table-1") -> pd.DataFrame:
    """Write Table 1 and Figure 1b from the records in ``out``: per column ``episodes-N.csv``
    (its records) and ``tests-N.csv``, ``table-1.csv``, ``summary.md`` and ``figure-1b.png``.

    Returns:
        The Table 1 frame: per variant, final and overall mean ± se per column, beside the
        paper's.
    """
    config = config or CartPoleConfig()
    store = _store(config, out)
    out = Path(out)
    names = labels(config)
    rows, parts = [], ["# Cart-pole (Table 1): steps per episode", "", config_line(config), ""]
    for c, (column, col_tasks) in enumerate(column_tasks(config).items()):
        frame = store.load_all([task_name(v, g) for v, g in col_tasks])
        atomic_write_text(out / f"episodes-{c + 1}.csv", frame.to_csv(index=False))
        frame = relabel(frame, names)
        table = summary_table(frame, windows=PAPER_WINDOWS)
        tests = paired_tests(frame)
        atomic_write_text(out / f"tests-{c + 1}.csv", tests.to_csv(index=False))
        for (variant, gamma), label in zip(col_tasks, table.index, strict=True):
            paper = PAPER_TABLE_1.get(variant, _NOT_IN_PAPER)
            rows.append({
                "column": column, "variant": label, "gamma": gamma,
                "final mean": table.loc[label, "final mean"],
                "final se": table.loc[label, "final se"],
                "overall mean": table.loc[label, "overall mean"],
                "overall se": table.loc[label, "overall se"],
                "paper final": paper[2 * c], "paper overall": paper[2 * c + 1],
            })
        shown = format_mean_se(table)
        shown.insert(0, "γ", [f"{g:g}" for _, g in col_tasks])
        paper = [PAPER_TABLE_1.get(v, _NOT_IN_PAPER) for v, _ in col_tasks]
        shown["paper final"] = [f"{p[2 * c]:.1f}" for p in paper]
        shown["paper overall"] = [f"{p[2 * c + 1]:.1f}" for p in paper]
        parts += [f"## Column {c + 1}: {column}", "", to_markdown(shown), ""]
        parts += ["Paired t-tests on per-run sums of steps:", ""]
        parts += [to_markdown(format_tests(tests, diff_digits=0), index=False), ""]
        if c == 0:
            plot_learning_curves(
                frame, path=out / "figure-1b.png",
                title="Cart-pole (Figure 1b): steps per episode, best γ per variant",
            )
    parts += ["![Figure 1b](figure-1b.png)", ""]
    result = pd.DataFrame(rows)
    atomic_write_text(out / "table-1.csv", result.to_csv(index=False))
    atomic_write_text(out / "summary.md", "\n".join(parts))
    return result


def reproduce_table_1(
    config: CartPoleConfig | None = None,
    out: str | Path = "results/table-1",
    workers: int | None = None,
    progress=None,
    backend: str = "local",
    address: str | None = None,
) -> pd.DataFrame:
    """Run (or resume) Table 1 and Figure 1b, writing tables, tests and the figure to ``out``
    (:func:`run_table_1`, then :func:`report_table_1`).

    Returns:
        The Table 1 frame (see :func:`report_table_1`).
    """
    config = config or CartPoleConfig()
    run_table_1(config, out, workers, progress, backend, address)
    return report_table_1(config, out)
