"""The compiled learning step: ε-greedy Sarsa on Q plus advisors' shaping and biases.

One run's transition ``(s, a, r, s')`` is processed by :func:`transition`, in the order the
equations need (the paper's Eqs. 10-13 for dynamic advice):

1. choose ``a'`` at ``s'`` ε-greedily on Q(s', ·) + Σ_i k_i bias_i(s', ·) (skipped if
   terminal), k_i = w_i(e) θ_i: advisor i's weight in the run's episode e
   (:mod:`advice.weights`) times the combination rule's factor (:mod:`advice.combinations`;
   1 for the default ``sum``);
2. for each advisor i: its method's ``learn`` updates its Φ, if it has one, and returns
   Φ_t(s, a), the value before the update (dynamic advice: δ^Φ = −c R†(s, a, s') +
   γ^Φ Φ_t(s', a') − Φ_t(s, a) at step β, Eqs. 10-12); then its ``shaping`` gives F_i (Eq. 13
   for dynamic advice: F = γ Φ_{t+1}(s', a') − Φ_t(s, a)), and f_i = w_i(e) F_i;
3. update Q with δ = r + F + γ Q(s', a') − Q(s, a) at step α (Eqs. 4-6), F the rule's
   combination of the f_i (``sum``: F = Σ_i f_i).

With ``Constants.diagnostics`` set, each advisor's preferences are counted too: at every state
where an action is chosen, whether its bias prefers some actions and whether the chosen one is
among those it prefers most (``Traces.follow``).

The step has no branch per method: it calls the advisors' method kernels (``advice.methods``
gives their protocol) through three dispatch functions, ``bias_of(adv, i, ...)``,
``learn_of(adv, i, ...)`` and ``shaping_of(adv, i, ...)``, which call advisor ``i``'s kernels
with its signal and potential (``adv`` the advisors' table: the generic step,
:mod:`advice.generic_step`, finds the kernels there; the specialised one has them as
globals). Those and the environment's and features' kernels are arguments of the
functions here; :mod:`advice.step_cache` generates, for each set of plugins, a module whose
entry points pass them in as globals, so the whole specialised step is cached on disk by numba.
The functions that receive kernels are inlined (``inline="always"``) into those entry points:
a compiled function passed on as a value to a function that is not inlined would make numba
refuse to cache the result.

With λ > 0 the updates go through eligibility traces (:mod:`advice.values`); traces start at 0
in every episode, and so does each advisor's method memory. At a terminal s' nothing
bootstraps: Q(s', ·) = Φ(s', ·) = 0 and the state potential of s' is 0. A truncated s' (time
limit) is not terminal: it bootstraps like any other.

Values are linear in sparse binary features (``advice.features``): Q(s, a) = Σ_j w[idx_j, a];
the step size is divided by the number of active features when ``divide`` is set.

The loop works on borrowed views of its arrays (:mod:`advice.borrowed`): without them numba
would count references with some 80 atomic operations per step, more than the step costs.

Every array on this path leads with the run axis; :func:`run_episodes` advances all runs, each
with its own random stream (which the environment's kernels receive too), so a run's results do
not depend on the others.

The readable reference this step matches bit for bit: :mod:`experiments.benchmarks.reference`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from advice.borrowed import borrowed
from advice.protocol import AdvisorView, Context, Traces, Transition
from advice.rng import integer, uniform
from advice.values import learn, reset_traces, value
from advice.weights import weight_at

__all__ = [
    "transition", "first_action", "run_episodes", "learn_batch", "act_batch", "decay",
    "epsilon_at", "greedy_action", "advisor_view", "step_context", "keep_alive", "covered",
    "mark_uncovered", "decay_alpha",
    "NONFINITE_ADVICE", "NONFINITE_Q", "NOT_COVERED",
]

# Error codes written to ``status`` (0 = fine); the advisor index is added.
NONFINITE_ADVICE = 1_000
NONFINITE_Q = 3_000
NOT_COVERED = 4_000  # a state the features do not cover (an index outside the weights)


@njit(cache=True, inline="always")
def epsilon_at(constants, episode):
    """ε of a run in its ``episode``-th episode: ε_0 → ε_final linearly over E episodes."""
    eps0 = constants.epsilon
    if constants.epsilon_episodes <= 0:
        return eps0
    frac = min(1.0, episode / constants.epsilon_episodes)
    return eps0 + (constants.epsilon_final - eps0) * frac


@njit(cache=True, inline="always")
def greedy_action(row, rng):
    """argmax of ``row``, ties broken uniformly at random by reservoir sampling.

    One draw per tie met with the best so far: the agent's greedy choice, and the ensemble
    rules' (:mod:`advice.ensemble_rules`), so that a rule acting on one member's values draws
    as :class:`advice.SarsaAgent` does.
    """
    best = row[0]
    count = 1
    choice = 0
    for b in range(1, row.shape[0]):
        if row[b] > best:
            best = row[b]
            count = 1
            choice = b
        elif row[b] == best:
            count += 1
            if integer(rng, count) == 0:  # reservoir sampling: uniform over the ties
                choice = b
    return choice


@njit(cache=True, inline="always")
def _select(qs, epsilon, rng):
    """ε-greedy on ``qs`` with ties among the maxima broken uniformly at random."""
    if uniform(rng) < epsilon:
        return integer(rng, qs.shape[0])
    return greedy_action(qs, rng)


@njit(inline="always")
def advisor_view(adv, i, phi, phi0, tr):
    """Advisor ``i`` of this run as its method kernels see it (:class:`AdvisorView`)."""
    return AdvisorView(
        adv.c[i], adv.beta[i], adv.gamma_phi[i], adv.lam[i], adv.params[i],
        adv.signal_params[i], adv.potential_params[i], phi[i], phi0[i], tr.phi_trace[i],
        tr.phi_list[i], tr.phi_count[i:i + 1], tr.memory[i],
    )


@njit(inline="always")
def step_context(constants, scale, tr, rng):
    """The :class:`Context` the method kernels get at this run's step."""
    return Context(
        constants.gamma, scale, constants.replacing, constants.trace_threshold,
        tr.episode[0], rng, epsilon_at(constants, tr.episode[0]),
    )


