"""A session's record: ``session.json`` (what the session was, where its trials came from, the SHA-256 of
its files) and the segments a recording's header lists, as versioned dataclasses written and read here only.

A session is one or more *segments*: a live session stopped early and finished later (``study record
--continue``), perhaps by another source, has two. Each segment says who made its trials (its ``source``:
``human``, a person at a live device; ``recorded``, a person's recording made elsewhere and replayed;
``scripted``, a simulated operator), with which device, when (wall clock, UTC; None for a simulation, so that
its files are the same bytes on every run) and which trials.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from armcli.errors import FormatError
from armcli.formats.atomic import atomic_write
from armcli.formats.fields import Fields

#: Who made a segment's trials: a person at a live device, a person's recording replayed, a simulated operator.
SOURCES = ("human", "recorded", "scripted")
#: What session.json v1 called each source (armcli 0.x before the schema): read as the source on the right.
_V1_SOURCES = {"live": "human", "recording": "recorded", "scripted": "scripted", "rehearsal": None}

SESSION_META = "session.json"
SESSION_FORMAT = "armcli.session"
SESSION_VERSION = 2


@dataclass(frozen=True)
class Segment:
    """One uninterrupted run of a session's trials.

    Attributes
    ----------
    source : str
        ``human``, ``recorded`` or ``scripted`` (:data:`SOURCES`).
    device : str
        What gave the input (``terminal keyboard``, ``scripted participant``, ``recording rec.jsonl`` ...).
    first_trial : int
        The segment's first trial.
    trials : int or None
        Trials it completed (None: every one to the session's end; a version-1 recording does not say).
    started_utc, ended_utc : str or None
        Wall-clock start and end (``YYYY-MM-DD HH:MM:SS UTC``); None for a simulated segment.
    participant_params : dict or None
        The scripted participant's parameters (scripted segments).
    speech_listener : dict or None
        The voice and recogniser a scripted participant spoke through.
    microphone_audio : str or None
        The WAV file of a live segment's microphone, beside the recording.
    timing : dict or None
        A station segment's timing: ticks run late (more than one tick behind the wall clock), the
        page's input-to-state round trip (median and 99th percentile, ms) and its frames per second.
    reach_calibration : dict or None
        A depth segment whose input box was calibrated from the participant's reach (the station's webcam):
        ``x_range_m``, ``y_range_m``, ``z_range_m`` (the box the recording's settings hold), the
        ``frames`` it was made from and its ``seconds``. The study's own box is then not the one used.
    speech_enrollment : dict or None
        A segment whose recogniser was adapted to the participant's voice: ``audio`` (the enrollment
        screen's WAV, beside the recording), ``prompts`` (each confirmed prompt's ``say``, ``start_s`` and
        ``end_s`` in that audio), ``adapted`` and the adaptation's ``strength``.
    """

    source: str
    device: str
    first_trial: int = 1
    trials: int | None = None
    started_utc: str | None = None
    ended_utc: str | None = None
    participant_params: dict | None = None
    speech_listener: dict | None = None
    microphone_audio: str | None = None
    timing: dict | None = None
    reach_calibration: dict | None = None
    speech_enrollment: dict | None = None

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise FormatError(f"segment source must be one of {', '.join(SOURCES)}, got {self.source!r}")

    @property
    def simulated(self) -> bool:
        """Whether a simulated operator made these trials."""
        return self.source == "scripted"

    def to_mapping(self) -> dict[str, Any]:
        """The segment as JSON-ready values (fields that are None left out)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    @classmethod
    def from_mapping(cls, data: Any, where: str) -> Segment:
        """A segment from its mapping; a bad field is a FormatError naming ``where`` and the field."""
        fields = Fields(data, where, "segment.")
        fields.only(f.name for f in dataclasses.fields(cls))
        optional = {name: fields.text(name, None, optional=True) for name in ("started_utc", "ended_utc")}
        return cls(
            source=fields.choice("source", SOURCES),
            device=fields.text("device"),
            first_trial=fields.whole("first_trial", 1, low=1),
            trials=None if data.get("trials") is None else fields.whole("trials", low=0),
            participant_params=fields.table("participant_params", None, optional=True),
            speech_listener=fields.table("speech_listener", None, optional=True),
            microphone_audio=fields.text("microphone_audio", None, optional=True, longest=1000),
            timing=fields.table("timing", None, optional=True),
            reach_calibration=fields.table("reach_calibration", None, optional=True),
            speech_enrollment=fields.table("speech_enrollment", None, optional=True),
            **optional,
        )


