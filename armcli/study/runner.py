"""Running a study: every missing (or damaged) session, in parallel on local processes, resumable.

A session folder is written under a temporary name and renamed into place when complete, so a run that is
killed leaves no partial session, and the next run does only what is missing. Every session's seed derives
from the study seed, the participant and the condition, so the results are byte-identical whatever the
number of workers.
"""

from __future__ import annotations

import json
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from armcli.errors import ArmcliError, StudyError
from armcli.formats.atomic import atomic_folder, atomic_write
from armcli.formats.toml_files import load_arm, load_interface_settings, load_world
from armcli.formats.trials import write_session
from armcli.sim.participants import ParticipantParams
from armcli.speech.replay import read_replay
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


def plan_runs(spec: StudySpec, force: bool = False) -> list[SessionJob]:
    """The sessions a run has to do: every missing one (or all with ``force``)."""
    recorded = {(r.participant, r.interface, r.task): r.path for r in spec.recordings}
    orders = spec.orders()
    jobs = []
    for participant, interface, task in spec.sessions():
        target = session_folder(spec, participant, interface, task)
        if target.exists() and not force:
            continue
        recording = recorded.get((participant, interface, task))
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
            )
        )
    return jobs


def run_job(job: SessionJob) -> str:
    """Run one session and move its folder into place; returns the folder. Runs in a worker process."""
    from armcli.sim.session import SessionConfig, run_session
    from armcli.sim.tasks import TaskRules

    arm, layout = load_arm(job.arm_path), load_world(job.world_path)
    settings = load_interface_settings(job.interface, job.settings_path)
    config = SessionConfig(job.interface, TaskRules(job.task, job.trials, job.time_limit_s), job.participant, job.seed)
    events = None
    if job.recording is not None:
        header, events = read_replay(job.recording, job.interface)
        if header["task"] != job.task or header["trials"] != job.trials:
            raise StudyError(
                f"{job.recording}: recorded task {header['task']} with {header['trials']} trials; "
                f"the study wants task {job.task} with {job.trials}"
            )
        config = SessionConfig(
            job.interface,
            TaskRules(job.task, job.trials, header["time_limit_s"]),
            job.participant,
            header["seed"],
            header["dt_s"],
        )
    params = None if job.params is None else ParticipantParams(**job.params)
    listener = None
    if job.voice_seed is not None:
        from armcli.speech.synth import SyntheticListener

        listener = SyntheticListener(job.participant, job.voice_seed)
    result = run_session(arm, layout, config, recording=events, params=params, settings=settings, listener=listener)
    target = Path(job.folder)
    with atomic_folder(target) as staging:
        write_session(staging, result, compress=True)
        meta = {
            "participant": job.participant,
            "interface": job.interface,
            "task": job.task,
            "order": job.order,
            "seed": config.seed,
            "source": "recording" if events is not None else "scripted",
            "simulated_s": result.simulated_s,
        }
        with atomic_write(staging / "session.json") as handle:
            handle.write(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return str(target)


def clean_staging(spec: StudySpec) -> int:
    """Remove what a killed run left half-written (temporary session folders); returns how many."""
    root = spec.folder / SESSION_DIR
    removed = 0
    if root.exists():
        for path in root.glob("*/.*.tmp"):
            shutil.rmtree(path, ignore_errors=True)
            removed += 1
        for path in root.glob("*/.*.old"):
            shutil.rmtree(path, ignore_errors=True)
    return removed


def run_study(spec: StudySpec, workers: int = 1, force: bool = False, progress=None) -> list[str]:
    """Run every missing session on ``workers`` local processes; returns the folders written."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmcliError(f"workers must be a whole number >= 1, got {workers!r}")
    clean_staging(spec)
    jobs = plan_runs(spec, force)
    done: list[str] = []
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            done.append(run_job(job))
            if progress:
                progress(len(done), len(jobs))
        return done
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_job, job) for job in jobs]
        try:
            for future in as_completed(futures):
                done.append(future.result())
                if progress:
                    progress(len(done), len(jobs))
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return sorted(done)
