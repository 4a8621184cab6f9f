"""Difference rewards for the multi-agent environments: a joint kernel that pays each agent its
contribution to the team's reward (Wolpert & Tumer; Agogino & Tumer), the base of Devlin,
Yliniemi, Kudenko & Tumer's (AAMAS 2014) potential-based difference rewards.

The difference reward of agent i at a step is

    D_i(z) = G(z) − G(z_{−i} + c_i),

the global reward G of the joint step z minus G of the same step with agent i's action
replaced by a default action c_i (the counterfactual), everything else as it was. Here
G(z) = Σ_j r_j(z), the sum of what the environment pays every agent on that step (its
individual or team rewards). Devlin et al.'s DRiP ("difference rewards incorporating
potential-based reward shaping") gives agent i D_i + F_i with F_i = γΦ_i(s′) − Φ_i(s), and so
keeps the Nash equilibria of the game of difference rewards (Devlin & Kudenko 2011).

**Where it is computed: in the environment's joint step, not in a shaping method.** A shaping
method's kernels (:mod:`advice.methods`) see one agent's own transition (s, a, s′) of its own
observation, not the joint state nor the others' actions, and so cannot replay the step
without agent i. The joint kernel holds the joint state: :func:`difference_kernel` wraps an
environment's :class:`envs.kernel.JointKernel` into one whose step replays the step once per
agent on copies of the state and of the run's environment stream (the same random numbers, so
a stochastic step's counterfactual differs from it only by c_i), then takes the step and
writes D_i as each agent's reward. The potential-based part is any potential-based method of
the agent's advisor (``static-pb`` with a potential: DRiP), learnt on D_i + F_i as on any
reward. The counterfactual c_i is a parameter (``default_action``): an action of the
environment, or on the grid −1, "stay" (the agent holds its cell, blocking as it would).
Agents whose episode has ended get D_i = 0 (the step ignores their actions).

Only the joint kernel pays difference rewards: the compiled loop of several agents
(:func:`advice.joint_loop.run_joint`) and the studies that run on it
(``difference_rewards`` of :class:`experiments.studies.multi_grid.MultiGridConfig` and of
:class:`experiments.studies.multi_cart_pole.MultiCartPoleConfig`); the
PettingZoo envs and their vector twins keep paying their own rewards. Each step costs n + 1
steps of the environment, and a few small arrays.

Only the paper's abstract was at hand when this was written, so its equation numbers are not
cited: D_i is the standard difference reward it builds on, F_i Ng et al.'s shaping. Its other
method, CaP (the counterfactual G(z_{−i}) as the potential), is not built here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from envs.kernel import JointKernel
from envs.multi_cart_pole import multi_cart_pole_joint_step
from envs.multi_grid import multi_grid_joint_step

__all__ = ["STAY", "difference_step", "difference_kernel", "multi_grid_difference_step",
           "multi_cart_pole_difference_step"]

STAY = -1  #: The grid's counterfactual "stay": the agent keeps its cell (it does not move).


@njit(cache=True, inline="always")
def difference_step(step, state, actions, params, rng, rewards, terminated):
    """Take the joint ``step`` and write each agent's difference reward into ``rewards``.

    ``params`` is the environment's parameters followed by c_i, the default action (its last
    entry); ``step`` reads only the environment's. Terminations are the step's own.

    Args:
        step: The environment's joint step (its ``JointKernel.step``).
        state: float64, the run's joint state, advanced in place by the real step.
        actions: int64 (n_agents,), the joint action.
        params: float64, the environment's parameters, then the default action.
        rng: uint64 (4,), the run's environment stream (each counterfactual draws from a copy).
        rewards: float64 (n_agents,), written: D_i of every agent.
        terminated: bool (n_agents,), written: whose episode ends on this step.
    """
    n = actions.shape[0]
    default = np.int64(params[params.shape[0] - 1])
    s_cf = np.empty_like(state)
    a_cf = np.empty_like(actions)
    rng_cf = np.empty_like(rng)
    r_cf = np.empty(n)
    t_cf = np.empty(n, dtype=np.bool_)
    g_without = np.empty(n)
    for i in range(n):
        s_cf[:] = state
        rng_cf[:] = rng
        a_cf[:] = actions
        a_cf[i] = default  # z_{-i} + c_i: agent i's action replaced by the default
        step(s_cf, a_cf, params, rng_cf, r_cf, t_cf)
        g_without[i] = r_cf.sum()  # G(z_{-i} + c_i)
    step(state, actions, params, rng, rewards, terminated)
    g = rewards.sum()  # G(z) = Σ_j r_j(z)
    for i in range(n):
        rewards[i] = g - g_without[i]  # D_i(z) = G(z) − G(z_{-i} + c_i)


@njit(cache=True)
def multi_grid_difference_step(state, actions, params, rng, rewards, terminated):
    """:func:`difference_step` of :func:`envs.multi_grid.multi_grid_joint_step`."""
    difference_step(multi_grid_joint_step, state, actions, params, rng, rewards, terminated)


@njit(cache=True)
def multi_cart_pole_difference_step(state, actions, params, rng, rewards, terminated):
    """:func:`difference_step` of :func:`envs.multi_cart_pole.multi_cart_pole_joint_step`."""
    difference_step(multi_cart_pole_joint_step, state, actions, params, rng, rewards,
                    terminated)


#: The difference step of each joint step, and the lowest default action it takes (the
#: grid's STAY, the cart-pole's first push).
_STEPS = {
    multi_grid_joint_step: (multi_grid_difference_step, STAY),
    multi_cart_pole_joint_step: (multi_cart_pole_difference_step, 0),
}


def difference_kernel(kernel: JointKernel, default_action: int = STAY) -> JointKernel:
    """``kernel`` paying difference rewards D_i(z) = G(z) − G(z_{−i} + c_i), G = Σ_j r_j.

    Args:
        kernel: An environment's joint kernel (``MultiGridVectorEnv.joint_kernel()``,
            ``MultiCartPoleVectorEnv.joint_kernel()``).
        default_action: The counterfactual c_i: an action of the environment, or on the grid
            :data:`STAY` (−1, the default: the agent keeps its cell). On the cart-pole, whose
            agents always push, it must be an action (0 or 1).

    Returns:
        The same kernel (reset, observation, sizes) with the difference step and the
        parameters ``(*kernel.params, default_action)``.

    Raises:
        ValueError: A kernel without a difference step here, or a default action it does
            not take.
    """
    known = _STEPS.get(kernel.step)
    if known is None:
        raise ValueError(
            f"{kernel.name}: no difference step for its joint step; write one as "
            "multi_grid_difference_step is written (difference_step of the env's joint step)"
        )
    step, lowest = known
    if isinstance(default_action, bool) or not isinstance(default_action, (int, np.integer)) \
            or not lowest <= default_action < kernel.n_actions:
        raise ValueError(f"default_action must be an integer in [{lowest}, "
                         f"{kernel.n_actions}) for {kernel.name}; got {default_action!r}")
    params = np.append(np.asarray(kernel.params, dtype=np.float64), float(default_action))
    return dataclasses.replace(kernel, step=step, params=params,
                               name=f"{kernel.name}, difference rewards")
