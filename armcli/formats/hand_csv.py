"""Bring other labs' data in as armcli recordings.

A CSV of timestamped hand positions becomes a depth-interface recording: one ``hand`` event per row, plus a
``speech`` or ``gesture`` event where the row names one. Columns (a header row is required; extra columns are
refused so that a typo is not silently dropped):

``t``
    time in s from the start of the session, not decreasing;
``x``, ``y``, ``z``
    the hand in the depth camera's frame, m: x toward the operator's right, y up, z the distance from the
    camera (see the depth interface);
``speech`` (optional)
    a recognised word on that row (``pick``, ``drop``, ...), empty otherwise;
``gesture`` (optional)
    a recognised gesture on that row (``thumbs_up``, ``thumbs_down``, ...), empty otherwise.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from armcli.errors import FormatError
from armcli.events import Gesture, HandSample, Speech
from armcli.sim.tasks import MAX_SESSION_S
from armcli.vision.gestures import GESTURES

REQUIRED = ("t", "x", "y", "z")
OPTIONAL = ("speech", "gesture")


def read_hand_csv(path: str | Path) -> list:
    """Input events from a hand-position CSV; raises FormatError naming ``file:line`` and the column."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise FormatError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: cannot read: {exc}") from None
    reader = csv.reader(text.splitlines())
    header = [h.strip() for h in next(reader, [])]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise FormatError(
            f"{path}:1: missing column '{missing[0]}' (need {', '.join(REQUIRED)}; optional {', '.join(OPTIONAL)})"
        )
    unknown = [c for c in header if c not in REQUIRED + OPTIONAL]
    if unknown:
        raise FormatError(f"{path}:1: unknown column '{unknown[0]}'")
    index = {name: header.index(name) for name in header}
    events: list[HandSample | Speech | Gesture] = []
    last = -math.inf
    for number, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise FormatError(f"{path}:{number}: expected {len(header)} values, got {len(row)}")
        values = {}
        for name in REQUIRED:
            cell = row[index[name]].strip()
            try:
                value = float(cell)
            except ValueError:
                raise FormatError(f"{path}:{number}: column '{name}' is not a number: {cell!r}") from None
            if not math.isfinite(value):
                raise FormatError(f"{path}:{number}: column '{name}' is not finite: {cell!r}")
            if name != "t" and abs(value) > 10.0:
                raise FormatError(f"{path}:{number}: column '{name}' must be within 10 m of the camera: {cell!r}")
            if name == "t" and value > MAX_SESSION_S:
                raise FormatError(f"{path}:{number}: time {cell} s is past the {MAX_SESSION_S:g} s a session may last")
            values[name] = value
        t = values["t"]
        if t < 0 or t < last:
            raise FormatError(
                f"{path}:{number}: time {t} goes back (after {last})"
                if t >= 0
                else f"{path}:{number}: time {t} is negative"
            )
        last = t
        events.append(HandSample(t, values["x"], values["y"], values["z"]))
        if "speech" in index and row[index["speech"]].strip():
            events.append(Speech(t, row[index["speech"]].strip()))
        if "gesture" in index and row[index["gesture"]].strip():
            name = row[index["gesture"]].strip()
            if name not in GESTURES:
                raise FormatError(
                    f"{path}:{number}: column 'gesture' must be one of {', '.join(GESTURES)}, got {name!r}"
                )
            events.append(Gesture(t, name))
    if not events:
        raise FormatError(f"{path}: no rows")
    return events
