"""advice tune: the space and objective, one record per trial, resume after SIGKILL, workers
and Dask, the confirmation on fresh seeds."""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_sweep import FakeConfig, as_written_by_an_older_version, fake_runner

from experiments import cli
from experiments.results import RESULTS, ResultSpec
from experiments.store import ResultStore, load_results, verify_record
from experiments.studies.figure_1a import GridFigureConfig
from experiments.studies.table_1 import CartPoleConfig
from experiments.sweep import SweepConfig, run_point
from experiments.tune import (
    Objective,
    TuneConfig,
    objective_value,
    open_study,
    parse_space,
    run_trial,
    trial_name,
    tune,
)

PNG = b"\x89PNG\r\n\x1a\n"
WORKTREE = Path(__file__).resolve().parent.parent


def slow_runner(config: FakeConfig, out, progress=None):
    """The fake result, a little slow, so that a kill lands while a trial runs."""
    time.sleep(0.3)
    fake_runner(config, out, progress)


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              fake_runner))


ARGS = dict(space=["gamma=0.1:0.9"], objective="overall:a", direction="minimize",
            base=FakeConfig(), confirm_runs=0, progress=False)


def _study(out):
    """The Optuna study of a tuning directory, read from its journal."""
    import optuna

    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(Path(out) / "study.journal")))
    return optuna.load_study(study_name="advice-tune", storage=storage)


def _finished(out) -> dict[int, tuple]:
    """Trial number -> (params, value, record bytes) of every COMPLETE trial."""
    from optuna.trial import TrialState

    study = _study(out)
    return {t.number: (t.params, t.value,
                       (Path(out) / "records" / f"{trial_name(t.number)}.csv").read_bytes())
            for t in study.get_trials(states=(TrialState.COMPLETE,))}


# ----------------------------------------------------------------------------- space


def test_space_parses_ranges_logs_choices_ties_and_tuple_items():
    base = CartPoleConfig(variants=("base", "static-pb"), best_gammas=(0.8, 0.9))
    space = parse_space(CartPoleConfig, [
        "alpha=0.01:0.5:log", "n-tilings=4:16", "integrator=euler,semi-implicit",
        "divide_by_tilings=true,false", "best_gammas=0.3:0.999", "beta,c=0.05:0.5",
        "tiling=xi+xi_dot,x+xi"], base)
    by = {p.name: p for p in space}
    assert (by["alpha"].kind, by["alpha"].low, by["alpha"].high, by["alpha"].log) == (
        "float", 0.01, 0.5, True)
    assert by["n_tilings"].kind == "int" and not by["n_tilings"].log
    assert by["integrator"].choices == ("euler", "semi-implicit")
    assert [by[f"best_gammas[{i}]"].item for i in (0, 1)] == [0, 1]
    assert by["beta,c"].fields == ("beta", "c")
    from experiments.tune import trial_point

    point = dict(trial_point(CartPoleConfig, base, space, {
        "alpha": 0.1, "n_tilings": 8, "integrator": "euler", "divide_by_tilings": "false",
        "best_gammas[0]": 0.5, "best_gammas[1]": 0.95, "beta,c": 0.2, "tiling": "x+xi"}))
    assert point == {"alpha": 0.1, "n_tilings": 8, "integrator": "euler",
                     "divide_by_tilings": False, "best_gammas": (0.5, 0.95), "beta": 0.2,
                     "c": 0.2, "tiling": ("x", "xi")}


def test_the_tiled_ranges_are_searched_through_their_scale():
    from experiments.tune import trial_point

    base = CartPoleConfig()
    (param,) = parse_space(CartPoleConfig, ["tile_range_scale=0.5:2:log"], base)
    assert (param.kind, param.fields, param.log) == ("float", ("tile_range_scale",), True)
    point = trial_point(CartPoleConfig, base, (param,), {"tile_range_scale": 0.5})
    config = dataclasses.replace(base, **dict(point))
    assert config.ranges()["xi_dot"] == (-1.5, 1.5)
    with pytest.raises(ValueError, match="tile_ranges takes no range"):
        parse_space(CartPoleConfig, ["tile_ranges=0:1"], base)


