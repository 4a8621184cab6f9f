"""The advisors' kernel chains call the i-th kernel, and agents with the same plugins share one."""

import numpy as np
import pytest
from numba import njit

from advice import Advisor, PluginError, SarsaAgent, StatePotential, one_hot, signals
from advice.dispatch import kernel_chain
from envs import GridWorldEnv


@njit
def _first(s, a, s2, p):
    return 1.0 + p[0]


@njit
def _second(s, a, s2, p):
    return 10.0 * a + s2[0]


@njit
def _third(s, a, s2, p):
    return -s[0]


@njit
def _pot_a(s, p):
    return s[0] * p[0]


@njit
def _pot_b(s, p):
    return 5.0


def test_signal_chain_calls_the_ith_kernel():
    chain = kernel_chain([_first, _second, _third])
    s, s2, p = np.array([2.0]), np.array([3.0]), np.array([0.5])
    assert chain(0, s, 1, s2, p) == 1.5
    assert chain(1, s, 1, s2, p) == 13.0
    assert chain(2, s, 1, s2, p) == -2.0


def test_potential_chain_calls_the_ith_kernel():
    chain = kernel_chain([_pot_a, _pot_b])
    assert chain(0, np.array([4.0]), np.array([0.25])) == 1.0
    assert chain(1, np.array([4.0]), np.array([0.25])) == 5.0


def test_chains_are_shared_and_need_a_kernel():
    assert kernel_chain([_first, _second]) is kernel_chain((_first, _second))
    assert kernel_chain([_first, _second]) is not kernel_chain([_second, _first])
    with pytest.raises(ValueError, match="needs at least one kernel"):
        kernel_chain([])


@pytest.mark.parametrize("params, shape", [(np.zeros((2, 2)), r"\(2, 2\)"), (5.0, r"\(\)")])
def test_plugin_params_must_be_a_vector(params, shape):
    sig = signals.make("grid/right-down-v0")
    sig.params = params
    with pytest.raises(PluginError, match=f"params must be a 1-D float vector; got shape {shape}"):
        SarsaAgent(n_actions=4, features=one_hot((3, 3)),
                   advisors=[Advisor("dynamic-pb-vf", signal=sig)], runs=1, seed=0)


@njit
def _nan_off_start(s, p):
    return np.nan if s[0] > 0 else 0.0


class NaNAwayFromStart(StatePotential):
    """Φ = NaN anywhere but the first column (passes the start-state check, fails later)."""

    kernel = staticmethod(_nan_off_start)


def test_a_non_finite_potential_behind_a_signal_advisor_is_named():
    advisors = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", name="first"),
                Advisor("static-pb", potential=NaNAwayFromStart(), name="second")]
    agent = SarsaAgent(4, one_hot((4, 4)), advisors, runs=2, seed=0)
    with pytest.raises(PluginError, match="advisor 'second': potential NaNAwayFromStart"):
        agent.run(GridWorldEnv(size=4), 3, progress=False)
