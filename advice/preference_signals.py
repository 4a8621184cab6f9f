"""Signals of the advisor studies: one behaviour each, their weighted sum, sparse advice.

The paper's discussion asks how to express several encouraged behaviours with preferences
c_1 < … < c_k: as *one* reward Σ c_i R†_i with one Φ, or as one advisor (one Φ_i) per signal.
These signals are the components (``experiments.preferences``):

* ``grid/right-v0``: R†(s, right) = 1; ``grid/down-v0``: R†(s, down) = 1 (actions of
  :class:`envs.grid_world.GridWorldEnv`: 1 = right, 2 = down). Their sum is the paper's
  ``grid/right-down-v0``.
* ``grid/moves-v0``, the weaker third: R†(s, a, s') = 1 when the move changes the cell (it
  does not run into the border), 0 otherwise; it depends on the next state.
* ``cart-pole/centre-v0``: R†(s, a) = 1 when the push is towards the track's centre (left,
  action 0, when x > 0; right, action 1, when x < 0), 0 at x = 0; a companion of the paper's
  ``cart-pole/lean-v0``.
* ``sum``: Σ_i w_i R†_i(s, a, s') of given component signals, compiled into one kernel.
* ``grid/cells-v0``: sparse advice for the ν sweep (``experiments.sparse_advice``):
  R†(s, a, s') = 1 when the move enters one of a few listed cells, 0 everywhere else.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from advice.signals import AdviceSignal, signals

__all__ = [
    "CartPoleCentre",
    "GridCells",
    "GridDown",
    "GridMoves",
    "GridRight",
    "SumSignal",
    "sum_kernel",
]


@njit(cache=True)
def right_kernel(state, action, next_state, params):
    """1 for the grid world's right action (1), else 0."""
    return 1.0 if action == 1 else 0.0


@njit(cache=True)
def down_kernel(state, action, next_state, params):
    """1 for the grid world's down action (2), else 0."""
    return 1.0 if action == 2 else 0.0


@njit(cache=True)
def moves_kernel(state, action, next_state, params):
    """1 when the cell changes (s' ≠ s), else 0."""
    return 1.0 if state[0] != next_state[0] or state[1] != next_state[1] else 0.0


@njit(cache=True)
def centre_kernel(state, action, next_state, params):
    """1 when the push (0 left, 1 right) is towards x = 0 (x = state[0]), else 0."""
    x = state[0]
    return 1.0 if (x > 0.0 and action == 0) or (x < 0.0 and action == 1) else 0.0


