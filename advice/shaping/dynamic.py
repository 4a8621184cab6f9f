"""Dynamic potential-based advice: Φ learns on −R†, and its successive values are the potential.

The paper's variant 5 (Harutyunyan et al. 2015, Eqs. 10-13): an advisor's Φ is a value
function learning on the negated advice, concurrently with Q, by on-policy TD on the agent's
own transitions (s, a, s', a'):

    R^Φ = −c R†(s, a, s')                                             (Eq. 10)
    δ^Φ_t = R^Φ + γ^Φ Φ_t(s', a') − Φ_t(s, a),  γ^Φ = ν γ            (Eq. 12)
    Φ_{t+1}(s, a) = Φ_t(s, a) + β δ^Φ_t                               (Eq. 11)

and the shaping is the difference of successive potentials,

    F = γ Φ_{t+1}(s', a') − Φ_t(s, a)                                  (Eq. 13)

which captures R† in expectation (Eq. 21). The three methods share :func:`learn_phi` (Eqs.
10-12) and differ only in their action bias; ``dynamic-pb-vf`` and ``corrected-dpba`` shape Q by
:func:`eq13` (through the kernel :func:`dynamic_shaping`), PIES does not shape Q:

* ``dynamic-pb-vf``: Q + Φ_0(s, ·), the paper's Eq. 18, which rests on the flawed Eq. 17;
* ``corrected-dpba``: Q + Φ_t(s, ·), Behboudian et al.'s (2020) corrected selection;
* ``pies``: Q learns on the true reward alone (F = 0) and acts on Q − ξ_t Φ_t(s, ·), with
  ξ_t = max(0, 1 − e / E) falling over the first E = ``xi_episodes`` episodes (Behboudian et
  al. 2020, Policy Invariant Explicit Shaping). Its Φ learns as the authors' code runs it
  (``pies_agent.py`` of their public repository): δ^Φ bootstraps on Φ_t(s', b), b drawn
  ε-greedily on Φ_t(s', ·) (ε the agent's current ε unless ``phi_epsilon`` is given; greedy
  ties broken uniformly at random, as in the agent's own selection), not on the behaviour
  action a'; and Φ stops learning once ξ = 0 (Q then learns alone, as plain Sarsa).
* ``pies-on-policy``: the same selection, with Φ learning by Eqs. 10-12 on the behaviour
  action a' in every episode, ξ = 0 or not: the library's PIES before issue 13.

Both forms are one factory, :func:`make_pies`, with the parameters ``bootstrap``
(``"phi-greedy"`` or ``"behaviour"``), ``phi_epsilon`` and ``learn_after_xi`` (an Advisor's
``method_params``).
"""

from __future__ import annotations

from functools import partial

import numpy as np
from numba import njit

from advice.methods import ShapingMethod, methods, no_shaping
from advice.rng import integer, uniform
from advice.values import add, trace_update, value

__all__ = [
    "DYNAMIC_PB_VF", "CORRECTED_DPBA", "PIES", "PIES_ON_POLICY", "PIES_BOOTSTRAPS", "make_pies",
    "learn_phi", "learn_phi_towards", "eq13", "dynamic_shaping", "initial_phi_bias",
    "current_phi_bias", "pies_bias", "pies_xi", "pies_xi_of", "subtracted_xi", "pies_learn",
    "phi_greedy_action", "PIES_XI_FORMS",
]

#: How PIES's Φ bootstraps: on an ε-greedy action on Φ(s', ·) (the authors' code), or on the
#: behaviour action a' (Eqs. 10-12 as dynamic advice learns Φ).
PIES_BOOTSTRAPS = ("phi-greedy", "behaviour")
#: How PIES's ξ is computed (:func:`make_pies`'s ``xi``).
PIES_XI_FORMS = ("exact", "subtracted")


@njit(cache=True, inline="always")
def learn_phi(tr, ctx, adv, signal, potential):
    """Φ's on-policy TD update on −c R† (Eqs. 10-12); returns Φ_t(s, a), before the update.

    With λ^Φ > 0 the update goes through Φ's eligibility traces (decay γ^Φ λ^Φ). A non-finite
    R† returns NaN and leaves Φ alone, so the step names the advisor.
    """
    return learn_phi_towards(tr, ctx, adv, signal, tr.a2)


