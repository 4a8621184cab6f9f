"""Sarsa(λ): the paper's learner (Eqs. 4-6), on the behaviour's next action.

δ = r + F + γ Q(s', a') − Q(s, a) and Q ← Q + α δ e (Eq. 4-5, with the shaping F of Eq. 6 added
to the reward), through replacing or accumulating traces when λ > 0 (Sutton & Barto 2018,
§12.7). At a terminal s' nothing bootstraps.
"""

from __future__ import annotations

from numba import njit

from advice.learners.learner import Learner
from advice.values import learn, value

__all__ = ["SARSA", "sarsa_target", "sarsa_update", "td_update"]


@njit(cache=True, inline="always")
def sarsa_target(row, a2, terminal, ctx, view):
    """On-policy: bootstrap on the behaviour's next action a'."""
    return a2


@njit(cache=True, inline="always")
def td_update(step, reward, f, alpha, ctx, view):
    """δ = r + F + γ Q(s', b) − Q(s, a) (Eq. 5 on R + F, Eq. 6), Q ← Q + α δ e (Eq. 4)."""
    q_sa = value(view.q, step.idx, step.a)
    q_next = 0.0 if step.terminal else value(view.q, step.idx2, step.a2)
    delta = reward + f + ctx.gamma * q_next - q_sa  # Eq. 5 on R + F (Eq. 6)
    # Eq. 4, through Sarsa(λ) traces when λ > 0
    learn(view.q, view.trace, view.trace_list, view.trace_count, step.idx, step.a,
          ctx.gamma * view.lam, ctx.replacing, ctx.trace_threshold,
          alpha * ctx.step_scale * delta)
    return delta


@njit(cache=True, inline="always")
def sarsa_update(step, reward, f, a2, alpha, ctx, view):
    """Sarsa(λ)'s update (:func:`td_update`); its traces are never cut."""
    return td_update(step, reward, f, alpha, ctx, view), False


SARSA = Learner(
    "sarsa", target=sarsa_target, update=sarsa_update, label="Sarsa(λ)",
    description="On-policy TD on the next action taken (the paper's learner, Eqs. 4-6).",
)
