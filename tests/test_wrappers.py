"""The advice wrappers: the ecosystem's checkers, the library's own F, a Q-learner helped."""

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test
from scipy import stats

from advice import Advisor, SarsaAgent, StepSize, one_hot
from advice.wrappers import AdviceWrapper, ParallelAdviceWrapper
from envs import GridWorldEnv, MultiGridEnv

SIZE, GAMMA = 3, 0.9


def look_back(c=2.0):
    return Advisor("look-back", signal="grid/right-down-v0", c=c)


def dynamic():
    return Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.1)


def static(scale=0.5):
    return Advisor("static-pb", potential="grid/x-plus-y-v0", potential_params={"scale": scale})


def agent_of(advisor, seed=0):
    """The library's agent, on the plugin sets tests/test_transitions.py compiles."""
    return SarsaAgent(4, one_hot((SIZE, SIZE)), [advisor], runs=1, gamma=GAMMA, epsilon=0.3,
                      alpha=StepSize(0.5, 1.0, form="constant"), seed=seed)


def drive(agent, env, episodes):
    """The agent acts through the wrapper; yields (info, agent's shaping, terminated)."""
    for _ in range(episodes):
        obs, _ = env.reset()
        a = int(agent.act(obs[None])[0])
        done = False
        while not done:
            obs2, reward, terminated, truncated, info = env.step(a)
            a2, f = agent.learn(obs[None], [a], [reward - info["shaping"]], obs2[None],
                                [terminated])
            yield info, f[0], terminated
            obs, a, done = obs2, int(a2[0]), terminated or truncated
        agent.end_episode([True])


