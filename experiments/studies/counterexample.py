"""Behboudian et al.'s (2020) invariance study: does an advice method keep the optimal policy?
Its 2 × 2 counterexample (``counterexample``) here, and what the grid's version
(:mod:`experiments.studies.invariance_grid`) shares with it: the methods, the per-method
overrides, the task runner and the report.

Two tasks, each under good and bad advice:

* the 2 × 2 counterexample (``envs.counterexample``): the optimum takes 2 steps; *bad* advice
  rewards a loop worth about 1/(1 − γ) against the optimum's γ, *good* advice points along the
  optimal path. Dynamic PB VF advice as published (selection on Q + Φ_0 = Q) chases the bad
  advice round the loop; the corrected selection (Q + Φ_t) and PIES find the optimum.
* the 20 × 20 grid (``envs.grid_world``): good advice is the paper's right/down
  (``grid/right-down-v0``), bad advice its mirror left/up (``grid/left-up-v0``), which pays
  forever in the top-left corner.

Every method of a task runs with the same per-run seeds. Parameters can differ per method and
advice through ``overrides`` (entries like ``"bad/pies: alpha=0.1 beta=0.2 xi_episodes=5"``);
the shipped ``*-authors.toml`` presets hold the authors' own per-method values
(``experimental_config.ini`` of their public code).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd
from scipy import stats

from advice import Advisor, SarsaAgent, StepSize, one_hot
from advice.advisor import check_advisor_parameter
from advice.features import FeatureKernel
from advice.shaping.dynamic import PIES_XI_FORMS
from advice.validation import check_choice, check_int, check_names, check_number
from envs.counterexample import CounterexampleEnv
from experiments.config import check_bounds
from experiments.labels import method_labels, relabel
from experiments.plots import plot_learning_curves
from experiments.resources import Footprint
from experiments.statistics import paired_tests, summary_table
from experiments.store import ResultStore, atomic_write_text
from experiments.tables import config_line, format_mean_se, to_markdown

__all__ = ["ADVICES", "CONTRASTS", "CounterexampleConfig", "INVARIANCE_VARIANTS", "OVERRIDABLE",
           "check_common",
           "invariance_labels", "parse_overrides", "report_counterexample",
           "report_invariance", "reproduce_counterexample", "run_counterexample",
           "run_invariance", "run_invariance_task"]

INVARIANCE_VARIANTS = (
    "base", "non-pb-advice", "dynamic-pb-vf", "corrected-dpba", "pies", "pies-on-policy",
)
#: The two advices every method runs under, in this order.
ADVICES = ("bad", "good")
#: Fields an ``overrides`` entry may set, per method and advice.
OVERRIDABLE = ("alpha", "beta", "xi_episodes")
#: Pairs whose difference is tested in every summary: (a, b, what the difference is).
CONTRASTS = (
    ("corrected-dpba", "dynamic-pb-vf", "cost of the corrected selection"),
    ("pies", "dynamic-pb-vf", "PIES against DPBA as published"),
    ("pies", "pies-on-policy", "the two forms of PIES"),
)


def parse_overrides(overrides, variants, advices=("bad", "good")) -> dict:
    """``overrides`` entries as ``{(advice, variant): {field: value}}``.

    Each entry is ``"VARIANT: field=value ..."`` (both advices) or ``"ADVICE/VARIANT: ..."``;
    fields are those of :data:`OVERRIDABLE`. A later entry wins over an earlier one for the
    same field. Errors name the entry, what is wrong and what is allowed.
    """
    out: dict = {}
    for i, entry in enumerate(overrides):
        where = f"overrides[{i}] = {entry!r}"
        head, sep, body = str(entry).partition(":")
        if not sep or not body.strip():
            raise ValueError(f"{where}: write it as 'VARIANT: field=value ...' or "
                             "'ADVICE/VARIANT: field=value ...', like 'bad/pies: alpha=0.1'")
        advice, slash, variant = head.strip().rpartition("/")
        variant = variant.strip()
        if variant not in variants:
            raise ValueError(f"{where}: variant {variant!r} is not among the config's variants "
                             f"({', '.join(variants)})")
        if slash and advice.strip() not in advices:
            raise ValueError(f"{where}: advice {advice.strip()!r} must be one of "
                             f"{', '.join(advices)}")
        targets = [advice.strip()] if slash else list(advices)
        values = {}
        for item in body.split():
            key, eq, text = item.partition("=")
            if not eq or key not in OVERRIDABLE:
                raise ValueError(f"{where}: {item!r} must be field=value with field one of "
                                 f"{', '.join(OVERRIDABLE)}")
            try:
                number = float(text)
            except ValueError:
                raise ValueError(f"{where}: {key} must be a number; got {text!r}") from None
            if key == "xi_episodes":
                if not number.is_integer():
                    raise ValueError(f"{where}: xi_episodes must be an integer >= 1; got {text}")
                values[key] = check_int(f"{where}: xi_episodes", int(number), low=1)
            else:
                values[key] = check_number(f"{where}: {key}", number, 0.0, 1.0, low_open=True)
        for a in targets:
            out.setdefault((a, variant), {}).update(values)
    return out


def check_common(config) -> None:
    """The checks every invariance config shares (sizes, rates, variants, overrides)."""
    check_int("runs", config.runs, low=1)
    check_int("episodes", config.episodes, low=1)
    check_int("max_steps", config.max_steps, low=1)
    check_number("gamma", config.gamma, 0.0, 1.0, low_open=True)
    check_number("epsilon", config.epsilon, 0.0, 1.0)
    check_number("epsilon_final", config.epsilon_final, 0.0, 1.0)
    check_number("alpha", config.alpha, 0.0, 1.0, low_open=True)
    check_advisor_parameter("beta", config.beta)
    check_advisor_parameter("c", config.c)
    check_int("xi_episodes", config.xi_episodes, low=1)
    check_int("seed", config.seed, low=0)
    object.__setattr__(config, "variants", check_names(
        "variants", config.variants, INVARIANCE_VARIANTS, "variant"))
    object.__setattr__(config, "overrides", tuple(config.overrides))
    parse_overrides(config.overrides, config.variants)
    check_bounds(config)


@dataclass(frozen=True)
class CounterexampleConfig:
    """Behboudian et al.'s counterexample: the published, corrected and PIES selections."""

    runs: int = 20
    """Independent runs per task (Behboudian et al.: 20)."""
    episodes: int = 200
    """Episodes per run (Behboudian et al.: 200)."""
    max_steps: int = 100
    """Steps per episode before it is cut off (Behboudian et al.: 100)."""
    gamma: float = 0.3
    """Discount γ (Behboudian et al.: 0.3)."""
    epsilon: float = 0.1
    """Initial ε; it falls linearly to epsilon_final over the episodes (Behboudian et al.)."""
    epsilon_final: float = 0.0
    """ε in the last episode (Behboudian et al.: 0)."""
    alpha: float = 0.05
    """Constant step size of Q (Behboudian et al.'s Sarsa(0): 0.05)."""
    beta: float = 0.2
    """Step size of Φ (Behboudian et al.'s PIES: 0.2). Not α: with α = β, PIES while ξ = 1 and
    on-policy is non-PB advice step for step."""
    c: float = 1.0
    """Scale of the advice (R† = 1 on the advised transitions)."""
    xi_episodes: int = 50
    """PIES: episodes over which ξ falls from 1 to 0 (Behboudian et al., good advice: 50)."""
    variants: tuple[str, ...] = INVARIANCE_VARIANTS
    """Methods to compare."""
    overrides: tuple[str, ...] = ()
    """Per-method parameters, like "bad/pies: alpha=0.1 xi_episodes=5" (fields alpha, beta,
    xi_episodes; "VARIANT: ..." for both advices)."""
    seed: int = 0
    """Root seed; run i of every task uses the i-th spawned SeedSequence."""
    pies_xi: str = "exact"
    """PIES's ξ: "exact", max(0, 1 − e/E); "subtracted", 1.0 less 1/E per episode in floating
    point as the authors' code computes it (5.6e-17, not 0, in episode 5 with E = 5)."""

    #: The advice signal of each advice (``"bad"``, ``"good"``).
    ADVICE: ClassVar[dict[str, str]] = {"bad": "counterexample/bad-v0",
                                        "good": "counterexample/good-v0"}

    def footprint(self) -> Footprint:
        """What a run holds, for :func:`experiments.resources.estimate_memory`."""
        return Footprint(self.runs, self.episodes, tasks=len(self.variants) or 1)

    def __post_init__(self):
        check_common(self)
        check_choice("pies_xi", self.pies_xi, PIES_XI_FORMS)

    def env(self) -> CounterexampleEnv:
        """The 2 × 2 task of this config."""
        return CounterexampleEnv(max_steps=self.max_steps)

    def features(self) -> FeatureKernel:
        """One feature per cell."""
        return one_hot((2, 2))

    def step_size(self, alpha: float) -> StepSize:
        """Q's step size: constant, as in Behboudian et al.'s Sarsa(0)."""
        return StepSize(alpha, 1.0, form="constant")




