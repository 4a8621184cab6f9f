"""The ensemble agent: members equal single learners fed the same transitions, Watkins's trace
cut by hand, off- and on-policy learning, diagnostics, errors."""

import numpy as np
import pytest
from conftest import assert_python_api_is_the_loop

from advice import Advisor, EnsembleAgent, EnsembleLog, SarsaAgent, StepSize, Weight, one_hot
from envs import CartPoleEnv, GridWorldEnv
from envs.cart_pole_plugins import cart_pole_tiling

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
RULES = ("majority", "rank", "confidence", "linear", "follow")


def grid_advisors():
    return [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", c=1.0, beta=0.2, name="good")]


# -- one member is a SarsaAgent ----------------------------------------------------------------
@pytest.mark.parametrize("rule", RULES)
def test_one_on_policy_member_is_the_sarsa_agent_bit_for_bit(rule):
    kw = dict(runs=3, gamma=0.95, epsilon=0.1, alpha=StepSize(0.3, 0.99), seed=5, threads=1,
              lam=0.5)
    env = GridWorldEnv(size=6, max_steps=300)
    single = SarsaAgent(4, one_hot((6, 6)), grid_advisors(), **kw)
    params = {"single_tiling": "gap"} if rule == "confidence" else None  # one-hot
    ensemble = EnsembleAgent(4, one_hot((6, 6)), grid_advisors(), rule=rule,
                             rule_params=params, learning="on-policy", **kw)
    a, b = single.run(env, 8), ensemble.run(env, 8)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.shaping, b.shaping)
    np.testing.assert_array_equal(single.q, ensemble.q[:, 0])
    np.testing.assert_array_equal(single.phi, ensemble.phi)
    np.testing.assert_array_equal(single.rng, ensemble.rng)


def test_one_member_with_a_bias_and_tile_coding_is_the_sarsa_agent():
    """Cart-pole: tile coding, myopic advice's bias, α decay per episode, Sarsa(λ)."""
    kw = dict(runs=2, gamma=0.9, epsilon=0.05, alpha=StepSize(0.5, 0.9), seed=3, threads=1,
              lam=0.4)
    advisors = [Advisor("myopic-pb", signal="cart-pole/lean-v0", c=0.1)]
    env = CartPoleEnv(max_steps=300)
    single = SarsaAgent(2, cart_pole_tiling(), advisors, **kw)
    ensemble = EnsembleAgent(2, cart_pole_tiling(), advisors, rule="confidence",
                             learning="on-policy", **kw)
    a, b = single.run(env, 4), ensemble.run(env, 4)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(single.q, ensemble.q[:, 0])


def test_an_unshaped_member_alone_is_the_base_learner():
    kw = dict(runs=2, gamma=0.95, epsilon=0.1, alpha=0.2, seed=1, threads=1)
    env = GridWorldEnv(size=5)
    single = SarsaAgent(4, one_hot((5, 5)), [], **kw)
    ensemble = EnsembleAgent(4, one_hot((5, 5)), [], unshaped=True, learning="on-policy", **kw)
    np.testing.assert_array_equal(single.run(env, 5).steps, ensemble.run(env, 5).steps)
    np.testing.assert_array_equal(single.q, ensemble.q[:, 0])
    assert ensemble.member_names == ["unshaped"]


def test_the_python_api_is_the_compiled_loop():
    def make():
        advisors = grid_advisors() + [Advisor("myopic-pb", signal="grid/right-v0", c=0.5)]
        return EnsembleAgent(4, one_hot((6, 6)), advisors, unshaped=True, rule="rank",
                             runs=3, gamma=0.95, epsilon=0.1, alpha=StepSize(0.2, 0.99),
                             seed=2, threads=1, lam=0.3)

    assert_python_api_is_the_loop(make, 3, 5, 6, 200)


def test_threads_do_not_change_the_results():
    def make(threads):
        return EnsembleAgent(4, one_hot((6, 6)), grid_advisors(), unshaped=True, runs=6,
                             seed=4, threads=threads, lam=0.5)

    one, two = make(1), make(2)
    env = GridWorldEnv(size=6)
    np.testing.assert_array_equal(one.run(env, 6).steps, two.run(env, 6).steps)
    np.testing.assert_array_equal(one.q, two.q)


