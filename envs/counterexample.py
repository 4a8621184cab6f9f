"""Behboudian et al.'s (2020) 2 × 2 counterexample to dynamic PB advice, and its vector twin."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from numba import njit

from envs.checks import count
from envs.kernel import EnvKernel
from envs.kernel_env import KernelEnv, KernelVectorEnv

__all__ = [
    "CounterexampleEnv",
    "CounterexampleVectorEnv",
    "counterexample_mdp",
    "counterexample_step",
    "counterexample_reset",
    "CELLS",
    "START",
    "GOAL",
    "UP",
    "RIGHT",
    "DOWN",
    "LEFT",
]

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
#: Observation (row, col), 0-based, of the start (paper's cell (2, 1)) and the goal ((1, 2)).
START = (1, 0)
GOAL = (0, 1)
#: The four observations in the order of :func:`counterexample_mdp`'s states (row-major, the
#: order of ``advice.one_hot((2, 2))``): state i = 2 · row + col.
CELLS = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=np.int64)
# Row and column change of each action; rows grow downwards.
_DR = np.array([-1, 0, 1, 0], dtype=np.int64)
_DC = np.array([0, 1, 0, -1], dtype=np.int64)


@njit(cache=True)
def counterexample_reset(state, params):
    """Put the agent in the bottom-left cell, (row, col) = (1, 0)."""
    state[0] = 1.0
    state[1] = 0.0


@njit(cache=True)
def counterexample_step(state, action, params):
    """Move one cell; the border and the wall (between (1, 1) and (0, 1)) block.

    ``params`` = (goal_reward,). Returns (reward, terminated).
    """
    row = state[0] + _DR[action]
    col = state[1] + _DC[action]
    inside = 0.0 <= row <= 1.0 and 0.0 <= col <= 1.0
    # The wall separates the bottom-right cell (1, 1) from the goal (0, 1) above it.
    wall = state[1] == 1.0 and col == 1.0 and state[0] + row == 1.0
    if inside and not wall:
        state[0] = row
        state[1] = col
    if state[0] == 0.0 and state[1] == 1.0:
        return params[0], True
    return 0.0, False


@njit(cache=True, inline="always")
def counterexample_loop_reset(state, params, rng):
    """:func:`counterexample_reset` for the learning loop (``rng`` is not used)."""
    counterexample_reset(state, params)


@njit(cache=True, inline="always")
def counterexample_loop_step(state, action, params, rng):
    """:func:`counterexample_step` for the learning loop (deterministic: ``rng`` is not used)."""
    return counterexample_step(state, action, params)


@njit(cache=True)
def _batch_step(states, actions, params, rewards, terminated):
    for r in range(states.shape[0]):
        rewards[r], terminated[r] = counterexample_step(states[r], actions[r], params)


class CounterexampleEnv(KernelEnv):
    """The 2 × 2 grid on which dynamic PB advice fails (Behboudian et al. 2020).

    ## Description
    Four cells; in the paper's 1-based (row, column) notation rows 1-2 run top to bottom and
    columns 1-2 left to right. The agent starts bottom-left at (2, 1) and must reach the goal
    top-right at (1, 2). A wall separates (2, 2) from the goal above it, so the goal is entered
    only from (1, 1) and the shortest path is (2, 1) → (1, 1) → (1, 2): the optimal return
    from the start is γ (0.3 with the paper's γ = 0.3). With advice rewarding the loop
    (2, 1) → (2, 2) → (2, 1) (signal ``counterexample/bad-v0``, worth about
    1 / (1 − γ) ≈ 1.43 if looped forever),
    Behboudian et al. show that Harutyunyan et al.'s dynamic advice with biased selection on
    Φ_0 (Eqs. 17-18) need not recover the optimal policy: the learnt Q tends to Q^π − Φ_t,
    not Q^π − Φ_0. ``counterexample/good-v0`` advises the way to the goal instead.

    ```
    +-----+-----+
    | 1,1 | 1,2 |    (1, 2): goal, terminal
    +-----+=====+    =====: the wall
    | 2,1 | 2,2 |    (2, 1): start
    +-----+-----+
    ```

    ## Action space
    ``Discrete(4)``:

    | action | move              |
    |--------|-------------------|
    | 0      | up (row − 1)      |
    | 1      | right (col + 1)   |
    | 2      | down (row + 1)    |
    | 3      | left (col − 1)    |

    A move into the border or the wall leaves the agent where it is.

    ## Observation space
    ``MultiDiscrete([2, 2])``, int64: the agent's ``(row, col)``, 0-based: observation
    ``(r, c)`` is the paper's cell ``(r + 1, c + 1)``. The start is ``(1, 0)``, the goal
    ``(0, 1)``. :data:`CELLS` lists the observations in the order of the states of
    :func:`counterexample_mdp` (state = 2 · row + col, the index of
    ``advice.one_hot((2, 2))``).

    ## Rewards
    ``goal_reward`` (default 1) on the transition that enters the goal, 0 on every other.

    ## Starting state
    Always ``(1, 0)``, the paper's (2, 1).

    ## Episode end
    * Termination: the agent enters the goal.
    * Truncation: ``max_steps`` steps have elapsed without reaching it.

    ## Arguments
    * ``max_steps`` (int, default 100): truncation horizon.
    * ``goal_reward`` (float, default 1.0): reward for entering the goal.

    The discount is the learner's (Behboudian et al. use γ = 0.3).
    ``gymnasium.make("advice/Counterexample-v0")`` after ``import envs``.

    ## Version history
    * v0: Behboudian et al.'s (2020) task.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}
    action_names = "one of 0, 1, 2, 3 (up, right, down, left)"

    def __init__(
        self, max_steps: int = 100, goal_reward: float = 1.0, render_mode: str | None = None
    ):
        self.max_steps = count("max_steps", max_steps)
        self.goal_reward = float(goal_reward)
        self.render_mode = render_mode
        self.observation_space = spaces.MultiDiscrete([2, 2], dtype=np.int64)
        self.action_space = spaces.Discrete(4)
        self._params = np.array([self.goal_reward], dtype=np.float64)
        self._state = np.zeros(2, dtype=np.float64)
        self._elapsed = 0

    def kernel(self) -> EnvKernel:
        """The compiled dynamics, for the learning loop."""
        return EnvKernel(
            step=counterexample_loop_step,
            reset=counterexample_loop_reset,
            params=self._params.copy(),
            state_dim=2,
            n_actions=4,
            max_steps=self.max_steps,
            name="Counterexample(2x2)",
        )

    def _obs(self) -> np.ndarray:
        return self._state.astype(np.int64)

    def _reset_state(self) -> None:
        counterexample_reset(self._state, self._params)

    def _step_state(self, action: int) -> tuple[float, bool]:
        return counterexample_step(self._state, action, self._params)

    def render(self):
        if self.render_mode != "ansi":
            return None
        row, col = self._obs()
        cells = [["A" if (r, c) == (row, col) else "G" if (r, c) == GOAL else "."
                  for c in range(2)] for r in range(2)]
        return f"{cells[0][0]} {cells[0][1]}\n  =\n{cells[1][0]} {cells[1][1]}"


class CounterexampleVectorEnv(KernelVectorEnv):
    """``num_envs`` independent copies of :class:`CounterexampleEnv`, one compiled loop.

    Same arguments as :class:`CounterexampleEnv` plus ``num_envs``. Finished sub-environments
    reset on the next step (Gymnasium's ``NEXT_STEP`` autoreset).
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_steps: int = 100,
        goal_reward: float = 1.0,
        render_mode: str | None = None,
    ):
        self.render_mode = render_mode
        self._setup_runs(
            num_envs, spaces.MultiDiscrete([2, 2], dtype=np.int64), spaces.Discrete(4),
            n_actions=4, state_shape=(2,), max_steps=count("max_steps", max_steps),
        )
        self._params = np.array([float(goal_reward)], dtype=np.float64)

    def _obs(self) -> np.ndarray:
        return self._states.astype(np.int64)

    def _restart(self, rows: np.ndarray) -> None:
        for r in np.flatnonzero(rows):
            counterexample_reset(self._states[r], self._params)

    def _step_runs(self, actions, rewards, terminated) -> None:
        _batch_step(self._states, actions, self._params, rewards, terminated)


def counterexample_mdp(gamma: float = 0.3, goal_reward: float = 1.0):
    """The task as an :class:`advice.mdp.FiniteMDP`, for exact checks.

    States are the cells in the order of :data:`CELLS` (state = 2 · row + col, 0-based): 0 the
    paper's (1, 1), 1 the goal (1, 2) (terminal), 2 the start (2, 1), 3 (2, 2). The transition
    table is written out by hand (not derived from :func:`counterexample_step`), so that the
    tests can check one against the other. Reward R(s, a) = ``goal_reward`` on entering the goal.

    Args:
        gamma: The learner's discount (Behboudian et al.: 0.3).
        goal_reward: Reward for entering the goal.
    """
    from advice.mdp import FiniteMDP  # envs does not import advice at import time

    # next state of each (state, action): actions up, right, down, left
    table = [
        [0, 1, 2, 0],  # (1, 1) top-left: up and left bump the border; right enters the goal
        [1, 1, 1, 1],  # (1, 2) goal: terminal, its row is never used
        [0, 3, 2, 2],  # (2, 1) start: down and left bump the border
        [3, 3, 3, 2],  # (2, 2): up hits the wall; right and down bump the border
    ]
    P = np.zeros((4, 4, 4))
    R = np.zeros((4, 4))
    for s, row in enumerate(table):
        for a, s2 in enumerate(row):
            P[s, a, s2] = 1.0
            if s2 == 1 and s != 1:
                R[s, a] = goal_reward
    return FiniteMDP(P, R, gamma, terminal=np.arange(4) == 1)
