"""Difference rewards (envs.difference): D_i(z) = G(z) − G(z_{−i} + c_i), G = Σ_j r_j, on the
multi-agent grid by hand (2 and 3 agents on 3 × 3, a few steps, exact values), the
counterfactual on the same random numbers, the compiled loop of several agents on them, and
DRiP (D_i + a potential-based advisor's F_i) through the grid study's config."""

import dataclasses

import numpy as np
import pytest
from numba import njit

from advice import Advisor, StepSize, one_hot
from advice.joint_loop import run_joint
from advice.rng import uniform
from envs.difference import STAY, difference_kernel, difference_step
from envs.multi_cart_pole import MultiCartPoleVectorEnv
from envs.multi_grid import DOWN, LEFT, RIGHT, UP, MultiGridVectorEnv
from experiments.studies.multi_agent import independent_learners
from experiments.studies.multi_grid import MultiGridConfig, run_multi_grid_variant

X = 0  # an action of an agent that has arrived: ignored


def _kernels(n_agents, team=False, goal_reward=1.0, default_action=STAY):
    venv = MultiGridVectorEnv(num_envs=1, n_agents=n_agents, size=3, team_reward=team)
    plain = venv.joint_kernel()
    plain = dataclasses.replace(plain, params=plain.params.copy())
    plain.params[1] = goal_reward
    return plain, difference_kernel(plain, default_action)


def _walk(n_agents, moves, team=False, goal_reward=1.0, default_action=STAY):
    """Step the difference kernel and the plain one side by side through ``moves``; per step
    (positions, D, terminated), after checking that both leave the same state and ends."""
    plain, diff = _kernels(n_agents, team, goal_reward, default_action)
    states = [np.zeros(plain.state_dim), np.zeros(plain.state_dim)]
    rng = np.zeros(4, dtype=np.uint64)
    for k, s in zip((plain, diff), states, strict=True):
        k.reset(s, k.params, rng)
    out = []
    for move in moves:
        actions = np.array(move, dtype=np.int64)
        got = []
        for k, s in zip((plain, diff), states, strict=True):
            r, t = np.zeros(n_agents), np.zeros(n_agents, dtype=np.bool_)
            k.step(s, actions, k.params, rng, r, t)
            got.append((r, t))
        np.testing.assert_array_equal(states[0], states[1])  # the replays leave no trace
        np.testing.assert_array_equal(got[0][1], got[1][1])
        out.append((states[1][:2 * n_agents].reshape(n_agents, 2).tolist(), got[1][0].tolist(),
                    got[1][1].tolist()))
    return out


def test_individual_rewards_by_hand():
    """Two agents from (0, 0) and (1, 0); goal (2, 2); c_i = stay. An agent's move never
    changes what the other is paid (the goal is never blocked), so D_i is its own reward."""
    steps = _walk(2, [(DOWN, DOWN), (RIGHT, DOWN), (RIGHT, RIGHT), (DOWN, X), (RIGHT, X)])
    assert steps == [
        ([[0, 1], [1, 1]], [0.0, 0.0], [False, False]),
        # agent_0 moves first, into agent_1's cell: undone; agent_1 moves on
        ([[0, 1], [1, 2]], [0.0, 0.0], [False, False]),
        # agent_1 arrives: G = 1; without agent_1's move G = 0, without agent_0's G = 1
        ([[1, 1], [2, 2]], [0.0, 1.0], [False, True]),
        ([[1, 2], [2, 2]], [0.0, 0.0], [False, False]),
        # agent_0 arrives; agent_1, off the grid, contributes nothing: D = 1 − 1 = 0
        ([[2, 2], [2, 2]], [1.0, 0.0], [True, False]),
    ]


#: agent_0 to (1, 2) and agent_1 to (2, 1), then both into the goal on the same step.
TO_THE_GOAL_TOGETHER = [(DOWN, RIGHT), (DOWN, DOWN), (RIGHT, RIGHT), (RIGHT, DOWN)]


