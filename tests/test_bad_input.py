"""Invalid parameters raise errors that name the parameter, the value and what is allowed."""

import numpy as np
import pytest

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
    from advice.tile_coding import cart_pole_tiling
    from envs import GridWorldEnv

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
