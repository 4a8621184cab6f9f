"""A tuning study's configuration and its trials: each trial a sweep's point, one record."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pandas as pd

from experiments.sweep import SweepConfig, run_point
from experiments.tune.space import Param

__all__ = ["TuneConfig", "run_trial", "trial_name", "trials_frame"]


@dataclass(frozen=True)
class TuneConfig:
    """A tuning study: one result, its base configuration, the space and the objective."""

    result: str
    """The result tuned, a name of :data:`experiments.results.RESULTS`."""
    base: Any
    """The result's configuration that every trial overrides."""
    space: tuple[Param, ...]
    """The parameters searched."""
    objective: str
    """The objective (see :class:`Objective`)."""
    direction: str
    """"maximize" or "minimize"."""
    value: str = "steps"
    """The measure the objective averages."""
    sampler_seed: int = 0
    """Root seed of Optuna's sampler (TPE)."""
    runner: str = ""
    """The runner as "module:function" (default: the result's own)."""

    @property
    def seed(self):
        """The base configuration's root seed (the manifest's ``root_seed``)."""
        return getattr(self.base, "seed", None)

    def fields(self) -> list[str]:
        """The config fields the space sets, in order."""
        return list(dict.fromkeys(f for p in self.space for f in p.fields))


def trial_name(number: int) -> str:
    """The record name of trial ``number``."""
    return f"trial-{number:04d}"


def run_trial(study: TuneConfig, number: int, *point) -> pd.DataFrame:
    """Run trial ``number`` at ``point``: the sweep's point with a leading ``trial`` column."""
    sweep = SweepConfig(result=study.result, base=study.base, grid=(), runner=study.runner)
    frame = run_point(sweep, *point)
    frame.insert(0, "trial", number)
    return frame


def trials_frame(optuna_study) -> pd.DataFrame:
    """One row per trial: ``number``, ``state``, ``value``, one column per parameter,
    ``seconds`` (its duration) and ``rerun_of`` (the killed trial it repeats, if any)."""
    rows = []
    for t in optuna_study.get_trials(deepcopy=False):
        seconds = (t.datetime_complete - t.datetime_start).total_seconds() \
            if t.datetime_complete and t.datetime_start else math.nan
        rows.append({"number": t.number, "state": t.state.name,
                     "value": math.nan if t.value is None else t.value, **t.params,
                     "seconds": seconds, "rerun_of": t.user_attrs.get("rerun_of")})
    table = pd.DataFrame(rows)
    if "rerun_of" in table:
        table["rerun_of"] = table["rerun_of"].astype("Int64")
    return table
