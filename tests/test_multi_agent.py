"""Independent learners on the PettingZoo grid and cart-pole: equivalence, findings, inputs."""

import dataclasses
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from advice import Advisor, SarsaAgent, StepSize, one_hot
from envs import GridWorldEnv
from envs.cart_pole import FORCE
from envs.cart_pole_plugins import cart_pole_tiling
from envs.grid_world import DOWN, RIGHT
from envs.multi_cart_pole import MultiCartPoleVectorEnv
from envs.multi_grid import MultiGridVectorEnv
from experiments.config import field_docs, load_toml
from experiments.statistics import paired_tests
from experiments.store import ConfigMismatchError
from experiments.studies import multi_agent, multi_cart_pole, multi_grid
from experiments.studies.figure_1a import run_grid_variant
from experiments.studies.multi_agent import (
    agent_seeds,
    independent_learners,
    run_independent_learners,
    team_advisors,
)
from experiments.studies.multi_cart_pole import MultiCartPoleConfig, reproduce_multi_cart_pole
from experiments.studies.multi_grid import (
    MultiGridConfig,
    reproduce_multi_grid,
    run_multi_grid_variant,
)
from experiments.tables import team_frame


def grid_learners(names, advisors, runs, seed=0, size=5, gamma=0.99):
    return independent_learners(
        names, advisors, n_actions=4, features=one_hot((size, size)), runs=runs, seed=seed,
        gamma=gamma, epsilon=0.1, alpha=StepSize(0.05, 0.999),
    )


# --- a one-agent team is the single-agent experiment ---------------------------------------


def test_one_agent_team_reproduces_the_single_agent_compiled_loop():
    """Same seeds, same episodes: the runner over the PettingZoo twin equals SarsaAgent.run."""
    runs, episodes, size, max_steps = 4, 8, 6, 300
    advisor = Advisor("dynamic-pb-vf", signal="grid/right-down-v0", beta=0.1)
    venv = MultiGridVectorEnv(num_envs=runs, n_agents=1, size=size, max_steps=max_steps)
    (team,) = grid_learners(venv.possible_agents, {"agent_0": [advisor]}, runs, seed=3,
                            size=size)
    log = run_independent_learners(venv, [team], episodes)

    solo = SarsaAgent(
        4, one_hot((size, size)), [advisor], runs=runs, gamma=0.99, epsilon=0.1,
        alpha=StepSize(0.05, 0.999), seed=np.random.SeedSequence(3).spawn(runs),
    )
    ref = solo.run(GridWorldEnv(size=size, max_steps=max_steps), episodes)
    np.testing.assert_array_equal(log.steps[:, :, 0], ref.steps)
    np.testing.assert_array_equal(log.team_steps, ref.steps)
    np.testing.assert_array_equal(log.returns[:, :, 0], ref.returns)
    np.testing.assert_allclose(log.shaping[:, :, 0], ref.shaping.sum(axis=2))
    np.testing.assert_array_equal(team.q, solo.q)
    np.testing.assert_array_equal(team.phi, solo.phi)
    np.testing.assert_array_equal(team.alpha, solo.alpha)
    assert ref.steps.max() > 2 * (size - 1)  # not trivially all optimal


def test_one_agent_study_equals_the_single_agent_grid_study():
    config = MultiGridConfig(n_agents=1, runs=3, episodes=6, size=6, max_steps=300, seed=1)
    multi = run_multi_grid_variant(config, "non-pb-advice")
    single = run_grid_variant("non-pb-advice", config.single_agent_config(), progress=False)
    np.testing.assert_array_equal(multi.steps.to_numpy(), single.steps.to_numpy())
    np.testing.assert_array_equal(multi.team_steps.to_numpy(), single.steps.to_numpy())
    np.testing.assert_allclose(multi.shaping.to_numpy(), single.shaping.to_numpy())
    assert (multi.agent == "agent_0").all()


# --- two agents: each learns on its own transitions, with its own advice --------------------


