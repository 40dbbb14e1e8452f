"""The one way to build and run a session: every command (``session``, ``record``, ``study run``, ``study
record``, ``replay``, ``report --replays``, ``power``, ``population check``, the Dask engine) turns its
options into a :class:`SessionPlan` here and runs it with :func:`run_plan`.

A plan holds the session's inputs by value: arm, world, interface settings, task rules, participant, seed,
time step, practice counts, its source and (scripted) the participant's parameters or (replayed) the
recording's events, segment by segment. Its recording's header keeps all of them, so a recording replays
alone to the same ``trials.csv``, byte for byte; a caller that passes an arm, world or settings other than a
recording's is refused with the field that differs, never given a silently different answer.

Examples
--------
>>> plan = build_session("keyboard", trials=2, seed=3)
>>> plan.source, plan.config.rules.trials, plan.params is not None
('scripted', 2, True)
>>> run = run_plan(plan)
>>> [r.trial for r in run.trials]
[1, 2]
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from armcli.errors import ArmcliError, RecordingError
from armcli.formats.recording import (
    config_from_header,
    header_segments,
    header_settings,
    recording_header,
    write_recording,
)
from armcli.formats.session_meta import SOURCES, Segment, SessionMeta
from armcli.formats.toml_files import (
    arm_from_mapping,
    arm_to_mapping,
    load_arm,
    load_interface_settings,
    load_world,
    settings_to_mapping,
)
from armcli.formats.world import layout_from_mapping, layout_to_mapping
from armcli.kinematics import ArmSpec
from armcli.sim.layout import WorldLayout
from armcli.sim.participants import STREAM_SESSION_PARAMS, ParticipantParams, draw_participant, participant_rng
from armcli.sim.session import DEFAULT_DT_S, SessionConfig, SessionResult, run_session
from armcli.sim.tasks import TaskRules

#: What a live device is called in a segment, by interface.
LIVE_DEVICES = {"keyboard": "terminal keyboard", "joystick": "joystick (pygame)", "depth": "depth camera"}


@dataclass(frozen=True)
class SessionPlan:
    """A session checked and ready to run, its inputs by value.

    Attributes
    ----------
    arm, layout, settings
        The arm, the world and the interface's settings.
    config : SessionConfig
        Interface, task rules, participant, seed, time step, practice counts, first trial.
    source : str
        ``scripted``, ``recorded`` or ``human`` (a live device).
    device : str
        What gives the input (``scripted participant``, ``recording rec.jsonl``, ``terminal keyboard`` ...).
    params : ParticipantParams or None
        The scripted participant.
    voice_seed : int or None
        A scripted depth participant speaks through the recogniser with this voice seed.
    replayed : tuple of (Segment, list of events), or None
        A recording's segments and their events, replayed in turn.
    recording : dict or None
        The replayed recording's header.
    replayed_times : tuple of (list or None), or None
        Each replayed segment's input times (a live device's, see
        :attr:`~armcli.sim.session.SessionResult.input_times`), kept when the recording is written again.
    """

    arm: ArmSpec
    layout: WorldLayout
    settings: Any
    config: SessionConfig
    source: str
    device: str
    params: ParticipantParams | None = None
    voice_seed: int | None = None
    replayed: tuple[tuple[Segment, list], ...] | None = None
    recording: dict | None = None
    replayed_times: tuple | None = None
    #: A replay of this same session's earlier segments (to continue it): their sources are kept as they
    #: were, where a recording made elsewhere turns a person's segment into ``recorded``.
    same_session: bool = False

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ArmcliError(f"a session's source is one of {', '.join(SOURCES)}, not {self.source!r}")


@dataclass
class SessionRun:
    """A plan that ran: one result per segment (a replayed recording may hold several), with each segment
    as its recording's header will list it."""

    plan: SessionPlan
    parts: list[SessionResult]
    segments: list[Segment]

    @property
    def trials(self) -> list:
        return [r for part in self.parts for r in part.trials]

    @property
    def simulated_s(self) -> float:
        return self.parts[-1].simulated_s if self.parts else 0.0

    @property
    def result(self) -> SessionResult:
        """The last segment's result (a live session's, the one a screen shows)."""
        return self.parts[-1]

    def header(self) -> dict:
        """The recording header: the plan's inputs by value and every segment."""
        plan = self.plan
        config = dataclasses.replace(plan.config, first_trial=1, last_trial=None)
        return recording_header(plan.arm, plan.layout, config, plan.settings, self.segments)

    def session_meta(self, order: int, **more) -> SessionMeta:
        """The session.json of this run as a study session at ``order`` in its participant's interface
        order; ``more``: ``partial``, ``order_override``, ``abandoned``."""
        from armcli import __version__

        config = self.plan.config
        return SessionMeta(
            participant=config.participant,
            interface=config.interface,
            task=config.rules.task,
            order=order,
            practice=config.practice,
            seed=config.seed,
            segments=tuple(self.segments),
            simulated_s=self.simulated_s,
            armcli_version=__version__,
            tick_hz=round(1.0 / config.dt_s, 3),
            **more,
        )

    def write_recording(self, path: str | os.PathLike) -> None:
        """Write the session's recording (every segment) atomically."""
        parts = [(part.events, part.camera, part.input_times) for part in self.parts]
        events, camera, times = parts[-1]
        write_recording(path, self.header(), events, camera, earlier=parts[:-1], input_times=times)

    def write_or_keep(self, path: Path, what: str = "recording") -> None:
        """Write the recording to ``path``; when that fails (a full or read-only disk during a person's
        session), keep it whole in the user's temporary folder instead and raise an error naming both."""
        try:
            self.write_recording(path)
        except OSError as exc:
            raise ArmcliError(
                f"{path}: cannot write the {what} ({exc.strerror or exc}); {self.keep_unfiled()}"
            ) from None

    def keep_unfiled(self) -> str:
        """Keep the recording whole in the user's temporary folder (the last place left when the one asked
        for cannot be written); returns the sentence that says where, or that even that failed."""
        from armcli.formats.outputs import temporary_base, unfiled_place

        config = self.plan.config
        place = unfiled_place(temporary_base(), f"{config.participant}-{config.interface}-task{config.rules.task}")
        kept = place.with_name(place.name + ".jsonl")
        try:
            self.write_recording(kept)
        except OSError as exc:
            return f"nor could it be kept in {kept} ({exc.strerror or exc}): the session is lost"
        return f"the session is kept whole in {kept} (replay it with armcli session --recording)"


