"""Combination rules: their kernels on hand-computed values, in the agent, and the sum rule
bit for bit as the agent was before rules existed."""

import hashlib

import numpy as np
import pytest

from advice import Advisor, CombinationRule, SarsaAgent, StepSize, combinations, one_hot
from advice.combinations import sum_shaping, unit_bias, weighted_bias, weighted_shaping
from envs import GridWorldEnv

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
SIZE = 3
GAMMA, ALPHA = 0.9, 0.5


def cell(x, y):
    return x * SIZE + y


def test_rule_kernels_by_hand():
    """Rules see every advisor at once: F from the vector of f_i, k from the vector of w_i."""
    f = np.array([1.5, -2.0, 0.25])
    w = np.array([1.0, 0.5, 0.0])
    theta = np.array([2.0, 0.5, 4.0])
    state, k = np.zeros(1), np.full(3, np.nan)
    assert sum_shaping(f, np.zeros(0), state) == 1.5 - 2.0 + 0.25
    unit_bias(w, np.zeros(0), state, k)
    np.testing.assert_array_equal(k, [1.0, 0.5, 0.0])
    assert weighted_shaping(f, theta, state) == 2.0 * 1.5 + 0.5 * -2.0 + 4.0 * 0.25
    weighted_bias(w, theta, state, k)
    np.testing.assert_array_equal(k, [2.0, 0.25, 0.0])


def test_registry_and_entry_point_group():
    assert {"sum", "weights"} <= set(combinations.ids())
    assert combinations.group == "potential_advice.combinations"
    assert combinations.make("sum").id == "sum"
    rule = combinations.make("weights", weights=[1.0, 2.0])
    np.testing.assert_array_equal(rule.params_for(2), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"one weight per advisor \(3\); got 2"):
        rule.params_for(3)
    with pytest.raises(ValueError, match="weights must be finite numbers"):
        combinations.make("weights", weights=[1.0, float("nan")])
    with pytest.raises(KeyError, match="unknown combination rule 'vote'"):
        combinations.make("vote")
    with pytest.raises(Exception, match="must be compiled with numba"):
        CombinationRule("bad", shaping=lambda f, p: 0.0, bias=unit_bias)


def _two_myopic(rule, params=None):
    """Two myopic advisors on a 3 x 3 grid: Φ_1 = 1·R†_right, Φ_2 = 2·R†_down (Eq. 8)."""
    advisors = [Advisor("myopic-pb", signal="grid/right-v0", c=1.0, name="right"),
                Advisor("myopic-pb", signal="grid/down-v0", c=2.0, name="down")]
    return SarsaAgent(4, one_hot((SIZE, SIZE)), advisors, runs=1, gamma=GAMMA, epsilon=0.0,
                      alpha=StepSize(ALPHA, 1.0, form="constant"), seed=0,
                      combination=rule, combination_params=params)


def test_weights_rule_on_a_hand_computed_transition():
    theta = (3.0, 0.25)
    agent = _two_myopic("weights", {"weights": theta})
    s, s2 = (1, 1), (1, 2)
    # a' at s': Q = 0 plus θ_1·1 on right and θ_2·2 on down: right (3 > 0.5)
    a2, f = agent.learn([s], [RIGHT], [0.0], [s2], [False])
    assert int(a2[0]) == RIGHT
    f1 = GAMMA * 1.0 - 1.0  # Eq. 8: γΦ_1(s', right) − Φ_1(s, right)
    f2 = GAMMA * 0.0 - 0.0  # Φ_2 is 0 for right
    np.testing.assert_allclose(f[0], [f1, f2])  # each advisor's own w_i F_i
    big_f = theta[0] * f1 + theta[1] * f2
    assert agent.q[0, cell(*s), RIGHT] == pytest.approx(ALPHA * (0.0 + big_f))
    summed = _two_myopic("sum")  # the same transition summed: down wins (2 > 1)
    a2, _ = summed.learn([s], [RIGHT], [0.0], [s2], [False])
    assert int(a2[0]) == DOWN


def test_weights_rule_refuses_the_wrong_number_of_advisors():
    with pytest.raises(ValueError, match=r"one weight per advisor \(2\); got 1"):
        _two_myopic("weights", {"weights": [1.0]})


def test_diagnostics_count_the_preferred_action_taken():
    agent = SarsaAgent(4, one_hot((SIZE, SIZE)), _two_myopic("sum").advisors, runs=1,
                       gamma=GAMMA, epsilon=0.0, seed=0, diagnostics=True)
    agent.act([(1, 1)])  # right +1, down +2: down is taken
    np.testing.assert_array_equal(agent._traces.follow[0], [[1, 0], [1, 1]])


#: Steps, returns, shaping, Q and Φ of :func:`_golden_run`, hashed, as the agent gave them
#: before weights and combination rules existed (the commit before them).
GOLDEN = "5cfc63375667c6623316ff8318b7b8faef805c7ba631f22f83d4963b27098196"


def _golden_run(**kw):
    env = GridWorldEnv(size=6, max_steps=500)
    advisors = [
        Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.1),
        Advisor("myopic-pb", signal="grid/down-v0", c=0.5),
        Advisor("static-pb", potential="grid/x-plus-y-v0", potential_params={"scale": 0.1}),
    ]
    agent = SarsaAgent(4, one_hot((6, 6)), advisors, runs=3, gamma=0.99, epsilon=0.1,
                       alpha=StepSize(0.05, 0.999), seed=7, **kw)
    log = agent.run(env, 8)
    digest = hashlib.sha256()
    for a in (log.steps, log.returns, log.shaping, agent.q, agent.phi):
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest(), log


def test_sum_rule_is_the_agent_before_rules_bit_for_bit():
    digest, log = _golden_run(combination="sum")
    assert digest == GOLDEN
    frame = log.to_frame(variant="three")
    names = log.advisor_names
    assert [c for c in frame.columns if c.startswith("shaping/")] == [
        f"shaping/{n}" for n in names]
    np.testing.assert_allclose(frame[[f"shaping/{n}" for n in names]].sum(axis=1),
                               frame["shaping"])


def test_diagnostics_in_the_compiled_loop_and_the_frame():
    advisors = [Advisor("myopic-pb", signal="grid/right-v0", c=1.0, name="right"),
                Advisor("myopic-pb", signal="grid/down-v0", c=2.0, name="down")]
    agent = SarsaAgent(4, one_hot((4, 4)), advisors, runs=2, gamma=0.99, epsilon=0.1, seed=1,
                       diagnostics=True)
    log = agent.run(GridWorldEnv(size=4, max_steps=1000), 3)
    # Each advisor's bias prefers one action everywhere: an opinion at every chosen action,
    # one per step of an episode that ends at the goal.
    for i in range(2):
        np.testing.assert_array_equal(log.opinions[:, :, i], log.steps)
    assert np.all(log.followed <= log.opinions)
    assert np.all(log.followed[:, :, 1] > 0)  # the down advisor's bias is the larger
    frame = log.to_frame(variant="v")
    share = log.followed / log.opinions
    np.testing.assert_allclose(frame["followed/down"], share[:, :, 1].ravel())
    np.testing.assert_allclose(frame["shaping/right"], log.shaping[:, :, 0].ravel())