# -- each member is a plain-Python learner on the same transitions -----------------------------
SIZE, GAMMA, ALPHA, LAM, BETA = 4, 0.9, 0.3, 0.6, 0.25
SIGNALS = {"grid/right-down-v0": lambda a: float(a in (RIGHT, DOWN)),
           "grid/right-v0": lambda a: float(a == RIGHT),
           "grid/down-v0": lambda a: float(a == DOWN)}
#: (method, signal, c) of each member; the unshaped member comes last
MEMBERS = [("non-pb-advice", "grid/right-down-v0", 0.5), ("myopic-pb", "grid/right-v0", 2.0),
           ("dynamic-pb-vf", "grid/down-v0", 1.0)]
PHI_INIT = 0.3


def cell(s):
    return int(s[0]) * SIZE + int(s[1])


class PlainMember:
    """One member as plain Python: Q-learning / Watkins Q(λ) or Sarsa(λ) on r + F."""

    def __init__(self, method, signal, c, off_policy):
        self.method, self.r_dag, self.c, self.off = method, SIGNALS.get(signal), c, off_policy
        self.q = np.zeros((SIZE * SIZE, 4))
        self.z = np.zeros_like(self.q)
        self.phi = np.full_like(self.q, PHI_INIT if method == "dynamic-pb-vf" else 0.0)
        self.phi0 = self.phi.copy()

    def bias(self, s):
        if self.method == "myopic-pb":
            return np.array([self.c * self.r_dag(b) for b in range(4)])
        if self.method == "dynamic-pb-vf":
            return self.phi0[cell(s)].copy()  # Eq. 18
        return np.zeros(4)

    def start(self):
        self.z[:] = 0.0

    def learn(self, s, a, r, s2, terminal, a2):
        qs = self.q[cell(s2)] + self.bias(s2)  # before this step's updates
        b = a2
        if self.off and not terminal and qs[a2] != qs.max():
            b = int(np.argmax(qs))  # a*: the member's own greedy action
        if self.method == "non-pb-advice":
            f = self.c * self.r_dag(a)
        elif self.method == "myopic-pb":  # Eq. 8 with Φ = c R†
            f = (0.0 if terminal else GAMMA * self.c * self.r_dag(b)) - self.c * self.r_dag(a)
        elif self.method == "dynamic-pb-vf":  # Eqs. 10-13
            before = self.phi[cell(s), a]
            nxt = 0.0 if terminal else self.phi[cell(s2), b]
            self.phi[cell(s), a] += BETA * (-self.c * self.r_dag(a) + GAMMA * nxt - before)
            f = (0.0 if terminal else GAMMA * self.phi[cell(s2), b]) - before
        else:
            f = 0.0
        q_next = 0.0 if terminal else self.q[cell(s2), b]
        delta = r + f + GAMMA * q_next - self.q[cell(s), a]
        self.z *= GAMMA * LAM
        self.z[self.z < 1e-4] = 0.0
        self.z[cell(s), a] = 1.0  # replacing traces
        self.q += ALPHA * delta * self.z
        if b != a2:  # Watkins: a' was not greedy for this member
            self.z[:] = 0.0
        return f


