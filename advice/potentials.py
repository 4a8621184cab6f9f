"""State potentials Φ(s): the static variant's knowledge (paper, Eq. 7).

A potential is a plugin whose numba kernel ``kernel(state, params) -> float64`` gives Φ of
one run's state; :meth:`StatePotential.__call__` is its batch-first form (leading axis =
runs). Register new potentials with :data:`potentials`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from advice.registry import Registry

__all__ = [
    "StatePotential",
    "potentials",
    "CartPoleAngleSquared",
    "GridManhattanProgress",
    "ZeroPotential",
]

#: Registry of state potentials (entry-point group ``potential_advice.potentials``).
potentials = Registry("state potential", group="potential_advice.potentials")


@njit
def _batch(kernel, states, params, out):
    for r in range(states.shape[0]):
        out[r] = kernel(states[r], params)


class StatePotential:
    """Base class of state potentials.

    Subclasses set ``kernel`` to a numba function
    ``kernel(state: float64[d], params: float64[p]) -> float64`` and may set ``params``.
    The potential of a terminal state is taken as 0 by the shaping methods (so that shaping
    keeps the optimal policy of an episodic task), whatever the kernel says there.

    The protocol (see ``docs/writing-plugins.md``):

    * **kernel receives** one run's state, a row of the agent's ``(runs, d)`` float64 state
      batch, and this plugin's float64 ``params``; it must not write to them, nor keep,
      return or box them: they are borrowed views (``advice.borrowed``), valid during the call.
    * **kernel returns** one finite float64, Φ(s). It is compiled with ``@njit`` (nopython;
      ``cache=True`` is fine) and called inside the compiled loop for s and s′ of every
      transition (``static-pb``: F = γΦ(s′) − Φ(s), Eq. 7).
    * **checks**: once per experiment a call from Python must give one float, else
      :class:`advice.PluginError` names the advisor and this class; every step a NaN or
      infinity raises it too, with the run.
    * **batch form**: :meth:`__call__` gives ``(runs, d) -> (runs,)`` float64.
    * **parameters**: ``__init__``'s keyword arguments are the registry's defaults updated by
      ``make(id, **overrides)`` (an :class:`advice.Advisor`'s ``potential_params``).
    """

    kernel: Any = None
    params: np.ndarray = np.zeros(0)

    @property
    def name(self) -> str:
        """The plugin's class name, used in error messages."""
        return type(self).__name__

    def __call__(self, states) -> np.ndarray:
        """Φ of a batch of states: ``(runs, d) -> (runs,)``."""
        states = np.ascontiguousarray(states, dtype=np.float64)
        if states.ndim != 2:
            raise ValueError(
                f"potential {self.name}: expected states (runs, d); got {states.shape}"
            )
        out = np.empty(states.shape[0], dtype=np.float64)
        _batch(self.kernel, states, np.asarray(self.params, float), out)
        return out


@njit(cache=True)
def zero_potential_kernel(state, params):
    """Φ = 0."""
    return 0.0


@potentials.register("zero")
class ZeroPotential(StatePotential):
    """Φ = 0 everywhere (placeholder for methods that need no potential)."""

    kernel = staticmethod(zero_potential_kernel)


@njit(cache=True)
def manhattan_progress_kernel(state, params):
    """``params[0] * (x + y)``."""
    return params[0] * (state[0] + state[1])


@potentials.register("grid/x-plus-y-v0")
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


@njit(cache=True)
def angle_squared_kernel(state, params):
    """``−params[0] · ξ²`` with ξ = state[2]."""
    return -params[0] * state[2] * state[2]


@potentials.register("cart-pole/angle-squared-v0")
class CartPoleAngleSquared(StatePotential):
    """The cart-pole's static potential Φ(s) = −scale · ξ² (paper, variant 4: Φ ∼ −|ξ|²).

    Args:
        scale: Multiplier of ξ². Default 1.0: Φ runs from 0 upright to −(π/4)² ≈ −0.62 where
            the pole falls, against the drop penalty of 1. The paper does not give its scale.
    """

    kernel = staticmethod(angle_squared_kernel)

    def __init__(self, scale: float = 1.0):
        if not np.isfinite(scale):
            raise ValueError(f"scale must be a finite number; got {scale!r}")
        self.scale = float(scale)
        self.params = np.array([self.scale])