def test_both_arriving_together_by_hand():
    cells = [[[0, 1], [2, 0]], [[0, 2], [2, 1]], [[1, 2], [2, 1]], [[2, 2], [2, 2]]]
    individual = _walk(2, TO_THE_GOAL_TOGETHER, goal_reward=2.0)
    assert [s[0] for s in individual] == cells
    assert [s[1] for s in individual] == [[0.0, 0.0]] * 3 + [[2.0, 2.0]]  # G 4, each 2 of it
    # team reward: G = 2 × 2 = 4 on the last step, 0 had either stayed: D_i = 4 for both
    team = _walk(2, TO_THE_GOAL_TOGETHER, team=True, goal_reward=2.0)
    assert [s[0] for s in team] == cells
    assert [s[1] for s in team] == [[0.0, 0.0]] * 3 + [[4.0, 4.0]]
    assert team[-1][2] == [True, True]


def test_a_default_action_instead_of_stay_by_hand():
    """c_i = right: agent_0's right from (1, 2) arrives as its counterfactual does (D = 0);
    agent_1's down from (2, 1) arrives where right would have hit the border (D = 1)."""
    steps = _walk(2, TO_THE_GOAL_TOGETHER, default_action=RIGHT)
    assert [s[1] for s in steps] == [[0.0, 0.0]] * 3 + [[0.0, 1.0]]


def test_team_reward_of_three_agents_by_hand():
    """Three agents from (0, 0), (1, 0), (2, 0), team reward 2 (G = 6 when the last arrives):
    the agents that arrive before the last are credited nothing, the last all of G."""
    steps = _walk(3, [(DOWN, DOWN, DOWN), (RIGHT, RIGHT, DOWN), (RIGHT, DOWN, X),
                      (RIGHT, RIGHT, X), (DOWN, X, X), (RIGHT, X, X)], team=True,
                  goal_reward=2.0)
    assert steps == [
        ([[0, 1], [1, 1], [2, 1]], [0.0] * 3, [False] * 3),
        # agent_0 into agent_1's cell and agent_1 into agent_2's: both undone (the others had
        # not moved yet); agent_2 arrives, which pays no one while the others are out
        ([[0, 1], [1, 1], [2, 2]], [0.0] * 3, [False] * 3),
        ([[0, 1], [1, 2], [2, 2]], [0.0] * 3, [False] * 3),
        ([[1, 1], [2, 2], [2, 2]], [0.0] * 3, [False] * 3),
        ([[1, 2], [2, 2], [2, 2]], [0.0] * 3, [False] * 3),
        # agent_0 arrives last: G = 3 × 2; had it stayed, G = 0
        ([[2, 2], [2, 2], [2, 2]], [6.0, 0.0, 0.0], [True] * 3),
    ]


@njit(cache=True)
def _noisy_step(state, actions, params, rng, rewards, terminated):
    """A stochastic joint step: r_j = u + a_j, u one draw shared by the agents (a multiple of
    2^-20, so that the sums below are exact)."""
    u = np.floor(uniform(rng) * 2.0**20) / 2.0**20
    state[0] += u
    for j in range(actions.shape[0]):
        rewards[j] = u + actions[j]
        terminated[j] = False


@njit(cache=True)
def _noisy_difference_step(state, actions, params, rng, rewards, terminated):
    difference_step(_noisy_step, state, actions, params, rng, rewards, terminated)


def test_the_counterfactual_draws_the_same_random_numbers():
    """D_i = (3u + Σa) − (3u + Σa − a_i + c) = a_i − c only if every replay draws the same u;
    the run's stream advances once, as for the plain step."""
    params = np.array([0.0, 1.0])  # the env's (unused), then c = 1
    rng = np.array([1, 2, 3, 4], dtype=np.uint64)
    twin = rng.copy()
    state, plain_state = np.zeros(1), np.zeros(1)
    r, t = np.zeros(3), np.zeros(3, dtype=np.bool_)
    _noisy_difference_step(state, np.array([0, 1, 3]), params, rng, r, t)
    np.testing.assert_array_equal(r, [-1.0, 0.0, 2.0])
    _noisy_step(plain_state, np.array([0, 1, 3]), params, twin, np.zeros(3), t)
    np.testing.assert_array_equal(rng, twin)
    np.testing.assert_array_equal(state, plain_state)


