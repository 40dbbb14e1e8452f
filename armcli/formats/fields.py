"""One field checker for every file format: numbers, whole numbers, ranges, choices, flags, text, tables and
paths, each refused with a message that names the file (and line, where there is one) and the field.

Examples
--------
>>> fields = Fields({"trials": 15, "limit": 0.0}, "study.toml")
>>> fields.whole("trials", low=1, high=200)
15
>>> fields.number("limit", low=0, low_open=True)
Traceback (most recent call last):
...
armcli.errors.FormatError: study.toml: field 'limit': must be a finite number > 0, got 0.0
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from armcli.errors import ArmSpecError, FormatError

#: The marker of a field with no default: a missing one is an error.
REQUIRED: Any = object()


def is_number(value: Any) -> bool:
    """A finite int or float (not a bool) of magnitude at most 1e300: it turns into a float without
    overflow, whatever a file says (ranges are the reader's to check)."""
    if type(value) is int:
        return -(10**300) <= value <= 10**300
    return type(value) is float and math.isfinite(value) and abs(value) <= 1e300


def is_whole(value: Any) -> bool:
    """A 64-bit whole number, never a bool (a 400-digit integer is not one)."""
    return type(value) is int and -(2**63) <= value < 2**63


def _bounds(low, high, low_open: bool, high_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    return " and ".join(parts)


def _within(value: float, low, high, low_open: bool, high_open: bool) -> bool:
    if low is not None and (value <= low if low_open else value < low):
        return False
    return not (high is not None and (value >= high if high_open else value > high))


class Fields:
    """The fields of one mapping (a TOML table, a JSON object), each read through a check.

    Parameters
    ----------
    data : dict
        The mapping.
    where : str
        What the messages start with: the file, and its line where it has one (``rec.jsonl:1``).
    prefix : str
        Put before each field's name (``participants.`` for a sub-table).
    error : type
        The exception raised (a :class:`~armcli.errors.FormatError` or one of its subclasses).
    """

    def __init__(self, data: dict, where: str, prefix: str = "", error: type[Exception] = FormatError) -> None:
        if not isinstance(data, dict):
            raise error(f"{where}: {prefix.rstrip('.') or 'the file'} must be a table")
        self.data, self.where, self.prefix, self.error = data, where, prefix, error

    def fail(self, key: str, message: str) -> Exception:
        """The error for ``key`` (to raise): ``where: field 'prefix.key': message``."""
        if self.error is ArmSpecError:  # it keeps the field apart (ArmSpecError.field)
            return ArmSpecError(f"{self.prefix}{key}", message, self.where)
        return self.error(f"{self.where}: field '{self.prefix}{key}': {message}")

    def _get(self, key: str, default: Any) -> tuple[bool, Any]:
        if key in self.data:
            return True, self.data[key]
        if default is REQUIRED:
            raise self.fail(key, "missing")
        return False, default

    def only(self, allowed: Iterable[str]) -> None:
        """Refuse a key that is not one of ``allowed``."""
        allowed = list(allowed)
        unknown = sorted(set(self.data) - set(allowed))
        if unknown:
            raise self.fail(unknown[0], f"unknown key (expected: {', '.join(sorted(allowed))})")

    def number(
        self,
        key: str,
        default: Any = REQUIRED,
        *,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
        high_open: bool = False,
    ) -> float:
        """A finite number within the bounds, as a float."""
        given, value = self._get(key, default)
        if not given:
            return value
        if not is_number(value) or not _within(float(value), low, high, low_open, high_open):
            bounds = _bounds(low, high, low_open, high_open)
            raise self.fail(key, f"must be a finite number{' ' + bounds if bounds else ''}, got {str(value)[:40]}")
        return float(value)

    def numbers(self, key: str, count: int) -> list[float]:
        """A list of exactly ``count`` finite numbers, as floats."""
        value = self.data.get(key)
        if not isinstance(value, list) or len(value) != count:
            raise self.fail(key, f"must be a list of {count} numbers, got {str(value)[:60]}")
        for i, item in enumerate(value):
            if not is_number(item):
                raise self.fail(f"{key}[{i}]", f"must be a finite number, got {str(item)[:40]}")
        return [float(v) for v in value]

    def whole(self, key: str, default: Any = REQUIRED, *, low: int | None = None, high: int | None = None) -> int:
        """A whole number within the bounds (a float such as 15.0 is refused: it says something else)."""
        given, value = self._get(key, default)
        if not given:
            return value
        if not is_whole(value) or not _within(value, low, high, False, False):
            bounds = _bounds(low, high, False, False)
            raise self.fail(key, f"must be a whole number{' ' + bounds if bounds else ''}, got {str(value)[:40]}")
        return value

    def choice(self, key: str, options: Iterable[Any], default: Any = REQUIRED) -> Any:
        """One of ``options``."""
        options = list(options)
        given, value = self._get(key, default)
        if given and (isinstance(value, bool) != any(isinstance(o, bool) for o in options) or value not in options):
            raise self.fail(key, f"must be one of {', '.join(repr(o) for o in options)}, got {str(value)[:40]!r}")
        return value

    def flag(self, key: str, default: Any = REQUIRED) -> bool:
        """true or false."""
        given, value = self._get(key, default)
        if given and not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {str(value)[:40]!r}")
        return value

    def text(self, key: str, default: Any = REQUIRED, *, longest: int = 200, optional: bool = False) -> Any:
        """A non-empty line of printable text of at most ``longest`` characters (None allowed if ``optional``)."""
        given, value = self._get(key, default)
        if not given or (optional and value is None):
            return value
        if not isinstance(value, str) or not value or len(value) > longest or not value.isprintable():
            raise self.fail(key, f"must be a line of 1-{longest} printable characters, got {str(value)[:40]!r}")
        return value

    def table(self, key: str, default: Any = REQUIRED, *, optional: bool = False) -> Any:
        """A table (a dict), or None if ``optional``."""
        given, value = self._get(key, default)
        if given and not (isinstance(value, dict) or (optional and value is None)):
            raise self.fail(key, "must be a table")
        return value

    def sub(self, key: str, default: Any = REQUIRED) -> Fields:
        """The fields of the sub-table ``key``."""
        return Fields(self.table(key, default), self.where, f"{self.prefix}{key}.", self.error)

    def path(self, key: str, folder: Path, default: Any = REQUIRED, *, what: str = "file") -> Any:
        """A path relative to ``folder`` naming an existing file, as a Path (``default`` if absent)."""
        given, value = self._get(key, default)
        if not given:
            return value
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be the path of a {what}, got {str(value)[:40]!r}")
        path = folder / value
        if not path.is_file():
            raise self.fail(key, f"{path}: file not found")
        return path
