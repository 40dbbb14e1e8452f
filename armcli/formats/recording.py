"""Recordings: JSON Lines, a header then one input event per line (optionally gzip-compressed).

A recording is what a session's input source delivered; replayed, it gives the same trials. Readers raise
:class:`~armcli.errors.RecordingError` with ``file:line`` and what was expected.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import os
import zlib
from pathlib import Path
from typing import Any

from armcli.errors import ArmcliError, RecordingError
from armcli.events import EVENT_TYPES
from armcli.formats.atomic import atomic_write
from armcli.formats.names import check_name
from armcli.formats.session_meta import Segment
from armcli.formats.toml_files import arm_to_mapping, check_type, settings_from_mapping, settings_to_mapping
from armcli.formats.world import layout_to_mapping
from armcli.kinematics import ArmSpec
from armcli.sim.layout import WorldLayout
from armcli.sim.session import SessionConfig, SessionResult
from armcli.sim.tasks import TaskRules
from armcli.vision.gestures import GESTURES

RECORDING_FORMAT = "armcli.recording"
#: Version 2 keeps the interface settings, the practice counts, armcli's version and the segments (who made
#: which trials) in the header; a continued session's later segments follow a ``segment`` line.
#: Version 3 adds, on the input events of a live device that stamps its own (the station's page), when the
#: input happened (``happened_t``) and when it reached armcli (``arrived_t``) beside ``t``, the tick it was
#: applied at. A recording is written as version 2 unless it holds such times.
RECORDING_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
#: The optional fields of a version-3 input event: its device's times, s.
INPUT_TIME_FIELDS = ("happened_t", "arrived_t")
#: Event fields and their types, by event type. ``camera`` lines are logged state, skipped on replay.
_EVENT_FIELDS: dict[str, dict[str, type]] = {
    "key_down": {"key": str},
    "key_up": {"key": str},
    "joy_axis": {"axis": str, "value": float},
    "joy_button": {"button": int, "pressed": bool},
    "hand": {"x": float, "y": float, "z": float},
    "speech": {"token": str},
    "speech_audio": {"audio": str},
    "gesture": {"name": str},
    "camera": {"yaw_rad": float, "pitch_rad": float, "distance_m": float},
    "hand_landmarks": {"landmarks": list},
}


_HEADER_FIELDS: dict[str, type] = {
    "format": str,
    "version": int,
    "interface": str,
    "task": int,
    "trials": int,
    "time_limit_s": float,
    "seed": int,
    "participant": str,
    "dt_s": float,
    "arm": dict,
    "world": dict,
}
#: Version 2's further header fields.
_HEADER_FIELDS_V2: dict[str, type] = {"armcli_version": str, "practice": list, "settings": dict, "segments": list}


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def _landmarks(value, path, number) -> tuple:
    """21 points of 2 or 3 finite numbers each, as a tuple of tuples."""
    ok = (
        isinstance(value, list)
        and len(value) == 21
        and all(isinstance(p, list) and len(p) in (2, 3) and all(check_type(v, float) for v in p) for p in value)
    )
    if not ok:
        raise RecordingError(
            f"{path}:{number}: hand_landmarks field 'landmarks' must be 21 points of 2 or 3 finite numbers"
        )
    return tuple(tuple(float(v) for v in p) for p in value)


def recording_header(
    arm: ArmSpec,
    layout: WorldLayout,
    config: SessionConfig,
    settings=None,
    segments: list[Segment] | tuple[Segment, ...] | None = None,
) -> dict:
    """A recording's header line: everything the session ran, by value (interface, task rules, seed,
    participant, time step, practice counts, arm, world, interface settings), armcli's version, and its
    segments (who made which trials; default: one scripted segment from ``config.first_trial``)."""
    from armcli import __version__
    from armcli.interfaces import SETTINGS

    if settings is None:
        settings = SETTINGS[config.interface]()
    if segments is None:
        segments = [Segment("scripted", "scripted participant", config.first_trial)]
    return {
        "format": RECORDING_FORMAT,
        "version": RECORDING_VERSION,
        "armcli_version": __version__,
        "interface": config.interface,
        "task": config.rules.task,
        "trials": config.rules.trials,
        "time_limit_s": config.rules.time_limit_s,
        "seed": config.seed,
        "participant": config.participant,
        "dt_s": config.dt_s,
        "practice": list(config.practice),
        "arm": arm_to_mapping(arm),
        "world": layout_to_mapping(layout),
        "settings": settings_to_mapping(config.interface, settings),
        "segments": [s.to_mapping() for s in segments],
    }


def header_segments(header: dict) -> list[Segment]:
    """The segments a (checked) header lists."""
    return [Segment.from_mapping(s, "header") for s in header["segments"]]


def config_from_header(header: dict, segment: int = 0, **changes) -> SessionConfig:
    """The session a recording's header describes (interface, task rules, participant, seed, time step,
    practice), for its ``segment`` (0-based: its first and last trial); ``changes`` replace fields."""
    part = header_segments(header)[segment]
    last = None if part.trials is None else part.first_trial + part.trials - 1
    config = SessionConfig(
        header["interface"],
        TaskRules(header["task"], header["trials"], header["time_limit_s"]),
        header["participant"],
        header["seed"],
        header["dt_s"],
        practice=(header["practice"][0], header["practice"][1]),
        first_trial=part.first_trial,
        last_trial=last,
    )
    return dataclasses.replace(config, **changes) if changes else config


def session_header(result: SessionResult) -> dict:
    """The recording header of a session that ran, as one segment: scripted if it had a scripted
    participant, else a recording's replay."""
    config = result.config
    if result.params is not None:
        segment = Segment(
            "scripted",
            "scripted participant",
            config.first_trial,
            len(result.trials),
            participant_params=result.params.as_dict(),
            speech_listener=result.listener,
        )
    else:
        segment = Segment("recorded", "recording", config.first_trial, len(result.trials))
    return recording_header(result.arm, result.layout, result.config, result.settings, [segment])


