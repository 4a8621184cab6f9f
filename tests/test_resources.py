"""The memory estimate and the environment checks, made before any work."""

from __future__ import annotations

import pytest

from experiments.grids import make_grid
from experiments.resources import (
    InsufficientMemoryError,
    check_environment,
    check_memory,
    estimate_memory,
    memory_limit,
)
from experiments.store import ResultStore
from experiments.studies.figure_1a import GridFigureConfig
from experiments.studies.multi_grid import MultiGridConfig
from experiments.studies.table_1 import CartPoleConfig
from experiments.sweep import SweepConfig


def test_the_estimate_counts_weights_and_records():
    need, what = estimate_memory(GridFigureConfig(runs=10, episodes=100, size=20,
                                                  variants=("base",)))
    weights = 10 * 400 * 4 * (24 + 32)  # runs x features x actions x bytes per slot
    rows = 10 * 100 * 1
    assert need == weights + 10 * 2048 + rows * 400
    assert "10 runs x 400 features x 4 actions" in what
    tiles = estimate_memory(CartPoleConfig(runs=1, variants=("base",), best_gammas=(0.8,)))[0]
    assert tiles >= 10 * 11 ** 2 * 2 * 56  # 10 tilings of 11 x 11, 2 actions
    agents = estimate_memory(MultiGridConfig(runs=10, n_agents=3, variants=("base",)))[0]
    assert agents > 2.9 * estimate_memory(GridFigureConfig(runs=10, variants=("base",)))[0]


def test_a_sweep_needs_its_largest_learner_and_all_its_records():
    base = GridFigureConfig(runs=4, episodes=10, variants=("base",))
    sweep = SweepConfig(result="figure-1a", base=base, grid=make_grid(
        GridFigureConfig, {"size": [10, 40]}))
    small = estimate_memory(GridFigureConfig(runs=4, episodes=10, size=10, variants=("base",)))
    large = estimate_memory(GridFigureConfig(runs=4, episodes=10, size=40, variants=("base",)))
    records = 4 * 10 * 400
    assert estimate_memory(sweep)[0] == large[0] + records
    assert small[0] < large[0]


def test_a_run_that_does_not_fit_is_refused_before_the_directory_is_made(tmp_path, monkeypatch):
    monkeypatch.setenv("ADVICE_MEMORY_LIMIT", "1M")
    assert memory_limit() == (2**20, "ADVICE_MEMORY_LIMIT")
    config = GridFigureConfig(runs=50, size=20)  # about 18 MiB
    with pytest.raises(InsufficientMemoryError, match=r"GridFigureConfig: this run needs about "
                       r"\d+\.\d MiB .*more than the 1\.0 MiB available \(ADVICE_MEMORY_LIMIT\)"):
        check_memory(config)
    with pytest.raises(MemoryError):
        ResultStore(tmp_path / "out", config, experiment="figure-1a")
    assert not (tmp_path / "out").exists()
    monkeypatch.delenv("ADVICE_MEMORY_LIMIT")
    assert check_memory(config) > 2**20  # fits the machine
    limit, where = memory_limit()
    assert limit is None or limit > 0 and "memory" in where


@pytest.mark.parametrize("name, value, words", [
    ("ADVICE_THREADS", "abc", "positive integer"), ("ADVICE_THREADS", "-2", "positive integer"),
    ("ADVICE_MEMORY_LIMIT", "12Q", "K, M, G or T"), ("ADVICE_LOCK_WAIT", "-1", "seconds"),
])
def test_bad_environment_variables_are_named(monkeypatch, name, value, words):
    monkeypatch.setenv(name, value)
    with pytest.raises(ValueError, match=rf"environment variable {name}.*{words}.*{value!r}"):
        check_environment()


def test_good_environment_variables_pass(monkeypatch):
    for name, value in (("ADVICE_THREADS", "2"), ("ADVICE_MEMORY_LIMIT", "2.5G"),
                        ("ADVICE_LOCK_WAIT", "inf")):
        monkeypatch.setenv(name, value)
    check_environment()
    assert memory_limit()[0] == int(2.5 * 2**30)


def test_the_estimate_is_the_configs_own_footprint():
    """The estimate reads a config's footprint(), no study's fields; a config without one
    needs nothing known."""
    from dataclasses import dataclass

    from experiments.resources import Footprint, grid_learner, tiled_learner

    @dataclass(frozen=True)
    class Own:
        size: int = 1000  # a field the estimate must not read

        def footprint(self):
            return Footprint(runs=2, episodes=10, learners=(tiled_learner(4, 3, 2), (5, 3)),
                             agents=3, advisors=2, tasks=4)

    need, what = estimate_memory(Own())
    weights = 2 * 3 * (4 * 4 ** 2) * 2 * (24 + 32 * 2)  # 64 tiles x 2 actions beat 5 x 3
    assert need == weights + 2 * 3 * 2048 + 2 * 3 * 10 * 4 * 400
    assert "2 runs x 3 agents x 64 features x 2 actions" in what
    assert estimate_memory(Own(), tasks=1)[0] == weights + 2 * 3 * 2048 + 2 * 3 * 10 * 400

    @dataclass(frozen=True)
    class Silent:
        runs: int = 10**6
        size: int = 1000

    assert estimate_memory(Silent()) == (0, "nothing known")
    assert grid_learner(20) == (400, 4) and tiled_learner(10, 10, 2, hash_size=99) == (99, 2)
