"""What the multi-agent studies share: independent Sarsa learners with per-agent advice on
PettingZoo envs, their runner, and the report. The studies are
:mod:`experiments.studies.multi_grid` and :mod:`experiments.studies.multi_cart_pole`.

Every PettingZoo agent is learnt by its own :class:`advice.SarsaAgent`, whose batch is the
independent runs, with its own advisors (any signal, any shaping method). One runner,
:func:`run_independent_learners`, drives the batch-first vector twin of the environment
(:class:`envs.multi_grid.MultiGridVectorEnv`, :class:`envs.multi_cart_pole.MultiCartPoleVectorEnv`)
through the agents' Python API: ``act`` at the start of an episode, ``learn`` on every
transition, ``end_episode`` when the agent's own episode ends. Advice for an agent is computed
from that agent's own observation and action, so the single-agent signals
(``grid/right-down-v0``, ``cart-pole/lean-v0``) apply unchanged.

Agents that finish before the others (on the grid, an agent that reaches the goal leaves it)
learn a terminal transition on the step they finish and are masked out (``active``) of learning
for the rest of that episode; the run's episode ends when every agent is done. (With the
grid's team reward an arrived agent stays in the episode, as the environment keeps it in
``agents``, and learns on its goal cell until the last one arrives.)

Seeds. Run ``r`` of agent ``k`` draws its random numbers from its own stream
(:func:`agent_seeds`): ``agent_0`` uses ``SeedSequence(seed).spawn(runs)[r]``, the seed of run
``r`` of the single-agent experiments, so a one-agent team reproduces them exactly; agent
``k ≥ 1`` uses child ``k − 1`` of that run seed (spawn key ``(r, k − 1)``). No two (run, agent)
pairs share a stream, and every variant uses the same seeds, so paired tests pair runs that
share their random streams.

Cost. :func:`run_independent_learners` advances the runs together, one Python-level step of
the vector env and one ``learn`` call per agent per step, whatever the number of runs (~0.2 ms
per step for two agents and 50 runs on one core). The studies run :func:`run_joint_learners`
instead: the same learners, bit for bit, in one compiled loop (:mod:`advice.joint_loop`), about
5x the runner's agent-steps per second at 50 runs and far more at fewer
(``advice benchmark --task multi-agent``).

Two studies per environment: every agent advised (``advised = "all"``), or only ``agent_0``
advised and the others not (``advised = "first"``).
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from advice import Advisor, SarsaAgent
from advice.joint_loop import run_joint
from advice.progress import progress_bar
from advice.validation import check_choice, check_int
from experiments.labels import relabel
from experiments.plots import plot_learning_curves
from experiments.statistics import findings, paired_tests, summary_table, trend_test
from experiments.store import atomic_write_text
from experiments.tables import (
    agent_frame,
    config_line,
    format_mean_se,
    format_tests,
    team_frame,
    to_markdown,
)

__all__ = [
    "ADVISED",
    "STUDY_VARIANTS",
    "MultiAgentLog",
    "agent_seeds",
    "check_bool",
    "independent_learners",
    "run_independent_learners",
    "run_joint_learners",
    "shared_fields",
    "team_advisors",
    "write_report",
]

#: The variants both studies compare by default: the issue's base, non-PB and dynamic advice
#: and Behboudian et al.'s (2020) corrections.
STUDY_VARIANTS = ("base", "non-pb-advice", "dynamic-pb-vf", "corrected-dpba", "pies")
#: Who is advised: every agent, or ``agent_0`` only (the others learn without advice).
ADVISED = ("all", "first")


def shared_fields(config, cls, exclude: set[str]) -> dict:
    """The fields of ``config`` that single-agent config ``cls`` also has (others: defaults)."""
    names = {f.name for f in dataclasses.fields(cls)} - exclude
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.name in names}


def check_bool(name: str, value) -> bool:
    """``value`` as a bool, or ValueError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False; got {value!r}")
    return bool(value)


# ----------------------------------------------------------------------------- learners


def agent_seeds(seed: int, runs: int, n_agents: int) -> list[list[np.random.SeedSequence]]:
    """One seed per run for every agent: ``out[k][r]`` seeds run ``r`` of agent ``k``.

    ``agent_0`` gets ``SeedSequence(seed).spawn(runs)`` (the single-agent experiments' run
    seeds); agent ``k ≥ 1`` gets child ``k − 1`` of each run seed, i.e. the spawn key
    ``(r, k − 1)``, so all ``runs × n_agents`` streams differ.
    """
    seed = check_int("seed", seed, low=0)
    runs = check_int("runs", runs, low=1)
    n_agents = check_int("n_agents", n_agents, low=1)
    out = [np.random.SeedSequence(seed).spawn(runs)]
    children = [s.spawn(n_agents - 1) for s in np.random.SeedSequence(seed).spawn(runs)]
    out += [[children[r][k] for r in range(runs)] for k in range(n_agents - 1)]
    return out