def event_to_json(event, times: tuple | None = None) -> str:
    """One input event as a JSON line (without the newline); ``times``: its device's (happened_t, arrived_t)."""
    data: dict[str, Any] = {"t": event.t, "type": event.type}
    for name in _EVENT_FIELDS[event.type]:
        value = getattr(event, name)
        data[name] = [list(p) for p in value] if name == "landmarks" else value
    if times is not None:
        data.update(zip(INPUT_TIME_FIELDS, (round(float(v), 6) for v in times)))
    return json.dumps(data, allow_nan=False, separators=(",", ":"))


def write_recording(
    path: str | os.PathLike,
    header: dict,
    events: list,
    camera: list | tuple = (),
    earlier: list | tuple = (),
    input_times: list | None = None,
) -> None:
    """Write a recording atomically: the header line, then the events (and camera poses) in time order.

    ``earlier`` holds the events and camera poses of a continued session's earlier segments, as
    ``(events, camera)`` or ``(events, camera, input_times)``: each segment's lines come in turn, every
    later one after a ``segment`` line (its times start again from 0). ``input_times``: the device's
    (happened_t, arrived_t) of each event, in step with ``events``, or None. A path ending in ``.gz`` is
    written gzip-compressed (with no time stamp, so equal recordings give equal bytes).
    """
    parts = [(*part, None)[:3] for part in earlier] + [(events, camera, input_times)]
    if len(parts) != len(header.get("segments", [None])):
        raise ValueError(f"{len(parts)} segments of events for a header that lists {len(header['segments'])}")
    for part_events, _, times in parts:
        if times is not None and len(times) != len(part_events):
            raise ValueError(f"{len(times)} input times for {len(part_events)} events")
    if any(times is not None for _, _, times in parts):
        header = {**header, "version": 3}
    elif header.get("version") == 3:
        header = {**header, "version": 2}  # nothing of version 3's: readable by an armcli that reads 2
    lines = [json.dumps(header, allow_nan=False, sort_keys=False)]
    for index, (part_events, part_camera, times) in enumerate(parts):
        if index:
            lines.append(json.dumps({"t": 0.0, "type": "segment", "segment": index + 1}))
        lines += _segment_lines(part_events, part_camera, times)
    text = "\n".join(lines) + "\n"
    if str(path).endswith(".gz"):
        with atomic_write(path, "wb") as handle:
            with gzip.GzipFile(fileobj=handle, mode="wb", mtime=0, filename="") as packed:
                packed.write(text.encode("utf-8"))
    else:
        with atomic_write(path) as handle:
            handle.write(text)


def _segment_lines(events: list, camera: list | tuple, times: list | None = None) -> list[str]:
    cam = [{"t": c[0], "type": "camera", "yaw_rad": c[1], "pitch_rad": c[2], "distance_m": c[3]} for c in camera]
    merged = sorted([(e.t, 0, i) for i, e in enumerate(events)] + [(c["t"], 1, i) for i, c in enumerate(cam)])
    stamps = times if times is not None else [None] * len(events)
    return [
        event_to_json(events[i], stamps[i]) if kind == 0 else json.dumps(cam[i], allow_nan=False)
        for _, kind, i in merged
    ]


