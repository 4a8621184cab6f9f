"""Saving and loading agents: 5 + save + load (in a fresh process) + 5 episodes = 10."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit

from advice import (
    AdviceSignal,
    Advisor,
    EnsembleAgent,
    KernelChangedWarning,
    SarsaAgent,
    StepSize,
    Weight,
    one_hot,
    signals,
)
from envs import GridWorldEnv

# The plugin sets and sizes of tests/test_ensemble.py, whose steps are compiled already.
KW = dict(runs=3, gamma=0.95, epsilon=0.1, alpha=StepSize(0.3, 0.99), seed=5, lam=0.5)


def advisors():
    return [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.2, name="good")]


def sarsa(threads=1):
    return SarsaAgent(4, one_hot((6, 6)), advisors(), threads=threads, epsilon_final=0.02,
                      epsilon_episodes=8, **KW)


def env():
    return GridWorldEnv(size=6, max_steps=300)


STATE = ("q", "phi", "phi0", "alpha", "alpha_t", "rng")


def test_ten_episodes_equal_five_saved_loaded_in_a_fresh_process_and_five(tmp_path):
    whole = sarsa()
    log = whole.run(env(), 10)
    first = sarsa()
    first.run(env(), 5)
    first.save(tmp_path / "agent.npz")
    script = textwrap.dedent(f"""
        import numpy as np
        from advice import SarsaAgent
        from envs import GridWorldEnv
        agent = SarsaAgent.load({str(tmp_path / "agent.npz")!r})
        log = agent.run(GridWorldEnv(size=6, max_steps=300), 5)
        np.savez({str(tmp_path / "rest.npz")!r}, steps=log.steps, returns=log.returns,
                 shaping=log.shaping, episodes_done=agent.episodes_done,
                 **{{k: getattr(agent, k) for k in {STATE!r}}})
    """)
    subprocess.run([sys.executable, "-c", script], check=True, env=dict(os.environ))
    rest = np.load(tmp_path / "rest.npz")
    for name, full in (("steps", log.steps), ("returns", log.returns),
                       ("shaping", log.shaping)):
        assert rest[name].tobytes() == full[:, 5:].tobytes(), name
    for name in STATE:
        assert rest[name].tobytes() == getattr(whole, name).tobytes(), name
    assert int(rest["episodes_done"]) == 10


def test_the_file_is_arrays_and_json(tmp_path):
    agent = sarsa()
    agent.set_weight("good", Weight("linear", start=1.0, end=0.5, at=2, episodes=4))
    agent.save(tmp_path / "agent.npz")
    with np.load(tmp_path / "agent.npz", allow_pickle=False) as data:  # no pickle
        meta = json.loads(str(data["agent.json"]))
        assert {"q", "phi", "rng", "traces/q_trace", "traces/memory"} <= set(data.files)
    assert meta["class"] == "SarsaAgent"
    assert meta["advisors"][0]["signal"] == "grid/right-down-v0"
    assert meta["advisors"][0]["weight"] == {"kind": "linear", "start": 1.0, "end": 0.5,
                                             "at": 2, "episodes": 4}
    assert meta["init"]["epsilon_episodes"] == 8 and meta["init"]["combination"] == "sum"
    assert any(label.startswith("advisor 'good': signal") for label in meta["fingerprints"])
    loaded = SarsaAgent.load(tmp_path / "agent.npz")
    np.testing.assert_array_equal(loaded.weights(), agent.weights())


def test_an_ensemble_continues_bit_for_bit(tmp_path):
    def make():
        return EnsembleAgent(4, one_hot((6, 6)), advisors(), unshaped=True, runs=6, seed=4,
                             threads=1, lam=0.5)

    whole, first = make(), make()
    log = whole.run(GridWorldEnv(size=6), 6)
    first.run(GridWorldEnv(size=6), 3)
    first.save(tmp_path / "ensemble.npz")
    with pytest.raises(ValueError, match="holds a EnsembleAgent; load it with EnsembleAgent"):
        SarsaAgent.load(tmp_path / "ensemble.npz")
    loaded = EnsembleAgent.load(tmp_path / "ensemble.npz", threads=1)
    assert loaded.member_names == whole.member_names
    rest = loaded.run(GridWorldEnv(size=6), 3)
    np.testing.assert_array_equal(rest.steps, log.steps[:, 3:])
    np.testing.assert_array_equal(rest.votes, log.votes[:, 3:])
    np.testing.assert_array_equal(loaded.q, whole.q)
    np.testing.assert_array_equal(loaded.rng, whole.rng)


@njit(cache=True)
def _before(state, action, next_state, params):
    return 1.0 if action == 1 else 0.0


@njit(cache=True)
def _after(state, action, next_state, params):
    return 2.0 if action == 1 else 0.0


KERNEL = [_before]


def _switch():
    class Switch(AdviceSignal):
        """A signal whose kernel the test replaces."""

        kernel = staticmethod(KERNEL[0])

    return Switch()


signals.register("test-save/switch-v0", _switch)


def test_a_changed_kernel_warns_and_names_the_plugin(tmp_path):
    agent = SarsaAgent(4, one_hot((3, 3)), [Advisor("look-back", signal="test-save/switch-v0")])
    agent.save(tmp_path / "agent.npz")
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        SarsaAgent.load(tmp_path / "agent.npz")  # the same kernel: no warning
    KERNEL[0] = _after
    try:
        with pytest.warns(KernelChangedWarning,
                          match=r"advisor 'look-back\(test-save/switch-v0\)': signal Switch"):
            SarsaAgent.load(tmp_path / "agent.npz")
    finally:
        KERNEL[0] = _before


def test_what_cannot_be_saved_or_loaded_is_named(tmp_path):
    agent = SarsaAgent(4, one_hot((3, 3)), [Advisor("look-back", signal=_switch())])
    with pytest.raises(ValueError, match="given as an object, not a registry id"):
        agent.save(tmp_path / "agent.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match="not a saved agent"):
        SarsaAgent.load(tmp_path / "other.npz")
