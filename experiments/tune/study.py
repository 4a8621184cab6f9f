"""Running a tuning study: :func:`tune` (checks, trials, resume) and :func:`confirm`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from experiments.aggregates import window_spec
from experiments.grids import point_config, point_label
from experiments.points import TUNE
from experiments.report import MEASURES, default_better, plot_results, report_results
from experiments.results import MOVED_RUNNERS, RESULTS, load_target, result_spec, run_result
from experiments.sweep import collect_records
from experiments.tune.journal import owner_id, reconcile, tied_study
from experiments.tune.objective import DIRECTIONS, Objective, objective_value
from experiments.tune.space import Param, parse_space, trial_point
from experiments.tune.summary import write_tune_report
from experiments.tune.trials import TuneConfig, run_trial, trial_name, trials_frame

__all__ = ["confirm", "tune"]


def tune(
    result: str,
    space,
    objective: str,
    trials: int,
    base=None,
    out: str | Path | None = None,
    direction: str | None = None,
    value: str = "steps",
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress=None,
    confirm_runs: int = 50,
    confirm_seed: int | None = None,
    sampler_seed: int = 0,
    report: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a tuning study of ``result`` until it has ``trials`` finished trials.

    Args:
        result: A name of :data:`experiments.results.RESULTS`.
        space: ``--space`` specs (see :func:`parse_space`) or :class:`Param` s.
        objective: The objective's text (see :class:`Objective`).
        trials: Finished trials wanted in all (a resumed study runs only the rest; a larger
            number extends it).
        base: The configuration each trial overrides (default: the result's shipped TOML).
        out: The study's directory (default ``results/tune-<result>``).
        direction: ``"maximize"`` or ``"minimize"`` (default: the result's, from
            :func:`experiments.report.default_better`).
        value: The measure.
        workers, backend, address: Where trials run (:func:`experiments.parallel.run_tasks`);
            ``workers`` trials are asked of Optuna at a time and run in parallel.
        progress: Progress output (default: only on a terminal); False for none.
        confirm_runs: Runs of the confirmation of the best trial on fresh seeds (0: none).
        confirm_seed: Root seed of the confirmation (default: the base seed + 1).
        sampler_seed: Root seed of the TPE sampler.
        report: Write ``tune.md``, ``trials.csv`` and the figures at the end.

    Returns:
        The trials (:func:`trials_frame`): number, state, value, parameters.

    Raises:
        ValueError: A bad space, objective, direction or trials (before anything runs).
        experiments.store.ConfigMismatchError: ``out`` holds another study.
    """
    from advice.validation import check_int
    from experiments.parallel import run_tasks
    from experiments.store import ResultStore

    spec = result_spec(result)
    cls, runner = spec.config, spec.target
    if base is None:
        base = spec.default_config()
    if not isinstance(base, cls):
        raise ValueError(f"base: {result} takes a {cls.__name__}; got {type(base).__name__}")
    trials = check_int("trials", trials, low=1)
    confirm_runs = check_int("confirm_runs", confirm_runs, low=0)
    if isinstance(space, str) or (isinstance(space, Sequence) and space
                                  and all(isinstance(s, str) for s in space)):
        space = parse_space(cls, space, base, result)
    space = tuple(space)
    if not space or not all(isinstance(p, Param) for p in space):
        raise ValueError("space: give at least one parameter (FIELD=LOW:HIGH, FIELD=A,B)")
    parsed = Objective.parse(objective)
    if direction is None:
        better = default_better({"experiment": result}, value)
        direction = "maximize" if better == "higher" else "minimize"
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'maximize' or 'minimize'; got {direction!r}")
    sampler_seed = check_int("sampler_seed", sampler_seed, low=0, high=2**64 - 1)
    _check_value(value)
    ends = []
    for p in space:  # the ends of every range and every choice make a valid config
        for end in p.choices if p.kind == "categorical" else (p.low, p.high):
            params = {q.name: (end if q is p else (q.choices[0] if q.kind == "categorical"
                                                    else q.low)) for q in space}
            ends.append(point_config(base, trial_point(cls, base, space, params)))
    _check_objective_variants(spec, parsed, [base, *ends])
    window = window_spec(parsed.window)
    if isinstance(window, tuple):  # first-N, last-N: no longer than any trial's runs
        n = abs(window[0]) if window[1] is None else window[1]
        for config in [base, *ends]:
            episodes = getattr(config, "episodes", None)
            if isinstance(episodes, int) and n > episodes:
                raise ValueError(f"objective: {parsed.window} takes {n} episodes of each run, "
                                 f"but a trial runs {episodes}; give at most "
                                 f"{parsed.window.split('-')[0]}-{episodes}, or overall or final")
    if confirm_runs:  # the confirmation's config, checked now rather than after every trial
        seed = base.seed + 1 if confirm_seed is None else confirm_seed
        for config in ends[:1] or [base]:
            try:
                point_config(config, (("runs", confirm_runs), ("seed", seed)))
            except ValueError as exc:
                raise ValueError(f"confirm: the confirmation (--confirm-runs {confirm_runs}, "
                                 f"--confirm-seed {seed}) is not a valid configuration: "
                                 f"{exc}") from None
    study = TuneConfig(result=result, base=base, space=space, objective=str(parsed),
                       direction=direction, value=value, sampler_seed=sampler_seed,
                       runner=runner)
    run_tasks(run_trial, study, [], lambda key, frame: None, workers=workers, backend=backend,
              address=address)  # checks backend, address, workers before the directory
    out = Path(out or f"results/tune-{result}")
    store = ResultStore(out, study, experiment=TUNE.experiment, renamed=MOVED_RUNNERS)
    from optuna.trial import TrialState

    optuna_study = tied_study(out, store, study, sampler_offset=len(
        list((out / "records").glob("trial-*.csv"))))
    reconcile(optuna_study, store, study)
    distributions = {p.name: p.distribution() for p in space}
    say = _printer(progress)
    owner = owner_id()
    rejected = 0
    while True:
        done = optuna_study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        running = optuna_study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        todo = trials - len(done) - len(running)
        if todo <= 0:
            break
        asked = []
        for _ in range(min(todo, workers or 1)):
            trial = optuna_study.ask(distributions)
            trial.set_user_attr("owner", owner)
            asked.append(trial)
        by_number = {t.number: t for t in asked}
        keys = []
        for t in asked:
            point = trial_point(cls, base, space, t.params)
            try:
                point_config(base, point)
            except ValueError as exc:
                t.set_user_attr("error", str(exc))
                optuna_study.tell(t, state=TrialState.FAIL)
                say(f"trial {t.number}: {exc}; failed")
                rejected += 1
                if rejected > trials:
                    raise ValueError(f"space: {rejected} trials drew a configuration the "
                                     f"result rejects, the last: {exc}") from None
                continue
            keys.append((t.number, *point))

        def finished(key, frame, by_number=by_number):
            number, *point = key
            trial = by_number[number]
            if store.verified(trial_name(number)) is not None:  # never overwritten
                raise RuntimeError(f"{out}: trial {number}'s record exists and verifies, but "
                                   "the journal asked for the trial again; re-run to resume")
            check = store.save(trial_name(number), frame,  # the record first: then Optuna
                               meta={"params": trial.params})
            config = point_config(base, tuple(point))
            v = objective_value(frame, parsed, result, config, direction, value,
                                study.fields())
            trial.set_user_attr("record", check["sha256"])  # ties the journal to the record
            optuna_study.tell(trial, v)
            say(f"trial {number}: {point_label(point)} -> {v:.6g}")

        run_tasks(run_trial, study, keys, finished, workers=workers, progress=False,
                  backend=backend, address=address)
    table = trials_frame(optuna_study)
    if report:
        best = _best(optuna_study)
        confirmed = None
        if best is not None and confirm_runs:
            confirmed = confirm(study, best.params, out / f"confirm-{trial_name(best.number)}",
                                runs=confirm_runs,
                                seed=(base.seed + 1 if confirm_seed is None else confirm_seed),
                                workers=workers, backend=backend, address=address,
                                progress=progress)
        write_tune_report(out, study, optuna_study, confirmed)
    return table


