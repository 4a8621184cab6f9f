"""The compiled learning step: ε-greedy Sarsa on Q plus advisors' shaping and biases.

One run's transition ``(s, a, r, s')`` is processed by :func:`transition`, in the order the
equations need (DESIGN §1, paper Eqs. 10-13):

1. choose ``a'`` at ``s'`` ε-greedily on Q(s', ·) + Σ_i bias_i(s', ·) (skipped if terminal);
2. for each advisor i: remember Φ_t(s, a); if it learns, update Φ with
   δ^Φ = −c R†(s, a, s') + γ^Φ Φ_t(s', a') − Φ_t(s, a) at step β (Eqs. 10-12); its shaping
   f_i by its method (Eq. 13 for dynamic advice: f = γ Φ_{t+1}(s', a') − Φ_t(s, a));
3. update Q with δ = r + Σ_i f_i + γ Q(s', a') − Q(s, a) at step α (Eqs. 4-6).

With λ > 0 the updates of step 2 (λ^Φ) and 3 (λ) go through eligibility traces, Sarsa(λ) with
binary features (Sutton & Barto 2018, §12.7): z ← γλ z, z(F(s, a)) ← 1 (replacing) or += 1
(accumulating), w ← w + step · δ · z; traces start at 0 in every episode.

At a terminal s' nothing bootstraps: Q(s', ·) = Φ(s', ·) = 0 and the state potential of s'
is 0. A truncated s' (time limit) is not terminal: it bootstraps like any other.

Values are linear in sparse binary features (``advice.features``): Q(s, a) = Σ_j w[idx_j, a];
the step size is divided by the number of active features when ``divide`` is set.

The advisors' plugin kernels reach the step as two chains (:mod:`advice.dispatch`), called by
advisor index. Functions that take them (dispatchers) as arguments are compiled per process
and not cached on disk: a dispatcher's type names its address, so a cached copy would never be
found again. The leaf kernels (environments, plugins, features, random streams) are cached.

The loop works on borrowed views of its arrays (:mod:`advice.borrowed`): without them numba
would count references with some 80 atomic operations per step, more than the step costs.

Every array on this path leads with the run axis; :func:`run_episodes` advances all runs, each
with its own random stream, so a run's results do not depend on the others.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from advice.borrowed import borrowed
from advice.methods import (
    CORRECTED_DPBA,
    DYNAMIC_PB_VF,
    LOOK_BACK,
    MYOPIC_PB,
    NON_PB,
    PIES,
    STATIC_PB,
)
from advice.rng import integer, uniform

__all__ = ["transition", "first_action", "run_episodes", "learn_batch", "act_batch"]

# Error codes written to ``status`` (0 = fine); the advisor index is added.
NONFINITE_SIGNAL = 1_000
NONFINITE_POTENTIAL = 2_000
NONFINITE_Q = 3_000


@njit(cache=True, inline="always")
def _value(w, idx, a):
    v = 0.0
    for j in range(idx.shape[0]):
        v += w[idx[j], a]
    return v


@njit(cache=True, inline="always")
def _add(w, idx, a, step):
    for j in range(idx.shape[0]):
        w[idx[j], a] += step


# The same on advisor k of a (n, F, A) array, without making a view (a view per step costs
# reference counting in the hot loop).
@njit(cache=True, inline="always")
def _value_k(w, k, idx, a):
    v = 0.0
    for j in range(idx.shape[0]):
        v += w[k, idx[j], a]
    return v


@njit(cache=True, inline="always")
def _add_k(w, k, idx, a, step):
    for j in range(idx.shape[0]):
        w[k, idx[j], a] += step


@njit(cache=True)
def _reset_traces(e, act, cnt):
    """Zero a value function's eligibility traces (start of an episode)."""
    ef = e.reshape(-1)
    for k in range(cnt[0]):
        ef[act[k]] = 0.0
    cnt[0] = 0