def team_advisors(
    agent_names: Sequence[str], advisors: Sequence[Advisor], advised: str = "all"
) -> dict[str, list[Advisor]]:
    """The per-agent advisor mapping of a study: ``advisors`` for ``advised`` agents, else none.

    Args:
        agent_names: The PettingZoo agent names, ``agent_0`` first.
        advisors: The advisors of one advised agent (each agent learns its own Φ from them).
        advised: ``"all"`` agents, or ``"first"`` (``agent_0`` only).
    """
    check_choice("advised", advised, ADVISED)
    names = list(agent_names)
    chosen = names if advised == "all" else names[:1]
    return {name: list(advisors) if name in chosen else [] for name in names}


def independent_learners(
    agent_names: Sequence[str],
    advisors: Mapping[str, Sequence[Advisor]],
    *,
    n_actions: int,
    features,
    runs: int,
    seed: int = 0,
    **agent_kwargs,
) -> list[SarsaAgent]:
    """One :class:`advice.SarsaAgent` per agent, each batching ``runs`` runs.

    Args:
        agent_names: The PettingZoo agent names (``env.possible_agents``), in index order.
        advisors: Agent name -> that agent's advisors; agents left out get none (base).
        n_actions: Actions per agent.
        features: The feature map of an agent's own observation.
        runs: Runs per agent (the vector env's ``num_envs``).
        seed: Root seed of :func:`agent_seeds`.
        **agent_kwargs: Further :class:`advice.SarsaAgent` arguments (gamma, epsilon, alpha,
            lam, ...), the same for every agent.

    Raises:
        ValueError: On no or repeated agent names, advisors for an unknown agent, or a single
            Advisor where a list of them is expected.
    """
    names = list(agent_names)
    if not names:
        raise ValueError("agent_names must name at least one agent")
    if len(set(names)) != len(names):
        raise ValueError(f"agent_names must be distinct; got {names}")
    if not isinstance(advisors, Mapping):
        raise ValueError(
            f"advisors must map agent names to lists of Advisors; got {type(advisors).__name__}"
        )
    unknown = [a for a in advisors if a not in names]
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(
            f"advisors given for unknown agent(s) {unknown}{hint}; the agents are {names}"
        )
    for name, advs in advisors.items():
        if isinstance(advs, Advisor) or not isinstance(advs, Sequence):
            raise ValueError(
                f"advisors[{name!r}] must be a list of Advisors (possibly empty); got {advs!r}"
            )
    if "seed" in agent_kwargs or "runs" in agent_kwargs:
        raise ValueError("runs and seed are set per agent here; do not pass them twice")
    seeds = agent_seeds(seed, runs, len(names))
    agent_kwargs.setdefault("threads", 1)  # the Python API does not use threads
    return [
        SarsaAgent(
            n_actions, features, list(advisors.get(name, ())), runs=runs, seed=seeds[k],
            **agent_kwargs,
        )
        for k, name in enumerate(names)
    ]


# ----------------------------------------------------------------------------- the runner


@dataclass
class MultiAgentLog:
    """What every agent of every run did in each episode.

    Attributes:
        agent_names: The agents, in the order of the last axis.
        steps: Steps each agent spent in the episode, up to and including the one on which it
            finished (arrived, dropped the pole, or was cut off), (runs, episodes, agents).
        returns: Each agent's undiscounted environment return, (runs, episodes, agents).
        shaping: Each agent's summed shaping reward (all its advisors), same shape.
        truncated: Whether the agent's episode was cut off at ``max_steps`` rather than
            terminated (grid: it did not arrive), bool, same shape.
        team_steps: Episode length, until the last agent finished, (runs, episodes).
    """

    agent_names: list[str]
    steps: np.ndarray
    returns: np.ndarray
    shaping: np.ndarray
    truncated: np.ndarray
    team_steps: np.ndarray

    def to_frame(self, **labels) -> pd.DataFrame:
        """Tidy frame, one row per run × episode × agent, ``labels`` as leading columns.

        Columns: the labels, ``run``, ``episode``, ``agent``, ``steps``, ``return``,
        ``shaping``, ``truncated``, ``team_steps``.
        """
        runs, episodes, n = self.steps.shape
        frame = pd.DataFrame(
            {
                "run": np.repeat(np.arange(runs), episodes * n),
                "episode": np.tile(np.repeat(np.arange(episodes), n), runs),
                "agent": np.tile(np.asarray(self.agent_names, dtype=object), runs * episodes),
                "steps": self.steps.ravel(),
                "return": self.returns.ravel(),
                "shaping": self.shaping.ravel(),
                "truncated": self.truncated.ravel(),
                "team_steps": np.repeat(self.team_steps.ravel(), n),
            }
        )
        for i, (key, value) in enumerate(labels.items()):
            frame.insert(i, key, value)
        return frame


