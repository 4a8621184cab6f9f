"""Sweeps: a grid of values over any config fields of any result, one record per grid point.

A sweep takes a result of :data:`experiments.results.RESULTS` (its config class and runner), a
base configuration and a grid: for each swept field a list of values. Its points are the
Cartesian product of those lists (the last field varying fastest). Each point is one task,
``run_point(sweep, *point)``: it runs the result's runner on the base config with the point's
values in a scratch directory and returns all its records as one tidy frame, the point's values
as leading columns. The tasks go through :func:`experiments.parallel.run_tasks` (any backend),
and each finished point is saved as one record of a :class:`experiments.store.ResultStore`, so
an interrupted sweep resumes where it stopped. Every point draws its seeds from its config, so
the records are bit-identical whatever ``workers`` and backend.

Grid values on the command line (``--grid field=v1,v2,...``) parse by the field's type, with
the command line's one parser (:func:`experiments.config.parse_value`): numbers,
``true``/``false`` for booleans, and ``a+b+c`` for one tuple value (``variants=base+static-pb,
dynamic-pb-vf`` is two points: ``("base", "static-pb")`` and ``("dynamic-pb-vf",)``). A
point runs its result's records only (its own report is not written).
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.grids import (
    grid_points,
    make_grid,
    parse_grid,
    point_config,
    point_name,
    with_point,
)
from experiments.points import SWEEP
from experiments.results import MOVED_RUNNERS, result_spec, run_result

__all__ = ["SweepConfig", "clean_scratch", "collect_records", "run_point", "run_sweep"]


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: one result, the configuration every point starts from, and the grid."""

    result: str
    """The result swept, a name of :data:`experiments.results.RESULTS`."""
    base: Any
    """The result's configuration (its config dataclass) that each point overrides."""
    grid: tuple[tuple[str, tuple], ...]
    """(field, values) per swept field; the points are their Cartesian product."""
    runner: str = ""
    """The runner as "module:function" (default: the result's own)."""

    @property
    def seed(self):
        """The base configuration's root seed (the manifest's ``root_seed``)."""
        return getattr(self.base, "seed", None)

    def points(self) -> list[tuple[tuple[str, Any], ...]]:
        """Every grid point as ``((field, value), ...)``, in grid order."""
        return grid_points(self.grid)

    def point_config(self, point):
        """The base configuration with ``point``'s values
        (:func:`experiments.grids.point_config`)."""
        return point_config(self.base, point)


# ----------------------------------------------------------------------------- records


def _load_directory(path: Path) -> pd.DataFrame:
    """The records of one result directory, without the loader's ``record`` column and attrs."""
    from experiments.store import load_results

    frame = load_results(path)
    frame.attrs = {}
    return frame.drop(columns=["record"], errors="ignore")


def collect_records(path: str | Path) -> pd.DataFrame:
    """All records under a result directory as one frame (the runner's own columns).

    A result whose runner writes one directory per setting (``sensitivity``) gets a leading
    ``setting`` column, the subdirectory's name.
    """
    path = Path(path)
    if (path / "manifest.json").exists():
        return _load_directory(path)
    subs = sorted(p.parent for p in path.glob("*/manifest.json"))
    if not subs:
        raise ValueError(f"{path} holds no result directory (no manifest.json)")
    parts = []
    for sub in subs:
        part = _load_directory(sub)
        part.insert(0, "setting", sub.name)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


#: Scratch directories of sweep points: ``advice-sweep-<host>-<pid>-<random>`` in the temp dir.
SCRATCH_PREFIX = "advice-sweep-"
_SCRATCH = re.compile(r"advice-sweep-(?P<host>.+)-(?P<pid>\d+)-[a-z0-9_]+")
#: Scratch directories without a host and pid (older versions) are removed after this long.
_OLD_SCRATCH_SECONDS = 24 * 3600
_CLEANED: list[bool] = []