@pytest.mark.parametrize("spec, words", [
    (["gama=0.1:0.9"], ["space:", "'gama'", "did you mean", "'gamma'"]),
    (["gamma=0.9:0.1"], ["gamma", "LOW must be below HIGH", "0.9:0.1"]),
    (["alpha=0:0.5:log"], ["alpha", "log range needs LOW > 0"]),
    (["runs=1.5:4"], ["runs", "bad range", "two integers"]),
    (["alpha_every=a:b"], ["alpha_every takes no range", "choices"]),
    (["alpha_form=exponential,linear"], ["alpha_form", "'linear'"]),
    (["gamma"], ["FIELD=LOW:HIGH[:log]"]),
    (["gamma=0.1:0.5", "gamma=0.2:0.3"], ["'gamma'", "twice"]),
    (["runs,gamma=1:3"], ["integer and float"]),
])
def test_bad_spaces_name_the_field_value_and_what_is_allowed(spec, words):
    with pytest.raises(ValueError) as err:
        tune("figure-1a", spec, "overall:base", 2, base=GridFigureConfig(), out="unused",
             confirm_runs=0)
    for w in words:
        assert w in str(err.value)


def test_a_range_end_the_config_rejects_fails_before_anything_runs(tmp_path):
    with pytest.raises(ValueError, match="gamma must be in"):
        tune("figure-1a", ["gamma=0.5:1.5"], "overall:base", 2, base=GridFigureConfig(),
             out=tmp_path / "t", confirm_runs=0)
    assert not (tmp_path / "t").exists()


# ----------------------------------------------------------------------------- objective


def _records(means: dict[tuple[str, float], list[float]]) -> pd.DataFrame:
    """Records of variants at γs whose runs have the given per-run means (2 episodes each)."""
    rows = []
    for (variant, gamma), per_run in means.items():
        for run, m in enumerate(per_run):
            for episode, steps in enumerate((m - 1, m + 1)):
                rows.append({"variant": variant, "gamma": gamma, "run": run,
                             "episode": episode, "steps": steps, "return": 0.0})
    return pd.DataFrame(rows)


def test_objectives_by_hand():
    frame = _records({("base", 0.8): [10, 20], ("dynamic-pb-vf", 0.8): [30, 50],
                      ("non-pb-advice", 0.8): [40, 40]})
    assert objective_value(frame, "overall:dynamic-pb-vf", "table-1") == 40.0
    assert objective_value(frame, "overall:Dynamic (PB) VF advice", "table-1") == 40.0  # label
    assert objective_value(frame, "overall:Base", "table-1") == 15.0  # label, any case
    assert objective_value(frame, "first-1:base", "table-1") == 14.0  # means - 1
    assert objective_value(frame, "gap:overall:dynamic-pb-vf,base", "table-1") == 25.0
    # Margin without table-1's columns: within the γ group, 40 - max(15, 40) = 0.
    assert objective_value(frame, "margin:overall:dynamic-pb-vf", "figure-1a") == 0.0
    assert objective_value(frame, "margin:overall:base", "figure-1a",
                           direction="minimize") == 15.0 - 40.0


def test_margin_over_table_1s_columns():
    """Column 1: each variant at its best γ; column 2: all at 0.8. Dynamic is 5 ahead in
    column 1 (at 0.4, against non-PB at 0.99) and 1 behind in column 2: the margin is -1."""
    config = CartPoleConfig(variants=("base", "non-pb-advice", "dynamic-pb-vf"),
                            best_gammas=(0.8, 0.99, 0.4), base_gamma=0.8)
    frame = _records({("base", 0.8): [10, 10], ("non-pb-advice", 0.99): [20, 20],
                      ("dynamic-pb-vf", 0.4): [25, 25],
                      ("non-pb-advice", 0.8): [31, 31],
                      ("dynamic-pb-vf", 0.8): [30, 30]})
    assert objective_value(frame, "margin:overall:dynamic-pb-vf", "table-1", config) == -1.0
    assert objective_value(frame, "overall:dynamic-pb-vf@gamma=0.4", "table-1") == 25.0
    with pytest.raises(ValueError, match="several conditions.*dynamic-pb-vf@gamma=VALUE"):
        objective_value(frame, "overall:dynamic-pb-vf", "table-1")
    # The config's labels name the static variant at its scale.
    static = _records({("static-pb", 0.8): [7, 9]})
    assert objective_value(static, "overall:Static PB (Φ = −ξ²/10)", "table-1",
                           CartPoleConfig(static_scale=0.1)) == 8.0


