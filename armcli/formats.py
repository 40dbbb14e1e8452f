"""Every on-disk format armcli reads or writes: versioned, validated on read, written atomically.

Readers raise :class:`~armcli.errors.FormatError` (or a named subclass) whose message starts with the file
and, where it applies, the line or field: ``data/arms/bad.toml: field 'link_lengths_m': must be > 0``.
"""

from __future__ import annotations

import math
import os
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .errors import ArmSpecError, FormatError
from .kinematics import ArmSpec

ARM_FORMAT_VERSION = 1
_ARM_FIELDS = {
    "format_version": int,
    "name": str,
    "base_height_m": float,
    "link_lengths_m": list,
    "yaw_limits_rad": list,
    "pitch_limits_rad": list,
    "speed_limits_rad_s": list,
    "end_effector_radius_m": float,
    "home_rad": list,
}

#: The arm shipped with armcli and used when no ``--arm`` is given.
DEFAULT_ARM_PATH = Path(__file__).resolve().parent.parent / "data" / "arms" / "titan4.toml"


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is a FormatError naming the file and line."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise FormatError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise FormatError(f"{path}: is a folder, not a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(_toml_error(path, exc)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: cannot read: {exc}") from None


def _toml_error(path: Path, exc: tomllib.TOMLDecodeError) -> str:
    """``file:line: not valid TOML: reason (column N)`` from tomllib's ``reason (at line L, column N)``."""
    import re

    match = re.search(r"^(.*) \(at line (\d+), column (\d+)\)$", str(exc))
    if match is None:
        return f"{path}: not valid TOML: {exc}"
    reason, line, column = match.groups()
    return f"{path}:{line}: not valid TOML: {reason} (column {column})"


def arm_from_mapping(data: dict[str, Any], source: str = "<arm>") -> ArmSpec:
    """Build an :class:`ArmSpec` from the mapping of an arm file, checking every field.

    Raises
    ------
    ArmSpecError
        Naming ``source`` and the field: unknown or missing keys, wrong types, values out of range.
    """
    unknown = sorted(set(data) - set(_ARM_FIELDS))
    if unknown:
        raise ArmSpecError(unknown[0], f"unknown key (expected one of: {', '.join(_ARM_FIELDS)})", source)
    missing = [key for key in _ARM_FIELDS if key not in data]
    if missing:
        raise ArmSpecError(missing[0], "missing", source)
    version = data["format_version"]
    if version != ARM_FORMAT_VERSION:
        raise ArmSpecError("format_version", f"armcli reads version {ARM_FORMAT_VERSION}, got {version!r}", source)
    if not isinstance(data["name"], str) or not data["name"]:
        raise ArmSpecError("name", "must be a non-empty string", source)

    def number(key: str) -> float:
        return _number(data[key], key, source)

    def numbers(key: str, count: int) -> tuple[float, ...]:
        value = data[key]
        if not isinstance(value, list) or len(value) != count:
            raise ArmSpecError(key, f"must be a list of {count} numbers, got {value!r}", source)
        return tuple(_number(v, f"{key}[{i}]", source) for i, v in enumerate(value))

    pitch = data["pitch_limits_rad"]
    if not isinstance(pitch, list) or len(pitch) != 3:
        raise ArmSpecError("pitch_limits_rad", f"must be 3 [lower, upper] pairs, got {pitch!r}", source)
    pairs = []
    for i, pair in enumerate(pitch):
        if not isinstance(pair, list) or len(pair) != 2:
            raise ArmSpecError(f"pitch_limits_rad[{i}]", f"must be [lower, upper], got {pair!r}", source)
        pairs.append(tuple(_number(v, f"pitch_limits_rad[{i}]", source) for v in pair))
    try:
        return ArmSpec(
            name=data["name"],
            base_height_m=number("base_height_m"),
            link_lengths_m=numbers("link_lengths_m", 3),
            yaw_limits_rad=numbers("yaw_limits_rad", 2),
            pitch_limits_rad=tuple(pairs),
            speed_limits_rad_s=numbers("speed_limits_rad_s", 4),
            end_effector_radius_m=number("end_effector_radius_m"),
            home_rad=numbers("home_rad", 4),
        )
    except ArmSpecError as exc:
        raise ArmSpecError(exc.field, str(exc).split(": ", 1)[1], source) from None


def _number(value: Any, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArmSpecError(key, f"must be a number, got {value!r}", source)
    if not math.isfinite(value):
        raise ArmSpecError(key, f"must be finite, got {value!r}", source)
    return float(value)


def load_arm(path: str | os.PathLike | None = None) -> ArmSpec:
    """Read and validate an arm file (TOML); ``None`` reads the shipped default, ``titan4``."""
    path = Path(path) if path is not None else DEFAULT_ARM_PATH
    return arm_from_mapping(read_toml(path), str(path))


@contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Build a folder under a temporary name beside ``path`` and rename it into place only on success,
    replacing any folder already there. A crash part way leaves the old folder (or none), plus at most a
    hidden ``.<name>.*.tmp`` staging folder that the next run may delete."""
    import shutil
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield staging
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(staging, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _read_umask() -> int:
    current = os.umask(0)   # reading the umask means setting it; it is put back at once
    os.umask(current)
    return current


# Read once, at import: setting the umask (even back) while other threads create files would be a race.
_UMASK = _read_umask()


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[Any]:
    """Write ``path`` through a temporary file in the same folder, renamed into place only on success.

    A crash or Ctrl-C part way leaves the old file (or none) and no partial one. The file gets the
    permissions a plain ``open`` would give it (the temporary file's are owner-only).
    """
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": ""})) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def arm_to_mapping(spec: ArmSpec) -> dict[str, Any]:
    """The arm as the mapping of an arm file (the inverse of :func:`arm_from_mapping`)."""
    return {
        "format_version": ARM_FORMAT_VERSION,
        "name": spec.name,
        "base_height_m": spec.base_height_m,
        "link_lengths_m": list(spec.link_lengths_m),
        "yaw_limits_rad": list(spec.yaw_limits_rad),
        "pitch_limits_rad": [list(p) for p in spec.pitch_limits_rad],
        "speed_limits_rad_s": list(spec.speed_limits_rad_s),
        "end_effector_radius_m": spec.end_effector_radius_m,
        "home_rad": list(spec.home_rad),
    }


# ------------------------------------------------------------------------------------------------------
# World files
# ------------------------------------------------------------------------------------------------------

DEFAULT_WORLD_PATH = DEFAULT_ARM_PATH.parent.parent / "worlds" / "default.toml"


def load_world(path: str | os.PathLike | None = None):
    """Read and validate a world file (TOML); ``None`` reads ``data/worlds/default.toml``."""
    from .layout import layout_from_mapping

    path = Path(path) if path is not None else DEFAULT_WORLD_PATH
    return layout_from_mapping(read_toml(path), str(path))


# ------------------------------------------------------------------------------------------------------
# Recordings: JSON Lines, a header then one input event per line
# ------------------------------------------------------------------------------------------------------

RECORDING_FORMAT = "armcli.recording"
RECORDING_VERSION = 1
#: Event fields and their types, by event type. ``camera`` lines are logged state, skipped on replay.
_EVENT_FIELDS = {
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
_HEADER_FIELDS = {"format": str, "version": int, "interface": str, "task": int, "trials": int,
                  "time_limit_s": float, "seed": int, "participant": str, "dt_s": float, "arm": dict,
                  "world": dict}


class RecordingError(FormatError):
    """A recording is malformed: the message gives file:line and what was expected."""


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def _check_type(value: Any, kind: type) -> bool:
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def _landmarks(value, path, number) -> tuple:
    """21 points of 2 or 3 finite numbers each, as a tuple of tuples."""
    ok = isinstance(value, list) and len(value) == 21 and all(
        isinstance(p, list) and len(p) in (2, 3) and all(_check_type(v, float) for v in p) for p in value)
    if not ok:
        raise RecordingError(f"{path}:{number}: hand_landmarks field 'landmarks' must be 21 points of 2 or 3 "
                             "finite numbers")
    return tuple(tuple(float(v) for v in p) for p in value)


def event_to_json(event) -> str:
    """One input event as a JSON line (without the newline)."""
    import json

    data = {"t": event.t, "type": event.type}
    for name in _EVENT_FIELDS[event.type]:
        value = getattr(event, name)
        data[name] = [list(p) for p in value] if name == "landmarks" else value
    return json.dumps(data, allow_nan=False, separators=(",", ":"))


def write_recording(path: str | os.PathLike, header: dict, events: list, camera: list = ()) -> None:
    """Write a recording atomically: the header line, then the events (and camera poses) in time order.

    A path ending in ``.gz`` is written gzip-compressed (with no time stamp, so equal recordings give equal
    bytes).
    """
    import gzip
    import json

    lines = [json.dumps(header, allow_nan=False, sort_keys=False)]
    cam = [{"t": c[0], "type": "camera", "yaw_rad": c[1], "pitch_rad": c[2], "distance_m": c[3]} for c in camera]
    merged = sorted([(e.t, 0, i) for i, e in enumerate(events)] + [(c["t"], 1, i) for i, c in enumerate(cam)])
    for _, kind, i in merged:
        lines.append(event_to_json(events[i]) if kind == 0 else json.dumps(cam[i], allow_nan=False))
    text = "\n".join(lines) + "\n"
    if str(path).endswith(".gz"):
        with atomic_write(path, "wb") as handle:
            with gzip.GzipFile(fileobj=handle, mode="wb", mtime=0, filename="") as packed:
                packed.write(text.encode("utf-8"))
    else:
        with atomic_write(path) as handle:
            handle.write(text)


def read_recording(path: str | os.PathLike, interface: str | None = None) -> tuple[dict, list]:
    """Read and validate a recording; returns (header, input events in order).

    Raises
    ------
    RecordingError
        ``file:line: ...`` for a missing file, a truncated or non-JSON line, a wrong format or schema
        version, an unknown event type, a missing or mistyped field, a NaN or infinity, a time stamp that
        goes back, or (with ``interface``) a recording made with another interface.
    """
    import json

    from .events import EVENT_TYPES

    import gzip

    path = Path(path)
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as handle:
                text = handle.read()
        else:
            text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RecordingError(f"{path}: file not found") from None
    except (EOFError, gzip.BadGzipFile) as exc:
        raise RecordingError(f"{path}: damaged gzip file ({exc})") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a folder, not a recording") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{path}: cannot read: {exc}") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    elif lines:
        raise RecordingError(f"{path}:{len(lines)}: truncated line (no newline at the end of the file)")
    if not lines:
        raise RecordingError(f"{path}:1: empty file, expected a header line")

    def parse(number: int, line: str) -> dict:
        try:
            data = json.loads(line, parse_constant=_reject_constant)
        except ValueError as exc:
            raise RecordingError(f"{path}:{number}: not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise RecordingError(f"{path}:{number}: expected a JSON object")
        return data

    header = parse(1, lines[0])
    if header.get("format") != RECORDING_FORMAT:
        raise RecordingError(f"{path}:1: not an armcli recording (format {header.get('format')!r})")
    if header.get("version") != RECORDING_VERSION:
        raise RecordingError(f"{path}:1: schema version {header.get('version')!r}; armcli reads version "
                             f"{RECORDING_VERSION}")
    for name, kind in _HEADER_FIELDS.items():
        if not _check_type(header.get(name), kind):
            raise RecordingError(f"{path}:1: header field '{name}' missing or not a {kind.__name__}")
    if interface is not None and header["interface"] != interface:
        raise RecordingError(f"{path}:1: recorded with interface '{header['interface']}', not '{interface}'")
    events = []
    last_t = 0.0
    for number, line in enumerate(lines[1:], start=2):
        data = parse(number, line)
        kind = data.get("type")
        if kind not in _EVENT_FIELDS:
            raise RecordingError(f"{path}:{number}: unknown event type {kind!r}")
        t = data.get("t")
        if not _check_type(t, float) or t < 0:
            raise RecordingError(f"{path}:{number}: 't' must be a finite time >= 0, got {t!r}")
        if t < last_t:
            raise RecordingError(f"{path}:{number}: time goes back ({t} after {last_t})")
        last_t = t
        fields = _EVENT_FIELDS[kind]
        for name, ftype in fields.items():
            if not _check_type(data.get(name), ftype):
                raise RecordingError(f"{path}:{number}: {kind} field '{name}' missing or not a finite "
                                     f"{ftype.__name__}, got {data.get(name)!r}")
        extra = sorted(set(data) - set(fields) - {"t", "type"})
        if extra:
            raise RecordingError(f"{path}:{number}: {kind} has unknown field '{extra[0]}'")
        if kind == "camera":
            continue
        if kind == "hand_landmarks":
            events.append(EVENT_TYPES[kind](float(t), _landmarks(data["landmarks"], path, number)))
            continue
        events.append(EVENT_TYPES[kind](float(t), *(data[name] if ftype is not float else float(data[name])
                                                    for name, ftype in fields.items())))
    return header, events


def read_replay(path: str | os.PathLike, interface: str | None = None) -> tuple[dict, list]:
    """:func:`read_recording`, then every ``speech_audio`` event recognised (see
    :func:`armcli.speech.resolve_speech_audio`): the events a session replays."""
    from .speech import resolve_speech_audio   # numpy only; pocketsphinx loads if there is audio

    header, events = read_recording(path, interface)
    return header, resolve_speech_audio(events, Path(path).parent, str(path))


# ------------------------------------------------------------------------------------------------------
# Trial tables
# ------------------------------------------------------------------------------------------------------


def trials_csv_text(records: list) -> str:
    """Trial records as CSV text (header row, one row per trial; floats as Python writes them)."""
    import csv
    import io

    from .tasks import TRIAL_FIELDS

    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(TRIAL_FIELDS)
    for record in records:
        writer.writerow([getattr(record, name) for name in TRIAL_FIELDS])
    return out.getvalue()


def write_session(folder: str | os.PathLike, result, compress: bool = False) -> tuple[Path, Path]:
    """Write ``trials.csv`` and ``events.jsonl`` (``events.jsonl.gz`` with ``compress``) into ``folder``,
    each atomically; returns their paths."""
    folder = Path(folder)
    trials = folder / "trials.csv"
    events = folder / ("events.jsonl.gz" if compress else "events.jsonl")
    write_recording(events, result.header, result.events, result.camera)
    with atomic_write(trials) as handle:
        handle.write(trials_csv_text(result.trials))
    return trials, events


# ------------------------------------------------------------------------------------------------------
# Interface settings
# ------------------------------------------------------------------------------------------------------

DEFAULT_SETTINGS_DIR = DEFAULT_ARM_PATH.parent.parent / "interfaces"


def settings_from_mapping(interface: str, data: dict, source: str):
    """Interface settings from a settings file's mapping; every key optional, unknown keys refused."""
    import dataclasses

    from .interfaces import SETTINGS

    cls = SETTINGS[interface]
    defaults = cls()
    data = dict(data)
    if data.pop("format_version", 1) != 1:
        raise FormatError(f"{source}: field 'format_version': armcli reads version 1")
    if data.pop("interface", interface) != interface:
        raise FormatError(f"{source}: field 'interface': this file is not for the {interface} interface")
    values = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value = data.pop(f.name)
        default = getattr(defaults, f.name)
        if isinstance(default, dict):
            if not isinstance(value, dict) or not all(isinstance(v, str) and v for v in value.values()):
                raise FormatError(f"{source}: field '{f.name}': must be a table of action = \"key\"")
            unknown = sorted(set(value) - set(default))
            if unknown:
                raise FormatError(f"{source}: field '{f.name}.{unknown[0]}': unknown action "
                                  f"(expected: {', '.join(default)})")
            merged = {**default, **value}
            if len(set(merged.values())) != len(merged):
                raise FormatError(f"{source}: field '{f.name}': two actions share one key")
            values[f.name] = merged
        elif f.name == "device_buttons":
            if not isinstance(value, list) or len(value) != 4 or not all(_check_type(v, int) and v >= 0 for v in value):
                raise FormatError(f"{source}: field 'device_buttons': must be 4 button indices (whole numbers >= 0)")
            values[f.name] = tuple(value)
        elif f.name == "device_y_sign":
            if value not in (1, -1) or isinstance(value, bool):
                raise FormatError(f"{source}: field 'device_y_sign': must be 1 or -1, got {value!r}")
            values[f.name] = value
        elif isinstance(default, tuple):
            if (not isinstance(value, list) or len(value) != 2 or not all(_check_type(v, float) for v in value)
                    or not value[0] < value[1]):
                raise FormatError(f"{source}: field '{f.name}': must be [lower, upper] with lower < upper")
            values[f.name] = (float(value[0]), float(value[1]))
        elif isinstance(default, int):
            if not _check_type(value, int) or value < (0 if f.name.startswith("device_") else 1):
                raise FormatError(f"{source}: field '{f.name}': must be a whole number >= 1, got {value!r}")
            values[f.name] = value
        else:
            if not _check_type(value, float) or value < 0 or (value == 0 and f.name != "dead_zone"):
                raise FormatError(f"{source}: field '{f.name}': must be a positive finite number, got {value!r}")
            if f.name == "dead_zone" and value >= 1:
                raise FormatError(f"{source}: field 'dead_zone': must be below 1, got {value!r}")
            values[f.name] = float(value)
    if data:
        raise FormatError(f"{source}: field '{sorted(data)[0]}': unknown key for the {interface} interface")
    return cls(**values)


def load_interface_settings(interface: str, path: str | os.PathLike | None = None):
    """Read an interface's settings file; ``None`` reads the shipped ``data/interfaces/<name>.toml``."""
    path = Path(path) if path is not None else DEFAULT_SETTINGS_DIR / f"{interface}.toml"
    return settings_from_mapping(interface, read_toml(path), str(path))
