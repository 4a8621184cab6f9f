"""The Optuna study of a tuning directory, on its journal file, tied to the trial records.

The journal (``study.journal``, Optuna's ``JournalFileBackend``) is an append-only log several
processes can share. :func:`tied_study` opens it and checks it against the verified trial
records beside it (rebuilding it from them if they disagree); :func:`reconcile` settles the
trials a killed driver left running.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import numpy as np

from experiments.files import check_no_links, read_bytes
from experiments.grids import point_config
from experiments.results import RESULTS, result_spec
from experiments.tune.objective import objective_value
from experiments.tune.space import trial_point
from experiments.tune.trials import TuneConfig, trial_name

__all__ = ["MAX_JOURNAL", "open_study", "owner_id", "reconcile", "tied_study"]

_JOURNAL = "study.journal"
#: Largest tuning journal read (bytes; a trial takes about a kilobyte).
MAX_JOURNAL = 2**30


def owner_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(owner: str | None) -> bool:
    """Whether the driver ``host:pid`` that owns a running trial still runs (here)."""
    if not owner:
        return False
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname():
        return True  # another machine's driver: settled when that machine resumes
    if not pid.isdigit() or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _repair_journal(path: Path) -> str | None:
    """Cut a partial last line (a driver killed while appending) off the journal; what is
    wrong with the rest (a line that is not JSON), or None.

    Raises:
        experiments.files.UnsafeFileError: The journal is a link, not a regular file, or
            larger than :data:`MAX_JOURNAL`.
    """
    check_no_links(path, path.parent)
    if not os.path.lexists(path):
        return None
    data = read_bytes(path, MAX_JOURNAL, what="tuning journal")
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)
        data = data[:data.rfind(b"\n") + 1]
    for k, line in enumerate(data.splitlines(), 1):
        try:
            if line.strip():
                json.loads(line)
        except ValueError as exc:
            return f"its line {k} is not JSON ({exc})"
    return None


def _trial_records(store) -> dict[int, dict]:
    """Trial number -> the check of its verified record, for every ``trial-NNNN.csv``."""
    out = {}
    for record in sorted((store.root / "records").glob("trial-*.csv")):
        number = record.stem.removeprefix("trial-")
        if number.isdigit():
            info = store.verified(trial_name(int(number)))
            if info is not None:
                out[int(number)] = info
    return out


def _disagreement(optuna_study, records: dict, store, study: TuneConfig) -> str | None:
    """Why the journal's trials are not the records' (None if they agree).

    A finished trial of the journal must have its verified record, the one it was told (its
    ``record`` attribute: the record's sha256; journals without it: the same objective
    value), and every verified record must be a finished or still running trial of the
    journal with the record's parameters.
    """
    from optuna.trial import TrialState

    if optuna_study.direction.name.lower() != study.direction:
        return f"it is a study to {optuna_study.direction.name.lower()}, this one to " \
               f"{study.direction}"
    trials = {t.number: t for t in optuna_study.get_trials(deepcopy=False)}
    for number, t in sorted(trials.items()):
        info = records.get(number)
        if t.state == TrialState.COMPLETE:
            if info is None:
                return (f"its trial {number} finished, but {trial_name(number)}.csv is missing "
                        "or does not verify")
            told = t.user_attrs.get("record")
            if told is not None and told != info["sha256"]:
                return f"its trial {number} was told another record than {trial_name(number)}.csv"
            if told is None and t.value != _value_of(store, study, number, t.params):
                return (f"its trial {number} has the value {t.value!r}, its record "
                        f"{trial_name(number)}.csv another")
    for number, info in sorted(records.items()):
        t = trials.get(number)
        if t is None or t.state not in (TrialState.COMPLETE, TrialState.RUNNING):
            state = "no" if t is None else f"a {t.state.name.lower()}"
            return (f"it has {state} trial {number}, whose record {trial_name(number)}.csv "
                    "verifies (a journal deleted, emptied, truncated or copied in?)")
        params = (info.get("meta") or {}).get("params")
        if params is not None and params != t.params:
            return (f"its trial {number} has other parameters than its record "
                    f"{trial_name(number)}.csv")
    return None


def tied_study(out: Path, store, study: TuneConfig, sampler_offset: int):
    """The Optuna study of ``out``, its journal tied to the records beside it.

    A journal that disagrees with the verified trial records (another study's copied in;
    deleted, emptied or truncated; a line that is not JSON) is set aside
    (``study.journal.disagreed-N``) and rebuilt from the records, with a
    :class:`experiments.store.RecordWarning` naming it; the records are never overwritten.

    Raises:
        ValueError: It disagrees and the records, written before they carried their
            parameters, cannot rebuild it.
    """
    path = out / _JOURNAL
    problem = _repair_journal(path)
    records = _trial_records(store)
    if problem is None:
        try:
            optuna_study = open_study(out, study, sampler_offset)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            problem = f"Optuna cannot read it ({type(exc).__name__}: {exc})"
        else:
            problem = _disagreement(optuna_study, records, store, study)
            if problem is None:
                return optuna_study
    return _rebuilt_study(out, store, study, sampler_offset, records, problem)


def _rebuilt_study(out: Path, store, study: TuneConfig, sampler_offset: int, records: dict,
                   problem: str):
    """A new journal at ``out`` holding the verified trial records (see :func:`_tied_study`)."""
    import warnings

    import optuna
    from optuna.trial import TrialState

    from experiments.store import RecordWarning

    path = out / _JOURNAL
    if any("params" not in (info.get("meta") or {}) for info in records.values()):
        raise ValueError(
            f"{path} disagrees with the trial records beside it: {problem}; the records were "
            "written before they carried their parameters, so the journal cannot be rebuilt "
            "from them: restore the study's own journal, or use another output directory")
    k = 1
    while os.path.lexists(path.with_name(f"{_JOURNAL}.disagreed-{k}")):
        k += 1
    aside = path.with_name(f"{_JOURNAL}.disagreed-{k}")
    if os.path.lexists(path):
        os.replace(path, aside)
    optuna_study = open_study(out, study, sampler_offset)
    distributions = {p.name: p.distribution() for p in study.space}
    for number in range(max(records) + 1 if records else 0):
        info = records.get(number)
        if info is None:  # a trial that failed or never finished keeps its number
            optuna_study.add_trial(optuna.trial.create_trial(
                state=TrialState.FAIL, user_attrs={"rebuilt": True}))
            continue
        params = info["meta"]["params"]
        optuna_study.add_trial(optuna.trial.create_trial(
            params=params, distributions=distributions,
            value=_value_of(store, study, number, params),
            user_attrs={"record": info["sha256"], "rebuilt": True}))
    kept = f"; the old one is kept as {aside.name}" if aside.exists() else ""
    warnings.warn(f"{path} disagreed with the trial records beside it ({problem}): it was "
                  f"rebuilt from the {len(records)} verified trial records{kept}",
                  RecordWarning, stacklevel=3)
    return optuna_study


def open_study(out: Path, study: TuneConfig, sampler_offset: int = 0):
    """The Optuna study of ``out`` (created if new), on its journal file."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    path = out / _JOURNAL
    lock = JournalFileSymlinkLock(str(path), grace_period=10)
    storage = JournalStorage(JournalFileBackend(str(path), lock_obj=lock))
    # A sampler seeded by the trials so far: a resumed study does not repeat its first draws.
    seed = np.random.SeedSequence(study.sampler_seed, spawn_key=(sampler_offset,))
    sampler = optuna.samplers.TPESampler(seed=int(seed.generate_state(1)[0]),
                                         constant_liar=True)
    return optuna.create_study(study_name="advice-tune", storage=storage, sampler=sampler,
                               direction=study.direction, load_if_exists=True)


def _value_of(store, study: TuneConfig, number: int, params: dict) -> float:
    cls = result_spec(study.result).config if study.result in RESULTS else type(study.base)
    config = point_config(study.base, trial_point(cls, study.base, study.space, params))
    return objective_value(store.load(trial_name(number)), study.objective, study.result,
                           config, study.direction, study.value, study.fields())


def reconcile(optuna_study, store, study: TuneConfig) -> list[int]:
    """Settle trials a killed driver left running; the numbers re-enqueued."""
    from optuna.trial import TrialState

    requeued = []
    for t in optuna_study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if _alive(t.user_attrs.get("owner")):
            continue  # another driver's, still running
        if store.has(trial_name(t.number)):  # saved, killed before Optuna heard
            optuna_study.tell(t.number, _value_of(store, study, t.number, t.params))
            continue
        optuna_study.tell(t.number, state=TrialState.FAIL)
        optuna_study.enqueue_trial(t.params, user_attrs={"rerun_of": t.number})
        requeued.append(t.number)
    return requeued
