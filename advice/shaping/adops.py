"""ADOPS, Action-Dependent Optimality-Preserving Shaping: the intrinsic reward, cut where it
would make an extrinsically worse action look better.

Forbes, Wang, Villalobos-Arias, Jhala & Roberts, *Action-Dependent Optimality-Preserving Reward
Shaping* (ICML 2025, arXiv 2505.12611). PBIM and GRM (:mod:`advice.shaping.pbim`,
:mod:`advice.shaping.grm`) keep the optimal policies by making the intrinsic return of every
trajectory zero; ADOPS instead lets the intrinsic return depend on the actions, and keeps the
optimal policies by querying the learner's extrinsic and intrinsic value estimates, Q_E and
Q_I: the intrinsic reward is passed on as it is, except on an action that is not
extrinsically optimal whose combined value would reach the optimal action's, where it is
lowered just enough that it does not. For the transition (s, a, s′) with a* = argmax_b
Q_E(s, b):

    F = r^I                                       if Q_E(s, a) = Q_E(s, a*),
    F = r^I − max(0, Q_T(s, a) − Q_T(s, a*) + κ)  otherwise, Q_T = Q_E + Q_I,

with κ ≥ 0 a margin (``margin``). With exact estimates the combined value of every
extrinsically suboptimal action then stays below that of an optimal one, so a policy greedy
on the shaped task is optimal on the task (``tests/test_intrinsic_invariance.py`` checks it on
small finite-horizon tasks solved exactly, with a history-dependent r^I).

The estimates, under linear features (the paper's are the two heads of a PPO critic; choices
here, as parameters, documented):

* Q_E is learnt in the advisor's Φ weights (``adv.phi``), Q_I in its Φ_0 weights
  (``adv.phi0``, which start at 0 and which ADOPS's selection does not read): two linear value
  functions beside the learner's Q, on the same features, each by TD(0) at the advisor's
  step size β, after F is computed (so F reads the estimates before this transition):
  δ_E = r + γ Q_E(s′, b) − Q_E(s, a) on the extrinsic reward r, and δ_I = x + γ Q_I(s′, b)
  − Q_I(s, a) with x = r^I (``intrinsic="raw"``, default: the intrinsic critic of an IM
  agent) or x = F (``"shaped"``: the value of what the learner is given). Nothing bootstraps
  from a terminal s′. Saved and loaded with the agent (Φ and Φ_0 are).
* ``target``: b = a′, the learner's next action (``"sarsa"``, default: the values of the
  policy followed, as a critic's), or b = argmax Q_E(s′, ·) (``"greedy"``: Q-learning's
  estimate of the optimal extrinsic values).
* The advisor's λ^Φ must be 0 (the two estimates share no traces).

The comments cite the construction by name; the paper's full text (its equation numbers) was
not reachable when this was written, only its abstract and summaries, so this is the
library's reading of ADOPS's rule, stated exactly above.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from advice.methods import ShapingMethod, methods
from advice.values import add, value

__all__ = ["make_adops", "adops_shaping", "adops_f", "TARGETS", "INTRINSICS"]

TARGETS = ("sarsa", "greedy")  #: What the estimates bootstrap on.
INTRINSICS = ("raw", "shaped")  #: What Q_I learns the value of.


@njit(cache=True, inline="always")
def _argmax(w, idx, n_actions):
    """The first action of largest Σ_j w[idx_j, ·], and that value."""
    best, best_v = 0, value(w, idx, 0)
    for b in range(1, n_actions):
        v = value(w, idx, b)
        if v > best_v:
            best, best_v = b, v
    return best, best_v


@njit(cache=True, inline="always")
def adops_f(r_i, q_e_a, q_e_best, q_t_a, q_t_best, margin):
    """ADOPS's F from the estimates at s: r^I on an extrinsically optimal action; else r^I
    lowered by how far the action's combined value Q_T = Q_E + Q_I reaches the optimal
    action's (plus the margin κ)."""
    if q_e_a >= q_e_best:  # a ∈ argmax Q_E(s, ·): the intrinsic reward as it is
        return r_i
    return r_i - max(0.0, q_t_a - q_t_best + margin)  # Q_T(s, a) kept below Q_T(s, a*)


@njit(cache=True, inline="always")
def adops_shaping(tr, phi_before, ctx, adv, signal, potential):
    """F by ADOPS's rule, then one TD(0) step of Q_E (``adv.phi``) and Q_I (``adv.phi0``).

    ``adv.params`` = (κ, target: 0 sarsa / 1 greedy, intrinsic: 0 raw / 1 shaped).
    """
    r_i = adv.c * signal(tr.s, tr.a, tr.s2, adv.signal_params)  # r^I = c R†
    q_e, q_i = adv.phi, adv.phi0
    n_actions = q_e.shape[1]
    best, q_e_best = _argmax(q_e, tr.idx, n_actions)  # a* = argmax_b Q_E(s, b)
    q_e_a = value(q_e, tr.idx, tr.a)
    q_i_a = value(q_i, tr.idx, tr.a)
    f = adops_f(r_i, q_e_a, q_e_best, q_e_a + q_i_a, q_e_best + value(q_i, tr.idx, best),
                adv.params[0])
    if tr.terminal:
        next_e = next_i = 0.0
    else:
        b = _argmax(q_e, tr.idx2, n_actions)[0] if adv.params[1] > 0.0 else tr.a2
        next_e, next_i = value(q_e, tr.idx2, b), value(q_i, tr.idx2, b)
    x = f if adv.params[2] > 0.0 else r_i
    step = adv.beta * ctx.step_scale
    add(q_e, tr.idx, tr.a, step * (tr.r + ctx.gamma * next_e - q_e_a))  # TD(0) on r: Q_E
    add(q_i, tr.idx, tr.a, step * (x + ctx.gamma * next_i - q_i_a))  # TD(0) on r^I: Q_I
    return f


def _check(advisor, gamma: float) -> None:
    if advisor.lam != 0.0:
        raise ValueError(f"ADOPS learns its estimates by TD(0): the advisor's lam must be 0; "
                         f"got {advisor.lam!r}")
    if advisor.phi_init != 0.0:
        raise ValueError("ADOPS's estimates start at 0: the advisor's phi_init must be 0; got "
                         f"{advisor.phi_init!r}")


def make_adops(margin: float = 0.0, target: str = "sarsa",
               intrinsic: str = "raw") -> ShapingMethod:
    """ADOPS with margin κ, the estimates' bootstrap ``target`` and Q_I's ``intrinsic``.

    Args:
        margin: κ ≥ 0, how far below the optimal action's combined value a suboptimal
            action's is kept.
        target: One of :data:`TARGETS`.
        intrinsic: One of :data:`INTRINSICS`.

    Raises:
        ValueError: naming the parameter.
    """
    number = isinstance(margin, (int, float, np.floating)) and not isinstance(margin, bool)
    if not (number and np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0; got {margin!r}")
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}; got {target!r}")
    if intrinsic not in INTRINSICS:
        raise ValueError(f"intrinsic must be one of {', '.join(INTRINSICS)}; got {intrinsic!r}")
    params = np.array([float(margin), float(target == "greedy"), float(intrinsic == "shaped")])
    return ShapingMethod(
        "adops",
        shaping=adops_shaping,
        label="ADOPS",
        description="ADOPS: the intrinsic reward, cut where it would lift an extrinsically "
        "worse action (Forbes et al. 2025).",
        needs_signal=True,
        learns_phi=True,
        check=_check,
        parameters=lambda advisor: params.copy(),
    )


methods.register("adops", make_adops)
