"""The command line: advice run, sweep, report, plot, and the where-to-run options."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_sweep import FakeConfig, fake_runner

from experiments.cli import main
from experiments.results import RESULTS, ResultSpec
from experiments.statistics import paired_tests
from experiments.store import ResultStore, load_results
from experiments.studies.figure_1a import GridFigureConfig

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def fake(monkeypatch):
    """A cheap result, ``fake``, registered for this test."""
    monkeypatch.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              fake_runner))


def _frame(variants, runs=4, episodes=5, seed=0, **columns):
    rng = np.random.default_rng(seed)
    parts = []
    for v in variants:
        part = pd.DataFrame({
            "variant": v, "run": np.repeat(np.arange(runs), episodes),
            "episode": np.tile(np.arange(episodes), runs),
            "steps": rng.integers(5, 60, runs * episodes), "return": 1.0, "shaping": 0.0,
        })
        for i, (k, val) in enumerate(columns.items()):
            part.insert(1 + i, k, val)
        parts.append(part)
    return parts


# ----------------------------------------------------------------------------- run


def test_run_a_toml_naming_its_result(tmp_path, capsys):
    toml = tmp_path / "tiny.toml"
    toml.write_text('result = "figure-1a"\nruns = 2\nepisodes = 3\nsize = 4\n'
                    'variants = ["base", "static-pb"]\n')
    out = tmp_path / "out"
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "Steps per episode" in printed
    frame = load_results(out)
    assert frame.attrs["experiment"] == "figure-1a"
    assert frame.attrs["config"]["size"] == 4 and frame.attrs["config"]["runs"] == 2
    assert sorted(frame.variant.unique()) == ["base", "static-pb"]  # records hold ids
    # ... and the tables say static PB's actual scale (1/38 by default)
    assert "| Static PB (Φ = (x + y)/38) |" in printed
    assert (out / "summary.md").exists()


def test_run_a_toml_with_a_grid_is_a_sweep(tmp_path, fake):
    toml = tmp_path / "sweep.toml"
    toml.write_text('result = "fake"\nruns = 3\n[grid]\ngamma = [0.1, 0.9]\n'
                    'variants = [["a", "b"], ["a"]]\n')
    out = tmp_path / "out"
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    frame = load_results(out)
    assert frame.attrs["experiment"] == "sweep"
    assert frame.groupby(["gamma", "variants"], sort=False).size().to_dict() == {
        (0.1, "a+b"): 18, (0.1, "a"): 9, (0.9, "a+b"): 18, (0.9, "a"): 9}
    for name in ("report.md", "report.csv", "report-tests.csv"):
        assert (out / name).exists()
    for name in ("curves.png", "points.png"):
        assert (out / name).read_bytes()[:8] == PNG


@pytest.mark.parametrize("text, args, words", [
    ("runs = 2\n", [], ["names no result", "result = ", "figure-1a"]),
    ('result = "figure-1a"\n', ["--result", "table-1"], ["'figure-1a'", "--result", "'table-1'"]),
    ('result = "figure-1"\n', [], ["unknown result 'figure-1'", "'figure-1a'"]),
    ('result = "figure-1a"\ngama = 0.5\n', [], ["unknown field 'gama'", "'gamma'"]),
    ('result = "figure-1a"\n[grid]\ngamma = [0.5, 2.0]\n', [], ["grid point gamma=2", "[0, 1]"]),
])
def test_run_errors_say_what_to_do(tmp_path, capsys, text, args, words):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    assert main(["run", str(toml), "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err


# ----------------------------------------------------------------------------- sweep


def test_sweep_command_with_base_options(tmp_path, fake, capsys):
    config = tmp_path / "fake.toml"
    config.write_text("episodes = 2\n")
    out = tmp_path / "sweep"
    code = main(["sweep", "fake", "--grid", "gamma=0.2,0.4", "--runs", "2", "--config",
                 str(config), "--out", str(out), "--quiet"])
    assert code == 0
    assert "# Sweep of fake over gamma" in capsys.readouterr().out
    manifest = load_results(out).attrs["config"]
    assert manifest["base"]["runs"] == 2 and manifest["base"]["episodes"] == 2
    assert manifest["grid"] == [["gamma", [0.2, 0.4]]]


@pytest.mark.parametrize("args, words", [
    (["--grid", "gama=0.4"], ["'gama'", "did you mean", "'gamma'"]),
    (["--grid", "runs=two"], ["runs", "'two'", "an integer"]),
    ([], ["--grid FIELD=V1,V2"]),
])
def test_sweep_command_errors(tmp_path, capsys, args, words):
    assert main(["sweep", "figure-1a", "--out", str(tmp_path / "s"), *args]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err


def test_backend_for_a_runner_without_one_is_refused(tmp_path, capsys):
    code = main(["reproduce", "figure-1a", "--out", str(tmp_path), "--backend", "dask",
                 "--address", "tcp://127.0.0.1:1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "figure-1a runs its tasks in this process" in err and "table-1" in err


def test_backend_options_reach_run_tasks(tmp_path, capsys, fake):
    toml = tmp_path / "fake.toml"
    toml.write_text("runs = 2\n")
    code = main(["sweep", "fake", "--grid", "gamma=0.2", "--out", str(tmp_path / "s"),
                 "--backend", "dask", "--config", str(toml)])
    assert code == 2
    assert "backend='dask' needs address" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # refused before anything was written


# ----------------------------------------------------------------------------- report, plot


def test_report_of_a_plain_result_directory(tmp_path, capsys):
    store = ResultStore(tmp_path, GridFigureConfig(runs=4, episodes=5), experiment="figure-1a")
    parts = _frame(["Base", "Static PB"])
    for name, part in zip(("base", "static-pb"), parts, strict=True):
        store.save(name, part)
    frame = pd.concat(parts, ignore_index=True)
    assert main(["report", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "report.csv")
    text = (tmp_path / "report.md").read_text()
    assert list(table.variant) == ["Base", "Static PB"]
    for variant, sub in frame.groupby("variant"):
        per_run = sub.groupby("run").steps.mean()
        row = table[table.variant == variant].iloc[0]
        assert row["overall mean"] == pytest.approx(per_run.mean())
        assert row["overall se"] == pytest.approx(per_run.std(ddof=1) / 2)
        assert f"| {variant} | {per_run.mean():.1f} ± {per_run.std(ddof=1) / 2:.1f} |" in text
    tests = pd.read_csv(tmp_path / "report-tests.csv")
    expected = paired_tests(frame)
    assert len(tests) == 1 and tests.comparison.item() == "variants"
    assert tests.p.item() == pytest.approx(expected.p.item())
    assert tests.mean_diff.item() == pytest.approx(expected.mean_diff.item())
    assert tests.p_holm.item() == pytest.approx(expected.p.item())  # one test: unchanged
    assert "# figure-1a: steps per episode" in capsys.readouterr().out
    assert main(["plot", str(tmp_path)]) == 0
    assert (tmp_path / "curves.png").read_bytes()[:8] == PNG
    assert not (tmp_path / "points.png").exists()  # one condition: nothing to compare


def test_report_labels_the_ids_of_the_records_as_their_result_does(tmp_path):
    """Records name variants by id; ``advice report`` labels them from the method plugins and
    the manifest's config: static PB says its actual scale."""
    store = ResultStore(tmp_path, GridFigureConfig(runs=4, episodes=5, static_scale=0.5),
                        experiment="figure-1a")
    for part in _frame(["base", "static-pb"]):
        store.save(part.variant[0], part)
    assert main(["report", str(tmp_path)]) == 0
    assert list(pd.read_csv(tmp_path / "report.csv").variant) == [
        "Base", "Static PB (Φ = (x + y)/2)"]


