"""The study of a [tune] sweep: its storage, its sampler, and the study lock.

The study is an Optuna study named after the sweep, in `results/<name>/study.journal`
(Optuna's JournalFileBackend: an append-only log guarded by a symlink lock, which works on
NFS and the other shared file systems of clusters, where SQLite's locking does not) or in
the RDB that [tune] storage names. Every worker opens it (load_study) with its own seeded
sampler (make_sampler, worker_seed).

The sections that change what counts (ask with the check of the budget, the continuation
of an interrupted trial: launcher.tune.worker; the recovery: launcher.tune.book) hold a
lock, `results/<name>/.tune.lock` (study_lock: Optuna's JournalFileSymlinkLock: NFS-safe;
one left by a killed process is broken after LOCK_GRACE_S), so concurrent workers neither
overshoot the trials nor retry a trial twice.
"""

from __future__ import annotations

import contextlib
import functools
import json
import warnings
import zlib
from pathlib import Path
from typing import Iterator

from agents import schema

from ..fields import SweepError
from ..results import damaged_path
from ..sweepfile import Sweep
from ..tunespec import JOURNAL, TuneSpec

STUDY_JOURNAL = "study.journal"
LOCK = ".tune"  # the symlink lock is LOCK + ".lock"
LOCK_GRACE_S = 60


def quiet_optuna() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def spec_of(sweep: Sweep) -> TuneSpec:
    if sweep.tune is None:
        raise SweepError(f"{sweep.file}: no [tune] section: a grid sweep runs with `sweep run {sweep.file}`")
    return sweep.tune


# ----------------------------------------------------------------------------- storage, sampler
def storage_label(sweep: Sweep, folder: Path) -> str:
    spec = spec_of(sweep)
    return str(folder / STUDY_JOURNAL) if spec.storage == JOURNAL else _hide_password(spec.storage)


def _hide_password(url: str) -> str:
    head, sep, tail = url.partition("://")
    if "@" in tail and ":" in tail.split("@", 1)[0]:
        user = tail.split("@", 1)[0].split(":", 1)[0]
        return f"{head}{sep}{user}:***@{tail.split('@', 1)[1]}"
    return url


def open_storage(sweep: Sweep, folder: Path, create: bool = True):
    """The study's storage; None where create is False and there is no study yet."""
    spec = spec_of(sweep)
    if spec.storage == JOURNAL:
        path = folder / STUDY_JOURNAL
        if not create and not path.exists():
            return None
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        folder.mkdir(parents=True, exist_ok=True)
        if create:  # a writer: no append may follow a torn record
            repaired = repair_journal(path)
            if repaired:
                print(repaired, flush=True)
        try:
            return JournalStorage(JournalFileBackend(str(path)))
        except (ValueError, OSError) as e:
            raise SweepError(f"{path}: cannot read the study journal ({e})") from None
    try:
        from optuna.storages import RDBStorage

        return RDBStorage(spec.storage, skip_compatibility_check=False)
    except ImportError as e:
        raise SweepError(
            f"{sweep.file}: tune.storage = {_hide_password(spec.storage)!r}: an RDB storage needs "
            f"{e.name or 'sqlalchemy'} and the database's driver (not installed)"
        ) from None
    except Exception as e:  # sqlalchemy's errors: a bad URL, no server
        raise SweepError(
            f"{sweep.file}: tune.storage = {_hide_password(spec.storage)!r}: cannot open it "
            f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
        ) from None


def intact_records(data: bytes) -> int:
    """The length of the longest prefix of a journal's bytes made of whole records: lines that
    end with a newline and parse as JSON, as Optuna's JournalFileBackend writes them."""
    end = 0
    for line in data.splitlines(keepends=True):
        if not line.endswith(b"\n"):
            break
        try:
            json.loads(line)
        except ValueError:
            break
        end += len(line)
    return end


def repair_journal(path: Path) -> str | None:
    """Before a process appends to a study journal: where its end is torn (a worker killed or a
    disk filled mid-append) or a record does not parse, a copy of it as it is goes to
    _damaged/study.journal-<UTC time>, and the journal keeps its intact records before the first
    bad one. Optuna skips a torn last line on read but its next append glues a record onto it,
    after which the journal no longer reads (optuna/optuna#5138). A trial whose last record was
    lost is RUNNING without its worker then: the recovery (launcher.tune.book) retries it, and its
    finished runs give it its value again without training. Held under the journal's own lock,
    the one Optuna's appends take. Returns the line that says what was done, or None."""
    from optuna.storages.journal import JournalFileSymlinkLock

    if not path.is_file():
        return None
    lock = JournalFileSymlinkLock(str(path), grace_period=LOCK_GRACE_S)
    lock.acquire()
    try:
        data = path.read_bytes()
        keep = intact_records(data)
        if keep == len(data):
            return None
        aside = damaged_path(path.parent, path.name)
        aside.parent.mkdir(parents=True, exist_ok=True)
        schema.atomic_write_bytes(aside, data)  # a copy first: the journal is never missing
        schema.atomic_write_bytes(path, data[:keep])
    finally:
        try:
            lock.release()
        except RuntimeError:  # broken by another process after the grace period
            pass
    torn, records = data[keep:], data[:keep].count(b"\n")
    what = "its last record is torn" if b"\n" not in torn.rstrip(b"\n") else "a record does not parse"
    return (
        f"{path}: {what} ({len(torn)} bytes after {records} intact records, e.g. a worker "
        f"killed mid-write); set aside as {aside.relative_to(path.parent.parent)}; the study continues from "
        "its intact records (a trial whose last record was lost gets its value again from its runs)"
    )