class Recording:
    """A vector env mixin recording what each step was given and returned."""

    def reset(self, **kwargs):
        obs, info = super().reset(**kwargs)
        self.first_obs, self.calls = obs.copy(), []
        return obs, info

    def step(self, actions):
        live_before = self.live_mask()
        out = super().step(actions)
        self.calls.append((live_before, np.array(actions), *(x.copy() for x in out[:4])))
        return out


class RecordingGrid(Recording, MultiGridVectorEnv):
    """The multi-agent grid, recorded."""

    def live_mask(self):
        return self.live


def replay_one_run(calls, first_obs, r, k, solo, episodes):
    """Drive a one-run single-agent learner on agent k's transitions of run r, episode by
    episode, as a single-agent loop would; check its actions equal the runner's."""
    steps, shaping, returns = [], [], []
    obs = first_obs[r, k]
    action = None
    n = f_sum = ret = 0
    for live_before, actions, next_obs, rewards, terminated, truncated in calls:
        if len(steps) == episodes:
            break
        if not live_before[r].any():  # the restart step of a NEXT_STEP autoreset
            obs = next_obs[r, k]
            continue
        if not live_before[r, k]:  # this agent is done for this episode: not learning
            continue
        if action is None:
            action = int(solo.act(obs[None])[0])
        assert actions[r, k] == action
        a2, f = solo.learn(obs[None], [action], [rewards[r, k]], next_obs[r, k][None],
                           [terminated[r, k]])
        n, f_sum, ret = n + 1, f_sum + f.sum(), ret + rewards[r, k]
        obs, action = next_obs[r, k], int(a2[0])
        if terminated[r, k] or truncated[r, k]:
            solo.end_episode([True])
            steps.append(n)
            shaping.append(f_sum)
            returns.append(ret)
            n = f_sum = ret = 0
            action = None
    return np.array(steps), np.array(shaping), np.array(returns)


def check_replays(venv, log, learner, k, episodes, make_solo):
    """For every run r, a one-run learner ``make_solo(r)`` replaying agent k's transitions ends
    with the same steps, shaping, returns, Q, Φ and α as the runner's ``learner``."""
    for r in range(venv.num_envs):
        solo = make_solo(r)
        steps, shaping, returns = replay_one_run(
            venv.calls, venv.first_obs, r, k, solo, episodes
        )
        np.testing.assert_array_equal(steps, log.steps[r, :, k])
        np.testing.assert_allclose(shaping, log.shaping[r, :, k])
        np.testing.assert_array_equal(returns, log.returns[r, :, k])
        np.testing.assert_array_equal(solo.q[0], learner.q[r])
        np.testing.assert_array_equal(solo.phi[0], learner.phi[r])
        assert solo.alpha[0] == learner.alpha[r]


@pytest.fixture(scope="module")
def two_agent_run():
    """agent_0 with dynamic advice, agent_1 with non-PB advice (c = 0.5), on a 5 x 5 grid."""
    runs, episodes, size = 3, 6, 5
    advisors = {
        "agent_0": [Advisor("dynamic-pb-vf", signal="grid/right-down-v0")],
        "agent_1": [Advisor("non-pb-advice", signal="grid/right-down-v0", c=0.5)],
    }
    venv = RecordingGrid(num_envs=runs, n_agents=2, size=size, max_steps=150)
    learners = grid_learners(venv.possible_agents, advisors, runs, seed=7, size=size)
    log = run_independent_learners(venv, learners, episodes)
    return venv, advisors, learners, log, episodes


@pytest.mark.parametrize("k", [0, 1])
def test_each_agent_learns_as_a_single_agent_on_its_own_transitions(two_agent_run, k):
    """Per-agent shaping, Q and Φ equal a single-agent learner's fed the same transitions."""
    venv, advisors, learners, log, episodes = two_agent_run
    name = venv.possible_agents[k]
    seeds = agent_seeds(7, venv.num_envs, 2)[k]
    check_replays(venv, log, learners[k], k, episodes, lambda r: SarsaAgent(
        4, one_hot((5, 5)), advisors[name], runs=1, gamma=0.99, epsilon=0.1,
        alpha=StepSize(0.05, 0.999), seed=[seeds[r]]))


