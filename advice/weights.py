"""Advisor weights: how much of an advisor's shaping and bias the agent takes, episode by episode.

Each advisor i has a weight w_i(e), a function of the run's episode count e (0 in its first
episode), set at construction (``Advisor(weight=...)``) and changeable between episodes
(:meth:`advice.SarsaAgent.set_weight`). The agent adds w_i(e) F_i to the reward and
w_i(e) bias_i(s, ·) to the action values it selects on; Φ_i keeps learning whatever the weight
(so an advisor switched off and on again resumes with what it has learned). A weight of 1 is
the plain sum: while every advisor's weight is the constant 1 the agent runs a step generated
without weights (``advice.step_source.combine_source``), as fast as before weights existed.

Schedules (``Weight``), with e the episode:

==============================  ===============================================================
``Weight.constant(w)``          w
``Weight.linear(a, b, E, e0)``  a before e0, a + (b − a)(e − e0)/E over E episodes, b after
``Weight.step(a, b, e0)``       a before episode e0, b from e0 on
``Weight.off_after(E, w)``      w for the first E episodes, 0 after (``step(w, 0, E)``)
==============================  ===============================================================

The compiled step reads a schedule as an integer kind and four floats
(:func:`weight_at`); :meth:`Weight.value` is its Python twin, for checks and plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Weight", "KINDS", "weight_at", "as_weight"]

#: The schedule kinds, in the order of their integer codes in the compiled step.
KINDS = ("constant", "linear", "step")


@njit(cache=True, inline="always")
def weight_at(kind, p, episode):
    """w(e) of a schedule of ``kind`` (0 constant, 1 linear, 2 step) with floats ``p``.

    ``p = (a, b, e0, E)``: constant a; linear from a at e0 to b at e0 + E; step from a to b at
    e0.
    """
    if kind == 0:
        return p[0]
    if kind == 1:
        if episode <= p[2]:
            return p[0]
        if episode >= p[2] + p[3]:
            return p[1]
        return p[0] + (p[1] - p[0]) * ((episode - p[2]) / p[3])
    return p[0] if episode < p[2] else p[1]


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a finite number; got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number; got {value!r}")
    return value


def _episodes(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low} (episodes); got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Weight:
    """A schedule of an advisor's weight over the episodes of a run (see the module docstring).

    Build one with :meth:`constant`, :meth:`linear`, :meth:`step` or :meth:`off_after`.

    Attributes:
        kind: ``"constant"``, ``"linear"`` or ``"step"``.
        start: a, the weight at the start.
        end: b, the weight at the end (linear, step).
        at: e0, the episode where the change begins (linear) or happens (step).
        episodes: E, the episodes over which a linear schedule changes (≥ 1).
    """

    kind: str = "constant"
    start: float = 1.0
    end: float = 1.0
    at: int = 0
    episodes: int = 1

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}; got {self.kind!r}")
        object.__setattr__(self, "start", _finite("start", self.start))
        object.__setattr__(self, "end", _finite("end", self.end))
        object.__setattr__(self, "at", _episodes("at", self.at, 0))
        object.__setattr__(self, "episodes", _episodes("episodes", self.episodes, 1))

    @classmethod
    def constant(cls, weight: float) -> Weight:
        """w(e) = ``weight``."""
        weight = _finite("weight", weight)
        return cls("constant", weight, weight)

    @classmethod
    def linear(cls, start: float, end: float, episodes: int, at: int = 0) -> Weight:
        """From ``start`` at episode ``at`` to ``end`` at ``at + episodes``, linearly."""
        return cls("linear", start, end, at, episodes)

    @classmethod
    def step(cls, before: float, after: float, at: int) -> Weight:
        """``before`` in the episodes before ``at``, ``after`` from episode ``at`` on."""
        return cls("step", before, after, at)

    @classmethod
    def off_after(cls, episodes: int, weight: float = 1.0) -> Weight:
        """``weight`` for the first ``episodes`` episodes of a run, then 0 (switched off)."""
        return cls("step", weight, 0.0, _episodes("episodes", episodes, 0))

    def encode(self) -> tuple[int, np.ndarray]:
        """The schedule as the compiled step reads it: ``(kind code, float64[4])``."""
        return KINDS.index(self.kind), np.array(
            [self.start, self.end, float(self.at), float(self.episodes)]
        )

    def value(self, episode: int) -> float:
        """w(e) in episode ``episode`` (the compiled :func:`weight_at`, from Python)."""
        kind, params = self.encode()
        return float(weight_at(kind, params, float(episode)))

    def describe(self) -> str:
        """A short text of the schedule, for tables and manifests."""
        if self.kind == "constant":
            return f"{self.start:g}"
        if self.kind == "linear":
            return (f"linear {self.start:g} -> {self.end:g} over episodes {self.at}.."
                    f"{self.at + self.episodes}")
        return f"{self.start:g} until episode {self.at}, then {self.end:g}"


def as_weight(name: str, weight) -> Weight:
    """``weight`` (a number or a :class:`Weight`) as a :class:`Weight`.

    Raises:
        TypeError: ``weight`` is neither a number nor a ``Weight`` (the message names ``name``).
    """
    if isinstance(weight, Weight):
        return weight
    if isinstance(weight, bool) or not isinstance(weight, (int, float, np.integer, np.floating)):
        raise TypeError(
            f"{name} must be a number or an advice.Weight schedule (Weight.constant, .linear, "
            f".step, .off_after); got {weight!r}"
        )
    return Weight.constant(_finite(name, weight))