def random_episodes(seed, episodes=3, length=25):
    """Transitions (s, a, r, s', terminal, a') over a 4 x 4 grid, the last one terminal."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        s = rng.integers(0, SIZE, 2)
        a = int(rng.integers(4))
        steps = []
        for t in range(length):
            s2 = rng.integers(0, SIZE, 2)
            a2 = int(rng.integers(4))
            steps.append((s, a, float(rng.normal()), s2, t == length - 1, a2))
            s, a = s2, a2
        out.append(steps)
    return out


@pytest.mark.parametrize("learning", ["off-policy", "on-policy"])
def test_members_equal_plain_learners_fed_the_same_transitions(learning):
    advisors = [Advisor(m, signal=sig, c=c, beta=BETA,
                        phi_init=PHI_INIT if m == "dynamic-pb-vf" else 0.0)
                for m, sig, c in MEMBERS]
    agent = EnsembleAgent(4, one_hot((SIZE, SIZE)), advisors, unshaped=True, runs=1,
                          gamma=GAMMA, epsilon=0.2, alpha=ALPHA, lam=LAM, learning=learning,
                          seed=0)
    plain = [PlainMember(m, sig, c, learning == "off-policy") for m, sig, c in MEMBERS]
    plain.append(PlainMember("base", None, 0.0, learning == "off-policy"))
    cut = 0
    for episode in random_episodes(7):
        agent.act([episode[0][0]])
        for member in plain:
            member.start()
        for s, a, r, s2, terminal, a2 in episode:
            returned, f = agent.learn([s], [a], [r], [s2], [terminal], next_actions=[a2])
            expected = [m.learn(s, a, r, s2, terminal, a2) for m in plain]
            assert int(returned[0]) == (0 if terminal else a2)
            np.testing.assert_allclose(f[0], expected, rtol=1e-12, atol=1e-12)
            cut += sum(not terminal and m.q[cell(s2)].max() > m.q[cell(s2), a2] for m in plain)
        agent.end_episode([True])
    for i, member in enumerate(plain):
        np.testing.assert_allclose(agent.q[0, i], member.q, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(agent.phi[0, i], member.phi, rtol=1e-12, atol=1e-12)
    assert cut > 0  # the sequence did take actions some members would not


# -- Watkins's trace cut and the two kinds of learning, by hand --------------------------------
def cell3(x, y):
    return x * 3 + y


def three_steps(learning):
    """Three transitions on a 3 x 3 grid; the second next action (up) is not greedy."""
    agent = EnsembleAgent(4, one_hot((3, 3)), [], unshaped=True, runs=1, gamma=0.9,
                          epsilon=0.0, alpha=0.5, lam=0.5, learning=learning)
    agent.act([(0, 0)])
    agent.q[0, 0, cell3(1, 0), DOWN] = 1.0
    agent.q[0, 0, cell3(1, 1), RIGHT] = 2.0
    agent.learn([(0, 0)], [RIGHT], [0.0], [(1, 0)], [False], next_actions=[DOWN])
    agent.learn([(1, 0)], [DOWN], [0.0], [(1, 1)], [False], next_actions=[UP])
    agent.learn([(1, 1)], [UP], [1.0], [(1, 0)], [False], next_actions=[DOWN])
    q = agent.q[0, 0]
    return q[cell3(0, 0), RIGHT], q[cell3(1, 0), DOWN], q[cell3(1, 1), UP]


def test_watkins_cuts_the_traces_after_a_non_greedy_action_by_hand():
    # γ = 0.9, λ = 0.5 (γλ = 0.45), α = 0.5
    # 1: δ = 0 + 0.9·max Q(1,0) − 0 = 0.9              Q(0,0,R) = 0.45
    # 2: δ = 0 + 0.9·max Q(1,1) − 1 = 0.9·2 − 1 = 0.8    (bootstraps on right, not on up)
    #    Q(1,0,D) = 1 + 0.5·0.8 = 1.4, Q(0,0,R) = 0.45 + 0.5·0.8·0.45 = 0.63; up is not
    #    greedy at (1,1): the traces are cut
    # 3: δ = 1 + 0.9·1.4 − 0 = 2.26: only (1,1,U) has a trace: Q(1,1,U) = 1.13
    np.testing.assert_allclose(three_steps("off-policy"), [0.63, 1.4, 1.13], rtol=1e-12)


def test_on_policy_bootstraps_on_the_executed_action_by_hand():
    # 2: δ = 0 + 0.9·Q(1,1,U) − 1 = −1: Q(1,0,D) = 0.5, Q(0,0,R) = 0.45 − 0.5·0.45 = 0.225
    # 3: δ = 1 + 0.9·0.5 − 0 = 1.45, traces 0.45² = 0.2025, 0.45, 1 (nothing cut)
    expected = [0.225 + 0.5 * 1.45 * 0.2025, 0.5 + 0.5 * 1.45 * 0.45, 0.5 * 1.45]
    np.testing.assert_allclose(three_steps("on-policy"), expected, rtol=1e-12)


def test_off_policy_members_learn_from_another_behaviour():
    """Q-learning from a uniformly random behaviour finds the greedy path; Sarsa on that
    behaviour learns the random policy's (lower) values."""
    env = GridWorldEnv(size=4, max_steps=400)
    values = {}
    for learning in ("off-policy", "on-policy"):
        agent = EnsembleAgent(4, one_hot((4, 4)), [], unshaped=True, runs=1, gamma=0.9,
                              epsilon=1.0, alpha=0.2, learning=learning, seed=0)
        agent.run(env, 200)
        values[learning] = agent.q_values([(0, 0)], "unshaped")[0].max()
    assert values["off-policy"] > values["on-policy"] + 0.05