def _resolve(value, loader, kind: type):
    """An arm, world or settings object as given, or read from its file (None: the shipped one)."""
    return value if isinstance(value, kind) else loader(value)


def build_session(
    interface: str,
    *,
    arm: ArmSpec | str | os.PathLike | None = None,
    world: WorldLayout | str | os.PathLike | None = None,
    settings: Any = None,
    task: int = 1,
    trials: int = 15,
    time_limit_s: float = 60.0,
    participant: str = "P01",
    seed: int = 0,
    dt_s: float = DEFAULT_DT_S,
    practice: tuple[int, int] = (0, 0),
    first_trial: int = 1,
    source: str = "scripted",
    device: str | None = None,
    params: ParticipantParams | None = None,
    population=None,
    voice_seed: int | None = None,
) -> SessionPlan:
    """A session from its inputs: ``arm``, ``world`` and ``settings`` as objects or files (None: the shipped
    ones); a scripted participant's ``params``, else drawn from ``population`` (None: the shipped table) by
    the seed and participant id, as every scripted session is."""
    config = SessionConfig(
        interface, TaskRules(task, trials, float(time_limit_s)), participant, seed, dt_s, _pair(practice), first_trial
    )
    settings = _settings(interface, settings)
    if source == "scripted" and params is None:
        if population is None:
            from armcli.formats.population import load_population

            population = load_population()
        params = draw_participant(participant, participant_rng(seed, participant, STREAM_SESSION_PARAMS), population)
    if source != "scripted" and (params is not None or voice_seed is not None):
        raise ArmcliError(f"a {source} session has no scripted participant")
    return SessionPlan(
        _resolve(arm, load_arm, ArmSpec),
        _resolve(world, load_world, WorldLayout),
        settings,
        config,
        source,
        device or ("scripted participant" if source == "scripted" else LIVE_DEVICES.get(interface, "device")),
        params,
        voice_seed,
    )


def _settings(interface: str, settings: Any):
    """An interface's settings as given, or read from their file (None: the shipped ones)."""
    from armcli.interfaces import SETTINGS

    return settings if isinstance(settings, SETTINGS[interface]) else load_interface_settings(interface, settings)


def _pair(values) -> tuple[int, int]:
    """Practice counts as the (study, interface) pair a config holds (a list from a file or a job)."""
    study, interface = values
    return (study, interface)


def _first_difference(given: dict, recorded: dict, prefix: str = "") -> str | None:
    """The first field (dotted) where two mappings differ."""
    for key in sorted(set(given) | set(recorded)):
        a, b = given.get(key), recorded.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            inner = _first_difference(a, b, f"{prefix}{key}.")
            if inner:
                return inner
        elif a != b:
            return f"{prefix}{key} = {b!r}, not {a!r}"
    return None