@njit(inline="always")
def _weight(adv, i, episode):
    """w_i(e): advisor ``i``'s weight in the run's episode ``e`` (:mod:`advice.weights`)."""
    return weight_at(adv.weight_kind[i], adv.weight_params[i], episode)


@njit(inline="always")
def _scores(bias_of, combine_bias, state, idx, q, phi, phi0, adv, tr, ctx, qs, qb):
    """Q(s, ·) + Σ_i k_i bias_i(s, ·) into ``qs``, k_i = w_i(e) × the rule's factor of i.

    A factor of 1 (the plain sum) lets the bias kernel add to ``qs`` itself, as it always did;
    another goes through the scratch ``qb`` (A,); a factor of 0 skips the advisor.
    """
    n_actions = qs.shape[0]
    for b in range(n_actions):
        qs[b] = value(q, idx, b)
    for i in range(adv.c.shape[0]):
        k = combine_bias(adv, tr.weight[i], i)  # w_i(e) θ_i
        if k == 1.0:
            bias_of(adv, i, state, idx, ctx, advisor_view(adv, i, phi, phi0, tr), qs)
        elif k != 0.0:
            for b in range(n_actions):
                qb[b] = 0.0
            bias_of(adv, i, state, idx, ctx, advisor_view(adv, i, phi, phi0, tr), qb)
            for b in range(n_actions):
                qs[b] += k * qb[b]


@njit(inline="always")
def no_follow(bias_of, state, idx, phi, phi0, adv, tr, ctx, action, qb):
    """No diagnostics: the step's ``follow_of`` without ``Constants.diagnostics``."""


