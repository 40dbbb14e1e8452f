"""Studies: ``study.toml``, counterbalancing, running every session (in parallel, resumable), and the tidy
trials table.

A study folder holds ``study.toml``, ``sessions/<participant>/<interface>-task<N>/`` (each a session written
by :func:`armcli.formats.write_session`, plus ``session.json``) and ``report/``. A session folder is written
under a temporary name and renamed into place when complete, so a run that is killed leaves no partial
session, and the next run does only what is missing. Every session's seed derives from the study seed, the
participant and the condition, so the results are byte-identical whatever the number of workers.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ArmcliError, FormatError
from .formats import atomic_folder, atomic_write, load_arm, load_world, read_replay, read_toml, write_session
from .interfaces import INTERFACES
from .participants import ParticipantParams, draw_participant
from .tasks import TASKS, TRIAL_FIELDS

STUDY_FORMAT_VERSION = 1
SESSION_DIR = "sessions"


class StudyError(FormatError):
    """A study folder or ``study.toml`` is malformed; the message names the file."""


# ------------------------------------------------------------------------------------------------------
# Counterbalancing
# ------------------------------------------------------------------------------------------------------


def balanced_latin_square(conditions: list[str]) -> list[list[str]]:
    """Orders of ``conditions`` such that each appears in each position equally often and each one follows
    each other one equally often (Williams 1949). An odd number of conditions needs the square and its
    mirror image: 2k sequences; an even number needs k.

    Examples
    --------
    >>> balanced_latin_square(["A", "B", "C"])
    [['A', 'B', 'C'], ['B', 'C', 'A'], ['C', 'A', 'B'], ['C', 'B', 'A'], ['A', 'C', 'B'], ['B', 'A', 'C']]
    """
    n = len(conditions)
    # First row 0, 1, n-1, 2, n-2, ...; each next row adds 1 (mod n).
    first, low, high = [0], 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[conditions[(c + r) % n] for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [row[::-1] for row in rows]
    return rows


# ------------------------------------------------------------------------------------------------------
# study.toml
# ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordedSession:
    participant: str
    interface: str
    task: int
    path: Path


@dataclass(frozen=True)
class StudySpec:
    """A parsed, validated ``study.toml``."""

    folder: Path
    name: str
    arm_path: Path | None
    world_path: Path | None
    interfaces: tuple[str, ...]
    tasks: tuple[int, ...]
    trials: int
    time_limit_s: float
    participants: tuple[str, ...]
    seed: int
    population: dict = field(default_factory=dict)
    counterbalance: str = "latin"
    recordings: tuple[RecordedSession, ...] = ()
    speech_audio: bool = False

    def orders(self) -> dict[str, list[str]]:
        """Each participant's interface order (balanced Latin square rows in turn, or the listed order)."""
        if self.counterbalance == "none":
            return {p: list(self.interfaces) for p in self.participants}
        square = balanced_latin_square(list(self.interfaces))
        return {p: square[i % len(square)] for i, p in enumerate(self.participants)}

    def balanced(self) -> bool:
        if self.counterbalance == "none":
            return True
        return len(self.participants) % len(balanced_latin_square(list(self.interfaces))) == 0

    def sessions(self) -> list[tuple[str, str, int]]:
        """Every (participant, interface, task) in run order: interfaces in the participant's order, the
        tasks in the listed order within each interface."""
        orders = self.orders()
        return [(p, i, t) for p in self.participants for i in orders[p] for t in self.tasks]


_STUDY_KEYS = {"format_version", "name", "arm", "world", "interfaces", "tasks", "trials", "time_limit_s",
               "counterbalance", "participants", "recording"}
_POPULATION_FIELDS = {f for f in ParticipantParams.__dataclass_fields__ if f not in ("participant", "max_keys",
                                                                                     "grip_mode")}


