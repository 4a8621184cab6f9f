"""The result store: check files, verification on has/load, and the tidy loader."""

import json
import os
import warnings

import pandas as pd
import pytest

from experiments import load_results
from experiments.config import GridFigureConfig
from experiments.store import (
    ConfigMismatchError,
    CorruptRecordError,
    NotAResultDirectoryError,
    RecordWarning,
    ResultStore,
    verify_record,
)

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
