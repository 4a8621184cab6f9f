"""The step calls advisor i's kernels for advisor i, and agents with the same plugins share one."""

import numpy as np
import pytest
from numba import njit

from advice import (
    AdviceSignal,
    Advisor,
    PluginError,
    SarsaAgent,
    StatePotential,
    one_hot,
    signals,
)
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


def _signal(kernel):
    return type(f"Signal{kernel.__name__}", (AdviceSignal,), {"kernel": staticmethod(kernel),
                                                            "params": np.array([0.5])})()


def _potential(kernel):
    return type(f"Potential{kernel.__name__}", (StatePotential,),
                {"kernel": staticmethod(kernel), "params": np.array([0.25])})()


def test_the_step_calls_advisor_i_s_kernels():
    """Three non-PB advisors and two static ones: F_i is advisor i's own kernel's value."""
    advisors = [Advisor("non-pb-advice", signal=_signal(k), c=c)
                for k, c in ((_first, 1.0), (_second, 2.0), (_third, -1.0))]
    advisors += [Advisor("static-pb", potential=_potential(k)) for k in (_pot_a, _pot_b)]
    agent = SarsaAgent(4, one_hot((5, 5)), advisors, runs=1, gamma=0.5, seed=0)
    s, s2 = np.array([[2.0, 1.0]]), np.array([[3.0, 1.0]])
    _, f = agent.learn(s, [1], [0.0], s2, [False])
    np.testing.assert_array_equal(
        f[0], [1.5, 2.0 * 13.0, 2.0, 0.5 * 3.0 * 0.25 - 2.0 * 0.25, 0.5 * 5.0 - 5.0]
    )


def test_agents_with_the_same_plugins_share_one_generated_step():
    def make(signal, runs):
        return SarsaAgent(4, one_hot((3, 3)), [Advisor("dynamic-pb-vf", signal=signal)],
                          runs=runs, seed=0, jit="specialised")

    one, two = make("grid/right-down-v0", 1), make("grid/right-down-v0", 3)
    other = make("grid/right-v0", 1)
    assert one._step() is two._step()
    assert one._step() is not other._step()


def test_every_generic_step_runs_one_compiled_loop_and_shares_kernels():
    """The generic tier: agents of any plugins share the one loop module, and a kernel in the
    same role is compiled once (one address)."""
    def make(signal):
        return SarsaAgent(4, one_hot((3, 3)), [Advisor("dynamic-pb-vf", signal=signal)],
                          seed=0, jit="generic")

    one, two, other = make("grid/right-down-v0"), make("grid/right-down-v0"), make("grid/right-v0")
    assert one._step()._module is other._step()._module
    assert np.array_equal(one._step().table.kernels, two._step().table.kernels)
    rows = one._step().table.kernels, other._step().table.kernels
    assert np.array_equal(rows[0][:3], rows[1][:3])  # the same method's kernels
    assert rows[0][3, 0] != rows[1][3, 0]  # another signal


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