# -- diagnostics -------------------------------------------------------------------------------
def test_counts_of_one_decision_by_hand():
    advisors = [Advisor("myopic-pb", signal="grid/right-v0", name="right"),
                Advisor("myopic-pb", signal="grid/right-v0", name="right too"),
                Advisor("myopic-pb", signal="grid/down-v0", name="down"),
                Advisor("base", name="flat")]
    agent = EnsembleAgent(4, one_hot((3, 3)), advisors, runs=1, epsilon=0.0, rule="rank")
    # q_i = Q_i + c R†_i(s, ·): right members [0, 1, 0, 0], down [0, 0, 1, 0], flat [0, 0, 0, 0]
    # Borda points of right: 3 + 3 (above 3 actions) + 1 (down's: tied with 2 others) + 1.5
    # (the flat member gives (A - 1) / 2 to every action) = 8.5; down gets 1 + 1 + 3 + 1.5
    a = int(agent.act([(0, 0)])[0])
    follow, decisions = agent._traces.member_follow[0], agent._traces.decisions
    assert a == RIGHT
    assert decisions[0, 0] == 1
    np.testing.assert_array_equal(follow[:, 0], [1, 1, 1, 0])  # the flat member has no opinion
    np.testing.assert_array_equal(follow[:, 1], [1, 1, 0, 0])
    np.testing.assert_allclose(follow[:, 2], np.array([3.0, 3.0, 1.0, 1.5]) / 8.5)
    # an executed next action given to learn: counted as followed, not as a decision
    agent.learn([(0, 0)], [RIGHT], [0.0], [(1, 0)], [False], next_actions=[DOWN])
    np.testing.assert_array_equal(follow[:, 0], [2, 2, 2, 0])
    np.testing.assert_array_equal(follow[:, 1], [1, 1, 1, 0])
    assert decisions[0, 0] == 1


def test_the_log_and_its_frame():
    advisors = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", name="good"),
                Advisor("dynamic-pb-vf", signal="grid/left-up-v0", name="bad",
                        weight=Weight.off_after(2))]
    agent = EnsembleAgent(4, one_hot((5, 5)), advisors, unshaped=True, runs=2, seed=0,
                          rule="majority", threads=1)
    log = agent.run(GridWorldEnv(size=5), 4)
    assert isinstance(log, EnsembleLog) and log.member_names == ["good", "bad", "unshaped"]
    share = log.vote_share()
    assert share.shape == (2, 4, 3)
    np.testing.assert_allclose(np.nansum(share, axis=2), 1.0)  # majority credits every vote
    assert np.all(log.decisions <= log.steps + 1)
    assert np.all(log.shaping[:, 2:, 1] == 0.0)  # the bad advisor switched off after 2
    assert np.all(log.shaping[..., 2] == 0.0)  # the unshaped member
    frame = log.to_frame(variant="ensemble")
    for measure in ("shaping", "followed", "votes"):
        assert f"{measure}/good" in frame.columns and f"{measure}/unshaped" in frame.columns
    assert len(frame) == 8
    np.testing.assert_allclose(frame["votes/bad"], share[:, :, 1].ravel())


def test_confidence_on_cart_pole_off_policy_with_traces():
    env = CartPoleEnv(max_steps=200)
    advisors = [Advisor("dynamic-pb-vf", signal="cart-pole/lean-v0", c=0.1, name="lean"),
                Advisor("myopic-pb", signal="cart-pole/centre-v0", c=0.1, name="centre")]
    agent = EnsembleAgent(2, cart_pole_tiling(), advisors, unshaped=True, rule="confidence",
                          runs=2, seed=0, gamma=0.9, lam=0.5, threads=1)
    log = agent.run(env, 5)
    assert log.steps.shape == (2, 5) and np.all(log.steps > 0)
    assert np.all(np.isfinite(agent.q))
    np.testing.assert_allclose(np.nansum(log.vote_share(), axis=2), 1.0)  # one member each
    assert agent.describe()["rule"] == "confidence"