def test_a_sweep_of_the_scale_labels_static_pb_by_its_method_alone(tmp_path, capsys):
    """A label that differs between a sweep's points (static PB at two scales) is the method's
    own; the point columns say the scale."""
    base = GridFigureConfig(runs=2, episodes=2, size=3, max_steps=30, variants=("static-pb",))
    assert main(["sweep", "figure-1a", "--grid", "static_scale=0.5,1", "--runs", "2",
                 "--episodes", "2", "--size", "3", "--max-steps", "30", "--variants",
                 "static-pb", "--out", str(tmp_path), "--quiet"]) == 0
    assert load_results(tmp_path).attrs["config"]["base"]["size"] == base.size
    table = pd.read_csv(tmp_path / "report.csv")
    assert set(table.variant) == {"Static PB"} and list(table.static_scale) == [0.5, 1.0]


def test_plot_takes_the_smoothing_window_the_confidence_and_the_format(tmp_path, monkeypatch):
    from experiments import figures

    store = ResultStore(tmp_path, GridFigureConfig(runs=4, episodes=5), experiment="figure-1a")
    for part in _frame(["base", "static-pb"]):
        store.save(part.variant[0], part)
    seen = {}
    real = figures.plot_learning_curves

    def spy(frame, **kwargs):
        seen.update(smooth=kwargs["smooth"], confidence=kwargs["confidence"])
        return real(frame, **kwargs)

    monkeypatch.setattr(figures, "plot_learning_curves", spy)
    assert main(["plot", str(tmp_path), "--smooth", "3", "--confidence", "0.9", "--format",
                 "pdf", "--reps", "200"]) == 0
    assert seen == {"smooth": 3, "confidence": 0.9}
    for name in ("curves", "profiles", "distribution", "improvement"):
        assert (tmp_path / f"{name}.pdf").read_bytes()[:4] == b"%PDF", name
    assert not (tmp_path / "curves.png").exists()
    assert main(["plot", str(tmp_path)]) == 0  # the defaults: the paper's 10 episodes, 95 %
    assert seen == {"smooth": 10, "confidence": 0.95}
    assert (tmp_path / "curves.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize("args, words", [
    (["--smooth", "0"], ["smooth must be an integer >= 1"]),
    (["--confidence", "1.5"], ["confidence must be strictly between 0 and 1"]),
    (["--confidence", "high"], ["confidence: bad value 'high'"]),
    (["--format", "jpg"], ["invalid choice: 'jpg'"]),
])
def test_plot_options_are_checked(tmp_path, capsys, args, words):
    with pytest.raises(SystemExit):
        main(["plot", str(tmp_path), *args])
    err = capsys.readouterr().err
    for w in words:
        assert w in err


