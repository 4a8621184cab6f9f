"""Sweeps: grid parsing and its errors, one record per point, resume, workers, report numbers."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from experiments.grids import grid_points, make_grid, parse_grid, point_name
from experiments.report import report_results
from experiments.results import RESULTS, ResultSpec
from experiments.statistics import holm
from experiments.store import ConfigMismatchError, ResultStore, load_results
from experiments.studies.figure_1a import GridFigureConfig, labels, run_grid_variant
from experiments.studies.table_1 import CartPoleConfig
from experiments.sweep import run_sweep

TINY = GridFigureConfig(runs=3, episodes=4, size=4, variants=("base",), seed=3)


# ----------------------------------------------------------------------------- grids


def test_grid_values_parse_by_the_field_type():
    grid = parse_grid(GridFigureConfig, ["gamma=0.4,0.8", "variants=base+static-pb,pies",
                                         "max-steps=50"])
    assert grid == (("gamma", (0.4, 0.8)), ("variants", (("base", "static-pb"), ("pies",))),
                    ("max_steps", (50,)))
    assert isinstance(grid[2][1][0], int)
    grid = parse_grid(CartPoleConfig, ["divide_by_tilings=true,false", "best_gammas=0.8+0.4"])
    assert grid == (("divide_by_tilings", (True, False)), ("best_gammas", ((0.8, 0.4),)))
    # TOML gives typed values: an integer is a float for a float field, a list is a tuple.
    assert make_grid(GridFigureConfig, {"gamma": [1, 0.5], "variants": [["base"]]}) == (
        ("gamma", (1.0, 0.5)), ("variants", (("base",),)))


def test_points_are_the_cartesian_product_last_field_fastest():
    grid = parse_grid(GridFigureConfig, ["gamma=0.4,0.8", "c=1,2,3"])
    points = grid_points(grid)
    assert len(points) == 6
    assert points[0] == (("gamma", 0.4), ("c", 1.0))
    assert points[1] == (("gamma", 0.4), ("c", 2.0))
    assert points[3] == (("gamma", 0.8), ("c", 1.0))
    assert point_name(3, points[3]) == "0003_gamma=0.8_c=1"


@pytest.mark.parametrize("spec, words", [
    (["gama=0.4"], ["figure-1a", "'gama'", "did you mean", "'gamma'", "known:"]),
    (["gamma=abc"], ["gamma", "'abc'", "allowed", "finite number"]),
    (["runs=2.5"], ["runs", "'2.5'", "integer"]),
    (["gamma"], ["FIELD=V1,V2"]),
    (["gamma=0.4,"], ["gamma", "empty value"]),
    (["gamma=0.4", "gamma=0.8"], ["'gamma'", "twice"]),
    (["gamma=0.4,0.4"], ["gamma", "0.4", "twice"]),
    (["variants=base++pies"], ["variants", "joined by '+'"]),
    (["gamma=nan"], ["gamma", "'nan'", "finite number"]),
])
def test_bad_grids_name_the_field_value_and_what_is_allowed(spec, words):
    with pytest.raises(ValueError) as err:
        parse_grid(GridFigureConfig, spec, result="figure-1a")
    for w in words:
        assert w in str(err.value)


def test_bool_field_rejects_other_words():
    with pytest.raises(ValueError, match="divide_by_tilings.*'maybe'.*true or false"):
        parse_grid(CartPoleConfig, ["divide_by_tilings=maybe"])


def test_points_the_config_rejects_fail_before_anything_runs(tmp_path):
    out = tmp_path / "sweep"
    with pytest.raises(ValueError, match=r"grid point gamma=1.5: gamma must be in \[0, 1\]"):
        run_sweep("figure-1a", ["gamma=0.5,1.5"], base=TINY, out=out)
    with pytest.raises(ValueError, match="variants: unknown variant 'bse'.*did you mean 'base'"):
        run_sweep("figure-1a", ["variants=base,bse"], base=TINY, out=out)
    with pytest.raises(ValueError, match="unknown result 'figure-1'.*'figure-1a'"):
        run_sweep("figure-1", ["gamma=0.5"], base=TINY, out=out)
    assert not out.exists()


def test_holm_adjustment_by_hand():
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm([0.5, np.nan, 0.2]), [0.5, np.nan, 0.4])


# ----------------------------------------------------------------------------- records

GRID = {"gamma": [0.5, 0.9], "variants": ["base", "base+static-pb"]}


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "grid"
    frame = run_sweep("figure-1a", GRID, base=TINY, out=out, progress=False)
    return out, frame


def test_one_record_per_point_with_the_point_columns(tiny_sweep):
    out, frame = tiny_sweep
    records = sorted(p.name for p in (out / "records").glob("*.csv"))
    assert records == ["0000_gamma_0.5_variants_base.csv",
                       "0001_gamma_0.5_variants_base_static-pb.csv",
                       "0002_gamma_0.9_variants_base.csv",
                       "0003_gamma_0.9_variants_base_static-pb.csv"]
    assert list(frame.columns[:3]) == ["gamma", "variants", "point"]
    assert frame.groupby(["gamma", "variants"], sort=False).size().to_dict() == {
        (0.5, "base"): 12, (0.5, "base+static-pb"): 24,
        (0.9, "base"): 12, (0.9, "base+static-pb"): 24}
    assert set(frame.point) == {"gamma=0.5, variants=base", "gamma=0.5, variants=base+static-pb",
                                "gamma=0.9, variants=base", "gamma=0.9, variants=base+static-pb"}
    # A point's rows are exactly the runner's at that point's configuration.
    config = dataclasses.replace(TINY, gamma=0.9, variants=("base", "static-pb"))
    expected = pd.concat([run_grid_variant(v, config, progress=False)
                          for v in config.variants], ignore_index=True)
    got = frame[(frame.gamma == 0.9) & (frame.variants == "base+static-pb")]
    got = got.drop(columns=["gamma", "variants", "point"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(got, expected, check_dtype=False)
    loaded = load_results(out)
    assert loaded.attrs["experiment"] == "sweep"
    assert loaded.attrs["config"]["result"] == "figure-1a"


def test_resume_runs_only_the_missing_point(tiny_sweep, monkeypatch):
    import experiments.sweep as sweep

    out, frame = tiny_sweep
    before = {p.name: p.read_bytes() for p in (out / "records").glob("*.csv")}
    victim = out / "records" / "0002_gamma_0.9_variants_base.csv"
    victim.unlink()
    calls = []
    real = sweep.run_point

    def counting(config, *point):
        calls.append(point)
        return real(config, *point)

    monkeypatch.setattr(sweep, "run_point", counting)
    again = run_sweep("figure-1a", GRID, base=TINY, out=out, progress=False, report=False)
    assert calls == [(("gamma", 0.9), ("variants", ("base",)))]
    assert {p.name: p.read_bytes() for p in (out / "records").glob("*.csv")} == before
    pd.testing.assert_frame_equal(again, frame)


def as_written_by_an_older_version(out, runner, experiment="sweep"):
    """Make ``out``'s manifest name ``runner`` and re-hash it and its checks accordingly."""
    import json

    from experiments.config import config_hash

    manifest = json.loads((out / "manifest.json").read_text())
    old_hash = config_hash(dict(manifest["config"], runner=runner), experiment)
    for check in (out / "records").glob("*.csv.check"):
        info = json.loads(check.read_text())
        check.write_text(json.dumps(dict(info, config_hash=old_hash), indent=1))
    manifest.update(config=dict(manifest["config"], runner=runner), config_hash=old_hash)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return old_hash


