"""Compiling for next time (advice.compile_later): a process that ran a set of plugins on the
generic step leaves its specialised step compiled for the next process."""

import json
import os
import pickle
import shutil
import subprocess
import sys

import numpy as np
from numba import njit, typeof

from advice import Advisor, SarsaAgent, compile_later, one_hot
from advice.compile_later import kernel_ref, resolve
from envs import GridWorldEnv
from envs.grid_world_plugins import right_down_kernel

SCRIPT = '''
import json, sys
from advice import Advisor, SarsaAgent, compile_later, one_hot
from envs import GridWorldEnv
compile_later.AFTER = 0.0  # any time on the generic step asks for the specialised one
agent = SarsaAgent(4, one_hot((4, 4)), [Advisor("dynamic-pb-vf", signal="grid/down-v0")],
                   runs=2, seed=3, threads=1, jit="auto")
log = agent.run(GridWorldEnv(size=4, max_steps=50), 6, progress=False)
print(json.dumps({"tiers": [t for _, t in agent.tier_log], "steps": log.steps.tolist(),
                  "q": agent.q.tolist(), "phi": agent.phi.tolist()}))
'''


def _agent(**kw):
    return SarsaAgent(4, one_hot((4, 4)), [Advisor("dynamic-pb-vf", signal="grid/down-v0")],
                      runs=2, seed=3, threads=1, **kw)


def _signature(agent, ek):
    outputs, status = agent._episode_outputs(1), np.zeros(agent.runs, dtype=np.int64)
    every, form = agent.step_size.codes
    args = agent._block_args(ek, every, form, 0, 1, outputs, status, 0, 1)
    return tuple(typeof(a) for a in args)


def test_a_kernel_is_named_only_when_another_process_finds_it_by_that_name():
    assert kernel_ref(right_down_kernel) == "envs.grid_world_plugins:right_down_kernel"
    assert resolve(kernel_ref(right_down_kernel)) is right_down_kernel

    @njit
    def local(state, action, next_state, params):  # defined in a function: no name to find
        return 0.0

    assert kernel_ref(local) is None


def test_a_job_names_the_same_step_in_another_process_and_pickles(monkeypatch):
    monkeypatch.setenv(compile_later.ENV, "1")
    monkeypatch.setattr(compile_later, "_JOBS", [])
    monkeypatch.setattr(compile_later, "_NAMES", set())
    monkeypatch.setattr(compile_later, "_HOOKED", [True])  # no atexit hook from the test
    agent, ek = _agent(jit="auto"), GridWorldEnv(size=4, max_steps=50).kernel()
    module = agent._specialised(ek)
    assert compile_later.request(agent, ek, module, _signature(agent, ek))
    assert not compile_later.request(agent, ek, module, _signature(agent, ek))  # once
    (job,) = pickle.loads(pickle.dumps(compile_later._JOBS))
    assert job["module"] == module.__name__ and job["signature"] == _signature(agent, ek)
    assert compile_later.build(job).__name__ == module.__name__  # generated, not compiled
    job["given"]["env_step"] = "envs.grid_world:no_such_kernel"
    assert compile_later.build(job) is None


def test_a_step_whose_kernel_has_no_importable_name_is_not_asked_for(monkeypatch):
    monkeypatch.setenv(compile_later.ENV, "1")
    monkeypatch.setattr(compile_later, "_JOBS", [])
    monkeypatch.setattr(compile_later, "_HOOKED", [True])
    from advice import AdviceSignal

    @njit
    def kernel(state, action, next_state, params):
        return 1.0

    class Local(AdviceSignal):
        """Written where no other process can import it."""

    Local.kernel = staticmethod(kernel)
    agent = SarsaAgent(4, one_hot((4, 4)), [Advisor("non-pb-advice", signal=Local())], runs=2)
    ek = GridWorldEnv(size=4).kernel()
    assert not compile_later.request(agent, ek, agent._specialised(ek), _signature(agent, ek))
    assert compile_later._JOBS == []


def _with_the_generic_loop(cache):
    """A new step cache ``cache`` holding only the generic loop, copied (with its times, which
    numba's index checks) from this process's cache once it is compiled there: the test needs
    the specialised step uncompiled, not the loop every set of plugins shares. (Where numba's
    own cache is elsewhere, ``NUMBA_CACHE_DIR``, the copy is not found and the loop compiles.)"""
    from advice import generic_step, module_cache

    _agent(jit="generic").run(GridWorldEnv(size=4, max_steps=50), 1, progress=False)
    cache.mkdir()
    (cache / "__pycache__").mkdir()
    source = module_cache.cache_dir()
    for path in [*source.glob(generic_step.LOOP_PREFIX + "*"),
                 *source.glob(f"__pycache__/{generic_step.LOOP_PREFIX}*")]:
        shutil.copy2(path, cache / path.relative_to(source))


def test_the_next_process_starts_on_the_step_the_first_left_compiled(tmp_path):
    _with_the_generic_loop(tmp_path / "cache")
    env = {**os.environ, "ADVICE_CACHE_DIR": str(tmp_path / "cache"),
           compile_later.ENV: "1", "ADVICE_JIT": "auto"}

    def run():
        done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout.strip().splitlines()[-1])

    first = run()
    assert first["tiers"] == ["generic"]
    # The detached process holds its job file's lock until its compilation is done (it may
    # be done already: then there is nothing to wait for).
    assert compile_later.wait(tmp_path / "cache") <= 1
    assert compile_later.pending(tmp_path / "cache") == []
    second = run()
    assert second["tiers"] == ["specialised"]
    assert {k: second[k] for k in ("steps", "q", "phi")} == {
        k: first[k] for k in ("steps", "q", "phi")}


def test_cache_info_counts_the_jobs_still_compiling(tmp_path, monkeypatch, capsys):
    import fcntl

    from experiments.cli import main

    monkeypatch.setenv("ADVICE_CACHE_DIR", str(tmp_path / "c"))
    later = tmp_path / "c" / compile_later.FOLDER
    later.mkdir(parents=True)
    live, stale = later / "123-abc.jobs", later / "456-def.jobs"
    for path in (live, stale):
        path.write_bytes(pickle.dumps([]))
    assert compile_later.run_jobs(live) == 0
    fd = os.open(live, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as the compiling process holds it
    try:
        assert main(["cache", "info"]) == 0
        out = capsys.readouterr().out
        assert "1 job file of specialised steps compiling for next time" in out
        assert compile_later.pending() == [live]
        assert not stale.exists()  # left by a killed process (not locked): removed
    finally:
        os.close(fd)
    assert compile_later.pending() == [] and not live.exists()
    monkeypatch.setattr(compile_later, "_JOBS", [])
    assert compile_later.flush() is None  # nothing asked for: no file, no process
