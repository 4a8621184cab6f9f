"""What the multi-agent environments share: PettingZoo's agent names, per-agent lookups, the
check of a parallel action dict, the ParallelEnvs' agents and spaces (:class:`AgentsEnv`),
``max_cycles``, and the AEC form with its dead-step check."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.wrappers import BaseWrapper

from envs.checks import count

__all__ = [
    "AgentsEnv",
    "DeadStepCheck",
    "action_array",
    "agent_names",
    "check_n_agents",
    "lookup_agent",
    "max_cycles_alias",
    "to_aec",
]


def check_n_agents(n_agents: Any) -> int:
    """Return ``n_agents`` as an int, or raise ValueError naming it."""
    return count("n_agents", n_agents)


def agent_names(n_agents: int) -> list[str]:
    """The PettingZoo agent names ``agent_0`` … ``agent_{n-1}``."""
    return [f"agent_{i}" for i in range(n_agents)]


def lookup_agent(table: Mapping[str, Any], agent: Any, possible_agents: Sequence[str]) -> Any:
    """``table[agent]``, or a ValueError naming the unknown agent and the known ones."""
    try:
        return table[agent]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown agent {agent!r}; the agents are {list(possible_agents)}"
        ) from None


def action_array(
    actions: Any,
    agents: Sequence[str],
    possible_agents: Sequence[str],
    action_spaces: Mapping[str, spaces.Space],
) -> np.ndarray:
    """Check a parallel action dict; return the int64 actions in ``possible_agents`` order.

    ``actions`` must hold one valid action for every live agent (``agents``) and nothing else;
    entries of agents that are not live are 0 in the result (the kernels ignore them).
    """
    if not isinstance(actions, Mapping):
        raise ValueError(f"actions must be a dict from agent name to action; got {actions!r}")
    out = np.zeros(len(possible_agents), dtype=np.int64)
    index = {agent: i for i, agent in enumerate(possible_agents)}
    live = set(agents)
    for agent, action in actions.items():
        if agent not in index:
            raise ValueError(
                f"unknown agent {agent!r} in actions; the agents are {list(possible_agents)}"
            )
        if agent not in live:
            raise ValueError(
                f"agent {agent!r} is done (terminated or truncated) and takes no action; "
                f"the live agents are {list(agents)}"
            )
        if not action_spaces[agent].contains(action):
            raise ValueError(
                f"action of agent {agent!r} must be in {action_spaces[agent]}; got {action!r}"
            )
        out[index[agent]] = int(action)
    missing = [agent for agent in agents if agent not in actions]
    if missing:
        raise ValueError(f"actions are missing for the live agents {missing}")
    return out


class AgentsEnv(ParallelEnv):
    """A ParallelEnv's agents and their spaces, looked up by name, and its step's action check.

    A subclass calls :meth:`_setup_agents` in its constructor and :meth:`_actions` at the start
    of its ``step``.
    """

    def _setup_agents(
        self,
        n_agents: int,
        observation_space: Callable[[], spaces.Space],
        action_space: Callable[[], spaces.Space],
        render_mode: str | None,
    ) -> None:
        """Check ``render_mode`` (None or ``"ansi"``); name the ``n_agents`` agents (none live
        yet) and give each its own spaces, made by ``observation_space()`` and
        ``action_space()``."""
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi'; got {render_mode!r}")
        self.render_mode = render_mode
        self.possible_agents = agent_names(n_agents)
        self.agents: list[str] = []
        self._observation_spaces = {agent: observation_space() for agent in self.possible_agents}
        self._action_spaces = {agent: action_space() for agent in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Space:
        """The agent's observation space (the same object on every call)."""
        return lookup_agent(self._observation_spaces, agent, self.possible_agents)

    def action_space(self, agent: str) -> spaces.Space:
        """The agent's action space (the same object on every call)."""
        return lookup_agent(self._action_spaces, agent, self.possible_agents)

    def _actions(self, actions: Any) -> np.ndarray:
        """The step's action dict checked (:func:`action_array`), RuntimeError if no agent is
        live (the episode is over or never started)."""
        if not self.agents:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        return action_array(actions, self.agents, self.possible_agents, self._action_spaces)

    def close(self) -> None:
        """Nothing to release."""


def max_cycles_alias(max_cycles: int | None, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Map PettingZoo's ``max_cycles`` keyword onto our ``max_steps``."""
    if max_cycles is None:
        return kwargs
    if "max_steps" in kwargs:
        raise ValueError("pass max_steps or max_cycles (its PettingZoo alias), not both")
    return {**kwargs, "max_steps": max_cycles}


class DeadStepCheck(BaseWrapper):
    """AEC wrapper: a done agent's action must be ``None``, refused with a ValueError if not.

    PettingZoo's AEC protocol steps an agent that is terminated or truncated once more, with
    ``None`` (the "dead step"); ``parallel_to_aec`` only asserts it. This names the agent, as
    PettingZoo's own ``AECEnv._was_dead_step`` does for native AEC environments.
    """

    def step(self, action: Any) -> None:
        """Step the selected agent; ``action`` must be None if that agent is done."""
        agent = self.env.agent_selection
        done = self.env.terminations.get(agent) or self.env.truncations.get(agent)
        if done and action is not None:
            raise ValueError(
                f"agent {agent!r} is done (terminated or truncated): when an agent is dead, "
                f"the only valid action is None; got {action!r}"
            )
        self.env.step(action)


def to_aec(parallel: ParallelEnv) -> DeadStepCheck:
    """The AEC form of a ParallelEnv: ``parallel_to_aec`` with :class:`DeadStepCheck`."""
    return DeadStepCheck(parallel_to_aec(parallel))


