"""The compiled step of an ensemble: one Q per member, all learning from the same transitions.

An :class:`advice.EnsembleAgent` has M members; member i has its advisor i (the padded
unshaped member has a ``base`` advisor, F = 0) and its own Q_i, linear in the same features,
with its own traces. One run's transition ``(s, a, r, s')`` is processed by
:func:`transition`:

1. at ``s'`` (unless terminal), every member's decision values q_i(s', ·) = Q_i(s', ·) +
   w_i(e) bias_i(s', ·), its Q plus its advisor's weighted action bias (what a
   :class:`advice.SarsaAgent` with that advisor alone would act on);
2. the behaviour action ``a'``: with probability ε a uniform action, else the ensemble rule's
   choice from the q_i (:mod:`advice.ensemble_rules`); or the executed action given to
   ``learn``;
3. for each member i, the action it bootstraps on: ``b_i = a'`` on-policy (Sarsa); off-policy
   ``b_i = a*_i``, its own greedy action at ``s'`` on q_i (``a'`` itself when ``a'`` is one of
   its greedy actions, else the first);
4. for each member i, its advisor's method sees the transition ``(s, a, s', b_i)``: ``learn``
   updates Φ_i and returns Φ_t(s, a) (dynamic advice: δ^Φ = −c R† + γ^Φ Φ_t(s', b_i) −
   Φ_t(s, a), Eqs. 10-12), ``shaping`` gives F_i (Eq. 13: F = γ Φ_{t+1}(s', b_i) −
   Φ_t(s, a)), f_i = w_i(e) F_i;
5. Q_i learns on r + f_i: δ_i = r + f_i + γ Q_i(s', b_i) − Q_i(s, a) (Eqs. 4-6 on the member's
   own reward), through Sarsa(λ) traces; off-policy these are Watkins's Q(λ) traces (Sutton
   & Barto 2018, §12.10): after the update they are cut (zeroed, and so are Φ_i's) when
   ``a'`` is not greedy for member i, an exploratory action or one the rule chose against it.

Off-policy, a member whose method has no bias bootstraps on max_b Q_i(s', b): Q-learning on
r + F_i. With a bias it bootstraps on its greedy action on Q_i + bias_i, and its shaping and
Φ_i see that action: the look-ahead advice of Wiewiora, Cottrell & Elkan (2003) for
Q-learning, under which Q_i + Φ_i tends to Q* for a state-action potential Φ_i. At a terminal
``s'`` nothing bootstraps. All members share the run's α and its decay.

The step has no branch per method or rule: the advisors' method kernels come through the
dispatch functions ``bias_of``, ``learn_of`` and ``shaping_of`` (as in :mod:`advice.kernels`)
and the rule through ``rule_select``; :mod:`advice.ensemble_step` generates, per set of
plugins, the module whose cached entry points pass them in.

Per member and episode the step counts (``EnsembleTraces.follow``): the choices of an action
at which q_i was not flat (opinions), those at which the action taken was one of its greedy
actions (followed), and the sum of its shares of the rule's greedy decisions (votes); and per
episode the number of those decisions (``decisions``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from advice.borrowed import borrowed
from advice.kernels import (
    NONFINITE_ADVICE,
    NONFINITE_Q,
    NOT_COVERED,
    advisor_view,
    covered,
    decay_alpha,
    keep_alive,
    mark_uncovered,
    step_context,
)
from advice.protocol import Transition
from advice.rng import integer, uniform
from advice.values import learn, reset_traces, value
from advice.weights import weight_at

__all__ = [
    "EnsembleConstants", "EnsembleTraces", "member_values", "choose", "first_action",
    "transition", "run_episodes", "act_batch", "learn_batch", "FOLLOW_FIELDS",
    "BAD_RULE_ACTION",
]

#: Status of a run whose ensemble rule chose an action outside [0, n_actions): the run stops
#: before the action is taken or learnt from (the agent's codes: :mod:`advice.kernels`).
BAD_RULE_ACTION = 5_000

#: The per-member counts of ``EnsembleTraces.follow``, in order.
FOLLOW_FIELDS = ("opinions", "followed", "votes")


class EnsembleConstants(NamedTuple):
    """The ensemble's learning constants (one value for every run and member)."""

    gamma: float  #: Discount γ of the task.
    epsilon: float  #: ε_0 of ε-greedy selection.
    divide: bool  #: Divide step sizes by the number of active features.
    lam: float  #: λ of the members' traces.
    replacing: bool  #: Replacing (True) or accumulating traces.
    trace_threshold: float  #: Traces below this are dropped.
    epsilon_final: float  #: ε after ``epsilon_episodes`` episodes.
    epsilon_episodes: float  #: Episodes over which ε falls linearly (0: constant ε_0).
    off_policy: bool  #: Members bootstrap on their own greedy action (Watkins Q(λ)).