def _check_runner_args(venv, learners, n_episodes) -> None:
    n_episodes = check_int("n_episodes", n_episodes, low=1)
    for attr in ("num_envs", "n_agents", "agent_action_space", "agent_observation_space"):
        if not hasattr(venv, attr):
            raise ValueError(
                f"venv must be a multi-agent vector env (MultiGridVectorEnv, "
                f"MultiCartPoleVectorEnv); it has no {attr!r}"
            )
    mode = getattr(venv, "metadata", {}).get("autoreset_mode")
    if str(getattr(mode, "value", mode)) != "NextStep":
        raise ValueError(f"venv must reset runs on the next step (NEXT_STEP); got {mode!r}")
    learners = list(learners)
    if len(learners) != venv.n_agents:
        raise ValueError(
            f"need one learner per agent ({venv.n_agents}: {venv.possible_agents}); "
            f"got {len(learners)}"
        )
    if len({id(x) for x in learners}) != len(learners):
        raise ValueError("every agent needs its own learner; the same one is given twice")
    n_actions = venv.agent_action_space.n
    state_dim = venv.agent_observation_space.shape[0]
    for name, agent in zip(venv.possible_agents, learners, strict=True):
        if not isinstance(agent, SarsaAgent):
            raise ValueError(f"learner of {name} must be a SarsaAgent; got {agent!r}")
        if agent.runs != venv.num_envs:
            raise ValueError(
                f"learner of {name} batches {agent.runs} runs, the env {venv.num_envs}"
            )
        if agent.n_actions != n_actions:
            raise ValueError(
                f"learner of {name} has {agent.n_actions} actions, the env {n_actions}"
            )
        if agent.features.state_dim != state_dim:
            raise ValueError(
                f"learner of {name} reads states of {agent.features.state_dim} variables, "
                f"the env's observations have {state_dim}"
            )