@njit(cache=True)
def _trace_update(w, e, act, cnt, idx, a, decay, replacing, threshold, step):
    """Sarsa(λ)/TD(λ) with binary features: z ← γλ z; z[F(s, a)] ← 1 or += 1; w += step z.

    Traces are kept sparse: ``act[:cnt[0]]`` lists the flat indices (f · A + a) of the nonzero
    entries of ``e``; an entry that decays below ``threshold`` is set to 0 and dropped. One pass
    decays the old entries and adds their share of the update; the entries of (s, a) are then
    marked and given the rest.
    """
    n_actions = e.shape[1]
    wf = w.reshape(-1)
    ef = e.reshape(-1)
    n = cnt[0]
    k = 0
    while k < n:
        j = act[k]
        v = ef[j] * decay
        if v < threshold:
            ef[j] = 0.0
            n -= 1
            act[k] = act[n]
        else:
            ef[j] = v
            wf[j] += step * v
            k += 1
    for i in range(idx.shape[0]):
        j = idx[i] * n_actions + a
        old = ef[j]
        new = 1.0 if replacing else old + 1.0
        if old == 0.0:
            act[n] = j
            n += 1
        ef[j] = new
        wf[j] += step * (new - old)
    cnt[0] = n


@njit(cache=True, inline="always")
def _learn(w, e, act, cnt, idx, a, decay, replacing, threshold, step):
    """w += step on the features of (s, a) (λ = 0), or through the traces (λ > 0)."""
    if decay == 0.0:
        _add(w, idx, a, step)
    else:
        _trace_update(w, e, act, cnt, idx, a, decay, replacing, threshold, step)


@njit(cache=True, inline="always")
def _epsilon(lc, episode):
    """ε of a run in its ``episode``-th episode: ε_0 → ε_final linearly over E episodes."""
    eps0, eps_final, eps_episodes = lc[1], lc[6], lc[7]
    if eps_episodes <= 0:
        return eps0
    frac = min(1.0, episode / eps_episodes)
    return eps0 + (eps_final - eps0) * frac


@njit(cache=True, inline="always")
def _select(qs, epsilon, rng):
    """ε-greedy on ``qs`` with ties among the maxima broken uniformly at random."""
    n = qs.shape[0]
    if uniform(rng) < epsilon:
        return integer(rng, n)
    best = qs[0]
    count = 1
    choice = 0
    for b in range(1, n):
        if qs[b] > best:
            best = qs[b]
            count = 1
            choice = b
        elif qs[b] == best:
            count += 1
            if integer(rng, count) == 0:  # reservoir sampling: uniform over the ties
                choice = b
    return choice


@njit(inline="always")
def _scores(state, idx, q, phi, phi0, adv, qs, episode):
    """Q(s, ·) plus every advisor's action bias at ``s``, written into ``qs``.

    Biases: myopic PB and look-back add Φ(s, ·) = c R†(s, ·) (Wiewiora et al. 2003); dynamic
    PB VF adds Φ_0(s, ·), the initial advice values (Eq. 18); corrected DPBA adds the current
    Φ_t(s, ·) (Behboudian et al. 2020); PIES subtracts ξ Φ_t(s, ·), ξ = max(0, 1 − e / E)
    falling linearly over the first E episodes (``episode`` = e).
    """
    signal, sig_params, potential, pot_params, codes, cs, betas, gphis, lams, xi_eps = adv
    n_actions = qs.shape[0]
    for b in range(n_actions):
        qs[b] = _value(q, idx, b)
    for i in range(codes.shape[0]):
        code = codes[i]
        if code == MYOPIC_PB or code == LOOK_BACK:
            for b in range(n_actions):
                qs[b] += cs[i] * signal(i, state, b, state, sig_params[i])
        elif code == DYNAMIC_PB_VF:
            for b in range(n_actions):
                qs[b] += _value_k(phi0, i, idx, b)
        elif code == CORRECTED_DPBA:
            for b in range(n_actions):
                qs[b] += _value_k(phi, i, idx, b)
        elif code == PIES:
            xi = max(0.0, 1.0 - episode / xi_eps[i]) if xi_eps[i] > 0 else 0.0
            if xi > 0.0:
                for b in range(n_actions):
                    qs[b] -= xi * _value_k(phi, i, idx, b)


@njit
def first_action(state, idx, q, phi, phi0, adv, lc, rng, qs, tr):
    """The action of one run in the first state of an episode (its traces start at 0)."""
    eq, aq, nq, ep, ap, np_, memo, episode = tr
    _reset_traces(eq, aq, nq)
    for i in range(ep.shape[0]):
        memo[i] = 0.0  # look-back: no previous pair
        if np_[i] > 0:
            _reset_traces(ep[i], ap[i], np_[i:i + 1])
    _scores(state, idx, q, phi, phi0, adv, qs, episode[0])
    return _select(qs, _epsilon(lc, episode[0]), rng)


