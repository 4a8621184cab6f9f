"""Compiling for next time: the specialised steps a process ran on the generic tier, compiled
after it ends, by a detached low-priority process, so that the next process with those
plugins starts on them.

``jit="auto"`` starts a set of plugins it has not met on the generic step (:mod:`advice.tiers`)
and compiles the specialised step in the background only when the run ahead is long
(:data:`advice.tiers.PROMOTE_AFTER`). A short run (each variant of Figure 1a takes about two
seconds on the generic step) never reaches that, so without this module every later process
ran it on the generic step again, about twice as slow as the specialised one. Here the agent
asks for the specialised step *for next time* after every run on the generic step
(:data:`AFTER`): at the process's end one detached process (``nice``, its own
session, so that neither the user's process nor its terminal waits for it) compiles every
step asked for into the caches, and the next process finds them there (``auto`` takes a
cached specialised step at once).

What goes to that process is a *job*: every kernel of the step named by its module and
qualified name (so only kernels importable by name qualify: a kernel written in a notebook or
in ``__main__`` does not, and its step is not asked for), the step's options, the expected
module name (a changed source gives another name, and the job is dropped), and the entry
point's numba signature. A job file is locked (``flock``) from the moment it is named until
its compilations are done, which is what :func:`wait` waits on; one found unlocked was left by
a killed process, and :func:`pending` removes it.

``ADVICE_COMPILE_LATER=0`` turns this off (the test suite does: a test that wants it says so).
"""

from __future__ import annotations

import atexit
import importlib
import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from advice import module_cache

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no detached compilation
    fcntl = None

__all__ = ["ENV", "AFTER", "enabled", "kernel_ref", "resolve", "request", "flush", "build",
           "run_jobs", "pending", "wait"]

ENV = "ADVICE_COMPILE_LATER"
#: Seconds a run must have spent on the generic step (its first chunk too, which loads or
#: compiles the generic loop) for its specialised step to be asked for: 0, every run. A
#: threshold (0.25 s, 1 s) was tried: in one process only the first run pays for the generic
#: loop, so Figure 1a's two short variants stayed under it and stayed on the generic step in
#: every later process too, about 0.85 s more each than on the specialised step, which also
#: spares such a process loading the generic loop at all.
AFTER = 0.0
FOLDER = "later"  #: The job files' folder, in the step cache (:func:`module_cache.cache_dir`).

_JOBS: list[dict] = []
_NAMES: set[str] = set()
_LOCK = threading.Lock()
_HOOKED: list[bool] = []


def enabled() -> bool:
    """Whether steps are compiled for next time (``ADVICE_COMPILE_LATER`` is not ``0``)."""
    return fcntl is not None and os.environ.get(ENV, "1").strip() != "0"


def kernel_ref(kernel: Any) -> str | None:
    """``"module:qualname"`` of a kernel that this name finds again in another process, else
    None (a kernel defined in ``__main__``, in a function, or not under its own name)."""
    func = getattr(kernel, "py_func", kernel)
    module, name = getattr(func, "__module__", None), getattr(func, "__qualname__", "")
    if not module or module == "__main__" or "<" in name:
        return None
    try:
        found = resolve(f"{module}:{name}")
    except Exception:  # noqa: BLE001 - not importable by name: not for another process
        return None
    return f"{module}:{name}" if found is kernel else None


def resolve(ref: str) -> Any:
    """The object ``"module:qualname"`` names."""
    module, name = ref.split(":")
    obj: Any = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _refs(values: dict[str, Any]) -> dict[str, str] | None:
    refs = {k: kernel_ref(v) for k, v in values.items()}
    return None if None in refs.values() else refs


def _job(agent: Any, ek: Any, module: Any, signature: tuple) -> dict | None:
    """The job of ``agent``'s specialised step for the environment ``ek`` (None: a kernel is
    not importable by name)."""
    from advice.step_cache import SLOT_KERNELS

    slots = []
    for slot in agent._slots:
        refs = _refs({n: getattr(slot, n) for n in SLOT_KERNELS})
        if refs is None:
            return None
        slots.append({**refs, "label": slot.label})
    learners = [_refs({"target": lr.target, "update": lr.update}) for lr in agent._learner_slots]
    given = _refs({"feat_index": agent.features.index, "feat_covers": agent.features.covers,
                   "env_step": ek.step, "env_reset": ek.reset, "rule_shaping": agent._rule[0],
                   "rule_bias": agent._rule[1], "select": agent._select})
    if given is None or None in learners:
        return None
    return {"module": module.__name__, "slots": slots, "learners": learners, "given": given,
            "diagnostics": bool(agent.diagnostics), "unit_weights": bool(agent._unit_weights),
            "signature": signature}


