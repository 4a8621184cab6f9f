"""Tuning studies on Optuna: any config fields of any result, one record per trial, resumable.

A study takes a result of :data:`experiments.results.RESULTS`, a base configuration, a *search
space* (config fields with a range or a list of choices) and an *objective* computed from a
trial's records. Each trial is one point of the space run exactly as a sweep runs a point
(:func:`experiments.sweep.run_point`, through :func:`experiments.parallel.run_tasks` on any
backend), and its records are saved as one record of a :class:`experiments.store.ResultStore`
(``records/trial-NNNN.csv``) before Optuna is told its value. The Optuna study itself lives in
a journal file in the result directory (``study.journal``, Optuna's ``JournalFileBackend``: an
append-only log several processes can share). So a killed study resumes where it stopped:
finished trials are kept as they are, a trial whose record was saved but not yet told is told
from its record, and a trial that was running is marked failed and run again with the same
parameters.

Space (``--space``, :func:`parse_space`)::

    FIELD=LOW:HIGH          a float or int field in [LOW, HIGH]
    FIELD=LOW:HIGH:log      the same, sampled on a log scale
    FIELD=A,B,C             choices, parsed by the field's type (true/false, a+b for a tuple)
    F1,F2=LOW:HIGH          one parameter setting several fields (a tuple field: every item)

A tuple-of-numbers field alone with a range (``best_gammas=0.3:0.999``) gets one parameter per
item (``best_gammas[0]``, ...), as long as its base value.

Objective (``--objective``, :class:`Objective`), on each run's mean ``value`` over a window
(``overall``, ``final`` = the last 10 %, ``first-N``, ``last-N``), averaged over runs:

    WINDOW:A                the score of variant A (its id, like dynamic-pb-vf, or label)
    gap:WINDOW:A,B          A's score minus B's
    margin:WINDOW:A         A's score minus the best other variant's, in the worst of the
                            comparison groups (Table 1's two columns for table-1; otherwise
                            the conditions such as γ), so > 0 (maximising) means A is best
                            everywhere

``A@gamma=0.8`` picks A's rows at one condition where A runs under several. The direction
(``maximize``/``minimize``) defaults to the result's: more steps are better on the cart-pole,
fewer on the grid (:func:`experiments.report.default_better`).

Every trial runs on the base configuration's seeds (common random numbers, so trials differ
only by their parameters); the best trial is then **confirmed on fresh seeds** (``seed`` + 1 by
default) with ``confirm_runs`` runs (50), in ``confirm-trial-NNNN/`` (the best trial's number), a
result directory of its own with its report, figures and aggregates.
"""

from experiments.tune.journal import MAX_JOURNAL, open_study
from experiments.tune.objective import DIRECTIONS, Objective, objective_value
from experiments.tune.space import Param, parse_space, trial_point
from experiments.tune.study import confirm, tune
from experiments.tune.summary import write_tune_report
from experiments.tune.trials import TuneConfig, run_trial, trial_name, trials_frame

__all__ = [
    "DIRECTIONS",
    "MAX_JOURNAL",
    "Objective",
    "Param",
    "TuneConfig",
    "confirm",
    "objective_value",
    "open_study",
    "parse_space",
    "run_trial",
    "trial_name",
    "trial_point",
    "trials_frame",
    "tune",
    "write_tune_report",
]
