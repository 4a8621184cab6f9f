"""The advice of Behboudian et al.'s (2020) counterexample (:mod:`envs.counterexample`), as
signal plugins: ``counterexample/bad-v0`` and ``counterexample/good-v0`` (entry points the
distribution declares, :mod:`advice.domain_plugins`; loaded on first use).

R†(s, a, s') = 1 on a listed set of transitions between cells, 0 on every other. A transition
is identified by its cells, (state, next_state): the action is implied by them (each listed
pair is one move between neighbouring cells), and a blocked move, which leaves the agent in
place, is never a listed transition and scores 0. Cells are written here in the paper's
1-based (row, column) notation; states are the environment's 0-based ``(row, col)``
observations, cell (r, c) being observation (r − 1, c − 1).

* ``counterexample/bad-v0``: (1, 1) → (2, 1), (2, 1) → (2, 2), (2, 2) → (2, 1). It pays the
  loop (2, 1) ⇄ (2, 2), worth Σ_k γ^k = 1 / (1 − γ) ≈ 1.43 with γ = 0.3 against the task's
  optimal return γ = 0.3 from the start.
* ``counterexample/good-v0``: (2, 1) → (1, 1), (1, 1) → (1, 2), (2, 2) → (2, 1): the way to
  the goal.

Both depend on the next state (``uses_next_state``), so they suit ``dynamic-pb-vf`` and
``non-pb-advice``, not ``myopic-pb``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from advice.signals import AdviceSignal

__all__ = ["CellTransitionSignal", "CounterexampleBad", "CounterexampleGood"]


@njit(cache=True)
def cell_transition_kernel(state, action, next_state, params):
    """1 if (state, next_state) is one of the pairs in ``params`` (r, c, r', c' each), else 0."""
    for k in range(params.shape[0] // 4):
        j = 4 * k
        if (
            state[0] == params[j]
            and state[1] == params[j + 1]
            and next_state[0] == params[j + 2]
            and next_state[1] == params[j + 3]
        ):
            return 1.0
    return 0.0


class CellTransitionSignal(AdviceSignal):
    """R† = 1 on listed cell-to-cell transitions of a grid, 0 elsewhere.

    Args:
        transitions: Pairs of cells ``((r, c), (r', c'))`` in the paper's 1-based notation; the
            signal compares them with 0-based ``(row, col)`` states.
    """

    kernel = staticmethod(cell_transition_kernel)
    uses_next_state = True
    transitions: tuple = ()

    def __init__(self, transitions=None):
        if transitions is None:
            transitions = self.transitions
        pairs = np.asarray(transitions, dtype=np.float64)
        if pairs.ndim != 3 or pairs.shape[1:] != (2, 2):
            raise ValueError(
                f"transitions must be pairs of cells ((r, c), (r', c')); got shape {pairs.shape}"
            )
        self.transitions = tuple(tuple(map(tuple, p.astype(int).tolist())) for p in pairs)
        self.params = (pairs - 1.0).reshape(-1)


class CounterexampleBad(CellTransitionSignal):
    """Behboudian et al.'s bad advice: (1,1)→(2,1), (2,1)→(2,2), (2,2)→(2,1) (a rewarded loop)."""

    transitions = (((1, 1), (2, 1)), ((2, 1), (2, 2)), ((2, 2), (2, 1)))


class CounterexampleGood(CellTransitionSignal):
    """Behboudian et al.'s good advice: (2,1)→(1,1), (1,1)→(1,2), (2,2)→(2,1) (towards the goal)."""

    transitions = (((2, 1), (1, 1)), ((1, 1), (1, 2)), ((2, 2), (2, 1)))
