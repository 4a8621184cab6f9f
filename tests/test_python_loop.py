"""Any Gymnasium env in ``agent.run``: the Python loop is the hand-written act/learn loop and the
compiled loop's bookkeeping; the FrozenLake twin is Gymnasium's FrozenLake, draw for draw."""

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

import envs  # noqa: F401 - registers the environments
from advice import Advisor, EnsembleAgent, SarsaAgent, StepSize, one_hot
from advice.rng import seed_streams, uniform
from envs import GridWorldEnv
from envs.frozen_lake import frozen_lake_kernel


class StreamShim:
    """A stand-in for a Gymnasium env's ``np_random`` that draws from an ``advice.rng`` stream."""

    def __init__(self, stream):
        self.stream = stream  # uint64[4], advanced in place

    def random(self):
        return uniform(self.stream)


def lake_agent(runs=1, seed=3, **kw):
    kw = {"epsilon": 0.3, "epsilon_final": 0.05, "epsilon_episodes": 40,
          "alpha": StepSize(0.2, 0.99), **kw}
    return SarsaAgent(4, one_hot((16,)), runs=runs, gamma=0.95, seed=seed, **kw)


def assert_same_runs(a, b, log_a, log_b):
    for name in ("steps", "returns", "shaping"):
        np.testing.assert_array_equal(getattr(log_a, name), getattr(log_b, name), err_msg=name)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.alpha, b.alpha)
    np.testing.assert_array_equal(a.rng, b.rng)
    assert a.episodes_done == b.episodes_done


# -- agent.run on a Gymnasium env is the hand-written loop --------------------------------------
def test_run_on_a_gymnasium_env_is_the_hand_written_loop():
    """FrozenLake-v1 (slippery, Gymnasium's own random numbers) on the same seeds."""
    episodes = 60
    env = gymnasium.make("FrozenLake-v1")
    env.reset(seed=7)
    fast = lake_agent()
    log = fast.run(env, episodes)

    slow = lake_agent()
    env = gymnasium.make("FrozenLake-v1")
    env.reset(seed=7)
    steps = np.zeros((1, episodes), dtype=np.int64)
    returns = np.zeros((1, episodes))
    shaping = np.zeros((1, episodes, 1))
    for e in range(episodes):
        obs, _ = env.reset()
        actions = slow.act([[obs]])
        while True:
            obs2, reward, terminated, truncated, _ = env.step(int(actions[0]))
            actions, f = slow.learn([[obs]], actions, [reward], [[obs2]], [terminated])
            steps[0, e] += 1
            returns[0, e] += reward
            shaping[0, e] += f[0]
            obs = obs2
            if terminated or truncated:
                break
        slow.end_episode([True])
    np.testing.assert_array_equal(log.steps, steps)
    np.testing.assert_array_equal(log.returns, returns)
    np.testing.assert_array_equal(log.shaping, shaping)
    assert returns.sum() > 0  # it reached the goal: the returns say something
    np.testing.assert_array_equal(fast.q, slow.q)
    np.testing.assert_array_equal(fast.alpha, slow.alpha)
    np.testing.assert_array_equal(fast.rng, slow.rng)
    assert fast.episodes_done == episodes


# -- ... and the compiled loop's bookkeeping, bit for bit --------------------------------------
def shimmed(env, streams):
    """Point each sub-env's ``np_random`` at its run's stream (the agent's own row)."""
    for e, stream in zip(env, streams, strict=True):
        e.unwrapped.np_random = StreamShim(stream)


def lake_envs(how, runs, agent, **kw):
    """Gymnasium's FrozenLake as ``how`` (single, list or a vector env's autoreset mode),
    drawing from ``agent``'s streams."""
    if how == "single":
        env = gymnasium.make("FrozenLake-v1", **kw)
        shimmed([env], agent.rng)
        return env
    if how == "list":
        env = [gymnasium.make("FrozenLake-v1", **kw) for _ in range(runs)]
        shimmed(env, agent.rng)
        return env
    env = gymnasium.make_vec("FrozenLake-v1", num_envs=runs, vectorization_mode="sync",
                             vector_kwargs={"autoreset_mode": how}, **kw)
    shimmed(env.envs, agent.rng)
    return env


