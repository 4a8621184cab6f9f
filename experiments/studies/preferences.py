"""Preferences c_1 < … < c_k: one reward Σ c_i R†_i with one Φ, or one advisor (Φ_i) per signal
(``preferences``).

The paper's Discussion leaves the choice open. Both forms use dynamic advice (Eqs. 10-13):

* ``sum``: one advisor whose signal is :class:`advice.signals.SumSignal`
  Σ_i c_i R†_i, c = 1, one Φ;
* ``per-signal``: one advisor per signal, advisor i with c_i and its own Φ_i;
* ``per-signal-own-beta``: the same with a step size β_i per advisor (only this form can);
* ``strongest-only``: the signal with the largest c_i alone (on the cart-pole the paper's
  lean rule); ``base``: none.

With one β, one ν and TD(0), Φ's update (Eq. 11) and the shaping (Eq. 13) are linear in the
reward, so Σ_i Φ_i = Φ and Σ_i f_i = f on the same trajectory: the two forms are one learner up
to rounding, and only rounding (which breaks the greedy ties differently) separates their runs.
What the per-signal form adds is visibility and control: each Φ_i's own convergence, logged
here after every episode as its relative change ``Σ|Φ_i^e − Φ_i^{e−1}| / Σ|Φ_i^e|`` over the
agent's weights (``SarsaAgent.phi[:, i]``), and a β_i of its own.

Tasks: the 20 × 20 grid (right, down, and the weaker "moves" signal) and the cart-pole (the
paper's lean rule and a centring rule, with x tiled so that Φ and Q can see the position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from advice import Advisor, SarsaAgent, StepSize, one_hot, signals
from advice.advisor import check_advisor_parameter
from advice.registry import RegistryError
from advice.signals import SumSignal
from advice.validation import check_choice, check_int, check_names, check_number
from envs import GridWorldEnv
from envs.cart_pole import CartPoleEnv
from envs.cart_pole_plugins import CART_POLE_VARIABLES, cart_pole_tiling
from experiments.config import check_bounds
from experiments.labels import relabel
from experiments.plots import plot_learning_curves
from experiments.resources import Footprint, grid_learner
from experiments.statistics import paired_tests, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, format_tests, to_markdown

__all__ = [
    "FORM_LABELS",
    "PREFERENCE_TASKS",
    "PREFERENCE_VARIANTS",
    "PreferenceConfig",
    "convergence_episodes",
    "preference_advisors",
    "run_preference_task",
    "labels",
    "report_preferences",
    "reproduce_preferences",
    "run_preferences",
]

PREFERENCE_TASKS = ("grid", "cart-pole")
PREFERENCE_VARIANTS = ("base", "strongest-only", "sum", "per-signal", "per-signal-own-beta")
#: How the tables and figures name each form (records name it by its id).
FORM_LABELS = {
    "base": "Base",
    "strongest-only": "Strongest signal only",
    "sum": "One Φ on Σ c_i R†_i",
    "per-signal": "One Φ_i per signal",
    "per-signal-own-beta": "One Φ_i per signal, own β_i",
}


@dataclass(frozen=True)
class PreferenceConfig:
    """Preferences as one summed reward with one Φ, or as one advisor per signal."""

    runs: int = 50
    """Independent runs per variant."""
    tasks: tuple[str, ...] = PREFERENCE_TASKS
    """Tasks to run: "grid", "cart-pole"."""
    variants: tuple[str, ...] = PREFERENCE_VARIANTS
    """Forms to compare (see the module docstring)."""
    convergence_threshold: float = 0.05
    """Φ_i counts as converged in the first episode whose relative change is below this."""
    grid_episodes: int = 100
    """Grid: episodes per run."""
    grid_size: int = 20
    """Grid: side of the grid."""
    grid_max_steps: int = 10000
    """Grid: steps after which an episode is cut off."""
    grid_gamma: float = 0.99
    """Grid: discount γ (the paper's)."""
    grid_alpha: float = 0.05
    """Grid: α_0 of Q, decaying per episode by τ = 0.999 (the paper's)."""
    grid_epsilon: float = 0.1
    """Grid: ε (the paper's)."""
    grid_signals: tuple[str, ...] = ("grid/moves-v0", "grid/right-v0", "grid/down-v0")
    """Grid: the signals, weakest preference first."""
    grid_c: tuple[float, ...] = (0.25, 0.5, 1.0)
    """Grid: the preferences c_1 < c_2 < c_3 of the signals."""
    grid_beta: float = 0.1
    """Grid: β of every Φ (the paper's)."""
    grid_own_betas: tuple[float, ...] = (0.4, 0.2, 0.1)
    """Grid, ``per-signal-own-beta``: β_i of each Φ_i."""
    cp_episodes: int = 100
    """Cart-pole: episodes per run."""
    cp_max_steps: int = 10000
    """Cart-pole: steps after which the pole counts as balanced (the paper's)."""
    cp_gamma: float = 0.8
    """Cart-pole: discount γ (the paper's second column)."""
    cp_lam: float = 0.9
    """Cart-pole: λ of Q's traces (the paper's)."""
    cp_alpha: float = 0.05
    """Cart-pole: α_0 of Q, decaying per episode by τ = 0.999 (the paper's)."""
    cp_epsilon: float = 0.1
    """Cart-pole: ε (the paper's)."""
    cp_signals: tuple[str, ...] = ("cart-pole/centre-v0", "cart-pole/lean-v0")
    """Cart-pole: the signals, weakest preference first."""
    cp_c: tuple[float, ...] = (0.05, 0.1)
    """Cart-pole: the preferences c_1 < c_2 (the lean rule at the paper's 0.1)."""
    cp_beta: float = 0.2
    """Cart-pole: β of every Φ (the paper's)."""
    cp_own_betas: tuple[float, ...] = (0.4, 0.2)
    """Cart-pole, ``per-signal-own-beta``: β_i of each Φ_i."""
    cp_tiling: tuple[str, ...] = ("x", "xi", "xi_dot")
    """Cart-pole: tiled variables (x too, so that the centring advice can be represented)."""
    seed: int = 0
    """Root seed; run i of every variant uses the i-th spawned SeedSequence."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, max(self.grid_episodes, self.cp_episodes),
                         (grid_learner(self.grid_size),),
                         advisors=max(1, len(self.grid_signals), len(self.cp_signals)),
                         tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_int("runs", self.runs, low=2)
        for name in ("tasks", "variants", "grid_signals", "cp_signals", "cp_tiling"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        for name in ("grid_c", "grid_own_betas", "cp_c", "cp_own_betas"):
            object.__setattr__(self, name, tuple(float(x) for x in getattr(self, name)))
        for name, allowed in (("tasks", PREFERENCE_TASKS), ("variants", PREFERENCE_VARIANTS)):
            check_names(name, getattr(self, name), allowed)
        check_number("convergence_threshold", self.convergence_threshold, 0.0, None,
                     low_open=True)
        for p in ("grid", "cp"):
            check_int(f"{p}_episodes", getattr(self, f"{p}_episodes"), low=1)
            check_int(f"{p}_max_steps", getattr(self, f"{p}_max_steps"), low=1)
            check_number(f"{p}_gamma", getattr(self, f"{p}_gamma"), 0.0, 1.0)
            check_number(f"{p}_alpha", getattr(self, f"{p}_alpha"), 0.0, 1.0, low_open=True)
            check_number(f"{p}_epsilon", getattr(self, f"{p}_epsilon"), 0.0, 1.0)
            check_advisor_parameter("beta", getattr(self, f"{p}_beta"), f"{p}_beta")
            n = len(getattr(self, f"{p}_signals"))
            if n < 1:
                raise ValueError(f"{p}_signals must name at least one signal")
            for s in getattr(self, f"{p}_signals"):
                try:
                    signals.spec(s)  # a registered signal id
                except (RegistryError, TypeError) as exc:
                    raise ValueError(f"{p}_signals: {exc}") from None
            for name in (f"{p}_c", f"{p}_own_betas"):
                if len(getattr(self, name)) != n:
                    raise ValueError(
                        f"{name} must give one value per signal of {p}_signals ({n}); "
                        f"got {len(getattr(self, name))}"
                    )
            for b in getattr(self, f"{p}_own_betas"):
                check_advisor_parameter("beta", b, f"{p}_own_betas")
        check_int("grid_size", self.grid_size, low=2)
        check_number("cp_lam", self.cp_lam, 0.0, 1.0)
        for v in self.cp_tiling:
            check_choice("cp_tiling", v, CART_POLE_VARIABLES)
        check_int("seed", self.seed, low=0)
        check_bounds(self)


def _task_params(config: PreferenceConfig, task: str) -> dict:
    p = "grid" if task == "grid" else "cp"
    return {k: getattr(config, f"{p}_{k}") for k in
            ("signals", "c", "beta", "own_betas", "episodes", "gamma", "alpha", "epsilon")}


def preference_advisors(config: PreferenceConfig, task: str, variant: str) -> list[Advisor]:
    """The advisors of one form on one task (all dynamic PB VF advice, Eqs. 10-13)."""
    check_choice("task", task, PREFERENCE_TASKS)
    check_choice("variant", variant, PREFERENCE_VARIANTS)
    tp = _task_params(config, task)
    names = [s.split("/")[-1].removesuffix("-v0") for s in tp["signals"]]
    if variant == "base":
        return []
    if variant == "strongest-only":
        k = int(np.argmax(tp["c"]))
        return [Advisor("dynamic-pb-vf", signal=tp["signals"][k], c=tp["c"][k],
                        beta=tp["beta"], name=names[k])]
    if variant == "sum":
        signal = SumSignal(tp["signals"], tp["c"])
        return [Advisor("dynamic-pb-vf", signal=signal, c=1.0, beta=tp["beta"], name="sum")]
    betas = tp["own_betas"] if variant == "per-signal-own-beta" else (tp["beta"],) * len(names)
    return [
        Advisor("dynamic-pb-vf", signal=s, c=c, beta=b, name=n)
        for s, c, b, n in zip(tp["signals"], tp["c"], betas, names, strict=True)
    ]


def _agent_and_env(config: PreferenceConfig, task: str, variant: str):
    tp = _task_params(config, task)
    seeds = np.random.SeedSequence(config.seed).spawn(config.runs)
    common = dict(advisors=preference_advisors(config, task, variant), runs=config.runs,
                  gamma=tp["gamma"], epsilon=tp["epsilon"], alpha=StepSize(tp["alpha"], 0.999),
                  seed=seeds)
    if task == "grid":
        env = GridWorldEnv(size=config.grid_size, max_steps=config.grid_max_steps)
        agent = SarsaAgent(4, one_hot((config.grid_size, config.grid_size)), **common)
    else:
        env = CartPoleEnv(tau=0.005, integrator="semi-implicit", max_steps=config.cp_max_steps)
        agent = SarsaAgent(2, cart_pole_tiling(config.cp_tiling), lam=config.cp_lam, **common)
    return agent, env


def run_preference_task(config: PreferenceConfig, task: str, variant: str, progress=None):
    """Run one form on one task, an episode at a time, logging each Φ_i's change.

    Returns:
        ``(episodes, phi)``: the tidy steps frame (variant, run, episode, steps, return,
        shaping) and one row per (run, episode, advisor) with ``change`` = Σ|Φ_i^e − Φ_i^{e−1}|
        and ``norm`` = Σ|Φ_i^e| over the weights, and ``relative`` = change / norm.
    """
    agent, env = _agent_and_env(config, task, variant)
    n_episodes = _task_params(config, task)["episodes"]
    runs, n_adv = config.runs, len(agent.advisors)
    steps = np.zeros((runs, n_episodes), dtype=np.int64)
    returns = np.zeros((runs, n_episodes))
    shaping = np.zeros((runs, n_episodes))
    change = np.zeros((runs, n_episodes, n_adv))
    norm = np.zeros((runs, n_episodes, n_adv))
    previous = agent.phi[:, :n_adv].copy()
    for e in range(n_episodes):
        log = agent.run(env, 1, progress=False)
        steps[:, e], returns[:, e] = log.steps[:, 0], log.returns[:, 0]
        shaping[:, e] = log.shaping[:, 0].sum(axis=1)
        current = agent.phi[:, :n_adv]
        change[:, e] = np.abs(current - previous).sum(axis=(2, 3))
        norm[:, e] = np.abs(current).sum(axis=(2, 3))
        previous = current.copy()
    grid = np.meshgrid(np.arange(runs), np.arange(n_episodes), indexing="ij")
    episodes = pd.DataFrame({
        "task": task, "variant": variant, "run": grid[0].ravel(), "episode": grid[1].ravel(),
        "steps": steps.ravel(), "return": returns.ravel(), "shaping": shaping.ravel(),
    })
    rows = []
    for k, name in enumerate(agent.advisor_names[:n_adv]):
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(norm[:, :, k] > 0, change[:, :, k] / norm[:, :, k], 0.0)
        rows.append(pd.DataFrame({
            "task": task, "variant": variant, "advisor": name, "run": grid[0].ravel(),
            "episode": grid[1].ravel(), "change": change[:, :, k].ravel(),
            "norm": norm[:, :, k].ravel(), "relative": rel.ravel(),
        }))
    phi = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["task", "variant", "advisor", "run", "episode", "change", "norm", "relative"])
    return episodes, phi


def convergence_episodes(phi: pd.DataFrame, threshold: float) -> pd.DataFrame:
    """Per (variant, advisor, run): the first (1-based) episode whose relative change of Φ_i
    is below ``threshold``; one more than the number of episodes if none is."""
    out = []
    for (variant, advisor, run), sub in phi.groupby(["variant", "advisor", "run"], sort=False):
        rel = sub.sort_values("episode")["relative"].to_numpy()
        below = np.flatnonzero(rel < threshold)
        out.append({"variant": variant, "advisor": advisor, "run": run,
                    "converged": int(below[0] + 1) if below.size else rel.size + 1})
    return pd.DataFrame(out)


def _convergence_section(phi: pd.DataFrame, config: PreferenceConfig) -> list[str]:
    """Tables of each Φ_i's convergence and paired tests between the advisors of one form."""
    conv = convergence_episodes(phi, config.convergence_threshold)
    rows = []
    for (variant, advisor), sub in conv.groupby(["variant", "advisor"], sort=False):
        x = sub.converged.to_numpy(float)
        rel = phi[(phi.variant == variant) & (phi.advisor == advisor)]
        early = rel[rel.episode < 10].groupby("run").relative.mean()
        late = rel[rel.episode >= rel.episode.max() - 9].groupby("run").relative.mean()
        rows.append({
            "form": variant, "Φ of": advisor,
            "converged by episode": f"{x.mean():.1f} ± {x.std(ddof=1) / math.sqrt(x.size):.1f}",
            "relative change, first 10": f"{early.mean():.4f}",
            "relative change, last 10": f"{late.mean():.4f}",
        })
    parts = [f"Convergence of each Φ (relative change Σ|ΔΦ|/Σ|Φ| per episode; converged in "
             f"the first episode where it is below {config.convergence_threshold:g}; mean ± "
             "se over runs):", "", to_markdown(pd.DataFrame(rows), index=False), ""]
    tests = []
    for variant, sub in conv.groupby("variant", sort=False):
        advisors = list(dict.fromkeys(sub.advisor))
        wide = sub.pivot(index="run", columns="advisor", values="converged")
        for i, a in enumerate(advisors):
            for b in advisors[i + 1:]:
                d = (wide[a] - wide[b]).to_numpy(float)
                p = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
                tests.append({"form": variant, "Φ_a": a, "Φ_b": b,
                              "mean episodes a − b": f"{d.mean():.1f}",
                              "Wilcoxon p": f"{p:.2g}", "n": d.size})
    if tests:
        parts += ["Paired Wilcoxon signed-rank tests between the advisors' convergence "
                  "episodes (same runs):", "", to_markdown(pd.DataFrame(tests), index=False), ""]
    return parts


def labels(config: PreferenceConfig) -> dict[str, str]:
    """The forms' labels (:data:`FORM_LABELS`)."""
    return {v: FORM_LABELS[v] for v in config.variants}


def _store(config: PreferenceConfig, out) -> ResultStore:
    return ResultStore(out, config, experiment="preferences", tasks=[
        name for t in config.tasks for v in config.variants
        for name in (f"{t}/{v}", f"{t}/{v}/phi")])


def run_preferences(
    config: PreferenceConfig | None = None,
    out: str | Path = "results/preferences",
    progress=None,
) -> None:
    """Run (or resume) the records: per task and form its steps (``<task>/<form>``) and each
    Φ_i's change (``<task>/<form>/phi``)."""
    config = config or PreferenceConfig()
    store = _store(config, out)
    for task in config.tasks:
        for variant in config.variants:
            name = f"{task}/{variant}"
            if not (store.has(name) and store.has(name + "/phi")):
                episodes, phi = run_preference_task(config, task, variant, progress)
                store.save(name + "/phi", phi)
                store.save(name, episodes)


def report_preferences(config: PreferenceConfig | None = None,
                       out: str | Path = "results/preferences") -> pd.DataFrame:
    """Write the preference study's summary.md, CSVs and figures from its records in ``out``.

    Returns:
        The paired t-tests on per-run sums of steps, all tasks (column ``task``).
    """
    config = config or PreferenceConfig()
    store = _store(config, out)
    names = labels(config)
    out = Path(out)
    parts = ["# Preferences: one Φ on Σ c_i R†_i, or one Φ_i per signal", "",
             config_line(config), ""]
    all_tests = []
    for task in config.tasks:
        frame = store.load_all([f"{task}/{v}" for v in config.variants])
        phis = [store.load(f"{task}/{v}/phi") for v in config.variants if v != "base"]
        phi = relabel(pd.concat(phis, ignore_index=True), names) if phis else None
        atomic_write_text(out / f"episodes-{task}.csv", frame.to_csv(index=False))
        frame = relabel(frame, names)
        longer = task == "cart-pole"
        tests = paired_tests(frame).assign(task=task)
        all_tests.append(tests)
        parts += [f"## {'Cart-pole' if longer else 'Grid world'}", "",
                  "Steps per episode (mean ± standard error over runs; "
                  f"{'more' if longer else 'fewer'} is better):", "",
                  to_markdown(format_mean_se(summary_table(frame))), "",
                  "Paired t-tests on the per-run sums of steps:", "",
                  to_markdown(format_tests(tests.drop(columns="task"), blank_nan=True),
                              index=False),
                  "(t and p are blank where every run of the two variants took the same "
                  "steps: identical runs.)", ""]
        plot_learning_curves(frame, path=out / f"preferences-{task}.png",
                             title=f"Preferences, {task}: steps per episode",
                             logy=not longer)
        if phi is not None and len(phi):
            atomic_write_text(out / f"phi-{task}.csv", phi.to_csv(index=False))
            parts += _convergence_section(phi, config)
            shown = phi.assign(variant=phi.variant + ": Φ of " + phi.advisor)
            plot_learning_curves(shown, path=out / f"preferences-{task}-phi.png",
                                 value="relative", smooth=1, logy=True,
                                 ylabel="Σ|ΔΦ_i| / Σ|Φ_i| per episode",
                                 title=f"Preferences, {task}: each Φ's relative change")
            parts += [f"![curves](preferences-{task}.png)",
                      f"![Φ change](preferences-{task}-phi.png)", ""]
    result = pd.concat(all_tests, ignore_index=True)
    atomic_write_text(out / "tests.csv", result.to_csv(index=False))
    atomic_write_text(out / "summary.md", "\n".join(parts))
    return result


def reproduce_preferences(
    config: PreferenceConfig | None = None,
    out: str | Path = "results/preferences",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) the preference study; write summary.md, CSVs and figures into ``out``
    (:func:`run_preferences`, then :func:`report_preferences`).

    Returns:
        The paired t-tests on per-run sums of steps, all tasks (column ``task``).
    """
    config = config or PreferenceConfig()
    run_preferences(config, out, progress)
    return report_preferences(config, out)
