"""The compiled loop of several agents (advice.joint_loop) against the Python runner of
independent learners (experiments.studies.multi_agent.run_independent_learners): the same
seeds give the same Q, Φ, α and episode logs, bit for bit."""

import numpy as np
import pytest
from conftest import assert_same_joint_runs

from advice import Advisor, StepSize, one_hot
from advice.joint_loop import run_joint
from envs.multi_grid import MultiGridEnv, MultiGridVectorEnv, multi_grid_joint_step
from experiments.studies.multi_agent import (
    independent_learners,
    run_independent_learners,
    run_joint_learners,
    team_advisors,
)
from experiments.studies.multi_cart_pole import MultiCartPoleConfig
from experiments.studies.table_1 import cart_pole_advisors, cart_pole_features


def _learners(venv, advisors, runs, size, seed=5):
    return independent_learners(
        venv.possible_agents, advisors, n_actions=4, features=one_hot((size, size)),
        runs=runs, seed=seed, gamma=0.99, epsilon=0.1, alpha=StepSize(0.05, 0.99),
    )


def _both(advisors, runs=3, episodes=6, size=5, n_agents=3, max_steps=150, team=False):
    venv = MultiGridVectorEnv(num_envs=runs, n_agents=n_agents, size=size,
                              max_steps=max_steps, team_reward=team)
    python = _learners(venv, advisors, runs, size)
    ref = run_independent_learners(venv, python, episodes)
    compiled = _learners(venv, advisors, runs, size)
    log = run_joint_learners(venv, compiled, episodes)
    return python, ref, compiled, log




def test_base_learners_are_the_python_runner_bit_for_bit():
    python, ref, compiled, log = _both({})
    assert ref.truncated.any() and not ref.truncated.all()  # some agents cut off, some not
    assert_same_joint_runs(python, ref, compiled, log)


def test_advised_learners_are_the_python_runner_bit_for_bit():
    advice = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", beta=0.1)]
    python, ref, compiled, log = _both({"agent_0": advice, "agent_2": [
        Advisor("non-pb-advice", signal="grid/right-down-v0")]})
    assert np.abs(ref.shaping[..., 0]).sum() > 0
    assert_same_joint_runs(python, ref, compiled, log)


def test_team_reward_is_the_python_runner_bit_for_bit():
    advice = [Advisor("static-pb", potential="grid/x-plus-y-v0")]
    python, ref, compiled, log = _both({"agent_1": advice}, n_agents=2, team=True)
    assert_same_joint_runs(python, ref, compiled, log)


def test_multi_cart_pole_is_the_python_runner_bit_for_bit():
    """Tile coding, traces (λ = 0.9), float32 observations, a shared reward and end."""
    config = MultiCartPoleConfig(runs=2, episodes=4, n_agents=3, max_steps=300, n_tilings=4,
                                 variants=("dynamic-pb-vf",), gammas=(0.8,), advised="first")
    venv = config.env()
    advisors = cart_pole_advisors("dynamic-pb-vf", config.single_agent_config())

    def agents():
        return independent_learners(
            venv.possible_agents, team_advisors(venv.possible_agents, advisors, "first"),
            n_actions=2, features=cart_pole_features(config), runs=config.runs,
            seed=config.seed, gamma=0.8, epsilon=config.epsilon,
            alpha=StepSize(config.alpha, config.tau), divide_by_active=True, lam=config.lam,
        )

    python = agents()
    ref = run_independent_learners(venv, python, config.episodes)
    compiled = agents()
    log = run_joint_learners(venv, compiled, config.episodes)
    assert ref.truncated.any() and not ref.truncated.all()
    assert_same_joint_runs(python, ref, compiled, log)


def test_joint_kernel_is_the_parallel_env_step():
    """The joint kernel's step is the PettingZoo env's, agent by agent."""
    env = MultiGridEnv(n_agents=3, size=3, max_steps=50)
    env.reset()
    venv = MultiGridVectorEnv(num_envs=1, n_agents=3, size=3, max_steps=50)
    kernel = venv.joint_kernel()
    state = np.zeros(kernel.state_dim)
    kernel.reset(state, kernel.params, np.zeros(4, dtype=np.uint64))
    rng = np.random.default_rng(0)
    rewards, terminated = np.zeros(3), np.zeros(3, dtype=bool)
    for _ in range(30):
        acts = rng.integers(0, 4, 3)
        live = env.agents
        _, rew, term, _, _ = env.step(
            {a: int(acts[i]) for i, a in enumerate(env.possible_agents) if a in live})
        multi_grid_joint_step(state, acts, kernel.params, np.zeros(4, dtype=np.uint64),
                              rewards, terminated)
        for i, a in enumerate(env.possible_agents):
            if a in rew:
                assert rewards[i] == rew[a] and terminated[i] == term[a]
        np.testing.assert_array_equal(state[:6].reshape(3, 2), env.state())
        if not env.agents:
            break


def test_run_joint_checks_its_agents():
    venv = MultiGridVectorEnv(num_envs=2, n_agents=2, size=4)
    agents = _learners(venv, {}, 2, 4)
    with pytest.raises(ValueError, match="one agent per agent"):
        run_joint(venv.joint_kernel(), agents[:1], 1)
    with pytest.raises(ValueError, match="same one"):
        run_joint(venv.joint_kernel(), [agents[0], agents[0]], 1)


def test_benchmark_times_the_joint_loop_beside_the_single_agent_loop(capsys):
    from experiments.benchmarks.cli import benchmark

    out = benchmark(["--task", "multi-agent", "--agents", "2", "--runs", "2", "--episodes", "2",
                     "--size", "4", "--python-episodes", "1", "--multi-variants", "base",
                     "--joint-threads", "2"])
    (row,) = out["joint"]
    assert row["joint_steps"] > 0 and row["agents"] == 2 and row["joint_threads"] == 2
    assert min(row["joint_rate"], row["python_rate"], row["single_generic_rate"],
               row["single_specialised_rate"], row["joint_threaded_rate"]) > 0
    text = capsys.readouterr().out
    assert "joint loop" in text and "base: the joint loop on 2 threads:" in text


def test_the_runs_split_over_threads_give_the_same_bytes():
    """Each run has its own streams: three runs in one block or in three blocks on three
    threads learn the same steps, returns, Q and Φ, bit for bit."""
    advice = {"agent_0": [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", beta=0.1)]}
    venv = MultiGridVectorEnv(num_envs=3, n_agents=3, size=5, max_steps=150)
    one, three = _learners(venv, advice, 3, 5), _learners(venv, advice, 3, 5)
    a = run_joint_learners(venv, one, 6, threads=1)
    b = run_joint_learners(venv, three, 6, threads=3)
    for field in ("steps", "returns", "shaping", "truncated", "team_steps"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    for x, y in zip(one, three, strict=True):
        np.testing.assert_array_equal(x.q, y.q)
        np.testing.assert_array_equal(x.phi, y.phi)
    with pytest.raises(ValueError, match="threads must be an integer"):
        run_joint_learners(venv, _learners(venv, advice, 3, 5), 1, threads=0)
