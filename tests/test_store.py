"""The result store: check files, verification on has/load, and the tidy loader."""

import dataclasses
import json
import os
import warnings

import pandas as pd
import pytest

from experiments import load_results
from experiments.config import config_hash
from experiments.store import (
    ConfigMismatchError,
    CorruptRecordError,
    ForeignRecordError,
    MissingRecordError,
    NotAResultDirectoryError,
    RecordWarning,
    ResultStore,
    verify_record,
)
from experiments.studies.figure_1a import GridFigureConfig

CONFIG = GridFigureConfig(runs=2, episodes=3, size=4, max_steps=50, variants=("base",))


def frame(variant, rows=6, offset=0):
    return pd.DataFrame({
        "variant": variant,
        "run": [i // 3 for i in range(rows)],
        "episode": [i % 3 for i in range(rows)],
        "steps": [offset + 10 * i + 1 for i in range(rows)],
        "return": [0.1 * i - 1.0 / 3.0 for i in range(rows)],
    })


@pytest.fixture
def store(tmp_path):
    s = ResultStore(tmp_path / "exp", CONFIG, experiment="figure-1a")
    s.save("base", frame("Base"))
    s.save("static pb", frame("Static", offset=5))
    return s


def test_save_writes_record_then_check_and_round_trips(store):
    path = store.record_path("base")
    check = json.loads(path.with_name(path.name + ".check").read_text())
    assert check["task"] == "base" and check["rows"] == 6
    assert check["bytes"] == len(path.read_bytes())
    assert verify_record(path, "base") is None
    assert store.has("base")
    pd.testing.assert_frame_equal(store.load("base"), frame("Base"))  # floats round-trip exactly
    assert not store.has("dynamic")


@pytest.mark.parametrize("damage", ["truncate", "flip", "append", "no-check", "bad-check",
                                    "empty"])
def test_damaged_record_is_not_finished_and_not_loaded(store, damage):
    path = store.record_path("base")
    check = path.with_name(path.name + ".check")
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        i = len(data) - 3  # a digit in the last row: same size, still valid CSV
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:])
    elif damage == "append":
        path.write_bytes(data + b"1,2,3,4,5\n")
    elif damage == "no-check":
        check.unlink()
    elif damage == "bad-check":
        check.write_text("{not json")
    else:
        path.write_bytes(b"")
    assert verify_record(path) is not None
    with pytest.warns(RecordWarning, match=path.name):
        assert not store.has("base")
    with pytest.raises(CorruptRecordError, match="refusing to load record .*base.csv"):
        store.load("base")
    with pytest.raises(CorruptRecordError, match="base.csv"):
        load_results(store.root)
    with pytest.warns(RecordWarning, match="skipping record"):
        partial = load_results(store.root, on_invalid="skip")
    assert set(partial.record) == {"static pb"}
    store.save("base", frame("Base"))  # recomputing restores it
    assert store.has("base")


def test_missing_record_is_silent_and_load_names_what_exists(store):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not store.has("pies")
    with pytest.raises(FileNotFoundError, match="no record of task 'pies'.*base"):
        store.load("pies")


def test_load_results_is_tidy_with_manifest(store):
    df = load_results(store.root)
    assert list(df.columns) == ["record", "variant", "run", "episode", "steps", "return"]
    assert len(df) == 12
    assert df.record.tolist() == ["base"] * 6 + ["static pb"] * 6  # file-name order
    pd.testing.assert_frame_equal(df[df.record == "base"].drop(columns="record"),
                                  frame("Base"))
    assert df.attrs["experiment"] == "figure-1a"
    assert df.attrs["config"]["runs"] == 2 and df.attrs["config"]["variants"] == ["base"]
    assert df.attrs["config_hash"] == store.hash and df.attrs["root_seed"] == 0
    assert df.attrs["tasks"] == ["base", "static pb"]
    assert "numpy" in df.attrs["versions"]


def test_load_results_empty_directory(tmp_path):
    ResultStore(tmp_path / "e", CONFIG, experiment="figure-1a")
    df = load_results(tmp_path / "e")
    assert len(df) == 0 and df.attrs["experiment"] == "figure-1a"


