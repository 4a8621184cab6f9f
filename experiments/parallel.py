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
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from itertools import islice

from advice.progress import progress_bar
from advice.validation import check_int

__all__ = ["BACKENDS", "run_tasks", "default_workers"]  # default_workers: all cores, for sweeps

#: Backend name -> the optional extra it needs (None: installed with the library).
BACKENDS = {"local": None, "dask": "dask", "ray": "ray"}


def default_workers() -> int:
    """All cores of this machine."""
    return max(1, os.cpu_count() or 1)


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
        workers: ``"local"``: processes (default 1: in this process). ``"dask"``/``"ray"``:
            at most this many tasks submitted at a time (default: all; the cluster's
            workers decide how many run at once).
        progress: Progress bar over tasks (default: only on a terminal).
        backend: One of :data:`BACKENDS`.
        address: The scheduler of a ``"dask"`` cluster (required, like
            ``"tcp://HOST:8786"``) or the head of a ``"ray"`` cluster (optional, like
            ``"HOST:6379"``, ``"auto"`` or ``"ray://HOST:10001"``). A Ray already initialised
            in this process is used as it is and left running.

    Raises:
        ValueError: Unknown backend, workers < 1, or a missing or unneeded address.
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
        workers = check_int("workers", workers, low=1)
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
            _run_local(fn, config, keys, deliver, 1 if workers is None else workers)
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
    for key, frame in parallel(delayed(_keyed)(fn, config, key) for key in keys):
        deliver(key, frame)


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
    try:
        client = Client(address, set_as_default=False)
    except OSError as err:
        raise OSError(
            f"could not reach the Dask scheduler at address={address!r} ({err}); start one "
            "with `dask scheduler` and its workers with `dask worker ADDRESS`"
        ) from err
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