def test_report_groups_by_the_other_conditions(tmp_path):
    """Records with a γ column (Table 1's layout): variants compared at each γ, γs per variant."""
    store = ResultStore(tmp_path, GridFigureConfig(), experiment="table-1")
    for i, (v, g) in enumerate([("Base", 0.8), ("Dyn", 0.8), ("Dyn", 0.4)]):
        store.save(f"{v}@{g}", _frame([v], seed=i, gamma=g)[0])
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "rep")]) == 0
    table = pd.read_csv(tmp_path / "rep" / "report.csv")
    assert list(zip(table.gamma, table.variant, strict=True)) == [  # records' order
        (0.8, "Base"), (0.8, "Dyn"), (0.4, "Dyn")]
    tests = pd.read_csv(tmp_path / "rep" / "report-tests.csv")
    assert list(zip(tests.comparison, tests["at"], tests.a, tests.b, strict=True)) == [
        ("variants", "gamma=0.8", "Base", "Dyn"), ("points", "Dyn", "gamma=0.4", "gamma=0.8")]
    assert main(["plot", str(tmp_path), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "points.png").read_bytes()[:8] == PNG


def test_report_of_multi_agent_records_uses_team_steps(tmp_path):
    store = ResultStore(tmp_path, GridFigureConfig(), experiment="multi-grid")
    rows = []
    for v, offset in (("Base", 0), ("Dyn", 7)):
        for run in range(3):
            for episode in range(2):
                team = 10 + offset * (run + 1) + 3 * run + episode
                for agent, steps in (("a", team), ("b", team - 4)):
                    rows.append({"variant": v, "run": run, "episode": episode, "agent": agent,
                                 "steps": steps, "return": 1.0, "shaping": 0.0,
                                 "truncated": False, "team_steps": team})
    store.save("all", pd.DataFrame(rows))
    assert main(["report", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "report.csv").set_index("variant")
    assert table.loc["Base", "overall mean"] == pytest.approx(13.5)  # team steps, not agents'
    assert table.loc["Dyn", "overall mean"] == pytest.approx(27.5)


def test_report_of_a_directory_that_is_not_a_result(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "is not a result directory" in capsys.readouterr().err
    store = ResultStore(tmp_path, GridFigureConfig(), experiment="figure-1a")
    store.save("base", _frame(["Base"])[0])
    assert main(["report", str(tmp_path), "--value", "speed"]) == 2
    assert "'speed'" in capsys.readouterr().err


def test_report_leaves_out_records_without_runs_and_episodes(tmp_path):
    """A study may store other records beside its episodes (a learned Φ, a shaping check)."""
    store = ResultStore(tmp_path, GridFigureConfig(), experiment="nu-sweep")
    store.save("base", _frame(["Base"])[0])
    store.save("base/phi", pd.DataFrame({"state": [0, 1], "phi": [0.5, -0.5]}))
    assert main(["report", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "report.csv")
    assert list(table.variant) == ["Base"] and table.runs.item() == 4
    assert "2 rows of records without run and episode left out" in (
        tmp_path / "report.md").read_text()


def test_points_figure_plots_each_variants_mean_against_the_swept_number():
    from experiments.plots import plot_points

    frame = pd.concat([p for g in (0.4, 0.8) for p in _frame(["A", "B"], seed=int(10 * g),
                                                             gamma=g)], ignore_index=True)
    fig = plot_points(frame, ["gamma"])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "gamma" and len(ax.containers) == 2
    for container, variant in zip(ax.containers, ["A", "B"], strict=True):
        x, y = container.lines[0].get_data()
        expected = frame[frame.variant == variant].groupby(["gamma", "run"]).steps.mean()
        np.testing.assert_allclose(y, expected.groupby("gamma").mean().to_numpy())
        np.testing.assert_allclose(x, [0.4, 0.8], atol=0.01 * 0.4)  # dodged by 1% of range
    with pytest.raises(ValueError, match="missing.*'beta'"):
        plot_points(frame, ["beta"])


def test_report_writes_the_aggregates_and_latex_and_plot_their_figures(tmp_path, capsys):
    from experiments.aggregates import iqm

    store = ResultStore(tmp_path, GridFigureConfig(runs=8, episodes=5), experiment="figure-1a")
    parts = _frame(["Base", "Static PB (Φ = x + y)"], runs=8)
    for name, part in zip(("base", "static-pb"), parts, strict=True):
        store.save(name, part)
    frame = pd.concat(parts, ignore_index=True)
    assert main(["report", str(tmp_path), "--reps", "300", "--score", "last-2"]) == 0
    text = capsys.readouterr().out
    assert "(lower is better)" in text  # the grid world's steps: fewer is better
    per_run = {v: sub[sub.episode >= 3].groupby("run").steps.mean()
               for v, sub in frame.groupby("variant")}
    agg = pd.read_csv(tmp_path / "report-aggregates.csv").set_index("variant")
    assert agg.loc["Base", "IQM"] == pytest.approx(iqm(per_run["Base"]))
    assert agg.loc["Base", "mean"] == pytest.approx(per_run["Base"].mean())
    assert (agg["IQM low"] <= agg["IQM"]).all() and (agg["IQM"] <= agg["IQM high"]).all()
    poi = pd.read_csv(tmp_path / "report-improvement.csv")
    a, b = per_run["Base"].to_numpy(), per_run["Static PB (Φ = x + y)"].to_numpy()
    fewer = ((a[:, None] < b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean())
    assert poi.probability.iloc[0] == pytest.approx(fewer)
    effects = pd.read_csv(tmp_path / "report-effects.csv")
    assert effects.d_z.item() == pytest.approx((a - b).mean() / (a - b).std(ddof=1))
    tex = (tmp_path / "report.tex").read_text()
    assert tex.isascii() and r"\ensuremath{\pm}" in tex and r"(\ensuremath{\Phi} = x + y)" in tex
    assert main(["plot", str(tmp_path), "--reps", "300", "--better", "higher"]) == 0
    for name in ("profiles.png", "improvement.png", "distribution.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG
    assert main(["report", str(tmp_path), "--score", "middle"]) == 2
    assert "unknown window 'middle'" in capsys.readouterr().err


# ----------------------------------------------------------------------------- nothing silent


def _one_line_error(capsys, code, want=2):
    err = capsys.readouterr().err
    assert code == want, err
    assert err.count("\n") == 1 and err.startswith("advice: "), err
    return err


@pytest.mark.parametrize("runs", ["99999999999999999999", "100001"])
def test_huge_runs_are_one_line_naming_the_field_and_bound(tmp_path, capsys, runs):
    code = main(["reproduce", "figure-1a", "--runs", runs, "--out", str(tmp_path / "o")])
    err = _one_line_error(capsys, code)
    assert f"runs must be at most 100000; got {runs}" in err
    toml = tmp_path / "big.toml"
    toml.write_text(f'result = "table-1"\nruns = {runs}\n')
    err = _one_line_error(capsys, main(["run", str(toml), "--out", str(tmp_path / "o")]))
    assert "CartPoleConfig: runs must be at most 100000" in err
    assert not (tmp_path / "o").exists()


def test_a_run_that_cannot_fit_in_memory_is_refused_before_any_work(tmp_path, capsys):
    code = main(["reproduce", "figure-1a", "--runs", "100000", "--size", "1000",
                 "--out", str(tmp_path / "o")])
    err = _one_line_error(capsys, code)
    assert "this run needs about" in err and "100000 runs x 1000000 features" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name, value", [("ADVICE_THREADS", "abc"), ("ADVICE_THREADS", "0"),
                                         ("ADVICE_MEMORY_LIMIT", "lots"),
                                         ("ADVICE_LOCK_WAIT", "soon")])
def test_a_bad_environment_variable_is_one_line_naming_it(tmp_path, capsys, monkeypatch, name,
                                                          value):
    monkeypatch.setenv(name, value)
    code = main(["reproduce", "figure-1a", "--runs", "2", "--out", str(tmp_path / "o")])
    err = _one_line_error(capsys, code)
    assert f"the environment variable {name}" in err and repr(value) in err


def test_advice_threads_abc_in_a_real_process(tmp_path):
    import os
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "experiments.cli", "reproduce", "figure-1a",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True,
                         env={**os.environ, "ADVICE_THREADS": "abc"}, timeout=120)
    assert run.returncode == 2
    assert run.stderr == ("advice: error: the environment variable ADVICE_THREADS (threads per "
                          "agent) must be a positive integer; got 'abc'\n")


def test_a_toml_error_names_the_file(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text('result = "figure-1a"\nruns = = 2\n')
    err = _one_line_error(capsys, main(["run", str(bad)]))
    assert "broken.toml is not valid TOML" in err
    bad.write_bytes(b'result = "figure-1a"\n# \xff\n')
    err = _one_line_error(capsys, main(["reproduce", "figure-1a", "--config", str(bad)]))
    assert "broken.toml is not valid TOML" in err


def test_gamma_sweep_into_a_table_1_directory_is_refused(tmp_path, capsys):
    from experiments.studies.table_1 import CartPoleConfig

    out = tmp_path / "t1"
    options = ["--runs", "2", "--episodes", "2", "--variants", "base", "--best-gammas", "0.8"]
    config = CartPoleConfig(runs=2, episodes=2, variants=("base",), best_gammas=(0.8,))
    ResultStore(out, config, experiment="table-1").close()  # a table-1 directory, this config
    before = (out / "manifest.json").read_bytes()
    code = main(["reproduce", "gamma-sweep", "--out", str(out), "--quiet", *options])
    err = _one_line_error(capsys, code)
    assert "holds the results of 'table-1', not of 'gamma-sweep'" in err
    assert (out / "manifest.json").read_bytes() == before and not (out / "records").exists()


def test_report_of_a_sweep_manifest_without_its_grid(tmp_path, capsys):
    import json

    # A manifest saying "sweep" whose config (consistent with its hash) has no grid.
    store = ResultStore(tmp_path / "a", GridFigureConfig(), experiment="sweep")
    store.save("0000_gamma=0.5", _frame(["Base"])[0])
    store.close()
    err = _one_line_error(capsys, main(["report", str(tmp_path / "a")]))
    assert "says experiment 'sweep' but its config has no grid" in err and "KeyError" not in err
    # A real sweep's manifest with its grid taken out (the hash left as it was).
    sweep = tmp_path / "b"
    toml = tmp_path / "fake.toml"
    toml.write_text("runs = 2\n")
    monkey = pytest.MonkeyPatch()
    monkey.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              fake_runner))
    try:
        assert main(["sweep", "fake", "--grid", "gamma=0.2,0.4", "--config", str(toml),
                     "--out", str(sweep), "--quiet"]) == 0
    finally:
        monkey.undo()
    capsys.readouterr()
    path = sweep / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["config"]["grid"]
    path.write_text(json.dumps(manifest))
    for command in ("report", "plot"):
        err = _one_line_error(capsys, main([command, str(sweep)]))
        assert "cannot be trusted" in err and "edited after its run" in err


def test_report_refuses_a_foreign_record_unless_told_to_skip_it(tmp_path, capsys):
    mine = ResultStore(tmp_path / "mine", GridFigureConfig(runs=4, episodes=5),
                       experiment="figure-1a", tasks=["base", "static-pb"])
    theirs = ResultStore(tmp_path / "theirs", GridFigureConfig(runs=4, episodes=5, seed=1),
                         experiment="figure-1a")
    parts = _frame(["Base", "Static PB"])
    mine.save("base", parts[0])
    theirs.save("static-pb", parts[1])
    for suffix in (".csv", ".csv.check"):
        (mine.root / "records" / f"static-pb{suffix}").write_bytes(
            (theirs.root / "records" / f"static-pb{suffix}").read_bytes())
    mine.close()
    err = _one_line_error(capsys, main(["report", str(mine.root)]))
    assert "static-pb.csv" in err and "another configuration or result" in err
    with pytest.warns(UserWarning, match="another configuration or result"):
        assert main(["report", str(mine.root), "--skip-invalid"]) == 0
    assert list(pd.read_csv(mine.root / "report.csv").variant) == ["Base"]


INTERRUPTED = ("advice: interrupted; the records finished so far are kept (re-run the same "
               "command to resume)\n")

#: A child that runs the command with ``SarsaAgent.run`` printing "learning" once it is in the
#: learning loop, then learning for ever: the test signals after reading that line.
_LEARNING_CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as on a terminal, even if inherited
from advice import SarsaAgent
real = SarsaAgent.run
def run(self, env, n_episodes, progress=None):
    print("learning", flush=True)
    while True:
        real(self, env, n_episodes, progress)
SarsaAgent.run = run
from experiments.cli import main
sys.argv[0] = "advice"
sys.exit(main())
"""


def test_ctrl_c_is_one_line_and_exit_130(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-c", _LEARNING_CHILD, "reproduce", "figure-1a", "--out", str(out),
         "--runs", "2", "--episodes", "3", "--max-steps", "200", "--variants", "base",
         "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "ADVICE_THREADS": "1"},
    )
    try:
        line = proc.stdout.readline()  # the child is in the learning loop, and stays there
        assert line == "learning\n", (line, proc.stderr.read() if proc.poll() is not None else "")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err == INTERRUPTED


#: A child that runs the installed ``advice`` script (or its two lines) and sends itself
#: SIGINT the moment module ``{module}`` starts being imported.
_IMPORTING_CHILD = """
import os, runpy, signal, sys
from pathlib import Path
signal.signal(signal.SIGINT, signal.default_int_handler)  # as on a terminal, even if inherited
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == {module!r}:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
sys.argv = ["advice", "list"]
script = Path(sys.executable).with_name("advice")
if script.is_file():
    runpy.run_path(str(script), run_name="__main__")
from experiments.cli import main
sys.exit(main())
"""


@pytest.mark.parametrize("module", ["numba", "pandas", "experiments.results"])
def test_ctrl_c_while_importing_is_one_line_and_exit_130(module):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", _IMPORTING_CHILD.format(module=module)],
                         capture_output=True, text=True, timeout=600)
    assert (run.returncode, run.stderr) == (130, INTERRUPTED), run.stderr[-2000:]
    assert run.stdout == ""


def test_a_reproduction_of_one_run_writes_its_tables_without_tests(tmp_path, capsys):
    """One run has no paired test: the summary says so instead of failing."""
    out = tmp_path / "one"
    assert main(["reproduce", "figure-1a", "--runs", "1", "--episodes", "2", "--size", "4",
                 "--variants", "base,static-pb", "--out", str(out), "--quiet"]) == 0
    text = (out / "summary.md").read_text()
    assert "a paired test needs at least 2 runs; this result has 1" in text
    assert pd.read_csv(out / "tests.csv").empty


def _small_result(tmp_path):
    store = ResultStore(tmp_path / "r", GridFigureConfig(runs=4, episodes=5),
                        experiment="figure-1a", tasks=["base", "static-pb"])
    for task, part in zip(["base", "static-pb"], _frame(["base", "static-pb"]), strict=True):
        store.save(task, part)
    store.close()
    return tmp_path / "r"


@pytest.mark.parametrize("command", ["report", "plot"])
def test_out_a_file_is_one_line_naming_it(tmp_path, capsys, command):
    result = _small_result(tmp_path)
    file = tmp_path / "a-file"
    file.write_text("keep\n")
    for out in (file, file / "sub"):
        err = _one_line_error(capsys, main([command, str(result), "--out", str(out)]))
        assert f"out: {out} cannot be a directory: {file} is a file" in err
    assert file.read_text() == "keep\n"


@pytest.mark.parametrize("command", ["report", "plot"])
def test_a_score_window_longer_than_the_runs_is_refused(tmp_path, capsys, command):
    result = _small_result(tmp_path)
    err = _one_line_error(capsys, main([command, str(result), "--score", "last-999"]))
    assert "score: last-999 takes 999 episodes of each run, but the shortest run here has 5" in err
    assert not (result / "report.md").exists() and not (result / "curves.png").exists()
    assert main([command, str(result), "--score", "last-5"]) == 0
