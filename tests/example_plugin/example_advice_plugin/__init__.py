"""An example advice-plugin package: one advice signal and one state potential.

Nothing here registers itself on import: potential-advice finds the plugins through the
entry points in this package's ``pyproject.toml`` and imports this module the first time one
of their ids is asked for.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from advice import AdviceSignal, StatePotential

__all__ = ["Column", "StayLeft", "column_kernel", "stay_left_kernel"]

LEFT = 3  # envs.grid_world.LEFT


@njit(cache=True)
def stay_left_kernel(state, action, next_state, params):
    """1 for the grid world's left action (3), else 0."""
    return 1.0 if action == LEFT else 0.0


class StayLeft(AdviceSignal):
    """R†(s, left) = 1, ∀s: advice to keep to the left of the grid (bad advice there)."""

    kernel = staticmethod(stay_left_kernel)


@njit(cache=True)
def column_kernel(state, params):
    """``params[0] · x + params[1]`` with x = state[0]."""
    return params[0] * state[0] + params[1]


class Column(StatePotential):
    """Φ(s) = scale · x + offset, x being the grid world's column.

    Args:
        scale: Multiplier of the column x.
        offset: Constant added to every state's potential.
    """

    kernel = staticmethod(column_kernel)

    def __init__(self, scale: float = 1.0, offset: float = 0.0):
        for name, value in (("scale", scale), ("offset", offset)):
            if not np.isfinite(value):
                raise ValueError(f"{name} must be a finite number; got {value!r}")
        self.params = np.array([scale, offset], dtype=np.float64)