def test_load_results_clear_errors(tmp_path, store):
    with pytest.raises(NotAResultDirectoryError, match="does not exist"):
        load_results(tmp_path / "nowhere")
    with pytest.raises(NotAResultDirectoryError, match="no manifest.json.*inside it: .*exp"):
        load_results(tmp_path)
    with pytest.raises(NotAResultDirectoryError, match="is not a result directory but a file"):
        load_results(store.root / "manifest.json")
    (store.root / "manifest.json").write_text("{")
    with pytest.raises(NotAResultDirectoryError, match="not a readable manifest"):
        load_results(store.root)
    with pytest.raises(ValueError, match="on_invalid must be 'raise' or 'skip'; got 'x'"):
        load_results(store.root, on_invalid="x")


def test_config_mismatch_still_refused(store):
    with pytest.raises(ConfigMismatchError, match="another configuration"):
        ResultStore(store.root, GridFigureConfig(runs=3), experiment="figure-1a")


def test_save_keeps_umask_permissions_and_clears_half_writes(store):
    path = store.record_path("base")
    stale = path.with_name(f".{path.name}.abc123.tmp")
    stale.write_bytes(b"variant,run\nBa")  # what a kill during a write leaves
    store.save("base", frame("Base"))
    assert not stale.exists()
    umask = os.umask(0)
    os.umask(umask)
    for p in (path, path.with_name(path.name + ".check"), store.root / "manifest.json"):
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask, p


@pytest.mark.parametrize("text", ["{", "[1, 2]", "\udcff"])
def test_unreadable_manifest_is_a_clear_error(store, text):
    (store.root / "manifest.json").write_text(text, errors="surrogateescape")
    with pytest.raises(CorruptRecordError, match="manifest.json is unreadable"):
        ResultStore(store.root, CONFIG, experiment="figure-1a")


def test_record_of_another_config_is_recomputed_not_loaded(tmp_path):
    """With the manifest gone, a new config must not take over the old config's records."""
    old = ResultStore(tmp_path, GridFigureConfig(runs=2), experiment="figure-1a")
    old.save("base", frame("Base"))
    (tmp_path / "manifest.json").unlink()
    new = ResultStore(tmp_path, GridFigureConfig(runs=3), experiment="figure-1a")
    with pytest.warns(RecordWarning, match="written for another configuration"):
        assert not new.has("base")
    with pytest.raises(ConfigMismatchError, match="written for another configuration"):
        new.load("base")
    assert old.has("base")  # the same config still recognises its own record


# ----------------------------------------------------------------------------- whose records

TASKS = ["base", "static pb"]


def declared(root, config=CONFIG, experiment="figure-1a"):
    """A store that declares its two tasks, both saved."""
    s = ResultStore(root, config, experiment=experiment, tasks=TASKS)
    s.save("base", frame("Base"))
    s.save("static pb", frame("Static", offset=5))
    return s


def copy_record(src, dst, task):
    for suffix in ("", ".check"):
        a, b = (x.record_path(task) for x in (src, dst))
        b.with_name(b.name + suffix).write_bytes(a.with_name(a.name + suffix).read_bytes())


@pytest.mark.parametrize("other", [
    dict(config=GridFigureConfig(runs=2, episodes=3, size=4, max_steps=50, variants=("base",),
                                 seed=1)),  # another seed's directory
    dict(experiment="table-1"),  # another result's, same config
])
def test_a_foreign_record_dropped_in_is_refused(tmp_path, other):
    mine, theirs = declared(tmp_path / "mine"), declared(tmp_path / "theirs", **other)
    copy_record(theirs, mine, "static pb")  # verifies (sha256, rows), but is not mine
    with pytest.raises(ForeignRecordError, match=r"static_pb.csv.*another configuration or "
                       r"result.*copied from another directory"):
        load_results(mine.root)
    with pytest.warns(RecordWarning, match="another configuration or result"):
        assert not mine.has("static pb")  # so a resume recomputes it
    with pytest.warns(RecordWarning) as caught:
        partial = load_results(mine.root, on_invalid="skip")
    assert set(partial.record) == {"base"} and partial.attrs["missing"] == ["static pb"]
    assert len(caught) == 1  # the foreign record, not again as missing


def test_a_relabelled_record_is_refused(store):
    """A check file whose task was edited must not relabel the record it vouches for."""
    check = store.record_path("base").with_name("base.csv.check")
    info = json.loads(check.read_text())
    check.write_text(json.dumps({**info, "task": "dynamic"}))
    with pytest.raises(CorruptRecordError, match="names task 'dynamic', whose record is "
                       "dynamic.csv, not base.csv"):
        load_results(store.root)
    with pytest.warns(RecordWarning, match="names task 'dynamic'"):
        assert not store.has("base")


