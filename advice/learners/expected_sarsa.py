"""Expected Sarsa: bootstrap on the expectation of Q(s', ·) under the ε-greedy policy.

δ = r + F + γ Σ_b π(b | s') Q(s', b) − Q(s, a) (van Seijen et al. 2009; Sutton & Barto 2018,
§6.6), π ε-greedy on the member's own Q at the episode's ε (ties among the maxima share the
greedy mass equally); Eq. 6's shaping F on the reward. Choice left open by the literature,
made here: π is greedy on Q_m alone, not on Q_m plus the advisors' biases. With λ > 0 the
traces are Sarsa(λ)'s (never cut). The advisors' methods see the behaviour's a'.
"""

from __future__ import annotations

from numba import njit

from advice.learners.learner import Learner
from advice.learners.sarsa import sarsa_target
from advice.values import learn, value

__all__ = ["EXPECTED_SARSA", "expected_value", "expected_update"]


@njit(cache=True, inline="always")
def expected_value(q, idx, epsilon):
    """Σ_b π(b) Q(s, b) for π ε-greedy on Q(s, ·) (features ``idx``)."""
    n_actions = q.shape[1]
    best = value(q, idx, 0)
    total = 0.0
    for b in range(n_actions):
        v = value(q, idx, b)
        total += v
        best = max(best, v)
    # the maxima share 1 − ε, all of them worth ``best``; ε spreads uniformly
    return (1.0 - epsilon) * best + epsilon * total / n_actions


@njit(cache=True, inline="always")
def expected_update(step, reward, f, a2, alpha, ctx, view):
    """δ = r + F + γ E_π[Q(s', ·)] − Q(s, a); Q ← Q + α δ e (Eq. 4 with Expected Sarsa's
    target)."""
    q_sa = value(view.q, step.idx, step.a)
    q_next = 0.0 if step.terminal else expected_value(view.q, step.idx2, ctx.epsilon)
    delta = reward + f + ctx.gamma * q_next - q_sa  # Eq. 5's target replaced by E_π
    learn(view.q, view.trace, view.trace_list, view.trace_count, step.idx, step.a,
          ctx.gamma * view.lam, ctx.replacing, ctx.trace_threshold,
          alpha * ctx.step_scale * delta)
    return delta, False


EXPECTED_SARSA = Learner(
    "expected-sarsa", target=sarsa_target, update=expected_update, label="Expected Sarsa",
    description="TD on the expected next value under the ε-greedy policy on Q.",
)
