"""A result directory that survives interruption: a manifest, and one record per finished task.

Layout of an experiment directory::

    manifest.json              resolved config, its hash, library and dependency versions, seed
    records/<task>.csv         one tidy table per finished task (e.g. a variant)
    records/<task>.csv.check   the record's sha256, size and row count (JSON)

A record is written to a temporary file and renamed into place, and only then its check file,
the same way; a task counts as finished only when its record matches its check file. So a run
killed at any point leaves at worst a record without a check (and a temporary file), which
the next run recomputes (removing the temporary file), and a truncated or corrupted record (a
bad disk, a careless edit) is recomputed, never loaded: ``load`` and :func:`load_results`
refuse a record that does not verify.
Re-running the same command skips the tasks that verify, after checking that the config hash
in the manifest matches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import platform
import re
import tempfile
import warnings
from importlib import metadata
from pathlib import Path

import pandas as pd

from experiments.config import config_hash

__all__ = [
    "ResultStore",
    "ConfigMismatchError",
    "CorruptRecordError",
    "NotAResultDirectoryError",
    "RecordWarning",
    "atomic_write_text",
    "load_results",
    "record_path",
    "verify_record",
]

_DEPENDENCIES = ("potential-advice", "numpy", "scipy", "numba", "gymnasium", "pettingzoo", "pandas")
_CHECK_SUFFIX = ".check"
_UMASK = os.umask(0o022)
os.umask(_UMASK)  # read once: mkstemp makes files 0600, a record is as readable as any file


class ConfigMismatchError(RuntimeError):
    """The directory holds results of a different configuration."""


class CorruptRecordError(RuntimeError):
    """A record does not match its check file (truncated, corrupted, or never finished)."""


class NotAResultDirectoryError(ValueError):
    """A path given as an experiment directory holds no manifest."""


class RecordWarning(UserWarning):
    """A record that does not verify was found; it will be recomputed."""


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _slug(task: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", task)


def record_path(root: str | Path, task: str) -> Path:
    """Where the record of ``task`` lives in the experiment directory ``root``."""
    return Path(root) / "records" / f"{_slug(task)}.csv"


def _check_path(record: Path) -> Path:
    return record.with_name(record.name + _CHECK_SUFFIX)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # e.g. a platform without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file, an fsync and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _read_check(record: Path) -> tuple[dict | None, str | None]:
    """The check file of ``record`` as a dict, or None and what is wrong with it."""
    check = _check_path(record)
    try:
        info = json.loads(check.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, (
            f"it has no check file {check.name} (written before checksums existed, or the "
            "run was interrupted between the record and its check)"
        )
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"its check file {check.name} is unreadable ({exc})"
    if not isinstance(info, dict) or not {"sha256", "bytes", "rows"} <= set(info):
        return None, f"its check file {check.name} lacks sha256, bytes or rows"
    return info, None


def verify_record(record: str | Path, task: str | None = None) -> str | None:
    """What is wrong with a record file, or None if it matches its check file.

    Args:
        record: The record's path (``records/<task>.csv``).
        task: If given, the task the check file must name.

    Returns:
        None for a verified record; otherwise a sentence saying why it does not verify
        (missing, no check file, truncated, corrupted, another task's).
    """
    return _verified(Path(record), task)[2]


def _verified(record: Path, task: str | None) -> tuple[bytes | None, dict | None, str | None]:
    """The record's bytes and check as read once, and what is wrong (None if they match)."""
    try:
        data = record.read_bytes()
    except FileNotFoundError:
        return None, None, "it does not exist"
    except OSError as exc:
        return None, None, f"it is unreadable ({exc})"
    info, problem = _read_check(record)
    if problem:
        return data, info, problem
    if task is not None and info.get("task", task) != task:
        return data, info, f"its check file names task {info.get('task')!r}, not {task!r}"
    if len(data) != info["bytes"]:
        return data, info, (
            f"it is truncated or extended: {len(data)} bytes, its check says {info['bytes']}"
        )
    if hashlib.sha256(data).hexdigest() != info["sha256"]:
        return data, info, "it is corrupted: its sha256 differs from the one in its check file"
    return data, info, None


def _read_verified(record: Path, task: str | None = None) -> tuple[pd.DataFrame, dict]:
    """A record and its check; CorruptRecordError if the bytes read do not verify."""
    data, info, problem = _verified(record, task)
    if problem is not None:
        raise CorruptRecordError(
            f"refusing to load record {record}: {problem}. Re-run the same command to "
            "recompute it (a record that does not verify is recomputed), or delete it."
        )
    frame = pd.read_csv(io.BytesIO(data))  # the very bytes whose sha256 matched
    if len(frame) != info["rows"]:  # the sha256 matched, so this is a bug, not a bad disk
        raise CorruptRecordError(
            f"record {record} has {len(frame)} rows, its check file says {info['rows']}"
        )
    return frame, info


class ResultStore:
    """One experiment's directory.

    Args:
        root: The directory (created if missing).
        config: The experiment's config dataclass.
        experiment: Name of the experiment, stored in the manifest.
    """

    def __init__(self, root: str | Path, config, experiment: str):
        self.root = Path(root)
        self.config = config
        self.hash = config_hash(config)
        manifest_path = self.root / "manifest.json"
        if manifest_path.exists():
            try:
                old = json.loads(manifest_path.read_text(encoding="utf-8"))
                if not isinstance(old, dict):
                    raise ValueError("not a JSON object")
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                raise CorruptRecordError(
                    f"{manifest_path} is unreadable ({exc}), so the records beside it cannot "
                    "be matched to a configuration; use another output directory, or delete "
                    "that one to start afresh"
                ) from exc
            if old.get("config_hash") != self.hash:
                raise ConfigMismatchError(
                    f"{self.root} holds results of another configuration (hash "
                    f"{old.get('config_hash')}, this one {self.hash}); use another output "
                    "directory, or delete that one to start afresh"
                )
        else:
            manifest = {
                "experiment": experiment,
                "config": dataclasses.asdict(config),
                "config_hash": self.hash,
                "root_seed": getattr(config, "seed", None),
                "versions": _versions(),
            }
            atomic_write_text(manifest_path, json.dumps(manifest, indent=2, default=str))

    def record_path(self, task: str) -> Path:
        """Where the record of ``task`` lives."""
        return record_path(self.root, task)

    def has(self, task: str) -> bool:
        """Whether ``task`` finished: its record exists and matches its check file.

        A record that exists but does not verify (truncated, corrupted, no check file) gives
        False and a :class:`RecordWarning` naming the file, so the caller recomputes it.
        """
        path = self.record_path(task)
        if not path.exists():
            return False
        problem = self._problem(path, task)
        if problem is None:
            return True
        warnings.warn(f"record {path} does not verify: {problem}; it will be recomputed",
                      RecordWarning, stacklevel=2)
        return False

    def _problem(self, path: Path, task: str) -> str | None:
        """Why the record at ``path`` is not this store's finished ``task`` (None if it is)."""
        _, info, problem = _verified(path, task)
        if problem is None and info.get("config_hash", self.hash) != self.hash:
            problem = (f"it was written for another configuration (hash "
                       f"{info['config_hash']}, this one {self.hash})")
        return problem

    def save(self, task: str, frame: pd.DataFrame) -> None:
        """Write the record of ``task`` atomically, then its check file (sha256, size, rows)."""
        path = self.record_path(task)
        _check_path(path).unlink(missing_ok=True)  # the old check must not vouch for the new
        for stale in path.parent.glob(f".{path.name}.*.tmp"):  # a killed run's half-writes
            stale.unlink(missing_ok=True)
        data = frame.to_csv(index=False).encode("utf-8")
        atomic_write_bytes(path, data)
        check = {
            "task": task,
            "config_hash": self.hash,
            "sha256": hashlib.sha256(data).hexdigest(),
            "bytes": len(data),
            "rows": len(frame),
            "columns": [str(c) for c in frame.columns],
        }
        atomic_write_text(_check_path(path), json.dumps(check, indent=1))

    def load(self, task: str) -> pd.DataFrame:
        """The record of ``task``; CorruptRecordError if it does not verify."""
        path = self.record_path(task)
        if not path.exists():
            done = sorted(p.stem for p in (self.root / "records").glob("*.csv"))
            raise FileNotFoundError(
                f"no record of task {task!r} in {self.root} (looked for {path.name}); "
                f"records there: {', '.join(done) or 'none'}"
            )
        frame, info = _read_verified(path, task)
        if info.get("config_hash", self.hash) != self.hash:
            raise ConfigMismatchError(
                f"record {path} was written for another configuration (hash "
                f"{info['config_hash']}, this one {self.hash}); re-run to recompute it"
            )
        return frame

    def load_all(self, tasks) -> pd.DataFrame:
        """All records of ``tasks`` as one tidy frame, in the order given."""
        return pd.concat([self.load(t) for t in tasks], ignore_index=True)


def _manifest(root: Path) -> dict:
    if not root.exists():
        raise NotAResultDirectoryError(f"{root} is not a result directory: it does not exist")
    if not root.is_dir():
        raise NotAResultDirectoryError(
            f"{root} is not a result directory but a file; pass the directory that holds "
            "manifest.json and records/"
        )
    path = root / "manifest.json"
    if not path.exists():
        inner = sorted(str(p.parent) for p in root.glob("*/manifest.json"))
        hint = f"; result directories inside it: {', '.join(inner)}" if inner else ""
        raise NotAResultDirectoryError(
            f"{root} is not a result directory: it has no manifest.json (an experiment "
            f"directory holds manifest.json and records/){hint}"
        )
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise NotAResultDirectoryError(f"{path} is not a readable manifest ({exc})") from exc
    if not isinstance(manifest, dict) or "config" not in manifest:
        raise NotAResultDirectoryError(f"{path} is not a manifest: it has no 'config'")
    return manifest


def load_results(path: str | Path, on_invalid: str = "raise") -> pd.DataFrame:
    """All records of an experiment directory as one tidy frame, for notebooks.

    One row per record row (run × episode, and agent where a study has several), with a
    ``record`` column naming the record it came from (its task: e.g. the variant, or variant
    and γ); a record's own columns (a study's ``task``, say) are kept as they are. Records are
    in the order of their file names.

    Args:
        path: The experiment directory (the ``--out`` of a run: ``manifest.json``, ``records/``).
        on_invalid: What to do with a record that does not verify: "raise"
            (:class:`CorruptRecordError`) or "skip" it with a :class:`RecordWarning`.

    Returns:
        The frame; ``frame.attrs`` holds the manifest's ``experiment``, ``config`` (a dict),
        ``config_hash``, ``root_seed`` and ``versions``, and ``path`` and ``tasks``.

    Raises:
        NotAResultDirectoryError: ``path`` is missing, a file, or has no readable manifest.
        CorruptRecordError: a record does not verify and ``on_invalid`` is "raise".
    """
    if on_invalid not in ("raise", "skip"):
        raise ValueError(f"on_invalid must be 'raise' or 'skip'; got {on_invalid!r}")
    root = Path(path)
    manifest = _manifest(root)
    frames, tasks = [], []
    for record in sorted((root / "records").glob("*.csv")):
        try:
            frame, info = _read_verified(record)
        except CorruptRecordError as exc:
            if on_invalid == "raise":
                raise CorruptRecordError(f"{exc} (or pass on_invalid='skip')") from None
            warnings.warn(f"skipping {exc}".replace("refusing to load ", "", 1),
                          RecordWarning, stacklevel=2)
            continue
        task = info.get("task", record.stem)
        if "record" not in frame.columns:
            frame.insert(0, "record", task)
        frames.append(frame)
        tasks.append(task)
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({"record": []})
    frame.attrs.update(
        experiment=manifest.get("experiment"),
        config=manifest["config"],
        config_hash=manifest.get("config_hash"),
        root_seed=manifest.get("root_seed"),
        versions=manifest.get("versions", {}),
        path=str(root),
        tasks=tasks,
    )
    return frame
