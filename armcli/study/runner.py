"""Running a study: every missing (or damaged) session, in parallel, resumable, on local processes or on
a Dask cluster (:mod:`.dask_engine`).

A session is simulated into its files' bytes (:func:`simulate`) wherever it runs, and written here by
:func:`store` under a temporary name, renamed into place when complete, so a run that is killed leaves no
partial session, and the next run does only what is missing. Every session's seed derives from the study
seed, the participant and the condition, so the results are byte-identical whatever the engine or the
number of workers.
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from armcli.errors import ArmcliError, StudyError
from armcli.formats.atomic import atomic_folder
from armcli.formats.session_meta import SESSION_META
from armcli.formats.toml_files import load_arm, load_interface_settings, load_world
from armcli.formats.trials import session_damage, trials_csv_text, write_session, write_session_meta
from armcli.sim.participants import ParticipantParams
from armcli.study.build import SessionPlan, build_session, plan_replay, run_plan
from armcli.study.processes import worker_start
from armcli.study.spec import SESSION_DIR, StudySpec, participant_params, session_folder, session_seed


@dataclass(frozen=True)
class SessionJob:
    folder: str
    participant: str
    interface: str
    task: int
    order: int
    seed: int
    trials: int
    time_limit_s: float
    arm_path: str | None
    world_path: str | None
    params: dict | None
    recording: str | None
    voice_seed: int | None = None  # speak through the recogniser with this voice (depth, scripted)
    settings_path: str | None = None  # the interface's settings file (None: the shipped one)
    damage: str | None = None  # why the session already there is redone (None: it was missing)
    practice: tuple[int, int] = (0, 0)  # trials before this session: in the study, and with this interface
    keep_events: bool = True  # False: trials.csv only (a power pool's: nobody replays them, and the log costs ~10%)


def plan_runs(spec: StudySpec, force: bool = False) -> list[SessionJob]:
    """The sessions a run has to do: every missing or damaged one (see
    :func:`~armcli.formats.trials.session_damage`), or all with ``force``."""
    recorded = {(r.participant, r.interface, r.task): r.path for r in spec.recordings}
    orders = spec.orders()
    jobs = []
    done: dict[str, list[str]] = {}  # each participant's interfaces of the sessions before this one
    for participant, interface, task in spec.sessions():
        before = done.setdefault(participant, [])
        practice = (len(before) * spec.trials, before.count(interface) * spec.trials)
        before.append(interface)
        target = session_folder(spec, participant, interface, task)
        damage = session_damage(target) if target.exists() else None
        if target.exists() and damage is None and not force:
            continue
        recording = recorded.get((participant, interface, task))
        if spec.kind_of(participant) == "human" and recording is None:
            continue  # a person's sessions are recorded live (`armcli study record`), never simulated
        jobs.append(
            SessionJob(
                folder=str(target),
                participant=participant,
                interface=interface,
                task=task,
                order=orders[participant].index(interface) + 1,
                seed=session_seed(spec, participant, interface, task),
                trials=spec.trials,
                time_limit_s=spec.time_limit_s,
                arm_path=None if spec.arm_path is None else str(spec.arm_path),
                world_path=None if spec.world_path is None else str(spec.world_path),
                params=None if recording else participant_params(spec, participant).as_dict(),
                recording=None if recording is None else str(recording),
                voice_seed=spec.seed if spec.speech_audio and interface == "depth" and not recording else None,
                settings_path=str(spec.settings_paths[interface]) if interface in spec.settings_paths else None,
                damage=damage,
                practice=practice,
            )
        )
    return jobs


@dataclass(frozen=True)
class SessionInputs:
    """A job and its session's plan (:class:`~armcli.study.build.SessionPlan`: the arm, world, settings and,
    for a replayed session, the recorded events, all by value), read from the study's files where the run is
    planned, so that a worker on another machine needs no access to the study's folder."""

    job: SessionJob
    plan: SessionPlan