def load_study(folder: str | os.PathLike) -> StudySpec:
    """Read and validate ``DIR/study.toml``.

    Raises
    ------
    StudyError
        For a missing folder or file, an unknown key or interface, a bad number, a recording that does not
        exist: the message names ``study.toml`` and the field.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise StudyError(f"{folder}: no such study folder")
    path = folder / "study.toml"
    if not path.exists():
        raise StudyError(f"{path}: file not found (a study folder needs a study.toml)")
    data = read_toml(path)

    def bad(key: str, message: str) -> StudyError:
        return StudyError(f"{path}: field '{key}': {message}")

    unknown = sorted(set(data) - _STUDY_KEYS)
    if unknown:
        raise bad(unknown[0], f"unknown key (expected: {', '.join(sorted(_STUDY_KEYS))})")
    if data.get("format_version") != STUDY_FORMAT_VERSION:
        raise bad("format_version", f"armcli reads version {STUDY_FORMAT_VERSION}, got {data.get('format_version')!r}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise bad("name", "must be a non-empty string")
    interfaces = data.get("interfaces", list(INTERFACES))
    if not isinstance(interfaces, list) or not interfaces or len(set(interfaces)) != len(interfaces):
        raise bad("interfaces", "must be a list of distinct interface names")
    for interface in interfaces:
        if interface not in INTERFACES:
            raise bad("interfaces", f"unknown interface {interface!r} (choose from {', '.join(INTERFACES)})")
    tasks = data.get("tasks", [1, 2])
    if not isinstance(tasks, list) or not tasks or any(t not in TASKS for t in tasks) or len(set(tasks)) != len(tasks):
        raise bad("tasks", "must be a list of distinct tasks, 1 and/or 2")
    trials = data.get("trials", 15)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise bad("trials", f"must be a whole number >= 1, got {trials!r}")
    limit = data.get("time_limit_s", 60.0)
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not math.isfinite(limit) or limit <= 0:
        raise bad("time_limit_s", f"must be a positive number of seconds, got {limit!r}")
    counterbalance = data.get("counterbalance", "latin")
    if counterbalance not in ("latin", "none"):
        raise bad("counterbalance", f"must be 'latin' (balanced Latin square) or 'none', got {counterbalance!r}")
    people = data.get("participants")
    if not isinstance(people, dict):
        raise bad("participants", "missing or not a table")
    extra = sorted(set(people) - {"count", "seed", "prefix", "population", "speech_audio"})
    if extra:
        raise bad(f"participants.{extra[0]}", "unknown key (expected: count, seed, prefix, population, "
                                              "speech_audio)")
    speech_audio = people.get("speech_audio", False)
    if not isinstance(speech_audio, bool):
        raise bad("participants.speech_audio", f"must be true or false, got {speech_audio!r}")
    count, seed, prefix = people.get("count"), people.get("seed", 0), people.get("prefix", "P")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise bad("participants.count", f"must be a whole number >= 1, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise bad("participants.seed", f"must be a whole number >= 0, got {seed!r}")
    if not isinstance(prefix, str):
        raise bad("participants.prefix", "must be a string")
    population = people.get("population", {})
    if not isinstance(population, dict):
        raise bad("participants.population", "must be a table")
    for key, value in population.items():
        _check_distribution(key, value, bad)
    width = max(2, len(str(count)))
    participants = tuple(f"{prefix}{i:0{width}d}" for i in range(1, count + 1))
    recordings = []
    for i, entry in enumerate(data.get("recording", [])):
        where = f"recording[{i}]"
        if not isinstance(entry, dict) or set(entry) != {"participant", "interface", "task", "file"}:
            raise bad(where, "needs exactly participant, interface, task and file")
        if entry["participant"] not in participants:
            raise bad(f"{where}.participant", f"{entry['participant']!r} is not one of the study's participants")
        if entry["interface"] not in interfaces:
            raise bad(f"{where}.interface", f"{entry['interface']!r} is not one of the study's interfaces")
        if entry["task"] not in tasks:
            raise bad(f"{where}.task", f"{entry['task']!r} is not one of the study's tasks")
        file = folder / entry["file"]
        if not file.exists():
            raise bad(f"{where}.file", f"{file}: file not found")
        recordings.append(RecordedSession(entry["participant"], entry["interface"], entry["task"], file))
    return StudySpec(
        folder=folder, name=name,
        arm_path=(folder / data["arm"]) if "arm" in data else None,
        world_path=(folder / data["world"]) if "world" in data else None,
        interfaces=tuple(interfaces), tasks=tuple(tasks), trials=trials, time_limit_s=float(limit),
        participants=participants, seed=seed, population=population, counterbalance=counterbalance,
        recordings=tuple(recordings), speech_audio=speech_audio,
    )


def _check_distribution(key: str, value, bad) -> None:
    where = f"participants.population.{key}"
    if key not in _POPULATION_FIELDS:
        raise bad(where, f"unknown parameter (expected one of: {', '.join(sorted(_POPULATION_FIELDS))})")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return
    if isinstance(value, dict) and len(value) == 1:
        (kind, args), = value.items()
        if kind in ("uniform", "lognormal") and isinstance(args, list) and len(args) == 2 and all(
                isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args):
            lo, hi = args
            if kind == "uniform" and 0 < lo < hi:
                return
            if kind == "lognormal" and lo > 0 and hi >= 0:
                return
    raise bad(where, "must be a positive number, {uniform = [low, high]} or {lognormal = [median, sigma]}")


def participant_params(spec: StudySpec, participant: str) -> ParticipantParams:
    """A participant's parameters: drawn once from the population by the study seed and their id (the same
    person in every session), then the study's population overrides drawn from the same stream."""
    rng = np.random.default_rng([spec.seed, 7, zlib.crc32(participant.encode("utf-8"))])
    params = draw_participant(participant, rng)
    overrides = {}
    for key in sorted(spec.population):
        value = spec.population[key]
        if isinstance(value, dict):
            (kind, (a, b)), = value.items()
            overrides[key] = float(rng.uniform(a, b) if kind == "uniform" else rng.lognormal(math.log(a), b))
        else:
            overrides[key] = float(value)
    return ParticipantParams(**{**params.as_dict(), **overrides})


