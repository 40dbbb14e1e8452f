"""Landmark files: hand landmarks per frame, as JSON.

The form: ``{"format": "armcli.landmarks", "version": 1, "frames": [{"t": 0.0, "hands": [[[x, y, z],
... 21 points]]}, ...]}`` with y pointing down, as MediaPipe gives them.
"""

from __future__ import annotations

import json
from pathlib import Path

from armcli.errors import FormatError
from armcli.formats.fields import is_number


def _no_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def read_landmark_file(path: Path) -> list[tuple[float, list]]:
    """The frames of a landmark file as ``(t, hands)``; a malformed file raises FormatError naming it."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise FormatError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise FormatError(f"{path}: not a JSON landmarks file ({exc})") from None
    except RecursionError:
        raise FormatError(f"{path}: not a JSON landmarks file (nested too deep)") from None
    if not isinstance(data, dict) or data.get("format") != "armcli.landmarks" or data.get("version") != 1:
        raise FormatError(f'{path}: expected {{"format": "armcli.landmarks", "version": 1, "frames": [...]}}')
    raw = data.get("frames", [])
    if not isinstance(raw, list):
        raise FormatError(f"{path}: 'frames' must be a list of frames")
    frames = []
    for i, frame in enumerate(raw):
        where = f"{path}: frames[{i}]"
        if not isinstance(frame, dict) or not is_number(frame.get("t")):
            raise FormatError(f"{where}: needs a finite time 't'")
        hands = frame.get("hands", [])
        for hand in hands:
            if not (
                isinstance(hand, list)
                and len(hand) == 21
                and all(isinstance(p, list) and len(p) in (2, 3) and all(is_number(v) for v in p) for p in hand)
            ):
                raise FormatError(f"{where}: each hand must be 21 points of 2 or 3 finite numbers")
        frames.append((float(frame["t"]), hands))
    return frames
