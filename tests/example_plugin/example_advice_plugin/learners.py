"""A learner plugin: double Q-learning (van Hasselt 2010), tabular form, λ = 0.

Two tables: the member's Q (``view.q``, Q_A, which the agent acts on with its advisors'
biases) and its secondary weights (``view.aux``, Q_B). At every transition a fair coin from
the run's stream picks the table that learns:

* A: a* = argmax_b Q_A(s', b), δ = r + F + γ Q_B(s', a*) − Q_A(s, a), Q_A(s, a) += α δ;
* B: b* = argmax_b Q_B(s', b), δ = r + F + γ Q_A(s', b*) − Q_B(s, a), Q_B(s, a) += α δ.

Choices the paper leaves open, made here: the agent acts on Q_A alone (not on Q_A + Q_B), ties
in the argmax go to the first action, and the advisors' methods see the behaviour's a′.
"""

from numba import njit

from advice import Learner
from advice.rng import uniform
from advice.values import add, value


@njit(cache=True, inline="always")
def _first_argmax(w, idx):
    best, top = 0, value(w, idx, 0)
    for b in range(1, w.shape[1]):
        v = value(w, idx, b)
        if v > top:
            best, top = b, v
    return best


@njit(cache=True, inline="always")
def on_policy_target(row, a2, terminal, ctx, view):
    return a2


@njit(cache=True, inline="always")
def double_q_update(tr, reward, f, a2, alpha, ctx, view):
    """One of the two tables learns, the other evaluates its greedy action."""
    learns, other = (view.q, view.aux) if uniform(ctx.rng) < 0.5 else (view.aux, view.q)
    q_next = 0.0
    if not tr.terminal:
        q_next = value(other, tr.idx2, _first_argmax(learns, tr.idx2))
    delta = reward + f + ctx.gamma * q_next - value(learns, tr.idx, tr.a)
    add(learns, tr.idx, tr.a, alpha * ctx.step_scale * delta)
    return delta, False


def double_q_learning():
    """Double Q-learning (van Hasselt 2010), λ = 0."""
    return Learner("example/double-q-v0", target=on_policy_target, update=double_q_update,
                   label="Double Q-learning", off_policy=True,
                   description="Two tables, a coin picks which learns (van Hasselt 2010).")