def session_seed(spec: StudySpec, participant: str, interface: str, task: int) -> int:
    """A session's seed (object positions and the participant's noise), stable across runs and machines."""
    return zlib.crc32(f"{spec.seed}/{participant}/{interface}/{task}".encode("utf-8"))


def session_folder(spec: StudySpec, participant: str, interface: str, task: int) -> Path:
    return spec.folder / SESSION_DIR / participant / f"{interface}-task{task}"


# ------------------------------------------------------------------------------------------------------
# Running
# ------------------------------------------------------------------------------------------------------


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
    voice_seed: int | None = None   # speak through the recogniser with this voice (depth, scripted)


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
        jobs.append(SessionJob(
            folder=str(target), participant=participant, interface=interface, task=task,
            order=orders[participant].index(interface) + 1, seed=session_seed(spec, participant, interface, task),
            trials=spec.trials, time_limit_s=spec.time_limit_s,
            arm_path=None if spec.arm_path is None else str(spec.arm_path),
            world_path=None if spec.world_path is None else str(spec.world_path),
            params=None if recording else participant_params(spec, participant).as_dict(),
            recording=None if recording is None else str(recording),
            voice_seed=spec.seed if spec.speech_audio and interface == "depth" and not recording else None,
        ))
    return jobs


def run_job(job: SessionJob) -> str:
    """Run one session and move its folder into place; returns the folder. Runs in a worker process."""
    from .session import SessionConfig, run_session
    from .tasks import TaskRules

    arm, layout = load_arm(job.arm_path), load_world(job.world_path)
    config = SessionConfig(job.interface, TaskRules(job.task, job.trials, job.time_limit_s), job.participant, job.seed)
    events = None
    if job.recording is not None:
        header, events = read_replay(job.recording, job.interface)
        if header["task"] != job.task or header["trials"] != job.trials:
            raise StudyError(f"{job.recording}: recorded task {header['task']} with {header['trials']} trials; "
                             f"the study wants task {job.task} with {job.trials}")
        config = SessionConfig(job.interface, TaskRules(job.task, job.trials, header["time_limit_s"]),
                               job.participant, header["seed"], header["dt_s"])
    params = None if job.params is None else ParticipantParams(**job.params)
    listener = None
    if job.voice_seed is not None:
        from .synth import SyntheticListener

        listener = SyntheticListener(job.participant, job.voice_seed)
    result = run_session(arm, layout, config, recording=events, params=params, listener=listener)
    target = Path(job.folder)
    with atomic_folder(target) as staging:
        write_session(staging, result, compress=True)
        meta = {"participant": job.participant, "interface": job.interface, "task": job.task,
                "order": job.order, "seed": config.seed, "source": "recording" if events is not None else "scripted",
                "simulated_s": result.simulated_s}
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


# ------------------------------------------------------------------------------------------------------
# Reading a study's results
# ------------------------------------------------------------------------------------------------------


