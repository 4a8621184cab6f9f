"""The agent: the compiled loop and the Python API agree; runs are reproducible and independent."""

import gymnasium
import numpy as np
import pytest
from conftest import assert_python_api_is_the_loop
from numba import njit

import envs  # noqa: F401 - registers the environments
from advice import AdviceSignal, Advisor, PluginError, SarsaAgent, StepSize, one_hot
from advice.rng import integer, uniform
from envs import EnvKernel, GridWorldEnv

SIZE = 6


def grid_agent(runs=4, seed=11, method="dynamic-pb-vf", **kw):
    advisors = [Advisor(method, signal="grid/right-down-v0", c=1.0, beta=0.1)]
    return SarsaAgent(
        4, one_hot((SIZE, SIZE)), advisors, runs=runs, gamma=0.95, epsilon=0.1,
        alpha=StepSize(0.2, 0.99), seed=seed, **kw,
    )


def test_compiled_loop_equals_python_api_on_the_gymnasium_vector_env():
    """One implementation: driving the vector env through act/learn gives the same runs."""
    runs, episodes, max_steps = 4, 6, 200
    assert_python_api_is_the_loop(lambda: grid_agent(runs=runs), runs, episodes, SIZE,
                                  max_steps, arrays=("q", "phi", "alpha"))


def test_single_gymnasium_env_is_a_batch_of_one():
    episodes, max_steps = 4, 200
    fast = grid_agent(runs=1, seed=11)
    log = fast.run(GridWorldEnv(size=SIZE, max_steps=max_steps), episodes)
    slow = grid_agent(runs=1, seed=11)
    env = gymnasium.make("advice/GridWorld-v0", size=SIZE, max_steps=max_steps)
    lengths = []
    for _ in range(episodes):
        obs, _ = env.reset()
        a = slow.act(obs[None])
        n = 0
        while True:
            obs2, r, term, trunc, _ = env.step(int(a[0]))
            a, _ = slow.learn(obs[None], a, [r], obs2[None], [term])
            n += 1
            obs = obs2
            if term or trunc:
                break
        slow.end_episode([True])
        lengths.append(n)
    assert lengths == log.steps[0].tolist()
    np.testing.assert_array_equal(slow.q, fast.q)


def test_same_seed_same_results_and_runs_do_not_depend_on_batch():
    env = GridWorldEnv(size=SIZE, max_steps=300)
    a = grid_agent(runs=3, seed=5).run(env, 5)
    b = grid_agent(runs=3, seed=5).run(env, 5)
    np.testing.assert_array_equal(a.steps, b.steps)
    seeds = np.random.SeedSequence(5).spawn(3)
    solo = SarsaAgent(
        4, one_hot((SIZE, SIZE)), [Advisor("dynamic-pb-vf", signal="grid/right-down-v0")],
        runs=1, gamma=0.95, epsilon=0.1, alpha=StepSize(0.2, 0.99), seed=[seeds[2]],
    ).run(env, 5)
    np.testing.assert_array_equal(solo.steps[0], a.steps[2])
    c = grid_agent(runs=3, seed=6).run(env, 5)
    assert not np.array_equal(a.steps, c.steps)


def test_run_continues_where_it_stopped():
    env = GridWorldEnv(size=SIZE, max_steps=300)
    whole = grid_agent(seed=2).run(env, 6)
    agent = grid_agent(seed=2)
    first, second = agent.run(env, 2), agent.run(env, 4)
    np.testing.assert_array_equal(np.hstack([first.steps, second.steps]), whole.steps)


def test_alpha_decays_per_episode_by_default():
    agent = grid_agent(runs=2)
    agent.run(GridWorldEnv(size=SIZE, max_steps=50), 3)
    np.testing.assert_allclose(agent.alpha, 0.2 * 0.99**3)
    assert StepSize(0.2, 0.99).value(3) == pytest.approx(0.2 * 0.99**3)
    assert StepSize(0.2, 0.99, form="literal").value(3) == pytest.approx(0.2 * 0.99**3)


