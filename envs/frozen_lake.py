"""Gymnasium's ``FrozenLake-v1`` as a compiled kernel: the worked example of an env's twin.

:func:`frozen_lake_kernel` is an :class:`envs.kernel.EnvKernel` whose transitions are
Gymnasium's (``gymnasium.envs.toy_text.frozen_lake.FrozenLakeEnv``): the same map, the same
slippery moves and rewards, the same time limit. Its state is the cell ``row · ncol + col``,
Gymnasium's observation. It draws from the run's random stream exactly as Gymnasium draws from
its ``np_random``: one uniform at every reset and at every step, turned into an outcome as
Gymnasium's ``categorical_sample`` does (the first outcome whose cumulative probability exceeds
it), even where only one outcome is possible. So, fed the same uniforms, the twin and
Gymnasium's env give the same transitions step by step (``tests/test_python_loop.py`` checks it
both ways), and the slippery lake (``is_slippery=True``, Gymnasium's default) is the stochastic
example: each run's slips come from its own stream, reproducible whatever the batch or threads.

``params`` layout: ``[nrow, ncol, slippery, success_rate, fail_rate, reward_goal, reward_hole,
reward_frozen]``, then one tile code per cell (:data:`FROZEN`, :data:`HOLE`, :data:`GOAL`),
then the start distribution over the cells.
"""

from __future__ import annotations

import numpy as np
from gymnasium.envs.toy_text.frozen_lake import MAPS
from numba import njit

from advice.rng import uniform
from envs.kernel import EnvKernel

__all__ = ["frozen_lake_kernel", "frozen_lake_step", "frozen_lake_reset", "FROZEN", "HOLE",
           "GOAL", "LEFT", "DOWN", "RIGHT", "UP"]

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3  # Gymnasium's action numbers
FROZEN, HOLE, GOAL = 0.0, 1.0, 2.0  # tile codes ('S' is frozen)
_HEAD = 8  # the constants before the tiles


@njit(cache=True)
def frozen_lake_reset(state, params, rng):
    """Draw the start cell from the start distribution (one uniform, as Gymnasium does)."""
    cells = int(params[0] * params[1])
    u = uniform(rng)
    start = 0  # Gymnasium's argmax when no cumulative probability exceeds u
    total = 0.0
    for i in range(cells):
        total += params[_HEAD + cells + i]
        if total > u:
            start = i
            break
    state[0] = start


@njit(cache=True)
def frozen_lake_step(state, action, params, rng):
    """Move from cell ``state[0]``; slip sideways with probability ``fail_rate`` each way.

    Returns (reward, terminated). A hole or the goal is terminal; stepping from one (which the
    loop never does) stays there, reward 0, as Gymnasium's transition table says.
    """
    nrow, ncol = int(params[0]), int(params[1])
    s = int(state[0])
    u = uniform(rng)  # Gymnasium draws one uniform at every step
    if params[_HEAD + s] != FROZEN:
        return 0.0, True
    move = action
    if params[2] != 0.0:  # slippery: (a − 1) % 4, a, (a + 1) % 4 with fail, success, fail
        fail, success = params[4], params[3]
        if fail > u:
            move = (action + 3) % 4
        elif fail + success > u:
            move = action
        elif fail + success + fail > u:
            move = (action + 1) % 4
        else:
            move = (action + 3) % 4  # Gymnasium's argmax of an all-False row: the first
    row, col = s // ncol, s % ncol
    if move == LEFT:
        col = max(col - 1, 0)
    elif move == DOWN:
        row = min(row + 1, nrow - 1)
    elif move == RIGHT:
        col = min(col + 1, ncol - 1)
    else:
        row = max(row - 1, 0)
    s2 = row * ncol + col
    state[0] = s2
    tile = params[_HEAD + s2]
    if tile == GOAL:
        return params[5], True
    if tile == HOLE:
        return params[6], True
    return params[7], False


def frozen_lake_kernel(
    desc: list[str] | None = None,
    map_name: str = "4x4",
    is_slippery: bool = True,
    success_rate: float = 1.0 / 3.0,
    reward_schedule: tuple[float, float, float] = (1, 0, 0),
    max_steps: int = 100,
) -> EnvKernel:
    """The twin of ``gymnasium.make("FrozenLake-v1", ...)`` with the same arguments.

    Args:
        desc: The map, one string per row of ``S`` (start), ``F``, ``H``, ``G`` (default:
            ``MAPS[map_name]``).
        map_name: ``"4x4"`` or ``"8x8"`` when ``desc`` is None.
        is_slippery: Move in the intended direction with probability ``success_rate``, else
            to either side of it with equal probability.
        success_rate: The probability of the intended move when slippery.
        reward_schedule: The rewards of entering the goal, a hole and a frozen cell.
        max_steps: The time limit: ``FrozenLake-v1``'s 100 steps by default
            (``FrozenLake8x8-v1`` is ``map_name="8x8", max_steps=200``).

    Raises:
        ValueError: An unknown ``map_name``, a map with a letter other than S, F, H, G or
            without a start, or a ``success_rate`` outside [0, 1].
    """
    if desc is None:
        if map_name not in MAPS:
            raise ValueError(f"map_name must be one of {', '.join(MAPS)}; got {map_name!r}")
        desc = MAPS[map_name]
    board = np.asarray(desc, dtype="c")
    if board.ndim != 2 or not set(board.ravel().tolist()) <= {b"S", b"F", b"H", b"G"}:
        raise ValueError(f"desc must be rows of equal length made of S, F, H, G; got {desc!r}")
    if not np.any(board == b"S"):
        raise ValueError(f"desc must have a start cell S; got {desc!r}")
    if not 0.0 <= success_rate <= 1.0:
        raise ValueError(f"success_rate must be in [0, 1]; got {success_rate!r}")
    nrow, ncol = board.shape
    tiles = np.where(board == b"H", HOLE, np.where(board == b"G", GOAL, FROZEN)).ravel()
    starts = (board == b"S").astype(np.float64).ravel()
    starts /= starts.sum()  # as Gymnasium's initial_state_distrib
    head = [nrow, ncol, float(bool(is_slippery)), success_rate, (1.0 - success_rate) / 2.0,
            *map(float, reward_schedule)]
    return EnvKernel(
        step=frozen_lake_step, reset=frozen_lake_reset,
        params=np.concatenate([np.array(head, dtype=np.float64), tiles, starts]),
        state_dim=1, n_actions=4, max_steps=int(max_steps),
        name=f"FrozenLake {nrow}x{ncol} ({'slippery' if is_slippery else 'not slippery'})",
    )