def test_a_sweep_written_before_the_studies_moved_resumes(tiny_sweep, tmp_path, monkeypatch):
    import json
    import shutil

    import experiments.sweep as sweep
    from experiments.results import MOVED_RUNNERS

    out = tmp_path / "old"
    shutil.copytree(tiny_sweep[0], out)
    old_runner = "experiments.grid:reproduce_figure_1a"
    assert MOVED_RUNNERS[old_runner] == RESULTS["figure-1a"].target
    old_hash = as_written_by_an_older_version(out, old_runner)
    (out / "records" / "0001_gamma_0.5_variants_base_static-pb.csv").unlink()
    before = {p.name: p.read_bytes() for p in (out / "records").glob("*.csv")}
    calls = []
    real = sweep.run_point
    monkeypatch.setattr(sweep, "run_point", lambda c, *p: calls.append(p) or real(c, *p))
    again = run_sweep("figure-1a", GRID, base=TINY, out=out, progress=False, report=False)
    assert calls == [(("gamma", 0.5), ("variants", ("base", "static-pb")))]
    after = {p.name: p.read_bytes() for p in (out / "records").glob("*.csv")}
    assert {k: v for k, v in after.items() if k in before} == before  # kept, not recomputed
    pd.testing.assert_frame_equal(again, tiny_sweep[1])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["runner"] == RESULTS["figure-1a"].target
    assert manifest["migrated_from"] == old_hash
    assert manifest["config_hash"] != old_hash
    load_results(out)  # the moved-over directory verifies


def test_an_unknown_older_runner_is_still_another_configuration(tiny_sweep, tmp_path):
    import shutil

    out = tmp_path / "other"
    shutil.copytree(tiny_sweep[0], out)
    as_written_by_an_older_version(out, "my_package.studies:run_mine")
    with pytest.raises(ConfigMismatchError, match="another configuration"):
        run_sweep("figure-1a", GRID, base=TINY, out=out, progress=False, report=False)


