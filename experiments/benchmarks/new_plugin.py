"""What a plugin author waits for: a never-seen signal's first ``agent.run``, and after an edit.

Run as ``python -m experiments.benchmarks.new_plugin`` (``advice benchmark --task startup``
runs it in a fresh process whose library is already compiled). It writes the README's
``my/up-v0`` signal with a body no process has compiled before (a random constant), runs
``dynamic-pb-vf`` advice from it for 20 runs x 50 episodes on the 20 x 20 grid, then edits the
kernel's body (another constant) in the same session and runs a new agent again. It prints one
JSON line: ``new_signal`` and ``edited_signal``, the wall seconds of each first run (the agent
built and run, as a notebook cell would).
"""

from __future__ import annotations

import json
import secrets
import time

__all__ = ["measure"]

_KERNEL = """
from numba import njit

@njit
def up_kernel(state, action, next_state, params):
    return {value!r} if action == 0 else 0.0
"""


def _signal(value: float):
    from advice import AdviceSignal

    namespace: dict = {}
    exec(_KERNEL.format(value=value), namespace)  # noqa: S102 - the benchmark's own kernel

    class Up(AdviceSignal):
        """Encourage moving up."""

        kernel = staticmethod(namespace["up_kernel"])

    return Up()


def _first_run(value: float) -> float:
    from advice import Advisor, SarsaAgent, StepSize, one_hot
    from envs import GridWorldEnv

    began = time.perf_counter()
    agent = SarsaAgent(
        n_actions=4, features=one_hot((20, 20)),
        advisors=[Advisor("dynamic-pb-vf", signal=_signal(value), c=0.5)],
        runs=20, gamma=0.99, epsilon=0.1, alpha=StepSize(0.05, 0.999), seed=0,
    )
    agent.run(GridWorldEnv(size=20), n_episodes=50, progress=False)
    return time.perf_counter() - began


def measure() -> dict:
    """Seconds of the first run of a never-seen signal and of the same signal edited."""
    import advice  # noqa: F401 - the library's import is not the plugin's wait
    import envs  # noqa: F401

    value = 1.0 + secrets.randbelow(10**9) / 10**9  # a body no process has compiled
    return {"new_signal": _first_run(value), "edited_signal": _first_run(value + 1.0)}


if __name__ == "__main__":
    print(json.dumps(measure()))
