"""Trial tables: a session's ``trials.csv``, written and read here (one row per trial)."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from armcli.errors import StudyError
from armcli.formats.atomic import atomic_write
from armcli.formats.recording import session_header, write_recording
from armcli.sim.session import SessionResult
from armcli.sim.tasks import TRIAL_FIELDS


def trials_csv_text(records: list) -> str:
    """Trial records as CSV text (header row, one row per trial; floats as Python writes them)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(TRIAL_FIELDS)
    for record in records:
        writer.writerow([getattr(record, name) for name in TRIAL_FIELDS])
    return out.getvalue()


def write_session(folder: str | os.PathLike, result: SessionResult, compress: bool = False) -> tuple[Path, Path]:
    """Write ``trials.csv`` and ``events.jsonl`` (``events.jsonl.gz`` with ``compress``) into ``folder``,
    each atomically; returns their paths."""
    folder = Path(folder)
    trials = folder / "trials.csv"
    events = folder / ("events.jsonl.gz" if compress else "events.jsonl")
    write_recording(events, session_header(result), result.events, result.camera)
    with atomic_write(trials) as handle:
        handle.write(trials_csv_text(result.trials))
    return trials, events


_INT_FIELDS = {"task", "trial", "collisions", "pick_commands", "drop_commands", "ik_failures"}


_BOOL_FIELDS = {"success", "timeout"}


_STR_FIELDS = {"participant", "interface"}


def read_trials_csv(path: Path) -> list[dict]:
    """One session's ``trials.csv`` as rows of typed values; a malformed file raises StudyError naming
    the file and line."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: cannot read: {exc}") from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header != list(TRIAL_FIELDS):
        raise StudyError(f"{path}:1: header is not the trial-record columns ({', '.join(TRIAL_FIELDS)})")
    rows = []
    for number, row in enumerate(reader, start=2):
        if len(row) != len(TRIAL_FIELDS):
            raise StudyError(f"{path}:{number}: expected {len(TRIAL_FIELDS)} values, got {len(row)}")
        out: dict[str, str | bool | int | float] = {}
        for name, value in zip(TRIAL_FIELDS, row):
            try:
                if name in _STR_FIELDS:
                    out[name] = value
                elif name in _BOOL_FIELDS:
                    if value not in ("True", "False"):
                        raise ValueError(value)
                    out[name] = value == "True"
                elif name in _INT_FIELDS:
                    out[name] = int(value)
                else:
                    parsed = float(value)
                    if math.isinf(parsed):
                        raise ValueError(value)
                    out[name] = parsed
            except ValueError:
                raise StudyError(f"{path}:{number}: column '{name}' has a bad value {value!r}") from None
        rows.append(out)
    if not rows:
        raise StudyError(f"{path}: no trials")
    return rows