def test_alpha_per_step_literal_form():
    agent = SarsaAgent(
        4, one_hot((SIZE, SIZE)), runs=1, alpha=StepSize(0.2, 0.99, every="step", form="literal")
    )
    log = agent.run(GridWorldEnv(size=SIZE, max_steps=7), 1)
    t = int(log.steps[0, 0])
    assert agent.alpha[0] == pytest.approx(0.2 * 0.99 ** (t * (t - 1) / 2))


def test_episode_log_frame_is_tidy():
    log = grid_agent(runs=2).run(GridWorldEnv(size=SIZE, max_steps=100), 3)
    frame = log.to_frame(variant="dyn")
    assert list(frame.columns[:3]) == ["variant", "run", "episode"]
    assert len(frame) == 6
    assert frame.loc[(frame.run == 1) & (frame.episode == 2), "steps"].item() == log.steps[1, 2]


class NaNSignal(AdviceSignal):
    """Returns NaN after the first state."""

    from numba import njit as _njit

    @staticmethod
    @_njit
    def kernel(state, action, next_state, params):
        return np.nan if state[0] > 0 else 0.0


class ArraySignal(AdviceSignal):
    from numba import njit as _njit

    @staticmethod
    @_njit
    def kernel(state, action, next_state, params):
        return np.zeros(2)


def test_nan_signal_is_named():
    agent = SarsaAgent(4, one_hot((SIZE, SIZE)), [Advisor("non-pb-advice", signal=NaNSignal())])
    with pytest.raises(PluginError, match="NaNSignal"):
        agent.run(GridWorldEnv(size=SIZE, max_steps=100), 2)


def test_wrong_shape_signal_is_named():
    agent = SarsaAgent(4, one_hot((SIZE, SIZE)), [Advisor("non-pb-advice", signal=ArraySignal())])
    with pytest.raises(PluginError, match="ArraySignal.*one float"):
        agent.run(GridWorldEnv(size=SIZE, max_steps=100), 1)


@pytest.mark.parametrize("runs", [5, 20])  # one run per block; uneven blocks of 2-3 runs
def test_results_do_not_depend_on_threads(runs):
    env = GridWorldEnv(size=SIZE, max_steps=300)
    one = grid_agent(runs=runs, seed=9, threads=1)
    two = grid_agent(runs=runs, seed=9, threads=2)
    np.testing.assert_array_equal(one.run(env, 4).steps, two.run(env, 4).steps)
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_array_equal(one.phi, two.phi)


def test_epsilon_falls_linearly_per_run():
    """ε from 1 to 0 over 4 episodes: after that, greedy (ties broken at random, Q = 0 here)."""
    agent = SarsaAgent(4, one_hot((SIZE, SIZE)), runs=1, epsilon=1.0, epsilon_final=0.0,
                       epsilon_episodes=4, seed=0)
    agent.q[0, :, 3] = 1.0  # left is greedy everywhere
    picks = []
    for _ in range(6):
        picks.append(np.mean([agent.act([(2, 2)])[0] == 3 for _ in range(2000)]))
        agent.end_episode([True])
    expected = [1 - e * 3 / 4 for e in (1.0, 0.75, 0.5, 0.25, 0.0, 0.0)]  # P(left) = 1 − 3ε/4
    np.testing.assert_allclose(picks, expected, atol=0.04)


@njit(cache=True)
def _random_start(state, params, rng):
    state[0] = integer(rng, 10)


@njit(cache=True)
def _one_step(state, action, params, rng):
    return state[0] + uniform(rng), True  # the reward shows the run's draws


def test_environment_kernels_draw_from_the_run_s_own_stream():
    """Stochastic dynamics in the compiled loop: reproducible per run, whatever the batch."""
    env = EnvKernel(_one_step, _random_start, np.zeros(0), 1, 2, 5, "random start")

    def returns(seeds, threads=1):
        agent = SarsaAgent(2, one_hot((10,)), runs=len(seeds), seed=seeds, threads=threads)
        return agent.run(env, 30, progress=False).returns

    seeds = np.random.SeedSequence(5).spawn(3)
    batch = returns(seeds)
    assert len(np.unique(np.floor(batch))) == 10  # every start cell is drawn
    assert np.all((batch >= 0) & (batch < 10))
    np.testing.assert_array_equal(returns(seeds, threads=2), batch)
    for r in range(3):
        np.testing.assert_array_equal(returns([seeds[r]])[0], batch[r])