def test_a_margin_compares_within_the_results_own_groups(monkeypatch):
    """A result's ResultSpec.comparison_groups hook, not its name, sets a margin's groups:
    here one group without non-PB advice, so dynamic's margin is over base alone."""
    frame = _records({("base", 0.8): [10, 20], ("dynamic-pb-vf", 0.8): [30, 50],
                      ("non-pb-advice", 0.8): [40, 40]})
    seen = []

    def groups(config, rows):
        seen.append(config)
        return [("no non-PB", rows[rows["variant"] != "non-pb-advice"])]

    monkeypatch.setitem(RESULTS, "grouped", ResultSpec("grouped", FakeConfig, "figure-1a.toml",
                                                     fake_runner, comparison_groups=groups))
    assert objective_value(frame, "margin:overall:dynamic-pb-vf", "grouped", "cfg") == 25.0
    assert seen == ["cfg"]
    assert objective_value(frame, "margin:overall:dynamic-pb-vf", "figure-1a") == 0.0


@pytest.mark.parametrize("spec, words", [
    ("overall", ["WINDOW:VARIANT"]), ("gap:overall:a", ["gap:WINDOW:A,B"]),
    ("middle:a", ["unknown window 'middle'"]),
])
def test_bad_objectives(spec, words):
    with pytest.raises(ValueError) as err:
        Objective.parse(spec)
    for w in words:
        assert w in str(err.value)


def test_unknown_variant_lists_the_known():
    frame = _records({("base", 0.8): [1, 2]})
    with pytest.raises(ValueError, match="no variant 'dyn'.*'base'.*'Base'"):
        objective_value(frame, "overall:dyn", "table-1")


# ----------------------------------------------------------------------------- the study


def test_every_trial_is_the_sweeps_point_as_a_record(tmp_path, fake):
    out = tmp_path / "t"
    table = tune("fake", trials=4, out=out, **ARGS)
    assert list(table.state) == ["COMPLETE"] * 4
    study = TuneConfig(result="fake", base=FakeConfig(), space=parse_space(
        FakeConfig, ["gamma=0.1:0.9"]), objective="overall:a", direction="minimize",
        runner=f"{fake_runner.__module__}:fake_runner")
    store = ResultStore(out, study, experiment="tune")  # the same study: same hash
    for row in table.itertuples():
        record = store.load(trial_name(row.number))
        point = (("gamma", row.gamma),)
        expected = run_point(SweepConfig("fake", FakeConfig(), (), study.runner), *point)
        pd.testing.assert_frame_equal(record.drop(columns="trial"), expected,
                                      check_dtype=False)
        per_run = record[record.variant == "a"].groupby("run").steps.mean()
        assert row.value == pytest.approx(per_run.mean())
    assert table.value.min() == pytest.approx(_study(out).best_value)
    text = (out / "tune.md").read_text()
    assert "Best trial" in text and "Parameter importances" in text
    for name in ("tune-history.png", "tune-importance.png"):
        assert (out / name).read_bytes()[:8] == PNG
    frame = load_results(out)
    assert frame.attrs["experiment"] == "tune" and frame.trial.nunique() == 4


def test_a_study_written_before_its_runner_moved_resumes(tmp_path, fake, monkeypatch):
    import json

    tune_module = sys.modules["experiments.tune.study"]  # the module that opens the store
    out = tmp_path / "t"
    tune("fake", trials=2, out=out, **ARGS)
    before = _finished(out)
    old = "experiments.old_place:fake_runner"
    old_hash = as_written_by_an_older_version(out, old, experiment="tune")
    monkeypatch.setattr(tune_module, "MOVED_RUNNERS",
                        {old: f"{fake_runner.__module__}:fake_runner"})
    table = tune("fake", trials=3, out=out, **ARGS)
    assert list(table.state) == ["COMPLETE"] * 3
    after = _finished(out)
    assert {n: after[n] for n in before} == before  # the two trials kept, one more run
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["migrated_from"] == old_hash
    assert manifest["config"]["runner"] == f"{fake_runner.__module__}:fake_runner"


