"""Experiments of the paper: configurations, runners, result store, statistics, plots, CLI.

The paper's studies are in :mod:`experiments.studies` (one module per result), the registry
of results in :mod:`experiments.results`, the benchmarks in :mod:`experiments.benchmarks`,
and the platform beside them (``docs/architecture.md`` maps every module). Public API (see
each module):

* configs: :class:`GridFigureConfig`, :class:`CartPoleConfig`, :func:`load_toml`,
  :func:`from_dict`;
* runners: :func:`reproduce_figure_1a`, :func:`reproduce_table_1`, :func:`sweep_gamma`,
  :func:`run_sensitivity`, :func:`reproduce_counterexample`, :func:`reproduce_invariance_grid`,
  :func:`reproduce_multi_grid`, :func:`reproduce_multi_cart_pole`,
  :func:`reproduce_preferences`, :func:`reproduce_nu_sweep`, :func:`reproduce_combining`;
* results: :data:`RESULTS` (:class:`ResultSpec`), :class:`ResultStore`, :func:`load_results`,
  :func:`summary_table`, :func:`paired_tests`, :func:`trend_test`, :func:`learning_curves`,
  :func:`plot_learning_curves`;
* sweeps and reports: :func:`run_sweep`, :class:`SweepConfig`, :func:`report_results`,
  :func:`plot_results`, :func:`plot_points`;
* aggregates (Agarwal et al. 2021): :func:`run_scores`, :func:`interval_estimates` (IQM and
  mean, stratified bootstrap), :func:`probability_of_improvement`,
  :func:`performance_profiles`, :func:`effect_sizes`, :func:`aggregate_results` (of a result
  directory), :func:`plot_profiles`, :func:`plot_improvement`, :func:`plot_distribution`,
  :func:`to_latex`;
* tuning (Optuna): :func:`tune`, :class:`TuneConfig`, :func:`objective_value`.
"""

import importlib
import sys
import types

#: Each public name and the module it is imported from when first asked for.
_EXPORTS = {
    "CartPoleConfig": "experiments.studies.table_1",
    "CombiningConfig": "experiments.studies.combining",
    "CounterexampleConfig": "experiments.studies.counterexample",
    "GridFigureConfig": "experiments.studies.figure_1a",
    "GridInvarianceConfig": "experiments.studies.invariance_grid",
    "MultiCartPoleConfig": "experiments.studies.multi_cart_pole",
    "MultiGridConfig": "experiments.studies.multi_grid",
    "PreferenceConfig": "experiments.studies.preferences",
    "RESULTS": "experiments.results",
    "ResultSpec": "experiments.results",
    "ResultStore": "experiments.store",
    "SparseAdviceConfig": "experiments.studies.nu_sweep",
    "SweepConfig": "experiments.sweep",
    "TuneConfig": "experiments.tune",
    "aggregate_results": "experiments.report",
    "effect_sizes": "experiments.aggregates",
    "from_dict": "experiments.config",
    "interval_estimates": "experiments.aggregates",
    "learning_curves": "experiments.statistics",
    "load_results": "experiments.store",
    "load_toml": "experiments.config",
    "objective_value": "experiments.tune",
    "paired_tests": "experiments.statistics",
    "performance_profiles": "experiments.aggregates",
    "plot_distribution": "experiments.plots",
    "plot_improvement": "experiments.plots",
    "plot_learning_curves": "experiments.plots",
    "plot_points": "experiments.plots",
    "plot_profiles": "experiments.plots",
    "plot_results": "experiments.report",
    "probability_of_improvement": "experiments.aggregates",
    "report_results": "experiments.report",
    "reproduce_combining": "experiments.studies.combining",
    "reproduce_counterexample": "experiments.studies.counterexample",
    "reproduce_figure_1a": "experiments.studies.figure_1a",
    "reproduce_invariance_grid": "experiments.studies.invariance_grid",
    "reproduce_multi_cart_pole": "experiments.studies.multi_cart_pole",
    "reproduce_multi_grid": "experiments.studies.multi_grid",
    "reproduce_nu_sweep": "experiments.studies.nu_sweep",
    "reproduce_preferences": "experiments.studies.preferences",
    "reproduce_table_1": "experiments.studies.table_1",
    "run_scores": "experiments.aggregates",
    "run_sensitivity": "experiments.studies.sensitivity",
    "run_sweep": "experiments.sweep",
    "summary_table": "experiments.statistics",
    "sweep_gamma": "experiments.studies.gamma_sweep",
    "to_latex": "experiments.latex",
    "trend_test": "experiments.statistics",
    "tune": "experiments.tune",
}


class _Package(types.ModuleType):
    """The package, whose public names are imported on first use (``import experiments`` and
    ``experiments.cli`` import no study, numba or pandas: the command line starts in a few
    milliseconds, so Ctrl-C from its first instant reaches its handler)."""

    def __getattr__(self, name: str):
        module = _EXPORTS.get(name)
        if module is None:
            raise AttributeError(f"module 'experiments' has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        super().__setattr__(name, value)
        return value

    def __setattr__(self, name: str, value) -> None:
        # Importing the submodule experiments.tune binds it here; the package's ``tune`` is
        # the function, as when the package imported every name at once.
        if (name in _EXPORTS and isinstance(value, types.ModuleType)
                and value.__name__ == f"{__name__}.{name}"):
            value = getattr(value, name)
        super().__setattr__(name, value)

    def __dir__(self):
        return sorted({*super().__dir__(), *_EXPORTS})


sys.modules[__name__].__class__ = _Package

__all__ = [
    "RESULTS",
    "CartPoleConfig",
    "CombiningConfig",
    "CounterexampleConfig",
    "GridFigureConfig",
    "GridInvarianceConfig",
    "MultiCartPoleConfig",
    "MultiGridConfig",
    "PreferenceConfig",
    "ResultSpec",
    "ResultStore",
    "SparseAdviceConfig",
    "SweepConfig",
    "TuneConfig",
    "aggregate_results",
    "effect_sizes",
    "from_dict",
    "interval_estimates",
    "learning_curves",
    "load_results",
    "load_toml",
    "objective_value",
    "paired_tests",
    "performance_profiles",
    "plot_distribution",
    "plot_improvement",
    "plot_learning_curves",
    "plot_points",
    "plot_profiles",
    "plot_results",
    "probability_of_improvement",
    "report_results",
    "reproduce_combining",
    "reproduce_counterexample",
    "reproduce_figure_1a",
    "reproduce_invariance_grid",
    "reproduce_multi_cart_pole",
    "reproduce_multi_grid",
    "reproduce_nu_sweep",
    "reproduce_preferences",
    "reproduce_table_1",
    "run_scores",
    "run_sensitivity",
    "run_sweep",
    "summary_table",
    "sweep_gamma",
    "to_latex",
    "trend_test",
    "tune",
]
