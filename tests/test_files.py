"""A result directory's files: nothing written or read through a link, regular files only,
bounded reads (issue 26, items 2 and 3)."""

import json
import os
import subprocess
import sys
import textwrap
import warnings

import pytest
from matplotlib.figure import Figure
from test_store import CONFIG, frame

from experiments import load_results
from experiments.files import UnsafeFileError, read_bytes
from experiments.plots import save_figure
from experiments.store import (
    CorruptRecordError,
    NotAResultDirectoryError,
    RecordWarning,
    ResultStore,
    atomic_write_text,
)

OUTSIDE = "the file beside the result directory\n"


@pytest.fixture
def done(tmp_path):
    """A finished result directory ``D`` and a file ``outside`` beside it."""
    store = ResultStore(tmp_path / "D", CONFIG, experiment="figure-1a", tasks=["base"])
    store.save("base", frame("base"))
    store.close()
    (tmp_path / "outside").write_text(OUTSIDE)
    return tmp_path / "D"


def test_a_linked_lock_is_refused_and_its_target_untouched(done):
    (done / ".lock").symlink_to("../outside")
    with pytest.raises(UnsafeFileError, match=r"\.lock is a symbolic link \(to \.\./outside\)"):
        ResultStore(done, CONFIG, experiment="figure-1a", tasks=["base"])
    assert (done.parent / "outside").read_text() == OUTSIDE


@pytest.mark.parametrize("name", ["figure-1a.png", "summary.md"])
def test_a_linked_figure_or_table_is_refused_and_its_target_untouched(done, name):
    (done / name).symlink_to("../outside")
    with pytest.raises(UnsafeFileError, match=f"{name} is a symbolic link"):
        if name.endswith(".png"):
            save_figure(Figure(), done / name)
        else:
            atomic_write_text(done / name, "# summary\n")
    assert (done.parent / "outside").read_text() == OUTSIDE
    assert (done / name).is_symlink()


def test_a_linked_records_directory_is_refused_and_the_others_records_untouched(tmp_path, done):
    other = ResultStore(tmp_path / "E", CONFIG, experiment="figure-1a", tasks=["base"])
    other.save("base", frame("base", offset=7))
    other.close()
    before = {p.name: p.read_bytes() for p in (tmp_path / "E" / "records").iterdir()}
    fresh = tmp_path / "F"
    fresh.mkdir()
    (fresh / "records").symlink_to(tmp_path / "E" / "records")
    with pytest.raises(UnsafeFileError, match="records is a symbolic link"):
        ResultStore(fresh, CONFIG, experiment="figure-1a", tasks=["base"])
    assert not (fresh / "manifest.json").exists()
    (fresh / "manifest.json").write_bytes((done / "manifest.json").read_bytes())
    with pytest.raises(UnsafeFileError, match="records is a symbolic link"):
        load_results(fresh)
    assert {p.name: p.read_bytes() for p in (tmp_path / "E" / "records").iterdir()} == before


def test_a_record_linked_to_dev_zero_is_refused_at_once_and_recomputed(done):
    record = done / "records" / "base.csv"
    record.unlink()
    record.symlink_to("/dev/zero")
    with pytest.raises(CorruptRecordError, match=r"base\.csv is a symbolic link \(to /dev/zero\)"):
        load_results(done)
    store = ResultStore(done, CONFIG, experiment="figure-1a", tasks=["base"])
    with pytest.warns(RecordWarning, match="symbolic link"):
        assert not store.has("base")
    store.save("base", frame("base"))  # the link itself is replaced, never written through
    store.close()
    assert not record.is_symlink() and len(load_results(done)) == 6


@pytest.mark.parametrize("name", ["records/base.csv", "records/base.csv.check", "manifest.json"])
def test_a_fifo_in_place_of_a_file_is_refused_not_waited_on(done, name):
    path = done / name
    path.unlink()
    os.mkfifo(path)
    with pytest.raises((CorruptRecordError, NotAResultDirectoryError), match="FIFO"):
        load_results(done)
    if name != "manifest.json":  # a resume recomputes it
        store = ResultStore(done, CONFIG, experiment="figure-1a", tasks=["base"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RecordWarning)
            assert not store.has("base")
        store.save("base", frame("base"))
        store.close()
        assert len(load_results(done)) == 6


def test_a_file_larger_than_allowed_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "big"
    with open(big, "wb") as fh:
        fh.truncate(1 << 40)  # a sparse terabyte: reading it would take hours and memory
    with pytest.raises(UnsafeFileError, match="1099511627776 bytes, more than the 1024"):
        read_bytes(big, limit=1024, what="manifest")


@pytest.mark.parametrize("name", ["records/base.csv", "records/base.csv.check", "manifest.json"])
def test_dev_zero_in_place_of_any_file_is_refused_within_a_memory_cap(done, name):
    """Under a 1 GiB address-space cap above what the process uses, the read is refused:
    read to its end, /dev/zero would end in a MemoryError."""
    path = done / name
    path.unlink()
    path.symlink_to("/dev/zero")
    code = textwrap.dedent(f"""
        import resource, sys
        from experiments.store import load_results
        with open("/proc/self/statm") as fh:
            used = int(fh.read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (used + 2**30, resource.RLIM_INFINITY))
        try:
            load_results({str(done)!r})
        except MemoryError:
            sys.exit("MemoryError: /dev/zero was read")
        except Exception as exc:
            print(type(exc).__name__, exc)
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "is a symbolic link (to /dev/zero)" in run.stdout


def test_the_check_file_is_read_before_the_record_and_bounds_it(done):
    """A record longer than its check says is refused by its size, unread."""
    record = done / "records" / "base.csv"
    check = json.loads((done / "records" / "base.csv.check").read_text())
    with open(record, "ab") as fh:
        fh.truncate(1 << 40)
    with pytest.raises(CorruptRecordError, match=f"1099511627776 bytes, its check says "
                       f"{check['bytes']}"):
        load_results(done)