@njit(inline="always")
def transition(
    s, a, reward, s2, terminal, idx, idx2, q, phi, phi0, adv, lc, alpha, rng, qs, f_out, tr,
):
    """Learn from one run's transition and return ``(a', status)``.

    Args:
        s, s2: State before and after (float64[d]); ``idx``, ``idx2`` their active features.
        a: Action taken; ``reward``: environment reward; ``terminal``: s2 is terminal.
        q: This run's Q weights (F, A); ``phi``/``phi0``: its advisors' Φ and Φ_0 (n, F, A).
        adv: Advisors' (signal chain, signal params, potential chain, potential params, codes,
            c, β, γ^Φ, λ^Φ, PIES's decay episodes).
        lc: Learning constants (γ, ε_0, divide, λ, replacing, threshold, ε_final, ε episodes):
            ``divide`` splits step sizes over the active features; λ, replacing/accumulating
            traces and the trace cut-off are Q's; ε falls linearly from ε_0 to ε_final over
            the first "ε episodes" of each run (0: constant ε_0).
        alpha: This run's α. rng: This run's random stream. ``qs``: scratch (A,).
        f_out: Shaping per advisor (output). ``tr``: this run's traces (Q's e, list, count;
            the advisors' e, lists, counts), look-back's previous potentials, episode count.

    Returns:
        ``a'`` (0 when terminal) and a status code (0, or an error code + advisor index).
    """
    signal, sig_params, potential, pot_params, codes, cs, betas, gphis, lams, xi_eps = adv
    gamma, divide, lam, replacing, threshold = lc[0], lc[2], lc[3], lc[4], lc[5]
    eq, aq, nq, ep, ap, np_, _memo, _episode = tr
    scale = 1.0 / idx.shape[0] if divide else 1.0
    a2 = np.int64(0)
    if not terminal:
        _scores(s2, idx2, q, phi, phi0, adv, qs, tr[7][0])
        a2 = _select(qs, _epsilon(lc, tr[7][0]), rng)
    status = np.int64(0)
    f_total = 0.0
    for i in range(codes.shape[0]):
        code = codes[i]
        f = 0.0
        if code == NON_PB:
            r_dag = cs[i] * signal(i, s, a, s2, sig_params[i])
            if not np.isfinite(r_dag):
                status = np.int64(NONFINITE_SIGNAL + i)
            f = r_dag  # F = R† (variant 2)
        elif code == MYOPIC_PB:
            phi_sa = cs[i] * signal(i, s, a, s, sig_params[i])
            phi_s2a2 = 0.0 if terminal else cs[i] * signal(i, s2, a2, s2, sig_params[i])
            if not (np.isfinite(phi_sa) and np.isfinite(phi_s2a2)):
                status = np.int64(NONFINITE_SIGNAL + i)
            f = gamma * phi_s2a2 - phi_sa  # Eq. 8 with Φ = c R†
        elif code == LOOK_BACK:
            phi_sa = cs[i] * signal(i, s, a, s, sig_params[i])
            if not np.isfinite(phi_sa):
                status = np.int64(NONFINITE_SIGNAL + i)
            memo = tr[6]
            # Wiewiora et al. 2003: F_t = Φ(s_t, a_t) − γ^-1 Φ(s_{t-1}, a_{t-1}); at a terminal
            # transition the pair's own potential is not credited (it telescopes to 0).
            f = (0.0 if terminal else phi_sa) - memo[i] / gamma
            memo[i] = phi_sa
        elif code == DYNAMIC_PB_VF or code == CORRECTED_DPBA or code == PIES:
            r_dag = cs[i] * signal(i, s, a, s2, sig_params[i])
            if not np.isfinite(r_dag):
                status = np.int64(NONFINITE_SIGNAL + i)
            phi_t_sa = _value_k(phi, i, idx, a)  # Φ_t(s, a)
            phi_t_s2a2 = 0.0 if terminal else _value_k(phi, i, idx2, a2)  # Φ_t(s', a')
            delta_phi = -r_dag + gphis[i] * phi_t_s2a2 - phi_t_sa  # Eqs. 10, 12
            step = betas[i] * scale * delta_phi
            if lams[i] == 0.0:
                _add_k(phi, i, idx, a, step)  # Eq. 11
            else:  # Eq. 11 through Φ's traces
                _trace_update(
                    phi[i], ep[i], ap[i], np_[i:i + 1], idx, a, gphis[i] * lams[i],
                    replacing, threshold, step,
                )
            phi_next = 0.0 if terminal else _value_k(phi, i, idx2, a2)  # Φ_{t+1}(s', a')
            # Eq. 13; PIES learns Q on the true reward alone (its advice acts through the bias)
            f = 0.0 if code == PIES else gamma * phi_next - phi_t_sa
        elif code == STATIC_PB:
            p_s = potential(i, s, pot_params[i])
            p_s2 = 0.0 if terminal else potential(i, s2, pot_params[i])
            if not (np.isfinite(p_s) and np.isfinite(p_s2)):
                status = np.int64(NONFINITE_POTENTIAL + i)
            f = gamma * p_s2 - p_s  # Eq. 7
        f_out[i] = f
        f_total += f
    q_sa = _value(q, idx, a)
    q_s2a2 = 0.0 if terminal else _value(q, idx2, a2)
    delta = reward + f_total + gamma * q_s2a2 - q_sa  # Eq. 5 on R + F (Eq. 6)
    if not np.isfinite(delta) and status == 0:
        status = np.int64(NONFINITE_Q)
    # Eq. 4, through Sarsa(λ) traces when λ > 0
    _learn(q, eq, aq, nq, idx, a, gamma * lam, replacing, threshold, alpha * scale * delta)
    return a2, status