class EnsembleTraces(NamedTuple):
    """Per-run learning state besides the weights (leading axis = run, then member)."""

    q_trace: np.ndarray  #: Each member's Q traces (R, M, F, A).
    q_list: np.ndarray  #: Their nonzero flat indices (R, M, F·A).
    q_count: np.ndarray  #: Their number (R, M).
    phi_trace: np.ndarray  #: Each member's Φ traces (R, M, F, A).
    phi_list: np.ndarray  #: Their nonzero indices (R, M, F·A).
    phi_count: np.ndarray  #: Their number (R, M).
    memory: np.ndarray  #: Each advisor's method memory, zeroed every episode (R, M, K).
    episode: np.ndarray  #: Episodes each run has finished (R, 1).
    weight: np.ndarray  #: Each advisor's weight w_i(e) in the current episode (R, M).
    follow: np.ndarray  #: Per member: opinions, followed, votes this episode (R, M, 3).
    decisions: np.ndarray  #: The rule's greedy decisions this episode (R, 1).


@njit(inline="always")
def member_values(bias_of, state, idx, q, phi, phi0, adv, tr, ctx, qs, qb):
    """qs[i, ·] = Q_i(state, ·) + w_i(e) bias_i(state, ·) for every member i.

    A weight of 1 lets the bias kernel add to the row itself (as the agent's step does);
    another goes through the scratch ``qb`` (A,); 0 skips the bias.
    """
    n_actions = qs.shape[1]
    for i in range(qs.shape[0]):
        row = qs[i]
        for b in range(n_actions):
            row[b] = value(q[i], idx, b)
        k = tr.weight[i]
        if k == 1.0:
            bias_of(i, state, idx, ctx, advisor_view(adv, i, phi, phi0, tr), row)
        elif k != 0.0:
            for b in range(n_actions):
                qb[b] = 0.0
            bias_of(i, state, idx, ctx, advisor_view(adv, i, phi, phi0, tr), qb)
            for b in range(n_actions):
                row[b] += k * qb[b]


@njit(inline="always")
def choose(rule_select, qs, q, idx, params, epsilon, rng, scratch, share, tr):
    """ε-greedy on top of the rule: a uniform action with probability ε, else the rule's.

    One uniform draw first, as the agent's selection; a greedy decision adds the members'
    shares to ``tr.follow[:, 2]`` and counts in ``tr.decisions``.
    """
    if uniform(rng) < epsilon:
        return integer(rng, qs.shape[1])
    a = rule_select(qs, q, idx, params, rng, scratch, share)
    tr.decisions[0] += 1.0
    for i in range(qs.shape[0]):
        tr.follow[i, 2] += share[i]
    return a


@njit(inline="always")
def _count_follow(qs, action, tr):
    """Per member: whether q_i is not flat (an opinion) and whether ``action`` is greedy."""
    for i in range(qs.shape[0]):
        high = qs[i, 0]
        low = qs[i, 0]
        for b in range(1, qs.shape[1]):
            high = max(high, qs[i, b])
            low = min(low, qs[i, b])
        if high > low:
            tr.follow[i, 0] += 1.0
            if qs[i, action] == high:
                tr.follow[i, 1] += 1.0


@njit(inline="always")
def _target(qs, i, a2):
    """Member i's greedy action on qs[i]: ``a2`` if it is one, else the first maximum."""
    best = 0
    for b in range(1, qs.shape[1]):
        if qs[i, b] > qs[i, best]:
            best = b
    return a2 if qs[i, a2] == qs[i, best] else best


