"""The paper's grid world (Harutyunyan et al. 2015, "Grid-World"), and its vectorised twin."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from numba import njit

from envs.checks import count
from envs.kernel import EnvKernel
from envs.kernel_env import KernelEnv, KernelVectorEnv

__all__ = ["GridWorldEnv", "GridWorldVectorEnv", "UP", "RIGHT", "DOWN", "LEFT"]

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
# Column (x) and row (y) change of each action; y grows downwards.
_DX = np.array([0, 1, 0, -1], dtype=np.int64)
_DY = np.array([-1, 0, 1, 0], dtype=np.int64)


@njit(cache=True)
def grid_reset(state, params):
    """Put the agent in the top-left cell (0, 0)."""
    state[0] = 0.0
    state[1] = 0.0


@njit(cache=True)
def grid_step(state, action, params):
    """Move one cell; a move into the border leaves the agent in place.

    ``params`` = (size, goal_reward). Returns (reward, terminated).
    """
    size = params[0]
    x = state[0] + _DX[action]
    y = state[1] + _DY[action]
    if 0.0 <= x < size:
        state[0] = x
    if 0.0 <= y < size:
        state[1] = y
    if state[0] == size - 1.0 and state[1] == size - 1.0:
        return params[1], True
    return 0.0, False


@njit(cache=True, inline="always")
def grid_loop_reset(state, params, rng):
    """:func:`grid_reset` for the learning loop (the run's stream ``rng`` is not used)."""
    grid_reset(state, params)


@njit(cache=True, inline="always")
def grid_loop_step(state, action, params, rng):
    """:func:`grid_step` for the learning loop (deterministic: ``rng`` is not used)."""
    return grid_step(state, action, params)


@njit(cache=True)
def _batch_step(states, actions, params, rewards, terminated):
    for r in range(states.shape[0]):
        rewards[r], terminated[r] = grid_step(states[r], actions[r], params)


def _check_args(size: int, max_steps: int) -> tuple[int, int]:
    """Check the constructor arguments; return (size, max_steps)."""
    if not isinstance(size, (int, np.integer)) or size < 2:
        raise ValueError(f"size must be an integer >= 2 (the grid is size x size); got {size!r}")
    return int(size), count("max_steps", max_steps)


class GridWorldEnv(KernelEnv):
    """The grid world of Harutyunyan et al. (2015), a minimal bicycle problem.

    ## Description
    A ``size`` × ``size`` grid (the paper: 20 × 20). The agent starts in the top-left cell and
    must reach the goal in the bottom-right cell. It is the paper's minimal example of the
    positive-reward-cycle problem of Randløv & Alstrøm (1998): advice that rewards moving right
    or down, added naïvely to the reward, lets the agent collect advice forever by walking into
    the right or bottom border.

    ## Action space
    ``Discrete(4)``:

    | action | move            |
    |--------|-----------------|
    | 0      | up (y − 1)      |
    | 1      | right (x + 1)   |
    | 2      | down (y + 1)    |
    | 3      | left (x − 1)    |

    A move into the border leaves the agent where it is.

    ## Observation space
    ``MultiDiscrete([size, size])``, int64: the agent's ``(x, y)``, column then row, with
    ``(0, 0)`` the top-left cell and ``(size − 1, size − 1)`` the goal.

    ## Rewards
    ``goal_reward`` (default 1) on the transition that enters the goal, 0 on every other.

    ## Starting state
    Always ``(0, 0)``.

    ## Episode end
    * Termination: the agent enters the goal.
    * Truncation: ``max_steps`` steps (the paper: 10000) have elapsed without reaching it.

    ## Arguments
    * ``size`` (int, default 20): side of the grid, ≥ 2.
    * ``max_steps`` (int, default 10000): truncation horizon.
    * ``goal_reward`` (float, default 1.0): reward for entering the goal.

    ``gymnasium.make("advice/GridWorld-v0")`` after ``import envs``.

    ## Version history
    * v0: the paper's task.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}
    action_names = "one of 0, 1, 2, 3 (up, right, down, left)"

    def __init__(
        self,
        size: int = 20,
        max_steps: int = 10000,
        goal_reward: float = 1.0,
        render_mode: str | None = None,
    ):
        self.size, self.max_steps = _check_args(size, max_steps)
        self.goal_reward = float(goal_reward)
        self.render_mode = render_mode
        self.observation_space = spaces.MultiDiscrete([self.size, self.size], dtype=np.int64)
        self.action_space = spaces.Discrete(4)
        self._params = np.array([self.size, self.goal_reward], dtype=np.float64)
        self._state = np.zeros(2, dtype=np.float64)
        self._elapsed = 0

    def kernel(self) -> EnvKernel:
        """The compiled dynamics, for the learning loop."""
        return EnvKernel(
            step=grid_loop_step,
            reset=grid_loop_reset,
            params=self._params.copy(),
            state_dim=2,
            n_actions=4,
            max_steps=self.max_steps,
            name=f"GridWorld({self.size}x{self.size})",
        )

    def _obs(self) -> np.ndarray:
        return self._state.astype(np.int64)

    def _reset_state(self) -> None:
        grid_reset(self._state, self._params)

    def _step_state(self, action: int) -> tuple[float, bool]:
        return grid_step(self._state, action, self._params)

    def render(self):
        if self.render_mode != "ansi":
            return None
        x, y = self._obs()
        rows = []
        for row in range(self.size):
            cells = []
            for col in range(self.size):
                if (col, row) == (x, y):
                    cells.append("A")
                elif (col, row) == (self.size - 1, self.size - 1):
                    cells.append("G")
                else:
                    cells.append(".")
            rows.append("".join(cells))
        return "\n".join(rows)


class GridWorldVectorEnv(KernelVectorEnv):
    """``num_envs`` independent copies of :class:`GridWorldEnv`, stepped by one compiled loop.

    Same arguments as :class:`GridWorldEnv` plus ``num_envs``. Finished sub-environments reset on
    the next step (Gymnasium's ``NEXT_STEP`` autoreset).
    """

    def __init__(
        self,
        num_envs: int = 1,
        size: int = 20,
        max_steps: int = 10000,
        goal_reward: float = 1.0,
        render_mode: str | None = None,
    ):
        self.size, max_steps = _check_args(size, max_steps)
        self.render_mode = render_mode
        self._setup_runs(
            num_envs, spaces.MultiDiscrete([self.size, self.size], dtype=np.int64),
            spaces.Discrete(4), n_actions=4, state_shape=(2,), max_steps=max_steps,
        )
        self._params = np.array([self.size, float(goal_reward)], dtype=np.float64)

    def _obs(self) -> np.ndarray:
        return self._states.astype(np.int64)

    def _restart(self, rows: np.ndarray) -> None:
        for r in np.flatnonzero(rows):
            grid_reset(self._states[r], self._params)

    def _step_runs(self, actions, rewards, terminated) -> None:
        _batch_step(self._states, actions, self._params, rewards, terminated)
