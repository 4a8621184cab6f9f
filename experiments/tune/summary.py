"""A tuning study's own files: ``tune.md``, ``trials.csv``, ``best.json`` and its figures."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pandas as pd

from experiments.plots import plot_importance, plot_tuning_history
from experiments.store import atomic_write_text
from experiments.tables import to_markdown
from experiments.tune.objective import Objective
from experiments.tune.space import describe_param
from experiments.tune.trials import TuneConfig, trials_frame

__all__ = ["write_tune_report"]


def write_tune_report(out: Path, study: TuneConfig, optuna_study, confirmed: dict | None) -> str:
    """Write ``tune.md``, ``trials.csv``, ``best.json``, ``tune-history.png`` and
    ``tune-importance.png``."""
    table = trials_frame(optuna_study)
    atomic_write_text(out / "trials.csv", table.to_csv(index=False))
    objective = Objective.parse(study.objective)
    complete = table[table.state == "COMPLETE"]
    parts = [f"# Tuning study of {study.result}: {objective.describe(study.value)}", "",
             f"Direction: {study.direction}. Objective `{study.objective}`. "
             f"{len(complete)} trials finished, {int((table.state == 'FAIL').sum())} failed "
             "(a failed trial killed while running is run again with the same parameters).", "",
             "Space: " + "; ".join(describe_param(p) for p in study.space), "",
             "Base configuration: " + ", ".join(
                 f"{k} = {v}" for k, v in dataclasses.asdict(study.base).items()), ""]
    importances = {}
    if len(complete):
        best = optuna_study.best_trial
        parts += [f"## Best trial: {best.number}, objective {best.value:.6g}", "",
                  "Parameters: " + ", ".join(f"{k} = {_show(v)}" for k, v in best.params.items()),
                  ""]
        ascending = study.direction == "minimize"
        top = complete.sort_values("value", ascending=ascending, kind="stable").head(10)
        shown = top.drop(columns=["state", "rerun_of"]).copy()
        shown["value"] = shown["value"].map(lambda x: f"{x:.6g}")
        shown["seconds"] = shown["seconds"].map(lambda x: f"{x:.1f}")
        for c in shown.columns:
            if pd.api.types.is_float_dtype(shown[c]):
                shown[c] = shown[c].map(lambda x: f"{x:.4g}")
        parts += [f"## The {len(top)} best trials", "", to_markdown(shown, index=False), ""]
        importances = _importances(optuna_study)
        if importances:
            parts += ["## Parameter importances (PED-ANOVA, Optuna)", "",
                      to_markdown(pd.DataFrame({"parameter": list(importances),
                                                "importance": [f"{v:.3f}" for v in
                                                               importances.values()]}),
                                  index=False), ""]
        else:
            parts += ["(Parameter importances need more finished trials.)", ""]
    if confirmed is not None:
        rel = Path(confirmed["out"]).name
        parts += [f"## Confirmation on fresh seeds ({confirmed['config'].runs} runs, seed "
                  f"{confirmed['config'].seed})", "",
                  f"Objective {confirmed['value']:.6g} (in the search: "
                  f"{optuna_study.best_value:.6g}). Its report, tests and aggregates: "
                  f"[{rel}/report.md]({rel}/report.md).", ""]
    figures = [out / "tune-history.png"]
    plot_tuning_history(table, path=figures[0], direction=study.direction,
                        title=f"Tuning {study.result}: {study.objective}")
    parts += ["![optimisation history](tune-history.png)", ""]
    if importances:
        plot_importance(importances, path=out / "tune-importance.png",
                        title=f"Tuning {study.result}: parameter importances")
        parts += ["![parameter importances](tune-importance.png)", ""]
    text = "\n".join(parts)
    atomic_write_text(out / "tune.md", text)
    atomic_write_text(out / "best.json", json.dumps(
        {"number": optuna_study.best_trial.number, "value": optuna_study.best_value,
         "params": optuna_study.best_params,
         "confirmed": None if confirmed is None else confirmed["value"]}, indent=1)
        if len(complete) else "{}")
    return text


def _importances(optuna_study) -> dict:
    import warnings

    import optuna
    from optuna.importance import PedAnovaImportanceEvaluator

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return optuna.importance.get_param_importances(
                optuna_study, evaluator=PedAnovaImportanceEvaluator())
    except (ValueError, RuntimeError, ZeroDivisionError):
        return {}


def _show(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)