def test_another_grid_in_the_same_directory_is_refused(tiny_sweep):
    out, _ = tiny_sweep
    with pytest.raises(ConfigMismatchError, match="another configuration"):
        run_sweep("figure-1a", {"gamma": [0.5]}, base=TINY, out=out, progress=False)


def test_sweep_report_numbers_equal_the_frame(tiny_sweep):
    out, frame = tiny_sweep
    report_results(out)
    table = pd.read_csv(out / "report.csv")
    text = (out / "report.md").read_text()
    names = labels(dataclasses.replace(TINY, variants=("base", "static-pb")))  # ids -> labels
    static = names["static-pb"]
    assert static == "Static PB (Φ = (x + y)/38)"  # its actual scale, at every point
    for (g, vs, variant), sub in frame.groupby(["gamma", "variants", "variant"]):
        per_run = sub.groupby("run").steps.mean()
        row = table[(table.gamma == g) & (table.variants == vs)
                    & (table.variant == names[variant])]
        assert row["overall mean"].item() == pytest.approx(per_run.mean())
        assert row["overall se"].item() == pytest.approx(per_run.std(ddof=1) / np.sqrt(3))
        assert f"| {g:g} | {vs} | {names[variant]} | {per_run.mean():.1f} ± " in text
    tests = pd.read_csv(out / "report-tests.csv")
    across = tests[(tests.comparison == "points") & (tests["at"] == static)]
    assert len(across) == 1
    a = frame[(frame.gamma == 0.5) & (frame.variant == "static-pb")]
    b = frame[(frame.gamma == 0.9) & (frame.variant == "static-pb")]
    res = stats.ttest_rel(a.groupby("run").steps.mean(), b.groupby("run").steps.mean())
    assert across.p.item() == pytest.approx(res.pvalue)
    assert across.test.item() == "paired t"
    within = tests[tests.comparison == "variants"]
    assert set(within["at"]) == {"gamma=0.5, variants=base+static-pb",
                                 "gamma=0.9, variants=base+static-pb"}
    np.testing.assert_allclose(tests.p_holm, holm(tests.p.to_numpy()))


# ----------------------------------------------------------------------------- workers


@dataclass(frozen=True)
class FakeConfig:
    """A cheap stand-in result: random episode lengths from the config's seed."""

    runs: int = 4
    """Runs."""
    episodes: int = 3
    """Episodes."""
    gamma: float = 0.5
    """Shifts every length."""
    variants: tuple[str, ...] = ("a", "b")
    """Variants."""
    seed: int = 0
    """Root seed."""


def fake_runner(config: FakeConfig, out, progress=None):
    """Write one record per variant, drawn from ``SeedSequence(seed)`` alone."""
    store = ResultStore(out, config, experiment="fake")
    for i, variant in enumerate(config.variants):
        rng = np.random.default_rng([config.seed, i, round(100 * config.gamma)])
        steps = rng.integers(1, 100, size=config.runs * config.episodes) + int(10 * config.gamma)
        store.save(variant, pd.DataFrame({
            "variant": variant,
            "run": np.repeat(np.arange(config.runs), config.episodes),
            "episode": np.tile(np.arange(config.episodes), config.runs),
            "steps": steps, "return": rng.random(steps.size), "shaping": 0.0,
        }))


def test_records_are_identical_with_one_and_two_workers(tmp_path, monkeypatch):
    monkeypatch.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              fake_runner))
    grid = ["gamma=0.1,0.5,0.9", "seed=0,1"]
    frames = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        frames[workers] = run_sweep("fake", grid, base=FakeConfig(), out=out, workers=workers,
                                    progress=False, report=False)
    one = {p.name: p.read_bytes() for p in (tmp_path / "w1" / "records").glob("*.csv")}
    two = {p.name: p.read_bytes() for p in (tmp_path / "w2" / "records").glob("*.csv")}
    assert len(one) == 6 and one == two
    pd.testing.assert_frame_equal(frames[1], frames[2])
    # seed is swept, so the points are compared by Welch's test, not paired.
    report_results(tmp_path / "w1")
    tests = pd.read_csv(tmp_path / "w1" / "report-tests.csv")
    assert set(tests[tests.comparison == "points"].test) == {"Welch t"}


def test_real_agent_records_are_identical_with_one_and_two_workers(tmp_path):
    """The Figure 1a learners themselves (not a stand-in): one process or two, same bytes."""
    base = GridFigureConfig(runs=2, episodes=3, size=4, max_steps=60,
                            variants=("base", "dynamic-pb-vf"))
    for workers in (1, 2):
        run_sweep("figure-1a", ["gamma=0.9,0.99"], base=base, out=tmp_path / f"w{workers}",
                  workers=workers, progress=False, report=False)
    one = {p.name: p.read_bytes() for p in (tmp_path / "w1" / "records").glob("*.csv")}
    two = {p.name: p.read_bytes() for p in (tmp_path / "w2" / "records").glob("*.csv")}
    assert len(one) == 2 and one == two
    frame = load_results(tmp_path / "w1")
    assert frame.steps.max() > 6  # learning happened: not every episode on the shortest path