@njit(inline="always")
def first_action(bias_of, rule_select, state, idx, q, phi, phi0, adv, constants, rng, qs, qb,
                 scratch, share, tr):
    """The action of one run in the first state of an episode; traces, methods' memory and
    the episode's counts start at 0, and the advisors' weights w_i(e) are read."""
    for i in range(q.shape[0]):
        tr.weight[i] = weight_at(adv.weight_kind[i], adv.weight_params[i], tr.episode[0])
        tr.memory[i, :] = 0.0
        if tr.q_count[i] > 0:
            reset_traces(tr.q_trace[i], tr.q_list[i], tr.q_count[i:i + 1])
        if tr.phi_count[i] > 0:
            reset_traces(tr.phi_trace[i], tr.phi_list[i], tr.phi_count[i:i + 1])
    tr.follow[:, :] = 0.0
    tr.decisions[0] = 0.0
    scale = 1.0 / idx.shape[0] if constants.divide else 1.0
    ctx = step_context(constants, scale, tr, rng)
    member_values(bias_of, state, idx, q, phi, phi0, adv, tr, ctx, qs, qb)
    a = choose(rule_select, qs, q, idx, adv.rule_params, ctx.epsilon, rng, scratch, share, tr)
    if 0 <= a < qs.shape[1]:  # else the caller stops the run (BAD_RULE_ACTION)
        _count_follow(qs, a, tr)
    return a


@njit(inline="always")
def transition(
    bias_of, learn_of, shaping_of, rule_select, s, a, reward, s2, terminal, idx, idx2,
    given, q, phi, phi0, adv, constants, alpha, rng, qs, qb, scratch, share, f_out, tr,
):
    """Learn from one run's transition with every member; return ``(a', status)``.

    Args:
        bias_of, learn_of, shaping_of: The members' advisors' method kernels, by index.
        rule_select: The ensemble rule's kernel (:mod:`advice.ensemble_rules`).
        s, s2: State before and after; ``idx``, ``idx2`` their active features.
        a: Action taken; ``reward``: environment reward; ``terminal``: s2 is terminal.
        given: The executed next action, or −1 for the ensemble to choose it.
        q: This run's members' Q weights (M, F, A); ``phi``/``phi0``: their Φ, Φ_0.
        adv: The advisors' constants (:class:`advice.protocol.AdvisorTable`, one per member;
            its ``rule_params`` are the ensemble rule's).
        constants: :class:`EnsembleConstants`. alpha: This run's α. rng: Its stream.
        qs: Scratch (M, A) for the members' values; ``qb`` (A,), ``scratch`` (2(A + M),),
            ``share`` (M,): scratch. f_out: Each member's shaping w_i(e) F_i (output).
        tr: This run's :class:`EnsembleTraces`.

    Returns:
        ``a'`` (0 when terminal) and a status code (0, or an error code + member index).
    """
    gamma = constants.gamma
    scale = 1.0 / idx.shape[0] if constants.divide else 1.0
    ctx = step_context(constants, scale, tr, rng)
    a2 = np.int64(0)
    if not terminal:
        member_values(bias_of, s2, idx2, q, phi, phi0, adv, tr, ctx, qs, qb)
        if given < 0:
            a2 = np.int64(choose(rule_select, qs, q, idx2, adv.rule_params, ctx.epsilon, rng,
                                 scratch, share, tr))
            if not 0 <= a2 < qs.shape[1]:  # nothing learns from another state's Q
                return a2, np.int64(BAD_RULE_ACTION)
        else:
            a2 = np.int64(given)
        _count_follow(qs, a2, tr)
    status = np.int64(0)
    decay_q = gamma * constants.lam
    for i in range(q.shape[0]):
        b = a2
        if constants.off_policy and not terminal:
            b = _target(qs, i, a2)  # a*_i, member i's own greedy action
        step = Transition(s, a, s2, b, terminal, idx, idx2)
        view = advisor_view(adv, i, phi, phi0, tr)
        phi_before = learn_of(i, step, ctx, view)  # Φ_t(s, a); Φ_i learns (Eqs. 10-12)
        f = shaping_of(i, step, phi_before, ctx, view)  # e.g. Eq. 13
        if not (np.isfinite(f) and np.isfinite(phi_before)):
            status = np.int64(NONFINITE_ADVICE + i)
        f_i = tr.weight[i] * f  # w_i(e) F_i
        f_out[i] = f_i
        q_i = q[i]
        q_sa = value(q_i, idx, a)
        q_next = 0.0 if terminal else value(q_i, idx2, b)
        delta = reward + f_i + gamma * q_next - q_sa  # Eq. 5 on the member's R + F_i (Eq. 6)
        if not np.isfinite(delta) and status == 0:
            status = np.int64(NONFINITE_Q)
        # Eq. 4, through Sarsa(λ) / Watkins Q(λ) traces when λ > 0
        learn(q_i, tr.q_trace[i], tr.q_list[i], tr.q_count[i:i + 1], idx, a, decay_q,
              constants.replacing, constants.trace_threshold, alpha * scale * delta)
        if b != a2:  # off-policy and a' is not greedy for member i: Watkins cuts its traces
            if tr.q_count[i] > 0:
                reset_traces(tr.q_trace[i], tr.q_list[i], tr.q_count[i:i + 1])
            if tr.phi_count[i] > 0:
                reset_traces(tr.phi_trace[i], tr.phi_list[i], tr.phi_count[i:i + 1])
    return a2, status