def test_a_missing_record_is_refused_not_a_subset(tmp_path):
    s = declared(tmp_path / "e")
    s.close()  # the run is over
    s.record_path("static pb").unlink()
    with pytest.raises(MissingRecordError, match=r"incomplete: 1 of the 2 records.*'static pb'"
                       r".*re-run the command"):
        load_results(s.root)
    with pytest.warns(RecordWarning, match="incomplete"):
        partial = load_results(s.root, on_invalid="skip")
    assert partial.attrs["tasks"] == ["base"] and partial.attrs["missing"] == ["static pb"]


def test_a_record_of_a_task_the_experiment_lacks_is_refused(tmp_path):
    s = declared(tmp_path / "e")
    loose = ResultStore(tmp_path / "e", CONFIG, experiment="figure-1a")  # no tasks declared
    loose.save("pies", frame("PIES"))  # same hash, but not one of the manifest's tasks
    with pytest.raises(ForeignRecordError, match="task 'pies' is not one of the 2 tasks"):
        load_results(s.root)
    with pytest.raises(ValueError, match="task 'pies' is not one of this experiment's tasks"):
        s.save("pies", frame("PIES"))


def test_a_manifest_edited_under_its_old_hash_is_refused(store):
    path = store.root / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["config"]["runs"] = 50  # the records are of 2 runs
    path.write_text(json.dumps(manifest))
    with pytest.raises(CorruptRecordError, match="cannot be trusted.*edited after its run"):
        load_results(store.root)
    with pytest.raises(CorruptRecordError, match="cannot be trusted.*edited after its run"):
        ResultStore(store.root, GridFigureConfig(runs=50, episodes=3, size=4, max_steps=50,
                                                 variants=("base",)), experiment="figure-1a")


def test_another_experiment_never_shares_the_directory(store):
    before = {p.name: p.read_bytes() for p in store.root.rglob("*") if p.is_file()}
    with pytest.raises(ConfigMismatchError, match="holds the results of 'figure-1a', not of "
                       "'gamma-sweep': two results never share a directory"):
        ResultStore(store.root, CONFIG, experiment="gamma-sweep")
    after = {p.name: p.read_bytes() for p in store.root.rglob("*") if p.is_file()}
    assert after == before


def test_the_hash_covers_the_experiments_name():
    assert config_hash(CONFIG, "table-1") != config_hash(CONFIG, "gamma-sweep")
    assert config_hash(CONFIG, "table-1") == config_hash(dataclasses.asdict(CONFIG), "table-1")


def legacy(root):
    """Rewrite a directory as the version before the name was hashed wrote it."""
    path = root / "manifest.json"
    manifest = json.loads(path.read_text())
    old = config_hash(CONFIG)
    manifest.update(config_hash=old)
    for key in ("hash_covers", "tasks"):
        manifest.pop(key, None)
    path.write_text(json.dumps(manifest, indent=2))
    for check in (root / "records").glob("*.check"):
        check.write_text(json.dumps({**json.loads(check.read_text()), "config_hash": old}))
    return old


