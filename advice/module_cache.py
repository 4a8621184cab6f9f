"""Generated modules kept on disk: where, written atomically, trusted, compiled with numba's
cache guarded, shown and cleared.

Both tiers write the modules they compile here: the specialised steps
(:mod:`advice.step_cache`, ``advice_step_<hash>.py``), the generic loop
(:mod:`advice.generic_step`, ``advice_generic_<hash>.py``) and the plugin kernels compiled on
their own (:mod:`advice.kernel_calls`, ``advice_fn_<hash>.py``). A module is written once,
atomically, and never rewritten, so processes writing the same one at once all succeed; while
one compiles an entry point it holds a machine-wide lock (:func:`compiling`), so a second
process waits and loads it instead.

Where the cache lives: the environment variable ``ADVICE_CACHE_DIR``, else
``$XDG_CACHE_HOME/potential-advice`` (``~/.cache/potential-advice``). numba writes its cache
files into the ``__pycache__`` folder beside the generated modules, unless ``NUMBA_CACHE_DIR``
moves them. An unwritable cache directory falls back to compiling in memory, with one
:class:`CacheWarning`. ``advice cache info`` and ``advice cache clear`` (:func:`info`,
:func:`clear`) show and empty it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import linecache
import os
import shutil
import sys
import tempfile
import threading
import types
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba.core.dispatcher import Dispatcher

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no machine-wide lock
    fcntl = None

__all__ = [
    "CacheWarning", "UntrustedCacheError", "cache_dir", "compiling", "load_module",
    "write_module", "in_memory_module", "check_trusted", "guard_cache", "info", "clear",
]



class CacheWarning(UserWarning):
    """The step cache cannot be used (e.g. its directory is not writable): compiling in memory."""


def cache_dir() -> Path:
    """Where generated steps are kept: ``$ADVICE_CACHE_DIR`` or the user's cache folder."""
    env = os.environ.get("ADVICE_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "potential-advice"


_MODULES: dict[str, types.ModuleType] = {}
_LOCK = threading.RLock()
_WARNED: list[bool] = []


@contextlib.contextmanager
def compiling(dispatcher: Any):
    """Hold the machine-wide lock of compiling ``dispatcher`` (an entry point of a generated
    module): a second process that needs the same compilation waits for the first and then
    loads it from numba's cache instead of compiling it again (two workers of a study, two
    test processes). No lock where the cache folder cannot be written or there is no
    ``flock``."""
    func = getattr(dispatcher, "py_func", None)
    if fcntl is None or func is None:
        yield
        return
    name = f".{Path(func.__code__.co_filename).stem}.{func.__qualname__}.lock"
    try:
        fd = os.open(cache_dir() / name, os.O_CREAT | os.O_RDWR, 0o600)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # and with it the lock


def load_module(name: str, source: Callable[[bool], str], kernels: dict[str, Any],
                in_memory: str = "compiling in memory") -> types.ModuleType:
    """The generated module ``name`` of text ``source(cache)``, with ``kernels`` as its
    globals, loaded once per process.

    Written to the cache folder and compiled with numba's cache (``cache=True`` in the text);
    if the folder cannot be written, compiled in memory (``cache=False``) with one
    :class:`CacheWarning` saying ``in_memory``.
    """
    with _LOCK:
        module = _MODULES.get(name)
        if module is not None:
            return module
        folder = cache_dir()
        try:
            check_trusted(folder)
            path = write_module(folder, name, source(True))
        except OSError as exc:
            if not _WARNED:
                _WARNED.append(True)
                warnings.warn(
                    f"the step cache folder {str(folder)!r} cannot be used ({exc}); "
                    f"{in_memory}, so every process compiles again. Set ADVICE_CACHE_DIR to "
                    "a writable folder.",
                    CacheWarning,
                    stacklevel=4,
                )
            module = in_memory_module(name, source(False), kernels)
        else:
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            module.__dict__.update(kernels)
            sys.modules[name] = module
            spec.loader.exec_module(module)
            guard_cache(module)
        _MODULES[name] = module
    return module


class UntrustedCacheError(OSError):
    """The cache folder can be written by others: its files would be run as this user's code."""


def check_trusted(folder: Path) -> None:
    """Refuse a cache folder that other users can write, unless it is declared shared.

    numba's cache index files are pickles, and a pickle can run any code when it is loaded: so
    whoever can write the folder can run code as every user of it. The folder (and its
    ``__pycache__``) must be owned by this user and writable by no one else, or
    ``ADVICE_CACHE_SHARED=1`` must say that its writers are trusted (a cluster's shared cache).

    Raises:
        UntrustedCacheError: naming the folder and what to do.
    """
    if os.environ.get("ADVICE_CACHE_SHARED", "") not in ("", "0"):
        return
    for path in (folder, folder / "__pycache__"):
        try:
            info = path.stat()
        except FileNotFoundError:
            continue
        others_write = info.st_mode & 0o022
        foreign = hasattr(os, "getuid") and info.st_uid != os.getuid()
        if others_write or foreign:
            who = "owned by another user" if foreign else "writable by others"
            raise UntrustedCacheError(
                f"{path} is {who}: whoever can write it can run code as you (numba's cache "
                "files are pickles). Use a folder only you can write (ADVICE_CACHE_DIR), or "
                "set ADVICE_CACHE_SHARED=1 if every writer of it is trusted"
            )


def guard_cache(module: types.ModuleType) -> None:
    """Make a damaged numba cache entry of ``module``'s compiled functions a recompilation.

    A truncated or garbage index or data file would make numba raise (``UnpicklingError``,
    ``EOFError``) every time the function is loaded; instead its files are removed, one
    :class:`CacheWarning` names them and the function compiles anew (and is cached again). A
    cache that cannot be written (a full disk) warns once and compiles in memory.
    """
    for value in list(vars(module).values()):
        cache = getattr(value, "_cache", None)
        if not isinstance(value, Dispatcher) or not hasattr(cache, "load_overload"):
            continue
        if getattr(cache, "_advice_guarded", False):
            continue
        cache.load_overload = _guarded_load(cache, cache.load_overload)
        cache.save_overload = _guarded_save(cache, cache.save_overload)
        cache._advice_guarded = True


def _cache_files(cache) -> list[Path]:
    files = cache._cache_file
    folder = Path(files._cache_path)
    base = files._index_name[:-len(".nbi")]
    return [folder / files._index_name, *sorted(folder.glob(f"{base}.*.nbc"))]


def _guarded_load(cache, load):
    def load_overload(sig, target_context):
        try:
            return load(sig, target_context)
        except Exception as exc:  # noqa: BLE001 - any damage: recompile
            damaged = _cache_files(cache)
            for path in damaged:
                path.unlink(missing_ok=True)
            warnings.warn(
                f"a damaged step cache entry ({', '.join(str(p) for p in damaged)}: "
                f"{type(exc).__name__}: {exc}) was removed; compiling it again",
                CacheWarning, stacklevel=2,
            )
            return None

    return load_overload


def _guarded_save(cache, save):
    def save_overload(sig, data):
        try:
            return save(sig, data)
        except OSError as exc:
            if not _WARNED:
                _WARNED.append(True)
                warnings.warn(
                    f"the step cache cannot be written ({exc}); this process keeps what it "
                    "compiled in memory only",
                    CacheWarning, stacklevel=2,
                )
            return None

    return save_overload


def write_module(folder: Path, name: str, text: str) -> Path:
    """Write ``folder/name.py`` atomically unless it already holds ``text``; return its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    try:
        if path.read_text(encoding="utf-8") == text:
            return path
    except (OSError, UnicodeDecodeError):
        pass
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.chmod(tmp, 0o644)  # readable like any cache file (mkstemp's are 0600), so a
        # folder declared shared (ADVICE_CACHE_SHARED) serves its other users
        try:
            os.link(tmp, path)  # atomic, and never replaces a file another process wrote
        except FileExistsError:
            try:
                same = path.read_text(encoding="utf-8") == text
            except (OSError, UnicodeDecodeError):  # garbage: not even text
                same = False
            if not same:  # a damaged file: replace it
                os.replace(tmp, path)
        except OSError:  # no hard links on this file system
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def in_memory_module(name: str, text: str, kernels: dict) -> types.ModuleType:
    """The module of source ``text`` compiled in memory (no file, so numba caches nothing),
    with ``kernels`` as its globals."""
    filename = f"<{name}>"
    linecache.cache[filename] = (len(text), None, text.splitlines(True), filename)
    module = types.ModuleType(name)
    module.__dict__.update(kernels)
    module.__file__ = filename
    sys.modules[name] = module
    exec(compile(text, filename, "exec"), module.__dict__)  # noqa: S102 - our own source
    return module


# -- inspection ----------------------------------------------------------------------------------
#: The tier of a generated file, by its name's prefix (:mod:`advice.tiers`).
TIERS = {"advice_step_": "specialised", "advice_generic_": "generic", "advice_fn_": "kernel"}


def _tier_of(name: str) -> str | None:
    return next((tier for prefix, tier in TIERS.items() if name.startswith(prefix)), None)


def info() -> dict[str, Any]:
    """What the cache holds: its folder, the generated steps and kernels and the bytes on disk.

    Returns:
        ``{"folder", "steps", "files", "bytes", "numba_cache_dir", "tiers", "checks"}``;
        ``steps`` is a list of ``{"name", "tier", "advisors", "compiled", "bytes"}``, one per
        generated module: ``tier`` is ``specialised`` (a step for one set of plugins),
        ``generic`` (the step compiled once for every set) or ``kernel`` (one kernel compiled
        for the generic step; ``advisors`` then says which kernel, in which role);
        ``compiled``: numba cache files found beside it; ``tiers`` counts the modules per
        tier, ``checks`` the plugin probes remembered as passed.
    """
    folder = cache_dir()
    steps = []
    total_files = total_bytes = 0
    paths = sorted(folder.glob("advice_*.py")) if folder.is_dir() else []
    for path in paths:
        name = path.stem
        tier = _tier_of(name)
        if tier is None:
            continue
        compiled = sorted((folder / "__pycache__").glob(f"{name}.*"))
        size = path.stat().st_size + sum(p.stat().st_size for p in compiled)
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError):
            lines = []
        keys = ("advisor ", "kernel: ", "role: ")
        advisors = [
            line.split(": ", 1)[1] if line.startswith("advisor ") else line
            for line in lines if line.startswith(keys) and ": " in line
        ]
        steps.append({"name": name, "tier": tier, "advisors": advisors,
                      "compiled": len(compiled), "bytes": size})
        total_files += 1 + len(compiled)
        total_bytes += size
    tiers = {tier: sum(s["tier"] == tier for s in steps) for tier in TIERS.values()}
    checks = folder / "checks"
    n_checks = len(list(checks.glob("probe-*"))) if checks.is_dir() else 0
    return {"folder": str(folder), "steps": steps, "files": total_files, "bytes": total_bytes,
            "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR"), "tiers": tiers,
            "checks": n_checks}


def clear() -> int:
    """Remove every generated step and kernel, their numba cache files and the remembered
    plugin probes; return how many files went."""
    folder = cache_dir()
    if not folder.is_dir():
        return 0
    removed = 0
    prefixes = tuple(TIERS)
    leftovers = list(folder.glob(".advice_*.tmp")) + list(folder.glob(".advice_*.lock"))
    for path in list(folder.glob("advice_*.py")) + leftovers:
        if path.name.lstrip(".").startswith(prefixes):
            path.unlink(missing_ok=True)
            removed += 1
    pycache = folder / "__pycache__"
    if pycache.is_dir():
        for path in pycache.glob("advice_*"):
            if path.name.startswith(prefixes):
                path.unlink(missing_ok=True)
                removed += 1
        if not any(pycache.iterdir()):
            shutil.rmtree(pycache, ignore_errors=True)
    checks = folder / "checks"
    if checks.is_dir():
        for path in checks.glob("probe-*"):
            path.unlink(missing_ok=True)
            removed += 1
    with _LOCK:
        _MODULES.clear()
    return removed
