"""Shaping methods as plugins: from another package's entry points, in the compiled loop and
through act/learn, on transitions computed by hand; and the errors for broken methods."""

import numpy as np
import pytest
from conftest import DIST, assert_python_api_is_the_loop
from numba import njit

from advice import AdviceSignal, Advisor, PluginError, SarsaAgent, ShapingMethod, methods, one_hot
from advice.shaping.dynamic import learn_phi
from advice.values import add
from envs import GridWorldEnv
from envs.grid_world import DOWN, LEFT, RIGHT

DECAYING = "example/decaying-dpba-v0"
MEAN = "example/mean-potential-v0"


def _cell(x, y, size=3):
    return x * size + y  # one_hot's row-major index of (x, y)


def _agent(method, runs=1, size=3, method_params=None, **kw):
    advisor = Advisor(method, signal="grid/right-down-v0", beta=0.5,
                      method_params=method_params or {})
    options = dict(gamma=0.9, epsilon=0.0, alpha=0.1, seed=0)
    options.update(kw)
    return SarsaAgent(4, one_hot((size, size)), [advisor], runs=runs, **options)


def test_methods_come_from_the_entry_point_group(plugin_site):
    assert methods.spec(DECAYING).source == DIST
    assert methods.spec(MEAN).source == DIST
    made = methods.make(DECAYING, episodes=7)
    assert isinstance(made, ShapingMethod) and made.label == "Decaying DPBA"
    assert made.parameters(None).tolist() == [7.0]
    with pytest.raises(ValueError, match="episodes must be an integer >= 1; got 0"):
        methods.make(DECAYING, episodes=0)


def test_decaying_dpba_by_hand(plugin_site):
    """Eq. 13 times 1 − e/E: Φ learns as dynamic-pb-vf's, F fades with the episode count."""
    agent = _agent(DECAYING, method_params={"episodes": 4})
    agent.q[0, :, RIGHT] = 1.0  # greedy a' = right everywhere (ε = 0, Φ_0 = 0)
    agent.end_episode([True])
    agent.end_episode([True])  # e = 2: factor 1 − 2/4 = 0.5
    # (1, 0) -right-> (2, 0): R† = 1, δ^Φ = −1 + 0.9·0 − 0, Φ((1, 0), right) = −0.5, F = 0.
    # Q: δ = 0 + 0 + 0.9·1 − 1 = −0.1, Q((1, 0), right) = 1 − 0.01 = 0.99.
    a2, f = agent.learn([[1, 0]], [RIGHT], [0.0], [[2, 0]], [False])
    assert a2[0] == RIGHT and f[0, 0] == 0.0
    assert agent.phi[0, 0, _cell(1, 0), RIGHT] == -0.5
    assert agent.q[0, _cell(1, 0), RIGHT] == pytest.approx(0.99, abs=1e-15)
    # (0, 0) -right-> (1, 0): δ^Φ = −1 + 0.9·(−0.5) − 0 = −1.45, Φ((0, 0), right) = −0.725;
    # F = 0.5·(0.9·Φ_{t+1}((1, 0), right) − Φ_t((0, 0), right)) = 0.5·(−0.45 − 0) = −0.225.
    a2, f = agent.learn([[0, 0]], [RIGHT], [0.0], [[1, 0]], [False])
    assert a2[0] == RIGHT
    assert agent.phi[0, 0, _cell(0, 0), RIGHT] == pytest.approx(-0.725, abs=1e-15)
    assert f[0, 0] == pytest.approx(-0.225, abs=1e-15)
    # Q: δ = 0 + F + 0.9·Q((1, 0), right) − Q((0, 0), right) = −0.225 + 0.891 − 1 = −0.334.
    assert agent.q[0, _cell(0, 0), RIGHT] == pytest.approx(1 - 0.0334, abs=1e-15)
    agent.end_episode([True])
    agent.end_episode([True])  # e = 4: no shaping left, Φ still learns
    before = agent.phi[0, 0, _cell(0, 0), DOWN]
    _, f = agent.learn([[0, 0]], [DOWN], [0.0], [[0, 1]], [False])
    assert f[0, 0] == 0.0 and agent.phi[0, 0, _cell(0, 0), DOWN] == before - 0.5


def test_decaying_dpba_is_dynamic_advice_scaled(plugin_site):
    """On the same transitions F equals dynamic-pb-vf's F times the factor, exactly."""
    plain = _agent("dynamic-pb-vf", runs=3, epsilon=0.3, size=5)
    fading = _agent(DECAYING, runs=3, epsilon=0.3, size=5, method_params={"episodes": 8})
    rng = np.random.default_rng(0)
    for e in range(3):
        for _ in range(20):
            s = rng.integers(0, 4, size=(3, 2))
            a = rng.integers(0, 4, size=3)
            s2 = np.clip(s + [[1, 0]], 0, 4)
            _, f_plain = plain.learn(s, a, np.zeros(3), s2, np.zeros(3, bool))
            _, f_fade = fading.learn(s, a, np.zeros(3), s2, np.zeros(3, bool))
            np.testing.assert_array_equal(f_fade, (1 - e / 8) * f_plain)
        plain.end_episode(np.ones(3, bool))
        fading.end_episode(np.ones(3, bool))
    np.testing.assert_array_equal(fading.phi, plain.phi)


