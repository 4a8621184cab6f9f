"""advice.stashed: a tuple read at a run-time index through memory gives its entries."""

from typing import NamedTuple

import numpy as np
from numba import njit

from advice.stashed import stash, stash_copies, stash_put, stashed_at


class Entry(NamedTuple):
    scale: float
    values: np.ndarray


@njit
def _read(entries, k, i):
    where = stash(entries)
    entry = stashed_at(where, k)
    return entry.scale * entry.values[i]


@njit
def _copies(entries, n):
    where = stash(entries)
    out = stash_copies(stashed_at(where, 0).values, where)  # every entry: entry 0's array
    for k in range(1, n):
        stash_put(out, k, stashed_at(where, k).values)
    total = 0.0
    for k in range(len(entries)):
        total += stashed_at(out, k)[k]
    return total


def test_each_entry_is_read_at_its_run_time_index():
    entries = tuple(Entry(float(k + 1), np.arange(3.0) + 10 * k) for k in range(4))
    for k in range(4):
        for i in range(3):
            assert _read(entries, k, i) == (k + 1) * (10 * k + i)


def test_copies_are_replaced_entry_by_entry():
    entries = tuple(Entry(1.0, np.arange(4.0) + 10 * k) for k in range(4))
    assert _copies(entries, 4) == sum(10 * k + k for k in range(4))
    assert _copies(entries, 2) == 0.0 + 11.0 + 2.0 + 3.0  # entries 2, 3 still entry 0's
