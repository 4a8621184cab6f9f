"""Independent tasks of an experiment, run in turn, in local processes, or on a cluster.

Each task is a call ``fn(config, *key)`` returning a DataFrame; results are handed to
``on_result(key, frame)`` as they arrive (so a finished task is saved even if a later one
fails or the run is interrupted). Backends (``backend``):

- ``"local"``: this machine; in turn in this process (one worker) or in joblib's loky
  processes (more workers).
- ``"dask"``: an existing Dask cluster by its scheduler's ``address``
  (``pip install "potential-advice[dask]"``).
- ``"ray"``: a Ray cluster by its ``address`` (default: ``RAY_ADDRESS``, else a Ray running
  on this machine, else one started for the run; ``pip install "potential-advice[ray]"``).

Every task draws its seeds from the config alone, and every worker runs one thread per agent
(``ADVICE_THREADS=1``), so the records are bit-identical whatever the backend and workers.

Local worker processes end when their driver dies: each watches its parent process and exits
within about a second of it going (a SIGKILL of the driver included), so no worker keeps
computing, and holding memory, for a run nobody waits for. A Dask address is given
:data:`DASK_CONNECT_TIMEOUT` seconds to answer as a scheduler, so an address that is not one
fails fast with a clear error.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from itertools import islice

from advice.progress import progress_bar
from advice.validation import check_int

__all__ = ["BACKENDS", "MAX_WORKERS", "default_workers", "run_tasks", "usable_cores"]

#: Backend name -> the optional extra it needs (None: installed with the library).
BACKENDS = {"local": None, "dask": "dask", "ray": "ray"}
#: Seconds a Dask scheduler has to answer (Dask's own ``distributed.comm.timeouts.connect``
#: where it is shorter).
DASK_CONNECT_TIMEOUT = 10.0
#: Seconds between a local worker's looks at its parent process.
_WATCH_INTERVAL = 0.5


#: Most workers (processes, or tasks at a time on a cluster) a run may ask for.
MAX_WORKERS = 1024


def default_workers() -> int:
    """All cores of this machine."""
    return max(1, os.cpu_count() or 1)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else all of the machine's)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return default_workers()


def run_tasks(
    fn: Callable, config, keys: Sequence[tuple], on_result: Callable,
    workers: int | None = None, progress=None, backend: str = "local", address=None,
) -> None:
    """Run ``fn(config, *key)`` for every key and hand each result to ``on_result(key, frame)``.

    On ``"local"`` the default, one worker, runs the tasks one after another in this process,
    where each agent already splits its runs over all cores (threads): on one machine that is
    as fast as worker processes, compiles each kernel once instead of once per worker, and
    needs a fraction of the memory. More workers pay off for many small tasks or on a cluster.

    Args:
        fn: A picklable module-level function ``fn(config, *key) -> DataFrame``.
        config: The experiment's configuration, passed to every task.
        keys: One tuple of arguments per task.
        on_result: Called in this process with ``(key, frame)`` as each task finishes.
        workers: ``"local"``: processes (default 1: in this process), at most one per
            usable core (:func:`usable_cores`). ``"dask"``/``"ray"``:
            at most this many tasks submitted at a time (default: all; the cluster's
            workers decide how many run at once).
        progress: Progress bar over tasks (default: only on a terminal).
        backend: One of :data:`BACKENDS`.
        address: The scheduler of a ``"dask"`` cluster (required, like
            ``"tcp://HOST:8786"``) or the head of a ``"ray"`` cluster (optional, like
            ``"HOST:6379"``, ``"auto"`` or ``"ray://HOST:10001"``). A Ray already initialised
            in this process is used as it is and left running.

    Raises:
        ValueError: Unknown backend, workers not in [1, :data:`MAX_WORKERS`], or a missing or
            unneeded address.
        ImportError: The backend's optional package is not installed (names the extra).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {sorted(BACKENDS)}; got {backend!r}")
    if backend == "local" and address is not None:
        raise ValueError(
            f"address is for the 'dask' and 'ray' backends; got address={address!r} with "
            "backend='local'"
        )
    if backend == "dask" and (not isinstance(address, str) or not address):
        raise ValueError(
            "backend='dask' needs address, the scheduler's address like 'tcp://HOST:8786' "
            f"(printed by `dask scheduler`); got address={address!r}"
        )
    if backend == "ray" and address is not None and (not isinstance(address, str) or not address):
        raise ValueError(
            "address for backend='ray' must be a string like 'HOST:6379', 'auto' or "
            f"'ray://HOST:10001' (or None); got address={address!r}"
        )
    if workers is not None:
        workers = check_int("workers", workers, low=1, high=MAX_WORKERS)
    if not keys:
        return
    keys = list(keys)
    bar = progress_bar(len(keys), progress, "tasks", "task")

    def deliver(key, frame):
        on_result(key, frame)
        if bar is not None:
            bar.update(1)

    try:
        if backend == "dask":
            _run_dask(fn, config, keys, deliver, workers, address)
        elif backend == "ray":
            _run_ray(fn, config, keys, deliver, workers, address)
        else:
            # No more processes than cores: each runs one task at a time (the records are
            # the same whatever the number of workers).
            _run_local(fn, config, keys, deliver, min(workers or 1, usable_cores()))
    finally:
        if bar is not None:
            bar.close()


