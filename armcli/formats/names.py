"""Names that become folder names, file names or spreadsheet cells: participant ids, prefixes, conditions.

A name is 1-64 letters, digits, ``_``, ``-`` and ``.``, and starts with a letter, digit or ``_``: never a
path (no ``/``, no ``..``), never hidden (no leading ``.``), never an option or a spreadsheet formula (no
leading ``-``, ``=``, ``+`` or ``@``).

Examples
--------
>>> check_name("P07", "participant")
'P07'
>>> check_name("../x", "participant")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
armcli.errors.ArmcliError: participant '../x': a name is 1-64 letters, digits, '_', '-' or '.', starting ...
"""

from __future__ import annotations

import re

from armcli.errors import ArmcliError

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,63}")
_RULE = "a name is 1-64 letters, digits, '_', '-' or '.', starting with a letter, digit or '_'"


def is_name(value: object) -> bool:
    """Whether ``value`` is a string that may be a name (see the module's rule)."""
    return isinstance(value, str) and _NAME.fullmatch(value) is not None


def check_name(value: object, kind: str, where: str = "") -> str:
    """``value`` if it may be a name, else an ArmcliError naming ``kind`` (and ``where``, a file or field)."""
    if not is_name(value):
        shown = repr(value) if len(repr(value)) <= 80 else f"{repr(value)[:60]}... ({len(str(value)):,} characters)"
        raise ArmcliError(f"{where}{kind} {shown}: {_RULE}")
    return str(value)


def check_prefix(value: object, kind: str, where: str = "") -> str:
    """A prefix of names (a name, or empty)."""
    if value == "":
        return ""
    return check_name(value, kind, where)


#: Characters that make a spreadsheet read a cell as a formula (OWASP, CSV injection).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(value: object) -> object:
    """A text cell that a spreadsheet would run as a formula, with a ``'`` put before it so that it shows
    as text; numbers and other text are returned as they are.

    >>> spreadsheet_safe("=cmd|' /C calc'!A0"), spreadsheet_safe("P01"), spreadsheet_safe(-1.5)
    ("'=cmd|' /C calc'!A0", 'P01', -1.5)
    """
    if isinstance(value, str) and value.startswith(FORMULA_STARTS):
        return "'" + value
    return value


def spreadsheet_frame(frame):
    """A copy of a pandas DataFrame whose text cells cannot run as spreadsheet formulas
    (:func:`spreadsheet_safe` on every column but the numbers and flags: text of any dtype, categories)."""
    import pandas as pd

    out = frame.copy()
    for col in out.columns:
        # object, category, and pandas 3's string dtypes ("str", "string"): every column that holds text
        if not (pd.api.types.is_numeric_dtype(out[col]) or pd.api.types.is_bool_dtype(out[col])):
            out[col] = out[col].astype(object).map(spreadsheet_safe)
    return out