def _agree(path, what: str, given: dict | None, recorded: dict) -> None:
    if given is None:
        return
    difference = _first_difference(given, recorded)
    if difference:
        raise ArmcliError(f"{path}: recorded with {what} {difference}")


#: The depth settings a reach calibration sets (:mod:`armcli.vision.webcam`).
REACH_FIELDS = ("x_range_m", "y_range_m", "z_range_m")


def _reach_calibrated(path, header: dict) -> bool:
    """Whether a recording's input box came from the participant's reach (a segment says so); its settings
    must then hold that very box (a RecordingError if not)."""
    calibrations = [s["reach_calibration"] for s in header.get("segments") or [] if s.get("reach_calibration")]
    for calibration in calibrations:
        for name in REACH_FIELDS:
            if list(calibration.get(name) or []) != list(header["settings"].get(name) or []):
                raise RecordingError(
                    f"{path}:1: the header's settings {name} {header['settings'].get(name)} is not the box its "
                    f"reach calibration made, {calibration.get(name)}"
                )
    return bool(calibrations)


def plan_replay(
    path: str | os.PathLike,
    *,
    interface: str | None = None,
    arm: ArmSpec | str | os.PathLike | None = None,
    world: WorldLayout | str | os.PathLike | None = None,
    settings: Any = None,
    expect: dict | None = None,
    option_prefix: str = "",
    participant: str | None = None,
    practice: tuple[int, int] | None = None,
    audio_anywhere: bool = False,
) -> SessionPlan:
    """A session replayed from its recording alone: arm, world and settings come from the header, by value.

    ``arm``, ``world`` and ``settings``, when given, must equal the header's (an error names the first field
    that differs); so must each ``expect`` entry (``task``, ``trials``, ``seed`` or ``time_limit`` -> value;
    None is not checked), named in the error with ``option_prefix`` (``--`` for a command's options).
    ``participant`` and ``practice`` relabel the replayed session (a study files it under its own id). A
    version-1 recording kept no settings: it replays with ``settings`` (None: the shipped ones).
    """
    from armcli.speech.replay import read_replay_segments

    header, parts, times = read_replay_segments(path, interface, audio_anywhere)
    recorded_arm = arm_from_mapping(header["arm"], f"{path}:1: header 'arm'")
    recorded_world = layout_from_mapping(header["world"], f"{path}:1: header 'world'")
    _agree(path, "another arm:", _given_mapping(arm, load_arm, ArmSpec, arm_to_mapping), arm_to_mapping(recorded_arm))
    _agree(
        path,
        "another world:",
        _given_mapping(world, load_world, WorldLayout, layout_to_mapping),
        layout_to_mapping(recorded_world),
    )
    kept = header_settings(header, str(path))
    calibrated = kept is not None and _reach_calibrated(path, header)
    if kept is None:  # a version-1 recording: the caller's settings, else the shipped ones
        kept = _settings(header["interface"], settings)
    elif settings is not None:
        given = settings_to_mapping(header["interface"], _settings(header["interface"], settings))
        recorded = header["settings"]
        if calibrated:  # the participant's own box, not the study's: the rest must agree
            given = {k: v for k, v in given.items() if k not in REACH_FIELDS}
            recorded = {k: v for k, v in recorded.items() if k not in REACH_FIELDS}
        _agree(path, "settings", given, recorded)
    recorded_options = {
        "task": header["task"],
        "trials": header["trials"],
        "seed": header["seed"],
        "time_limit": header["time_limit_s"],
    }
    for name, given_value in (expect or {}).items():
        if given_value is not None and given_value != recorded_options[name]:
            label = option_prefix + (name.replace("_", "-") if option_prefix else name)
            raise ArmcliError(f"{path}: recorded with {label} {recorded_options[name]}, not {given_value}")
    config = config_from_header(header, 0, first_trial=1, last_trial=None)
    changes: dict[str, Any] = {}
    if participant is not None:
        changes["participant"] = participant
    if practice is not None:
        changes["practice"] = _pair(practice)
    segments = header_segments(header)
    replayed = tuple(zip(segments, parts))
    return SessionPlan(
        recorded_arm,
        recorded_world,
        kept,
        dataclasses.replace(config, first_trial=segments[0].first_trial, **changes),
        "recorded",
        f"recording {Path(path).name}",
        replayed=replayed,
        recording=header,
        replayed_times=tuple(times),
    )