def _run_local(fn, config, keys, deliver, workers: int) -> None:
    if workers == 1 or len(keys) == 1:
        for key in keys:
            deliver(key, fn(config, *key))
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=min(workers, len(keys)), return_as="generator_unordered")
    parent = os.getpid()
    for key, frame in parallel(delayed(_local_keyed)(fn, config, key, parent) for key in keys):
        deliver(key, frame)


_WATCHED: list[int] = []  # the driver this worker process watches (set once)


def _watch_parent(parent: int) -> None:
    """End this process (a local worker) soon after process ``parent``, its driver, is gone."""
    if _WATCHED or os.getpid() == parent:
        return
    _WATCHED.append(parent)

    def watch():
        while os.getppid() == parent:  # a dead parent's children are adopted by another
            time.sleep(_WATCH_INTERVAL)
        os._exit(1)

    threading.Thread(target=watch, name="advice-watch-driver", daemon=True).start()


def _local_keyed(fn, config, key, parent: int):
    _watch_parent(parent)
    return _keyed(fn, config, key)


def _missing_extra(backend: str, err: ImportError) -> ImportError:
    return ImportError(
        f"backend={backend!r} needs the optional package {err.name or backend!r}: "
        f'pip install "potential-advice[{BACKENDS[backend]}]"'
    )


def _run_dask(fn, config, keys, deliver, workers: int | None, address: str) -> None:
    try:
        from distributed import Client, as_completed
        from distributed.comm import get_address_host_port
    except ImportError as err:
        raise _missing_extra("dask", err) from err
    try:  # before Client: a bad address there leaves a traceback at exit
        get_address_host_port(address)
    except ValueError as err:
        raise ValueError(
            f"address={address!r} is not a Dask scheduler address ({err}); expected one like "
            "'tcp://HOST:8786', as `dask scheduler` prints it"
        ) from None
    client = _dask_client(Client, address)
    with client:
        # Results as they arrive; at most ``workers`` submitted at a time (default: all).
        todo = iter(keys)
        running = as_completed(loop=client.loop, futures=[
            client.submit(_keyed, fn, config, key, pure=False)
            for key in islice(todo, workers or len(keys))
        ])
        for future in running:
            key, frame = future.result()
            future.release()
            deliver(key, frame)
            for nxt in islice(todo, 1):
                running.add(client.submit(_keyed, fn, config, nxt, pure=False))


def _dask_client(Client, address: str):
    """A client of the scheduler at ``address``, or a clear OSError within the timeout.

    The address is asked first, in a connection of its own, who it is (Dask's ``identity``
    call), within the timeout: something that is not a Dask scheduler (a web server, say)
    answers with bytes Dask would read as a message length and then wait for or fail to
    allocate, or does not answer at all; either is one error naming the address.
    """
    import dask
    from dask.utils import parse_timedelta

    configured = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s")
    timeout = min(DASK_CONNECT_TIMEOUT, configured or DASK_CONNECT_TIMEOUT)
    started = time.monotonic()
    answer: dict = {}
    probe = threading.Thread(target=_identify, args=(address, timeout, answer), daemon=True,
                             name="advice-dask-probe")
    probe.start()
    probe.join(timeout + 1.0)
    waited = time.monotonic() - started
    identity = answer.get("identity")
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        if "error" in answer:
            err = answer["error"]
            why = f"{type(err).__name__}: {' '.join(str(err).split())[:200] or 'no answer'}"
        elif identity is not None:
            why = f"it answered as {str(identity.get('type', identity))[:100]!r}, not a Scheduler"
        else:
            why = "no answer"
        raise OSError(
            f"could not reach the Dask scheduler at address={address!r} ({why}, after "
            f"{waited:.1f} s); is it a scheduler's address, as `dask scheduler` prints it? "
            "Start one with `dask scheduler` and its workers with `dask worker ADDRESS`"
        )
    try:
        return Client(address, set_as_default=False, timeout=timeout)
    except OSError as err:
        raise OSError(
            f"could not connect to the Dask scheduler at address={address!r} ({err}); start "
            "one with `dask scheduler` and its workers with `dask worker ADDRESS`"
        ) from None


def _identify(address: str, timeout: float, answer: dict) -> None:
    """Ask ``address`` for its Dask identity within ``timeout`` s; into ``answer``."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        answer["identity"] = asyncio.run(asyncio.wait_for(ask(), timeout))
    except BaseException as err:  # anything a garbled answer raises, MemoryError included
        answer["error"] = err


def _run_ray(fn, config, keys, deliver, workers: int | None, address: str | None) -> None:
    try:
        import ray
    except ImportError as err:
        raise _missing_extra("ray", err) from err
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(_keyed)
        todo = iter(keys)
        running = [remote.remote(fn, config, key) for key in islice(todo, workers or len(keys))]
        try:
            while running:
                done, running = ray.wait(running, num_returns=1)
                key, frame = ray.get(done[0])
                deliver(key, frame)
                running += [remote.remote(fn, config, nxt) for nxt in islice(todo, 1)]
        finally:
            for ref in running:
                ray.cancel(ref)
    finally:
        if started:
            ray.shutdown()


def _keyed(fn, config, key):
    # Each worker process is one of ``workers``: one thread per agent, not one per core.
    os.environ["ADVICE_THREADS"] = "1"
    return key, fn(config, *key)