def test_gymnasium_check_env_passes():
    env = AdviceWrapper(GridWorldEnv(size=SIZE), [dynamic(), static(), look_back()],
                        gamma=GAMMA, features=one_hot((SIZE, SIZE)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "different from the unwrapped version"
        check_env(env)


def test_pettingzoo_parallel_api_test_passes():
    env = MultiGridEnv(size=SIZE, n_agents=2)
    wrapped = ParallelAdviceWrapper(env, {"agent_0": [dynamic(), look_back()],
                                          "agent_1": [static()]},
                                    gamma=GAMMA, features=one_hot((SIZE, SIZE)))
    parallel_api_test(wrapped, num_cycles=100)
    obs, _ = wrapped.reset(seed=0)
    obs2, _, _, _, infos = wrapped.step({"agent_0": 1, "agent_1": 2})  # right, down
    assert infos["agent_0"]["advisor_shaping"].tolist()[1] == 2.0  # look-back: c R†(s, right)
    phi = {k: 0.5 * float(np.sum(v)) for k, v in obs.items()}  # Φ = (x + y)/2
    phi2 = {k: 0.5 * float(np.sum(v)) for k, v in obs2.items()}
    assert infos["agent_1"]["shaping"] == GAMMA * phi2["agent_1"] - phi["agent_1"]  # Eq. 7


def test_look_back_shaping_equals_the_librarys_look_back():
    """F_t = Φ(s_t, a_t) − Φ(s_{t-1}, a_{t-1})/γ, Φ = c R†: the wrapper's is the agent's."""
    env = AdviceWrapper(GridWorldEnv(size=SIZE, max_steps=30), [look_back()], gamma=GAMMA)
    pairs = [(info["shaping"], f[0]) for info, f, _ in drive(agent_of(look_back()), env, 8)]
    assert len(pairs) > 20 and len({w for w, _ in pairs}) > 2  # several distinct F seen
    assert [w for w, _ in pairs] == [a for _, a in pairs]  # bit for bit


def test_static_shaping_equals_the_librarys_eq_7():
    env = AdviceWrapper(GridWorldEnv(size=SIZE, max_steps=30), [static()], gamma=GAMMA)
    pairs = [(info["shaping"], f[0]) for info, f, _ in drive(agent_of(static()), env, 5)]
    assert [w for w, _ in pairs] == [a for _, a in pairs]
    assert {w for w, _ in pairs} >= {GAMMA * 0.5 - 0.0, -0.5 * 3}  # Eq. 7; Φ(goal) = 0


def test_dynamic_look_back_is_eq_13_one_step_late():
    """The wrapper's Φ learns as the agent's on the same (s, a, s', a'); its look-back F_t is
    the agent's Eq. 13 F of the previous transition over γ (plus the last one's at the end)."""
    agent = agent_of(dynamic())
    env = AdviceWrapper(GridWorldEnv(size=SIZE, max_steps=1000), [dynamic()], gamma=GAMMA,
                        features=one_hot((SIZE, SIZE)))  # every episode ends at the goal
    episode, checked = [], 0
    for info, f, terminated in drive(agent, env, 10):
        episode.append((info["shaping"], f[0]))
        if not terminated:
            continue
        wrapper_f = [w for w, _ in episode]
        eq13 = [a for _, a in episode]
        if checked == 0:
            assert wrapper_f[0] == 0.0  # F_0 = Φ(s_0, a_0) − 0: Φ_0 = 0, nothing before it
        late = [e / GAMMA for e in eq13[:-1]]
        late[-1] += eq13[-1]
        np.testing.assert_allclose(wrapper_f[1:], late, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(env.shaping.phi[0], agent.phi[0, 0])
        checked += 1
        episode = []
    assert checked == 10
    assert np.abs(env.shaping.phi).max() > 0.1  # Φ learned something


def test_combination_rule_and_weights_combine_the_advisors():
    advisors = [look_back(), static(), Advisor("look-back", signal="grid/right-down-v0",
                                               c=1.0, weight=0.5)]
    env = AdviceWrapper(GridWorldEnv(size=SIZE), advisors, gamma=GAMMA,
                        combination="weights", combination_params={"weights": [1.0, 3.0, 2.0]})
    env.reset()
    _, reward, _, _, info = env.step(1)  # right, from (0, 0) to (1, 0)
    f = info["advisor_shaping"]
    assert f.tolist() == [2.0, GAMMA * 0.5, 0.5 * 1.0]  # w_i(e) F_i
    assert info["shaping"] == 2.0 + 3.0 * GAMMA * 0.5 + 2.0 * 0.5 == reward  # Σ θ_i f_i


def test_wrapper_refuses_what_it_cannot_give():
    with pytest.raises(ValueError, match="cannot give method 'myopic-pb'.*'look-back'"):
        AdviceWrapper(GridWorldEnv(size=SIZE),
                      [Advisor("myopic-pb", signal="grid/right-down-v0")])
    with pytest.raises(ValueError, match="features and n_actions"):
        AdviceWrapper(GridWorldEnv(size=SIZE), [dynamic()])
    with pytest.raises(ValueError, match="lam must be 0"):
        AdviceWrapper(GridWorldEnv(size=SIZE), [Advisor("dynamic-pb-vf", signal="grid/"
                      "right-down-v0", lam=0.5)], features=one_hot((SIZE, SIZE)))
    with pytest.raises(ValueError, match="no agent called bob"):
        ParallelAdviceWrapper(MultiGridEnv(size=SIZE), {"bob": [static()]})


def q_learning(env, seed, episodes=20, size=10, gamma=0.99, alpha=0.5, epsilon=0.1):
    """A plain tabular ε-greedy Q-learner that knows nothing of advice: its steps per episode."""
    rng = np.random.default_rng(seed)
    q = np.zeros((size, size, 4))
    steps = []
    for _ in range(episodes):
        (x, y), _ = env.reset()
        done, n = False, 0
        while not done:
            best = np.flatnonzero(q[x, y] == q[x, y].max())
            a = int(rng.integers(4)) if rng.random() < epsilon else int(rng.choice(best))
            (x2, y2), r, terminated, truncated, _ = env.step(a)
            target = r if terminated else r + gamma * q[x2, y2].max()
            q[x, y, a] += alpha * (target - q[x, y, a])
            x, y, n, done = x2, y2, n + 1, terminated or truncated
        steps.append(n)
    return sum(steps)


def test_a_q_learner_learns_the_grid_faster_through_the_wrapper():
    """Paired over seeds: Q-learning on the 10 x 10 grid, plain and through static PB."""
    plain, advised = [], []
    for seed in range(10):
        plain.append(q_learning(GridWorldEnv(size=10, max_steps=2000), seed))
        env = AdviceWrapper(GridWorldEnv(size=10, max_steps=2000), [static(1 / 18)],
                            gamma=0.99)
        advised.append(q_learning(env, seed))
    t, p = stats.ttest_rel(plain, advised)
    assert np.mean(advised) < 0.5 * np.mean(plain)
    assert t > 0 and p < 0.001