@njit(inline="always")
def count_follow(bias_of, state, idx, phi, phi0, adv, tr, ctx, action, qb):
    """Diagnostics: per advisor, whether its bias at ``state`` prefers some actions (is not
    flat), and if so whether ``action`` is one of those it prefers most; counted in
    ``tr.follow`` (opinions, followed)."""
    n_actions = qb.shape[0]
    for i in range(adv.c.shape[0]):
        for b in range(n_actions):
            qb[b] = 0.0
        bias_of(adv, i, state, idx, ctx, advisor_view(adv, i, phi, phi0, tr), qb)
        high = qb[0]
        low = qb[0]
        for b in range(1, n_actions):
            high = max(high, qb[b])
            low = min(low, qb[b])
        if high > low:
            tr.follow[i, 0] += 1.0
            if qb[action] == high:
                tr.follow[i, 1] += 1.0


@njit(inline="always")
def first_action(bias_of, combine_bias, follow_of, state, idx, q, phi, phi0, adv, constants, rng,
                 qs, qb, tr):
    """The action of one run in the first state of an episode (traces, memory and the
    diagnostics' counts start at 0; the advisors' weights w_i(e) are read for the episode).

    ``follow_of`` counts the advisors' preferences (:func:`count_follow`, with diagnostics)
    or does nothing (:func:`no_follow`), as in :func:`transition`.
    """
    reset_traces(tr.q_trace, tr.q_list, tr.q_count)
    for i in range(adv.c.shape[0]):
        tr.weight[i] = _weight(adv, i, tr.episode[0])  # w_i(e) for this episode
        tr.memory[i, :] = 0.0
        if tr.phi_count[i] > 0:
            reset_traces(tr.phi_trace[i], tr.phi_list[i], tr.phi_count[i:i + 1])
    scale = 1.0 / idx.shape[0] if constants.divide else 1.0
    ctx = step_context(constants, scale, tr, rng)
    _scores(bias_of, combine_bias, state, idx, q, phi, phi0, adv, tr, ctx, qs, qb)
    a = _select(qs, epsilon_at(constants, tr.episode[0]), rng)
    if constants.diagnostics:
        tr.follow[:, :] = 0.0
        follow_of(bias_of, state, idx, phi, phi0, adv, tr, ctx, a, qb)
    return a


@njit(inline="always")
def transition(
    bias_of, learn_of, shaping_of, combine_shaping, combine_bias, follow_of, s, a, reward, s2,
    terminal, idx, idx2, q, phi, phi0, adv, constants, alpha, rng, qs, qb, f_out, tr,
):
    """Learn from one run's transition and return ``(a', status)``.

    Args:
        bias_of, learn_of, shaping_of: The advisors' method kernels, by advisor index.
        combine_shaping, combine_bias: The combination rule's kernels with the advisors'
            weights (:func:`advice.step_cache.combine_source`).
        follow_of: :func:`count_follow` with diagnostics, else :func:`no_follow`.
        s, s2: State before and after (float64[d]); ``idx``, ``idx2`` their active features.
        a: Action taken; ``reward``: environment reward; ``terminal``: s2 is terminal.
        q: This run's Q weights (F, A); ``phi``/``phi0``: its advisors' Φ and Φ_0 (n, F, A).
        adv: The advisors' constants (:class:`advice.protocol.AdvisorTable`).
        constants: The learning constants (:class:`advice.protocol.Constants`).
        alpha: This run's α. rng: This run's random stream. ``qs``, ``qb``: scratch (A,).
        f_out: Shaping per advisor, w_i(e) F_i (output). ``tr``: this run's :class:`Traces`.

    Returns:
        ``a'`` (0 when terminal) and a status code (0, or an error code + advisor index).
    """
    gamma = constants.gamma
    scale = 1.0 / idx.shape[0] if constants.divide else 1.0
    ctx = step_context(constants, scale, tr, rng)
    a2 = np.int64(0)
    if not terminal:
        _scores(bias_of, combine_bias, s2, idx2, q, phi, phi0, adv, tr, ctx, qs, qb)
        a2 = _select(qs, ctx.epsilon, rng)
        # diagnostics (count_follow) or nothing (no_follow), chosen when the step is generated:
        # not compiled in at all without them, which keeps the step's speed
        follow_of(bias_of, s2, idx2, phi, phi0, adv, tr, ctx, a2, qb)
    step = Transition(s, a, s2, a2, terminal, idx, idx2)
    status = np.int64(0)
    f_total = 0.0
    for i in range(adv.c.shape[0]):
        view = advisor_view(adv, i, phi, phi0, tr)
        phi_before = learn_of(adv, i, step, ctx, view)  # Φ_t(s, a); Φ learns (Eqs. 10-12)
        f = shaping_of(adv, i, step, phi_before, ctx, view)  # e.g. Eq. 13
        if not (np.isfinite(f) and np.isfinite(phi_before)):
            status = np.int64(NONFINITE_ADVICE + i)
        # f_i = w_i(e) F_i, folded into the rule's F (e.g. F += f_i)
        f_i, f_total = combine_shaping(adv, f_total, i, tr.weight[i], f)
        f_out[i] = f_i
    q_sa = value(q, idx, a)
    q_s2a2 = 0.0 if terminal else value(q, idx2, a2)
    delta = reward + f_total + gamma * q_s2a2 - q_sa  # Eq. 5 on R + F (Eq. 6)
    if not np.isfinite(delta) and status == 0:
        status = np.int64(NONFINITE_Q)
    # Eq. 4, through Sarsa(λ) traces when λ > 0
    learn(
        q, tr.q_trace, tr.q_list, tr.q_count, idx, a, gamma * constants.lam,
        constants.replacing, constants.trace_threshold, alpha * scale * delta,
    )
    return a2, status


