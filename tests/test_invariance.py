"""Behboudian et al.'s invariance study: DPBA as published chases bad advice; the fixes do not."""

from importlib import resources

import pytest

from experiments.cli import main
from experiments.config import ConfigError, load_toml
from experiments.studies.counterexample import (
    CounterexampleConfig,
    parse_overrides,
    reproduce_counterexample,
)
from experiments.studies.invariance_grid import GridInvarianceConfig, reproduce_invariance_grid

CONFIGS = resources.files("experiments") / "configs"


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("counterexample")
    frame = reproduce_counterexample(CounterexampleConfig(), out=out, progress=False)
    return frame.set_index(["advice", "variant"])


@pytest.fixture(scope="module")
def authors(tmp_path_factory):
    out = tmp_path_factory.mktemp("counterexample-authors")
    config = load_toml(CounterexampleConfig, CONFIGS / "counterexample-authors.toml")
    return reproduce_counterexample(config, out=out, progress=False).set_index(
        ["advice", "variant"])


def test_published_dpba_stays_in_the_bad_loop(summary):
    row = summary.loc[("bad", "DPBA as published")]
    assert row["last 10 mean"] > 20  # the optimum takes 2 steps
    assert row["optimal share"] <= 0.5
    assert row["fisher p vs base"] < 0.01


@pytest.mark.parametrize("variant", ["PIES", "PIES on-policy"])
@pytest.mark.parametrize("advice", ["bad", "good"])
def test_pies_finds_the_two_step_optimum(summary, authors, advice, variant):
    for table in (summary, authors):
        row = table.loc[(advice, variant)]
        assert row["optimal share"] >= 0.9
        assert row["last 10 mean"] < 2.5


def test_corrected_dpba_finds_the_optimum(summary, authors):
    assert summary.loc[("bad", "Corrected DPBA"), "optimal share"] >= 0.9
    for advice in ("bad", "good"):  # with the authors' per-advice α and β
        assert authors.loc[(advice, "Corrected DPBA"), "optimal share"] >= 0.9


def test_the_base_learner_finds_it_too(summary):
    assert summary.loc[("bad", "Base"), "optimal share"] == 1.0


def test_the_authors_preset_holds_their_values():
    config = load_toml(CounterexampleConfig, CONFIGS / "counterexample-authors.toml")
    table = parse_overrides(config.overrides, config.variants)
    assert table[("bad", "pies")] == {"alpha": 0.1, "beta": 0.2, "xi_episodes": 5}
    assert table[("good", "corrected-dpba")] == {"alpha": 0.2, "beta": 0.1}
    grid = load_toml(GridInvarianceConfig, CONFIGS / "invariance-grid-authors.toml")
    assert (grid.episodes, grid.goal_reward, grid.tau, grid.epsilon_final) == (400, 100, 1, 0.1)
    table = parse_overrides(grid.overrides, grid.variants)
    assert table[("good", "pies")] == {"alpha": 0.05, "beta": 0.5, "xi_episodes": 100}
    assert table[("bad", "corrected-dpba")] == {"alpha": 0.1, "beta": 0.01}


def test_default_alpha_and_beta_differ():
    for cls in (CounterexampleConfig, GridInvarianceConfig):
        assert cls().alpha != cls().beta


@pytest.mark.parametrize(("entry", "message"), [
    ("pies alpha=0.1", "write it as 'VARIANT: field=value"),
    ("pis: alpha=0.1", "variant 'pis' is not among the config's variants"),
    ("worse/pies: alpha=0.1", "advice 'worse' must be one of bad, good"),
    ("pies: gamma=0.1", "'gamma=0.1' must be field=value with field one of alpha, beta"),
    ("pies: alpha=fast", "alpha must be a number; got 'fast'"),
    ("pies: alpha=1.5", "alpha must be in"),
    ("pies: xi_episodes=2.5", "xi_episodes must be an integer >= 1; got 2.5"),
])
def test_bad_overrides_are_named(entry, message):
    with pytest.raises(ConfigError, match=message):
        from experiments.config import from_dict

        from_dict(CounterexampleConfig, {"overrides": [entry]})


def test_preset_errors(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "counterexample", "--preset", "theirs"])
    assert "invalid choice: 'theirs'" in capsys.readouterr().err
    code = main(["reproduce", "counterexample", "--preset", "authors", "--config", "x.toml"])
    assert code == 2
    assert "give --preset or --config, not both" in capsys.readouterr().err


def test_invariance_grid_runs_both_advices(tmp_path):
    config = GridInvarianceConfig(runs=2, episodes=12, size=4, max_steps=60,
                                  variants=("base", "corrected-dpba", "pies", "pies-on-policy"),
                                  overrides=("good/pies: beta=0.5 xi_episodes=3",))
    frame = reproduce_invariance_grid(config, out=tmp_path, progress=False)
    assert set(frame.advice) == {"bad", "good"}
    assert len(frame) == 8
    text = (tmp_path / "summary.md").read_text()
    assert "the two forms of PIES" in text and "Fisher p vs Base" in text


def test_the_authors_subtracted_xi_is_5_6e_17_after_five_subtractions():
    from advice.shaping.dynamic import pies_xi, subtracted_xi

    xs = [subtracted_xi(float(e), 5.0) for e in range(8)]
    assert xs[5] == pytest.approx(5.55e-17, rel=0.01) and xs[5] > 0.0  # not 0, as theirs
    assert xs[6:] == [0.0, 0.0] and pies_xi(5.0, 5.0) == 0.0
    assert [subtracted_xi(float(e), 50.0) for e in (50, 51)] == [0.0, 0.0]  # E = 50: 0 there


@pytest.mark.parametrize("xi, learns", [("exact", False), ("subtracted", True)])
def test_with_the_authors_xi_phi_learns_one_more_episode(xi, learns):
    """E = 5: the library's ξ is 0 in episode 5 and Φ is frozen; the authors' is 5.6e-17, and
    Φ learns in that episode too."""
    import numpy as np

    from advice import Advisor, SarsaAgent, one_hot
    from envs.counterexample import CounterexampleEnv

    advisor = Advisor("pies", signal="counterexample/bad-v0", beta=0.2, xi_episodes=5,
                      method_params={"xi": xi})
    agent = SarsaAgent(4, one_hot((2, 2)), [advisor], runs=3, gamma=0.3, epsilon=0.1,
                       alpha=0.1, seed=0, threads=1)
    env = CounterexampleEnv(max_steps=100)
    agent.run(env, 5, progress=False)
    before = agent.phi.copy()
    agent.run(env, 1, progress=False)  # episode 5
    assert (not np.array_equal(agent.phi, before)) == learns


def test_the_counterexample_takes_the_authors_xi(capsys):
    from experiments.studies.counterexample import CounterexampleConfig, run_invariance_task

    config = CounterexampleConfig(runs=2, episodes=6, variants=("pies",), xi_episodes=5,
                                  pies_xi="subtracted")
    frame = run_invariance_task(config, "bad", "pies")
    assert len(frame) == 2 * 6
    with pytest.raises(ValueError, match="pies_xi must be one of 'exact', 'subtracted'"):
        CounterexampleConfig(pies_xi="authors")
