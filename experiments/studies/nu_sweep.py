"""The ν sweep on sparse advice (``nu-sweep``): γ^Φ = νγ and the extra term of Eq. 21 (the
paper's outlook).

With Φ discounted by γ^Φ = νγ, the expected shaping of dynamic advice (Eq. 21) becomes

    𝓕(s, a) = R†(s, a) + (1 − ν) γ E[Φ^π(s', a')]   (advice.mdp.predicted_expected_shaping)

so with ν < 1 the learner is shaped also in state-actions where R† = 0, from which advice is
still to come ("gradient guidance"); with ν = 1, 𝓕 = R† exactly, zero outside the advised
pairs. The task: a small grid world (start top-left, goal bottom-right) whose advice
``grid/cells-v0`` pays 1 only for entering a few cells.

Two parts:

1. **Measured against predicted.** Each run follows the uniform policy (ε = 1, so the policy
   that Φ^π is exact for is known), learns Φ for ``warmup_episodes``, then logs the shaping
   reward it receives in every state-action for ``measure_episodes``. The per-pair mean over
   runs is compared with 𝓕 computed exactly on the MDP (:mod:`advice.mdp`), the tolerance
   being the sample's standard error across runs.
2. **Does it speed learning?** ε-greedy learners with dynamic advice at each ν, and a base
   learner, ``runs`` runs each; paired t-tests on the per-run sums of steps. The learners'
   records name them ``base`` and ``nu=<ν>`` (:func:`learner_id`), labelled ``Base`` and
   ``ν = <ν>`` in the tables (:func:`labels`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit

from advice import Advisor, SarsaAgent, StepSize, mdp, one_hot, signals
from advice.advisor import check_advisor_parameter
from advice.validation import check_choice, check_int, check_number
from envs import GridWorldEnv
from experiments.config import check_bounds
from experiments.labels import relabel
from experiments.plots import plot_learning_curves, save_figure
from experiments.resources import Footprint, grid_learner
from experiments.statistics import paired_tests, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, format_tests, to_markdown

__all__ = [
    "LEARNING_METHODS",
    "SparseAdviceConfig",
    "compare_shaping",
    "grid_mdp",
    "labels",
    "learner_id",
    "measure_shaping",
    "predicted_shaping",
    "report_nu_sweep",
    "reproduce_nu_sweep",
    "run_learning",
    "run_nu_sweep",
    "stuck_runs",
]

#: Methods the advised learners of part 2 may use (both learn Φ as in part 1).
LEARNING_METHODS = ("dynamic-pb-vf", "corrected-dpba")


@dataclass(frozen=True)
class SparseAdviceConfig:
    """The ν sweep (γ^Φ = νγ) on a grid whose advice is nonzero in a few cells only."""

    runs: int = 50
    """Independent runs per ν (both parts)."""
    nus: tuple[float, ...] = (0.0, 0.5, 0.9, 1.0)
    """Values of ν swept (Φ's discount γ^Φ = νγ)."""
    size: int = 6
    """Side of the grid."""
    cells: tuple[tuple[int, int], ...] = ((2, 2), (4, 4))
    """Advised cells (x, y): entering one pays R† = 1."""
    c: float = 1.0
    """Scale of the advice."""
    gamma: float = 0.9
    """Discount γ of the task."""
    beta: float = 0.2
    """Step size β of Φ."""
    warmup_episodes: int = 300
    """Part 1: episodes of the uniform policy in which Φ learns before the shaping is logged."""
    measure_episodes: int = 300
    """Part 1: episodes in which the received shaping is logged per state-action."""
    episodes: int = 100
    """Part 2: learning episodes per run."""
    epsilon: float = 0.1
    """Part 2: ε of ε-greedy selection."""
    alpha: float = 0.1
    """Part 2: constant step size of Q."""
    learning_method: str = "dynamic-pb-vf"
    """Part 2: the advised learners' method: dynamic-pb-vf (the paper's) or corrected-dpba."""
    max_steps: int = 5000
    """Steps after which an episode is cut off."""
    seed: int = 0
    """Root seed; run i of every ν uses the i-th spawned SeedSequence."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(
            self.runs, max(self.episodes, self.warmup_episodes + self.measure_episodes),
            (grid_learner(self.size),))

    def __post_init__(self):
        check_int("runs", self.runs, low=2)
        object.__setattr__(self, "nus", tuple(float(v) for v in self.nus))
        if not self.nus:
            raise ValueError("nus must give at least one ν in [0, 1]")
        for v in self.nus:
            check_advisor_parameter("nu", v, "nus")
        labels = [f"{v:g}" for v in self.nus]  # records and labels name ν this way
        repeated = sorted({x for x in labels if labels.count(x) > 1})
        if repeated:
            raise ValueError(f"nus must be distinct; repeated: {', '.join(repeated)}")
        check_int("size", self.size, low=2)
        cells = tuple(tuple(int(x) for x in c) for c in self.cells)
        object.__setattr__(self, "cells", cells)
        for c in cells:
            if len(c) != 2 or not all(0 <= x < self.size for x in c):
                raise ValueError(f"cells must be (x, y) cells of the {self.size}x{self.size} "
                                 f"grid (0..{self.size - 1}); got {c!r}")
        if not cells:
            raise ValueError("cells must list at least one advised cell")
        check_advisor_parameter("c", self.c)
        check_number("gamma", self.gamma, 0.0, 1.0, low_open=True, high_open=True)
        check_advisor_parameter("beta", self.beta)
        check_int("warmup_episodes", self.warmup_episodes, low=0)
        check_int("measure_episodes", self.measure_episodes, low=1)
        check_int("episodes", self.episodes, low=1)
        check_number("epsilon", self.epsilon, 0.0, 1.0)
        check_number("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_choice("learning_method", self.learning_method, LEARNING_METHODS)
        check_int("max_steps", self.max_steps, low=1)
        check_int("seed", self.seed, low=0)
        check_bounds(self)

    def signal(self):
        """The sparse advice signal."""
        return signals.make("grid/cells-v0", cells=self.cells)


def grid_mdp(size: int, gamma: float) -> tuple[mdp.FiniteMDP, np.ndarray]:
    """The grid world as a finite MDP: state x·size + y (the learner's one-hot index).

    Returns:
        ``(mdp, states)``: the MDP (reward 1 for entering the goal, goal terminal) and the
        (S, 2) state vectors (x, y).
    """
    env = GridWorldEnv(size=size)
    ek = env.kernel()
    n = size * size
    states = np.array([divmod(s, size) for s in range(n)], dtype=np.float64)
    P = np.zeros((n, 4, n))
    R = np.zeros((n, 4))
    for s in range(n):
        for a in range(4):
            nxt = states[s].copy()
            R[s, a], _ = ek.step(nxt, a, ek.params, np.ones(4, np.uint64))  # deterministic
            P[s, a, int(nxt[0]) * size + int(nxt[1])] = 1.0
    terminal = np.zeros(n, bool)
    terminal[n - 1] = True
    return mdp.FiniteMDP(P, R, gamma, terminal), states


def predicted_shaping(config: SparseAdviceConfig, nu: float, policy=None, step: bool = False):
    """Exact 𝓕 (Eq. 21 with the ν term) and R† on the grid, both (S, A).

    Args:
        policy: π (S, A); default the uniform policy of part 1.
        step: Add the learner's own-step term: when (s', a') = (s, a) (a move into the border
            repeated), Eq. 13 reads Φ_{t+1}(s, a) = Φ_t(s, a) + β δ^Φ, which adds
            γ β P(s|s, a) π(a|s) E[δ^Φ | s, a, s] to 𝓕, δ^Φ = −R†(s, a, s) + (νγ − 1) Φ^π(s, a).
    """
    task, states = grid_mdp(config.size, config.gamma)
    r_dag = config.c * mdp.tabulate_signal(config.signal(), states, 4)
    pi = mdp.uniform_policy(task) if policy is None else policy
    phi = mdp.advice_potential(task, pi, r_dag, nu)
    f = mdp.predicted_expected_shaping(task, pi, r_dag, nu, phi=phi)
    if step:
        n = task.n_states
        stay = task.P[np.arange(n), :, np.arange(n)]  # P(s | s, a), (S, A)
        r_stay = r_dag[np.arange(n), :, np.arange(n)]
        delta = -r_stay + (nu * config.gamma - 1.0) * phi
        f = f + config.gamma * config.beta * stay * pi * delta
        f[task.terminal] = 0.0
    expected = np.einsum("ijk,ijk->ij", task.P, r_dag)  # R†(s, a) = E[R†(s, a, s')]
    expected[task.terminal] = 0.0
    return f, expected


@njit(cache=True)
def _step_all(step, params, states, actions, active, rewards, terminated, rng):
    for r in range(states.shape[0]):
        if active[r]:  # the env kernel draws from the run's stream, as in the compiled loop
            rewards[r], terminated[r] = step(states[r], actions[r], params, rng[r])


def measure_shaping(config: SparseAdviceConfig, nu: float) -> tuple[np.ndarray, np.ndarray]:
    """Part 1: the mean shaping reward each run receives per state-action under ε = 1.

    Returns:
        ``(mean, count)``: (runs, S, A) mean received shaping f (NaN where unvisited) and the
        number of visits, over the measurement episodes.
    """
    env = GridWorldEnv(size=config.size, max_steps=config.max_steps)
    ek = env.kernel()
    runs, n = config.runs, config.size * config.size
    agent = SarsaAgent(
        4, one_hot((config.size, config.size)),
        [Advisor("dynamic-pb-vf", signal=config.signal(), c=config.c, beta=config.beta, nu=nu)],
        runs=runs, gamma=config.gamma, epsilon=1.0,
        alpha=StepSize(config.alpha, 1.0, form="constant"),
        seed=np.random.SeedSequence(config.seed).spawn(runs), threads=1,
    )
    total = config.warmup_episodes + config.measure_episodes
    sums = np.zeros((runs, n, 4))
    counts = np.zeros((runs, n, 4))
    s = np.zeros((runs, 2))
    a = agent.act(s)
    done_eps = np.zeros(runs, dtype=np.int64)
    steps = np.zeros(runs, dtype=np.int64)
    rewards = np.zeros(runs)
    term = np.zeros(runs, dtype=np.bool_)
    rows = np.arange(runs)
    while (done_eps < total).any():
        active = done_eps < total
        s2 = s.copy()
        term[:] = False
        _step_all(ek.step, ek.params, s2, a, active, rewards, term, agent.rng)
        steps += active
        a2, f = agent.learn(s, a, rewards, s2, term, active)
        logged = active & (done_eps >= config.warmup_episodes)
        idx = (s[:, 0] * config.size + s[:, 1]).astype(np.int64)
        np.add.at(sums, (rows[logged], idx[logged], a[logged]), f[logged, 0])
        np.add.at(counts, (rows[logged], idx[logged], a[logged]), 1.0)
        done = active & (term | (steps >= config.max_steps))
        agent.end_episode(done)
        done_eps += done
        s, a = s2, a2
        if done.any():
            s[done] = 0.0
            steps[done] = 0
            restart = done & (done_eps < total)
            a[restart] = agent.act(s, active=restart)[restart]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 0, sums / counts, np.nan)
    return mean, counts


def _nanmean(x):
    """Mean over runs (axis 0) of the visited entries, 0 where none (no warning)."""
    seen = ~np.isnan(x)
    return np.where(seen, x, 0.0).sum(axis=0) / seen.sum(axis=0).clip(1)


def _nanstd(x):
    """Standard deviation (ddof = 1) over runs of the visited entries, 0 with < 2."""
    seen = ~np.isnan(x)
    n = seen.sum(axis=0)
    m = _nanmean(x)
    ss = (np.where(seen, x - m, 0.0) ** 2).sum(axis=0)
    return np.sqrt(ss / (n - 1).clip(1))


def compare_shaping(config: SparseAdviceConfig, nu: float) -> dict:
    """Part 1 for one ν: measured vs predicted 𝓕 per state-action, and the shaping outside R†.

    Returns:
        A row: ν, the largest |z| = |measured − predicted| / se over the pairs, the share of
        pairs within 3 se, and the mean |𝓕| where R† = 0, predicted and measured.
    """
    measured, counts = measure_shaping(config, nu)
    eq21, r_dag = predicted_shaping(config, nu)
    predicted, _ = predicted_shaping(config, nu, step=True)
    task, _ = grid_mdp(config.size, config.gamma)
    ok = (counts > 0).sum(axis=0) >= 2
    ok[task.terminal] = False
    runs_seen = (counts > 0).sum(axis=0).clip(2)
    with np.errstate(invalid="ignore"):
        mean = np.where(ok, _nanmean(measured), np.nan)
        se = np.where(ok, _nanstd(measured) / np.sqrt(runs_seen), np.nan)
    diff = np.abs(mean - predicted)
    # A pair whose every sample is the same (se = 0) must match exactly (to rounding).
    z = np.where(se[ok] > 0, diff[ok] / np.where(se[ok] > 0, se[ok], 1.0),
                 np.where(diff[ok] < 1e-9, 0.0, np.inf))
    outside = ok & (r_dag == 0)
    return {
        "nu": nu,
        "pairs compared": int(ok.sum()),
        "max |z|": float(z.max()),
        "within 3 se": float(np.mean(z <= 3.0)),
        "rms error": float(np.sqrt(np.mean(diff[ok] ** 2))),
        "rms error vs Eq. 21 alone": float(np.sqrt(np.mean((mean - eq21)[ok] ** 2))),
        "mean |F| where R† = 0, predicted": float(np.abs(predicted[outside]).mean()),
        "mean |F| where R† = 0, measured": float(np.abs(mean[outside]).mean()),
        "pairs with R† = 0 and |F| > 3 se": int(
            (np.abs(mean[outside]) > 3 * se[outside]).sum()),
    }


def learner_id(nu: float | None) -> str:
    """The variant id of the learner advised at ν: ``nu=<ν>``, or ``base`` (no advice)."""
    return "base" if nu is None else f"nu={nu:g}"


def labels(config: SparseAdviceConfig) -> dict[str, str]:
    """The learners' labels: ``Base`` and ``ν = <ν>``."""
    return {"base": "Base", **{learner_id(nu): f"ν = {nu:g}" for nu in config.nus}}


def run_learning(config: SparseAdviceConfig, nu: float | None) -> pd.DataFrame:
    """Part 2: ε-greedy learners advised at ν (None: no advice) by ``config.learning_method``."""
    advisors = [] if nu is None else [
        Advisor(config.learning_method, signal=config.signal(), c=config.c, beta=config.beta,
                nu=nu)
    ]
    agent = SarsaAgent(
        4, one_hot((config.size, config.size)), advisors, runs=config.runs,
        gamma=config.gamma, epsilon=config.epsilon,
        alpha=StepSize(config.alpha, 1.0, form="constant"),
        seed=np.random.SeedSequence(config.seed).spawn(config.runs),
    )
    env = GridWorldEnv(size=config.size, max_steps=config.max_steps)
    log = agent.run(env, config.episodes, progress=False)
    return log.to_frame(variant=learner_id(nu))


def stuck_runs(frame: pd.DataFrame, config: SparseAdviceConfig) -> pd.DataFrame:
    """Per learner, the runs whose last 10 episodes average more than twice the shortest path.

    Each count is compared with the last ν's (the paper's ν = 1 by default) by Fisher's exact
    test (two-sided). Learners are named as ``frame`` names them (ids, or labels).
    """
    from scipy.stats import fisher_exact

    limit = 4 * (config.size - 1)  # twice the shortest path from corner to corner
    last = frame[frame.episode >= frame.episode.max() - 9]
    means = last.groupby(["variant", "run"], sort=False).steps.mean()
    stuck = (means > limit).groupby(level="variant", sort=False).agg(["sum", "count"])
    ref = learner_id(config.nus[-1])
    if ref not in stuck.index:  # a frame of labels
        ref = labels(config)[ref]
    rows = []
    for variant, (k, n) in stuck.iterrows():
        k_ref, n_ref = stuck.loc[ref]
        p = fisher_exact([[k, n - k], [k_ref, n_ref - k_ref]]).pvalue
        rows.append({"learner": variant, "runs stuck": int(k), "runs": int(n),
                     f"p against {ref}": "" if variant == ref else f"{p:.2g}"})
    return pd.DataFrame(rows)


def _tasks(config: SparseAdviceConfig) -> tuple[list[str], list[str]]:
    """The records of part 1 (one per ν) and of part 2 (one per learner)."""
    shaping = [f"shaping/nu={nu:g}" for nu in config.nus]
    learning = ["learning/base"] + [f"learning/nu={nu:g}" for nu in config.nus]
    return shaping, learning


def _store(config: SparseAdviceConfig, out) -> ResultStore:
    shaping, learning = _tasks(config)
    return ResultStore(out, config, experiment="nu-sweep", tasks=[*shaping, *learning])


def run_nu_sweep(
    config: SparseAdviceConfig | None = None,
    out: str | Path = "results/nu-sweep",
    progress=None,
) -> None:
    """Run (or resume) both parts' records: part 1's comparison per ν, part 2's learners."""
    config = config or SparseAdviceConfig()
    store = _store(config, out)
    shaping, learning = _tasks(config)
    for name, nu in zip(shaping, config.nus, strict=True):
        if not store.has(name):
            store.save(name, pd.DataFrame([compare_shaping(config, nu)]))
    for task, nu in zip(learning, [None, *config.nus], strict=True):
        if not store.has(task):
            store.save(task, run_learning(config, nu))


def report_nu_sweep(config: SparseAdviceConfig | None = None,
                    out: str | Path = "results/nu-sweep") -> pd.DataFrame:
    """Write the ν sweep's summary.md, CSVs and figures from its records in ``out``.

    Returns:
        Part 1's table: one row per ν (see :func:`compare_shaping`).
    """
    config = config or SparseAdviceConfig()
    store = _store(config, out)
    shaping_tasks, learning_tasks = _tasks(config)
    out = Path(out)
    shaping = store.load_all(shaping_tasks)
    exact = []
    for nu in config.nus:
        f, r_dag = predicted_shaping(config, nu)
        zero = r_dag == 0
        exact.append({"nu": nu, "pairs with R† = 0": int(zero.sum()),
                      "of them with 𝓕 ≠ 0 (exact)": int((np.abs(f[zero]) > 1e-12).sum()),
                      "max |𝓕| where R† = 0": float(np.abs(f[zero]).max()),
                      "share of Σ|𝓕| outside R†": float(np.abs(f[zero]).sum() / np.abs(f).sum())})
    exact = pd.DataFrame(exact)
    frame = store.load_all(learning_tasks)
    atomic_write_text(out / "episodes.csv", frame.to_csv(index=False))
    shown_frame = relabel(frame, labels(config))
    tests = paired_tests(shown_frame)
    atomic_write_text(out / "tests.csv", tests.to_csv(index=False))
    atomic_write_text(out / "shaping.csv", shaping.to_csv(index=False))
    atomic_write_text(out / "exact.csv", exact.to_csv(index=False))
    plot_learning_curves(shown_frame, path=out / "nu-sweep-learning.png", logy=True,
                         title=f"Sparse advice, {config.size}x{config.size} grid: steps per "
                         "episode by ν")
    _plot_shaping_maps(config, out / "nu-sweep-shaping.png")
    parts = [
        "# ν sweep on sparse advice (γ^Φ = νγ)", "", config_line(config), "",
        "## Exact expected shaping on the MDP, uniform policy (Eq. 21 with the ν term)", "",
        to_markdown(exact.round(4), index=False), "",
        "## Received shaping per state-action against the prediction (ε = 1)", "",
        to_markdown(shaping.round(4), index=False), "",
        "## Learning (ε-greedy): steps per episode, mean ± se over runs", "",
        to_markdown(format_mean_se(summary_table(shown_frame))), "",
        "Paired t-tests on the per-run sums of steps:", "",
        to_markdown(format_tests(tests), index=False), "",
        f"Runs still off the shortest path at the end (mean steps over the last 10 episodes "
        f"above twice the shortest path, {4 * (config.size - 1)}), and Fisher's exact test "
        f"of each count against ν = {config.nus[-1]:g}'s:", "",
        to_markdown(stuck_runs(shown_frame, config), index=False), "",
        "![learning](nu-sweep-learning.png)", "![shaping](nu-sweep-shaping.png)", "",
    ]
    atomic_write_text(out / "summary.md", "\n".join(parts))
    return shaping


def reproduce_nu_sweep(
    config: SparseAdviceConfig | None = None,
    out: str | Path = "results/nu-sweep",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) both parts of the ν sweep; write summary.md, CSVs and figures
    (:func:`run_nu_sweep`, then :func:`report_nu_sweep`).

    Returns:
        Part 1's table: one row per ν (see :func:`compare_shaping`).
    """
    config = config or SparseAdviceConfig()
    run_nu_sweep(config, out, progress)
    return report_nu_sweep(config, out)


def _plot_shaping_maps(config: SparseAdviceConfig, path: Path) -> None:
    """Exact max_a 𝓕(s, a) on the grid for each ν: where the learner is shaped."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.0 * len(config.nus), 3.2), layout="constrained")
    axes = fig.subplots(1, len(config.nus), squeeze=False)[0]
    maps = [predicted_shaping(config, nu)[0] for nu in config.nus]
    vmax = max(np.abs(m).max() for m in maps)
    for ax, nu, f in zip(axes, config.nus, maps, strict=True):
        grid = np.abs(f).max(axis=1).reshape(config.size, config.size).T  # rows = y
        im = ax.imshow(grid, vmin=0.0, vmax=vmax, cmap="viridis")
        for x, y in config.cells:
            ax.plot(x, y, "r+", markersize=10)
        ax.set_title(f"ν = {nu:g}: max_a |𝓕(s, a)|")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=list(axes), shrink=0.8)
    save_figure(fig, path, dpi=120)