@dataclass
class StudyData:
    """The tidy trials table and what was left out, with the reason, file by file."""

    trials: object  # pandas.DataFrame
    problems: list[str]
    missing: list[tuple[str, str, int]]
    orders: dict[str, list[str]]


_INT_FIELDS = {"task", "trial", "collisions", "pick_commands", "drop_commands", "ik_failures"}
_BOOL_FIELDS = {"success", "timeout"}
_STR_FIELDS = {"participant", "interface"}


def read_trials_csv(path: Path) -> list[dict]:
    """One session's ``trials.csv`` as rows of typed values; a malformed file raises StudyError naming
    the file and line."""
    import csv

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: cannot read: {exc}") from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header != list(TRIAL_FIELDS):
        raise StudyError(f"{path}:1: header is not the trial-record columns ({', '.join(TRIAL_FIELDS)})")
    rows = []
    for number, row in enumerate(reader, start=2):
        if len(row) != len(TRIAL_FIELDS):
            raise StudyError(f"{path}:{number}: expected {len(TRIAL_FIELDS)} values, got {len(row)}")
        out = {}
        for name, value in zip(TRIAL_FIELDS, row):
            try:
                if name in _STR_FIELDS:
                    out[name] = value
                elif name in _BOOL_FIELDS:
                    if value not in ("True", "False"):
                        raise ValueError(value)
                    out[name] = value == "True"
                elif name in _INT_FIELDS:
                    out[name] = int(value)
                else:
                    out[name] = float(value)
                    if math.isinf(out[name]):
                        raise ValueError(value)
            except ValueError:
                raise StudyError(f"{path}:{number}: column '{name}' has a bad value {value!r}") from None
        rows.append(out)
    if not rows:
        raise StudyError(f"{path}: no trials")
    return rows


def load_study_trials(spec: StudySpec) -> StudyData:
    """Every valid session's trials in one long table (one row per trial), with each participant's
    interface order; malformed, missing, duplicated or unexpected sessions are listed, not fatal."""
    import pandas as pd

    rows: list[dict] = []
    problems: list[str] = []
    missing: list[tuple[str, str, int]] = []
    orders = spec.orders()
    expected = {(p, i, t) for p, i, t in spec.sessions()}
    root = spec.folder / SESSION_DIR
    if root.exists():
        for person in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            for folder in sorted(f for f in person.iterdir() if not f.name.startswith(".")):
                key = _session_key(person.name, folder.name)
                if key not in expected:
                    problems.append(f"{folder}: not a session of this study (expected "
                                    f"<participant>/<interface>-task<N> from study.toml); left out")
    for participant, interface, task in spec.sessions():
        folder = session_folder(spec, participant, interface, task)
        if not folder.exists():
            missing.append((participant, interface, task))
            continue
        try:
            records = read_trials_csv(folder / "trials.csv")
        except StudyError as exc:
            problems.append(f"{exc}; session left out")
            continue
        wrong = [r for r in records if (r["participant"], r["interface"], r["task"]) != (participant, interface, task)]
        if wrong:
            problems.append(f"{folder / 'trials.csv'}: holds trials of {wrong[0]['participant']}/"
                            f"{wrong[0]['interface']}/task {wrong[0]['task']}, not of this folder; session left out")
            continue
        trial_numbers = [r["trial"] for r in records]
        if len(set(trial_numbers)) != len(trial_numbers):
            problems.append(f"{folder / 'trials.csv'}: duplicated trial numbers; session left out")
            continue
        order = orders[participant].index(interface) + 1
        for record in records:
            record["order"] = order
        rows += records
    columns = list(TRIAL_FIELDS) + ["order"]
    frame = pd.DataFrame(rows, columns=columns)
    return StudyData(frame, problems, missing, orders)


def _session_key(participant: str, name: str):
    interface, _, task = name.rpartition("-task")
    if not task.isdigit():
        return None
    return (participant, interface, int(task))


def export_trials(frame, path: Path, fmt: str) -> None:
    """Write the tidy table as CSV or Parquet, atomically."""
    if fmt == "csv":
        with atomic_write(path) as handle:
            handle.write(frame.to_csv(index=False))
    elif fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ArmcliError("Parquet needs pyarrow: pip install pyarrow") from None
        with atomic_write(path, "wb") as handle:
            frame.to_parquet(handle, index=False)
    else:
        raise ArmcliError(f"unknown export format {fmt!r}; choose csv or parquet")
