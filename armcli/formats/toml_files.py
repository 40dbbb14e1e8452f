"""TOML files: arms, worlds and interface settings, each versioned and validated on read.

Readers raise :class:`~armcli.errors.FormatError` (or a named subclass) whose message starts with the file
and, where it applies, the line or field: ``data/arms/bad.toml: field 'link_lengths_m': must be > 0``. The
shipped defaults are package data (``armcli/data``, installed as files). The interfaces and the world layout
are imported where their files are read: ``armcli solve`` reads only an arm, and starts without them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from armcli.errors import ArmSpecError, FormatError
from armcli.formats.fields import Fields, is_number, is_whole
from armcli.kinematics import ArmSpec

if TYPE_CHECKING:
    from armcli.sim.layout import WorldLayout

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


#: The package's data folder: armcli installs unzipped, so its files are files.
_DATA = Path(__file__).resolve().parent.parent / "data"


def package_data(*parts: str) -> Path:
    """A file shipped inside the package (``armcli/data/...``), as a path."""
    return _DATA.joinpath(*parts)


#: The arm shipped with armcli and used when no ``--arm`` is given.
DEFAULT_ARM_PATH = package_data("arms", "titan4.toml")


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
    fields = Fields(data, source, error=ArmSpecError)
    fields.only(_ARM_FIELDS)
    missing = [key for key in _ARM_FIELDS if key not in data]
    if missing:
        raise fields.fail(missing[0], "missing")
    if data["format_version"] != ARM_FORMAT_VERSION:
        raise fields.fail(
            "format_version", f"armcli reads version {ARM_FORMAT_VERSION}, got {data['format_version']!r}"
        )
    pitch = data["pitch_limits_rad"]
    if not isinstance(pitch, list) or len(pitch) != 3:
        raise fields.fail("pitch_limits_rad", f"must be 3 [lower, upper] pairs, got {pitch!r}")
    lengths, yaw = fields.numbers("link_lengths_m", 3), fields.numbers("yaw_limits_rad", 2)
    speeds, home = fields.numbers("speed_limits_rad_s", 4), fields.numbers("home_rad", 4)
    limits = [_pair(fields, pitch, i) for i in range(3)]
    try:
        return ArmSpec(
            name=fields.text("name"),
            base_height_m=fields.number("base_height_m"),
            link_lengths_m=(lengths[0], lengths[1], lengths[2]),
            yaw_limits_rad=(yaw[0], yaw[1]),
            pitch_limits_rad=(limits[0], limits[1], limits[2]),
            speed_limits_rad_s=(speeds[0], speeds[1], speeds[2], speeds[3]),
            end_effector_radius_m=fields.number("end_effector_radius_m"),
            home_rad=(home[0], home[1], home[2], home[3]),
        )
    except ArmSpecError as exc:
        raise ArmSpecError(exc.field, str(exc).split(": ", 1)[1], source) from None


def _pair(fields: Fields, pitch: list, i: int) -> tuple[float, float]:
    """``pitch_limits_rad[i]``: [lower, upper], two finite numbers."""
    pair = pitch[i]
    if not (isinstance(pair, list) and len(pair) == 2 and all(is_number(v) for v in pair)):
        raise fields.fail(f"pitch_limits_rad[{i}]", f"must be [lower, upper], two finite numbers, got {str(pair)[:60]}")
    return (float(pair[0]), float(pair[1]))


def load_arm(path: str | os.PathLike | None = None) -> ArmSpec:
    """Read and validate an arm file (TOML); ``None`` reads the shipped default, ``titan4``."""
    path = Path(path) if path is not None else DEFAULT_ARM_PATH
    return arm_from_mapping(read_toml(path), str(path))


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


DEFAULT_WORLD_PATH = package_data("worlds", "default.toml")


def load_world(path: str | os.PathLike | None = None) -> WorldLayout:
    """Read and validate a world file (TOML); ``None`` reads ``data/worlds/default.toml``."""
    from armcli.formats.world import layout_from_mapping

    path = Path(path) if path is not None else DEFAULT_WORLD_PATH
    return layout_from_mapping(read_toml(path), str(path))


def check_type(value: Any, kind: type) -> bool:
    """Whether ``value`` is of ``kind``: a float is any finite int or float within +-1e300, never a bool; an
    int is a 64-bit whole number, never a bool (a 400-digit integer is neither)."""
    if kind is float:
        return is_number(value)
    if kind is int:
        return is_whole(value)
    return isinstance(value, kind)


DEFAULT_SETTINGS_DIR = package_data("interfaces")


def settings_from_mapping(interface: str, data: dict, source: str):
    """Interface settings from a settings file's mapping; every key optional, unknown keys refused, each
    value checked as its field declares (:mod:`armcli.interfaces.setting`)."""
    from armcli.interfaces import SETTINGS

    cls = SETTINGS[interface]
    fields = Fields(data, source)
    if fields.whole("format_version", 1) != 1:
        raise fields.fail("format_version", "armcli reads version 1")
    if data.get("interface", interface) != interface:
        raise fields.fail("interface", f"this file is not for the {interface} interface")
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(known) - {"format_version", "interface"})
    if unknown:
        raise fields.fail(unknown[0], f"unknown key for the {interface} interface")
    defaults = cls()
    values = {
        name: _SETTING_READERS[f.metadata["check"]](fields, name, f.metadata, getattr(defaults, name))
        for name, f in known.items()
        if name in data
    }
    return cls(**values)


def _read_keys(fields: Fields, name: str, rule: dict, default: dict) -> dict:
    table = fields.table(name)
    if not all(isinstance(v, str) and v for v in table.values()):
        raise fields.fail(name, 'must be a table of action = "key"')
    unknown = sorted(set(table) - set(default))
    if unknown:
        raise fields.fail(f"{name}.{unknown[0]}", f"unknown action (expected: {', '.join(default)})")
    merged = {**default, **table}
    if len(set(merged.values())) != len(merged):
        raise fields.fail(name, "two actions share one key")
    return merged


def _read_interval(fields: Fields, name: str, rule: dict, default) -> tuple[float, float]:
    value = fields.data[name]
    if not (isinstance(value, list) and len(value) == 2 and all(is_number(v) for v in value) and value[0] < value[1]):
        raise fields.fail(name, "must be [lower, upper] with lower < upper")
    return (float(value[0]), float(value[1]))


def _read_indices(fields: Fields, name: str, rule: dict, default: tuple) -> tuple:
    value = fields.data[name]
    if not (isinstance(value, list) and len(value) == len(default) and all(is_whole(v) and v >= 0 for v in value)):
        raise fields.fail(name, f"must be {len(default)} button indices (whole numbers >= 0)")
    return tuple(value)


def _bounds(rule: dict) -> dict:
    return {k: rule[k] for k in ("low", "high", "low_open", "high_open") if k in rule}


#: How each kind of setting is read (the ``check`` of its field's metadata).
_SETTING_READERS = {
    "number": lambda fields, name, rule, default: fields.number(name, **_bounds(rule)),
    "whole": lambda fields, name, rule, default: fields.whole(name, low=rule.get("low"), high=rule.get("high")),
    "choice": lambda fields, name, rule, default: fields.choice(name, rule["options"]),
    "keys": _read_keys,
    "interval": _read_interval,
    "indices": _read_indices,
}


def load_interface_settings(interface: str, path: str | os.PathLike | None = None):
    """Read an interface's settings file; ``None`` reads the shipped ``data/interfaces/<name>.toml``."""
    path = Path(path) if path is not None else DEFAULT_SETTINGS_DIR / f"{interface}.toml"
    return settings_from_mapping(interface, read_toml(path), str(path))