def test_the_multi_cart_pole_shares_a_fall_only_when_a_push_decides_it():
    """G = −n when the pole falls. c_i = push right: two agents pushing left keep a pole that
    falls to the left up where one agent's push alone (the other's cancelled) does not, so each
    is credited the whole n."""
    venv = MultiCartPoleVectorEnv(num_envs=1, n_agents=2, integrator="semi-implicit")
    plain = venv.joint_kernel()
    diff = difference_kernel(plain, 1)
    assert diff.params[-1] == 1.0 and diff.name.endswith("difference rewards")
    rng = np.zeros(4, dtype=np.uint64)
    found = 0
    for xi in np.linspace(-np.pi / 4, -np.pi / 4 + 0.05, 400):  # at the limit, leaning left
        start = np.array([0.0, 0.0, xi, -0.5])
        outcome = {}
        for a in ((0, 0), (0, 1), (1, 0), (1, 1)):
            s, r, t = start.copy(), np.zeros(2), np.zeros(2, dtype=np.bool_)
            plain.step(s, np.array(a), plain.params, rng, r, t)
            outcome[a] = r.sum()
        s, r, t = start.copy(), np.zeros(2), np.zeros(2, dtype=np.bool_)
        diff.step(s, np.array([0, 0]), diff.params, rng, r, t)
        expected = [outcome[(0, 0)] - outcome[(1, 0)], outcome[(0, 0)] - outcome[(0, 1)]]
        np.testing.assert_array_equal(r, expected)
        if outcome[(0, 0)] == 0.0 and outcome[(1, 0)] == -2.0:
            found += 1
            np.testing.assert_array_equal(r, [2.0, 2.0])
    assert found > 0  # some lean only both pushes together save


def _learners(venv, advisors, runs=3, seed=5):
    return independent_learners(
        venv.possible_agents, advisors, n_actions=4, features=one_hot((5, 5)), runs=runs,
        seed=seed, gamma=0.99, epsilon=0.1, alpha=StepSize(0.05, 0.99),
    )


def test_individual_difference_rewards_are_the_plain_loop_bit_for_bit():
    """On the grid with individual rewards and c_i = stay, D_i = r_i at every step (above): the
    compiled loop on the difference kernel learns exactly what it learns on the plain one."""
    venv = MultiGridVectorEnv(num_envs=3, n_agents=3, size=5, max_steps=150)
    advice = {"agent_1": [Advisor("static-pb", potential="grid/x-plus-y-v0")]}
    a, b = _learners(venv, advice), _learners(venv, advice)
    plain = run_joint(venv.joint_kernel(), a, 6, seed=1)
    diff = run_joint(difference_kernel(venv.joint_kernel()), b, 6, seed=1)
    for field in ("steps", "returns", "shaping", "truncated", "team_steps"):
        np.testing.assert_array_equal(getattr(diff, field), getattr(plain, field))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.q, y.q)


def test_team_difference_rewards_credit_the_last_to_arrive():
    """With the team reward (1) of three agents, an episode pays D_i = 3 to the agents whose
    arrival ended it and 0 to the rest (0 to all when it is cut off)."""
    venv = MultiGridVectorEnv(num_envs=3, n_agents=3, size=5, max_steps=400, team_reward=True)
    log = run_joint(difference_kernel(venv.joint_kernel()), _learners(venv, {}), 8, seed=1)
    assert set(np.unique(log.returns)) <= {0.0, 3.0}
    done = ~log.truncated.any(axis=2)
    assert done.any()
    assert (log.returns.max(axis=2)[done] == 3.0).all()
    assert (log.returns[~done] == 0.0).all()
    assert (log.returns.sum(axis=2)[done] < 9.0).any()  # not everyone credited every time


