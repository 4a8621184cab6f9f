"""Shaping methods: how an advisor's knowledge becomes a shaping reward F and an action bias.

The paper's five variants (Harutyunyan et al. 2015, "Cart-Pole", variants 1-5) are the
built-in plugins. A method is data: its ``code`` selects the branch of the compiled step in
:mod:`advice.kernels`, the rest says what it needs. Per transition ``(s, a, s', a')`` with
``t`` the time of the visit, and Φ(terminal, ·) = 0:

==================  =========================================  ==========================
id                  shaping F                                   action bias
==================  =========================================  ==========================
``base``            0                                           none
``non-pb-advice``   c·R†(s, a, s')                              none
``myopic-pb``       γ Φ(s', a') − Φ(s, a), Φ = c·R† (Eq. 8)     + Φ(s, ·)  (Wiewiora 2003)
``static-pb``       γ Φ(s') − Φ(s)  (Eq. 7)                     none (Φ(s) is per state)
``dynamic-pb-vf``   γ Φ_{t+1}(s', a') − Φ_t(s, a) (Eq. 13),     + Φ_0(s, ·) (Eq. 18)
                    Φ learning on −c·R† (Eqs. 10-12)
``corrected-dpba``  as ``dynamic-pb-vf``                        + Φ_t(s, ·)  (Behboudian
                                                                et al. 2020)
``pies``            0 (Q on the true reward; Φ learns as        − ξ_t Φ_t(s, ·), ξ_t from 1
                    ``dynamic-pb-vf``)                          to 0 over E episodes
``look-back``       Φ(s, a) − Φ(s_prev, a_prev)/γ, Φ = c·R†     + Φ(s, ·)  (Wiewiora 2003)
==================  =========================================  ==========================

The paper's Eq. 18 rests on Eq. 17, which Behboudian, Satsangi, Taylor, Harutyunyan & Bowling
(2020, "Useful Policy Invariant Shaping from Arbitrary Advice") show to be flawed: the shaped Q
tends to Q^π − Φ_t with the potential at the time of each visit, not Q^π − Φ_0. Their corrected
selection acts on Q + Φ_t; their PIES learns Q on the true reward and anneals the advice.
"""

from __future__ import annotations

from dataclasses import dataclass

from advice.registry import Registry

__all__ = [
    "ShapingMethod",
    "methods",
    "BASE",
    "NON_PB",
    "MYOPIC_PB",
    "STATIC_PB",
    "DYNAMIC_PB_VF",
    "CORRECTED_DPBA",
    "PIES",
    "LOOK_BACK",
]

#: Branch codes of the compiled step (advice.kernels).
BASE, NON_PB, MYOPIC_PB, STATIC_PB, DYNAMIC_PB_VF = 0, 1, 2, 3, 4
CORRECTED_DPBA, PIES, LOOK_BACK = 5, 6, 7

#: Registry of shaping methods (entry-point group ``potential_advice.methods``).
methods = Registry("shaping method", group="potential_advice.methods")


@dataclass(frozen=True)
class ShapingMethod:
    """What a shaping method is to the compiled step.

    A method is data, not code: the shaping rule of each ``code`` is a branch of
    :func:`advice.kernels.transition`. A method plugin (entry-point group
    ``potential_advice.methods``) is a factory returning a ``ShapingMethod`` with one of the
    existing codes (``BASE`` … ``LOOK_BACK``) and its own id and description; a new shaping
    rule needs a new branch in :mod:`advice.kernels`. The flags must agree with the code's
    branch (e.g. ``learns_phi`` for the dynamic codes): the advisor reads them to ask for a
    signal or a potential and to keep a Φ.

    Attributes:
        id: Registry id.
        code: Branch of the compiled step.
        needs_signal: Reads the advisor's signal R†.
        needs_potential: Reads the advisor's state potential Φ(s).
        learns_phi: Keeps and updates its own Φ value function.
        signal_as_potential: Evaluates R†(s, a) as a state-action potential, so the signal must
            not depend on the next state.
        description: One line for listings.
    """

    id: str
    code: int
    needs_signal: bool
    needs_potential: bool
    learns_phi: bool
    signal_as_potential: bool
    description: str


def _builtin(id, code, signal, potential, learns, as_potential, description):
    method = ShapingMethod(id, code, signal, potential, learns, as_potential, description)
    methods.register(id, lambda _m=method: _m)
    return method


_builtin("base", BASE, False, False, False, False, "No shaping, F = 0 (variant 1).")
_builtin(
    "non-pb-advice", NON_PB, True, False, False, False,
    "Advice added to the reward, F = c R† (variant 2; not policy invariant).",
)
_builtin(
    "myopic-pb", MYOPIC_PB, True, False, False, True,
    "Look-ahead advice with Φ = c R† (variant 3, Eq. 8) and biased greedy selection.",
)
_builtin(
    "static-pb", STATIC_PB, False, True, False, False,
    "Potential-based shaping with a state potential, F = γΦ(s') − Φ(s) (variant 4, Eq. 7).",
)
_builtin(
    "dynamic-pb-vf", DYNAMIC_PB_VF, True, False, True, False,
    "Dynamic PB value-function advice: Φ learns on −c R†, F by Eq. 13 (variant 5).",
)
_builtin(
    "corrected-dpba", CORRECTED_DPBA, True, False, True, False,
    "Dynamic PB VF advice acting on Q + Φ_t, the current potential (Behboudian et al. 2020).",
)
_builtin(
    "pies", PIES, True, False, True, False,
    "PIES: Q on the true reward, acting on Q − ξ_t Φ, ξ_t 1 → 0 (Behboudian et al. 2020).",
)
_builtin(
    "look-back", LOOK_BACK, True, False, False, True,
    "Look-back advice F = Φ(s, a) − Φ(s_prev, a_prev)/γ, Φ = c R† (Wiewiora et al. 2003).",
)