def test_mean_potential_bias_by_hand(plugin_site):
    agent = _agent(MEAN)
    cell = _cell(1, 1)
    agent.phi[0, 0, cell] = [0.2, -0.4, 0.0, 0.6]
    agent.phi0[0, 0, cell] = [1.0, 0.0, 0.0, 0.0]  # bias (Φ_0 + Φ_t)/2 = [0.6, −0.2, 0, 0.3]
    assert agent.act([[1, 1]])[0] == 0
    agent.phi0[0, 0, cell] = [0.0, 0.0, 0.0, 1.0]  # [0.1, −0.2, 0, 0.8]
    assert agent.act([[1, 1]])[0] == LEFT
    agent.phi0[0, 0, cell] = [0.0, 0.0, 0.0, -0.9]  # [0.1, −0.2, 0, −0.15]
    assert agent.act([[1, 1]])[0] == 0


@pytest.mark.parametrize("method", [DECAYING, MEAN])
def test_plugin_methods_run_alike_in_the_compiled_loop_and_through_act_learn(
    plugin_site, method
):
    params = {"episodes": 3} if method == DECAYING else {}
    runs, episodes, size, max_steps = 3, 5, 5, 150

    def make():
        return _agent(method, runs=runs, size=size, method_params=params, epsilon=0.2,
                      alpha=0.3, seed=4)

    assert_python_api_is_the_loop(make, runs, episodes, size, max_steps)


# -- broken methods ---------------------------------------------------------------------------
def _plain_bias(state, idx, ctx, adv, signal, potential, qs):
    pass


@njit
def _array_shaping(tr, phi_before, ctx, adv, signal, potential):
    return np.zeros(2)


@njit
def _nan_shaping(tr, phi_before, ctx, adv, signal, potential):
    return np.nan


@njit
def _reads_signal(tr, phi_before, ctx, adv, signal, potential):
    return signal(tr.s, tr.a, tr.s2, adv.signal_params)


@njit
def _writes_phi(tr, ctx, adv, signal, potential):
    add(adv.phi, tr.idx, tr.a, 1.0)
    return 0.0


def _run(method, **advisor):
    agent = SarsaAgent(4, one_hot((3, 3)), [Advisor(method, **advisor)], runs=1, seed=0)
    agent.run(GridWorldEnv(size=3, max_steps=20), 1, progress=False)


def test_an_uncompiled_kernel_is_refused_with_the_method_named():
    with pytest.raises(PluginError, match="'test/plain-v0': its bias kernel must be compiled"):
        ShapingMethod("test/plain-v0", bias=_plain_bias)


@pytest.mark.parametrize("method, match", [
    (ShapingMethod("test/array-v0", shaping=_array_shaping),
     "'test/array-v0': its shaping kernel must return one float; got ndarray"),
    (ShapingMethod("test/nan-v0", shaping=_nan_shaping),
     "'test/nan-v0': its shaping kernel gave a non-finite value"),
    (ShapingMethod("test/undeclared-signal-v0", shaping=_reads_signal),
     "'test/undeclared-signal-v0' reads the advisor's signal but does not declare it"),
    (ShapingMethod("test/undeclared-phi-v0", learn=_writes_phi),
     "'test/undeclared-phi-v0' changes Φ in its learn kernel but does not declare learns_phi"),
])
def test_a_broken_method_is_named_before_the_first_step(method, match):
    with pytest.raises(PluginError, match=match):
        _run(method, signal="grid/right-down-v0")


def test_a_method_declaring_what_it_uses_runs():
    honest = ShapingMethod("test/honest-v0", learn=learn_phi, shaping=_reads_signal,
                           needs_signal=True, learns_phi=True)
    _run(honest, signal="grid/right-down-v0")


def test_a_plain_python_signal_kernel_is_a_plugin_error_not_a_typing_error():
    class Plain(AdviceSignal):
        @staticmethod
        def kernel(state, action, next_state, params):
            return 1.0

    with pytest.raises(PluginError, match="signal Plain's kernel must be compiled with numba"):
        SarsaAgent(4, one_hot((3, 3)), [Advisor("non-pb-advice", signal=Plain())])


@njit
def _nan_bias_away_from_start(state, idx, ctx, adv, signal, potential, qs):
    if state[0] >= 1.0:  # the probe (the start state, x = 0) sees a finite bias
        qs[0] = np.nan


@pytest.mark.parametrize("where", ["loop", "api"])
def test_a_bias_that_turns_nan_away_from_the_probe_stops_the_run_naming_it(where):
    method = ShapingMethod("test/nan-away-v0", bias=_nan_bias_away_from_start)
    agent = SarsaAgent(4, one_hot((3, 3)), [Advisor(method, name="late-nan")], runs=1,
                       epsilon=0.0, seed=0)
    with pytest.raises(PluginError, match="advisor 'late-nan': method test/nan-away-v0 "
                                          "returned a non-finite value"):
        if where == "loop":
            agent.run(GridWorldEnv(size=3, max_steps=50), 3, progress=False)
        else:
            agent.act([[0, 0]])
            agent.learn([[0, 0]], [DOWN], [0.0], [[1, 0]], [False])
    assert np.all(np.isfinite(agent.q))  # nothing learnt from the NaN