# ----------------------------------------------------------------------------- names, scratch


def test_a_300_character_grid_point_is_a_short_record_name_and_resumes(tmp_path, monkeypatch):
    import experiments.sweep as sweep

    monkeypatch.setitem(RESULTS, "fake", ResultSpec("fake", FakeConfig, "figure-1a.toml",
                                              fake_runner))
    long = ("a" * 150 + "+" + "b" * 150, "c")  # one value of two 150-character variants
    grid = {"variants": list(long), "gamma": [0.25, 0.75]}
    first = run_sweep("fake", grid, base=FakeConfig(runs=2, episodes=2), out=tmp_path,
                      progress=False, report=False)
    names = [p.name for p in (tmp_path / "records").iterdir()]
    assert len(names) == 8 and max(len(n.encode()) for n in names) <= 255
    assert len(point_name(0, grid_points(make_grid(FakeConfig, grid))[0])) > 300
    calls = []
    real = sweep.run_point
    monkeypatch.setattr(sweep, "run_point", lambda *a: calls.append(a) or real(*a))
    again = run_sweep("fake", grid, base=FakeConfig(runs=2, episodes=2), out=tmp_path,
                      progress=False, report=False)
    assert calls == []  # resumed: nothing recomputed
    pd.testing.assert_frame_equal(again, first)
    records = load_results(tmp_path).record.unique()
    assert records[0].startswith("0000_variants=" + "a" * 150)


def test_scratch_folders_of_killed_sweeps_are_removed(tmp_path, monkeypatch):
    import os
    import socket
    import subprocess
    import sys
    import tempfile

    from experiments.sweep import SCRATCH_PREFIX, clean_scratch

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True).stdout)
    host = socket.gethostname()
    killed = tmp_path / f"{SCRATCH_PREFIX}{host}-{dead}-abc_123"
    running = tmp_path / f"{SCRATCH_PREFIX}{host}-{os.getpid()}-def456"
    elsewhere = tmp_path / f"{SCRATCH_PREFIX}other-host-{dead}-ghi789"
    old_fresh, old_stale = tmp_path / f"{SCRATCH_PREFIX}k2j3h4l5", tmp_path / f"{SCRATCH_PREFIX}x"
    for d in (killed, running, elsewhere, old_fresh, old_stale):
        (d / "records").mkdir(parents=True)
    os.utime(old_stale, (0, 0))  # an older version's, from 1970
    assert sorted(clean_scratch(force=True)) == sorted([killed, old_stale])
    assert running.exists() and elsewhere.exists() and old_fresh.exists()


def test_a_sweep_over_a_field_named_as_a_table_column_reports_and_plots(tmp_path):
    """``--grid tau=...`` (and ``runs=...``): the profiles' and summaries' own ``tau`` and
    ``runs`` columns used to make the report fail after every point was computed."""
    from experiments.cli import main

    out = tmp_path / "sweep"
    assert main(["sweep", "figure-1a", "--variants", "base", "--runs", "2", "--episodes", "3",
                 "--max-steps", "200", "--size", "4", "--grid", "tau=0.99,0.999",
                 "--grid", "runs=2,3", "--out", str(out), "--quiet"]) == 0
    report = pd.read_csv(out / "report.csv")
    assert sorted(set(report["tau (swept)"])) == [0.99, 0.999]
    assert sorted(set(report["runs (swept)"])) == [2, 3]
    profiles = pd.read_csv(out / "report-profiles.csv")
    assert {"tau (swept)", "tau", "fraction"} <= set(profiles.columns)
    assert main(["report", str(out)]) == 0 and main(["plot", str(out)]) == 0
    assert (out / "profiles.png").read_bytes().startswith(b"\x89PNG")


def _pid_frame(config, key):
    """A task reporting the process it ran in."""
    return pd.DataFrame({"key": [key], "pid": [os.getpid()]})


def test_workers_are_bounded_and_capped_at_the_usable_cores(monkeypatch):
    from experiments import parallel

    with pytest.raises(ValueError, match=r"workers must be an integer in \[1, 1024\]; got 100000"):
        parallel.run_tasks(_pid_frame, None, [(1,)], lambda k, f: None, workers=100000)
    monkeypatch.setattr(parallel, "usable_cores", lambda: 1)
    pids = []
    parallel.run_tasks(_pid_frame, None, [(1,), (2,)], lambda k, f: pids.extend(f["pid"]),
                       workers=2)
    assert pids == [os.getpid()] * 2  # one core: the tasks ran here, not in 2 processes