@njit(cache=True, inline="always")
def learn_phi_towards(tr, ctx, adv, signal, b):
    """:func:`learn_phi` with δ^Φ bootstrapping on Φ_t(s', b) for the given action ``b``.

    ``b = tr.a2`` is Eq. 12 as written; PIES's authors bootstrap on an action of their own.
    Nothing bootstraps from a terminal s'.
    """
    r_dag = adv.c * signal(tr.s, tr.a, tr.s2, adv.signal_params)
    if not np.isfinite(r_dag):
        return np.nan
    phi_t_sa = value(adv.phi, tr.idx, tr.a)  # Φ_t(s, a)
    phi_t_s2a2 = 0.0 if tr.terminal else value(adv.phi, tr.idx2, b)  # Φ_t(s', b)
    delta_phi = -r_dag + adv.gamma_phi * phi_t_s2a2 - phi_t_sa  # Eqs. 10, 12
    step = adv.beta * ctx.step_scale * delta_phi
    if adv.lam == 0.0:
        add(adv.phi, tr.idx, tr.a, step)  # Eq. 11
    else:  # Eq. 11 through Φ's traces
        trace_update(
            adv.phi, adv.trace, adv.trace_list, adv.trace_count, tr.idx, tr.a,
            adv.gamma_phi * adv.lam, ctx.replacing, ctx.trace_threshold, step,
        )
    return phi_t_sa


@njit(cache=True, inline="always")
def eq13(gamma, phi_next, phi_t_sa):
    """F = γ Φ_{t+1}(s', a') − Φ_t(s, a): the difference of successive potentials (Eq. 13)."""
    return gamma * phi_next - phi_t_sa


@njit(cache=True, inline="always")
def dynamic_shaping(tr, phi_before, ctx, adv, signal, potential):
    """The shaping kernel of dynamic advice: Eq. 13 with Φ_{t+1} just learned, Φ(terminal) = 0."""
    phi_next = 0.0 if tr.terminal else value(adv.phi, tr.idx2, tr.a2)  # Φ_{t+1}(s', a')
    return eq13(ctx.gamma, phi_next, phi_before)  # Eq. 13


@njit(cache=True, inline="always")
def initial_phi_bias(state, idx, ctx, adv, signal, potential, qs):
    """qs += Φ_0(s, ·), the initial advice values (Eq. 18)."""
    for b in range(qs.shape[0]):
        qs[b] += value(adv.phi0, idx, b)


@njit(cache=True, inline="always")
def current_phi_bias(state, idx, ctx, adv, signal, potential, qs):
    """qs += Φ_t(s, ·), the current potential (Behboudian et al. 2020)."""
    for b in range(qs.shape[0]):
        qs[b] += value(adv.phi, idx, b)


@njit(cache=True, inline="always")
def pies_xi(episode, xi_episodes):
    """ξ = max(0, 1 − e / E) in the run's episode e (0 when E ≤ 0)."""
    return max(0.0, 1.0 - episode / xi_episodes) if xi_episodes > 0 else 0.0


@njit(cache=True, inline="always")
def subtracted_xi(episode, xi_episodes):
    """ξ as the authors' code computes it: 1.0 less 1/E once per episode, in floating point.

    After E subtractions it is not always 0: with E = 5 it is 5.6e-17 in episode 5 (so Φ
    learns one more episode and its tiny bias breaks the ties of Q); it is 0 (clipped) from
    the next subtraction on.
    """
    if xi_episodes <= 0:
        return 0.0
    xi = 1.0
    step = 1.0 / xi_episodes
    for _ in range(int(min(episode, xi_episodes + 1.0))):
        xi = max(0.0, xi - step)
    return xi


@njit(cache=True, inline="always")
def pies_xi_of(episode, params):
    """PIES's ξ in ``episode`` for the method's ``params``: :func:`pies_xi`, or
    :func:`subtracted_xi` where ``params[4]`` = 1 (``xi="subtracted"``)."""
    if params.shape[0] > 4 and params[4] == 1.0:
        return subtracted_xi(episode, params[0])
    return pies_xi(episode, params[0])


