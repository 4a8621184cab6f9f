"""Combination rules: how the advisors' shaping rewards and biases become the agent's.

A rule is code, like a shaping method (:mod:`advice.methods`): two numba kernels in a
:class:`CombinationRule`, registered in :data:`combinations` (entry-point group
``potential_advice.combinations``) and compiled into the step (:mod:`advice.step_cache` keys the
step on their source). A rule sees every advisor at once: per transition of one run, with
f_i = w_i(e) F_i the shaping of advisor i already scaled by its weight schedule
(:mod:`advice.weights`):

1. ``bias(w, params, state, k) -> None``: from every advisor's weight ``w`` (n,), write the
   factor k_i of each advisor's action bias into ``k`` (n,) (``sum``: k_i = w_i; a factor of
   1.0 leaves the bias kernel's result as it is, 0.0 skips it);
2. ``shaping(f, params, state) -> float``: from every advisor's f_i (``f``, (n,)), the shaping
   F the agent adds to the reward (``sum``: Σ_i f_i, in advisor order).

``params`` is the rule's float64 vector, ``CombinationRule.parameters(n_advisors)``;
``state`` (float64[``state_size``], at least 1) is the rule's own per-run memory, zero when the
agent is made and kept across episodes (a posterior over advisors, say); the rule may write it
in either kernel. A rule that declares ``reads_reward`` learns from the step: before it calls
the rule's kernels the step writes the transition's environment reward into ``state[0]``
(before ``shaping``; 0 before the first), the run's episode (episodes it has finished) into
``state[1]`` and the agent's γ into ``state[2]`` (before ``bias`` and ``shaping``); the rule
keeps its own memory from ``state[3]`` on. A rule that declares ``logged`` (a name, e.g.
``"posterior"``) keeps one number per advisor at ``state[log_at:log_at + n]``, and the loop
records them at the end of every episode: the :class:`advice.EpisodeLog`'s ``rule_values``
(``<logged>/<advisor>`` columns of its frame).

The built-in rules:

===========  ==========================================  ===============================
id           shaping F                                   bias of advisor i
===========  ==========================================  ===============================
``sum``      Σ_i f_i (the default: the agent as before)  w_i(e) bias_i
``weights``  Σ_i θ_i f_i, fixed θ (``weights=[...]``)     θ_i w_i(e) bias_i
``bmc``      Σ_i E[w_i] f_i, E[w] a Dirichlet posterior    E[w_i] w_i(e) bias_i
===========  ==========================================  ===============================

``bmc`` (Bayesian model combination, Gimelfarb, Sanner & Lee 2018) learns its weights
online from the rewards: :mod:`advice.bmc`.

Linear scalarization (Brys et al. 2017) of the advisors' shaping is ``weights``. The ensemble
rules (majority and rank voting, confidence-based selection as in Brys, Nowé, Kudenko & Taylor
2014, linear scalarization of several learners' values) choose among the actions of several
learners and have no meaning for one agent: they are the rules of
:class:`advice.EnsembleAgent`, in a registry of their own (:mod:`advice.ensemble_rules`,
entry-point group ``potential_advice.ensemble_rules``), since their kernel does another job.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from advice.errors import PluginError
from advice.methods import is_compiled
from advice.plugin_checks import float_vector
from advice.registry import Registry

__all__ = [
    "CombinationRule", "combinations", "SUM", "sum_shaping", "unit_bias", "weighted_shaping",
    "weighted_bias", "fixed_weights",
]

#: Registry of combination rules (entry-point group ``potential_advice.combinations``).
combinations = Registry("combination rule", group="potential_advice.combinations")


def _any_count(n_advisors: int) -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class CombinationRule:
    """A combination rule: its kernels and parameters (see the module docstring).

    A rule plugin is a factory (taking the rule's own parameters as keywords) that returns a
    ``CombinationRule``.

    Attributes:
        id: Registry id.
        shaping: Kernel ``shaping(f, params, state) -> float``: the combined shaping F of
            the advisors' weighted shaping ``f`` (n,).
        bias: Kernel ``bias(w, params, state, k) -> None``: the factors ``k`` (n,) of the
            advisors' biases, from their weights ``w`` (n,).
        label: Display label.
        description: One line for listings.
        parameters: ``parameters(n_advisors) -> float64[p]``, the rule's ``params`` for an agent
            with ``n_advisors`` advisors; raises ValueError (naming the parameter) if the rule
            cannot combine that many.
    """

    id: str
    shaping: Any
    bias: Any
    label: str = ""
    description: str = ""
    parameters: Callable[[int], np.ndarray] = _any_count
    state_size: int = 0  #: Floats of per-run state the rule keeps (``state``).
    #: The step writes the reward, the episode and γ into ``state[0:3]``.
    reads_reward: bool = False
    #: The name of the per-advisor values recorded per episode ("": nothing recorded).
    logged: str = ""
    log_at: int = 0  #: Where in ``state`` those values are, one per advisor.

    def __post_init__(self):
        if not isinstance(self.id, str) or not self.id:
            raise PluginError(f"combination rule id must be a non-empty string; got {self.id!r}")
        for name in ("shaping", "bias"):
            kernel = getattr(self, name)
            if not is_compiled(kernel):
                raise PluginError(
                    f"combination rule {self.id!r}: its {name} kernel must be compiled with "
                    f"numba's @njit; got {type(kernel).__name__} {kernel!r}"
                )
        if not callable(self.parameters):
            raise PluginError(f"combination rule {self.id!r}: parameters must be callable")
        if not isinstance(self.state_size, int) or isinstance(self.state_size, bool) or (
                self.state_size < 0):
            raise PluginError(f"combination rule {self.id!r}: state_size must be an int ≥ 0; "
                              f"got {self.state_size!r}")
        if self.reads_reward and self.state_size < 3:
            raise PluginError(f"combination rule {self.id!r}: a rule that reads the reward "
                              f"needs state_size ≥ 3 (state[0:3] are the step's); got "
                              f"{self.state_size}")
        index = isinstance(self.log_at, int) and not isinstance(self.log_at, bool)
        if self.logged and not (index and 0 <= self.log_at < max(1, self.state_size)):
            raise PluginError(f"combination rule {self.id!r}: log_at must be an index into "
                              f"its state (0 to {max(1, self.state_size) - 1}); got "
                              f"{self.log_at!r}")
        if not self.label:
            object.__setattr__(self, "label", self.id)

    def params_for(self, n_advisors: int) -> np.ndarray:
        """The rule's float64 ``params`` for ``n_advisors`` advisors, checked.

        Raises:
            ValueError: the rule refuses that many advisors (its own message).
            PluginError: ``parameters`` does not return a finite 1-D float vector, or a rule
                that logs has no room in its state for one value per advisor.
        """
        if self.logged and self.log_at + n_advisors > max(1, self.state_size):
            raise PluginError(
                f"combination rule {self.id!r}: it logs one value per advisor at state"
                f"[{self.log_at}:{self.log_at + n_advisors}] but its state has "
                f"{max(1, self.state_size)} floats (state_size); log_at + the advisors "
                f"({n_advisors}) must be at most state_size")
        values = self.parameters(n_advisors)  # a ValueError is the rule's own message
        return float_vector(f"combination rule {self.id!r}: parameters", values, finite=True)


@njit(cache=True, inline="always")
def sum_shaping(f, params, state):
    """F = Σ_i f_i, in advisor order (the agent's shaping before rules existed)."""
    total = 0.0
    for i in range(f.shape[0]):
        total += f[i]
    return total


@njit(cache=True, inline="always")
def unit_bias(w, params, state, k):
    """k_i = w_i(e): every advisor's bias times its weight alone."""
    for i in range(w.shape[0]):
        k[i] = w[i]


@njit(cache=True, inline="always")
def weighted_shaping(f, params, state):
    """F = Σ_i θ_i f_i with θ = ``params`` (linear scalarization)."""
    total = 0.0
    for i in range(f.shape[0]):
        total += params[i] * f[i]
    return total


@njit(cache=True, inline="always")
def weighted_bias(w, params, state, k):
    """k_i = w_i(e) θ_i, θ_i the fixed weight of advisor i."""
    for i in range(w.shape[0]):
        k[i] = w[i] * params[i]


SUM = CombinationRule(
    "sum", shaping=sum_shaping, bias=unit_bias, label="Sum",
    description="The advisors' shaping and biases add up (each times its weight schedule).",
)


def fixed_weights(weights: Sequence[float] = ()) -> CombinationRule:
    """The ``weights`` rule: F = Σ_i θ_i f_i and θ_i times advisor i's bias.

    Args:
        weights: θ, one finite number per advisor (the agent checks the count).

    Raises:
        ValueError: ``weights`` is empty or holds a value that is not a finite number.
    """
    try:
        theta = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"weights must be finite numbers, one per advisor; got {weights!r}"
                         ) from None
    if theta.ndim != 1 or theta.size == 0 or not np.all(np.isfinite(theta)):
        raise ValueError(
            f"weights must be finite numbers, one per advisor (at least one); got {weights!r}"
        )

    def parameters(n_advisors: int) -> np.ndarray:
        if theta.size != n_advisors:
            raise ValueError(
                f"weights: the 'weights' rule needs one weight per advisor ({n_advisors}); got "
                f"{theta.size}: {theta.tolist()}"
            )
        return theta.copy()

    return CombinationRule(
        "weights", shaping=weighted_shaping, bias=weighted_bias, label="Fixed weights",
        description="F = Σ θ_i f_i and θ_i times each advisor's bias (linear scalarization).",
        parameters=parameters,
    )


combinations.register("sum", lambda: SUM)
combinations.register("weights", fixed_weights)
