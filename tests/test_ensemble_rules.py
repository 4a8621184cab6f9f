"""Ensemble rules: each kernel on hand-computed values, the registry, and plugin rules."""

import numpy as np
import pytest
from numba import njit
from scipy import stats

from advice import EnsembleAgent, EnsembleRule, ensemble_rules, one_hot
from advice.ensemble_rules import (
    confidence_select,
    follow_select,
    greedy_action,
    linear_select,
    majority_select,
    member_confidence,
    rank_select,
    uniform_argmax,
)
from advice.errors import PluginError
from advice.rng import seed_streams
from advice.tile_coding import tile_coding


def stream(seed=0):
    return seed_streams([np.random.SeedSequence(seed)])[0]


def call(kernel, qs, w=None, idx=None, params=(), rng=None):
    """Run a rule kernel; return (action, share, whether it drew random numbers)."""
    qs = np.asarray(qs, dtype=np.float64)
    m, a = qs.shape
    w = np.zeros((m, 1, a)) if w is None else np.asarray(w, dtype=np.float64)
    idx = np.zeros(1, dtype=np.int64) if idx is None else np.asarray(idx, dtype=np.int64)
    rng = stream() if rng is None else rng
    before = rng.copy()
    share = np.full(m, -1.0)
    action = kernel(qs, w, idx, np.asarray(params, dtype=np.float64), rng,
                    np.zeros(2 * (a + m)), share)
    return int(action), share, not np.array_equal(before, rng)


def frequencies(kernel, qs, draws=4000, **kw):
    rng = stream(1)
    counts = np.zeros(np.shape(qs)[1])
    for _ in range(draws):
        counts[call(kernel, qs, rng=rng, **kw)[0]] += 1
    return counts / draws


# -- helpers -------------------------------------------------------------------------------------
def test_greedy_helpers_by_hand():
    rng = stream()
    before = rng.copy()
    assert greedy_action(np.array([0.0, 3.0, 1.0]), rng) == 1
    assert uniform_argmax(np.array([0.0, 3.0, 1.0]), rng) == 1
    np.testing.assert_array_equal(rng, before)  # a unique maximum draws nothing
    counts = np.zeros(3)
    for _ in range(3000):
        counts[uniform_argmax(np.array([2.0, 0.0, 2.0]), rng)] += 1
    assert counts[1] == 0
    assert abs(counts[0] / 3000 - 0.5) < 0.04


# -- majority ------------------------------------------------------------------------------------
def test_majority_by_hand():
    qs = [[1.0, 2.0, 0.0, 0.0],   # votes 1
          [0.0, 3.0, 1.0, 0.0],   # votes 1
          [5.0, 0.0, 0.0, 0.0]]   # votes 0
    action, share, drew = call(majority_select, qs)
    assert action == 1
    np.testing.assert_array_equal(share, [0.5, 0.5, 0.0])
    assert not drew  # no tie anywhere
    # a plurality beats the sum: member 2's large value does not count
    assert call(linear_select, qs, params=[1.0, 1.0, 1.0])[0] == 0