@njit(inline="always")
def _run_traces(t, r):
    """Run ``r``'s rows of the :class:`EnsembleTraces` ``t``."""
    return EnsembleTraces(
        t.q_trace[r], t.q_list[r], t.q_count[r], t.phi_trace[r], t.phi_list[r],
        t.phi_count[r], t.memory[r], t.episode[r], t.weight[r], t.follow[r], t.decisions[r],
    )


@njit(inline="always")
def run_episodes(
    env_step, env_reset, feat_index, feat_covers, bias_of, learn_of, shaping_of, rule_select,
    env_params, state_dim, max_steps, feat_params, n_active, q, phi, phi0, adv, constants,
    alpha, alpha_t, schedule, rng, traces, first_episode, n_episodes, outputs, status,
):
    """Run ``n_episodes`` episodes of every run (as :func:`advice.kernels.run_episodes`).

    Per-run arrays (leading axis = run): ``q``, ``phi``, ``phi0`` (R, M, F, A), ``alpha``
    and ``alpha_t`` (R,), ``rng`` (R, 4), ``traces`` the :class:`EnsembleTraces`;
    ``schedule`` is α's decay ``(tau, every, form)``; ``outputs`` the tuple
    ``(out_steps, out_return, out_shaping, out_follow, out_decisions)``: (R, E), (R, E),
    (R, E, M) each member's summed shaping, (R, E, M, 3) its counts (:data:`FOLLOW_FIELDS`),
    (R, E) the greedy decisions; ``status`` (R,) nonzero if a run stopped.
    """
    tau, every, form = schedule
    runs = q.shape[0]
    n_members = q.shape[1]
    n_actions = q.shape[3]
    n_features = q.shape[2]
    adv, constants, env_params, feat_params = borrowed((adv, constants, env_params, feat_params))
    alpha, alpha_t, status = borrowed((alpha, alpha_t, status))
    out_steps, out_return, out_shaping, out_follow, out_decisions = borrowed(outputs)
    traces = borrowed(traces)
    for r in range(runs):
        tr = borrowed(_run_traces(traces, r))
        q_r, phi_r, phi0_r, rng_r = borrowed((q[r], phi[r], phi0[r], rng[r]))
        floats = np.zeros(2 * state_dim + 3 * n_actions + 4 * n_members)
        values = np.zeros((n_members, n_actions))  # the members' q_i(s', ·)
        ints = np.zeros(2 * n_active, dtype=np.int64)
        s = borrowed(floats[:state_dim])
        s2 = borrowed(floats[state_dim:2 * state_dim])
        o = 2 * state_dim
        qb = borrowed(floats[o:o + n_actions])
        o += n_actions
        scratch = borrowed(floats[o:o + 2 * (n_actions + n_members)])
        o += 2 * (n_actions + n_members)
        share = borrowed(floats[o:o + n_members])
        o += n_members
        f_out = borrowed(floats[o:o + n_members])
        qs = borrowed(values)
        idx = borrowed(ints[:n_active])
        idx2 = borrowed(ints[n_active:])
        for ep in range(first_episode, first_episode + n_episodes):
            if status[r] != 0:
                break
            env_reset(s, env_params, rng_r)
            if not covered(feat_index, feat_covers, s, feat_params, idx, n_features):
                status[r] = NOT_COVERED
                break
            a = first_action(
                bias_of, rule_select, s, idx, q_r, phi_r, phi0_r, adv, constants, rng_r, qs, qb,
                scratch, share, tr,
            )
            if not 0 <= a < n_actions:
                status[r] = BAD_RULE_ACTION
                break
            steps = 0
            ret = 0.0
            while True:
                for j in range(state_dim):
                    s2[j] = s[j]
                reward, terminal = env_step(s2, a, env_params, rng_r)
                steps += 1
                if not covered(feat_index, feat_covers, s2, feat_params, idx2, n_features):
                    status[r] = NOT_COVERED
                    break
                a2, st = transition(
                    bias_of, learn_of, shaping_of, rule_select, s, a, reward, s2, terminal, idx,
                    idx2, -1, q_r, phi_r, phi0_r, adv, constants, alpha[r], rng_r, qs, qb,
                    scratch, share, f_out, tr,
                )
                ret += reward
                for i in range(n_members):
                    out_shaping[r, ep, i] += f_out[i]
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
            out_decisions[r, ep] = tr.decisions[0]
            for i in range(n_members):
                for k in range(3):
                    out_follow[r, ep, i, k] = tr.follow[i, k]
            tr.episode[0] += 1
            if every == 0:
                decay_alpha(alpha, alpha_t, r, tau, form)
        keep_alive(floats, values, ints)