def invariance_labels(config) -> dict[str, str]:
    """The methods' labels, dynamic PB VF advice named as this study contrasts it: "DPBA as
    published" (selection on Q + Φ_0), against the corrected selection and PIES."""
    out = method_labels(config.variants, config)
    if "dynamic-pb-vf" in out:
        out["dynamic-pb-vf"] = "DPBA as published"
    return out


def _parameters(config, advice: str, variant: str) -> dict:
    """α, β and ξ's episodes of one method under one advice: the config's, then overrides."""
    values = {"alpha": config.alpha, "beta": config.beta, "xi_episodes": config.xi_episodes}
    values.update(parse_overrides(config.overrides, config.variants).get((advice, variant), {}))
    return values


def run_invariance_task(config, advice: str, variant: str) -> pd.DataFrame:
    """One method under one advice (``"bad"`` or ``"good"``), all runs; a tidy frame.

    ``config`` is the task's (:class:`CounterexampleConfig`, or
    :class:`experiments.studies.invariance_grid.GridInvarianceConfig`): its ``env()``,
    ``features()``, ``step_size(alpha)`` and the ``ADVICE`` signal of each advice.
    """
    p = _parameters(config, advice, variant)
    advisors = []
    if variant != "base":
        extra = {"xi_episodes": p["xi_episodes"]} if variant.startswith("pies") else {}
        xi = getattr(config, "pies_xi", "exact")
        if extra and xi != "exact":
            extra["method_params"] = {"xi": xi}
        advisors = [Advisor(variant, signal=config.ADVICE[advice], c=config.c, beta=p["beta"],
                            **extra)]
    env = config.env()
    agent = SarsaAgent(
        int(env.action_space.n), config.features(), advisors, runs=config.runs,
        gamma=config.gamma, epsilon=config.epsilon, epsilon_final=config.epsilon_final,
        epsilon_episodes=config.episodes, alpha=config.step_size(p["alpha"]),
        seed=np.random.SeedSequence(config.seed).spawn(config.runs),
    )
    log = agent.run(env, config.episodes, progress=False)
    return log.to_frame(variant=variant, advice=advice)


