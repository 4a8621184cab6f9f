"""The cart-pole's plugins: its advice signals, its static potential and its tiling (paper,
"Cart-Pole").

They live beside :mod:`envs.cart_pole`, whose actions (``PUSH_LEFT``, ``PUSH_RIGHT``) and
state layout (``X``, ``XI``, ...: x, ẋ, ξ, ξ̇) they read, and the signals and the potential
are registered by id through the entry points the distribution declares (``pyproject.toml``;
:mod:`advice.domain_plugins`): this module is imported when one of them is first made:

* ``cart-pole/lean-v0``: the paper's advice, push the way the pole leans;
* ``cart-pole/centre-v0``: push towards the track's centre (the preference study's second
  signal, :mod:`experiments.studies.preferences`);
* ``cart-pole/angle-squared-v0``: the static potential Φ(s) = −scale · ξ² (variant 4);
* :func:`cart_pole_tiling`: the paper's "10 tilings of 10×10" over cart-pole variables, a
  :func:`advice.tile_coding.tile_coding` of the env's state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numba import njit

from advice.features import FeatureKernel
from advice.potentials import StatePotential, scaled_formula
from advice.signals import AdviceSignal
from advice.tile_coding import tile_coding
from envs.cart_pole import PUSH_LEFT, PUSH_RIGHT, VARIABLES, XI, X

__all__ = [
    "CART_POLE_RANGES",
    "CART_POLE_VARIABLES",
    "CartPoleAngleSquared",
    "CartPoleCentre",
    "CartPoleLean",
    "cart_pole_tiling",
]


# ----------------------------------------------------------------------------- signals


@njit(cache=True)
def lean_kernel(state, action, next_state, params):
    """1 when the push is the way the pole leans (ξ = state[XI]), else 0."""
    xi = state[XI]
    return 1.0 if (xi > 0.0 and action == PUSH_RIGHT) or (
        xi < 0.0 and action == PUSH_LEFT) else 0.0


@njit(cache=True)
def centre_kernel(state, action, next_state, params):
    """1 when the push is towards x = 0 (x = state[X]), else 0."""
    x = state[X]
    return 1.0 if (x > 0.0 and action == PUSH_LEFT) or (x < 0.0 and action == PUSH_RIGHT) \
        else 0.0


class CartPoleLean(AdviceSignal):
    """The cart-pole advice (paper, "Cart-Pole"): R†(s, a) = c · o(s, a).

    o(s, a) = 1 when the cart is pushed the way the pole leans: right when ξ > 0 (the pole
    leans towards +x), left when ξ < 0; 0 otherwise, upright included.
    """

    kernel = staticmethod(lean_kernel)


class CartPoleCentre(AdviceSignal):
    """Encourage pushing towards the track's centre: R†(s, a) = 1 if a pushes towards x = 0.

    Left when x > 0, right when x < 0; 0 at x = 0.
    """

    kernel = staticmethod(centre_kernel)


# ----------------------------------------------------------------------------- potential


@njit(cache=True)
def angle_squared_kernel(state, params):
    """``−params[0] · ξ²`` with ξ = state[XI]."""
    return -params[0] * state[XI] * state[XI]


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
        self.formula = scaled_formula(-self.scale, "ξ²")


# ----------------------------------------------------------------------------- tiling

#: The cart-pole state variables, in the order of :class:`envs.cart_pole.CartPoleEnv`'s state.
CART_POLE_VARIABLES = VARIABLES

#: Default tiled ranges of the cart-pole variables (m, m/s, rad, rad/s); see
#: :func:`cart_pole_tiling` for why.
CART_POLE_RANGES = {
    "x": (-4.0, 4.0),
    "x_dot": (-3.0, 3.0),
    "xi": (-math.pi / 4, math.pi / 4),
    "xi_dot": (-3.0, 3.0),
}


def cart_pole_tiling(
    variables: Sequence[str] | str = ("xi", "xi_dot"),
    n_tilings: int = 10,
    tiles_per_dim: int = 10,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    hash_size: int | None = None,
    offsets: str = "asymmetric",
) -> FeatureKernel:
    """The paper's "10 tilings of 10×10" over cart-pole variables.

    The paper does not say which two variables; the default tiles the pole's angle and
    angular velocity, the variables its advice and static potential speak about.
    ``variables="all"`` tiles all four (10 tilings of 10^4, 146410 features unhashed).

    Default ranges (:data:`CART_POLE_RANGES`), checked by simulating
    :class:`envs.cart_pole.CartPoleEnv` with its default constants from the start state:

    * ``x`` in [−4, 4] m: the track.
    * ``x_dot`` in [−3, 3] m/s: a constant push reaches 3.1 m/s when the pole falls (step 17);
      under a lean-following policy with 30 % random actions 99 % of states have
      |ẋ| < 2.6 m/s.
    * ``xi`` in [−π/4, π/4] rad: where the pole has not fallen.
    * ``xi_dot`` in [−3, 3] rad/s: from ξ = 0 the pole is caught by pushing against it up to
      ξ̇ ≈ 3 rad/s and falls from 3.5; faster states share the edge tiles, which clipping gives
      them. (Random actions reach 4.8 rad/s just before a drop; 99 % stay within 3.9.)

    Args:
        variables: Names from :data:`CART_POLE_VARIABLES`, in tiling order, or ``"all"``.
        n_tilings: Number of tilings.
        tiles_per_dim: Tiles across each variable's range.
        ranges: Replacement ``(low, high)`` for some variables, by name.
        hash_size: As in :func:`advice.tile_coding.tile_coding`.
        offsets: As in :func:`advice.tile_coding.tile_coding`.
    """
    if isinstance(variables, str):
        if variables != "all":
            raise ValueError(
                f"variables must be 'all' or a sequence of names from {CART_POLE_VARIABLES}; "
                f"got {variables!r}"
            )
        variables = CART_POLE_VARIABLES
    variables = tuple(variables)
    unknown = [v for v in variables if v not in CART_POLE_VARIABLES]
    if not variables or unknown:
        raise ValueError(
            f"variables must be a non-empty sequence of names from {CART_POLE_VARIABLES}; "
            f"got {variables!r}"
        )
    bounds = dict(CART_POLE_RANGES)
    for name, value in (ranges or {}).items():
        if name not in CART_POLE_VARIABLES:
            raise ValueError(
                f"ranges keys must be names from {CART_POLE_VARIABLES}; got {name!r}"
            )
        if np.shape(value) != (2,):
            raise ValueError(f"ranges[{name!r}] must be a (low, high) pair; got {value!r}")
        bounds[name] = (float(value[0]), float(value[1]))
    low = [bounds[v][0] for v in CART_POLE_VARIABLES]
    high = [bounds[v][1] for v in CART_POLE_VARIABLES]
    dims = [CART_POLE_VARIABLES.index(v) for v in variables]
    return tile_coding(low, high, n_tilings, tiles_per_dim, dims, hash_size, offsets)
