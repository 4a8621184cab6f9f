"""Shared fixtures: the example plugin package, installed offline as a user would install it.

The suite runs the generic step (``ADVICE_JIT=generic``, inherited by the processes the tests
start): it is compiled once and serves every set of plugins, so the suite does not compile a
specialised step per set. The specialised step keeps its own tests (``test_tiers``,
``test_step_cache``), which ask for it by name.
"""

import importlib
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import envs  # noqa: F401 - registers the environments
from advice import learners, methods, potentials, signals
from advice.registry import PluginWarning
from envs import GridWorldEnv

os.environ.setdefault("ADVICE_JIT", "generic")
os.environ.setdefault("ADVICE_COMPILE_LATER", "0")  # none detached (advice.compile_later)

PLUGIN_SRC = Path(__file__).parent / "example_plugin"
DIST = "example-advice-plugin"
MODULE = "example_advice_plugin"
MISSING = "example/missing-attr-v0 = example_advice_plugin:NoSuchSignal"
RAISES = "example/raises-on-import-v0 = example_advice_plugin.broken:Signal"


def forget_plugin():
    for name in [m for m in sys.modules if m == MODULE or m.startswith(MODULE + ".")]:
        del sys.modules[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        signals.refresh()
        potentials.refresh()
        methods.refresh()
        learners.refresh()


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory):
    """Install the example package offline into a temp dir and put that dir on ``sys.path``.

    Module-scoped, so the plugins are gone again (``refresh``) for the other test files. The
    source is copied first: building writes ``build/`` and ``*.egg-info`` beside it.
    """
    root = tmp_path_factory.mktemp("example-plugin")
    src, site = root / "src", root / "site"
    shutil.copytree(PLUGIN_SRC, src)
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--no-index", "--target", str(site), str(src)],
        capture_output=True, text=True,
    )
    if done.returncode != 0:
        pytest.fail(
            "could not install tests/example_plugin offline (building it without isolation "
            "needs setuptools >= 70.1, or setuptools with the 'wheel' package, in this "
            f"environment):\n{done.stderr[-2000:]}"
        )
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    yield site
    sys.path.remove(str(site))
    importlib.invalidate_caches()
    forget_plugin()


def assert_python_api_is_the_loop(make, runs, episodes, size, max_steps,
                                  arrays=("q", "phi")):
    """Run one agent of ``make()`` in the compiled loop and another through act/learn on the
    Gymnasium grid vector env; assert the same episode lengths and the same ``arrays``
    (attribute names). Returns ``(fast, slow)``, the loop's agent and the Python API's."""
    fast = make()
    log = fast.run(GridWorldEnv(size=size, max_steps=max_steps), episodes, progress=False)
    slow = make()
    steps = drive_gymnasium_grid(slow, runs, episodes, size, max_steps)
    np.testing.assert_array_equal(steps, log.steps)
    for name in arrays:
        np.testing.assert_array_equal(getattr(slow, name), getattr(fast, name), err_msg=name)
    return fast, slow


def drive_gymnasium_grid(slow, runs, episodes, size, max_steps):
    """Drive ``slow`` through act/learn on the Gymnasium grid vector env; return its steps.

    The Python API's path, to compare with the compiled loop's ``agent.run``.
    """
    venv = gymnasium.make_vec(
        "advice/GridWorld-v0", num_envs=runs, vectorization_mode="vector_entry_point",
        size=size, max_steps=max_steps,
    )
    obs, _ = venv.reset(seed=0)
    actions = slow.act(obs)
    steps = np.zeros((runs, episodes), dtype=int)
    episode = np.zeros(runs, dtype=int)
    resetting = np.zeros(runs, dtype=bool)  # NEXT_STEP autoreset: this step only resets
    while np.any(episode < episodes):
        next_obs, rewards, terminated, truncated, _ = venv.step(actions)
        learning = (episode < episodes) & ~resetting
        next_actions, _ = slow.learn(obs, actions, rewards, next_obs, terminated, active=learning)
        steps[learning, episode[learning]] += 1
        done = learning & (terminated | truncated)
        slow.end_episode(done)
        episode += done
        fresh = resetting & (episode < episodes)
        actions = np.where(fresh, slow.act(next_obs, active=fresh), next_actions)
        resetting = done
        obs = next_obs
    return steps


def assert_same_joint_runs(python, ref, compiled, log):
    """The compiled joint loop's ``log`` and agents equal the Python runner's (``ref``,
    ``python``): every log field, Q, Φ, α and every random stream, bit for bit."""
    for field in ("steps", "returns", "shaping", "truncated", "team_steps"):
        np.testing.assert_array_equal(getattr(log, field), getattr(ref, field), err_msg=field)
    for a, b in zip(python, compiled, strict=True):
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.phi, b.phi)
        np.testing.assert_array_equal(a.alpha, b.alpha)
        np.testing.assert_array_equal(a.rng, b.rng)  # the same draws, to the last one