def _tasks(config, advice: str) -> list[str]:
    return [f"{advice}/{v}" for v in config.variants]


def _store(config, out, experiment: str) -> ResultStore:
    return ResultStore(out, config, experiment=experiment,
                       tasks=[t for a in ADVICES for t in _tasks(config, a)])


def run_invariance(config, out, experiment: str) -> None:
    """Run (or resume) the records of every method under both advices: ``<advice>/<method>``."""
    store = _store(config, out, experiment)
    for advice in ADVICES:
        for task, variant in zip(_tasks(config, advice), config.variants, strict=True):
            if not store.has(task):
                store.save(task, run_invariance_task(config, advice, variant))


def _fisher(k_a: int, k_b: int, n: int) -> float:
    """Two-sided Fisher exact p of k_a / n against k_b / n."""
    return float(stats.fisher_exact([[k_a, n - k_a], [k_b, n - k_b]]).pvalue)


def report_invariance(config, out, experiment: str, title: str, success: str,
                      is_success: Callable[[pd.DataFrame], int]) -> pd.DataFrame:
    """Write an invariance study's files from its records in ``out``: per advice
    ``episodes-<advice>.csv`` and ``<experiment>-<advice>.png``, and ``summary.md``,
    ``summary.csv``. ``is_success(rows of one method)`` counts its successful runs."""
    store = _store(config, out, experiment)
    out = Path(out)
    names = invariance_labels(config)
    rows, parts = [], [f"# {title}", "", config_line(config), ""]
    n = config.runs
    base = names.get("base")
    for advice in ADVICES:
        frame = store.load_all(_tasks(config, advice))
        atomic_write_text(out / f"episodes-{advice}.csv", frame.to_csv(index=False))
        frame = relabel(frame, names)
        table = summary_table(frame)
        overall = frame.groupby(["variant", "run"], sort=False).steps.mean()
        cut = frame.assign(cut=frame.steps >= config.max_steps).groupby("variant", sort=False).cut
        good_runs = {v: int(is_success(frame[frame.variant == v])) for v in table.index}
        for label in table.index:
            per_run = overall.loc[label]
            rows.append({
                "advice": advice, "variant": label,
                "first 10 mean": table.loc[label, "first 10 mean"],
                "last 10 mean": table.loc[label, "last 10 mean"],
                "overall mean": float(per_run.mean()),
                "overall se": float(per_run.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
                "optimal share": good_runs[label] / n,
                "cut-off share": float(cut.mean()[label]),
                "fisher p vs base": _fisher(good_runs[label], good_runs[base], n)
                if base in good_runs else math.nan,
            })
        shown = format_mean_se(table)
        shown[f"runs {success}"] = [f"{good_runs[v]} / {n}" for v in table.index]
        shown["episodes cut off"] = [f"{cut.mean()[v]:.1%}" for v in table.index]
        if base in good_runs:
            shown["Fisher p vs Base"] = [
                "" if v == base else f"{_fisher(good_runs[v], good_runs[base], n):.2g}"
                for v in table.index]
        parts += [f"## {advice.capitalize()} advice", "", to_markdown(shown), ""]
        if n >= 2:
            tests = paired_tests(frame)
            wanted = [(names[a], names[b], why) for a, b, why in CONTRASTS
                      if a in config.variants and b in config.variants]
            wanted += [(names[v], base, "against the base learner") for v in config.variants
                       if v != "base" and "base" in config.variants]
            lines = []
            for a, b, why in wanted:
                hit = tests[((tests.variant_a == a) & (tests.variant_b == b))
                            | ((tests.variant_a == b) & (tests.variant_b == a))].iloc[0]
                sign = 1.0 if hit.variant_a == a else -1.0
                lines.append({"a": a, "b": b, "what": why,
                              "steps per run, a − b": f"{sign * hit.mean_diff:.1f}",
                              "t": f"{sign * hit.t:.2f}", "p": f"{hit.p:.2g}"})
            parts += ["Paired t-tests on each run's total steps (runs share their seeds):", "",
                      to_markdown(pd.DataFrame(lines), index=False), ""]
        parts += [f"![{advice} advice]({experiment}-{advice}.png)", ""]
        plot_learning_curves(frame, path=out / f"{experiment}-{advice}.png", logy=True,
                             title=f"{title.split(':')[0]}, {advice} advice: steps per episode")
    atomic_write_text(out / "summary.md", "\n".join(parts))
    result = pd.DataFrame(rows)
    atomic_write_text(out / "summary.csv", result.to_csv(index=False))
    return result


def run_counterexample(
    config: CounterexampleConfig | None = None,
    out: str | Path = "results/counterexample",
    progress=None,
) -> None:
    """Run (or resume) the counterexample's records: every method under both advices."""
    run_invariance(config or CounterexampleConfig(), out, "counterexample")


def _optimal_at_the_end(rows: pd.DataFrame) -> int:
    """Runs whose last episode took the optimal 2 steps."""
    return int((rows[rows.episode == rows.episode.max()].steps == 2).sum())


def report_counterexample(config: CounterexampleConfig | None = None,
                          out: str | Path = "results/counterexample") -> pd.DataFrame:
    """Write the counterexample's summary and figures from its records (see
    :func:`reproduce_counterexample`)."""
    return report_invariance(config or CounterexampleConfig(), out, "counterexample",
                             "Behboudian et al.'s counterexample: steps per episode",
                             "optimal at the end", _optimal_at_the_end)


def reproduce_counterexample(
    config: CounterexampleConfig | None = None,
    out: str | Path = "results/counterexample",
    progress=None,
) -> pd.DataFrame:
    """Run (or resume) every method under both advices; write a summary and two figures.

    Returns:
        Per advice and method: mean steps over the first and last 10 episodes and overall, the
        share of runs whose last episode took the optimal 2 steps (with Fisher's exact test
        against the base learner) and the share of episodes cut off.
    """
    config = config or CounterexampleConfig()
    run_counterexample(config, out, progress)
    return report_counterexample(config, out)