@njit(cache=True)
def cells_kernel(state, action, next_state, params):
    """1 when s' is one of the cells ``params`` = (x_1, y_1, x_2, y_2, ...) and s' ≠ s."""
    if state[0] == next_state[0] and state[1] == next_state[1]:
        return 0.0
    for k in range(params.shape[0] // 2):
        if next_state[0] == params[2 * k] and next_state[1] == params[2 * k + 1]:
            return 1.0
    return 0.0


@signals.register("grid/right-v0")
class GridRight(AdviceSignal):
    """Encourage moving right: R†(s, right) = 1, ∀s (grid world action 1)."""

    kernel = staticmethod(right_kernel)


@signals.register("grid/down-v0")
class GridDown(AdviceSignal):
    """Encourage moving down: R†(s, down) = 1, ∀s (grid world action 2)."""

    kernel = staticmethod(down_kernel)


@signals.register("grid/moves-v0")
class GridMoves(AdviceSignal):
    """Encourage moves that change the cell: R†(s, a, s') = 1 if s' ≠ s (not into the border)."""

    kernel = staticmethod(moves_kernel)
    uses_next_state = True


@signals.register("cart-pole/centre-v0")
class CartPoleCentre(AdviceSignal):
    """Encourage pushing towards the track's centre: R†(s, a) = 1 if a pushes towards x = 0.

    Left (action 0) when x > 0, right (action 1) when x < 0; 0 at x = 0. State layout of
    :class:`envs.cart_pole.CartPoleEnv`: (x, ẋ, ξ, ξ̇).
    """

    kernel = staticmethod(centre_kernel)


@signals.register("grid/cells-v0")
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


_PAIRS: dict[tuple, object] = {}


def _pair_kernel(kernel_a, kernel_b, n_a: int):
    """Compile w_a R†_a + w_b R†_b; ``params`` = (w_a, w_b, params_a (n_a), params_b).

    Memoised, so sums of the same signals share one kernel (and one compiled learning loop).
    """
    key = (kernel_a, kernel_b, n_a)
    if key not in _PAIRS:

        @njit
        def kernel(state, action, next_state, params):
            a = kernel_a(state, action, next_state, params[2:2 + n_a])
            b = kernel_b(state, action, next_state, params[2 + n_a:])
            return params[0] * a + params[1] * b

        _PAIRS[key] = kernel
    return _PAIRS[key]


def sum_kernel(kernels: Sequence, params: Sequence[np.ndarray], weights: Sequence[float]):
    """One compiled kernel for Σ_i w_i R†_i, and its parameter vector.

    The components are folded pairwise: ((R†_1 ⊕ R†_2) ⊕ R†_3) ⊕ …, each fold a numba
    function calling the two it joins, so the sum runs inside the compiled learning loop
    like any other signal.

    Returns:
        ``(kernel, params)``.
    """
    kernel = kernels[0]
    acc = np.asarray(params[0], dtype=np.float64)
    acc_weight = float(weights[0])
    if len(kernels) == 1:
        kernel = _pair_kernel(kernel, kernels[0], acc.size)
        return kernel, np.concatenate([[acc_weight, 0.0], acc, acc])
    for k, p, w in zip(kernels[1:], params[1:], weights[1:], strict=True):
        p = np.asarray(p, dtype=np.float64)
        kernel = _pair_kernel(kernel, k, acc.size)
        acc = np.concatenate([[acc_weight, float(w)], acc, p])
        acc_weight = 1.0
    return kernel, acc


@signals.register("sum")
class SumSignal(AdviceSignal):
    """A weighted sum of signals in one kernel: R†(s, a, s') = Σ_i w_i R†_i(s, a, s').

    The "one reward function Σ c_i R†_i with one Φ" form of several preferences (paper,
    Discussion); give the advisor ``c = 1`` and the preferences as ``weights``.

    Args:
        components: Signal ids or :class:`AdviceSignal` objects (at least one).
        weights: One weight w_i per component (default: all 1).
    """

    def __init__(self, components: Sequence = (), weights: Sequence[float] | None = None):
        comps = [signals.make(c) if isinstance(c, str) else c for c in components]
        if not comps:
            raise ValueError(
                "components must name at least one signal; known: " + ", ".join(signals.ids())
            )
        for k, c in enumerate(comps):
            if not isinstance(c, AdviceSignal) or c.kernel is None:
                raise TypeError(f"components[{k}] must be a signal id or AdviceSignal; got {c!r}")
        weights = [1.0] * len(comps) if weights is None else [float(w) for w in weights]
        if len(weights) != len(comps):
            raise ValueError(
                f"weights must give one weight per component ({len(comps)}); got {len(weights)}"
            )
        if not all(np.isfinite(weights)):
            raise ValueError(f"weights must be finite numbers; got {weights!r}")
        self.components = tuple(comps)
        self.weights = tuple(weights)
        self.uses_next_state = any(c.uses_next_state for c in comps)
        self.kernel, self.params = sum_kernel(
            [c.kernel for c in comps], [c.params for c in comps], weights
        )

    @property
    def name(self) -> str:
        """``SumSignal(w_1·Name_1 + …)``, for messages."""
        terms = " + ".join(f"{w:g}·{c.name}" for w, c in zip(self.weights, self.components,
                                                                strict=True))
        return f"SumSignal({terms})"