@njit(cache=True, inline="always")
def pies_bias(state, idx, ctx, adv, signal, potential, qs):
    """qs −= ξ Φ_t(s, ·), ξ falling linearly from 1 to 0 over ``params[0]`` episodes (PIES)."""
    xi = pies_xi_of(ctx.episode, adv.params)
    if xi > 0.0:
        for b in range(qs.shape[0]):
            qs[b] -= xi * value(adv.phi, idx, b)


@njit(cache=True, inline="always")
def phi_greedy_action(phi, idx, epsilon, rng):
    """An action ε-greedy on Φ(s, ·) (features ``idx``), drawn from the run's stream ``rng``.

    As the agent's own selection: one uniform draw decides exploration (then a uniform action),
    else the greedy action, maximal Φ, with ties broken uniformly at random (reservoir
    sampling, one draw per tie met).
    """
    n = phi.shape[1]
    if uniform(rng) < epsilon:
        return integer(rng, n)
    best = value(phi, idx, 0)
    count = 1
    choice = 0
    for b in range(1, n):
        v = value(phi, idx, b)
        if v > best:
            best = v
            count = 1
            choice = b
        elif v == best:
            count += 1
            if integer(rng, count) == 0:
                choice = b
    return choice


@njit(cache=True, inline="always")
def pies_learn(tr, ctx, adv, signal, potential):
    """PIES's Φ update; returns Φ_t(s, a), before it.

    ``params`` = (E, bootstrap, phi_epsilon, learn_after_xi, xi): with ``learn_after_xi`` = 0, Φ is
    left alone once ξ = 0; ``bootstrap`` = 1 bootstraps on an action drawn ε-greedily on
    Φ_t(s', ·) (ε = ``phi_epsilon``, or the agent's current ε when it is < 0), 0 on the
    behaviour action a' (Eq. 12). A terminal s' draws nothing.
    """
    if adv.params[3] == 0.0 and pies_xi_of(ctx.episode, adv.params) == 0.0:
        return value(adv.phi, tr.idx, tr.a)  # Φ no longer learns: Φ_t(s, a)
    if adv.params[1] == 0.0 or tr.terminal:
        return learn_phi_towards(tr, ctx, adv, signal, tr.a2)
    eps = adv.params[2] if adv.params[2] >= 0.0 else ctx.epsilon
    b = phi_greedy_action(adv.phi, tr.idx2, eps, ctx.rng)
    return learn_phi_towards(tr, ctx, adv, signal, b)


def _pies_params(params: np.ndarray, advisor) -> np.ndarray:
    """The method's ``params`` with E = the advisor's ``xi_episodes``."""
    out = params.copy()
    out[0] = float(advisor.xi_episodes)
    return out


def _pies_check(advisor, gamma: float, bootstrap: str) -> None:
    if advisor.xi_episodes < 1:
        raise ValueError(
            "xi_episodes must be an integer >= 1 for PIES (episodes over which ξ falls "
            f"from 1 to 0); got {advisor.xi_episodes!r}"
        )
    if bootstrap == "phi-greedy" and advisor.lam != 0.0:
        raise ValueError(
            f"lam must be 0 for PIES with bootstrap='phi-greedy' (Φ learns by TD(0) on an "
            f"action the agent may not take, as the authors' code does); got lam = "
            f"{advisor.lam!r}. Use method 'pies-on-policy' (bootstrap='behaviour') for Φ traces"
        )