@njit(cache=True)
def decay(alpha, t, tau, form):
    """One decay of α: exponential α τ, literal α τ^t (paper's α_{t+1} = τ^t α_t), constant."""
    if form == 0:
        return alpha * tau
    if form == 1:
        return alpha * tau**t
    return alpha


@njit(inline="always")
def decay_alpha(alpha, alpha_t, r, tau, form):
    """Run ``r``'s α decays once (:func:`decay`, its ``t`` counted in ``alpha_t``)."""
    alpha_t[r] += 1
    alpha[r] = decay(alpha[r], alpha_t[r] - 1, tau, form)


@njit(cache=True, inline="never")
def keep_alive(*arrays):
    """Nothing: a last use that keeps ``arrays`` alive while borrowed views point into them."""
    return None


@njit(inline="always")
def covered(feat_index, feat_covers, state, feat_params, idx, n_features):
    """Write the active features of ``state`` into ``idx``; whether the features cover it."""
    feat_index(state, feat_params, idx)
    return feat_covers(idx, n_features)


@njit(inline="always")
def mark_uncovered(feat_index, feat_covers, states, active, feat_params, idx, n_features,
                   status):
    """Index the state of every ``active`` run into its row of ``idx`` (R, n_active); set
    ``status`` to ``NOT_COVERED`` where the features do not cover it; whether any was not."""
    bad = False
    for r in range(states.shape[0]):
        if active[r] and not covered(feat_index, feat_covers, states[r], feat_params, idx[r],
                                     n_features):
            status[r] = NOT_COVERED
            bad = True
    return bad


@njit(inline="always")
def _run_traces(t, r):
    """Run ``r``'s rows of the :class:`Traces` ``t``."""
    return Traces(
        t.q_trace[r], t.q_list[r], t.q_count[r], t.phi_trace[r], t.phi_list[r],
        t.phi_count[r], t.memory[r], t.episode[r], t.weight[r], t.follow[r],
    )


