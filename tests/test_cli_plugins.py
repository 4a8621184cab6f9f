"""Any registered signal, potential and method from the command line (figure-1a, table-1)."""

import pandas as pd
import pytest

from experiments.cli import main
from experiments.config import ConfigError, from_dict
from experiments.studies.figure_1a import GridFigureConfig
from experiments.studies.table_1 import CartPoleConfig


def test_figure_1a_takes_any_registered_method_and_signal(tmp_path):
    out = tmp_path / "out"
    code = main(["reproduce", "figure-1a", "--variants", "look-back", "--signal",
                 "grid/down-v0", "--runs", "2", "--episodes", "2", "--size", "4", "--quiet",
                 "--out", str(out)])
    assert code == 0
    episodes = pd.read_csv(out / "episodes.csv")
    assert set(episodes["variant"]) == {"look-back"}  # the records' id
    assert len(episodes) == 2 * 2
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["variant"]) == {"Look-back advice"}  # the method's own label


@pytest.mark.parametrize("cls", [GridFigureConfig, CartPoleConfig])
@pytest.mark.parametrize("field, value, match", [
    ("signal", "grid/nope-v0", "signal: unknown signal 'grid/nope-v0'"),
    ("potential", "x", "potential: unknown potential 'x'"),
    ("variants", ["base", "look-bak"], "variants: unknown variant 'look-bak' "
     r"\(did you mean 'look-back'\?\)"),
])
def test_unknown_plugins_are_named(cls, field, value, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(cls, {field: value})


def test_defaults_are_the_papers():
    grid = GridFigureConfig()
    assert (grid.signal, grid.potential) == ("grid/right-down-v0", "grid/x-plus-y-v0")
    cart = CartPoleConfig()
    assert (cart.signal, cart.potential) == ("cart-pole/lean-v0", "cart-pole/angle-squared-v0")
    assert CartPoleConfig(variants=("look-back",), best_gammas=(0.9,)).variants == ("look-back",)


# -- issue 25, item 4: every registry's ids on the command line -------------------------------
from numba import njit  # noqa: E402

from advice import CombinationRule, EnsembleAgent, FeatureKernel, SarsaAgent, combinations  # noqa: E402,E501
from experiments.studies.combining import CombiningConfig, make_condition  # noqa: E402
from experiments.studies.figure_1a import grid_advisors  # noqa: E402


@njit(cache=True, inline="always")
def _strongest(f, params, state):
    """The shaping of largest magnitude alone."""
    best = 0.0
    for f_i in f:
        if abs(f_i) > abs(best):
            best = f_i
    return best


@njit(cache=True, inline="always")
def _unit(w, params, state, k):
    for i in range(w.shape[0]):
        k[i] = w[i]


combinations.register("test-cli/strongest-v0", lambda: CombinationRule(
    "test-cli/strongest-v0", shaping=_strongest, bias=_unit, label="Strongest"))


def test_combining_takes_registered_combination_and_ensemble_rules():
    config = from_dict(CombiningConfig, {
        "rules": ["sum", "test-cli/strongest-v0", "linear"], "tasks": ["grid"],
        "grid_advisors": ["good", "bad"], "rule_params": ["linear:weights=0.25;0.75"]})
    agent, _ = make_condition(config, "grid", "good+bad / test-cli/strongest-v0")
    assert type(agent) is SarsaAgent and agent.combination.id == "test-cli/strongest-v0"
    agent, _ = make_condition(config, "grid", "good+bad / linear")
    assert type(agent) is EnsembleAgent and agent.rule.id == "linear"
    assert agent._members.select_params.tolist() == [0.25, 0.75]


def test_unknown_rules_list_every_registry(capsys):
    assert main(["reproduce", "combining", "--rules", "nu/max-abs-v0", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "rules: unknown 'nu/max-abs-v0'" in err
    assert "test-cli/strongest-v0" in err and "linear" in err and "follow" in err


@pytest.mark.parametrize("cls", [GridFigureConfig, CartPoleConfig])
def test_method_params_and_combination_reach_the_agent(cls):
    extra = {"best_gammas": [0.9]} if cls is CartPoleConfig else {}
    config = from_dict(cls, {"variants": ["pies"], "method_params": ["pies:phi_epsilon=0.05"],
                             "combination": "test-cli/strongest-v0", **extra})
    assert config.method_params == ("pies:phi_epsilon=0.05",)
    if cls is GridFigureConfig:
        (advisor,) = grid_advisors("pies", config)
        assert advisor.method_params == {"phi_epsilon": 0.05}
        assert advisor.method.parameters(advisor)[2] == 0.05  # (E, bootstrap, phi_epsilon, ...)
    with pytest.raises(ConfigError, match="method_params: method 'pies' refuses"):
        from_dict(cls, {"method_params": ["pies:nope=1"]})
    with pytest.raises(ConfigError, match=r"method_params: bad item 'pies'"):
        from_dict(cls, {"method_params": ["pies"]})
    with pytest.raises(ConfigError, match="method_params: unknown method 'piez'"):
        from_dict(cls, {"method_params": ["piez:phi_epsilon=0.1"]})
    with pytest.raises(ConfigError, match="combination: unknown combination rule 'summ'"):
        from_dict(cls, {"combination": "summ"})


def test_method_params_and_combination_on_the_command_line(tmp_path, capsys):
    out = str(tmp_path / "out")
    assert main(["reproduce", "figure-1a", "--variants", "look-back", "--method-params",
                 "look-back:nothing=1", "--quiet", "--out", out]) == 2
    assert "method_params: method 'look-back' refuses {'nothing': 1}" in capsys.readouterr().err
    assert main(["reproduce", "table-1", "--combination", "strongest", "--quiet",
                 "--out", out]) == 2
    assert "(did you mean 'test-cli/strongest-v0'?)" in capsys.readouterr().err


def test_advice_list_shows_every_registry_and_a_line_for_each(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "ensemble rules:" in out and "combination rules:" in out
    for line in out.splitlines():
        if line.startswith("  test-cli/strongest-v0"):
            assert line.split(None, 1)[1] == "The shaping of largest magnitude alone."
            break
    else:
        raise AssertionError("the plugin rule is not listed")
    plugins = out.split("results:")[0]
    listed = [line.split(None, 1) for line in plugins.splitlines() if line.startswith("  ")]
    assert listed and all(len(parts) == 2 for parts in listed)  # no blank description


def test_tile_coding_is_callable_as_the_docs_write_it():
    from advice import tile_coding

    features = tile_coding([0.0, 0.0], [1.0, 1.0], n_tilings=2, tiles_per_dim=3)
    assert isinstance(features, FeatureKernel) and features.n_active == 2


def test_the_multi_agent_studies_take_any_registered_method():
    from experiments.studies.multi_cart_pole import MultiCartPoleConfig
    from experiments.studies.multi_grid import MultiGridConfig

    assert MultiGridConfig(variants=("look-back",)).variants == ("look-back",)
    config = MultiCartPoleConfig(variants=("look-back",), gammas=(0.9,))
    assert config.variants == ("look-back",)
    with pytest.raises(ConfigError, match=r"variants: unknown variant 'look-bak' \(did you"):
        from_dict(MultiGridConfig, {"variants": ["look-bak"]})
