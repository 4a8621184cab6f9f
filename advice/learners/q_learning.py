"""Q-learning and Watkins's Q(λ): each member bootstraps on its own greedy action.

b = a*_m, member m's greedy action at s' on its decision values (Q_m plus its advisors'
biases), a' itself when a' is one of them, else the first; δ = r + F + γ Q_m(s', b) − Q_m(s, a)
(Eq. 5 with the member's own greedy action; Eq. 6's shaping on the reward). With λ > 0 the
traces are Watkins's (Sutton & Barto 2018, §12.10): cut when the behaviour's a' is not greedy
for the member. With a bias, shaping and Φ see b: the look-ahead advice of Wiewiora, Cottrell &
Elkan (2003) for Q-learning.
"""

from __future__ import annotations

from numba import njit

from advice.learners.learner import Learner
from advice.learners.sarsa import td_update
from advice.values import reset_traces

__all__ = ["Q_LEARNING", "greedy_target", "watkins_update"]


@njit(cache=True, inline="always")
def greedy_target(row, a2, terminal, ctx, view):
    """a*_m: ``a2`` if it is greedy on ``row``, else the first maximum (a2 when terminal)."""
    if terminal:
        return a2
    best = 0
    for b in range(1, row.shape[0]):
        if row[b] > row[best]:
            best = b
    return a2 if row[a2] == row[best] else best


@njit(cache=True, inline="always")
def watkins_update(step, reward, f, a2, alpha, ctx, view):
    """Q-learning's update (``td_update`` on b = a*), then Watkins's cut when b ≠ a'."""
    delta = td_update(step, reward, f, alpha, ctx, view)
    cut = step.a2 != a2
    if cut and view.trace_count[0] > 0:
        reset_traces(view.trace, view.trace_list, view.trace_count)
    return delta, cut


Q_LEARNING = Learner(
    "q-learning", target=greedy_target, update=watkins_update, label="Q-learning / Q(λ)",
    description="Off-policy TD on the member's own greedy action; Watkins's traces cut.",
    off_policy=True,
)