def test_drip_through_the_grid_study():
    """DRiP: static PB advice (F = γΦ(s′) − Φ(s)) on difference rewards, through the config."""
    config = MultiGridConfig(runs=2, episodes=3, n_agents=2, size=4, max_steps=200,
                             variants=("static-pb",), team_reward=True,
                             difference_rewards=True)
    frame = run_multi_grid_variant(config, "static-pb")
    assert set(frame["return"].unique()) <= {0.0, 2.0}
    assert (frame["shaping"] != 0.0).any()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"difference_rewards": "yes"}, "difference_rewards"),
     ({"default_action": 4}, "default_action"), ({"default_action": -2}, "default_action"),
     ({"default_action": 1.5}, "default_action")],
)
def test_bad_difference_configs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MultiGridConfig(**kwargs)


def test_bad_difference_kernels():
    grid = MultiGridVectorEnv(num_envs=1, n_agents=2, size=3).joint_kernel()
    cart = MultiCartPoleVectorEnv(num_envs=1, n_agents=2).joint_kernel()
    for kernel, action in ((grid, 4), (grid, -2), (grid, True), (grid, 1.0), (cart, STAY),
                           (cart, 2)):
        with pytest.raises(ValueError, match="default_action"):
            difference_kernel(kernel, action)
    with pytest.raises(ValueError, match="no difference step"):
        difference_kernel(dataclasses.replace(grid, step=_noisy_step))
    assert difference_kernel(grid, UP).params[-1] == 0.0
    assert difference_kernel(grid, LEFT).params[-1] == 3.0


def test_the_multi_cart_pole_study_pays_difference_rewards_when_asked():
    """The study's config reaches the joint loop: the records equal the loop on the difference
    kernel of the config's env, and differ from the plain study's."""
    from experiments.studies.multi_agent import run_joint_learners
    from experiments.studies.multi_cart_pole import (
        MultiCartPoleConfig,
        run_multi_cart_pole_task,
    )
    from experiments.studies.table_1 import cart_pole_features

    kw = dict(runs=2, episodes=3, n_agents=2, max_steps=500, n_tilings=4, variants=("base",),
              gammas=(0.8,))
    config = MultiCartPoleConfig(**kw, difference_rewards=True, default_action=1)
    frame = run_multi_cart_pole_task(config, "base", 0.8)
    plain = run_multi_cart_pole_task(MultiCartPoleConfig(**kw), "base", 0.8)
    venv = config.env()
    learners = independent_learners(
        venv.possible_agents, {}, n_actions=2, features=cart_pole_features(config),
        runs=2, seed=config.seed, gamma=0.8, epsilon=config.epsilon,
        alpha=StepSize(config.alpha, config.tau), divide_by_active=config.divide_by_tilings,
        lam=config.lam, traces=config.traces)
    log = run_joint_learners(venv, learners, 3, config.seed, False,
                             difference_kernel(venv.joint_kernel(), 1))
    np.testing.assert_array_equal(frame["return"].to_numpy(),
                                  log.to_frame(variant="base", gamma=0.8)["return"].to_numpy())
    # the plain study pays −1 to every agent at a fall; a fall the other push would not have
    # prevented is no one's difference
    assert (plain["return"] == -config.drop_penalty).any()
    assert not np.array_equal(frame["return"].to_numpy(), plain["return"].to_numpy())


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"difference_rewards": "yes"}, "difference_rewards"),
    ({"default_action": 2}, "default_action"), ({"default_action": -1}, "default_action"),
    ({"default_action": True}, "default_action")])
def test_bad_multi_cart_pole_difference_configs(kwargs, match):
    from experiments.studies.multi_cart_pole import MultiCartPoleConfig

    with pytest.raises(ValueError, match=match):
        MultiCartPoleConfig(**kwargs)
