"""What a run needs of the machine, checked before any work: memory, and the environment.

:func:`check_memory` estimates the memory an experiment's config needs (the agents' weights
and traces, the per-episode logs and the records) and refuses a config that needs more than
the machine has, with a message, instead of a ``MemoryError`` after minutes of work or an
out-of-memory kill with none. What the machine has is the smaller of its physical memory and
the memory limit of its cgroup (a container's, a batch job's), less what this process already
uses; ``ADVICE_MEMORY_LIMIT`` (bytes, or with a K, M, G or T suffix) sets it instead.

:func:`check_environment` checks the environment variables the library reads, so that a bad
one is one clear line naming it, not a traceback from where it is first used.

The estimate is for the run as a whole in one process; it does not know what other processes
will use meanwhile, so it catches the runs that cannot fit at all, not those that fit only on
an idle machine.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "Footprint",
    "InsufficientMemoryError",
    "check_environment",
    "check_memory",
    "estimate_memory",
    "format_bytes",
    "grid_learner",
    "memory_limit",
    "tiled_learner",
]

#: Bytes per weight slot (run x feature x action): Q, its trace and its trace index (8 each).
_Q_BYTES = 24
#: Bytes per advisor per weight slot: Φ, Φ_0, Φ's trace and its trace index.
_PHI_BYTES = 32
#: Bytes per record row over a run: the log, the tidy frame, its CSV, and the records read
#: back and joined at the end (generous: a row is about 60 bytes of CSV).
_ROW_BYTES = 400
#: Bytes per run for its seed sequence and random state.
_RUN_BYTES = 2048
_CGROUP_FILES = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


class InsufficientMemoryError(MemoryError):
    """A config whose run needs more memory than the machine has (refused before any work)."""


def format_bytes(n: float) -> str:
    """``n`` bytes as ``"1.5 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def _parse_bytes(text: str) -> int:
    match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)(?:i?B)?\s*", text, re.IGNORECASE)
    if not match:
        raise ValueError(
            "the environment variable ADVICE_MEMORY_LIMIT must be a number of bytes, "
            f"optionally with a K, M, G or T suffix (like 2G); got {text!r}"
        )
    return int(float(match.group(1)) * _UNITS[match.group(2).upper()])


def _cgroup_limit() -> int | None:
    for name in _CGROUP_FILES:
        try:
            text = Path(name).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 2**60:  # "max", or v1's "no limit" (about 2**63)
            return int(text)
    return None


def _physical() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def _resident() -> int:
    """This process's resident memory in bytes (0 where it cannot be read)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0


def memory_limit() -> tuple[int | None, str]:
    """The memory a run may use, and where that figure comes from (None: unknown).

    ``ADVICE_MEMORY_LIMIT`` if set; else the smaller of physical memory and the cgroup limit,
    less this process's resident memory.
    """
    text = os.environ.get("ADVICE_MEMORY_LIMIT", "").strip()
    if text:
        return _parse_bytes(text), "ADVICE_MEMORY_LIMIT"
    known = [(n, w) for n, w in ((_physical(), "this machine's memory"),
                                 (_cgroup_limit(), "this cgroup's memory limit")) if n]
    if not known:
        return None, "unknown"
    limit, where = min(known)
    return max(0, limit - _resident()), f"{where} less what this process uses"


@dataclass(frozen=True)
class Footprint:
    """What a run of a config holds, for :func:`estimate_memory`: a study's config says it
    (its ``footprint()`` method), so the estimate reads no study's fields."""

    runs: int
    """Independent runs of each learner."""
    episodes: int
    """Episodes per run (the most of any learner)."""
    learners: tuple[tuple[int, int], ...] = ()
    """``(features, actions)`` of each kind of learner it builds; the largest counts."""
    agents: int = 1
    """Agents per run (independent learners of a multi-agent environment)."""
    advisors: int = 1
    """The most advisors (each with its Φ) of any learner."""
    tasks: int = 1
    """Tasks (learners run one after the other), each writing its records."""


def grid_learner(size: int) -> tuple[int, int]:
    """``(features, actions)`` of a learner on a ``size`` × ``size`` grid (one-hot, 4 moves)."""
    return size * size, 4