class RecordingCartPole(Recording, MultiCartPoleVectorEnv):
    """The multi-agent cart-pole, recorded (all agents live until the episode ends)."""

    def live_mask(self):
        return np.repeat(~self._done[:, None], self.n_agents, axis=1)


@pytest.mark.parametrize("k", [0, 1])
def test_each_cart_pole_agent_learns_as_a_single_agent_on_its_own_transitions(k):
    """Cart-pole, Sarsa(λ) over tile coding: agent_0 advised (dynamic), agent_1 not; each
    agent's shaping, Q and Φ equal a single-agent learner's fed its transitions."""
    runs, episodes, seed = 2, 3, 5
    advisors = {
        "agent_0": [Advisor("dynamic-pb-vf", signal="cart-pole/lean-v0", c=0.1, beta=0.2)],
        "agent_1": [],
    }
    kwargs = dict(gamma=0.8, epsilon=0.1, alpha=StepSize(0.05, 0.999), divide_by_active=True,
                  lam=0.9)
    tiling = cart_pole_tiling(("xi", "xi_dot"), 10, 10)
    venv = RecordingCartPole(num_envs=runs, n_agents=2, max_steps=400)
    learners = independent_learners(venv.possible_agents, advisors, n_actions=2,
                                    features=tiling, runs=runs, seed=seed, **kwargs)
    log = run_independent_learners(venv, learners, episodes)
    name = venv.possible_agents[k]
    seeds = agent_seeds(seed, runs, 2)[k]
    check_replays(venv, log, learners[k], k, episodes, lambda r: SarsaAgent(
        2, tiling, advisors[name], runs=1, seed=[seeds[r]], **kwargs))
    assert (log.shaping[:, :, 1] == 0).all() and (log.shaping[:, :, 0] != 0).any()


def test_non_pb_shaping_counts_the_agents_own_right_and_down_moves(two_agent_run):
    """Advice is computed from each agent's own action: F = c · #(right, down) of agent_1."""
    venv, _, _, log, episodes = two_agent_run
    counts = np.zeros((venv.num_envs, episodes))
    episode = np.zeros(venv.num_envs, dtype=int)
    for live_before, actions, _, _, terminated, truncated in venv.calls:
        for r in range(venv.num_envs):
            if episode[r] >= episodes or not live_before[r].any():
                continue
            if live_before[r, 1] and actions[r, 1] in (RIGHT, DOWN):
                counts[r, episode[r]] += 1
            if not (live_before[r] & ~(terminated[r] | truncated[r])).any():
                episode[r] += 1
    np.testing.assert_allclose(log.shaping[:, :, 1], 0.5 * counts)
    assert counts.min() > 0


def test_agents_finish_at_their_own_time(two_agent_run):
    """Arrived agents stop; the team's episode lasts until the last one finished."""
    venv, _, _, log, _ = two_agent_run
    np.testing.assert_array_equal(log.team_steps, log.steps.max(axis=2))
    assert (log.steps[:, :, 0] != log.steps[:, :, 1]).any()  # they finish at different times
    arrived = ~log.truncated
    np.testing.assert_array_equal(log.returns, arrived.astype(float))  # reward 1 on arrival
    assert (log.steps[log.truncated] == 150).all()
    assert arrived.all(axis=2).any()


def test_agents_have_distinct_streams_and_agent_0_has_the_single_agent_seeds():
    seeds = agent_seeds(5, runs=4, n_agents=3)
    states = [s.generate_state(4).tobytes() for per_agent in seeds for s in per_agent]
    assert len(set(states)) == 12
    single = np.random.SeedSequence(5).spawn(4)
    assert [s.generate_state(4).tolist() for s in seeds[0]] == [
        s.generate_state(4).tolist() for s in single
    ]
    again = agent_seeds(5, runs=4, n_agents=3)
    assert [s.spawn_key for s in again[2]] == [s.spawn_key for s in seeds[2]]


