"""Scratch for loops compiled without reference counts: zeroed, and freed exactly once."""

import numpy as np
import pytest
from numba import njit
from numba.core.runtime import _nrt_python, rtsys

from advice import step_cache
from advice.scratch import release, zeros_floats, zeros_ints
from envs.grid_world import grid_step


def _sum_squares(n):
    floats = zeros_floats(n)
    ints = zeros_ints(n)
    untouched = 0.0
    for i in range(n):
        untouched += floats[i] + ints[i]
    for i in range(n):
        floats[i] = 0.5 * i
        ints[i] = i
    total = 0.0
    for i in range(n):
        total += floats[i] * ints[i]
    release(floats)
    release(ints)
    return untouched, total


uncounted = njit(_nrt=False)(_sum_squares)
counted = njit(_sum_squares)


@pytest.fixture
def stats():
    was = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    yield rtsys.get_allocation_stats
    if not was:
        _nrt_python.memsys_disable_stats()


@pytest.mark.parametrize("fn", [uncounted, counted], ids=["uncounted", "counted"])
def test_scratch_is_zeroed_and_every_allocation_is_freed(fn, stats):
    fn(3)  # compiled before counting
    before = stats()
    for n in (1, 7, 100):
        untouched, total = fn(n)
        assert untouched == 0.0
        assert total == sum(0.5 * i * i for i in range(n))
    after = stats()
    assert after.mi_alloc - before.mi_alloc == 6  # two vectors a call
    assert after.mi_free - before.mi_free == 6


@njit
def _kept(n):
    return zeros_floats(n)


def test_a_counted_caller_owns_the_vector():
    a = _kept(4)
    assert a.dtype == np.float64 and a.flags.c_contiguous and a.tolist() == [0.0] * 4


def test_only_the_distributions_own_kernels_are_compiled_without_reference_counts():
    from advice.combinations import SUM
    from advice.learners import SARSA

    assert step_cache.own_kernel(SUM.shaping) and step_cache.own_kernel(SARSA.update)
    assert step_cache.own_kernel(grid_step)
    assert not step_cache.own_kernel(counted)  # a kernel of this test module: counted


def test_the_generic_loop_frees_its_scratch(stats):
    """The generic step's loop counts no references: what it allocates, it frees, in the
    compiled loop and in the Python API's calls alike."""
    from advice import Advisor, SarsaAgent, one_hot
    from envs import GridWorldEnv

    env = GridWorldEnv(size=4, max_steps=30)
    agent = SarsaAgent(4, one_hot((4, 4)), [Advisor("dynamic-pb-vf", signal="grid/down-v0")],
                       runs=3, seed=2, threads=1, jit="generic")
    states = np.zeros((3, 2))
    agent.run(env, 1, progress=False)
    agent.learn(states, agent.act(states), np.zeros(3), states, np.zeros(3, dtype=bool))
    before = stats()
    agent.run(env, 2, progress=False)
    agent.learn(states, agent.act(states), np.zeros(3), states, np.zeros(3, dtype=bool))
    after = stats()
    assert after.mi_alloc - before.mi_alloc >= 2 * 3 + 2 * 2  # run: 2 a run; act, learn: 2
    assert after.mi_alloc - before.mi_alloc == after.mi_free - before.mi_free
