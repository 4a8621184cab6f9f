"""The grid world's plugins: its advice signals and its static potential (paper, "Grid-World").

They live beside :mod:`envs.grid_world`, whose actions (``UP``, ``RIGHT``, ``DOWN``, ``LEFT``)
and observations (``(x, y)``, column then row, ``(0, 0)`` the top-left start) they speak
about, and are registered by id through the entry points the distribution declares
(``pyproject.toml``; :mod:`advice.domain_plugins`), each module imported when one of its ids
is first made:

* ``grid/right-down-v0``: the paper's advice, R†(s, right) = R†(s, down) = 1;
* ``grid/left-up-v0``: its mirror, bad advice for the invariance study;
* ``grid/right-v0``, ``grid/down-v0`` and the weaker ``grid/moves-v0`` (the move changes the
  cell): the preference study's signals (:mod:`experiments.studies.preferences`), whose sum is
  the paper's;
* ``grid/cells-v0``: sparse advice for the ν sweep, 1 for entering one of a few cells;
* ``grid/x-plus-y-v0``: the static potential Φ(x, y) = scale · (x + y) (paper, footnote 6).

Every signal is unscaled: the advisor multiplies it by its ``c``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from advice.potentials import StatePotential, scaled_formula
from advice.signals import AdviceSignal
from envs.grid_world import DOWN, LEFT, RIGHT, UP

__all__ = [
    "GridCells",
    "GridDown",
    "GridLeftUp",
    "GridManhattanProgress",
    "GridMoves",
    "GridRight",
    "GridRightDown",
]


# ----------------------------------------------------------------------------- signals


@njit(cache=True)
def right_down_kernel(state, action, next_state, params):
    """1 for the grid world's right and down actions, else 0."""
    return 1.0 if action == RIGHT or action == DOWN else 0.0


@njit(cache=True)
def left_up_kernel(state, action, next_state, params):
    """1 for the grid world's left and up actions, else 0."""
    return 1.0 if action == LEFT or action == UP else 0.0


@njit(cache=True)
def right_kernel(state, action, next_state, params):
    """1 for the grid world's right action, else 0."""
    return 1.0 if action == RIGHT else 0.0


@njit(cache=True)
def down_kernel(state, action, next_state, params):
    """1 for the grid world's down action, else 0."""
    return 1.0 if action == DOWN else 0.0


@njit(cache=True)
def moves_kernel(state, action, next_state, params):
    """1 when the cell changes (s' ≠ s), else 0."""
    return 1.0 if state[0] != next_state[0] or state[1] != next_state[1] else 0.0


@njit(cache=True)
def cells_kernel(state, action, next_state, params):
    """1 when s' is one of the cells ``params`` = (x_1, y_1, x_2, y_2, ...) and s' ≠ s."""
    if state[0] == next_state[0] and state[1] == next_state[1]:
        return 0.0
    for k in range(params.shape[0] // 2):
        if next_state[0] == params[2 * k] and next_state[1] == params[2 * k + 1]:
            return 1.0
    return 0.0


class GridRightDown(AdviceSignal):
    """The grid world's advice (paper, "Grid-World"): R†(s, right) = R†(s, down) = c, ∀s."""

    kernel = staticmethod(right_down_kernel)


class GridLeftUp(AdviceSignal):
    """Bad advice on the grid world: R†(s, left) = R†(s, up) = c, ∀s, away from the goal.

    The mirror of ``grid/right-down-v0`` (for the invariance study, ``advice reproduce
    invariance-grid``); walking into the top-left corner pays it forever.
    """

    kernel = staticmethod(left_up_kernel)


class GridRight(AdviceSignal):
    """Encourage moving right: R†(s, right) = 1, ∀s."""

    kernel = staticmethod(right_kernel)


class GridDown(AdviceSignal):
    """Encourage moving down: R†(s, down) = 1, ∀s."""

    kernel = staticmethod(down_kernel)


class GridMoves(AdviceSignal):
    """Encourage moves that change the cell: R†(s, a, s') = 1 if s' ≠ s (not into the border)."""

    kernel = staticmethod(moves_kernel)
    uses_next_state = True


class GridCells(AdviceSignal):
    """Sparse advice: R†(s, a, s') = 1 when the move enters one of ``cells``, else 0.

    A move that stays in place (into the border) never scores, so sitting in an advised cell
    earns nothing.

    Args:
        cells: ``(x, y)`` cells (0-based column, row, as the grid world's observations).
    """

    kernel = staticmethod(cells_kernel)
    uses_next_state = True

    def __init__(self, cells: Sequence[Sequence[int]] = ((4, 4),)):
        arr = np.asarray(cells, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
            raise ValueError(
                f"cells must be a non-empty list of (x, y) cells; got shape {arr.shape}"
            )
        self.cells = tuple(tuple(int(v) for v in c) for c in arr)
        self.params = arr.reshape(-1)


# ----------------------------------------------------------------------------- potential


@njit(cache=True)
def manhattan_progress_kernel(state, params):
    """``params[0] * (x + y)``."""
    return params[0] * (state[0] + state[1])


class GridManhattanProgress(StatePotential):
    """The grid world's static potential Φ(x, y) = scale · (x + y) (paper, footnote 6).

    Args:
        scale: Multiplier of ``x + y``. Default 1/38 = 1/(2(20 − 1)): on the paper's 20 × 20
            grid Φ then runs from 0 at the start to 1 at the goal, the goal reward, close to
            the true values γ^distance. Static PB shaping is equivalent to initialising Q with
            Φ (Wiewiora 2003); the paper's unscaled Φ = x + y (``scale=1``) is an initial
            optimism of up to 38 times the goal reward, which the agent must unlearn: it
            starts fast and then gets slower (see the README).
    """

    kernel = staticmethod(manhattan_progress_kernel)

    def __init__(self, scale: float = 1.0 / 38.0):
        if not np.isfinite(scale):
            raise ValueError(f"scale must be a finite number; got {scale!r}")
        self.scale = float(scale)
        self.params = np.array([self.scale])
        self.formula = scaled_formula(self.scale, "x + y")
