"""What the Gymnasium environments and their vector twins share: a compiled kernel's state, reset
and stepped with the bookkeeping Gymnasium asks for (truncation after ``max_steps``, and for the
twins the runs' arrays and the ``NEXT_STEP`` autoreset)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import Env, spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.checks import batch_actions, count

__all__ = ["KernelEnv", "KernelVectorEnv"]


class KernelEnv(Env):
    """One run of a compiled kernel as a Gymnasium environment.

    A subclass sets ``action_space``, ``max_steps`` and ``action_names`` (how the actions read
    in the error on an invalid one) and gives ``_reset_state()`` (write the start state),
    ``_step_state(action)`` (advance it by one int action; return (reward, terminated)) and
    ``_obs()``.
    """

    action_names = ""
    max_steps: int

    def _reset_state(self) -> None:
        raise NotImplementedError

    def _step_state(self, action: int) -> tuple[float, bool]:
        raise NotImplementedError

    def _obs(self) -> np.ndarray:
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._reset_state()
        self._elapsed = 0
        return self._obs(), {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be {self.action_names}; got {action!r}")
        reward, terminated = self._step_state(int(action))
        self._elapsed += 1
        truncated = (not terminated) and self._elapsed >= self.max_steps
        return self._obs(), float(reward), bool(terminated), bool(truncated), {}


class KernelVectorEnv(VectorEnv):
    """``num_envs`` independent runs of a compiled kernel, stepped by one compiled loop.

    A run that ended resets on the next step (Gymnasium's ``NEXT_STEP`` autoreset): that step
    ignores its actions and returns the start, reward 0, flags False. A subclass calls
    :meth:`_setup_runs` and gives ``_step_runs(actions, rewards, terminated)`` (the compiled
    batch step of every run, writing ``rewards`` and ``terminated``), ``_restart(rows)`` (put
    the runs of the bool mask ``rows`` at the start) and ``_obs()``.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def _setup_runs(
        self,
        num_envs: Any,
        single_observation_space: spaces.Space,
        single_action_space: spaces.Space,
        n_actions: int,
        state_shape: tuple[int, ...],
        max_steps: int,
    ) -> None:
        """Check ``num_envs``; set the spaces (batched with ``batch_space``), the actions' range
        (``0 .. n_actions − 1``) and the runs' arrays: states (num_envs, *state_shape), float64,
        steps elapsed and which runs are done."""
        self.num_envs = count("num_envs", num_envs)
        self.max_steps = max_steps
        self._n_actions = n_actions
        self.single_observation_space = single_observation_space
        self.single_action_space = single_action_space
        self.observation_space = batch_space(single_observation_space, self.num_envs)
        self.action_space = batch_space(single_action_space, self.num_envs)
        self._states = np.zeros((self.num_envs, *state_shape), dtype=np.float64)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.zeros(self.num_envs, dtype=bool)

    def _step_runs(self, actions, rewards, terminated) -> None:
        raise NotImplementedError

    def _restart(self, rows: np.ndarray) -> None:
        raise NotImplementedError

    def _obs(self) -> np.ndarray:
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._restart(np.ones(self.num_envs, dtype=bool))
        self._elapsed[:] = 0
        self._done[:] = False
        return self._obs(), {}

    def step(self, actions):
        actions = batch_actions(actions, self.action_space.shape, self._n_actions)
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminated = np.zeros(self.num_envs, dtype=bool)
        self._step_runs(actions, rewards, terminated)
        # Runs that ended on the previous step start afresh now (NEXT_STEP autoreset).
        restart = self._done
        self._restart(restart)
        rewards[restart] = 0.0
        terminated[restart] = False
        self._elapsed += 1
        self._elapsed[restart] = 0
        truncated = ~terminated & (self._elapsed >= self.max_steps)
        self._done = terminated | truncated
        return self._obs(), rewards, terminated, truncated, {}