def test_team_advisors_first_advises_agent_0_only():
    adv = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0")]
    names = ["agent_0", "agent_1", "agent_2"]
    assert team_advisors(names, adv, "first") == {"agent_0": adv, "agent_1": [], "agent_2": []}
    assert team_advisors(names, adv, "all") == {n: adv for n in names}
    learners = grid_learners(["agent_0", "agent_1"], team_advisors(names[:2], adv, "first"), 2)
    assert [len(x.advisors) for x in learners] == [1, 0]


# --- the findings on a small grid -----------------------------------------------------------


def test_dynamic_advice_beats_base_on_team_steps():
    config = MultiGridConfig(runs=16, episodes=16, n_agents=2, size=6, max_steps=1000)
    frame = pd.concat([run_multi_grid_variant(config, v) for v in ("base", "dynamic-pb-vf")])
    tests = paired_tests(team_frame(frame))
    row = tests.iloc[0]
    assert (row.variant_a, row.variant_b) == ("base", "dynamic-pb-vf")  # records: ids
    assert row.mean_diff > 0 and row.p < 0.05  # base needs more team steps in all


def test_in_a_crowd_dynamic_advice_starts_faster_but_ends_slower_than_base():
    """Four agents on 8 x 8: the published selection on Q + Φ_0 is biased by Φ^π (Behboudian
    et al. 2020), so the advised agents keep to right/down moves and the team plateaus above
    the base learners, which find the shorter routes (docs/multi-agent.md, crowded grid)."""
    from scipy import stats

    config = MultiGridConfig(runs=20, episodes=60, n_agents=4, size=8, max_steps=2000)
    team = team_frame(pd.concat(
        [run_multi_grid_variant(config, v) for v in ("base", "dynamic-pb-vf")]
    ))

    def per_run(episodes):
        sub = team[team.episode.isin(episodes)]
        return sub.groupby(["variant", "run"]).steps.mean().unstack(0)

    first, last = per_run(range(10)), per_run(range(50, 60))
    base, dyn = "base", "dynamic-pb-vf"
    assert first[dyn].mean() < 0.5 * first[base].mean()
    assert stats.ttest_rel(first[dyn], first[base]).pvalue < 1e-3
    assert last[dyn].mean() > 1.5 * last[base].mean()
    assert stats.ttest_rel(last[dyn], last[base]).pvalue < 1e-3


def test_non_pb_advice_traps_the_agents_in_reward_cycles():
    """Walking into the bottom or right border earns advice forever: episodes are cut off."""
    config = MultiGridConfig(runs=10, episodes=20, n_agents=2, size=5, max_steps=100)
    last = {}
    for v in ("base", "non-pb-advice"):
        frame = run_multi_grid_variant(config, v)
        last[v] = frame[frame.episode >= 15]
    trapped, base = last["non-pb-advice"], last["base"]
    assert trapped.steps.mean() > 0.6 * config.max_steps
    assert trapped.truncated.mean() > 0.4
    assert trapped.groupby("agent").truncated.mean().min() > 0.25  # both agents get stuck
    assert base.steps.mean() < 0.2 * config.max_steps and not base.truncated.any()


# --- runners, records, configs ----------------------------------------------------------------


def test_reproduce_multi_grid_writes_outputs_and_resumes(tmp_path, monkeypatch):
    config = MultiGridConfig(runs=3, episodes=4, size=4, max_steps=60,
                             variants=("base", "non-pb-advice"), advised="first")
    out = tmp_path / "mg"
    frame = reproduce_multi_grid(config, out=out, progress=False)
    for name in ("manifest.json", "episodes.csv", "team.csv", "summary.md", "summary.csv",
                 "summary-agents.csv", "tests.csv", "tests-agents.csv", "team.png",
                 "agents.png"):
        assert (out / name).exists(), name
    assert len(frame) == 2 * 3 * 4 * 2
    assert set(frame.agent) == {"agent_0", "agent_1"}
    # advised = "first": only agent_0 is shaped
    non_pb = frame[frame.variant == "non-pb-advice"]
    assert (non_pb[non_pb.agent == "agent_1"].shaping == 0).all()
    assert (non_pb[non_pb.agent == "agent_0"].shaping > 0).all()
    text = (out / "summary.md").read_text()
    assert "Non-PB advice / agent_1" in text and "Paired t-tests" in text

    def boom(*args, **kwargs):
        raise AssertionError("a finished variant was run again")

    monkeypatch.setattr(multi_grid, "run_multi_grid_variant", boom)
    again = reproduce_multi_grid(config, out=out, progress=False)
    pd.testing.assert_frame_equal(again, frame)
    with pytest.raises(ConfigMismatchError):
        reproduce_multi_grid(dataclasses.replace(config, seed=1), out=out, progress=False)