#: The most a recording may hold once decompressed, and the longest line, in bytes (a 15-trial session is
#: about 1-3 MB; a line of 21 landmarks about 1 kB); a bigger file is refused with the limit in the message.
MAX_RECORDING_BYTES = 256 * 1024 * 1024
MAX_LINE_BYTES = 1024 * 1024
#: The event types each interface's recordings may hold (``camera`` lines are logged state).
INTERFACE_EVENTS = {
    "keyboard": {"key_down", "key_up", "camera"},
    "joystick": {"joy_axis", "joy_button"},
    "depth": {"hand", "speech", "speech_audio", "gesture", "hand_landmarks"},
}
#: Key names a recording may hold: single printable characters and the named keys a terminal sends.
NAMED_KEYS = {"up", "down", "left", "right", "page_up", "page_down"}


#: How much of a recording is read at a time.
READ_CHUNK_BYTES = 2**20


def _read_capped(path: Path) -> bytes:
    """The file's bytes (decompressed when it ends in .gz), refusing more than :data:`MAX_RECORDING_BYTES`."""
    opener = gzip.open if path.suffix == ".gz" else open
    chunks, size = [], 0
    with opener(path, "rb") as handle:
        # In pieces: read(n) would allocate its whole n-byte buffer at once, 256 MB for a 3 kB file.
        while chunk := handle.read(READ_CHUNK_BYTES):
            size += len(chunk)
            if size > MAX_RECORDING_BYTES:
                raise RecordingError(f"{path}: more than {MAX_RECORDING_BYTES // 2**20} MB of recording (the limit)")
            chunks.append(chunk)
    return b"".join(chunks)


def _out_of_range(kind: str, data: dict) -> str | None:
    """What is wrong with an event's values (None if nothing): the ranges the interfaces define."""
    if kind in ("key_down", "key_up"):
        key = data["key"]
        if not (len(key) == 1 and key.isprintable()) and key not in NAMED_KEYS:
            return f"field 'key': {key!r} is not a key (one printable character, or {', '.join(sorted(NAMED_KEYS))})"
    elif kind == "joy_axis":
        if data["axis"] not in ("x", "y"):
            return f"field 'axis': must be 'x' or 'y', got {data['axis']!r}"
        if not -1.0 <= data["value"] <= 1.0:
            return f"field 'value': must be in [-1, 1], got {data['value']!r}"
    elif kind == "joy_button":
        if data["button"] not in (1, 2, 3, 4):
            return f"field 'button': must be 1-4, got {data['button']!r}"
    elif kind == "gesture":
        if data["name"] not in GESTURES:
            return f"field 'name': must be one of {', '.join(GESTURES)}, got {data['name']!r}"
    elif kind == "hand":
        if any(abs(data[a]) > 10.0 for a in ("x", "y", "z")):
            return "position: each coordinate must be within 10 m of the camera"
    elif kind in ("speech", "speech_audio"):
        text = data["token" if kind == "speech" else "audio"]
        if not text or len(text) > 1000 or not text.isprintable():
            return "field: must be a line of 1-1000 printable characters"
    return None


def read_recording(path: str | os.PathLike, interface: str | None = None) -> tuple[dict, list]:
    """Read and validate a one-segment recording; returns (header, input events in order). A continued
    session's recording (several segments) is read with :func:`read_recording_segments`.

    Raises
    ------
    RecordingError
        ``file:line: ...`` for a missing, damaged or too large file, a truncated, too long or non-JSON line,
        a wrong format or schema version, an unknown event type or one the interface does not take, a
        missing, mistyped or out-of-range field, a NaN or infinity, a time stamp that goes back, or (with
        ``interface``) a recording made with another interface.
    """
    header, parts = read_recording_segments(path, interface)
    if len(parts) != 1:
        raise RecordingError(f"{path}: a continued session's recording of {len(parts)} segments; replay it whole")
    return header, parts[0]


def _lines(path: Path) -> list[str]:
    """The file's lines, each checked for length; a missing, damaged or truncated file is a RecordingError."""
    try:
        text = _read_capped(path).decode("utf-8")
    except FileNotFoundError:
        raise RecordingError(f"{path}: file not found") from None
    except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
        raise RecordingError(f"{path}: damaged gzip file ({exc})") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a folder, not a recording") from None
    except UnicodeDecodeError as exc:
        raise RecordingError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc}") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    elif lines:
        raise RecordingError(f"{path}:{len(lines)}: truncated line (no newline at the end of the file)")
    if not lines:
        raise RecordingError(f"{path}:1: empty file, expected a header line")
    for number, line in enumerate(lines, start=1):
        if len(line) > MAX_LINE_BYTES:
            raise RecordingError(f"{path}:{number}: line longer than {MAX_LINE_BYTES // 1024} kB (the limit)")
    return lines