@njit(inline="always")
def _batch_scratch(q):
    """The Python API's scratch for members' Q weights ``q`` (R, M, F, A): the arrays
    ``floats`` and ``values``, which the caller keeps alive, and borrowed views into them:
    ``qb`` (A,), ``scratch`` (2(A + M),), ``share`` (M,) and ``qs`` (M, A)."""
    n_members, n_actions = q.shape[1], q.shape[3]
    floats = np.zeros(n_actions + 2 * (n_actions + n_members) + n_members)
    qb = borrowed(floats[:n_actions])
    o = n_actions
    scratch = borrowed(floats[o:o + 2 * (n_actions + n_members)])
    o += 2 * (n_actions + n_members)
    share = borrowed(floats[o:o + n_members])
    values = np.zeros((n_members, n_actions))
    return floats, values, qb, scratch, share, borrowed(values)


@njit(inline="always")
def act_batch(
    feat_index, feat_covers, bias_of, rule_select, states, active, idx, q, phi, phi0, adv,
    constants, rng, actions, feat_params, traces, status,
):
    """First actions of the ``active`` runs (``states`` (R, d)); writes ``actions`` (R,).

    If any active run's state is not covered by the features, its ``status`` is set to
    ``NOT_COVERED`` and no run is touched.
    """
    floats, values, qb, scratch, share, qs = _batch_scratch(q)
    states, active, idx, q, phi, phi0, adv, constants, rng, actions, feat_params, status = (
        borrowed((states, active, idx, q, phi, phi0, adv, constants, rng, actions, feat_params,
                  status))
    )
    traces = borrowed(traces)
    bad = mark_uncovered(feat_index, feat_covers, states, active, feat_params, idx,
                         q.shape[2], status)
    for r in range(states.shape[0]):
        if bad or not active[r]:
            continue
        actions[r] = first_action(
            bias_of, rule_select, states[r], idx[r], q[r], phi[r], phi0[r], adv, constants,
            rng[r], qs, qb, scratch, share, _run_traces(traces, r),
        )
        if not 0 <= actions[r] < q.shape[3]:
            status[r] = BAD_RULE_ACTION
    keep_alive(floats, values)


@njit(inline="always")
def learn_batch(
    feat_index, feat_covers, bias_of, learn_of, shaping_of, rule_select, states, actions,
    rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv, constants, alpha,
    rng, feat_params, next_actions, f_out, status, traces,
):
    """:func:`transition` for every run whose ``active`` flag is set (the Python API's path).

    ``next_actions`` (R,) holds, on entry, each run's executed next action or −1 for the
    ensemble to choose it; on return, the next actions. If any active run's state or next
    state is not covered by the features, its ``status`` is set to ``NOT_COVERED`` and no run
    learns.
    """
    floats, values, qb, scratch, share, qs = _batch_scratch(q)
    (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
     constants, alpha, rng, feat_params, next_actions, f_out, status) = borrowed(
        (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
         constants, alpha, rng, feat_params, next_actions, f_out, status)
    )
    traces = borrowed(traces)
    bad = mark_uncovered(feat_index, feat_covers, states, active, feat_params, idx,
                         q.shape[2], status)
    bad |= mark_uncovered(feat_index, feat_covers, next_states, active, feat_params, idx2,
                          q.shape[2], status)
    for r in range(states.shape[0]):
        if bad or not active[r]:
            continue
        next_actions[r], status[r] = transition(
            bias_of, learn_of, shaping_of, rule_select, states[r], actions[r], rewards[r],
            next_states[r], terminal[r], idx[r], idx2[r], next_actions[r], q[r], phi[r],
            phi0[r], adv, constants, alpha[r], rng[r], qs, qb, scratch, share, f_out[r],
            _run_traces(traces, r),
        )
    keep_alive(floats, values)