@pytest.mark.parametrize("how", ["single", "list", AutoresetMode.NEXT_STEP,
                                 AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_gymnasium_frozen_lake_through_run_is_the_compiled_twin(how):
    """Gymnasium's env drawing from the run's stream, in the Python loop, gives the compiled
    loop's runs on the twin: ε schedule, α decaying per step, every draw in the same order.

    A vector env steps a run that has finished its episodes on with the others (its sub-env
    then draws from that run's stream): it is run in one call, its streams not compared.
    """
    runs = 1 if how == "single" else 2
    kw = {"alpha": StepSize(0.2, 0.9995, every="step")}
    fast = lake_agent(runs, **kw)
    log = fast.run(frozen_lake_kernel(), 80)
    slow = lake_agent(runs, **kw)
    env = lake_envs(how, runs, slow)
    separate = how in ("single", "list")
    # a second call goes on where the first stopped
    logs = [slow.run(env, 30), slow.run(env, 50)] if separate else [slow.run(env, 80)]
    assert log.returns.sum() > 0
    for name in ("steps", "returns", "shaping"):
        joined = np.concatenate([getattr(part, name) for part in logs], axis=1)
        np.testing.assert_array_equal(getattr(log, name), joined, err_msg=name)
    np.testing.assert_array_equal(fast.q, slow.q)
    np.testing.assert_array_equal(fast.alpha, slow.alpha)
    np.testing.assert_array_equal(fast.alpha_t, slow.alpha_t)
    if separate:
        np.testing.assert_array_equal(fast.rng, slow.rng)
    assert fast.episodes_done == slow.episodes_done == 80


def grid_agent(**kw):
    advisors = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.1),
                Advisor("myopic-pb", signal="grid/right-v0", c=0.5)]  # a bias from the start
    return SarsaAgent(4, one_hot((6, 6)), advisors, runs=3, gamma=0.95, epsilon=0.2,
                      epsilon_final=0.0, epsilon_episodes=5, alpha=StepSize(0.2, 0.99),
                      seed=5, **kw)


@pytest.mark.parametrize("mode", [None, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_the_grid_vector_env_through_run_is_the_compiled_loop_with_its_logs(mode):
    """The library's own grid as a plain Gymnasium vector env (no kernel): shaping, the
    diagnostics' counts, Φ, Q and every stream as the compiled loop leaves them. Many
    episodes are truncated: their last state bootstraps, so it must be the right one."""
    fast = grid_agent(diagnostics=True)
    log = fast.run(GridWorldEnv(size=6, max_steps=60), 8)
    slow = grid_agent(diagnostics=True)
    if mode is None:  # the grid's own vector twin (NEXT_STEP)
        venv = gymnasium.make_vec("advice/GridWorld-v0", num_envs=3,
                                  vectorization_mode="vector_entry_point", size=6, max_steps=60)
    else:
        venv = gymnasium.make_vec("advice/GridWorld-v0", num_envs=3, vectorization_mode="sync",
                                  vector_kwargs={"autoreset_mode": mode}, size=6, max_steps=60)
    assert not hasattr(venv, "kernel")
    assert (log.steps == 60).sum() > 3
    slow_log = slow.run(venv, 8)
    assert_same_runs(fast, slow, log, slow_log)
    assert np.abs(log.shaping).sum() > 0 and log.opinions.sum() > 0
    np.testing.assert_array_equal(log.opinions, slow_log.opinions)
    np.testing.assert_array_equal(log.followed, slow_log.followed)


def test_an_ensemble_runs_a_gymnasium_env_as_its_compiled_loop():
    def make():
        advisors = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.2),
                    Advisor("myopic-pb", signal="grid/right-v0", c=0.5)]
        return EnsembleAgent(4, one_hot((6, 6)), advisors, unshaped=True, rule="rank", runs=3,
                             gamma=0.95, epsilon=0.1, alpha=StepSize(0.2, 0.99), seed=2,
                             threads=1, lam=0.3)

    fast = make()
    log = fast.run(GridWorldEnv(size=6, max_steps=200), 5)
    slow = make()
    venv = gymnasium.make_vec("advice/GridWorld-v0", num_envs=3,
                              vectorization_mode="vector_entry_point", size=6, max_steps=200)
    slow_log = slow.run(venv, 5)
    assert type(slow_log) is type(log)
    assert_same_runs(fast, slow, log, slow_log)
    for name in ("opinions", "followed", "decisions", "votes"):
        np.testing.assert_array_equal(getattr(log, name), getattr(slow_log, name), err_msg=name)
    assert log.decisions.sum() > 0


# -- the worked example: the twin is Gymnasium's FrozenLake, step by step ----------------------
@pytest.mark.parametrize("map_name", ["4x4", "8x8"])
@pytest.mark.parametrize("slippery", [False, True])
def test_the_frozen_lake_twin_steps_as_gymnasium(map_name, slippery):
    """Fed the same uniforms, the twin's and Gymnasium's transitions and draws are the same."""
    kernel = frozen_lake_kernel(map_name=map_name, is_slippery=slippery)
    env = gymnasium.make("FrozenLake-v1", map_name=map_name, is_slippery=slippery)
    assert kernel.max_steps == env.spec.max_episode_steps
    twin_stream = seed_streams([np.random.SeedSequence(1)])[0]
    gym_stream = twin_stream.copy()
    env.unwrapped.np_random = StreamShim(gym_stream)
    actions = np.random.default_rng(0).integers(0, 4, size=3000)
    state = np.zeros(1)
    kernel.reset(state, kernel.params, twin_stream)
    obs, _ = env.reset()
    episodes, moves, intended = 0, 0, 0
    for a in actions:
        assert obs == state[0]
        reward, terminated = kernel.step(state, a, kernel.params, twin_stream)
        obs2, gym_reward, gym_terminated, truncated, _ = env.step(int(a))
        assert (obs2, gym_reward, gym_terminated) == (state[0], reward, terminated)
        np.testing.assert_array_equal(twin_stream, gym_stream)  # one draw each, the same
        ncol = int(map_name[0])
        row, col, row2, col2 = obs // ncol, obs % ncol, obs2 // ncol, obs2 % ncol
        if (row, col) != (row2, col2):
            moves += 1
            intended += {0: col2 < col, 1: row2 > row, 2: col2 > col, 3: row2 < row}[int(a)]
        obs = obs2
        if terminated or truncated:
            episodes += 1
            kernel.reset(state, kernel.params, twin_stream)
            obs, _ = env.reset()
    assert episodes > 20
    if slippery:  # the slips happened: the stochastic branch was compared too
        assert intended < 0.7 * moves
    else:  # every move that moved went the intended way
        assert intended == moves


