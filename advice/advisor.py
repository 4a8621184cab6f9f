"""An advisor: one signal (or potential) with one shaping method and its own parameters."""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field, fields
from typing import Any

from advice import shaping as _builtin_methods  # noqa: F401 - registers the built-in methods
from advice.methods import ShapingMethod, methods
from advice.potentials import StatePotential, potentials
from advice.signals import AdviceSignal, signals
from advice.validation import check_int, check_number
from advice.weights import Weight, as_weight

__all__ = [
    "ADVISOR_PARAMETERS", "Advisor", "ParameterRange", "check_advisor_parameter",
    "variant_advisors",
]


@dataclass(frozen=True)
class ParameterRange:
    """The values an advisor parameter allows: a finite number in ``[low, high]`` (``low``
    excluded if ``low_open``; None: unbounded), or an integer from ``low`` if ``integer``."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    integer: bool = False

    def check(self, name: str, value) -> float | int:
        """``value`` as a float (an int if :attr:`integer`); ValueError naming ``name``, the
        value and the range."""
        if self.integer:
            return check_int(name, value, low=self.low, high=self.high)
        return check_number(name, value, self.low, self.high, low_open=self.low_open)


#: The numeric parameters of an advisor and their ranges: the one definition that
#: :class:`Advisor` and every study config holding an advisor's parameter check against.
ADVISOR_PARAMETERS = {
    "c": ParameterRange(),
    "beta": ParameterRange(0.0, 1.0, low_open=True),
    "nu": ParameterRange(0.0, 1.0),
    "lam": ParameterRange(0.0, 1.0),
    "phi_init": ParameterRange(),
    "xi_episodes": ParameterRange(0, integer=True),
}


def check_advisor_parameter(parameter: str, value, name: str | None = None) -> float | int:
    """``value`` of the advisor parameter ``parameter`` (a key of :data:`ADVISOR_PARAMETERS`),
    checked against its range.

    Args:
        parameter: The advisor's parameter (``"beta"``).
        value: The value given.
        name: What the error calls it (a config's field, ``"grid_beta"``); default
            ``parameter``.

    Raises:
        ValueError: ``value`` is out of range (the message names ``name``, the value and the
            range), or ``parameter`` is not an advisor parameter.
    """
    if parameter not in ADVISOR_PARAMETERS:
        raise ValueError(f"{parameter!r} is not an advisor parameter; they are: "
                         f"{', '.join(ADVISOR_PARAMETERS)}")
    return ADVISOR_PARAMETERS[parameter].check(parameter if name is None else name, value)


@dataclass
class Advisor:
    """One source of advice and how it shapes the agent's reward.

    Several advisors can advise one agent: by default (the ``sum`` combination rule) their
    shaping rewards add up, and so do their action biases, each times the advisor's
    ``weight`` (a number or a :class:`advice.Weight` schedule over episodes). Each advisor that
    learns keeps its own Φ value function.

    Once an agent uses the advisor, setting ``c``, ``beta``, ``nu``, ``lam`` or ``weight``
    takes effect in that agent (from its next step); the other fields are fixed then, and
    setting one raises ``AttributeError``.

    Args:
        method: A shaping method id (``advice.methods.ids()``) or object.
        signal: The advice signal R† (id or object); needed by methods that read one.
        potential: The state potential Φ(s) (id or object); needed by ``static-pb``.
        c: Scale of the signal, R† = c · signal (paper: c = 1 grid, 0.1 cart-pole).
        beta: Step size of Φ's TD update (Eq. 11), in (0, 1].
        nu: Φ's discount is γ^Φ = ν γ (paper's outlook); ν = 1 is the paper's setting.
        phi_init: Initial value of every Φ weight (Φ_0 of Eq. 18).
        lam: λ^Φ of Φ's eligibility traces. Default 0: Φ learns by Eq. 11 as written (TD(0)).
        xi_episodes: PIES only: episodes over which its weight ξ falls from 1 to 0 (> 0).
        method_params: The method's own parameters when given by id (its factory's keywords).
        signal_params: Overrides for the signal when given by id.
        potential_params: Overrides for the potential when given by id.
        name: Label for results and messages (default: the method id and the signal's or
            potential's id, ``"dynamic-pb-vf(grid/right-down-v0)"``; an agent makes repeated
            names distinct with ``#2``, ``#3``, ...).
        weight: The advisor's weight w(e) on its shaping and its bias: a number (constant) or a
            :class:`advice.Weight` schedule over the run's episodes (linear, step, off after E
            episodes). Default 1: the advisor as it is. Φ learns whatever the weight.
    """

    method: str | ShapingMethod
    signal: str | AdviceSignal | None = None
    potential: str | StatePotential | None = None
    c: float = 1.0
    beta: float = 0.1
    nu: float = 1.0
    phi_init: float = 0.0
    lam: float = 0.0
    xi_episodes: int = 0
    signal_params: dict[str, Any] = field(default_factory=dict)
    potential_params: dict[str, Any] = field(default_factory=dict)
    method_params: dict[str, Any] = field(default_factory=dict)
    name: str | None = None
    weight: float | Weight = 1.0

    def __post_init__(self):
        signal_id = self.signal if isinstance(self.signal, str) else None
        potential_id = self.potential if isinstance(self.potential, str) else None
        if isinstance(self.method, str):
            self.method = methods.make(self.method, **self.method_params)
        if not isinstance(self.method, ShapingMethod):
            raise TypeError(f"method must be a method id or ShapingMethod; got {self.method!r}")
        m = self.method
        object.__setattr__(self, "_ids", {"signal": signal_id, "potential": potential_id})
        if isinstance(self.signal, str):
            self.signal = signals.make(self.signal, **self.signal_params)
        if isinstance(self.potential, str):
            self.potential = potentials.make(self.potential, **self.potential_params)
        if m.needs_signal and self.signal is None:
            raise ValueError(
                f"method {m.id!r} needs an advice signal: pass signal=<id>; "
                f"known: {', '.join(signals.ids())}"
            )
        if m.needs_potential and self.potential is None:
            raise ValueError(
                f"method {m.id!r} needs a state potential: pass potential=<id>; "
                f"known: {', '.join(potentials.ids())}"
            )
        if self.signal is None:
            self.signal = signals.make("zero")
        if self.potential is None:
            self.potential = potentials.make("zero")
        if not isinstance(self.signal, AdviceSignal):
            raise TypeError(f"signal must be an AdviceSignal or an id; got {self.signal!r}")
        if not isinstance(self.potential, StatePotential):
            raise TypeError(f"potential must be a StatePotential or an id; got {self.potential!r}")
        if m.signal_as_potential and self.signal.uses_next_state:
            raise ValueError(
                f"method {m.id!r} uses the signal as a state-action potential Φ(s, a), but "
                f"signal {self.signal.name} depends on the next state; use a signal of (s, a) "
                "or the 'dynamic-pb-vf' method"
            )
        for name in _LIVE:
            setattr(self, name, _checked(name, getattr(self, name)))
        self.phi_init = check_advisor_parameter("phi_init", self.phi_init)
        self.xi_episodes = check_advisor_parameter("xi_episodes", self.xi_episodes)
        m.check(self, 1.0)  # the method's own checks (the agent repeats them with its γ)
        if self.name is None:
            source = (signal_id or self.signal.name) if m.needs_signal else (
                (potential_id or self.potential.name) if m.needs_potential else None)
            self.name = m.id if source is None else f"{m.id}({source})"
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string; got {self.name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        agents = [a for a in (r() for r in self.__dict__.get("_agents", ())) if a is not None]
        if not agents or name.startswith("_"):
            object.__setattr__(self, name, value)
            return
        if name in _LIVE:
            object.__setattr__(self, name, _checked(name, value))
            for agent in agents:
                agent._advisor_changed(self)
            return
        if name in _FIELDS:
            raise AttributeError(
                f"advisor {self.name!r}: {name} cannot change once an agent uses the advisor "
                f"(it is compiled into the agent's step or its Φ); only {', '.join(_LIVE)} can "
                "(see SarsaAgent.set_weight), or build a new Advisor and agent"
            )
        object.__setattr__(self, name, value)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_agents", None)  # a copy or a pickle is used by no agent yet
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def _bind(self, agent) -> None:
        """Make later changes of ``c``, ``beta``, ``nu``, ``lam``, ``weight`` reach ``agent``."""
        refs = [r for r in self.__dict__.get("_agents", ()) if r() is not None]
        refs.append(weakref.ref(agent))
        object.__setattr__(self, "_agents", refs)

    def describe(self) -> dict[str, Any]:
        """Plain data describing the advisor (for manifests and tables)."""
        return {
            "name": self.name,
            "method": self.method.id,
            "signal": self.signal.name,
            "potential": self.potential.name,
            "c": self.c,
            "beta": self.beta,
            "nu": self.nu,
            "phi_init": self.phi_init,
            "lam": self.lam,
            "weight": self.weight.describe(),
        }

    def to_dict(self) -> dict[str, Any]:
        """The advisor as JSON-able data that :meth:`from_dict` rebuilds: plugin ids and
        parameters (what :meth:`advice.SarsaAgent.save` records).

        Raises:
            ValueError: a signal or potential the method reads was given as an object, not by
                its registry id (register it, and give its id).
        """
        ids = dict(self.__dict__.get("_ids", {}))
        for kind in ("signal", "potential"):
            needed = getattr(self.method, f"needs_{kind}")
            if needed and ids.get(kind) is None:
                raise ValueError(
                    f"advisor {self.name!r}: its {kind} {getattr(self, kind).name} was given as "
                    f"an object, not a registry id, so it cannot be rebuilt from a file; "
                    f"register it ({kind}s.register) and give its id"
                )
            if not needed:
                ids[kind] = None
        return {
            "method": self.method.id, "method_params": dict(self.method_params),
            "signal": ids["signal"], "signal_params": dict(self.signal_params),
            "potential": ids["potential"], "potential_params": dict(self.potential_params),
            "c": self.c, "beta": self.beta, "nu": self.nu, "phi_init": self.phi_init,
            "lam": self.lam, "xi_episodes": self.xi_episodes, "name": self.name,
            "weight": {f.name: getattr(self.weight, f.name) for f in fields(self.weight)},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Advisor:
        """The advisor that :meth:`to_dict` described, its plugins made by id."""
        data = dict(data)
        data["weight"] = Weight(**data["weight"])
        return cls(**data)


#: Fields that may change after an agent uses the advisor (they are read from its tables).
_LIVE = ("c", "beta", "nu", "lam", "weight")
_FIELDS = frozenset(f.name for f in fields(Advisor))


def _checked(name: str, value: Any) -> Any:
    """``value`` of live field ``name``, checked (the errors name the field)."""
    if name in ADVISOR_PARAMETERS:
        return check_advisor_parameter(name, value)
    return as_weight("weight", value)


def variant_advisors(
    method: str, signal: str, potential: str, static_scale: float, xi_episodes: int = 1,
    method_params: dict[str, Any] | None = None, **advisor_params,
) -> list[Advisor]:
    """The advisors of one of the paper's variants: none for a method that reads nothing
    (``base``), the state potential for one that reads a potential (``static-pb``), the signal
    for every other (PIES with its ``xi_episodes``); plugin methods work alike.

    Args:
        method: A shaping method id.
        signal: The signal id the signal-based methods use.
        potential: The potential id ``static-pb`` uses, with ``scale=static_scale``.
        xi_episodes: Read by PIES only.
        method_params: The method's own parameters (its factory's keywords).
        **advisor_params: Further :class:`Advisor` parameters (c, beta, nu, lam).
    """
    method_params = dict(method_params or {})
    m = methods.make(method, **method_params)
    if not (m.needs_signal or m.needs_potential):
        return []
    if m.needs_potential:
        return [Advisor(method, potential=potential, potential_params={"scale": static_scale},
                        method_params=method_params)]
    advisor_params["xi_episodes"] = xi_episodes  # read by PIES, ignored by the others
    return [Advisor(method, signal=signal, method_params=method_params, **advisor_params)]