def tiled_learner(n_tilings: int, tiles_per_dim: int, dims: int,
                  hash_size: int = 0) -> tuple[int, int]:
    """``(features, actions)`` of a tile-coded learner of two actions (the cart-pole's)."""
    return hash_size or n_tilings * (tiles_per_dim + 1) ** dims, 2


#: The smallest learner counted (the counterexample's 2 x 2 grid).
_SMALLEST = (4, 4)


def estimate_memory(config, tasks: int | None = None) -> tuple[int, str]:
    """The bytes a run of ``config`` needs, about, and what they are made of.

    A learner (one task: a variant, all runs) holds its weights, traces and each advisor's Φ:
    runs × agents × features × actions × (24 + 32 per advisor) bytes; every record row (one
    per run, agent and episode of every task) costs about 400 bytes over the run. A sweep
    needs its largest point's learner and all points' records (a config with ``points()``
    and ``point_config(point)``, as :class:`experiments.sweep.SweepConfig`). What a run
    holds is the config's own account, its ``footprint()`` (a :class:`Footprint`); a config
    without one needs nothing this estimate knows of (0).

    Args:
        config: An experiment's config dataclass (or a sweep's).
        tasks: The experiment's number of tasks (default: its footprint's).

    Returns:
        ``(bytes, what)``: the estimate and a short account of it for a message.
    """
    learner, records, what = _estimate(config, tasks)
    return learner + records, what


def _estimate(config, tasks: int | None) -> tuple[int, int, str]:
    """``(learner bytes, record bytes, what)`` of :func:`estimate_memory`."""
    if hasattr(config, "points") and hasattr(config, "point_config"):  # a sweep: its points
        parts = [_estimate(config.point_config(p), None) for p in config.points()]
        if not parts:
            return 0, 0, "no points"
        largest = max(parts, key=lambda p: p[0] + p[1])
        return (max(p[0] for p in parts), sum(p[1] for p in parts),
                f"{len(parts)} points; the largest: {largest[2]}")
    footprint = getattr(config, "footprint", None)
    if not callable(footprint):
        return 0, 0, "nothing known"
    fp = footprint()
    runs, agents, advisors, episodes = fp.runs, fp.agents, fp.advisors, fp.episodes
    features, actions = max([_SMALLEST, *fp.learners], key=lambda fa: fa[0] * fa[1])
    if tasks is None:
        tasks = fp.tasks
    weights = runs * agents * features * actions * (_Q_BYTES + _PHI_BYTES * advisors)
    rows = runs * agents * episodes * tasks
    what = (f"{format_bytes(weights)} for a learner's weights ({runs} runs"
            + (f" x {agents} agents" if agents != 1 else "")
            + f" x {features} features x {actions} actions), {format_bytes(rows * _ROW_BYTES)}"
            f" for {rows} record rows ({tasks} tasks x {episodes} episodes)")
    return weights + runs * agents * _RUN_BYTES, rows * _ROW_BYTES, what


def check_memory(config, tasks: int | None = None) -> int:
    """Refuse ``config`` if its run needs more memory than there is (see :func:`estimate_memory`).

    Returns:
        The estimate in bytes.

    Raises:
        InsufficientMemoryError: The estimate exceeds :func:`memory_limit`; the message names
            the estimate, what it is made of and the limit.
        ValueError: ``ADVICE_MEMORY_LIMIT`` is not a size.
    """
    need, what = estimate_memory(config, tasks)
    limit, where = memory_limit()
    if limit is not None and need > limit:
        name = type(config).__name__
        raise InsufficientMemoryError(
            f"{name}: this run needs about {format_bytes(need)} ({what}), more than the "
            f"{format_bytes(limit)} available ({where}); use fewer runs, episodes or "
            "features, or set ADVICE_MEMORY_LIMIT (bytes) if the estimate is wrong"
        )
    return need


def check_environment() -> None:
    """Check the environment variables the library reads; a bad one is a ValueError naming it.

    ``ADVICE_THREADS`` (threads per agent: a positive integer), ``ADVICE_MEMORY_LIMIT`` (a
    size) and ``ADVICE_LOCK_WAIT`` (seconds).
    """
    from advice.validation import threads_from_environment
    from experiments.lock import lock_wait

    threads_from_environment(1)
    limit = os.environ.get("ADVICE_MEMORY_LIMIT", "").strip()
    if limit:
        _parse_bytes(limit)
    lock_wait()