def run_independent_learners(
    venv, learners: Sequence[SarsaAgent], n_episodes: int, seed: int | None = None,
    progress: bool | None = None,
) -> MultiAgentLog:
    """Run ``n_episodes`` episodes of every run, each agent learning on its own.

    Every agent ``k`` sees the transitions ``(obs[:, k], actions[:, k], rewards[:, k],
    next_obs[:, k], terminated[:, k])`` of the runs in which it is still in the episode; on
    the step it finishes it learns a terminal transition if it terminated (a bootstrapping one
    if cut off at ``max_steps``, as the single-agent loop does) and counts an episode
    (``end_episode``); until its run's episode ends it is masked out. A run whose agents are
    all done is reset by the env on the next step (``NEXT_STEP``), which only starts it
    afresh; its agents then choose their first actions.

    Args:
        venv: A multi-agent vector env (arrays (runs, agents, ...), NEXT_STEP autoreset).
        learners: One :class:`advice.SarsaAgent` per agent, in ``venv.possible_agents`` order,
            each batching ``venv.num_envs`` runs.
        n_episodes: Episodes per run (≥ 1).
        seed: Passed to ``venv.reset`` (the cart-pole's start noise, if any).
        progress: Show a progress bar (default: only on a terminal).

    Returns:
        The :class:`MultiAgentLog` of these episodes.
    """
    _check_runner_args(venv, learners, n_episodes)
    learners = list(learners)
    runs, n, episodes = venv.num_envs, venv.n_agents, int(n_episodes)
    steps = np.zeros((runs, episodes, n), dtype=np.int64)
    returns = np.zeros((runs, episodes, n))
    shaping = np.zeros((runs, episodes, n))
    truncated_log = np.zeros((runs, episodes, n), dtype=bool)
    team_steps = np.zeros((runs, episodes), dtype=np.int64)
    obs, _ = venv.reset(seed=seed)
    actions = np.zeros((runs, n), dtype=np.int64)
    for k, agent in enumerate(learners):
        actions[:, k] = agent.act(obs[:, k])
    episode = np.zeros(runs, dtype=np.int64)
    live = np.ones((runs, n), dtype=bool)  # agents in their run's episode (env's ``agents``)
    resetting = np.zeros(runs, dtype=bool)  # runs the next step only resets (NEXT_STEP)
    # The episode in progress of every run, accumulated over whole arrays and written to the
    # (run, episode) logs when the run's episode ends (cheaper than indexing them every step).
    cur_steps = np.zeros((runs, n), dtype=np.int64)
    cur_returns = np.zeros((runs, n))
    cur_shaping = np.zeros((runs, n))
    cur_truncated = np.zeros((runs, n), dtype=bool)
    cur_team = np.zeros(runs, dtype=np.int64)
    bar = progress_bar(episodes, progress, f"{type(venv).__name__} x{runs} runs", "episode")
    shown = 0
    try:
        while np.any(episode < episodes):
            recording = (episode < episodes) & live.any(axis=1)  # runs inside an episode
            learning = live & recording[:, None]
            next_obs, rewards, terminated, truncated, _ = venv.step(actions)
            ended = terminated | truncated
            next_actions = np.zeros((runs, n), dtype=np.int64)
            for k, agent in enumerate(learners):
                mask = learning[:, k]
                if not mask.any():
                    continue  # inactive runs draw nothing: skipping the call changes nothing
                next_actions[:, k], f = agent.learn(
                    obs[:, k], actions[:, k], rewards[:, k], next_obs[:, k], terminated[:, k],
                    active=mask,
                )
                cur_shaping[:, k] += np.where(mask, f.sum(axis=1), 0.0)
                finished = mask & ended[:, k]
                if finished.any():
                    agent.end_episode(finished)
            cur_steps += learning
            cur_returns += np.where(learning, rewards, 0.0)
            cur_truncated |= learning & truncated & ~terminated
            cur_team += recording
            still = live & ~ended
            done = recording & ~still.any(axis=1)  # the run's episode ended on this step
            if done.any():
                rows = np.flatnonzero(done)
                ep = episode[rows]
                for log, cur in ((steps, cur_steps), (returns, cur_returns),
                                 (shaping, cur_shaping), (truncated_log, cur_truncated),
                                 (team_steps, cur_team)):
                    log[rows, ep] = cur[rows]
                    cur[rows] = 0
            episode += done
            fresh = resetting & (episode < episodes)  # this step returned a start state
            if fresh.any():
                for k, agent in enumerate(learners):
                    first = agent.act(next_obs[:, k], active=fresh)
                    next_actions[:, k] = np.where(fresh, first, next_actions[:, k])
            still[resetting] = True
            live, resetting, obs, actions = still, done, next_obs, next_actions
            if bar is not None and episode.min() > shown:
                bar.update(int(episode.min()) - shown)
                shown = int(episode.min())
    finally:
        if bar is not None:
            bar.close()
    return MultiAgentLog(
        list(venv.possible_agents), steps, returns, shaping, truncated_log, team_steps
    )


def run_joint_learners(
    venv, learners: Sequence[SarsaAgent], n_episodes: int, seed: int | None = None,
    progress: bool | None = None, kernel=None, threads: int | None = None,
) -> MultiAgentLog:
    """:func:`run_independent_learners` in one compiled loop
    (:func:`advice.joint_loop.run_joint` on ``venv.joint_kernel()``): the same arguments
    and, bit for bit, the same log, Q, Φ and random streams (``seed``: the env's streams,
    which the grid does not use), except that with per-step α decay (``alpha_every="step"``)
    α also decays after each transition, which the Python runner never does.
    ``kernel`` replaces ``venv.joint_kernel()`` (difference rewards: :mod:`envs.difference`);
    ``threads`` splits the runs (default ``ADVICE_THREADS``, else all cores; same results).
    """
    _check_runner_args(venv, learners, n_episodes)
    kernel = venv.joint_kernel() if kernel is None else kernel
    log = run_joint(kernel, list(learners), n_episodes, seed or 0, progress, threads)
    return MultiAgentLog(list(venv.possible_agents), log.steps, log.returns, log.shaping,
                         log.truncated, log.team_steps)


# ----------------------------------------------------------------------------- report