def test_a_directory_of_the_old_hash_loads_and_is_migrated_in_place(tmp_path):
    s = declared(tmp_path / "e")
    data = {t: s.record_path(t).read_bytes() for t in TASKS}
    old = legacy(s.root)
    del s
    frame_before = load_results(tmp_path / "e")  # readable as it is
    assert frame_before.attrs["config_hash"] == old
    with pytest.raises(ConfigMismatchError, match="holds the results of 'figure-1a'"):
        ResultStore(tmp_path / "e", CONFIG, experiment="table-1")  # still only its own
    s = ResultStore(tmp_path / "e", CONFIG, experiment="figure-1a", tasks=TASKS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert all(s.has(t) for t in TASKS)  # not recomputed
    manifest = json.loads((s.root / "manifest.json").read_text())
    assert manifest["config_hash"] == s.hash != old and manifest["migrated_from"] == old
    assert {t: s.record_path(t).read_bytes() for t in TASKS} == data  # records untouched
    pd.testing.assert_frame_equal(load_results(s.root), frame_before)


def test_a_check_with_a_wrong_row_count_is_recomputed_not_a_failing_resume(store):
    path = store.record_path("base")
    check = path.with_name(path.name + ".check")
    check.write_text(json.dumps({**json.loads(check.read_text()), "rows": 7}))
    with pytest.warns(RecordWarning, match="6 rows, its check file says 7"):
        assert not store.has("base")
    with pytest.raises(CorruptRecordError, match="6 rows, its check file says 7"):
        store.load("base")
    store.save("base", frame("Base"))
    assert store.has("base") and len(load_results(store.root)) == 12


def test_a_long_task_name_is_hashed_under_255_bytes(tmp_path):
    s = ResultStore(tmp_path, CONFIG, experiment="figure-1a")
    long_a, long_b = "gamma=0.5_" * 30 + "a", "gamma=0.5_" * 30 + "b"  # 301 characters
    s.save(long_a, frame("A"))
    s.save(long_b, frame("B", offset=1))
    names = [p.name for p in (tmp_path / "records").iterdir()]
    assert len(names) == 4 and max(len(n.encode()) for n in names) <= 255
    assert s.has(long_a) and s.has(long_b)
    assert s.record_path(long_a) != s.record_path(long_b)
    pd.testing.assert_frame_equal(s.load(long_b), frame("B", offset=1))
    assert sorted(set(load_results(tmp_path).record)) == [long_a, long_b]
    short = "0001_gamma=0.5_variants=base"
    assert s.record_path(short).name == "0001_gamma_0.5_variants_base.csv"  # as before


def test_records_of_before_ids_load_with_their_labels_read_back_as_ids(tmp_path):
    """A record written when records held display labels (its check has no ``variants``)
    loads, and resumes, with its labels mapped back to the ids records hold now."""
    store = ResultStore(tmp_path / "old", CONFIG, experiment="figure-1a")
    store.save("base", frame("Base"))
    labels = ["Static PB (Φ = x + y)", "Myopic PB shaping", "DPBA as published", "ν = 0.5",
              "Strongest signal only", "a plugin's own label"]
    store.save("more", pd.concat([frame(v) for v in labels], ignore_index=True))
    for task in ("base", "more"):  # strip the marker: the check files of before
        check = store.record_path(task).with_name(f"{task}.csv.check")
        info = json.loads(check.read_text())
        assert info.pop("variants") == "ids"
        check.write_text(json.dumps(info))
    assert store.has("base")  # still verifies: the run resumes rather than recomputes
    assert set(store.load("base").variant) == {"base"}
    assert list(pd.unique(store.load("more").variant)) == [
        "static-pb", "myopic-pb", "dynamic-pb-vf", "nu=0.5", "strongest-only",
        "a plugin's own label"]
    assert set(load_results(tmp_path / "old").variant) == {
        "base", "static-pb", "myopic-pb", "dynamic-pb-vf", "nu=0.5", "strongest-only",
        "a plugin's own label"}
    # A record of now is read as written: an id that looks like nothing is left alone.
    store.save("base", frame("Base"))
    assert set(store.load("base").variant) == {"Base"}


def test_a_directory_written_before_a_field_was_added_resumes_at_its_default(tmp_path):
    """CounterexampleConfig gained ``pies_xi``: a directory without it is this config's when
    the field is at its default ("exact"), and another configuration otherwise."""
    from experiments.studies.counterexample import CounterexampleConfig

    config = CounterexampleConfig(runs=2, episodes=3, variants=("base",))
    out = tmp_path / "old"
    store = ResultStore(out, config, experiment="counterexample", tasks=["bad/base"])
    store.save("bad/base", frame("base"))
    store.close()
    manifest = json.loads((out / "manifest.json").read_text())
    del manifest["config"]["pies_xi"]  # as written before the field existed
    old_hash = config_hash(manifest["config"], "counterexample")
    manifest["config_hash"] = old_hash
    (out / "manifest.json").write_text(json.dumps(manifest))
    check = out / "records" / "bad_base.csv.check"
    check.write_text(json.dumps(dict(json.loads(check.read_text()), config_hash=old_hash)))
    with pytest.raises(ConfigMismatchError, match="another configuration"):
        ResultStore(out, dataclasses.replace(config, pies_xi="subtracted"),
                    experiment="counterexample", tasks=["bad/base"])
    store = ResultStore(out, config, experiment="counterexample", tasks=["bad/base"])
    assert store.has("bad/base")  # kept, not recomputed
    store.close()
    assert json.loads((out / "manifest.json").read_text())["migrated_from"] == old_hash
    assert len(load_results(out)) == 6
