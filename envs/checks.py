"""The checks the environments share: constructor arguments (counts, real numbers) and a vector
env's batch of actions."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any

import numpy as np

__all__ = ["batch_actions", "count", "is_int", "positive", "real"]


def is_int(value: Any) -> bool:
    """Whether ``value`` is an integer (Python's or NumPy's), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def count(name: str, value: Any) -> int:
    """``value`` as an int ≥ 1; ValueError naming ``name`` unless it is such an integer."""
    if not is_int(value) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
    return int(value)


def real(name: str, value: Any) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    return float(value)


def positive(name: str, value: Any, unit: str) -> float:
    """``value`` as a float > 0; ValueError naming ``name`` and its ``unit`` if not."""
    value = real(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0 ({unit}); got {value!r}")
    return value


def batch_actions(actions, shape: tuple[int, ...], n_actions: int) -> np.ndarray:
    """``actions`` as an int64 array of ``shape`` with values in ``0 .. n_actions − 1``.

    Raises:
        ValueError: naming the shape and range wanted and what was given (floats, such as
            1.7, are refused rather than truncated).
    """
    arr = np.asarray(actions)
    if (
        arr.shape != tuple(shape)
        or not np.issubdtype(arr.dtype, np.integer)
        or np.any((arr < 0) | (arr >= n_actions))
    ):
        axes = "(num_envs,)" if len(shape) == 1 else "(num_envs, n_agents)"
        raise ValueError(
            f"actions must be integers in 0..{n_actions - 1} of shape {axes} = "
            f"{tuple(shape)}; got {actions!r}"
        )
    return arr.astype(np.int64)