def test_a_killed_study_resumes_with_its_finished_trials_intact(tmp_path, monkeypatch):
    """SIGKILL a real `advice tune` process mid-study, then resume it."""
    out = tmp_path / "study"
    toml = tmp_path / "fake.toml"
    toml.write_text("runs = 4\n")  # FakeConfig's defaults
    argv = ["tune", "fake", "--space", "gamma=0.1:0.9", "--objective", "overall:a",
            "--direction", "minimize", "--trials", "8", "--confirm-runs", "0", "--quiet",
            "--out", str(out), "--config", str(toml)]
    script = textwrap.dedent(f"""
        import sys
        from experiments import cli
        from experiments.results import RESULTS, ResultSpec
        from test_sweep import FakeConfig
        from test_tune import slow_runner
        RESULTS["fake"] = ResultSpec("fake", FakeConfig, "figure-1a.toml", slow_runner)
        sys.exit(cli.main({argv!r}))
    """)
    env = {**os.environ, "ADVICE_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(WORKTREE), str(WORKTREE / "tests")])}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    third = out / "records" / "trial-0002.csv.check"
    deadline = time.monotonic() + 60
    while not third.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.1)  # into the next trial
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL  # killed, not finished
    before = _finished(out)
    assert len(before) >= 3
    assert len(before) < 8

    monkeypatch.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              slow_runner))  # the same study
    table = tune("fake", trials=8, out=out, **ARGS)
    after = _finished(out)
    assert len(after) == 8
    for number, (params, value, record) in before.items():  # intact, byte for byte
        assert after[number] == (params, value, record)
    for number in after:
        assert verify_record(out / "records" / f"{trial_name(number)}.csv") is None
    assert "RUNNING" not in set(table.state)
    for row in table[table.state == "FAIL"].itertuples():  # killed while running: run again
        rerun = table[table.rerun_of == row.number]
        assert len(rerun) == 1 and rerun.gamma.item() == row.gamma
        assert rerun.state.item() == "COMPLETE"


def test_a_trial_saved_but_not_told_is_told_from_its_record(tmp_path, fake):
    out = tmp_path / "t"
    tune("fake", trials=2, out=out, **ARGS)
    study = TuneConfig(result="fake", base=FakeConfig(), space=parse_space(
        FakeConfig, ["gamma=0.1:0.9"]), objective="overall:a", direction="minimize",
        runner=f"{fake_runner.__module__}:fake_runner")
    optuna_study = open_study(out, study)
    trial = optuna_study.ask({p.name: p.distribution() for p in study.space})
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    trial.set_user_attr("owner", f"{socket.gethostname()}:{gone.pid}")  # a driver now dead
    gamma = trial.params["gamma"]
    frame = run_trial(study, trial.number, ("gamma", gamma))
    ResultStore(out, study, experiment="tune").save(trial_name(trial.number), frame)
    # (the driver died here, before telling Optuna)
    table = tune("fake", trials=3, out=out, **ARGS).set_index("number")
    assert table.loc[trial.number, "state"] == "COMPLETE"
    per_run = frame[frame.variant == "a"].groupby("run").steps.mean()
    assert table.loc[trial.number, "value"] == pytest.approx(per_run.mean())
    assert len(table) == 3  # nothing rerun


def test_two_workers_and_dask_run_trials_in_parallel(tmp_path, fake):
    import distributed

    table = tune("fake", trials=4, out=tmp_path / "w2", workers=2, **ARGS)
    assert list(table.state) == ["COMPLETE"] * 4
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=":0",
                                  worker_dashboard_address=":0") as cluster:
        table = tune("fake", trials=4, out=tmp_path / "dask", workers=2, backend="dask",
                     address=cluster.scheduler_address, **ARGS)
    assert list(table.state) == ["COMPLETE"] * 4
    assert len(list((tmp_path / "dask" / "records").glob("trial-*.csv"))) == 4


def test_the_best_trial_is_confirmed_on_fresh_seeds(tmp_path, fake, capsys):
    out = tmp_path / "t"
    toml = tmp_path / "fake.toml"
    toml.write_text("episodes = 3\n")
    code = cli.main(["tune", "fake", "--space", "gamma=0.1:0.9", "--objective", "overall:a",
                     "--trials", "3", "--confirm-runs", "6", "--out", str(out), "--quiet",
                     "--runs", "3", "--config", str(toml)])
    assert code == 0
    assert "Confirmation on fresh seeds (6 runs, seed 1)" in capsys.readouterr().out
    best = _study(out).best_trial
    confirm = out / f"confirm-{trial_name(best.number)}"
    frame = load_results(confirm)
    assert frame.attrs["config"]["runs"] == 6 and frame.attrs["config"]["seed"] == 1
    assert frame.attrs["config"]["gamma"] == pytest.approx(best.params["gamma"])
    assert (confirm / "report.md").exists() and (confirm / "improvement.png").exists()
    per_run = frame[frame.variant == "a"].groupby("run").steps.mean()
    import json

    saved = json.loads((out / "best.json").read_text())
    assert saved["confirmed"] == pytest.approx(per_run.mean())
    assert saved["number"] == best.number
    assert np.isfinite(saved["value"])