def clean_scratch(force: bool = False) -> list[Path]:
    """Remove the scratch directories of killed sweeps on this machine; the paths removed.

    A point's scratch directory names its host and process; one whose process no longer runs
    on this host was left by a sweep (or worker) that was killed. Done once per process
    (``force``: again).
    """
    from experiments.lock import pid_alive

    if _CLEANED and not force:
        return []
    _CLEANED.append(True)
    host, removed = socket.gethostname(), []
    for path in Path(tempfile.gettempdir()).glob(SCRATCH_PREFIX + "*"):
        match = _SCRATCH.fullmatch(path.name)
        try:
            if match:
                dead = match["host"] == host and not pid_alive(int(match["pid"]))
            else:  # an older version's: by age
                dead = time.time() - path.stat().st_mtime > _OLD_SCRATCH_SECONDS
            if dead and path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
                removed.append(path)
        except OSError:  # another user's, or removed meanwhile
            continue
    return removed


def run_point(sweep: SweepConfig, *point: tuple[str, Any]) -> pd.DataFrame:
    """Run one grid point: the result on the base config with the point's values.

    The runner writes into a scratch directory (on whichever machine runs the task), and its
    records come back as one tidy frame: the point's fields as leading columns (a tuple as
    "a+b"), then ``point`` (the label ``"field=value, ..."``), then the records' own columns.
    The scratch directories that killed sweeps left on the machine are removed first
    (:func:`clean_scratch`).
    """
    config = point_config(sweep.base, point)
    clean_scratch()
    prefix = f"{SCRATCH_PREFIX}{socket.gethostname()}-{os.getpid()}-"
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        run_result(sweep.result, config, out=tmp, progress=False, runner=sweep.runner or None,
                   report=False)
        frame = collect_records(tmp)
    return with_point(frame, point)


def run_sweep(
    result: str,
    grid,
    base=None,
    out: str | Path | None = None,
    workers: int | None = None,
    progress=None,
    backend: str = "local",
    address: str | None = None,
    report: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a sweep of ``result`` over ``grid``; write its records and report.

    Args:
        result: A name of :data:`experiments.results.RESULTS`.
        grid: ``{field: values}``, ``[(field, values), ...]`` or command-line specs
            ``["field=v1,v2", ...]`` (see :func:`make_grid`, :func:`parse_grid`).
        base: The configuration each point overrides (default: the result's shipped TOML).
        out: The sweep's directory (default ``results/sweep-<result>``): ``manifest.json``,
            ``records/`` (one per point), and the report (``report.md``, ``report.csv``,
            ``report-tests.csv``, ``curves.png``, ``points.png``).
        workers, backend, address: Where the points run (:func:`experiments.parallel.run_tasks`).
        progress: Progress bar over points (default: only on a terminal).
        report: Write the report and figures at the end.

    Returns:
        The tidy frame of all points (see :func:`run_point`), in grid order.

    Raises:
        ValueError: A bad grid or a point the config rejects (before anything runs).
        experiments.store.ConfigMismatchError: ``out`` holds another sweep.
    """
    from experiments.parallel import run_tasks
    from experiments.report import plot_results, report_results
    from experiments.store import ResultStore

    spec = result_spec(result)
    cls = spec.config
    if base is None:
        base = spec.default_config()
    if not isinstance(base, cls):
        raise ValueError(
            f"base: {result} takes a {cls.__name__}; got {type(base).__name__}"
        )
    if isinstance(grid, str):
        grid = [grid]  # one "FIELD=V1,V2" item
    if isinstance(grid, Sequence) and grid and all(isinstance(g, str) for g in grid):
        grid = parse_grid(cls, grid, result)
    else:
        grid = make_grid(cls, grid, result)
    sweep = SweepConfig(result=result, base=base, grid=grid, runner=spec.target)
    clean_scratch()
    points = sweep.points()
    for point in points:  # every point's config is valid before anything runs
        point_config(base, point)
    # No tasks: checks backend, address and workers before the directory is made.
    run_tasks(run_point, sweep, [], lambda key, frame: None, workers=workers,
              backend=backend, address=address)
    out = Path(out or f"results/sweep-{result}")
    names = {point: point_name(i, point) for i, point in enumerate(points)}
    store = ResultStore(out, sweep, experiment=SWEEP.experiment, tasks=[names[p] for p in points],
                        renamed=MOVED_RUNNERS)
    missing = [p for p in points if not store.has(names[p])]
    run_tasks(run_point, sweep, missing, lambda key, frame: store.save(names[key], frame),
              workers=workers, progress=progress, backend=backend, address=address)
    frame = store.load_all([names[p] for p in points])
    if report:
        report_results(out)
        plot_results(out)
    return frame
