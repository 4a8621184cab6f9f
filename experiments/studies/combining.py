"""Combining advisors: every rule on a good, a bad and a sparse advisor (grid), and on the
cart-pole's lean, centre and static advice (``advice reproduce combining``).

On each task three advisors, and every set of two or more of them, are combined by each rule,
beside the base learner and each advisor alone (all with the same seeds, so runs pair):

* ``sum``: one :class:`advice.SarsaAgent`, the advisors' shaping and biases added (the paper's
  way of using several advisors);
* ``weights``: the same with fixed weights θ_i = 1/k on the k advisors (their average;
  linear scalarization, Brys et al. 2017);
* ``switch-off``: the sum, every advisor's weight switched off after ``switch_off_after``
  episodes (:meth:`advice.Weight.off_after`; Φ and Q keep what they learned);
* ``majority``, ``rank``, ``confidence``: an :class:`advice.EnsembleAgent`, one Q per advisor,
  each learning on r + F_i, acting by majority vote, Borda rank vote, or on the most confident
  member (Brys, Nowé, Kudenko & Taylor 2014; :mod:`advice.ensemble_rules`). On the grid the
  features are one-hot, a single "tiling", so confidence uses the value gap
  (``single_tiling="gap"``, :mod:`advice.ensemble_rules`) unless ``grid_confidence`` says
  otherwise.

Grid (20 × 20, the paper's parameters): ``good`` is the paper's right-or-down advice,
``bad`` its opposite (left-or-up, away from the goal), ``sparse`` pays only for entering a few
cells on the diagonal. Cart-pole (the paper's parameters at γ = 0.8, x tiled too so that
the centring advice can be represented): ``lean`` is the paper's advice, ``centre`` pushes
towards the track's centre, and ``static`` is the static potential −ξ² (static PB, Eq. 7).
The signal advisors use ``method`` (default dynamic PB VF advice, Eqs. 10-13).

The report: steps per episode (mean ± s.e. over runs), paired t-tests on the per-run sums of
steps (the paper's test) of every condition against the base learner and of every rule
against ``sum`` on the same advisors, Holm-adjusted over all the tests of a task; wall time per
condition (what each rule costs); figures.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

from advice import Advisor, EnsembleAgent, SarsaAgent, StepSize, Weight, one_hot
from advice.advisor import check_advisor_parameter
from advice.ensemble import LEARNING
from advice.validation import check_choice, check_int, check_names, check_number
from envs import GridWorldEnv
from envs.cart_pole import CartPoleEnv
from envs.cart_pole_plugins import CART_POLE_VARIABLES, cart_pole_tiling
from experiments.config import check_bounds, plugin_params, registered
from experiments.plots import plot_learning_curves, save_figure
from experiments.resources import Footprint, grid_learner
from experiments.statistics import holm, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, to_markdown

__all__ = [
    "COMBINING_RULES",
    "COMBINING_TASKS",
    "ENSEMBLE_RULES",
    "CombiningConfig",
    "combining_conditions",
    "combining_tests",
    "comparisons",
    "declared_pairs",
    "labels",
    "make_condition",
    "report_combining",
    "reproduce_combining",
    "run_combining",
]

COMBINING_TASKS = ("grid", "cart-pole")
#: Rules of one shaped learner (a :class:`SarsaAgent`).
SHAPED_RULES = ("sum", "weights", "switch-off")
#: Rules of an ensemble (an :class:`EnsembleAgent`).
ENSEMBLE_RULES = ("majority", "rank", "confidence")
COMBINING_RULES = SHAPED_RULES + ENSEMBLE_RULES


def check_rules(name: str, values) -> tuple[str, ...]:
    """``values`` as distinct rules: the study's own (``switch-off``) or registered combination
    or ensemble rules; the error of an unknown one lists them all."""
    values = tuple(values)
    if values and all(v in SHAPED_RULES or registered(v, "combination rule")
                      or registered(v, "ensemble rule") for v in values):
        return check_names(name, values, dict.fromkeys(values))
    from advice import combinations, ensemble_rules

    known = dict.fromkeys(SHAPED_RULES + tuple(combinations.ids()) + tuple(ensemble_rules.ids()))
    return check_names(name, values, known)


def is_ensemble_rule(rule: str) -> bool:
    """Whether ``rule`` makes an :class:`EnsembleAgent` (an ensemble rule, not a combination
    rule or the study's ``switch-off``)."""
    return rule not in SHAPED_RULES and not registered(rule, "combination rule")


ADVISOR_NAMES = {"grid": ("good", "bad", "sparse"), "cart-pole": ("lean", "centre", "static")}


@dataclass(frozen=True)
class CombiningConfig:
    """Every combination rule on three advisors and each set of them, per task."""

    runs: int = 50
    """Independent runs per condition (runs pair across conditions: same seeds)."""
    tasks: tuple[str, ...] = COMBINING_TASKS
    """Tasks to run: "grid", "cart-pole"."""
    rules: tuple[str, ...] = COMBINING_RULES
    """Combination rules to compare (see the module docstring): the study's "switch-off", any
    registered combination rule (advice.combinations) or ensemble rule (advice.ensemble_rules)."""
    rule_params: tuple[str, ...] = ()
    """Parameters of plugin rules, "ID:KEY=VALUE" items ("linear:weights=0.5;0.5")."""
    method: str = "dynamic-pb-vf"
    """Shaping method of the signal advisors (any registered method that reads a signal)."""
    switch_off_after: int = 20
    """``switch-off``: episodes after which every advisor's weight is 0."""
    ensemble_learning: str = "off-policy"
    """How ensemble members learn: "off-policy" (Q-learning, Watkins Q(λ)) or "on-policy"."""
    ensemble_unshaped: bool = False
    """Add an unshaped member (learning on r alone) to every ensemble."""
    grid_advisors: tuple[str, ...] = ADVISOR_NAMES["grid"]
    """Grid: which of its advisors ("good", "bad", "sparse") take part."""
    cp_advisors: tuple[str, ...] = ADVISOR_NAMES["cart-pole"]
    """Cart-pole: which of its advisors ("lean", "centre", "static") take part."""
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
    grid_beta: float = 0.1
    """Grid: β of every Φ (the paper's)."""
    grid_good: str = "grid/right-down-v0"
    """Grid: the good advisor's signal (the paper's)."""
    grid_bad: str = "grid/left-up-v0"
    """Grid: the bad advisor's signal (away from the goal)."""
    grid_sparse_cells: tuple[tuple[int, int], ...] = ((5, 5), (10, 10), (15, 15))
    """Grid: the sparse advisor pays 1 for entering one of these (x, y) cells."""
    grid_confidence: str = "gap"
    """Grid: the confidence rule's ``single_tiling`` on one-hot features ("gap" or "error")."""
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
    cp_beta: float = 0.2
    """Cart-pole: β of every Φ (the paper's)."""
    cp_lean_c: float = 0.1
    """Cart-pole: c of the lean advice (the paper's)."""
    cp_centre_c: float = 0.05
    """Cart-pole: c of the centring advice."""
    cp_static_scale: float = 1.0
    """Cart-pole: the static potential Φ(s) = −scale·ξ²."""
    cp_tiling: tuple[str, ...] = ("x", "xi", "xi_dot")
    """Cart-pole: tiled variables (x too, so that the centring advice can be represented)."""
    seed: int = 0
    """Root seed; run i of every condition uses the i-th spawned SeedSequence."""

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, max(self.grid_episodes, self.cp_episodes),
                         (grid_learner(self.grid_size),))

    def __post_init__(self):
        check_int("runs", self.runs, low=2)
        for name in ("tasks", "rules", "cp_tiling", "grid_advisors", "cp_advisors"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        check_names("tasks", self.tasks, COMBINING_TASKS)
        check_rules("rules", self.rules)
        object.__setattr__(self, "rule_params", tuple(self.rule_params))
        plugin_params("rule_params", self.rule_params, ("combination rule", "ensemble rule"))
        check_names("grid_advisors", self.grid_advisors, ADVISOR_NAMES["grid"])
        check_names("cp_advisors", self.cp_advisors, ADVISOR_NAMES["cart-pole"])
        from advice import methods

        check_choice("method", self.method, methods.ids())
        if not methods.make(self.method).needs_signal:
            raise ValueError(f"method must be a shaping method that reads a signal; got "
                             f"{self.method!r}")
        check_int("switch_off_after", self.switch_off_after, low=0)
        check_choice("ensemble_learning", self.ensemble_learning, LEARNING)
        if not isinstance(self.ensemble_unshaped, (bool, np.bool_)):
            raise ValueError(f"ensemble_unshaped must be true or false; got "
                             f"{self.ensemble_unshaped!r}")
        for p in ("grid", "cp"):
            check_int(f"{p}_episodes", getattr(self, f"{p}_episodes"), low=1)
            check_int(f"{p}_max_steps", getattr(self, f"{p}_max_steps"), low=1)
            check_number(f"{p}_gamma", getattr(self, f"{p}_gamma"), 0.0, 1.0)
            check_number(f"{p}_alpha", getattr(self, f"{p}_alpha"), 0.0, 1.0, low_open=True)
            check_number(f"{p}_epsilon", getattr(self, f"{p}_epsilon"), 0.0, 1.0)
            check_advisor_parameter("beta", getattr(self, f"{p}_beta"), f"{p}_beta")
        check_int("grid_size", self.grid_size, low=2)
        from advice import signals

        for name in ("grid_good", "grid_bad"):
            check_choice(name, getattr(self, name), signals.ids())
        cells = tuple(tuple(c) for c in self.grid_sparse_cells)
        if not cells:
            raise ValueError("grid_sparse_cells must list at least one (x, y) cell; got none")
        for c in cells if "sparse" in self.grid_advisors else ():
            if (len(c) != 2 or not all(isinstance(v, (int, np.integer)) for v in c)
                    or not all(0 <= v < self.grid_size for v in c)):
                raise ValueError(f"grid_sparse_cells must be (x, y) cells of the "
                                 f"{self.grid_size}x{self.grid_size} grid; got {c!r}")
        object.__setattr__(self, "grid_sparse_cells", tuple(tuple(int(v) for v in c)
                                                            for c in cells))
        check_choice("grid_confidence", self.grid_confidence, ("gap", "error"))
        check_number("cp_lam", self.cp_lam, 0.0, 1.0)
        check_number("cp_lean_c", self.cp_lean_c, 0.0, None)
        check_number("cp_centre_c", self.cp_centre_c, 0.0, None)
        check_number("cp_static_scale", self.cp_static_scale, 0.0, None)
        for v in self.cp_tiling:
            check_choice("cp_tiling", v, CART_POLE_VARIABLES)
        check_int("seed", self.seed, low=0)
        check_bounds(self)


def combining_conditions(config: CombiningConfig, task: str) -> list[str]:
    """The conditions of one task: ``base``, ``<advisor> alone`` for each advisor, and
    ``<a>+<b>[+<c>] / <rule>`` for every set of two or more advisors and every rule."""
    check_choice("task", task, COMBINING_TASKS)
    names = _advisor_names(config, task)
    out = ["base"] + [f"{n} alone" for n in names]
    for k in range(2, len(names) + 1):
        for subset in itertools.combinations(names, k):
            out += [f"{'+'.join(subset)} / {rule}" for rule in config.rules]
    return out


def _advisor_names(config: CombiningConfig, task: str) -> tuple[str, ...]:
    """The task's advisors that take part, in the task's order."""
    chosen = config.grid_advisors if task == "grid" else config.cp_advisors
    return tuple(n for n in ADVISOR_NAMES[task] if n in chosen)


def _advisor(config: CombiningConfig, task: str, name: str, weight=1.0) -> Advisor:
    if task == "grid":
        signal = {"good": config.grid_good, "bad": config.grid_bad}.get(name)
        if name == "sparse":
            from advice import signals

            signal = signals.make("grid/cells-v0", cells=config.grid_sparse_cells)
        return Advisor(config.method, signal=signal, beta=config.grid_beta, name=name,
                       weight=weight)
    if name == "static":
        from advice import potentials

        return Advisor("static-pb", potential=potentials.make(
            "cart-pole/angle-squared-v0", scale=config.cp_static_scale), name=name,
            weight=weight)
    signal, c = {"lean": ("cart-pole/lean-v0", config.cp_lean_c),
                 "centre": ("cart-pole/centre-v0", config.cp_centre_c)}[name]
    return Advisor(config.method, signal=signal, c=c, beta=config.cp_beta, name=name,
                   weight=weight)


def make_condition(config: CombiningConfig, task: str, condition: str):
    """The agent and environment of one condition (see :func:`combining_conditions`).

    Raises:
        ValueError: ``condition`` is not one of the task's conditions (the message lists them).
    """
    known = combining_conditions(config, task)
    if condition not in known:
        raise ValueError(f"condition must be one of {', '.join(known)}; got {condition!r}")
    if condition == "base":
        names, rule = [], "sum"
    elif condition.endswith(" alone"):
        names, rule = [condition.removesuffix(" alone")], "sum"
    else:
        subset, rule = condition.split(" / ")
        names = subset.split("+")
    seeds = np.random.SeedSequence(config.seed).spawn(config.runs)
    p = "grid" if task == "grid" else "cp"
    common = dict(runs=config.runs, gamma=getattr(config, f"{p}_gamma"),
                  epsilon=getattr(config, f"{p}_epsilon"),
                  alpha=StepSize(getattr(config, f"{p}_alpha"), 0.999), seed=seeds)
    if task == "grid":
        env = GridWorldEnv(size=config.grid_size, max_steps=config.grid_max_steps)
        n_actions, features = 4, one_hot((config.grid_size, config.grid_size))
    else:
        env = CartPoleEnv(tau=0.005, integrator="semi-implicit", max_steps=config.cp_max_steps)
        n_actions, features = 2, cart_pole_tiling(config.cp_tiling)
        common["lam"] = config.cp_lam
    weight = Weight.off_after(config.switch_off_after) if rule == "switch-off" else 1.0
    advisors = [_advisor(config, task, n, weight) for n in names]
    params = plugin_params("rule_params", config.rule_params,
                           ("combination rule", "ensemble rule")).get(rule)
    if is_ensemble_rule(rule):
        if rule == "confidence" and task == "grid":
            params = {"single_tiling": config.grid_confidence, **(params or {})}
        agent = EnsembleAgent(n_actions, features, advisors, rule=rule, rule_params=params,
                              learning=config.ensemble_learning,
                              unshaped=config.ensemble_unshaped, **common)
    elif rule == "weights":
        agent = SarsaAgent(n_actions, features, advisors, combination="weights",
                           combination_params={"weights": [1.0 / len(names)] * len(names)},
                           **common)
    elif rule in SHAPED_RULES:
        agent = SarsaAgent(n_actions, features, advisors, **common)
    else:
        agent = SarsaAgent(n_actions, features, advisors, combination=rule,
                           combination_params=params, **common)
    return agent, env


def run_condition(config: CombiningConfig, task: str, condition: str, progress=None):
    """Run one condition; returns its tidy frame (``variant`` = the condition) and the
    seconds its learning took (its step compiled or loaded beforehand, by one short episode
    of a throwaway agent, so the time is the rule's cost, not the compiler's)."""
    warm, warm_env = make_condition(
        dataclasses.replace(config, runs=2, grid_max_steps=10, cp_max_steps=10), task, condition)
    warm.run(warm_env, 1, progress=False)
    agent, env = make_condition(config, task, condition)
    episodes = config.grid_episodes if task == "grid" else config.cp_episodes
    start = time.perf_counter()
    log = agent.run(env, episodes, progress=progress)
    seconds = time.perf_counter() - start
    frame = log.to_frame(per_advisor=False, variant=condition, task=task)
    return frame, seconds


def declared_pairs(conditions) -> list[tuple[str, str]]:
    """The tests the study declares among ``conditions``: each condition against ``base``, and
    each rule against ``sum`` on the same advisors, as ``(a, b)`` pairs."""
    conditions = list(conditions)
    pairs = [(c, "base") for c in conditions if c != "base" and "base" in conditions]
    for c in conditions:
        if " / " in c and not c.endswith(" / sum"):
            ref = c.split(" / ")[0] + " / sum"
            if ref in conditions:
                pairs.append((c, ref))
    return pairs


def comparisons(config: CombiningConfig, variants) -> list[tuple[str, str]]:
    """The study's declared tests among the conditions ``variants`` (ids) of a directory
    (:attr:`experiments.results.ResultSpec.comparisons`): :func:`declared_pairs`."""
    return declared_pairs(variants)


def combining_tests(frame: pd.DataFrame, rules=COMBINING_RULES) -> pd.DataFrame:
    """Paired t-tests on per-run sums of steps: each condition against ``base``, and each rule
    against ``sum`` on the same advisors; p Holm-adjusted over all of them (``p_holm``).

    Returns:
        One row per test: ``a``, ``b``, ``mean_diff`` (mean over runs of sum_a − sum_b),
        ``t``, ``p``, ``p_holm``, ``n``.
    """
    sums = frame.groupby(["variant", "run"], sort=False)["steps"].sum().unstack("run")
    pairs = declared_pairs(list(dict.fromkeys(frame["variant"])))
    rows = []
    for a, b in pairs:
        d = (sums.loc[a] - sums.loc[b]).to_numpy(float)
        if np.all(d == 0):
            t, p = math.nan, 1.0
        else:
            res = stats.ttest_rel(sums.loc[a].to_numpy(float), sums.loc[b].to_numpy(float))
            t, p = float(res.statistic), float(res.pvalue)
        rows.append({"a": a, "b": b, "mean_diff": float(d.mean()), "t": t, "p": p,
                     "n": int(d.size)})
    tests = pd.DataFrame(rows, columns=["a", "b", "mean_diff", "t", "p", "n"])
    tests.insert(5, "p_holm", holm(tests["p"].to_numpy()) if len(tests) else [])
    return tests


def plot_conditions(frame: pd.DataFrame, path, title: str, lower_is_better: bool) -> Figure:
    """Mean steps per episode of every condition, ± 95 % intervals over runs, one row each."""
    per_run = frame.groupby(["variant", "run"], sort=False)["steps"].mean()
    conditions = list(dict.fromkeys(frame["variant"]))
    means = np.array([per_run.loc[c].mean() for c in conditions])
    n = np.array([per_run.loc[c].size for c in conditions])
    se = np.array([per_run.loc[c].std(ddof=1) for c in conditions]) / np.sqrt(n)
    half = se * stats.t.ppf(0.975, np.maximum(n - 1, 1))
    fig = Figure(figsize=(7.5, 0.28 * len(conditions) + 1.2))
    ax = fig.add_subplot()
    y = np.arange(len(conditions))[::-1]
    rules = [c.split(" / ")[1] if " / " in c else "alone" if "alone" in c else "base"
             for c in conditions]
    shown = ("base", "alone") + COMBINING_RULES
    shown += tuple(r for r in dict.fromkeys(rules) if r not in shown)
    palette = {r: f"C{i % 10}" for i, r in enumerate(shown)}
    for rule in dict.fromkeys(rules):
        k = [i for i, r in enumerate(rules) if r == rule]
        ax.errorbar(means[k], y[k], xerr=half[k], fmt="o", color=palette[rule], label=rule,
                    capsize=2)
    base = [i for i, c in enumerate(conditions) if c == "base"]
    if base:
        ax.axvline(means[base[0]], color="0.6", lw=0.8, ls="--")
    ax.set_yticks(y, conditions, fontsize=7)
    ax.set_xlabel("steps per episode, mean over episodes and runs ("
                  + ("fewer" if lower_is_better else "more") + " is better)")
    if lower_is_better:
        ax.set_xscale("log")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    save_figure(fig, path)
    return fig


def _shown(tests: pd.DataFrame) -> pd.DataFrame:
    return tests.assign(
        mean_diff=tests.mean_diff.map(lambda x: f"{x:.0f}"),
        t=tests.t.map(lambda x: "" if np.isnan(x) else f"{x:.2f}"),
        p=tests.p.map(lambda x: f"{x:.2g}"),
        p_holm=tests.p_holm.map(lambda x: f"{x:.2g}"),
    )


def labels(config: CombiningConfig) -> dict[str, str]:
    """The conditions' labels: their ids, which read as labels already."""
    return {c: c for t in config.tasks for c in combining_conditions(config, t)}


def _store(config: CombiningConfig, out) -> ResultStore:
    return ResultStore(out, config, experiment="combining", tasks=[
        f"{t}/{c}" for t in config.tasks for c in combining_conditions(config, t)])


def run_combining(
    config: CombiningConfig | None = None,
    out: str | Path = "results/combining",
    progress=None,
) -> None:
    """Run (or resume) the records, one per task and condition (``<task>/<condition>``).

    The seconds of each condition's learning (:func:`run_condition`) are measured by the run
    that computes its record and kept beside the records in ``timing.csv``.
    """
    config = config or CombiningConfig()
    store = _store(config, out)
    timing_path = Path(out) / "timing.csv"
    timing = _timing(timing_path)
    for task in config.tasks:
        for condition in combining_conditions(config, task):
            name = f"{task}/{condition}"
            if not store.has(name):
                frame, seconds = run_condition(config, task, condition, progress)
                store.save(name, frame)
                timing[(task, condition)] = seconds
                atomic_write_text(timing_path, pd.DataFrame(
                    [(t, c, x) for (t, c), x in timing.items()],
                    columns=["task", "condition", "seconds"]).to_csv(index=False))


def _timing(path: Path) -> dict:
    if not path.exists():
        return {}
    return pd.read_csv(path).set_index(["task", "condition"])["seconds"].to_dict()


def report_combining(config: CombiningConfig | None = None,
                     out: str | Path = "results/combining") -> pd.DataFrame:
    """Write the study's summary.md, CSVs and figures from its records in ``out``.

    Returns:
        The paired tests of every task (column ``task``; :func:`combining_tests`).
    """
    config = config or CombiningConfig()
    store = _store(config, out)
    out = Path(out)
    timing = _timing(out / "timing.csv")
    parts = ["# Combining advisors", "", config_line(config), ""]
    all_tests = []
    for task in config.tasks:
        conditions = combining_conditions(config, task)
        frame = store.load_all([f"{task}/{c}" for c in conditions])
        atomic_write_text(out / f"episodes-{task}.csv", frame.to_csv(index=False))
        longer = task == "cart-pole"
        tests = combining_tests(frame, config.rules).assign(task=task)
        all_tests.append(tests)
        table = format_mean_se(summary_table(frame))
        table["seconds"] = [f"{timing[(task, c)]:.1f}" if (task, c) in timing else ""
                            for c in table.index]
        parts += [f"## {'Cart-pole' if longer else 'Grid world'}", "",
                  "Steps per episode (mean ± standard error over runs; "
                  f"{'more' if longer else 'fewer'} is better) and the seconds of each "
                  "condition's learning:", "", to_markdown(table), "",
                  "Paired t-tests on the per-run sums of steps, Holm-adjusted over the task's "
                  "tests (t blank: identical runs):", "",
                  to_markdown(_shown(tests.drop(columns="task")), index=False), ""]
        plot_conditions(frame, out / f"combining-{task}.png",
                        f"Combining advisors, {task}", lower_is_better=not longer)
        every = "+".join(_advisor_names(config, task))
        shown = [c for c in conditions if " / " not in c or c.startswith(every + " /")]
        plot_learning_curves(frame[frame.variant.isin(shown)],
                             path=out / f"combining-{task}-curves.png",
                             title=f"Combining advisors, {task}: every advisor at once",
                             logy=not longer)
        parts += [f"![conditions](combining-{task}.png)",
                  f"![curves](combining-{task}-curves.png)", ""]
    result = pd.concat(all_tests, ignore_index=True)
    atomic_write_text(out / "tests.csv", result.to_csv(index=False))
    atomic_write_text(out / "summary.md", "\n".join(parts))
    return result


def reproduce_combining(
    config: CombiningConfig | None = None,
    out: str | Path = "results/combining",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) the combining study; write summary.md, CSVs and figures into ``out``
    (:func:`run_combining`, then :func:`report_combining`).

    Returns:
        The paired tests of every task (column ``task``).
    """
    config = config or CombiningConfig()
    run_combining(config, out, progress)
    return report_combining(config, out)
