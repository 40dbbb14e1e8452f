"""Studies: ``study.toml``, counterbalancing and the seeds every session derives from.

A study folder holds ``study.toml``, ``sessions/<participant>/<interface>-task<N>/`` (each a session written
by :func:`armcli.formats.trials.write_session`, plus ``session.json``) and ``report/``.
"""

from __future__ import annotations

import dataclasses
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from armcli.errors import ArmcliError, StudyError
from armcli.formats.fields import Fields, is_number
from armcli.formats.names import check_prefix
from armcli.formats.population import load_population
from armcli.formats.toml_files import read_toml
from armcli.interfaces import INTERFACES
from armcli.sim.participants import STREAM_STUDY_PARAMS, ParticipantParams, draw_participant, participant_rng
from armcli.sim.tasks import MAX_TIME_LIMIT_S, MAX_TRIALS, TASKS, TaskRules

STUDY_FORMAT_VERSION = 1
#: The most participants a study may name (a power analysis may draw cohorts from a larger pool).
MAX_PARTICIPANTS = 10_000


SESSION_DIR = "sessions"
#: Held (flock) by a run of the study, so that two runs never work on one study at once.
LOCK_FILE = ".armcli-lock"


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
    population_path: Path | None = None  # the population table (None: the shipped one)
    kind: str = "scripted"  # who the participants are: "scripted" (simulated operators) or "human"
    kinds: dict[str, str] = field(default_factory=dict)  # [[participant]] entries: a kind other than `kind`
    practice_trials: int = 0  # untimed trials before each condition's timed ones (not analysed)
    questionnaires: dict = field(default_factory=lambda: dict(DEFAULT_QUESTIONNAIRES))
    recordings: tuple[RecordedSession, ...] = ()
    speech_audio: bool = False
    settings_paths: dict[str, Path] = field(default_factory=dict)
    primary: str = "rm_anova"
    bootstrap: tuple[int, int] = (2000, 1)
    counterbalance_tasks: bool = False

    def kind_of(self, participant: str) -> str:
        """Whether this participant is a person ("human") or a scripted operator ("scripted")."""
        return self.kinds.get(participant, self.kind)

    def orders(self) -> dict[str, list[str]]:
        """Each participant's interface order (balanced Latin square rows in turn, or the listed order)."""
        if self.counterbalance == "none":
            return {p: list(self.interfaces) for p in self.participants}
        square = balanced_latin_square(list(self.interfaces))
        return {p: square[i % len(square)] for i, p in enumerate(self.participants)}

    def task_orders(self) -> dict[str, list[int]]:
        """Each participant's task order within an interface: the listed order, or, with
        ``counterbalance_tasks``, the listed order for the first run through the interface orders and the
        reverse for the next (so each interface order meets each task order equally often)."""
        if not self.counterbalance_tasks or len(self.tasks) < 2:
            return {p: list(self.tasks) for p in self.participants}
        cycle = 1 if self.counterbalance == "none" else len(balanced_latin_square(list(self.interfaces)))
        return {
            p: list(self.tasks) if (i // cycle) % 2 == 0 else list(reversed(self.tasks))
            for i, p in enumerate(self.participants)
        }

    def cycle(self) -> int:
        """Participants in one full turn of the counterbalancing (interface orders, times task orders)."""
        interfaces = 1 if self.counterbalance == "none" else len(balanced_latin_square(list(self.interfaces)))
        return interfaces * (2 if self.counterbalance_tasks and len(self.tasks) > 1 else 1)

    def balanced(self) -> bool:
        return len(self.participants) % self.cycle() == 0

    def sessions(self) -> list[tuple[str, str, int]]:
        """Every (participant, interface, task) in run order: interfaces in the participant's order, the
        tasks in the participant's task order within each interface."""
        orders, tasks = self.orders(), self.task_orders()
        return [(p, i, t) for p in self.participants for i in orders[p] for t in tasks[p]]


_STUDY_KEYS = {
    "format_version",
    "name",
    "arm",
    "population",
    "world",
    "settings",
    "interfaces",
    "tasks",
    "trials",
    "time_limit_s",
    "counterbalance",
    "counterbalance_tasks",
    "participants",
    "practice_trials",
    "questionnaires",
    "recording",
    "participant",
    "analysis",
}


_POPULATION_FIELDS = {f for f in ParticipantParams.__dataclass_fields__ if f != "participant"}
#: The parameters that take one of a few values, and the values a study may fix them at.
_CHOICE_OVERRIDES = {"max_keys": (1, 2), "grip_mode": ("speech", "gesture")}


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
    return study_from_mapping(read_toml(path), folder, str(path))


def study_from_mapping(data: dict, folder: Path, source: str) -> StudySpec:
    """A study.toml's parsed ``data`` validated as a study in ``folder`` (its relative paths resolved
    there); errors name ``source`` and the field."""
    fields = Fields(data, source, error=StudyError)
    fields.only(_STUDY_KEYS)
    if data.get("format_version") != STUDY_FORMAT_VERSION:
        raise fields.fail(
            "format_version", f"armcli reads version {STUDY_FORMAT_VERSION}, got {data.get('format_version')!r}"
        )
    interfaces, tasks = _interfaces(fields), _tasks(fields)
    trials = fields.whole("trials", 15, low=1, high=MAX_TRIALS)
    limit = fields.number("time_limit_s", 60.0, low=0, low_open=True, high=MAX_TIME_LIMIT_S)
    try:
        TaskRules(tasks[0], trials, float(limit))
    except ArmcliError as exc:
        raise fields.fail("trials", str(exc)) from None
    people = _participants(fields)
    paths = {key: fields.path(key, folder, None, what=f"{key} file (TOML)") for key in ("arm", "world", "population")}
    if paths["population"] is not None:
        load_population(paths["population"])  # a bad table is an error naming its file and parameter now
    primary, bootstrap = _analysis(fields.sub("analysis", {}))
    return StudySpec(
        folder=folder,
        name=fields.text("name"),
        arm_path=paths["arm"],
        world_path=paths["world"],
        population_path=paths["population"],
        interfaces=tuple(interfaces),
        tasks=tuple(tasks),
        trials=trials,
        time_limit_s=float(limit),
        participants=people.ids,
        seed=people.seed,
        population=people.population,
        counterbalance=fields.choice("counterbalance", ("latin", "none"), "latin"),
        recordings=_recordings(fields, folder, people.ids, interfaces, tasks),
        speech_audio=people.speech_audio,
        kind=people.kind,
        kinds=_participant_kinds(data.get("participant", []), people.ids, fields.fail),
        practice_trials=fields.whole("practice_trials", 0, low=0, high=MAX_TRIALS),
        questionnaires=_questionnaires(data.get("questionnaires", {}), fields.fail),
        settings_paths=_settings_paths(fields, folder, interfaces),
        primary=primary,
        bootstrap=bootstrap,
        counterbalance_tasks=fields.flag("counterbalance_tasks", False),
    )


def _interfaces(fields: Fields) -> list[str]:
    interfaces = fields.data.get("interfaces", list(INTERFACES))
    if not isinstance(interfaces, list) or not interfaces or not all(isinstance(i, str) for i in interfaces):
        raise fields.fail("interfaces", "must be a list of interface names")
    for interface in interfaces:
        if interface not in INTERFACES:
            raise fields.fail("interfaces", f"unknown interface {interface!r} (choose from {', '.join(INTERFACES)})")
    if len(set(interfaces)) != len(interfaces):
        raise fields.fail("interfaces", "names an interface twice")
    return interfaces


def _tasks(fields: Fields) -> list[int]:
    tasks = fields.data.get("tasks", [1, 2])
    ok = isinstance(tasks, list) and tasks and all(type(t) is int and t in TASKS for t in tasks)
    if not ok or len(set(tasks)) != len(tasks):
        raise fields.fail("tasks", f"must be a list of distinct tasks, 1 and/or 2, got {tasks!r}")
    return tasks


@dataclass(frozen=True)
class _People:
    ids: tuple[str, ...]
    seed: int
    kind: str
    population: dict
    speech_audio: bool


def _participants(fields: Fields) -> _People:
    """The ``[participants]`` table: ids from the count and prefix, the seed, kind and population overrides."""
    people = fields.sub("participants")
    people.only(("count", "seed", "prefix", "population", "speech_audio", "kind"))
    kind = people.choice("kind", PARTICIPANT_KINDS, "scripted")
    count = people.whole("count", low=1, high=MAX_PARTICIPANTS)
    seed = people.whole("seed", 0, low=0, high=2**63 - 1)
    prefix = people.text("prefix", "P", longest=32) if people.data.get("prefix", "P") != "" else ""
    try:
        check_prefix(prefix, "prefix")
    except ArmcliError as exc:
        raise people.fail("prefix", str(exc)) from None
    population = people.table("population", {})
    for key, value in population.items():
        _check_distribution(key, value, fields.fail)
    width = max(2, len(str(count)))
    ids = tuple(f"{prefix}{i:0{width}d}" for i in range(1, count + 1))
    return _People(ids, seed, kind, population, people.flag("speech_audio", False))


def _recordings(fields: Fields, folder: Path, participants, interfaces, tasks) -> tuple[RecordedSession, ...]:
    entries = fields.data.get("recording", [])
    if not isinstance(entries, list):
        raise fields.fail("recording", "must be [[recording]] tables (participant, interface, task, file)")
    recordings = []
    for i, entry in enumerate(entries):
        where = f"recording[{i}]"
        if not isinstance(entry, dict) or set(entry) != {"participant", "interface", "task", "file"}:
            raise fields.fail(where, "needs exactly participant, interface, task and file")
        entry_fields = Fields(entry, fields.where, f"{where}.", StudyError)
        entry_fields.choice("participant", participants)
        entry_fields.choice("interface", interfaces)
        if type(entry["task"]) is not int or entry["task"] not in tasks:
            raise entry_fields.fail("task", f"{entry['task']!r} is not one of the study's tasks")
        file = entry_fields.path("file", folder, what="recording")
        recordings.append(RecordedSession(entry["participant"], entry["interface"], entry["task"], file))
    return tuple(recordings)


def _settings_paths(fields: Fields, folder: Path, interfaces) -> dict[str, Path]:
    settings = fields.sub("settings", {})
    paths = {}
    for interface in settings.data:
        if interface not in interfaces:
            raise settings.fail(interface, f"{interface!r} is not one of the study's interfaces")
        paths[interface] = settings.path(interface, folder, what="settings file (TOML)")
    return paths


def _analysis(analysis: Fields) -> tuple[str, tuple[int, int]]:
    """The ``[analysis]`` table: the primary analysis and the bootstraps' (replicates, seed)."""
    analysis.only(("primary", "bootstrap_replicates", "bootstrap_seed"))
    primary = analysis.choice("primary", ("rm_anova", "lmm", "friedman"), "rm_anova")
    replicates = analysis.whole("bootstrap_replicates", 2000, low=100, high=100_000)
    return primary, (replicates, analysis.whole("bootstrap_seed", 1, low=0, high=2**63 - 1))


#: Who a study's participants are.
PARTICIPANT_KINDS = ("scripted", "human")
#: The questionnaires asked after each interface (and the demographics once per person), unless study.toml's
#: [questionnaires] says otherwise; for human participants only.
DEFAULT_QUESTIONNAIRES: dict = {
    "tlx": True,
    "tlx_weighted": False,
    "sus": True,
    "demographics": ["age_band", "handedness"],
}
#: The demographic questions a study may ask.
DEMOGRAPHICS = ("age_band", "gender", "handedness", "gaming", "robot_experience")


def _participant_kinds(entries, participants: tuple[str, ...], bad) -> dict[str, str]:
    """``[[participant]]`` entries (``id``, ``kind``): the participants whose kind differs from the study's,
    so that a study can mix people with scripted controls (each labelled in its sessions and the report)."""
    if not isinstance(entries, list):
        raise bad("participant", "must be [[participant]] tables (id, kind)")
    kinds: dict[str, str] = {}
    for i, entry in enumerate(entries):
        where = f"participant[{i}]"
        if not isinstance(entry, dict) or set(entry) != {"id", "kind"}:
            raise bad(where, "needs exactly id and kind")
        if entry["id"] not in participants:
            raise bad(f"{where}.id", f"{entry['id']!r} is not one of the study's participants")
        if entry["kind"] not in PARTICIPANT_KINDS:
            raise bad(f"{where}.kind", f"must be 'scripted' or 'human', got {entry['kind']!r}")
        if entry["id"] in kinds:
            raise bad(f"{where}.id", f"{entry['id']!r} is listed twice")
        kinds[entry["id"]] = entry["kind"]
    return kinds


def _questionnaires(table, bad) -> dict:
    if not isinstance(table, dict):
        raise bad("questionnaires", "must be a table (tlx, tlx_weighted, sus, demographics)")
    extra = sorted(set(table) - set(DEFAULT_QUESTIONNAIRES))
    if extra:
        raise bad(f"questionnaires.{extra[0]}", f"unknown key (expected: {', '.join(DEFAULT_QUESTIONNAIRES)})")
    out = {**DEFAULT_QUESTIONNAIRES, **table}
    for key in ("tlx", "tlx_weighted", "sus"):
        if not isinstance(out[key], bool):
            raise bad(f"questionnaires.{key}", f"must be true or false, got {out[key]!r}")
    asked = out["demographics"]
    if not isinstance(asked, list) or not all(q in DEMOGRAPHICS for q in asked) or len(set(asked)) != len(asked):
        raise bad("questionnaires.demographics", f"must be a list of distinct questions from {', '.join(DEMOGRAPHICS)}")
    return out


def _check_distribution(key: str, value, bad) -> None:
    where = f"participants.population.{key}"
    if key not in _POPULATION_FIELDS:
        raise bad(where, f"unknown parameter (expected one of: {', '.join(sorted(_POPULATION_FIELDS))})")
    if key in _CHOICE_OVERRIDES:
        choices = _CHOICE_OVERRIDES[key]
        if value in choices and type(value) is type(choices[0]):
            return
        raise bad(where, f"must be one of {', '.join(map(str, choices))}, got {str(value)[:40]!r}")
    if is_number(value) and value > 0:
        return
    if isinstance(value, dict) and len(value) == 1:
        ((kind, args),) = value.items()
        if (
            kind in ("uniform", "lognormal")
            and isinstance(args, list)
            and len(args) == 2
            and all(is_number(a) for a in args)
        ):
            lo, hi = args
            if kind == "uniform" and 0 < lo < hi:
                return
            if kind == "lognormal" and lo > 0 and hi >= 0:
                return
    raise bad(where, "must be a positive number, {uniform = [low, high]} or {lognormal = [median, sigma]}")


def participant_params(spec: StudySpec, participant: str) -> ParticipantParams:
    """A participant's parameters: drawn once from the population by the study seed and their id (the same
    person in every session). The study's population overrides change the table they are drawn from: a
    distribution keeps the parameter's loading on the person's general speed and takes the person's own
    random number, so overriding a parameter with the table's own distribution changes nothing, and a value
    fixes it (a derived parameter follows the overrides of what it is made of)."""
    rng = participant_rng(spec.seed, participant, STREAM_STUDY_PARAMS)
    return draw_participant(participant, rng, overridden_population(spec))


def overridden_population(spec: StudySpec) -> dict:
    """The population table with the study's ``[participants.population]`` overrides in it."""
    table = dict(load_population(spec.population_path))
    for key in sorted(spec.population):
        value, row = spec.population[key], table[key]
        if isinstance(value, dict):
            ((kind, (a, b)),) = value.items()
            table[key] = dataclasses.replace(row, distribution=kind, args=(float(a), float(b)))
        else:
            fixed = value if key in _CHOICE_OVERRIDES else float(value)
            table[key] = dataclasses.replace(row, distribution="fixed", args=(fixed,))
    return table


def session_seed(spec: StudySpec, participant: str, interface: str, task: int) -> int:
    """A session's seed (object positions and the participant's noise), stable across runs and machines."""
    return zlib.crc32(f"{spec.seed}/{participant}/{interface}/{task}".encode())


def session_folder(spec: StudySpec, participant: str, interface: str, task: int) -> Path:
    return spec.folder / SESSION_DIR / participant / f"{interface}-task{task}"