def test_multi_cart_pole_wires_its_config_into_env_and_learners(tmp_path, monkeypatch):
    """The cart-pole study's env, learners and records, without the learning (whose numba
    compilation alone would cost this file several seconds; the runner is tested above)."""
    config = MultiCartPoleConfig(runs=2, episodes=3, n_agents=2, max_steps=40, n_tilings=4,
                                 variants=("base", "dynamic-pb-vf"), gammas=(0.8, 0.4),
                                 advised="first", force=7.0)
    seen = []

    def fake_runner(venv, learners, n_episodes, seed, progress, kernel=None):
        seen.append((venv, learners))
        shape = (venv.num_envs, n_episodes, venv.n_agents)
        steps = np.arange(np.prod(shape)).reshape(shape) + 1
        return multi_agent.MultiAgentLog(
            list(venv.possible_agents), steps, -np.ones(shape), np.zeros(shape),
            np.zeros(shape, dtype=bool), steps.max(axis=2),
        )

    monkeypatch.setattr(multi_cart_pole, "run_joint_learners", fake_runner)
    frame = reproduce_multi_cart_pole(config, out=tmp_path / "mc", progress=False)
    assert (tmp_path / "mc" / "summary.md").exists() and (tmp_path / "mc" / "team.png").exists()
    assert list(pd.unique(frame.variant)) == ["base", "dynamic-pb-vf"]
    assert frame.groupby("variant", sort=False).gamma.first().tolist() == [0.8, 0.4]
    (venv_b, base), (venv_d, dyn) = seen
    assert (venv_d.num_envs, venv_d.n_agents, venv_d.max_steps) == (2, 2, 40)
    assert venv_d.integrator == config.integrator and venv_d._params[FORCE] == 7.0
    assert [x.gamma for x in base + dyn] == [0.8, 0.8, 0.4, 0.4]
    assert [len(x.advisors) for x in base + dyn] == [0, 0, 1, 0]  # agent_0 advised only
    advisor = dyn[0].advisors[0]
    assert (advisor.method.id, advisor.signal.name, advisor.c) == (
        "dynamic-pb-vf", "CartPoleLean", config.c)
    assert dyn[0].features.n_active == 4 and dyn[0].lam == config.lam
    seeds = agent_seeds(config.seed, 2, 2)
    for k in range(2):
        expected = SarsaAgent(2, dyn[k].features, runs=2, seed=seeds[k]).rng
        np.testing.assert_array_equal(dyn[k].rng, expected)


def test_shipped_configs_are_the_defaults_and_every_field_is_documented():
    for cls, name in ((MultiGridConfig, "multi-grid.toml"),
                      (MultiCartPoleConfig, "multi-cart-pole.toml")):
        path = resources.files("experiments") / "configs" / name
        assert load_toml(cls, path) == cls()
        assert set(field_docs(cls)) == {f.name for f in dataclasses.fields(cls)}
    grid = MultiGridConfig()
    assert (grid.runs, grid.episodes, grid.size, grid.max_steps) == (50, 100, 20, 10000)
    assert (grid.gamma, grid.epsilon, grid.alpha, grid.tau, grid.beta, grid.c) == (
        0.99, 0.1, 0.05, 0.999, 0.1, 1.0)
    assert grid.team_reward is False and grid.advised == "all"
    study = ("base", "non-pb-advice", "dynamic-pb-vf", "corrected-dpba", "pies")
    cart = MultiCartPoleConfig()
    assert grid.variants == cart.variants == study
    assert (cart.runs, cart.episodes, cart.gammas, cart.advised) == (50, 100, (0.8,) * 5, "all")