@njit(cache=True)
def _decay(alpha, t, tau, form):
    """One decay of α: exponential α τ, literal α τ^t (paper's α_{t+1} = τ^t α_t), constant."""
    if form == 0:
        return alpha * tau
    if form == 1:
        return alpha * tau**t
    return alpha


@njit(cache=True, inline="never")
def _keep_alive(*arrays):
    """Nothing: a last use that keeps ``arrays`` alive while borrowed views point into them."""
    return None


@njit(nogil=True)
def run_episodes(
    env_step, env_reset, env_params, state_dim, max_steps, feat_index, feat_params, n_active,
    q, phi, phi0, adv, lc, alpha, alpha_t, tau, every, form, rng, traces,
    first_episode, n_episodes, out_steps, out_return, out_shaping, status,
):
    """Run ``n_episodes`` episodes of every run (runs one after another: each has its own stream).

    Results of episode ``e`` (counted from ``first_episode``) go to column
    ``first_episode + e`` of the outputs, whose arrays keep one layout (and one compilation).

    Per-run arrays (leading axis = run): ``q`` (R, F, A), ``phi``/``phi0`` (R, n, F, A),
    ``alpha`` and ``alpha_t`` (R,) the step size and its decay count, ``rng`` (R, 4),
    ``traces`` the tuple of trace arrays (Q's e (R, F, A), list (R, F·A), count (R, 1); the
    advisors' e (R, n, F, A), lists (R, n, F·A), counts (R, n)),
    ``out_steps``/``out_return`` (R, n_episodes), ``out_shaping`` (R, n_episodes, n) the summed
    shaping of each advisor, ``status`` (R,) nonzero if a run stopped on a non-finite value.
    """
    runs = q.shape[0]
    n_actions = q.shape[2]
    n_adv = phi.shape[1]
    # Borrowed views (no reference counting in the step loop): the caller holds the arrays.
    adv, lc, env_params, feat_params = borrowed((adv, lc, env_params, feat_params))
    alpha, alpha_t, out_steps, out_return, out_shaping, status = borrowed(
        (alpha, alpha_t, out_steps, out_return, out_shaping, status)
    )
    tq_e, tq_a, tq_n, tp_e, tp_a, tp_n, t_memo, t_episode = borrowed(traces)
    for r in range(runs):
        # This run's views, made once.
        tr = borrowed(
            (tq_e[r], tq_a[r], tq_n[r], tp_e[r], tp_a[r], tp_n[r], t_memo[r], t_episode[r])
        )
        q_r, phi_r, phi0_r, rng_r = borrowed((q[r], phi[r], phi0[r], rng[r]))
        floats = np.zeros(2 * state_dim + n_actions + n_adv)  # scratch: s, s', Q(s', ·), f
        ints = np.zeros(2 * n_active, dtype=np.int64)  # scratch: active features of s, s'
        s = borrowed(floats[:state_dim])
        s2 = borrowed(floats[state_dim:2 * state_dim])
        qs = borrowed(floats[2 * state_dim:2 * state_dim + n_actions])
        f_out = borrowed(floats[2 * state_dim + n_actions:])
        idx = borrowed(ints[:n_active])
        idx2 = borrowed(ints[n_active:])
        for ep in range(first_episode, first_episode + n_episodes):
            if status[r] != 0:
                break
            env_reset(s, env_params)
            feat_index(s, feat_params, idx)
            a = first_action(s, idx, q_r, phi_r, phi0_r, adv, lc, rng_r, qs, tr)
            steps = 0
            ret = 0.0
            while True:
                for j in range(state_dim):
                    s2[j] = s[j]
                reward, terminal = env_step(s2, a, env_params)
                steps += 1
                feat_index(s2, feat_params, idx2)
                a2, st = transition(
                    s, a, reward, s2, terminal, idx, idx2, q_r, phi_r, phi0_r, adv, lc,
                    alpha[r], rng_r, qs, f_out, tr,
                )
                ret += reward
                for i in range(n_adv):
                    out_shaping[r, ep, i] += f_out[i]
                if every == 1:
                    alpha_t[r] += 1
                    alpha[r] = _decay(alpha[r], alpha_t[r] - 1, tau, form)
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
            t_episode[r, 0] += 1
            if every == 0:
                alpha_t[r] += 1
                alpha[r] = _decay(alpha[r], alpha_t[r] - 1, tau, form)
        _keep_alive(floats, ints)  # the scratch the borrowed views point into


