"""How an interface's settings are checked, declared beside each setting: a dataclass field whose metadata
says what its file value must be. :func:`armcli.formats.toml_files.settings_from_mapping` reads every
settings class through these, with no rule of its own per field name.

Examples
--------
>>> from dataclasses import fields
>>> from armcli.interfaces.joystick import JoystickSettings
>>> [f.metadata["check"] for f in fields(JoystickSettings)][:2]
['number', 'number']
"""

from __future__ import annotations

from dataclasses import field
from typing import Any


def positive(default: float) -> Any:
    """A finite number > 0 (a rate, a step, a time)."""
    return field(default=default, metadata={"check": "number", "low": 0.0, "low_open": True})


def fraction(default: float) -> Any:
    """A finite number in [0, 1)."""
    return field(default=default, metadata={"check": "number", "low": 0.0, "high": 1.0, "high_open": True})


def whole(default: int, low: int) -> Any:
    """A whole number >= ``low``."""
    return field(default=default, metadata={"check": "whole", "low": low})


def one_of(default: Any, options: tuple) -> Any:
    """One of ``options``."""
    return field(default=default, metadata={"check": "choice", "options": options})


def interval(default: tuple[float, float]) -> Any:
    """``[lower, upper]``, finite numbers with lower < upper."""
    return field(default=default, metadata={"check": "interval"})


def indices(default: tuple[int, ...]) -> Any:
    """As many whole numbers >= 0 as the default holds (a device's button indices)."""
    return field(default=default, metadata={"check": "indices"})


def key_map(default: dict[str, str]) -> Any:
    """A table of action = "key": the default's actions only, every key a name, no key for two actions."""
    return field(default_factory=lambda: dict(default), metadata={"check": "keys"})
