"""The one check of a vector environment's batch of actions."""

from __future__ import annotations

import numpy as np

__all__ = ["batch_actions"]


def batch_actions(actions, shape: tuple[int, ...], n_actions: int) -> np.ndarray:
    """``actions`` as an int64 array of ``shape`` with values in ``0 .. n_actions − 1``.

    Raises:
        ValueError: naming the shape and range wanted and what was given (floats, such as
            1.7, are refused rather than truncated).
    """
    arr = np.asarray(actions)
    if (
        arr.shape != tuple(shape)
        or not np.issubdtype(arr.dtype, np.integer)
        or np.any((arr < 0) | (arr >= n_actions))
    ):
        axes = "(num_envs,)" if len(shape) == 1 else "(num_envs, n_agents)"
        raise ValueError(
            f"actions must be integers in 0..{n_actions - 1} of shape {axes} = "
            f"{tuple(shape)}; got {actions!r}"
        )
    return arr.astype(np.int64)