def make_sampler(spec: TuneSpec, seed: int | None = None):
    import optuna

    seed = spec.sampler_seed if seed is None else seed
    if spec.sampler == "grid":
        return _GridSampler({p.name: list(p.choices) for p in spec.params}, seed=spec.sampler_seed)
    if spec.sampler == "cmaes":
        check_sampler(spec)
        kw = {} if spec.startup_trials is None else {"n_startup_trials": spec.startup_trials}
        return optuna.samplers.CmaEsSampler(seed=seed, **kw)
    kw = {} if spec.startup_trials is None else {"n_startup_trials": spec.startup_trials}
    return optuna.samplers.TPESampler(seed=seed, constant_liar=True, **kw)


def check_sampler(spec: TuneSpec) -> None:
    """What the sampler and the pruner need beyond optuna: CMA-ES needs the package cmaes,
    the Wilcoxon pruner scipy (both in the tune extra)."""
    import importlib.util

    if spec.sampler == "cmaes" and importlib.util.find_spec("cmaes") is None:
        raise SweepError(
            f"{spec.file}: tune.sampler = 'cmaes' needs the Python package cmaes, which is not "
            'installed here (pip install cmaes); or use sampler = "tpe"'
        )
    if spec.pruner == "wilcoxon" and importlib.util.find_spec("scipy") is None:
        raise SweepError(
            f"{spec.file}: tune.pruner = 'wilcoxon' needs the Python package scipy, which is not "
            'installed here (pip install scipy); or use pruner = "median"'
        )


def make_pruner(spec: TuneSpec):
    """Optuna's pruner of [tune] pruner (launcher.tunespec), with the file's arguments;
    hyperband's max_resource defaults to a whole trial's steps (its epochs over its seeds)."""
    import optuna

    quiet_optuna()  # the Wilcoxon pruner is "experimental" in Optuna's words
    options = dict(spec.pruner_options)
    if spec.pruner == "median":
        return optuna.pruners.MedianPruner(**options)
    if spec.pruner == "successive_halving":
        return optuna.pruners.SuccessiveHalvingPruner(**options)
    if spec.pruner == "hyperband":
        return optuna.pruners.HyperbandPruner(**{"max_resource": spec.trial_steps, **options})
    if spec.pruner == "wilcoxon":
        return optuna.pruners.WilcoxonPruner(**options)
    return optuna.pruners.NopPruner()


def _grid_sampler_class():
    import optuna

    class GridSampler(optuna.samplers.GridSampler):
        """Optuna's grid sampler, but that does not call study.stop() when the grid is done
        (which raises outside study.optimize): the workers stop at [tune] trials."""

        def after_trial(self, study, trial, state, values) -> None:
            pass

    return GridSampler


def _GridSampler(space, seed):
    return _grid_sampler_class()(space, seed=seed)


@functools.cache
def _study_class():
    import optuna

    class TuneStudy(optuna.Study):
        """Optuna's Study that keeps the storage our code opened (open_storage): marking the
        trial of a dead worker, which this process did not ask, takes the storage's public
        methods, and a Study keeps its storage private."""

        def __init__(self, name: str, storage, sampler, pruner):
            super().__init__(study_name=name, storage=storage, sampler=sampler, pruner=pruner)
            self.storage = storage
            self.study_id = storage.get_study_id_from_name(name)

        def trial_id(self, number: int) -> int:
            """The storage's id of the trial `number` (what its methods take)."""
            return self.storage.get_trial_id_from_study_id_trial_number(self.study_id, number)

        def read_trial(self, number: int):
            """The trial `number` as the storage has it now (a FrozenTrial)."""
            return self.storage.get_trial(self.trial_id(number))

    return TuneStudy


def load_study(sweep: Sweep, folder: Path, create: bool = True):
    """The sweep's study (created on first use), a TuneStudy; None where create is False
    and there is none."""
    import optuna

    quiet_optuna()
    spec = spec_of(sweep)
    storage = open_storage(sweep, folder, create)
    if storage is None:
        return None
    if create:  # made once with its direction; then opened as every worker opens it
        optuna.create_study(study_name=sweep.name, storage=storage, direction=spec.direction, load_if_exists=True)
    try:
        study = _study_class()(sweep.name, storage, make_sampler(spec), make_pruner(spec))
    except KeyError:  # no study of this name in the storage (create is False)
        return None
    if study.direction.name.lower() != spec.direction:
        raise SweepError(
            f"{sweep.file}: tune.direction = {spec.direction!r}, but the study in "
            f"{storage_label(sweep, folder)} was made to {study.direction.name.lower()}; "
            "a study keeps its direction (give the sweep another name for a new study)"
        )
    return study


def worker_seed(spec: TuneSpec, n_trials: int, index: int, restart: int = 0) -> int:
    """The sampler's seed in one worker: [tune] sampler_seed for the first worker of a new
    study (a study run by one worker is reproducible), else derived from it, the trials
    so far and the worker, so that workers and continued studies do not repeat samples."""
    if n_trials == 0 and index == 0 and restart == 0:
        return spec.sampler_seed
    return zlib.crc32(f"{spec.sampler_seed}/{n_trials}/{index}/{restart}".encode()) & 0x7FFFFFFF


# ----------------------------------------------------------------------------- the study lock
@contextlib.contextmanager
def study_lock(folder: Path) -> Iterator[None]:
    from optuna.storages.journal import JournalFileSymlinkLock

    folder.mkdir(parents=True, exist_ok=True)
    lock = JournalFileSymlinkLock(str(folder / LOCK), grace_period=LOCK_GRACE_S)
    lock.acquire()
    try:
        yield
    finally:
        try:
            lock.release()
        except RuntimeError:  # broken by another process after the grace period
            pass