def make_pies(
    bootstrap: str = "phi-greedy", phi_epsilon: float | None = None, learn_after_xi: bool = False,
    xi: str = "exact",
) -> ShapingMethod:
    """PIES (Behboudian et al. 2020) with the form of Φ's learning chosen.

    Args:
        bootstrap: ``"phi-greedy"`` (the default, the authors' code): δ^Φ bootstraps on an
            action drawn ε-greedily on Φ_t(s', ·); ``"behaviour"``: on the agent's next
            action a' (Eq. 12, as dynamic advice).
        phi_epsilon: ε of that draw, in [0, 1]; None (the default, the authors' code): the
            agent's own ε in the current episode (its schedule's). Only with
            ``bootstrap="phi-greedy"``.
        learn_after_xi: Whether Φ keeps learning once ξ = 0 (the authors' code: False; it no
            longer affects the agent either way).
        xi: How ξ is computed: ``"exact"`` (the default), max(0, 1 − e/E);
            ``"subtracted"``, as the authors' code: 1.0 less 1/E once per episode in floating
            point (:func:`subtracted_xi`: 5.6e-17, not 0, in episode 5 with E = 5).

    The id is ``pies`` for the Φ-greedy bootstrap and ``pies-on-policy`` for the behaviour one.
    """
    if bootstrap not in PIES_BOOTSTRAPS:
        raise ValueError(
            f"bootstrap must be one of {', '.join(map(repr, PIES_BOOTSTRAPS))} for PIES; got "
            f"{bootstrap!r}"
        )
    if phi_epsilon is not None:
        if bootstrap != "phi-greedy":
            raise ValueError(
                f"phi_epsilon applies only to bootstrap='phi-greedy' (the ε of Φ's own "
                f"action); got phi_epsilon = {phi_epsilon!r} with bootstrap={bootstrap!r}"
            )
        if (isinstance(phi_epsilon, bool) or not isinstance(phi_epsilon, (int, float))
                or not 0.0 <= phi_epsilon <= 1.0):
            raise ValueError(
                f"phi_epsilon must be a number in [0, 1] or None (the agent's ε); got "
                f"{phi_epsilon!r}"
            )
    if not isinstance(learn_after_xi, bool):
        raise ValueError(f"learn_after_xi must be True or False; got {learn_after_xi!r}")
    if xi not in PIES_XI_FORMS:
        raise ValueError(f"xi must be one of {', '.join(map(repr, PIES_XI_FORMS))} for PIES; "
                         f"got {xi!r}")
    greedy = bootstrap == "phi-greedy"
    eps_text = "the agent's ε" if phi_epsilon is None else f"ε = {phi_epsilon:g}"
    form = f"Φ on an ε-greedy action on Φ(s', ·) ({eps_text})" if greedy else "Φ on a'"
    form += ", learning after ξ = 0" if learn_after_xi else ", frozen at ξ = 0"
    if xi == "subtracted":
        form += ", ξ less 1/E per episode in floating point"
    default = xi == "exact" and ((greedy and phi_epsilon is None and not learn_after_xi) or (
        not greedy and learn_after_xi))
    label = ("PIES" if greedy else "PIES on-policy") if default else f"PIES ({form})"
    params = np.array([
        0.0, 1.0 if greedy else 0.0, -1.0 if phi_epsilon is None else float(phi_epsilon),
        1.0 if learn_after_xi else 0.0, 1.0 if xi == "subtracted" else 0.0,
    ])

    return ShapingMethod(
        "pies" if greedy else "pies-on-policy",
        bias=pies_bias,
        learn=pies_learn,
        shaping=no_shaping,
        label=label,
        description=f"PIES: Q on the true reward, acting on Q − ξ_t Φ, ξ_t 1 → 0; {form} "
        "(Behboudian et al. 2020).",
        needs_signal=True,
        learns_phi=True,
        check=partial(_pies_check, bootstrap=bootstrap),
        parameters=partial(_pies_params, params),
    )


DYNAMIC_PB_VF = ShapingMethod(
    "dynamic-pb-vf",
    bias=initial_phi_bias,
    learn=learn_phi,
    shaping=dynamic_shaping,
    label="Dynamic (PB) VF advice",  # the paper's name (Table 1, Fig. 1)
    description="Dynamic PB value-function advice: Φ learns on −c R†, F by Eq. 13 (variant 5).",
    needs_signal=True,
    learns_phi=True,
)
CORRECTED_DPBA = ShapingMethod(
    "corrected-dpba",
    bias=current_phi_bias,
    learn=learn_phi,
    shaping=dynamic_shaping,
    label="Corrected DPBA",
    description="Dynamic PB VF advice acting on Q + Φ_t, the current potential (Behboudian "
    "et al. 2020).",
    needs_signal=True,
    learns_phi=True,
)
#: PIES as the authors' code runs it (the default of ``pies``).
PIES = make_pies()
#: PIES with Φ learning on the behaviour action in every episode (``pies-on-policy``).
PIES_ON_POLICY = make_pies(bootstrap="behaviour", learn_after_xi=True)
methods.register("dynamic-pb-vf", lambda: DYNAMIC_PB_VF)
methods.register("corrected-dpba", lambda: CORRECTED_DPBA)
methods.register("pies", make_pies)
methods.register("pies-on-policy", make_pies, bootstrap="behaviour", learn_after_xi=True)