def _given_mapping(value, loader, kind: type, to_mapping) -> dict | None:
    if value is None:
        return None
    return to_mapping(_resolve(value, loader, kind))


def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def run_plan(
    plan: SessionPlan,
    *,
    progress: Callable[[int, int], None] | None = None,
    observer: Callable | None = None,
    live: Any = None,
    listener: Any = None,
) -> SessionRun:
    """Run a plan: a scripted participant, a live device (``live``, an event source; ``observer`` paces and
    draws it) or a recording's segments in turn. ``progress(done, trials)`` after each trial; a scripted
    depth participant with a ``voice_seed`` speaks through ``listener`` (default: a synthetic voice)."""
    if plan.replayed is not None:
        return _run_replay(plan, progress, observer)
    if (live is not None) != (plan.source == "human"):
        raise ArmcliError("a live device drives a human session, and only that")
    if listener is None and plan.voice_seed is not None:
        from armcli.speech.synth import SyntheticListener

        listener = SyntheticListener(plan.config.participant, plan.voice_seed)
    started = _utc_now() if plan.source == "human" else None
    result = run_session(
        plan.arm,
        plan.layout,
        plan.config,
        params=plan.params,
        settings=plan.settings,
        progress=progress,
        source=live,
        observer=observer,
        listener=listener,
    )
    segment = Segment(
        plan.source,
        plan.device,
        plan.config.first_trial,
        len(result.trials),
        started,
        _utc_now() if started else None,
        participant_params=None if plan.params is None else plan.params.as_dict(),
        speech_listener=result.listener,
    )
    return SessionRun(plan, [result], [segment])


def _run_replay(plan: SessionPlan, progress, observer) -> SessionRun:
    """Each segment of a recording replayed with its own first and last trial."""
    assert plan.replayed is not None and plan.recording is not None
    parts, segments = [], []
    for index, (segment, events) in enumerate(plan.replayed):
        config = config_from_header(
            plan.recording, index, participant=plan.config.participant, practice=plan.config.practice
        )
        if config.final_trial < config.first_trial:  # a segment stopped before it finished a trial
            result = SessionResult(config, plan.arm, plan.layout, [], list(events), 0.0, settings=plan.settings)
        else:
            result = run_session(
                plan.arm,
                plan.layout,
                config,
                recording=events,
                settings=plan.settings,
                progress=progress,
                observer=observer,
            )
        recorded_times = plan.replayed_times[index] if plan.replayed_times else None
        if recorded_times is not None:  # the device's times of the events this replay delivered
            result = dataclasses.replace(result, input_times=recorded_times[: len(result.events)])
        parts.append(result)
        # A person's segment replayed from a recording made elsewhere is recorded data, no longer live.
        source = "recorded" if segment.source == "human" and not plan.same_session else segment.source
        segments.append(dataclasses.replace(segment, source=source, trials=len(result.trials)))
    return SessionRun(plan, parts, segments)


def continue_run(earlier: SessionRun | None, run: SessionRun) -> SessionRun:
    """A continued session: the earlier segments (replayed from the session's recording) and the new one, as
    one run whose recording holds them all."""
    if earlier is None:
        return run
    follows = earlier.segments[-1].first_trial + len(earlier.parts[-1].trials)
    if run.plan.config.first_trial != follows:
        raise RecordingError(
            f"the new segment starts at trial {run.plan.config.first_trial}; the earlier ones end at trial "
            f"{follows - 1}"
        )
    return SessionRun(run.plan, earlier.parts + run.parts, earlier.segments + run.segments)


def earlier_segments_plan(
    path: str | os.PathLike, interface: str, settings: Any = None, trials: int | None = None
) -> SessionPlan:
    """The earlier part of a session to be continued, from its recording, its segments' sources kept (these
    are the same session's trials); ``settings`` for a version-1 recording, which kept none, and ``trials``
    (the session's trials so far) for its one segment, whose end it did not record."""
    plan = dataclasses.replace(plan_replay(path, interface=interface, settings=settings), same_session=True)
    assert plan.replayed is not None and plan.recording is not None
    last, events = plan.replayed[-1]
    if last.trials is not None or trials is None:
        return plan
    done = trials - sum(s.trials or 0 for s, _ in plan.replayed[:-1])
    ended = dataclasses.replace(last, trials=done)
    segments = [*plan.recording["segments"][:-1], ended.to_mapping()]
    return dataclasses.replace(
        plan, replayed=(*plan.replayed[:-1], (ended, events)), recording={**plan.recording, "segments": segments}
    )