@njit(inline="always")
def run_episodes(
    env_step, env_reset, feat_index, feat_covers, bias_of, learn_of, shaping_of, combine_shaping,
    combine_bias, follow_of, env_params, state_dim, max_steps, feat_params, n_active,
    q, phi, phi0, adv, constants, alpha, alpha_t, schedule, rng, traces,
    first_episode, n_episodes, outputs, status,
):
    """Run ``n_episodes`` episodes of every run (runs one after another: each has its own stream).

    Results of episode ``e`` (counted from ``first_episode``) go to column
    ``first_episode + e`` of the outputs, whose arrays keep one layout (and one compilation).
    The environment's kernels are ``env_reset(state, params, rng)`` and
    ``env_step(state, action, params, rng) -> (reward, terminated)`` with the run's stream.

    Per-run arrays (leading axis = run): ``q`` (R, F, A), ``phi``/``phi0`` (R, n, F, A),
    ``alpha`` and ``alpha_t`` (R,) the step size and its decay count, ``schedule`` the tuple
    ``(tau, every, form)`` of its decay, ``rng`` (R, 4),
    ``traces`` the :class:`Traces`; ``outputs`` is the tuple ``(out_steps, out_return,
    out_shaping, out_follow)`` (one argument: a call of more than 30 arguments would be
    compiled by Python as a call with ``*args``, which numba cannot inline), with
    ``out_steps``/``out_return`` (R, n_episodes),
    ``out_shaping`` (R, n_episodes, n) the summed shaping w_i(e) F_i of each advisor,
    ``out_follow`` (R, n_episodes, n, 2) the diagnostics' counts of each advisor (when
    ``constants.diagnostics``: steps it preferred some actions, steps its preferred action was
    taken), ``status`` (R,) nonzero if a run stopped on a non-finite value.
    """
    tau, every, form = schedule  # α's decay (advice.schedules.StepSize.codes)
    runs = q.shape[0]
    n_actions = q.shape[2]
    n_adv = phi.shape[1]
    # Borrowed views (no reference counting in the step loop): the caller holds the arrays.
    adv, constants, env_params, feat_params = borrowed((adv, constants, env_params, feat_params))
    alpha, alpha_t, status = borrowed((alpha, alpha_t, status))
    out_steps, out_return, out_shaping, out_follow = borrowed(outputs)
    traces = borrowed(traces)
    for r in range(runs):
        # This run's views, made once.
        tr = borrowed(_run_traces(traces, r))
        q_r, phi_r, phi0_r, rng_r = borrowed((q[r], phi[r], phi0[r], rng[r]))
        floats = np.zeros(2 * state_dim + 2 * n_actions + 2 * n_adv)  # s, s', Q(s', ·), qb,
        # f and its sum over the episode
        ints = np.zeros(2 * n_active, dtype=np.int64)  # scratch: active features of s, s'
        s = borrowed(floats[:state_dim])
        s2 = borrowed(floats[state_dim:2 * state_dim])
        qs = borrowed(floats[2 * state_dim:2 * state_dim + n_actions])
        qb = borrowed(floats[2 * state_dim + n_actions:2 * state_dim + 2 * n_actions])
        f_out = borrowed(floats[2 * state_dim + 2 * n_actions:2 * state_dim + 2 * n_actions
                                + n_adv])
        f_sum = borrowed(floats[2 * state_dim + 2 * n_actions + n_adv:])
        idx = borrowed(ints[:n_active])
        idx2 = borrowed(ints[n_active:])
        for ep in range(first_episode, first_episode + n_episodes):
            if status[r] != 0:
                break
            env_reset(s, env_params, rng_r)
            if not covered(feat_index, feat_covers, s, feat_params, idx, q_r.shape[0]):
                status[r] = NOT_COVERED
                break
            a = first_action(
                bias_of, combine_bias, follow_of, s, idx, q_r, phi_r, phi0_r, adv, constants,
                rng_r, qs, qb, tr,
            )
            steps = 0
            ret = 0.0
            for i in range(n_adv):
                f_sum[i] = 0.0
            while True:
                for j in range(state_dim):
                    s2[j] = s[j]
                reward, terminal = env_step(s2, a, env_params, rng_r)
                steps += 1
                if not covered(feat_index, feat_covers, s2, feat_params, idx2, q_r.shape[0]):
                    status[r] = NOT_COVERED
                    break
                a2, st = transition(
                    bias_of, learn_of, shaping_of, combine_shaping, combine_bias, follow_of, s, a,
                    reward, s2,
                    terminal, idx, idx2, q_r, phi_r, phi0_r, adv, constants, alpha[r], rng_r,
                    qs, qb, f_out, tr,
                )
                ret += reward
                for i in range(n_adv):
                    f_sum[i] += f_out[i]
                if every == 1:
                    decay_alpha(alpha, alpha_t, r, tau, form)
                if st != 0:
                    status[r] = st
                    break
                if terminal or steps >= max_steps:
                    break
                for j in range(state_dim):
                    s[j] = s2[j]
                for j in range(n_active):
                    idx[j] = idx2[j]
                a = a2
            out_steps[r, ep] = steps
            out_return[r, ep] = ret
            for i in range(n_adv):
                out_shaping[r, ep, i] += f_sum[i]
            if constants.diagnostics:
                for i in range(n_adv):
                    out_follow[r, ep, i, 0] = tr.follow[i, 0]
                    out_follow[r, ep, i, 1] = tr.follow[i, 1]
            tr.episode[0] += 1
            if every == 0:
                decay_alpha(alpha, alpha_t, r, tau, form)
        keep_alive(floats, ints)  # the scratch the borrowed views point into