def test_tune_command_errors(tmp_path, capsys):
    assert cli.main(["tune", "figure-1a", "--objective", "overall:base",
                     "--out", str(tmp_path / "t")]) == 2
    assert "--space FIELD=LOW:HIGH" in capsys.readouterr().err
    assert cli.main(["tune", "figure-1a", "--space", "gamma=0.5:0.9",
                     "--out", str(tmp_path / "t")]) == 2
    assert "--objective" in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    (["--objective", "overall:nope"], "objective: no variant 'nope' in this study's"),
    (["--value", "stepz"], "value: 'stepz' is not a measure of the records"),
    (["--confirm-runs", "200000"], "confirm: the confirmation (--confirm-runs 200000"),
    (["--confirm-seed", "-1"], "seed must be an integer in [0, inf]; got -1"),
    (["--sampler-seed", "-1"], "sampler_seed must be an integer in [0, "),
    (["--objective", "last-999:base"], "objective: last-999 takes 999 episodes of each run, "
     "but a trial runs 3"),
])
def test_every_tune_option_is_checked_before_the_first_trial(tmp_path, capsys, options,
                                                             message):
    out = tmp_path / "t"
    argv = ["tune", "figure-1a", "--space", "gamma=0.5:0.9", "--objective", "overall:base",
            "--trials", "2", "--variants", "base", "--runs", "2", "--episodes", "3",
            "--max-steps", "200", "--size", "4", "--out", str(out), "--quiet"]
    for k in range(0, len(options), 2):  # the option given replaces the default one
        if options[k] in argv:
            i = argv.index(options[k])
            argv[i:i + 2] = options[k:k + 2]
        else:
            argv += options[k:k + 2]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("advice: error: ") and err.count("\n") == 1 and message in err, err
    assert not out.exists()  # no trial, no directory


# ----------------------------------------------------------------------------- the journal


def _record_bytes(out) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((Path(out) / "records").iterdir())}


def _damage_journal(out, tmp_path, how):
    """Damage ``out``'s journal: another study's copied in, deleted, emptied, truncated, or a
    line that is not JSON."""
    journal = Path(out) / "study.journal"
    if how == "another study's":
        other = tmp_path / "other"
        tune("fake", trials=2, out=other, **{**ARGS, "sampler_seed": 7})
        journal.write_bytes((other / "study.journal").read_bytes())
    elif how == "deleted":
        journal.unlink()
    elif how == "emptied":
        journal.write_bytes(b"")
    elif how == "truncated":
        lines = journal.read_bytes().splitlines(keepends=True)
        journal.write_bytes(b"".join(lines[:len(lines) // 2]))
    else:
        lines = journal.read_bytes().splitlines(keepends=True)
        journal.write_bytes(b"".join([*lines[:2], b"garbage\n", *lines[2:]]))


@pytest.mark.parametrize("how", ["another study's", "deleted", "emptied", "truncated",
                                 "garbage line"])
def test_a_journal_that_disagrees_with_the_records_is_rebuilt_from_them(tmp_path, fake, how):
    from experiments.store import RecordWarning
    from experiments.tune import objective_value

    out = tmp_path / "t"
    tune("fake", trials=2, out=out, **ARGS)
    before, records = _finished(out), _record_bytes(out)
    _damage_journal(out, tmp_path, how)
    with pytest.warns(RecordWarning, match=r"study\.journal disagreed with the trial records "
                      r"beside it \(.*\): it was rebuilt from the 2 verified trial records"
                      ) as caught:
        table = tune("fake", trials=3, out=out, **ARGS)
    if how == "garbage line":
        assert "its line 3 is not JSON" in str(caught[0].message)
    after = _finished(out)
    assert {n: after[n] for n in before} == before  # the records' trials, as they were told
    assert {k: v for k, v in _record_bytes(out).items() if k in records} == records  # untouched
    assert sorted(after) == [0, 1, 2] and list(table.state) == ["COMPLETE"] * 3
    for number, (params, value, _) in after.items():  # every value is its record's
        frame = load_results(out)
        rows = frame[frame["trial"] == number]
        config = dataclasses.replace(FakeConfig(), gamma=params["gamma"])
        assert value == objective_value(rows, "overall:a", "fake", config, "minimize",
                                        point_fields=["gamma"])


def test_a_linked_journal_is_refused_and_its_target_untouched(tmp_path, fake):
    from experiments.files import UnsafeFileError

    out = tmp_path / "t"
    tune("fake", trials=1, out=out, **ARGS)
    target = tmp_path / "outside"
    target.write_bytes((out / "study.journal").read_bytes())
    before = target.read_bytes()
    (out / "study.journal").unlink()
    (out / "study.journal").symlink_to(target)
    with pytest.raises(UnsafeFileError, match=r"study\.journal is a symbolic link"):
        tune("fake", trials=2, out=out, **ARGS)
    assert target.read_bytes() == before