def _parse(path: Path, number: int, line: str) -> dict:
    try:
        data = json.loads(line, parse_constant=_reject_constant)
    except ValueError as exc:
        raise RecordingError(f"{path}:{number}: not valid JSON ({exc})") from None
    except RecursionError:
        raise RecordingError(f"{path}:{number}: JSON nested too deep") from None
    if not isinstance(data, dict):
        raise RecordingError(f"{path}:{number}: expected a JSON object")
    return data


def _v1_as_v2(header: dict) -> dict:
    """A version-1 header in version 2's shape: no practice counts, no settings (None: unknown), and one
    segment to the session's end, scripted when it names the participant's parameters."""
    scripted = "participant_params" in header
    segment = Segment(
        "scripted" if scripted else "recorded",
        "scripted participant" if scripted else "recording",
        header.get("first_trial", 1) if check_type(header.get("first_trial", 1), int) else 0,
        participant_params=header.get("participant_params"),
        speech_listener=header.get("speech_listener"),
        microphone_audio=header.get("microphone_audio"),
    )
    return {**header, "practice": [0, 0], "settings": None, "segments": [segment.to_mapping()]}


def check_header(header: dict, path: Path | str, interface: str | None = None) -> dict:
    """A recording's header checked (version 1 read in version 2's shape); RecordingError ``file:1: ...``."""
    if header.get("format") != RECORDING_FORMAT:
        raise RecordingError(f"{path}:1: not an armcli recording (format {header.get('format')!r})")
    if header.get("version") not in READABLE_VERSIONS:
        raise RecordingError(
            f"{path}:1: schema version {header.get('version')!r}; armcli reads versions "
            f"{', '.join(map(str, READABLE_VERSIONS))}"
        )
    for name, expected in {**_HEADER_FIELDS, **(_HEADER_FIELDS_V2 if header["version"] >= 2 else {})}.items():
        if not check_type(header.get(name), expected):
            raise RecordingError(f"{path}:1: header field '{name}' missing or not a {expected.__name__}")
    if header["interface"] not in INTERFACE_EVENTS:
        raise RecordingError(f"{path}:1: header field 'interface': unknown interface {header['interface']!r}")
    if interface is not None and header["interface"] != interface:
        raise RecordingError(f"{path}:1: recorded with interface '{header['interface']}', not '{interface}'")
    if header["version"] == 1:
        header = _v1_as_v2(header)
    practice = header["practice"]
    if len(practice) != 2 or not all(check_type(n, int) and n >= 0 for n in practice):
        raise RecordingError(f"{path}:1: header field 'practice': must be [study, interface], whole numbers >= 0")
    try:  # the same bounds as a session that is run, so that a replay cannot run away
        # a name, as --participant must be: it names folders, pages and tables (`../..`, an escape sequence)
        check_name(header["participant"], "participant")
        segments = [Segment.from_mapping(s, f"{path}:1: header") for s in header["segments"]]
        _check_segments(segments, header["trials"])
        for index in range(len(segments)):
            config_from_header(header, index)
        header_settings(header, str(path))
    except ArmcliError as exc:
        raise RecordingError(f"{path}:1: header: {str(exc).removeprefix(f'{path}:1: header: ')}") from None
    return header


def _check_segments(segments: list[Segment], trials: int) -> None:
    if not segments:
        raise RecordingError("field 'segments': lists no segment")
    for before, after in zip(segments, segments[1:]):
        if before.trials is None or after.first_trial != before.first_trial + before.trials:
            raise RecordingError(
                f"field 'segments': segment from trial {after.first_trial} does not follow the one before it"
            )
    last = segments[-1]
    if last.trials is not None and last.first_trial + last.trials - 1 > trials:
        raise RecordingError(f"field 'segments': the last segment runs past trial {trials}")


def header_settings(header: dict, source: str):
    """The interface settings a header keeps (None for a version-1 recording, which kept none)."""
    if header.get("settings") is None:
        return None
    return settings_from_mapping(header["interface"], header["settings"], f"{source}:1: header 'settings'")


def read_recording_segments(path: str | os.PathLike, interface: str | None = None) -> tuple[dict, list[list]]:
    """Read and validate a recording of one or more segments; returns (header, each segment's input events
    in order). The errors are :func:`read_recording`'s; a version-1 header comes in version 2's shape."""
    header, parts, _ = read_recording_timed(path, interface)
    return header, parts


