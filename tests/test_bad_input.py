"""Invalid parameters raise errors that name the parameter, the value and what is allowed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from advice import Advisor, SarsaAgent, StepSize, one_hot

FEATURES = one_hot((4, 4))


@pytest.mark.parametrize("kwargs, match", [
    ({"gamma": 1.1}, r"gamma must be in \[0, 1\]; got 1.1"),
    ({"gamma": -0.5}, r"gamma must be in \[0, 1\]; got -0.5"),
    ({"epsilon": 2}, r"epsilon must be in \[0, 1\]; got 2"),
    ({"runs": 0}, r"runs must be an integer in \[1, inf\]; got 0"),
    ({"runs": 2.5}, r"runs must be an integer; got 2.5"),
    ({"alpha": 0.0}, r"alpha must be in \(0, 1\]; got 0.0"),
    ({"alpha": -0.1}, r"alpha must be in \(0, 1\]"),
    ({"gamma": float("nan")}, "gamma must be a finite number; got nan"),
])
def test_agent_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SarsaAgent(4, FEATURES, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    ({"beta": 0.0}, r"beta must be in \(0, 1\]; got 0.0"),
    ({"beta": -1}, r"beta must be in \(0, 1\]"),
    ({"nu": 1.5}, r"nu must be in \[0, 1\]; got 1.5"),
    ({"c": float("inf")}, "c must be a finite number"),
])
def test_advisor_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Advisor("dynamic-pb-vf", signal="grid/right-down-v0", **kwargs)


def test_method_without_its_knowledge():
    with pytest.raises(ValueError, match="'dynamic-pb-vf' needs an advice signal"):
        Advisor("dynamic-pb-vf")
    with pytest.raises(ValueError, match="'static-pb' needs a state potential.*grid/x-plus-y-v0"):
        Advisor("static-pb")


@pytest.mark.parametrize("kwargs, match", [
    ({"tau": 0.0}, r"tau must be in \(0, 1\]"),
    ({"every": "week"}, "every must be one of 'episode', 'step'; got 'week'"),
    ({"form": "linear"}, "form must be one of 'exponential', 'literal', 'constant'"),
])
def test_step_size_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StepSize(**kwargs)


def test_one_hot_dims():
    with pytest.raises(ValueError, match="one_hot dims must be positive integers"):
        one_hot((0, 3))


def test_states_of_the_wrong_shape():
    agent = SarsaAgent(4, FEATURES, runs=2)
    expected = r"states must have shape \(runs=2, state_dim=2\); got \(3, 2\)"
    with pytest.raises(ValueError, match=expected):
        agent.act([[0, 0]] * 3)
    with pytest.raises(ValueError, match=r"state_dim=2\); got \(2, 3\)"):
        agent.act([[0, 0, 0]] * 2)


def test_env_and_features_of_different_state_dimension():
    from envs import GridWorldEnv
    from envs.cart_pole_plugins import cart_pole_tiling

    agent = SarsaAgent(4, cart_pole_tiling(), runs=1)
    with pytest.raises(ValueError, match="state dimension: env GridWorld.* 2 variables.* read 4"):
        agent.run(GridWorldEnv(size=4), 1)


@pytest.mark.parametrize("actions, match", [
    (np.array([1.7, 0.0]), r"integers in 0\.\.3 of shape \(num_envs,\) = \(2,\)"),
    (np.array([4, 0]), r"integers in 0\.\.3"),
    (np.array([0, 1, 2]), r"\(num_envs,\) = \(2,\); got"),
])
def test_vector_env_refuses_bad_action_batches(actions, match):
    """Floats are refused, not truncated; out-of-range and wrong-length batches too."""
    from envs import GridWorldVectorEnv

    venv = GridWorldVectorEnv(num_envs=2, size=4)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        venv.step(actions)


# -- bounds at every entry of the compiled path ---------------------------------------------------
def _grid_agent(runs=2, size=4):
    return SarsaAgent(4, one_hot((size, size)),
                      [Advisor("dynamic-pb-vf", signal="grid/right-down-v0")], runs=runs,
                      seed=0, threads=1)


def _weights(agent):
    return agent.q.copy(), agent.phi.copy()


def test_features_that_do_not_cover_the_environment_are_refused_not_a_crash():
    from envs import GridWorldEnv

    agent = SarsaAgent(4, one_hot((5, 5)), runs=3, seed=0, epsilon=1.0, threads=1)
    with pytest.raises(ValueError, match=r"run \d: a state of the environment is outside what "
                                         r"the features one_hot\(5, 5\) cover"):
        agent.run(GridWorldEnv(size=20), 2, progress=False)


@pytest.mark.parametrize("field, value, match", [
    ("next_states", [[1e12, 1e12], [0, 0]],
     r"run 0: state \[1000000000000.0, 1000000000000.0\] is outside"),
    ("next_states", [[0, 0], [4, 0]], r"run 1: state \[4.0, 0.0\] is outside"),
    ("next_states", [[0, 0], [1.5, 0]], r"run 1: state \[1.5, 0.0\] is outside"),
    ("states", [[-1, 2], [0, 0]], r"run 0: state \[-1.0, 2.0\] is outside"),
    ("states", [[np.nan, 0], [0, 0]], r"states: run 0's state \[nan, 0.0\] is not finite"),
    ("actions", [4, 0], r"actions: run 0's action 4 is not in 0\.\.3"),
    ("actions", [0, -1], r"actions: run 1's action -1 is not in 0\.\.3"),
    ("actions", [10**6, 0], r"run 0's action 1000000 is not in 0\.\.3"),
    ("actions", [1.7, 0], r"run 0's action 1.7 is not a whole number in 0\.\.3"),
    ("actions", [0.0, np.nan], r"run 1's action nan is not a whole number"),
    ("rewards", [0.0, np.inf], r"rewards: run 1's reward inf is not finite"),
    ("terminated", ["no", "no"], r"terminated must be numbers, one per run"),
    ("terminated", [2, 0], r"terminated: run 0's value 2 is not True/False"),
])
def test_learn_refuses_bad_batches_and_touches_no_run(field, value, match):
    agent = _grid_agent()
    before = _weights(agent)
    batch = {"states": [[0, 0], [1, 1]], "actions": [1, 2], "rewards": [0.0, 0.0],
             "next_states": [[1, 0], [1, 2]], "terminated": [False, False]}
    batch[field] = value
    with pytest.raises(ValueError, match=match):
        agent.learn(**batch)
    for was, now in zip(before, _weights(agent), strict=True):
        np.testing.assert_array_equal(was, now)


def test_act_and_values_refuse_uncovered_states():
    agent = _grid_agent()
    with pytest.raises(ValueError, match=r"run 1: state \[0.0, 7.0\] is outside"):
        agent.act([[0, 0], [0, 7]])
    with pytest.raises(ValueError, match=r"run 0: state \[9.0, 0.0\] is outside"):
        agent.q_values([[9, 0], [0, 0]])


_JUNK = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
    st.sampled_from([0, 1, 2, 3, 0.5, -0.0, 3.0, 4.0]),
)


@settings(max_examples=60, deadline=None)
@given(
    run=st.integers(0, 2),
    state=st.lists(_JUNK, min_size=2, max_size=2),
    next_state=st.lists(_JUNK, min_size=2, max_size=2),
    action=_JUNK,
    reward=_JUNK,
    terminated=st.sampled_from([True, False, 0, 1, 2, -1, 0.5]),
)
def test_garbage_in_one_run_never_reaches_another(run, state, next_state, action, reward,
                                                  terminated):
    """Arbitrary values in run ``run``'s slot: learn raises a clear ValueError and nothing
    changed, or it learns and every other run's weights equal a twin's that skipped ``run``."""
    junk, twin = _grid_agent(runs=3), _grid_agent(runs=3)
    states = np.array([[0, 0], [1, 1], [2, 2]], dtype=object)
    next_states = np.array([[1, 0], [1, 2], [3, 2]], dtype=object)
    actions = np.array([1, 2, 2], dtype=object)
    rewards = np.zeros(3, dtype=object)
    term = np.array([False, False, True], dtype=object)
    states[run], next_states[run] = state, next_state
    actions[run], rewards[run], term[run] = action, reward, terminated
    before = _weights(junk)
    args = [np.array(a.tolist()) for a in (states, actions, rewards, next_states, term)]
    try:
        junk.learn(*args)
    except ValueError as err:
        assert str(err)  # a message, never a crash
        for was, now in zip(before, _weights(junk), strict=True):
            np.testing.assert_array_equal(was, now)
        return
    others = np.arange(3) != run
    valid = [np.array(a.tolist()) for a in (states, actions, rewards, next_states, term)]
    for k in (0, 1, 3):  # the twin gets valid values in the skipped slot
        valid[k][run] = [[0, 0], 0, 0.0, [0, 0]][[0, 1, 2, 3].index(k)]
    twin.learn(*valid[:4], valid[4].astype(bool), active=others)
    np.testing.assert_array_equal(junk.q[others], twin.q[others])
    np.testing.assert_array_equal(junk.phi[others], twin.phi[others])


@pytest.mark.parametrize("value", ["abc", "0", "-2", "1.5"])
def test_a_bad_advice_threads_is_named_by_the_agent_too(monkeypatch, value):
    monkeypatch.setenv("ADVICE_THREADS", value)
    with pytest.raises(ValueError, match=f"ADVICE_THREADS .* positive integer; got '{value}'"):
        SarsaAgent(4, FEATURES)


@pytest.mark.parametrize("seed", [[1, -2], ["a", "b"]])
def test_per_run_seeds_that_are_not_seed_sequences_are_named(seed):
    with pytest.raises(ValueError, match=r"seed: give a root seed .* item 0 is"):
        SarsaAgent(n_actions=4, features=one_hot((4, 4)), runs=2, seed=seed)


@pytest.mark.parametrize("seed", [1.5, -3, True, "7", None])
def test_a_scalar_seed_that_is_not_a_non_negative_int_is_named(seed):
    with pytest.raises(ValueError, match=r"seed must be an int ≥ 0 or one SeedSequence per run"):
        SarsaAgent(n_actions=4, features=one_hot((4, 4)), runs=2, seed=seed)
