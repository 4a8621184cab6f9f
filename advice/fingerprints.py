"""Fingerprints: what a compiled step depends on, as a hash.

A generated step (:mod:`advice.step_cache`, :mod:`advice.generic_step`) is named after the
fingerprints of the kernels it compiles and of the library, so a process that meets the same
code again loads it from numba's cache, and any edit compiles anew:

* :func:`kernel_fingerprint`: a kernel's source, followed through the compiled functions,
  modules' attributes, closure variables and constants it uses, with their compile options;
* :func:`library_fingerprint`: the source of every module of :mod:`advice` and the versions of
  Python, NumPy, numba and llvmlite.
"""

from __future__ import annotations

import hashlib
import inspect
import marshal
import platform
import types
from pathlib import Path
from typing import Any

import llvmlite
import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

__all__ = ["kernel_fingerprint", "library_fingerprint"]

FORMAT = "advice-fingerprint-v1"  # bump when what a fingerprint covers changes

_FINGERPRINTS: dict[int, tuple[Any, str]] = {}
_LIBRARY: list[str] = []
_SIMPLE = (int, float, complex, bool, str, bytes, type(None))


def _constant(value: Any) -> str | None:
    """A stable text of a global the compiler freezes into the code, or None if not one."""
    if isinstance(value, _SIMPLE):
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"ndarray{value.dtype}{value.shape}:{hashlib.sha256(value.tobytes()).hexdigest()}"
    if isinstance(value, np.generic):
        return repr(value)
    if isinstance(value, tuple) and all(isinstance(v, _SIMPLE) for v in value):
        return repr(value)
    return None


def _names(code: types.CodeType) -> set[str]:
    """The global and attribute names a code object (and the code nested in it) refers to."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _source(func: types.FunctionType) -> str:
    try:
        return inspect.getsource(func)
    except (OSError, TypeError):  # no source (e.g. exec'd): the bytecode stands for it
        return marshal.dumps(func.__code__).hex()


def kernel_fingerprint(kernel: Any) -> str:
    """A sha256 of a compiled kernel's source and of everything it reaches.

    Followed from the kernel: the compiled functions among its globals, its closure cells and
    the attributes of modules it uses; the constants it freezes (numbers, strings, arrays),
    its own globals' and those it reads as a module's attributes (``params.SCALE``); its
    compile options. Memoised per kernel object.
    """
    known = _FINGERPRINTS.get(id(kernel))
    if known is not None and known[0] is kernel:
        return known[1]
    digest = hashlib.sha256()
    seen: set[int] = set()

    def walk(obj: Any) -> None:
        if id(obj) in seen:
            return
        seen.add(id(obj))
        func = obj.py_func if isinstance(obj, Dispatcher) else obj
        digest.update(f"{func.__module__}.{func.__qualname__}\n".encode())
        digest.update(_source(func).encode())
        if isinstance(obj, Dispatcher):
            digest.update(repr(sorted(obj.targetoptions.items())).encode())
        scope = dict(func.__globals__)
        if func.__closure__:
            for name, cell in zip(func.__code__.co_freevars, func.__closure__, strict=True):
                try:
                    scope[name] = cell.cell_contents
                except ValueError:  # an empty cell
                    continue
        # the closure's variables too (a kernel made by a factory, like the sum signal's
        # pairs: the same source, other kernels and constants inside)
        names = _names(func.__code__) | set(func.__code__.co_freevars)
        for name in sorted(names):
            if name not in scope:
                continue
            value = scope[name]
            if isinstance(value, Dispatcher):
                walk(value)
            elif isinstance(value, types.ModuleType):
                digest.update(f"module {name}={value.__name__}\n".encode())
                for attr in sorted(names):
                    member = getattr(value, attr, None)
                    if isinstance(member, Dispatcher):
                        walk(member)
                    else:  # a module's constant the compiler freezes (``params.SCALE``)
                        text = _constant(member)
                        if text is not None and hasattr(value, attr):
                            digest.update(f"{name}.{attr}={text}\n".encode())
            else:
                text = _constant(value)
                if text is not None:
                    digest.update(f"{name}={text}\n".encode())

    walk(kernel)
    result = digest.hexdigest()
    _FINGERPRINTS[id(kernel)] = (kernel, result)
    return result


def library_fingerprint() -> str:
    """sha256 of the library's own source and of the compiler's and Python's versions."""
    if not _LIBRARY:
        digest = hashlib.sha256(FORMAT.encode())
        for part in (platform.python_version(), np.__version__, numba.__version__,
                     llvmlite.__version__, platform.machine()):
            digest.update(f"{part}\n".encode())
        package = Path(__file__).resolve().parent  # advice/
        for path in sorted(package.rglob("*.py")):
            digest.update(str(path.relative_to(package)).encode())
            digest.update(path.read_bytes())
        _LIBRARY.append(digest.hexdigest())
    return _LIBRARY[0]
