"""One writer per result directory: a lock file held for the whole run.

A :class:`experiments.store.ResultStore` takes the lock of its directory (``<dir>/.lock``)
before it reads or writes the manifest, and holds it until the store is closed or garbage
collected, which for the runners is when they return. A second process that opens a store on
the same directory gets a :class:`ResultLockedError` naming the holder (its process id, host,
start time and command), or waits for it if asked (``wait`` seconds, or the environment
variable ``ADVICE_LOCK_WAIT``; the command line's ``--wait``).

The lock is the operating system's (``fcntl.flock``) where there is one: the kernel releases
it when its process dies, however it dies, so a lock left by a killed run is taken over by the
next run with nothing to clean up. The file only says who holds it. Where ``flock`` is missing
(or refused by the file system), the lock is the file itself, created with ``O_EXCL``; a lock
file of a process that no longer runs on this host is taken over, one of another host is
reported with its path so that it can be deleted by hand once that process is known to be gone.

Within one process, stores on one directory share the lock (a runner that reopens its own
directory to read it back does not lock itself out); the lock protects against other processes,
not other threads.
"""

from __future__ import annotations

import errno
import json
import math
import os
import socket
import stat
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

from experiments.files import UnsafeFileError, check_no_links, read_text

try:
    import fcntl
except ImportError:  # not POSIX
    fcntl = None

__all__ = ["DirectoryLock", "LOCK_NAME", "ResultLockedError", "holder", "lock_wait", "pid_alive"]

#: The lock file's name inside a result directory.
LOCK_NAME = ".lock"
#: Seconds between two attempts while waiting for a lock.
_POLL = 0.1
#: Seconds a writer tries for even when told not to wait.
_GRACE = 0.5
_UNSUPPORTED = {"ENOLCK", "EOPNOTSUPP", "ENOTSUP", "ENOSYS", "EINVAL"}
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)  # the lock is never opened through a link
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # nor waited on (a FIFO in its place)
#: Largest lock file read (its JSON is a few hundred bytes).
_MAX_LOCK_FILE = 64 * 1024


class ResultLockedError(RuntimeError):
    """Another process is writing the result directory."""


def lock_wait(wait: float | None = None) -> float:
    """Seconds to wait for a held lock: ``wait``, else ``ADVICE_LOCK_WAIT``, else 0.

    Raises:
        ValueError: ``wait`` or the variable is not a number of seconds >= 0 (``inf``: forever).
    """
    source, shown = "wait", None
    if wait is None:
        text = os.environ.get("ADVICE_LOCK_WAIT", "").strip()
        if not text:
            return 0.0
        source, shown = "the environment variable ADVICE_LOCK_WAIT", text
        try:
            wait = float(text)
        except ValueError:
            raise ValueError(
                f"{source} must be a number of seconds >= 0 (or inf); got {text!r}"
            ) from None
    if isinstance(wait, bool) or not isinstance(wait, (int, float)) or math.isnan(wait) or wait < 0:
        raise ValueError(f"{source} must be a number of seconds >= 0 (or inf); got "
                         f"{shown if shown is not None else wait!r}")
    return float(wait)