def test_one_advised_cart_pole_study_is_shipped_and_named():
    from experiments.results import RESULTS

    spec = RESULTS["multi-cart-pole-one-advised"]
    assert spec.config is MultiCartPoleConfig and spec.runner is multi_cart_pole.run_multi_cart_pole
    assert spec.report is multi_cart_pole.report_multi_cart_pole and spec.longer_is_better
    config = load_toml(spec.config, resources.files("experiments") / "configs" / spec.toml)
    assert config == dataclasses.replace(
        MultiCartPoleConfig(), advised="first",
        variants=("base", "non-pb-advice", "dynamic-pb-vf"), gammas=(0.8, 0.8, 0.8),
    )


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_agents": 0}, "n_agents"),
        ({"n_agents": 2.5}, "n_agents"),
        ({"n_agents": 16, "size": 4}, "size \\* size"),
        ({"variants": ("base", "dynamic-pb")}, "did you mean 'dynamic-pb-vf'"),
        ({"variants": ()}, "at least one"),
        ({"variants": ("base", "base")}, "distinct"),
        ({"advised": "second"}, "advised"),
        ({"team_reward": "yes"}, "team_reward"),
        ({"gamma": 1.5}, "gamma"),
        ({"runs": 0}, "runs"),
    ],
)
def test_bad_grid_configs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MultiGridConfig(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_agents": 0}, "n_agents"),
        ({"gammas": (0.8,)}, "one γ per variant"),
        ({"variants": ("base",), "gammas": (1.5,)}, "gamma"),
        ({"variants": ("base",), "gammas": ("x",)}, "gammas must be numbers"),
        ({"variants": ("pie",), "gammas": (0.9,)}, "did you mean 'pies'"),
        ({"xi_episodes": 0}, "xi_episodes"),
        ({"advised": "none"}, "advised"),
        ({"integrator": "rk4"}, "integrator"),
    ],
)
def test_bad_cart_pole_configs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MultiCartPoleConfig(**kwargs)


def test_bad_learners_and_advisors():
    names = ["agent_0", "agent_1"]
    adv = Advisor("non-pb-advice", signal="grid/right-down-v0")
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['agent_2'\]"):
        grid_learners(names, {"agent_2": [adv]}, 2)
    with pytest.raises(ValueError, match=r"\['agent1'\] \(did you mean 'agent_1'\?\)"):
        grid_learners(names, {"agent1": [adv]}, 2)
    with pytest.raises(ValueError, match="list of Advisors"):
        grid_learners(names, {"agent_0": adv}, 2)
    with pytest.raises(ValueError, match="distinct"):
        grid_learners(["agent_0", "agent_0"], {}, 2)
    venv = MultiGridVectorEnv(num_envs=2, n_agents=2, size=4)
    a, b = grid_learners(names, {}, 2, size=4)
    with pytest.raises(ValueError, match="one learner per agent"):
        run_independent_learners(venv, [a], 1)
    with pytest.raises(ValueError, match="its own learner"):
        run_independent_learners(venv, [a, a], 1)
    (c,) = grid_learners(["agent_0"], {}, 3, size=4)
    with pytest.raises(ValueError, match="batches 3 runs"):
        run_independent_learners(venv, [a, c], 1)
    two_actions = SarsaAgent(2, one_hot((4, 4)), runs=2)
    with pytest.raises(ValueError, match="2 actions"):
        run_independent_learners(venv, [a, two_actions], 1)
    three_vars = SarsaAgent(4, one_hot((4, 4, 2)), runs=2)
    with pytest.raises(ValueError, match="learner of agent_1 reads states of 3 variables"):
        run_independent_learners(venv, [a, three_vars], 1)
    with pytest.raises(ValueError, match="n_episodes"):
        run_independent_learners(venv, [a, b], 0)
    with pytest.raises(ValueError, match="multi-agent vector env"):
        run_independent_learners(GridWorldEnv(size=4), [a, b], 1)
    with pytest.raises(ValueError, match="variant"):
        run_multi_grid_variant(MultiGridConfig(runs=2, size=4), "random")