@njit(inline="always")
def act_batch(
    feat_index, feat_covers, bias_of, combine_bias, follow_of, states, active, idx, q, phi, phi0,
    adv, constants, rng, actions, feat_params, traces, status,
):
    """First actions of the ``active`` runs (``states`` (R, d)); writes ``actions`` (R,).

    If any active run's state is not covered by the features, its ``status`` is set to
    ``NOT_COVERED`` and no run is touched.
    """
    scratch = np.empty(2 * q.shape[2])
    qs = borrowed(scratch[:q.shape[2]])
    qb = borrowed(scratch[q.shape[2]:])
    states, active, idx, q, phi, phi0, adv, constants, rng, actions, feat_params, status = (
        borrowed((states, active, idx, q, phi, phi0, adv, constants, rng, actions, feat_params,
                  status))
    )
    traces = borrowed(traces)
    bad = mark_uncovered(feat_index, feat_covers, states, active, feat_params, idx,
                         q.shape[1], status)
    for r in range(states.shape[0]):
        if bad or not active[r]:
            continue
        actions[r] = first_action(
            bias_of, combine_bias, follow_of, states[r], idx[r], q[r], phi[r], phi0[r], adv,
            constants, rng[r], qs, qb, _run_traces(traces, r),
        )
    keep_alive(scratch)


@njit(inline="always")
def learn_batch(
    feat_index, feat_covers, bias_of, learn_of, shaping_of, combine_shaping, combine_bias,
    follow_of, states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0,
    adv, constants, alpha, rng, feat_params, next_actions, f_out, status, traces,
):
    """:func:`transition` for every run whose ``active`` flag is set (the Python API's path).

    If any active run's state or next state is not covered by the features, its ``status`` is
    set to ``NOT_COVERED`` and no run learns.
    """
    scratch = np.empty(2 * q.shape[2])
    qs = borrowed(scratch[:q.shape[2]])
    qb = borrowed(scratch[q.shape[2]:])
    (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
     constants, alpha, rng, feat_params, next_actions, f_out, status) = borrowed(
        (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
         constants, alpha, rng, feat_params, next_actions, f_out, status)
    )
    traces = borrowed(traces)
    bad = mark_uncovered(feat_index, feat_covers, states, active, feat_params, idx,
                         q.shape[1], status)
    bad |= mark_uncovered(feat_index, feat_covers, next_states, active, feat_params, idx2,
                          q.shape[1], status)
    for r in range(states.shape[0]):
        if bad or not active[r]:
            continue
        next_actions[r], status[r] = transition(
            bias_of, learn_of, shaping_of, combine_shaping, combine_bias, follow_of, states[r],
            actions[r], rewards[r], next_states[r], terminal[r], idx[r], idx2[r], q[r], phi[r],
            phi0[r], adv, constants, alpha[r], rng[r], qs, qb, f_out[r], _run_traces(traces, r),
        )
    keep_alive(scratch)
