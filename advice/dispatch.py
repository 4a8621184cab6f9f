"""One compiled function for the advisors' plugin kernels, called by advisor index.

The learning step calls advisor ``i``'s signal as ``signal_of(i, s, a, s', params)`` and its
state potential as ``potential_of(i, s, params)``, where :func:`kernel_chain` chains the
advisors' kernels (``if i == 0: kernel_0(...) else rest(i - 1, ...)``). With one function
instead of a tuple of kernels the step loops over advisors with a plain ``range``, which numba
compiles in about half the time a ``literal_unroll`` over a heterogeneous tuple takes, and LLVM
inlines the chain: the calls cost what direct calls cost.

Chains are memoised on their kernels, so agents with the same plugins share one chain and one
compilation of the step.
"""

from __future__ import annotations

from collections.abc import Sequence

from numba import njit

__all__ = ["kernel_chain"]

_CHAINS: dict[tuple, object] = {}


def kernel_chain(kernels: Sequence) -> object:
    """``f(i, *args) -> kernels[i](*args)``, compiled, for kernels that take the same arguments.

    Args:
        kernels: The advisors' signal kernels, or their potential kernels (numba functions),
            at least one.

    Raises:
        ValueError: ``kernels`` is empty.
    """
    key = tuple(kernels)
    if not key:
        raise ValueError("kernel_chain needs at least one kernel")
    if key not in _CHAINS:
        head = key[0]
        if len(key) == 1:

            @njit
            def call(i, *args):
                return head(*args)

        else:
            rest = kernel_chain(key[1:])

            @njit
            def call(i, *args):
                if i == 0:
                    return head(*args)
                return rest(i - 1, *args)

        _CHAINS[key] = call
    return _CHAINS[key]
