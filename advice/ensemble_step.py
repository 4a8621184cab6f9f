"""The ensemble's compiled step specialised for a set of plugins, generated once, cached on disk.

The ensemble's generic step (:mod:`advice.ensemble_kernels`) takes the plugins' kernels as
arguments, as the agent's (:mod:`advice.kernels`) does; this module does for it what
:mod:`advice.step_cache` does for the agent: it writes a small module whose entry points
(``run_episodes``, ``act_batch``, ``learn_batch``) pass the kernels in as globals, compiles
them with ``cache=True`` and names the file after a hash of every kernel's source (the
members' method, signal and potential kernels, the ensemble rule's, the features' and the
environment's), of the library's source and of the compiler's versions. It shares the step
cache's folder, file-name prefix, loader and source pieces (:func:`advice.step_cache.load_step`,
``header_source``, ``dispatch_source``), so ``advice cache info`` lists these steps and
``advice cache clear`` removes them.
"""

from __future__ import annotations

import types
from typing import Any

from advice import ensemble_kernels
from advice import step_cache as _cache
from advice.step_cache import Slot

__all__ = ["FORMAT", "specialised_ensemble_step"]

FORMAT = "advice-ensemble-step-v1"  # bump when the generated source's shape changes

def _source_text(key: str, n: int, has_env: bool, labels: list[str], cache: bool) -> str:
    lines = [
        *_cache.header_source(f"the ensemble step for one set of plugins ({FORMAT})", key,
                              labels, "from advice import ensemble_kernels as kernels"),
        "# Set as globals before the first call: signal_<i>, potential_<i>, bias_<i>, learn_<i>,",
        "# shaping_<i> of member i's advisor; rule_select of the ensemble rule;",
        "# feat_index and feat_covers; env_step and env_reset.",
        "",
        "",
        *_cache.dispatch_source(n),
        "",
    ]
    entries = [
        ("act_batch", ("feat_index", "feat_covers", "bias_of", "rule_select"), False),
        ("learn_batch", ("feat_index", "feat_covers", "bias_of", "learn_of", "shaping_of",
                         "rule_select"), False),
    ]
    if has_env:
        entries.insert(0, ("run_episodes", ("env_step", "env_reset", "feat_index",
                                            "feat_covers", "bias_of", "learn_of", "shaping_of",
                                            "rule_select"), True))
    lines += _cache.entry_points_source(ensemble_kernels, entries, cache)
    return "\n".join(lines)


def specialised_ensemble_step(
    slots: list[Slot], rule_select: Any, feat_index: Any, feat_covers: Any,
    env_step: Any = None, env_reset: Any = None,
) -> types.ModuleType:
    """The generated module of the ensemble step for these kernels: ``act_batch``,
    ``learn_batch`` and, with an environment, ``run_episodes`` (the arguments of
    :mod:`advice.ensemble_kernels`' functions after their kernels).

    Args:
        slots: One :class:`advice.step_cache.Slot` per member (its advisor's kernels).
        rule_select: The ensemble rule's kernel (``EnsembleRule.select``).
        feat_index, feat_covers: The feature map's kernels.
        env_step, env_reset: The environment's kernels, or None for the Python API's step.
    """
    if not slots:
        raise ValueError("specialised_ensemble_step needs at least one member slot")
    kernels = {"feat_index": feat_index, "feat_covers": feat_covers, "rule_select": rule_select}
    if env_step is not None:
        kernels.update(env_step=env_step, env_reset=env_reset)
    has_env = env_step is not None

    def source(key, labels, cache):
        return _source_text(key, len(slots), has_env, labels, cache)

    return _cache.load_step(kernels, slots, source, salt=f"{FORMAT}\n",
                            inline=("rule_select",),  # called per step
                            in_memory="compiling the ensemble step in memory")