def read_recording_timed(
    path: str | os.PathLike, interface: str | None = None
) -> tuple[dict, list[list], list[list | None]]:
    """:func:`read_recording_segments`, with each segment's input times: a list of (happened_t, arrived_t)
    in step with its events, or None for a segment whose events carry none (every version before 3)."""
    path = Path(path)
    lines = _lines(path)
    header = check_header(_parse(path, 1, lines[0]), path, interface)
    allowed = INTERFACE_EVENTS[header["interface"]]
    timed = header["version"] >= 3
    parts: list[list] = [[]]
    times: list[list] = [[]]
    last_t = 0.0
    for number, line in enumerate(lines[1:], start=2):
        data = _parse(path, number, line)
        if data.get("type") == "segment":
            if data != {"t": 0.0, "type": "segment", "segment": len(parts) + 1}:
                raise RecordingError(f"{path}:{number}: expected segment {len(parts) + 1}'s line, got {line[:80]}")
            parts.append([])
            times.append([])
            last_t = 0.0
            continue
        stamps = _input_times(path, number, data) if timed else None
        event = _event(path, number, data, allowed, header["interface"], last_t)
        last_t = data["t"]
        if event is not None:
            parts[-1].append(event)
            times[-1].append(stamps)
    if len(parts) != len(header["segments"]):
        raise RecordingError(
            f"{path}: holds {len(parts)} segment(s) of events; its header lists {len(header['segments'])}"
        )
    return header, parts, [None if any(s is None for s in part) or not part else part for part in times]


def _input_times(path: Path, number: int, data: dict) -> tuple[float, float] | None:
    """A version-3 event's (happened_t, arrived_t), taken off ``data``; None when it has neither."""
    given = [name in data for name in INPUT_TIME_FIELDS]
    if not any(given):
        return None
    if not all(given):
        missing = INPUT_TIME_FIELDS[given.index(False)]
        raise RecordingError(f"{path}:{number}: an event with input times needs both; '{missing}' is missing")
    values = [data.pop(name) for name in INPUT_TIME_FIELDS]
    for name, value in zip(INPUT_TIME_FIELDS, values):
        if not check_type(value, float) or value < 0:
            raise RecordingError(f"{path}:{number}: '{name}' must be a finite time >= 0, got {value!r}")
    happened, arrived = (float(v) for v in values)
    if happened > arrived:
        raise RecordingError(f"{path}:{number}: happened_t {happened} is after arrived_t {arrived}")
    return happened, arrived


def _shown(value: object) -> str:
    """A value from a file as an error shows it: its repr, cut to 80 characters."""
    text = repr(value)
    return text if len(text) <= 80 else f"{text[:60]}... ({len(text):,} characters)"


def _event(path: Path, number: int, data: dict, allowed: set, interface: str, last_t: float):
    """One event line checked; the event (None for a logged camera pose)."""
    kind = data.get("type")
    if not isinstance(kind, str) or kind not in _EVENT_FIELDS:  # a list or an object is not hashable
        raise RecordingError(f"{path}:{number}: unknown event type {_shown(kind)}")
    stamp = data.get("t")
    t = float(stamp) if isinstance(stamp, (int, float)) and check_type(stamp, float) else -1.0
    if t < 0:
        raise RecordingError(f"{path}:{number}: 't' must be a finite time >= 0, got {stamp!r}")
    if t < last_t:
        raise RecordingError(f"{path}:{number}: time goes back ({t} after {last_t})")
    fields = _EVENT_FIELDS[kind]
    for name, ftype in fields.items():
        if not check_type(data.get(name), ftype):
            raise RecordingError(
                f"{path}:{number}: {kind} field '{name}' missing or not a finite "
                f"{ftype.__name__}, got {data.get(name)!r}"
            )
    extra = sorted(set(data) - set(fields) - {"t", "type"})
    if extra:
        raise RecordingError(f"{path}:{number}: {kind} has unknown field '{extra[0]}'")
    if kind not in allowed:
        raise RecordingError(f"{path}:{number}: a {kind} event in a {interface} recording")
    wrong = _out_of_range(kind, data)
    if wrong:
        raise RecordingError(f"{path}:{number}: {kind} {wrong}")
    if kind == "camera":
        return None
    if kind == "hand_landmarks":
        return EVENT_TYPES[kind](t, _landmarks(data["landmarks"], path, number))
    return EVENT_TYPES[kind](
        t, *(data[name] if ftype is not float else float(data[name]) for name, ftype in fields.items())
    )