def test_the_benchmark_runs_on_a_tiny_size():
    from experiments.benchmarks import cli as benchmark

    out = benchmark.benchmark(["--task", "ensemble", "--runs", "1", "--ensemble-episodes", "1",
                               "--ensemble-min-steps", "1", "--ensemble-repeats", "1",
                               "--ensemble-tasks", "grid", "--ensemble-members", "2"])
    (row,) = out["ensemble"]
    assert row["task"] == "grid" and row["members"] == 2
    assert row["member_steps_per_s"] == pytest.approx(2 * row["ensemble_steps_per_s"])


# -- bad input ---------------------------------------------------------------------------------
def test_bad_input_names_the_parameter():
    feats = one_hot((3, 3))
    with pytest.raises(ValueError, match=r"learning must be one of 'off-policy', 'on-policy'; "
                                         r"got 'q'"):
        EnsembleAgent(4, feats, unshaped=True, learning="q")
    with pytest.raises(ValueError, match="an ensemble needs at least one member"):
        EnsembleAgent(4, feats)
    with pytest.raises(KeyError, match="unknown ensemble rule 'vote'"):
        EnsembleAgent(4, feats, unshaped=True, rule="vote")
    with pytest.raises(TypeError, match="rule must be an ensemble rule id"):
        EnsembleAgent(4, feats, unshaped=True, rule=3)
    with pytest.raises(ValueError, match=r"'follow' rule's member must be in 0\.\.0"):
        EnsembleAgent(4, feats, unshaped=True, rule="follow", rule_params={"member": 1})
    with pytest.raises(TypeError, match="takes no 'combination'"):
        EnsembleAgent(4, feats, unshaped=True, combination="sum")
    with pytest.raises(TypeError, match=r"advisors\[0\] must be an Advisor"):
        EnsembleAgent(4, feats, ["x"])
    with pytest.raises(ValueError, match="unshaped must be True or False"):
        EnsembleAgent(4, feats, unshaped="yes")
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\]"):
        EnsembleAgent(4, feats, unshaped=True, gamma=2.0)
    agent = EnsembleAgent(4, feats, unshaped=True)
    agent.act([(0, 0)])
    with pytest.raises(ValueError, match=r"next_actions: run 0's action 7 is not in 0\.\.3"):
        agent.learn([(0, 0)], [0], [0.0], [(0, 1)], [False], next_actions=[7])
    with pytest.raises(ValueError, match=r"member must be an index in 0\.\.0 or a name"):
        agent.q_values([(0, 0)], 3)
    with pytest.raises(ValueError, match=r"outside what the features"):
        agent.learn([(0, 0)], [0], [0.0], [(5, 5)], [False])


def test_vote_shares_go_through_the_store_report_and_plot(tmp_path):
    import pandas as pd

    from experiments.report import plot_results, report_results
    from experiments.store import ResultStore
    from experiments.studies.figure_1a import GridFigureConfig

    advisors = [Advisor("dynamic-pb-vf", signal="grid/right-down-v0", name="good"),
                Advisor("dynamic-pb-vf", signal="grid/left-up-v0", name="bad")]
    store = ResultStore(tmp_path, GridFigureConfig(runs=3, episodes=4), experiment="figure-1a")
    for rule in ("majority", "rank"):
        agent = EnsembleAgent(4, one_hot((5, 5)), advisors, unshaped=True, rule=rule, runs=3,
                              seed=0, threads=1)
        store.save(rule, agent.run(GridWorldEnv(size=5), 4).to_frame(variant=rule))
    report_results(tmp_path, reps=100)
    table = pd.read_csv(tmp_path / "report-advisors.csv")
    votes = table[table["measure"] == "votes"]
    assert set(votes["advisor"]) == {"good", "bad", "unshaped"}
    assert set(votes["variant"]) == {"majority", "rank"}
    assert plot_results(tmp_path, reps=100)
    assert (tmp_path / "advisors.png").exists()