@dataclass(frozen=True)
class Abandoned:
    """An attempt at a session that was run again from its first trial (``study record --redo``): its files
    are kept in the session's folder under ``kept_in``, its trials and segments listed here."""

    kept_in: str
    trials: int
    segments: tuple[Segment, ...] = ()

    def to_mapping(self) -> dict[str, Any]:
        return {"kept_in": self.kept_in, "trials": self.trials, "segments": [s.to_mapping() for s in self.segments]}

    @classmethod
    def from_mapping(cls, data: Any, where: str) -> Abandoned:
        fields = Fields(data, where, "abandoned.")
        fields.only(("kept_in", "trials", "segments"))
        segments = data.get("segments", [])
        if not isinstance(segments, list):
            raise fields.fail("segments", "must be a list of segments")
        return cls(
            kept_in=fields.text("kept_in"),
            trials=fields.whole("trials", low=0),
            segments=tuple(Segment.from_mapping(s, where) for s in segments),
        )


def session_source(segments: list[Segment] | tuple[Segment, ...]) -> str:
    """A session's source: its segments' one source, or ``mixed`` when they differ."""
    kinds = {s.source for s in segments}
    return kinds.pop() if len(kinds) == 1 else "mixed"


@dataclass(frozen=True)
class SessionMeta:
    """What ``session.json`` says of a study session (version 2).

    Attributes
    ----------
    participant, interface, task
        Which session.
    order : int
        The interface's position in the participant's order (1 = first).
    practice : (int, int)
        Timed trials the participant did before this session: in the study, and with this interface.
    seed : int
        The session's seed (object positions, the scripted participant's noise).
    segments : tuple of Segment
        Who made the trials, in order (see :class:`Segment`).
    simulated_s : float
        Simulated time at the end of the last segment, s.
    partial : bool
        Stopped before its last trial (a live session ended early); its trials are kept.
    order_override : bool
        Recorded out of the counterbalanced order.
    abandoned : tuple of Abandoned
        Earlier attempts run again from their first trial, their files kept beside (see :class:`Abandoned`).
    armcli_version : str
    tick_hz : float
        The simulation's (and a live screen's) rate, Hz.
    files : dict
        File name -> SHA-256 of every other file in the folder: what makes the session complete.
    """

    participant: str
    interface: str
    task: int
    order: int
    practice: tuple[int, int]
    seed: int
    segments: tuple[Segment, ...]
    simulated_s: float
    armcli_version: str
    tick_hz: float = 60.0
    partial: bool = False
    order_override: bool = False
    abandoned: tuple[Abandoned, ...] = ()
    files: dict = field(default_factory=dict)

    @property
    def source(self) -> str:
        """``human``, ``recorded``, ``scripted``, or ``mixed`` (see :func:`session_source`)."""
        return session_source(self.segments)

    def to_mapping(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["practice"] = {"study": self.practice[0], "interface": self.practice[1]}
        data["segments"] = [s.to_mapping() for s in self.segments]
        data["abandoned"] = [a.to_mapping() for a in self.abandoned]
        if not self.abandoned:
            del data["abandoned"]
        return {"format": SESSION_FORMAT, "version": SESSION_VERSION, "source": self.source, **data}

    @classmethod
    def from_mapping(cls, data: Any, where: str) -> SessionMeta:
        """Read a version-2 mapping, or a version-1 one (armcli before the schema)."""
        if isinstance(data, dict) and "format" not in data:
            return _from_v1(data, where)
        fields = Fields(data, where)
        fields.only([f.name for f in dataclasses.fields(cls)] + ["format", "version", "source"])
        if fields.choice("format", [SESSION_FORMAT]) and fields.whole("version") != SESSION_VERSION:
            raise fields.fail("version", f"armcli reads version {SESSION_VERSION} (and 1), got {data['version']!r}")
        practice = fields.sub("practice")
        segments, abandoned = data.get("segments"), data.get("abandoned", [])
        if not isinstance(segments, list) or not segments:
            raise fields.fail("segments", "must be a list of one or more segments")
        if not isinstance(abandoned, list):
            raise fields.fail("abandoned", "must be a list of earlier attempts")
        return cls(
            participant=fields.text("participant"),
            interface=fields.text("interface"),
            task=fields.whole("task", low=1),
            order=fields.whole("order", low=1),
            practice=(practice.whole("study", low=0), practice.whole("interface", low=0)),
            seed=fields.whole("seed", low=0),
            segments=tuple(Segment.from_mapping(s, where) for s in segments),
            simulated_s=fields.number("simulated_s", low=0),
            armcli_version=fields.text("armcli_version"),
            tick_hz=fields.number("tick_hz", 60.0, low=0, low_open=True),
            partial=fields.flag("partial", False),
            order_override=fields.flag("order_override", False),
            abandoned=tuple(Abandoned.from_mapping(a, where) for a in abandoned),
            files=fields.table("files", {}),
        )


def _from_v1(data: dict, where: str) -> SessionMeta:
    """session.json as armcli wrote it before version 2: one segment, its source named the old way (a
    ``rehearsal`` was a scripted participant or a recording, which its ``device`` says)."""
    fields = Fields(data, where)
    old = fields.text("source", "scripted")
    source = _V1_SOURCES.get(old, "recorded")
    named = fields.text("device") if data.get("device") not in (None, "") else None
    device = named or {"scripted": "scripted participant"}.get(old, old)
    if source is None:
        source = "scripted" if device == "scripted participant" else "recorded"
    earlier = data.get("practice_trials_before") or {}
    if not isinstance(earlier, dict):
        raise fields.fail("practice_trials_before", "must be a table of trial counts")
    before = Fields(earlier, f"{where}: practice_trials_before")
    return SessionMeta(
        participant=fields.text("participant"),
        interface=fields.text("interface"),
        task=fields.whole("task", low=1),
        order=fields.whole("order", 1, low=1),
        practice=(before.whole("study", 0, low=0), before.whole("interface", 0, low=0)),
        seed=fields.whole("seed", 0, low=0),
        # v1 stamped it when filed
        segments=(Segment(source, device, ended_utc=fields.text("recorded_utc", None, optional=True)),),
        simulated_s=fields.number("simulated_s", 0.0, low=0),
        armcli_version=str(data.get("armcli_version", "unknown")),
        tick_hz=fields.number("tick_hz", 60.0, low=0, low_open=True),
        partial=fields.flag("partial", False),
        order_override=fields.flag("order_override", False),
        files=fields.table("files", {}),
    )


def write_session_meta(folder: str | os.PathLike, meta: SessionMeta, digests: dict[str, str]) -> Path:
    """Write ``session.json`` into a session folder, atomically, with ``digests`` (file name -> SHA-256) as
    its ``files``."""
    path = Path(folder) / SESSION_META
    data = dataclasses.replace(meta, files=dict(sorted(digests.items()))).to_mapping()
    with atomic_write(path) as handle:
        handle.write(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return path


def read_session_meta(folder: str | os.PathLike) -> SessionMeta:
    """Read a session folder's ``session.json`` (version 2, or 1); FormatError naming the file and field."""
    path = Path(folder) / SESSION_META
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FormatError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise FormatError(f"{path}: unreadable ({exc})") from None
    return SessionMeta.from_mapping(data, str(path))
