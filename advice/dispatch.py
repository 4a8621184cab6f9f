"""One compiled function for the advisors' plugin kernels, called by advisor index.

The learning step calls advisor ``i``'s signal as ``signal_of(i, s, a, s', params)`` and its
state potential as ``potential_of(i, s, params)``, where :func:`signal_dispatch` and
:func:`potential_dispatch` chain the advisors' kernels (``if i == 0: kernel_0(...) else
rest(i - 1, ...)``). With one function instead of a tuple of kernels the step loops over
advisors with a plain ``range``, which numba compiles in about two thirds of the time a
``literal_unroll`` over a heterogeneous tuple takes, and LLVM inlines the chain: the calls cost
what direct calls cost.

Chains are memoised on their kernels, so agents with the same plugins share one chain and one
compilation of the step.
"""

from __future__ import annotations

from collections.abc import Sequence

from numba import njit

__all__ = ["signal_dispatch", "potential_dispatch"]

_SIGNALS: dict[tuple, object] = {}
_POTENTIALS: dict[tuple, object] = {}


def signal_dispatch(kernels: Sequence) -> object:
    """``f(i, state, action, next_state, params) -> kernels[i](state, action, next_state, params)``.

    Args:
        kernels: The advisors' signal kernels (numba functions), at least one.
    """
    key = tuple(kernels)
    if not key:
        raise ValueError("signal_dispatch needs at least one kernel")
    if key not in _SIGNALS:
        head = key[0]
        if len(key) == 1:

            @njit
            def call(i, state, action, next_state, params):
                return head(state, action, next_state, params)

        else:
            rest = signal_dispatch(key[1:])

            @njit
            def call(i, state, action, next_state, params):
                if i == 0:
                    return head(state, action, next_state, params)
                return rest(i - 1, state, action, next_state, params)

        _SIGNALS[key] = call
    return _SIGNALS[key]


def potential_dispatch(kernels: Sequence) -> object:
    """``f(i, state, params) -> kernels[i](state, params)``.

    Args:
        kernels: The advisors' potential kernels (numba functions), at least one.
    """
    key = tuple(kernels)
    if not key:
        raise ValueError("potential_dispatch needs at least one kernel")
    if key not in _POTENTIALS:
        head = key[0]
        if len(key) == 1:

            @njit
            def call(i, state, params):
                return head(state, params)

        else:
            rest = potential_dispatch(key[1:])

            @njit
            def call(i, state, params):
                if i == 0:
                    return head(state, params)
                return rest(i - 1, state, params)

        _POTENTIALS[key] = call
    return _POTENTIALS[key]