def test_the_slippery_twin_draws_from_the_runs_stream():
    """Its slips are the stream's: one uniform per step, the outcome Gymnasium's categorical
    choice of it; other streams slip otherwise, in about a third of the moves each way."""
    kernel = frozen_lake_kernel(is_slippery=True)
    stream = seed_streams([np.random.SeedSequence(4)])[0]
    fail = (1 - 1 / 3) / 2
    outcomes = np.zeros(3)
    for _ in range(6000):
        state = np.array([6.0])  # cell (1, 2) of the 4 x 4 map
        before = stream.copy()
        kernel.step(state, 1, kernel.params, stream)  # DOWN
        u = uniform(before)
        np.testing.assert_array_equal(before, stream)  # exactly one draw
        slip = int(np.argmax(np.cumsum([fail, 1 / 3, fail]) > u))
        # Gymnasium's order: (a − 1) % 4, a, (a + 1) % 4: LEFT to cell 5, DOWN to 10, RIGHT to 7
        assert state[0] == (5.0, 10.0, 7.0)[slip]
        outcomes[slip] += 1
    np.testing.assert_allclose(outcomes / outcomes.sum(), 1 / 3, atol=0.02)
    # runs are independent: each run's slips depend on its own stream only
    seeds = np.random.SeedSequence(9).spawn(3)
    batch = lake_agent(runs=3, seed=seeds)
    log = batch.run(frozen_lake_kernel(), 20)
    solo = lake_agent(runs=1, seed=[seeds[2]])
    np.testing.assert_array_equal(solo.run(frozen_lake_kernel(), 20).steps[0], log.steps[2])
    assert len({tuple(row) for row in log.steps}) == 3


# -- actionable errors --------------------------------------------------------------------------
class DictObservations(gymnasium.Env):
    observation_space = spaces.Dict({"cell": spaces.Discrete(16)})
    action_space = spaces.Discrete(4)


@pytest.mark.parametrize(("make_env", "agent_kw", "message"), [
    (lambda: gymnasium.make("MountainCarContinuous-v0"), {"n_actions": 1},
     r"action space must be Discrete\(1\); got Box"),
    (lambda: gymnasium.make("CartPole-v1"), {}, r"CartPole-v1 has 2 actions .* n_actions=4"),
    (lambda: DictObservations(), {}, r"Dict.* allowed spaces: Discrete, Box, MultiDiscrete"),
    (lambda: gymnasium.make("CartPole-v1"), {"n_actions": 2},
     r"observations \(Box.*\) are 4 numbers, the features one_hot.* read 1"),
    (lambda: gymnasium.make("FrozenLake-v1"), {"runs": 2},
     r"a single gymnasium.Env is a batch of one run; the agent has runs=2"),
    (lambda: gymnasium.make_vec("FrozenLake-v1", num_envs=3), {"runs": 2},
     r"num_envs=3, the agent runs=2"),
    (lambda: [gymnasium.make("FrozenLake-v1")] * 3, {"runs": 2},
     r"one per run; got 3, the agent runs=2"),
    (lambda: "FrozenLake-v1", {}, r"env must be an environment with a kernel\(\)"),
])
def test_an_env_the_loop_cannot_take_is_refused_with_what_is_allowed(make_env, agent_kw,
                                                                     message):
    kw = {"n_actions": 4, "runs": 1, **agent_kw}
    agent = SarsaAgent(kw.pop("n_actions"), one_hot((16,)), **kw)
    with pytest.raises((ValueError, TypeError), match=message):
        agent.run(make_env(), 1)
    assert agent.episodes_done == 0


def test_an_observation_the_features_do_not_cover_names_the_state():
    agent = lake_agent()
    env = gymnasium.make("FrozenLake8x8-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"outside what the features one_hot.* cover"):
        agent.run(env, 50)


def test_the_progress_bar_shows_the_gymnasium_env(capsys):
    env = gymnasium.make("FrozenLake-v1")
    env.reset(seed=0)
    lake_agent().run(env, 20, progress=True)
    assert "FrozenLake-v1 x1 runs" in capsys.readouterr().err