def read_inputs(job: SessionJob, cache: dict | None = None) -> SessionInputs:
    """Read what ``job`` needs from its files (see :class:`SessionInputs`); ``cache`` keeps the arm, world
    and settings files read for earlier jobs of the same run (they are shared, never changed)."""
    cache = {} if cache is None else cache
    files = (job.arm_path, job.world_path, job.interface, job.settings_path)
    if files not in cache:
        cache[files] = (
            load_arm(job.arm_path),
            load_world(job.world_path),
            load_interface_settings(job.interface, job.settings_path),
        )
    arm, layout, settings = cache[files]
    if job.recording is not None:
        plan = plan_replay(  # the study's own arm, world and settings: a recording made with others is refused
            job.recording,
            interface=job.interface,
            arm=arm,
            world=layout,
            settings=settings,
            expect={"task": job.task, "trials": job.trials},
            participant=job.participant,
            practice=job.practice,
        )
        return SessionInputs(job, plan)
    plan = build_session(
        job.interface,
        arm=arm,
        world=layout,
        settings=settings,
        task=job.task,
        trials=job.trials,
        time_limit_s=job.time_limit_s,
        participant=job.participant,
        seed=job.seed,
        practice=job.practice,
        params=None if job.params is None else ParticipantParams(**job.params),
        voice_seed=job.voice_seed,
    )
    return SessionInputs(job, plan)


def simulate(inputs: SessionInputs) -> dict[str, bytes]:
    """Run one session and return its folder's files (name -> bytes, ``session.json`` among them): what a
    worker, local or on a cluster, sends back to be written with :func:`store`."""
    job = inputs.job
    run = run_plan(inputs.plan)
    try:
        with tempfile.TemporaryDirectory(prefix="armcli-session-") as scratch:
            folder = Path(scratch)
            if job.keep_events:
                write_session(folder, run, compress=True)
            else:
                (folder / "trials.csv").write_text(trials_csv_text(run.trials), encoding="utf-8")
            write_session_meta(folder, run.session_meta(job.order))
            return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}
    except OSError as exc:  # the files are made in the temporary folder first: it is full or read-only
        raise ArmcliError(
            f"{job.folder}: cannot make the session's files in the temporary folder {tempfile.gettempdir()} "
            f"({exc.strerror or exc})"
        ) from None


def simulate_trials(inputs: SessionInputs) -> str:
    """Run one session and return only its ``trials.csv`` text (what a power replicate analyses)."""
    return trials_csv_text(run_plan(inputs.plan).trials)


def store(job: SessionJob, files: dict[str, bytes]) -> str:
    """Write a session's files (from :func:`simulate`) into its folder atomically, ``session.json`` last
    (it marks the session complete); returns the folder."""
    target = Path(job.folder)
    with atomic_folder(target) as staging:
        for name in sorted(files, key=lambda name: name == SESSION_META):
            (staging / name).write_bytes(files[name])
    return str(target)


def run_job(job: SessionJob) -> str:
    """Run one session and move its folder into place; returns the folder. Runs in a local worker process."""
    return store(job, simulate(read_inputs(job)))


def clean_staging(spec: StudySpec) -> int:
    """Remove what a killed run left half-written (temporary session folders); returns how many. Only what
    is really inside the study: a participant's folder that is a symbolic link to elsewhere is left alone
    (its hidden folders were deleted outside the study)."""
    root = spec.folder / SESSION_DIR
    removed = 0
    if root.exists() and not root.is_symlink():
        for person in root.iterdir():
            if person.is_symlink() or not person.is_dir():
                continue
            for path in [*person.glob(".*.tmp"), *person.glob(".*.old")]:
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path, ignore_errors=True)
                    removed += path.name.endswith(".tmp")
    return removed


@contextmanager
def study_lock(spec: StudySpec) -> Iterator[None]:
    """Hold the study's lock for a run (see :func:`armcli.study.lock.study_lock`): a second run on the
    same study does not wait but says who holds it."""
    from armcli.study.lock import study_lock as lock

    with lock(spec.folder, "study run"):
        yield


#: Where sessions run: ``local`` (processes on this machine) or ``dask`` (a Dask cluster; the dask extra).
ENGINES = ("local", "dask")


def _local_task(function: Callable, indexed: tuple[int, SessionJob]) -> tuple[int, object]:
    index, job = indexed
    return index, function(read_inputs(job))