def request(agent: Any, ek: Any, module: Any, signature: tuple) -> bool:
    """Ask for ``module``'s ``run_episodes`` (``agent``'s specialised step for ``ek``) to be
    compiled for ``signature`` once this process ends. Returns whether it was queued."""
    if not enabled() or module.__name__ in _NAMES:
        return False
    job = _job(agent, ek, module, signature)
    if job is None:
        return False
    with _LOCK:
        _NAMES.add(module.__name__)
        _JOBS.append(job)
        if not _HOOKED:
            atexit.register(flush)
            _HOOKED.append(True)
    return True


def flush() -> Path | None:
    """Write the queued jobs to a locked job file and start the detached process that
    compiles them (called at the process's end). Returns the job file (None: nothing queued,
    or the cache folder cannot be written)."""
    with _LOCK:
        jobs = list(_JOBS)
        _JOBS.clear()
    if not jobs or fcntl is None:
        return None
    folder = module_cache.cache_dir() / FOLDER
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{os.getpid()}-{id(jobs):x}.jobs"
        fresh = path.with_suffix(".new")
        fd = os.open(fresh, os.O_CREAT | os.O_RDWR | os.O_TRUNC, 0o600)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # held by the child (it inherits fd) until it is done
        os.write(fd, pickle.dumps(jobs))
        os.replace(fresh, path)  # named a job only once locked (pending removes unlocked ones)
        env = dict(os.environ, ADVICE_CACHE_DIR=str(module_cache.cache_dir()),
                   PYTHONWARNINGS="ignore")
        with open(folder / "compile.log", "ab") as log:  # what went wrong, if anything
            subprocess.Popen(
                [sys.executable, "-m", "advice.compile_later", str(path), str(fd)],
                pass_fds=(fd,), env=env, start_new_session=True, stdin=subprocess.DEVNULL,
                stdout=log, stderr=log, close_fds=True,
            )
    except OSError:
        fresh.unlink(missing_ok=True)
        path.unlink(missing_ok=True)
        return None
    finally:
        os.close(fd)  # the child's copy keeps the lock
    return path


def build(job: dict) -> Any:
    """The specialised step's module a job describes (generated, nothing compiled), or None
    when one of its kernels cannot be found any more."""
    from advice.step_cache import LearnerSlot, Slot, specialised_step

    try:
        given = {k: resolve(v) for k, v in job["given"].items()}
        slots = [Slot(**{k: (v if k == "label" else resolve(v)) for k, v in s.items()})
                 for s in job["slots"]]
        learners = [LearnerSlot(resolve(lr["target"]), resolve(lr["update"]))
                    for lr in job["learners"]]
    except Exception:  # noqa: BLE001 - a plugin gone or renamed since: nothing to do
        return None
    return specialised_step(
        slots, given["feat_index"], given["feat_covers"], given["env_step"], given["env_reset"],
        (given["rule_shaping"], given["rule_bias"]), job["diagnostics"], job["unit_weights"],
        learners, given["select"],
    )


def run_jobs(path: Path) -> int:
    """Compile the jobs of the job file ``path`` (the detached process's work; the caller
    holds its lock). Returns how many steps were compiled (those already cached are loaded,
    and a job whose plugins' source has changed since is dropped)."""
    from advice import tiers

    done = 0
    for job in pickle.loads(Path(path).read_bytes()):
        module = build(job)
        if module is None or module.__name__ != job["module"]:
            continue  # a plugin, or its source, changed since the job was written
        dispatcher = module.run_episodes
        with module_cache.compiling(dispatcher):
            if not tiers.compiled(module, "run_episodes"):
                dispatcher.compile(job["signature"])
                done += 1
    return done


def pending(folder: Path | None = None) -> list[Path]:
    """The job files of the step cache (or ``folder``) still compiling. A job file is locked
    from the moment it is written until its process is done, so one that is not locked was
    left by a process that was killed: it is removed (its steps are asked for again by the
    next run that needs them)."""
    folder = (folder or module_cache.cache_dir()) / FOLDER
    if fcntl is None or not folder.is_dir():  # no flock: nothing is ever compiled detached
        return []
    return [path for path in sorted(folder.glob("*.jobs")) if not _stale(path)]


def _stale(path: Path) -> bool:
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return True  # done meanwhile
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # locked: its process is compiling it
    else:
        path.unlink(missing_ok=True)
        return True
    finally:
        os.close(fd)


def wait(folder: Path | None = None) -> int:
    """Block until every detached compilation of the step cache (or ``folder``) has ended.
    Returns how many job files were waited for."""
    waited = 0
    for path in pending(folder):
        try:
            fd = os.open(path, os.O_RDONLY)
        except FileNotFoundError:
            continue  # done meanwhile
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)  # granted when the compiling process lets go
            waited += 1
        finally:
            os.close(fd)
    return waited


def _main(argv: list[str]) -> int:
    path, fd = Path(argv[0]), int(argv[1])
    try:
        os.nice(10)
    except OSError:
        pass
    try:
        run_jobs(path)
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)  # the lock goes with it
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
