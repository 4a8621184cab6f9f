"""The files of a result directory: never through a link, regular files only, bounded reads.

A result directory's files are its own. A file is read only if it is a regular file (not a
FIFO, a device or a directory) reached without a symbolic link inside the directory, and only
up to a bound (its check file's size for a record, a few MiB for manifests, check files and
lock files), so ``/dev/zero`` linked in place of a record is refused at once instead of
filling the memory, and a FIFO is refused instead of blocking the reader. A file is written
(through a temporary file and a rename) only where no link stands in its place or on its way
from the directory, so that nothing outside the directory is overwritten or appended to.
Every refusal is an :class:`UnsafeFileError` (an ``OSError``) naming the file and what to do.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

__all__ = [
    "FileTooLargeError",
    "MAX_SMALL_FILE",
    "UnsafeFileError",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_no_links",
    "read_bytes",
    "read_text",
]

#: Largest manifest, check file, lock file or config read (bytes).
MAX_SMALL_FILE = 64 * 2**20

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a directory"),
)


_UMASK = os.umask(0o022)
os.umask(_UMASK)  # read once: mkstemp makes files 0600, a record is as readable as any file


class UnsafeFileError(OSError):
    """A file of a result directory is a link, not a regular file, or larger than allowed."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class FileTooLargeError(UnsafeFileError):
    """A file is larger than what may be read of it."""

    def __init__(self, message: str, size: int):
        super().__init__(message)
        self.size = size


def _link_error(path: Path) -> UnsafeFileError:
    try:
        target = os.readlink(path)
    except OSError:
        target = "?"
    return UnsafeFileError(
        f"{path} is a symbolic link (to {target}): a result directory's files are never read "
        "or written through a link; put the file itself there (or remove the link) and re-run"
    )


def check_no_links(path: str | Path, root: str | Path | None = None) -> None:
    """Refuse ``path`` if it, or a directory between ``root`` and it, is a symbolic link.

    Args:
        path: A file (existing or not) of the directory ``root``.
        root: The result directory (itself and its parents may be links); default: only
            ``path`` itself is checked.

    Raises:
        UnsafeFileError: naming the link and its target.
    """
    path = Path(path)
    steps = [path]
    if root is not None:
        try:
            inner = path.relative_to(root)
        except ValueError:
            inner = None
        if inner is not None:
            here = Path(root)
            steps = []
            for part in inner.parts:
                here = here / part
                steps.append(here)
    for step in steps:
        if step.is_symlink():
            raise _link_error(step)


def read_bytes(path: str | Path, limit: int = MAX_SMALL_FILE, root: str | Path | None = None,
               what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    The file is opened without following a link (and without blocking, so a FIFO is refused
    rather than waited on), then checked to be a regular file no larger than ``limit``.

    Args:
        path: The file.
        limit: Most bytes allowed.
        root: The result directory ``path`` is in: directories between are checked too.
        what: What the file is, for messages ("record", "manifest", ...).

    Raises:
        FileNotFoundError: It does not exist.
        UnsafeFileError: It is a link, not a regular file, or larger than ``limit``
            (:class:`FileTooLargeError`).
    """
    path = Path(path)
    if root is not None and path.parent != Path(root):
        check_no_links(path.parent, root)
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ELOOP or (exc.errno != errno.ENOENT and path.is_symlink()):
            raise _link_error(path) from None
        raise
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = next((name for test, name in _KINDS if test(info.st_mode)), "not a file")
            raise UnsafeFileError(
                f"{path} is {kind}, not a regular file: a {what} is read only from a regular "
                "file; remove it and re-run"
            )
        if info.st_size > limit:
            raise FileTooLargeError(
                f"{path} is {info.st_size} bytes, more than the {limit} a {what} may have",
                info.st_size)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise FileTooLargeError(
                    f"{path} grew past the {limit} bytes a {what} may have while it was read",
                    total)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_text(path: str | Path, limit: int = MAX_SMALL_FILE, root: str | Path | None = None,
              what: str = "file") -> str:
    """:func:`read_bytes` decoded as UTF-8 (``UnicodeDecodeError`` if it is not)."""
    return read_bytes(path, limit, root, what).decode("utf-8")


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


def atomic_write_bytes(path: Path, data: bytes, root: Path | None = None) -> None:
    """Write ``data`` to ``path`` through a temporary file, an fsync and a rename.

    Args:
        path: The file.
        data: Its new bytes.
        root: The result directory ``path`` is in, if any: no directory between the two may
            be a link either.

    Raises:
        experiments.files.UnsafeFileError: ``path`` (or a directory between ``root`` and it)
            is a symbolic link: nothing is written through a link.
    """
    path = Path(path)
    check_no_links(path, root)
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


def atomic_write_text(path: Path, text: str, root: Path | None = None) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename
    (:func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"), root)