def _me() -> dict:
    command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv else "python"
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command[:300],
    }


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (a process of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _read(path: Path) -> dict | None:
    try:
        info = json.loads(read_text(path, _MAX_LOCK_FILE, what="lock file"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def _describe(info: dict | None) -> str:
    if not info:
        return "another process (which has not yet written its details)"
    return (f"process {info.get('pid')} on host {info.get('host')}, started "
            f"{info.get('started')} ({info.get('command')})")


def holder(root: str | Path) -> dict | None:
    """Who holds the lock of result directory ``root`` (pid, host, started, command), or None.

    A lock file left by a process that died (its lock released by the kernel, or a process of
    this host that no longer runs) is no holder.
    """
    path = Path(root) / LOCK_NAME
    info = _read(path)
    if info is None:
        return None
    if fcntl is not None:
        try:
            fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _NONBLOCK)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return info
        except OSError:
            pass  # no flock here: judge by the process id below
        else:
            return None  # nobody holds it
        finally:
            os.close(fd)
    if info.get("host") == socket.gethostname() and isinstance(info.get("pid"), int):
        return info if pid_alive(info["pid"]) else None
    return info


class DirectoryLock:
    """The lock of one result directory, held by this process.

    Args:
        root: The result directory (created if missing).
        wait: Seconds to wait for another process's lock (default: ``ADVICE_LOCK_WAIT``, else
            0: refuse at once); ``math.inf`` waits for ever.
    """

    def __init__(self, root: str | Path, wait: float | None = None):
        self.root = Path(root)
        self.path = self.root / LOCK_NAME
        self.wait = lock_wait(wait)
        self._fd: int | None = None
        self._owner = os.getpid()  # a forked child inherits the lock but must not release it
        self._exclusive = False  # the O_EXCL protocol, where flock is missing

    def acquire(self) -> DirectoryLock:
        """Take the lock, waiting up to ``wait`` seconds for another holder.

        Raises:
            ResultLockedError: Another process holds it (named in the message) after ``wait``.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        # At least a moment: a reader's look at the lock (holder()) holds it for an instant.
        deadline = time.monotonic() + max(self.wait, _GRACE)
        while True:
            info = self._try()
            if info is True:
                return self
            if time.monotonic() >= deadline:
                waited = f" after waiting {self.wait:g} s" if self.wait else ""
                hint = ("wait for it to finish, re-run with --wait SECONDS (ADVICE_LOCK_WAIT) "
                        "to wait for it, or use another output directory")
                if self._exclusive and info and info.get("host") != socket.gethostname():
                    hint += (f"; if that process is gone, delete {self.path} (a lock of "
                             "another host cannot be checked from here)")
                raise ResultLockedError(
                    f"{self.root} is being written by {_describe(info)}{waited}: one writer "
                    f"per result directory; {hint}"
                )
            time.sleep(min(_POLL, max(0.0, deadline - time.monotonic())))

    def _try(self):
        """True if the lock was taken; else what the holder's file says (or None)."""
        if fcntl is not None and not self._exclusive:
            fd = self._open(os.O_RDWR | os.O_CREAT)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                return _read(self.path)
            except OSError as exc:
                os.close(fd)
                if (exc.errno is not None
                        and errno.errorcode.get(exc.errno) in _UNSUPPORTED):  # e.g. some NFS
                    self._exclusive = True
                    return self._try()
                raise
            try:  # the file may have been unlinked by its last holder after we opened it
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                return self._try()
            os.ftruncate(fd, 0)
            os.write(fd, json.dumps(_me()).encode("utf-8"))
            self._fd = fd
            return True
        self._exclusive = True
        return self._try_exclusive()

    def _open(self, flags: int) -> int:
        """The lock file opened with ``flags``, never through a link, and only if regular."""
        try:
            fd = os.open(self.path, flags | _NOFOLLOW | _NONBLOCK, 0o666)
        except OSError as exc:
            if exc.errno == errno.ELOOP or (exc.errno != errno.EEXIST and self.path.is_symlink()):
                check_no_links(self.path)  # raises, naming the link
            raise
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise UnsafeFileError(
                f"{self.path} is not a regular file: a result directory's lock is a file of "
                "its own; remove it and re-run"
            )
        return fd

    def _try_exclusive(self):
        try:
            fd = self._open(os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        except FileExistsError:
            check_no_links(self.path)  # a link in the lock's place is not a holder
            info = _read(self.path)
            stale = (info is not None and info.get("host") == socket.gethostname()
                     and isinstance(info.get("pid"), int) and not pid_alive(info["pid"]))
            if not stale:
                return info
            aside = self.path.with_name(f"{LOCK_NAME}.stale-{os.getpid()}")
            try:  # take it over: move the dead holder's file aside, then create ours
                os.replace(self.path, aside)
            except FileNotFoundError:
                return self._try_exclusive()
            if _read(aside) != info:  # another process took it over first: give it back
                try:
                    os.link(aside, self.path)
                except FileExistsError:
                    pass
                aside.unlink(missing_ok=True)
                return _read(self.path)
            aside.unlink(missing_ok=True)
            return self._try_exclusive()
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(_me(), fh)
        return True

    def release(self) -> None:
        """Give the lock up (and remove the lock file)."""
        if os.getpid() != self._owner:
            return
        if self._fd is not None:
            try:
                self.path.unlink(missing_ok=True)  # while still held: see _try
            finally:
                os.close(self._fd)
                self._fd = None
        elif self._exclusive and (_read(self.path) or {}).get("pid") == os.getpid():
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


# ----------------------------------------------------------------------------- this process

_HELD: dict[str, list] = {}  # resolved root -> [DirectoryLock, count]
_GUARD = threading.Lock()


def acquire_shared(root: str | Path, wait: float | None = None) -> str:
    """Take the lock of ``root`` for this process, or count one more user of it; its key."""
    key = str(Path(root).resolve())
    with _GUARD:  # held while waiting: two threads must not both flock (they would conflict)
        if key in _HELD and _HELD[key][0]._owner == os.getpid():
            _HELD[key][1] += 1
        else:
            _HELD[key] = [DirectoryLock(root, wait).acquire(), 1]
    return key


def release_shared(key: str) -> None:
    """One user of the lock ``key`` less; the last one releases it."""
    with _GUARD:
        entry = _HELD.get(key)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] > 0:
            return
        del _HELD[key]
    entry[0].release()