def map_jobs(
    function: Callable[[SessionInputs], object],
    jobs: list[SessionJob],
    *,
    engine: str = "local",
    workers: int = 1,
    scheduler: str | None = None,
) -> Iterator[tuple[SessionJob, object]]:
    """``function(inputs)`` for every job, yielded as ``(job, result)`` as each finishes.

    ``local``: on up to ``workers`` forked processes of this machine (in this process for one worker), each
    reading its job's inputs; ``dask``: as tasks on a Dask cluster (``scheduler``, else a LocalCluster of
    ``workers`` processes on 127.0.0.1), the inputs read here and sent with the task. Either way the results
    are the same: a session depends on its inputs and its seed only."""
    return _map_jobs(function, jobs, engine, workers, check_engine(engine, workers, scheduler))


def check_engine(engine: str, workers: int, scheduler: str | None) -> str | None:
    """Refuse a bad engine, worker count or scheduler (ArmcliError); returns the scheduler to use (for
    ``dask``: ``scheduler``, else ``$ARMCLI_DASK_SCHEDULER``, else None for a LocalCluster)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmcliError(f"workers must be a whole number >= 1, got {workers!r}")
    if engine not in ENGINES:
        raise ArmcliError(f"--engine {engine!r}: choose one of {', '.join(ENGINES)}")
    if scheduler is not None and engine != "dask":
        raise ArmcliError(f"--scheduler {scheduler}: a scheduler is for --engine dask")
    if engine == "dask":
        from armcli.study import dask_engine

        return dask_engine.scheduler_address(scheduler)
    return None


def _map_jobs(function, jobs, engine, workers, scheduler) -> Iterator[tuple[SessionJob, object]]:
    if not jobs:
        return
    if engine == "dask":
        from armcli.study import dask_engine

        run = uuid.uuid4().hex[:12]  # task keys unique on a shared scheduler
        keys = {f"armcli-{run}-{i}-{job.participant}-{job.interface}-task{job.task}": job for i, job in enumerate(jobs)}
        cache: dict = {}
        with dask_engine.dask_client(workers, scheduler) as client:
            items = ((key, read_inputs(job, cache)) for key, job in keys.items())
            for key, result in dask_engine.stream(client, function, items):
                yield keys[key], result
        return
    if workers == 1 or len(jobs) == 1:
        for job in jobs:
            yield job, function(read_inputs(job))
        return
    context = multiprocessing.get_context("fork")
    pool = context.Pool(min(workers, len(jobs)), initializer=worker_start)
    try:
        for index, result in pool.imap_unordered(functools.partial(_local_task, function), enumerate(jobs)):
            yield jobs[index], result
        pool.close()
    except BaseException:
        pool.terminate()  # no worker outlives a failed or interrupted run
        raise
    finally:
        pool.join()


def _identity(folder: Path) -> tuple[int, int] | None:
    """The folder's device and inode (None: gone): what says it is still the folder a run started in."""
    try:
        found = os.stat(folder)
    except OSError:
        return None
    return found.st_dev, found.st_ino


def run_study(
    spec: StudySpec,
    workers: int = 1,
    force: bool = False,
    progress=None,
    planned: list[SessionJob] | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    keep_events: bool = True,
) -> list[str]:
    """Run every missing or damaged session (see :func:`plan_runs`; or ``planned``) on ``engine`` (see
    :func:`map_jobs`), holding the study's lock; each session is written here, atomically, as it arrives
    (without its event log unless ``keep_events``). Returns the folders written."""
    scheduler = check_engine(engine, workers, scheduler)  # before the lock: a bad option changes nothing
    with study_lock(spec):
        clean_staging(spec)
        jobs = plan_runs(spec, force) if planned is None else planned
        if not keep_events:
            jobs = [dataclasses.replace(job, keep_events=False) for job in jobs]
        done: list[str] = []
        home = _identity(spec.folder)
        for job, files in _map_jobs(simulate, jobs, engine, workers, scheduler):
            if _identity(spec.folder) != home:  # moved: storing by its old path would start a second study there
                raise StudyError(
                    f"{spec.folder}: the study folder was moved or replaced during the run; {len(done)} session(s) "
                    "were filed in it first, and nothing more is written here: run armcli study run where it is now"
                )
            done.append(store(job, files))  # type: ignore[arg-type]
            if progress:
                progress(len(done), len(jobs))
        return sorted(done)