def test_majority_ties_are_uniform():
    # one vote each for actions 0 and 2: a tie in the tally
    freq = frequencies(majority_select, [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert freq[1] == 0.0 and abs(freq[0] - 0.5) < 0.04
    # a member with tied greedy actions votes for either: 1 gets a vote, then 1 or 2 ties
    freq = frequencies(majority_select, [[0.0, 1.0, 1.0], [0.0, 1.0, 0.0]])
    # member 0 votes 1 (tally 2-0, action 1) or 2 (tally 1-1, then 1 or 2): P(1) = 3/4
    assert abs(freq[1] - 0.75) < 0.03 and freq[0] == 0.0


# -- rank ----------------------------------------------------------------------------------------
def test_rank_borda_by_hand():
    qs = [[4.0, 3.0, 2.0, 1.0],   # points 3, 2, 1, 0
          [1.0, 4.0, 3.0, 2.0],   # points 0, 3, 2, 1
          [2.0, 2.0, 0.0, 0.0]]   # points 2.5, 2.5, 0.5, 0.5 (tied actions share ranks)
    totals = np.array([5.5, 7.5, 3.5, 1.5])
    action, share, drew = call(rank_select, qs)
    assert action == int(np.argmax(totals)) == 1
    np.testing.assert_allclose(share, np.array([2.0, 3.0, 2.5]) / totals[1])
    assert not drew
    # majority on the same values: member 0 votes 0, member 1 votes 1, member 2 either
    assert call(majority_select, qs)[0] in (0, 1)


def test_rank_points_are_a_minus_one_minus_rank():
    qs = [[0.5, 9.0, -1.0]]  # ranks 1, 0, 2: points 1, 2, 0
    action, share, _ = call(rank_select, qs)
    assert action == 1 and share[0] == 1.0
    # two members that reverse each other's order: every action gets A - 1 = 2 points
    freq = frequencies(rank_select, [[0.0, 1.0, 2.0], [2.0, 1.0, 0.0]], draws=3000)
    assert np.all(np.abs(freq - 1 / 3) < 0.04)


# -- confidence ----------------------------------------------------------------------------------
N = 4  # tilings


def _weights(estimates):
    """Members' weights on features 0..N-1 from per-tiling estimates e_t = N w_t, (M, A, N)."""
    est = np.asarray(estimates, dtype=np.float64)
    m, a, n = est.shape
    w = np.zeros((m, n, a))
    for i in range(m):
        for b in range(a):
            w[i, :, b] = est[i, b] / n
    return w


def test_confidence_is_the_paired_t_statistic_of_the_tilings():
    est = [[[4.0, 4.4, 3.6, 4.0], [0.0, 0.0, 0.0, 0.0]],      # member 0: a0 by 4, consistent
           [[0.0, 0.0, 0.0, 0.0], [10.0, 2.0, 18.0, 10.0]]]   # member 1: a1 by 10, noisy
    w = _weights(est)
    idx = np.arange(N)
    qs = w.sum(axis=1)  # Q_i(s, ·) = Σ_t w
    np.testing.assert_allclose(qs, [[4.0, 0.0], [0.0, 10.0]])
    t0 = stats.ttest_rel(est[0][0], est[0][1]).statistic
    t1 = stats.ttest_rel(est[1][1], est[1][0]).statistic
    # by hand: mean 4, sd sqrt(0.32 / 3), t = 4 / (sd / 2); mean 10, sd sqrt(128 / 3)
    assert t0 == pytest.approx(4.0 / (np.sqrt(0.32 / 3) / 2))
    assert t1 == pytest.approx(10.0 / (np.sqrt(128 / 3) / 2))
    assert member_confidence(qs, w, idx, 0, True) == pytest.approx(t0)
    assert member_confidence(qs, w, idx, 1, True) == pytest.approx(t1)
    action, share, _ = call(confidence_select, qs, w, idx, params=[1.0])
    assert action == 0  # the consistent member, though member 1's gap is larger
    np.testing.assert_array_equal(share, [1.0, 0.0])
    assert call(linear_select, qs, w, idx, params=[1.0, 1.0])[0] == 1  # the sum follows 1


def test_confidence_adds_the_bias_to_every_tilings_estimate():
    est = [[[4.0, 4.4, 3.6, 4.0], [0.0, 0.0, 0.0, 0.0]]]
    w = _weights(est)
    qs = w.sum(axis=1) + np.array([[0.0, 1.0]])  # bias +1 on action 1
    # e_t(a) = N w_t(a) + bias(a): the differences lose 1 each, the spread is unchanged
    expected = stats.ttest_rel(np.array(est[0][0]), np.array(est[0][1]) + 1.0).statistic
    assert member_confidence(qs, w, np.arange(N), 0, True) == pytest.approx(expected)


def test_confidence_is_the_least_significant_comparison():
    # three actions: a0 beats a2 clearly, a1 barely and noisily: c = t(a0 vs a1)
    est = [[[3.0, 3.0, 3.0, 3.0], [2.0, 3.5, 1.0, 3.5], [0.0, 0.0, 0.0, 0.0]]]
    w = _weights(est)
    qs = w.sum(axis=1)
    t01 = stats.ttest_rel(est[0][0], est[0][1]).statistic
    assert member_confidence(qs, w, np.arange(N), 0, True) == pytest.approx(t01)


def test_confidence_edge_cases():
    idx = np.arange(N)
    # identical tilings: sd = 0 with a positive mean: +inf; a tie: 0
    w = _weights([[[1.0] * N, [0.0] * N], [[1.0] * N, [1.0] * N]])
    qs = w.sum(axis=1)
    assert member_confidence(qs, w, idx, 0, True) == np.inf
    assert member_confidence(qs, w, idx, 1, True) == 0.0
    # all members tied (a fresh ensemble): the member is drawn uniformly, then its action
    freq = frequencies(confidence_select, np.zeros((2, 2)), w=np.zeros((2, N, 2)), idx=idx,
                       params=[1.0])
    assert abs(freq[0] - 0.5) < 0.04


def test_confidence_with_one_tiling_uses_the_gap():
    qs = [[3.0, 1.0, 0.0],   # gap 2
          [0.0, 0.0, 2.5]]   # gap 2.5
    w = np.asarray(qs)[:, None, :]
    assert member_confidence(np.asarray(qs), w, np.zeros(1, dtype=np.int64), 0, True) == 2.0
    action, share, _ = call(confidence_select, qs, w, params=[1.0])
    assert action == 2 and share[1] == 1.0


def test_confidence_refuses_one_hot_when_asked():
    with pytest.raises(ValueError, match=r"'confidence' rule needs tile coding .*one_hot"
                                         r".*'single_tiling': 'gap'"):
        EnsembleAgent(4, one_hot((3, 3)), unshaped=True, rule="confidence")
    EnsembleAgent(4, one_hot((3, 3)), unshaped=True, rule="confidence",
                  rule_params={"single_tiling": "gap"})
    with pytest.raises(ValueError, match=r"single_tiling must be one of 'gap', 'error'; got 'x'"):
        ensemble_rules.make("confidence", single_tiling="x")
    tiles = tile_coding([0.0, 0.0], [3.0, 3.0], n_tilings=4, tiles_per_dim=3)
    EnsembleAgent(4, tiles, unshaped=True, rule="confidence")


# -- linear and follow ---------------------------------------------------------------------------
def test_linear_by_hand():
    qs = [[1.0, 0.0, 0.5],
          [0.0, 2.0, 1.5]]
    # θ = (3, 1): totals 3, 2, 3: a tie of actions 0 and 2
    freq = frequencies(linear_select, qs, params=[3.0, 1.0], draws=2000)
    assert freq[1] == 0 and abs(freq[0] - 0.5) < 0.05
    action, share, _ = call(linear_select, qs, params=[1.0, 1.0])  # totals 1, 2, 2
    assert action in (1, 2)
    action, share, _ = call(linear_select, qs, params=[1.0, 2.0])  # totals 1, 4, 3.5
    assert action == 1
    np.testing.assert_array_equal(share, [0.0, 1.0])  # greedy for member 1 only
    rule = ensemble_rules.make("linear")
    np.testing.assert_array_equal(rule.params_for(3), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"one weight per member \(3\); got 2"):
        ensemble_rules.make("linear", weights=[1.0, 2.0]).params_for(3)
    with pytest.raises(ValueError, match="weights must be finite numbers"):
        ensemble_rules.make("linear", weights=[np.nan])


def test_follow_by_hand():
    qs = [[1.0, 0.0], [0.0, 1.0]]
    action, share, _ = call(follow_select, qs, params=[1.0])
    assert action == 1
    np.testing.assert_array_equal(share, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"member must be in 0\.\.1 .*got 2"):
        ensemble_rules.make("follow", member=2).params_for(2)
    with pytest.raises(ValueError, match="member must be an integer >= 0"):
        ensemble_rules.make("follow", member=-1)


# -- the registry and plugins --------------------------------------------------------------------
def test_registry_and_entry_point_group():
    assert {"majority", "rank", "confidence", "linear", "follow"} <= set(ensemble_rules.ids())
    assert ensemble_rules.group == "potential_advice.ensemble_rules"
    with pytest.raises(KeyError, match="unknown ensemble rule 'vote'"):
        ensemble_rules.make("vote")
    with pytest.raises(PluginError, match="select kernel must be compiled with numba"):
        EnsembleRule("bad", select=lambda *args: 0)


@njit(cache=True, inline="always")
def _last_member(qs, w, idx, params, rng, scratch, share):
    """A plugin rule: act greedily on the last member."""
    m = qs.shape[0] - 1
    for i in range(qs.shape[0]):
        share[i] = 1.0 if i == m else 0.0
    return greedy_action(qs[m], rng)


def test_a_plugin_rule_runs_in_the_agent():
    from advice import Advisor
    from envs import GridWorldEnv

    rule = EnsembleRule("test/last-v0", select=_last_member)
    agent = EnsembleAgent(4, one_hot((4, 4)), [Advisor("myopic-pb", signal="grid/right-v0")],
                          unshaped=True, rule=rule, runs=2, seed=0, threads=1)
    log = agent.run(GridWorldEnv(size=4), 3)
    votes = log.vote_share()
    assert np.all(votes[..., 0] == 0.0) and np.all(votes[..., 1] == 1.0)
    with pytest.raises(ValueError, match="rule_params: give them with a rule id"):
        EnsembleAgent(4, one_hot((4, 4)), unshaped=True, rule=rule, rule_params={"x": 1})


@njit(cache=True, inline="always")
def _fixed_action(qs, w, idx, params, rng, scratch, share):
    """A broken plugin rule: always the action ``params[0]`` (7 or -1 in a 4-action task)."""
    for i in range(qs.shape[0]):
        share[i] = 1.0 / qs.shape[0]
    return np.int64(params[0])


@pytest.mark.parametrize("action", [7, -1])
def test_a_rule_choosing_an_action_out_of_range_is_a_plugin_error(action):
    from advice import Advisor
    from envs import GridWorldEnv

    rule = EnsembleRule("test/fixed-v0", select=_fixed_action,
                        parameters=lambda n: np.array([float(action)]))

    def agent():
        return EnsembleAgent(4, one_hot((4, 4)), [Advisor("myopic-pb", signal="grid/right-v0")],
                             unshaped=True, rule=rule, runs=2, seed=0, threads=1, epsilon=0.0)

    message = r"ensemble rule 'test/fixed-v0' chose an action outside 0\.\.3 \(run 0\)"
    with pytest.raises(PluginError, match=message):
        agent().run(GridWorldEnv(size=4, max_steps=200), 2)
    with pytest.raises(PluginError, match=message):
        agent().act(np.zeros((2, 2)))
    learner = agent()
    before = learner.q.copy()
    with pytest.raises(PluginError, match=message):  # a' out of range: nothing learns
        learner.learn(np.zeros((2, 2)), np.zeros(2, dtype=np.int64), np.zeros(2),
                      np.array([[0.0, 1.0]] * 2), np.zeros(2, dtype=bool))
    np.testing.assert_array_equal(learner.q, before)