def settings_to_mapping(interface: str, settings) -> dict[str, Any]:
    """Interface settings as the mapping of a settings file (the inverse of :func:`settings_from_mapping`):
    what a recording's header keeps by value, so that it replays with the settings it was made with."""
    mapping: dict[str, Any] = {"format_version": 1, "interface": interface}
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        mapping[f.name] = dict(value) if isinstance(value, dict) else list(value) if isinstance(value, tuple) else value
    return mapping


def settings_toml_text(interface: str, settings, heading: str) -> str:
    """An interface's settings as the text of a settings file (``heading``: its first comment line), which
    :func:`load_interface_settings` reads back to the same settings."""
    lines = [f"# {line}" for line in heading.splitlines()]
    for name, value in settings_to_mapping(interface, settings).items():
        lines.append(f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string for these (no control characters)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {value!r}")


def write_gamepad_mapping(path: str | os.PathLike, fields: dict, base: str | os.PathLike | None = None):
    """Write joystick settings: those of ``base`` (None: the shipped ones) with the device fields a gamepad
    mapping found (``fields``), checked as a settings file is checked and written atomically. Returns the
    settings."""
    from armcli.formats.atomic import atomic_write

    settings = dataclasses.replace(load_interface_settings("joystick", base), **fields)
    text = settings_toml_text(
        "joystick",
        settings,
        f"Joystick settings, the device fields by armcli map-gamepad (from {base or 'the shipped ones'}).",
    )
    checked = settings_from_mapping("joystick", tomllib.loads(text), str(path))
    with atomic_write(path) as handle:
        handle.write(text)
    return checked