@njit
def act_batch(
    states, active, idx, q, phi, phi0, adv, lc, rng, actions, feat_index, feat_params,
    traces,
):
    """First actions of the ``active`` runs (``states`` (R, d)); writes ``actions`` (R,)."""
    scratch = np.empty(q.shape[2])
    qs = borrowed(scratch)
    states, active, idx, q, phi, phi0, adv, lc, rng, actions, feat_params = borrowed(
        (states, active, idx, q, phi, phi0, adv, lc, rng, actions, feat_params)
    )
    eq, aq, nq, ep, ap, np_, memo, epc = borrowed(traces)
    for r in range(states.shape[0]):
        if not active[r]:
            continue
        feat_index(states[r], feat_params, idx[r])
        tr = (eq[r], aq[r], nq[r], ep[r], ap[r], np_[r], memo[r], epc[r])
        actions[r] = first_action(
            states[r], idx[r], q[r], phi[r], phi0[r], adv, lc, rng[r], qs, tr
        )
    _keep_alive(scratch)


@njit
def learn_batch(
    states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
    lc, alpha, rng, feat_index, feat_params, next_actions, f_out, status, traces,
):
    """:func:`transition` for every run whose ``active`` flag is set (the Python API's path)."""
    scratch = np.empty(q.shape[2])
    qs = borrowed(scratch)
    (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv, lc,
     alpha, rng, feat_params, next_actions, f_out, status) = borrowed(
        (states, actions, rewards, next_states, terminal, active, idx, idx2, q, phi, phi0, adv,
         lc, alpha, rng, feat_params, next_actions, f_out, status)
    )
    eq, aq, nq, ep, ap, np_, memo, epc = borrowed(traces)
    for r in range(states.shape[0]):
        if not active[r]:
            continue
        feat_index(states[r], feat_params, idx[r])
        feat_index(next_states[r], feat_params, idx2[r])
        tr = (eq[r], aq[r], nq[r], ep[r], ap[r], np_[r], memo[r], epc[r])
        next_actions[r], status[r] = transition(
            states[r], actions[r], rewards[r], next_states[r], terminal[r], idx[r], idx2[r],
            q[r], phi[r], phi0[r], adv, lc, alpha[r], rng[r], qs, f_out[r], tr,
        )
    _keep_alive(scratch)