def _check_value(value) -> None:
    """Refuse a ``value`` that no record has: a measure, or a per-advisor column."""
    if not isinstance(value, str) or not (
            value in MEASURES or value.startswith(("shaping/", "followed/"))):
        raise ValueError(f"value: {value!r} is not a measure of the records; allowed: "
                         f"{', '.join(MEASURES)} (or a per-advisor shaping/NAME, followed/NAME)")


def _check_objective_variants(spec, objective: Objective, configs) -> None:
    """Refuse an objective naming a variant that none of ``configs`` runs (where the result
    can tell its variants: :meth:`experiments.results.ResultSpec.variant_labels`)."""
    known: dict[str, str] = {}
    for config in configs:
        known.update(spec.variant_labels(config))
    if not known:
        return
    names = {n.lower() for n in (*known, *known.values())}
    for name in objective.variants:
        variant = name.split("@")[0]
        if variant.lower() not in names:
            raise ValueError(f"objective: no variant {variant!r} in this study's configurations; "
                             f"variants: {', '.join(map(repr, known))}")


def _printer(progress):
    import sys

    quiet = progress is False or (progress is None and not sys.stdout.isatty())
    return (lambda text: None) if quiet else (lambda text: print(text, flush=True))


def _best(optuna_study):
    from optuna.trial import TrialState

    if not optuna_study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    return optuna_study.best_trial



def confirm(study: TuneConfig, params: dict, out: Path, runs: int, seed: int, workers=None,
            backend="local", address=None, progress=None) -> dict:
    """Run ``params`` again on fresh seeds with ``runs`` runs into ``out`` (resumable).

    Returns:
        ``{"config", "value", "out"}``: the configuration run, the objective on its records,
        the directory (which also gets ``advice report`` and ``advice plot``'s files).
    """
    import inspect

    spec = RESULTS.get(study.result)
    cls = spec.config if spec is not None else type(study.base)
    point = trial_point(cls, study.base, study.space, params)
    config = point_config(point_config(study.base, point), (("runs", runs), ("seed", seed)))
    own = spec is not None and study.runner in ("", spec.target)  # with its own report
    runner = spec.runner if own else load_target(study.runner)
    accepts = inspect.signature(runner).parameters
    where = {}
    if "workers" in accepts and workers is not None:
        where["workers"] = workers
    if "backend" in accepts:
        where.update(backend=backend, address=address)
    run_result(study.result, config, out=out, progress=progress,
               runner=None if own else study.runner, **where)
    frame = collect_records(out)
    value = objective_value(frame, study.objective, study.result, config, study.direction,
                            study.value)
    try:
        report_results(out, value=study.value)
        plot_results(out, value=study.value)
    except ValueError:  # records of another kind only: the runner's own files remain
        pass
    return {"config": config, "value": value, "out": out}