def write_report(
    frame: pd.DataFrame, out: Path, title: str, config, variants: Sequence[str],
    labels: Mapping[str, str], agents_differ: bool, logy: bool, longer_is_better: bool = False,
) -> str:
    """Write the CSVs, the curves and ``summary.md`` of a multi-agent study; return the text.

    ``frame`` holds the records (``variant``: ids, as ``episodes.csv`` keeps them);
    ``labels`` names the variants in the tables and figures.
    """
    atomic_write_text(out / "episodes.csv", frame.to_csv(index=False))
    frame = relabel(frame, labels)
    team = team_frame(frame)
    agents = agent_frame(frame)
    runs = int(frame["run"].nunique())
    n_episodes = int(frame["episode"].nunique())
    k = min(10, n_episodes // 2)
    atomic_write_text(out / "team.csv", team.to_csv(index=False))
    team_table = summary_table(team)
    atomic_write_text(out / "summary.csv", team_table.to_csv())
    agent_table = summary_table(agents)
    last = agents[agents["episode"] >= agents["episode"].max() + 1 - max(k, 1)]
    cut = last.groupby("variant", sort=False)["truncated"].mean() * 100
    atomic_write_text(out / "summary-agents.csv", agent_table.assign(cut_off_pct=cut).to_csv())
    parts = [f"# {title}", ""]
    parts += [
        config_line(config),
        "",
        "Independent Sarsa learners, one per agent; advice from each agent's own observation "
        f"and action; advised agents: {config.advised}"
        + (f"; agents' own advisors: {', '.join(config.agents)}." if config.agents else "."),
        "",
        "## Team: steps per episode (until the last agent finished; mean ± se over runs)",
        "",
        to_markdown(format_mean_se(team_table)),
        "",
        "## Per agent: steps until the agent finished (mean ± se over runs)",
        "",
    ]
    shown = format_mean_se(agent_table)
    # Truncation is failure on the grid (not arrived) and success on the cart-pole (balanced).
    ended = "balanced to" if longer_is_better else "cut off at"
    shown[f"{ended} max_steps, last {max(k, 1)} (%)"] = [f"{x:.0f}" for x in cut]
    parts += [to_markdown(shown), ""]
    if runs >= 2:
        tests = paired_tests(team)
        atomic_write_text(out / "tests.csv", tests.to_csv(index=False))
        if len(tests):
            parts += ["## Paired t-tests on the per-run sums of team steps", ""]
            parts += [to_markdown(format_tests(tests), index=False), ""]
        if agents_differ and frame["agent"].nunique() >= 2:
            rows = []
            for label in pd.unique(frame["variant"]):
                sub = frame[frame["variant"] == label].assign(variant=lambda d: d["agent"])
                rows.append(paired_tests(sub).assign(within=label))
            within = pd.concat(rows, ignore_index=True)
            within = within[["within", *within.columns[:-1]]]
            atomic_write_text(out / "tests-agents.csv", within.to_csv(index=False))
            parts += ["## Paired t-tests between the agents of each variant (steps)", ""]
            parts += [to_markdown(format_tests(within), index=False), ""]
        claims = []
        worse = labels.get("non-pb-advice")
        if "non-pb-advice" in variants and k >= 1:
            claims += findings(team, worse, None, longer_is_better=longer_is_better)
            for name in frame["agent"].unique() if agents_differ else ():
                t = trend_test(agents, f"{worse} / {name}", first=k, last=k,
                               alternative="greater")
                claims.append(
                    f"{worse}, {name}: mean steps {t.mean_first:.0f} over the first {k} "
                    f"episodes, {t.mean_last:.0f} over the last {k} (one-sided p = {t.p:.2g}); "
                    f"{cut[f'{worse} / {name}']:.0f}% of its last {k} episodes {ended} "
                    "max_steps."
                )
        for v in ("dynamic-pb-vf", "corrected-dpba", "pies", "non-pb-advice"):
            if v in variants and "base" in variants:
                claims += findings(team, None, (labels[v], labels["base"]),
                                   longer_is_better=longer_is_better)
        if claims:
            parts += ["## Findings (team steps unless an agent is named)", ""]
            parts += [f"- {c}" for c in claims] + [""]
    else:
        parts += ["(One run: no paired tests.)", ""]
    plot_learning_curves(team, path=out / "team.png", title=f"{title}: team", logy=logy)
    plot_learning_curves(agents, path=out / "agents.png", title=f"{title}: per agent",
                         logy=logy)
    parts += ["![team](team.png)", "", "![agents](agents.png)", ""]
    text = "\n".join(parts)
    atomic_write_text(out / "summary.md", text)
    return text
