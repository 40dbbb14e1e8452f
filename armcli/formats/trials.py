"""Trial tables: a session's ``trials.csv``, written and read here (one row per trial)."""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
from pathlib import Path

from armcli.errors import FormatError, StudyError
from armcli.formats.atomic import atomic_write
from armcli.formats.names import spreadsheet_safe
from armcli.formats.recording import session_header, write_recording
from armcli.formats.session_meta import SESSION_META, SessionMeta, read_session_meta
from armcli.formats.session_meta import write_session_meta as write_meta_file
from armcli.sim.session import SessionResult
from armcli.sim.tasks import LEGACY_TRIAL_FIELDS, TRIAL_FIELDS


def trials_csv_text(records: list) -> str:
    """Trial records as CSV text (header row, one row per trial; floats as Python writes them)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(TRIAL_FIELDS)
    for record in records:
        writer.writerow([spreadsheet_safe(getattr(record, name)) for name in TRIAL_FIELDS])
    return out.getvalue()


def write_session(folder: str | os.PathLike, result, compress: bool = False) -> tuple[Path, Path]:
    """Write ``trials.csv`` and ``events.jsonl`` (``events.jsonl.gz`` with ``compress``) into ``folder``,
    each atomically; returns their paths. ``result`` is a :class:`~armcli.sim.session.SessionResult`, or a
    study's session run (anything with ``trials`` and ``write_recording(path)``: every segment's events)."""
    folder = Path(folder)
    trials = folder / "trials.csv"
    events = folder / ("events.jsonl.gz" if compress else "events.jsonl")
    if isinstance(result, SessionResult):
        write_recording(events, session_header(result), result.events, result.camera)
    else:
        result.write_recording(events)
    with atomic_write(trials) as handle:
        handle.write(trials_csv_text(result.trials))
    return trials, events


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_session_meta(folder: str | os.PathLike, meta: SessionMeta) -> Path:
    """Write ``session.json`` into a session folder, last: ``meta`` plus the SHA-256 of every other file,
    which is what makes the session complete (see :func:`session_damage`)."""
    folder = Path(folder)
    files = {p.name: _sha256(p) for p in sorted(folder.iterdir()) if p.is_file() and p.name != SESSION_META}
    return write_meta_file(folder, meta, files)


def session_damage(folder: str | os.PathLike) -> str | None:
    """Why a session folder is not a complete session (None when it is): no ``session.json`` (the run that
    wrote it did not finish), one that is unreadable or lists no files, a listed file missing or changed,
    or a ``trials.csv`` that does not read."""
    folder = Path(folder)
    if not (folder / SESSION_META).exists():
        return f"no {SESSION_META} (incomplete)"
    try:
        files = read_session_meta(folder).files
    except FormatError as exc:
        return f"{SESSION_META} unreadable ({str(exc).removeprefix(str(folder / SESSION_META) + ': ')})"
    if "trials.csv" not in files:
        return f"{SESSION_META} lists no files (written by an older armcli, or damaged)"
    for name, digest in sorted(files.items()):
        try:
            if _sha256(folder / str(name)) != digest:
                return f"{name} changed since it was written"
        except OSError:
            return f"{name} missing"
    try:
        read_trials_csv(folder / "trials.csv")
    except StudyError as exc:
        return str(exc)
    return None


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
    return parse_trials_csv(text, path)


def parse_trials_csv(text: str, path: str | os.PathLike) -> list[dict]:
    """:func:`read_trials_csv` on text already read; ``path`` names it in errors."""
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header == list(LEGACY_TRIAL_FIELDS):  # an older table: the grab's position was not recorded
        columns, unknown = LEGACY_TRIAL_FIELDS, {name: math.nan for name in TRIAL_FIELDS[len(LEGACY_TRIAL_FIELDS) :]}
    elif header == list(TRIAL_FIELDS):
        columns, unknown = TRIAL_FIELDS, {}
    else:
        raise StudyError(f"{path}:1: header is not the trial-record columns ({', '.join(TRIAL_FIELDS)})")
    rows = []
    for number, row in enumerate(reader, start=2):
        if len(row) != len(columns):
            raise StudyError(f"{path}:{number}: expected {len(columns)} values, got {len(row)}")
        out: dict[str, str | bool | int | float] = {}
        for name, value in zip(columns, row):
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
        rows.append({**out, **unknown})  # in the columns' order
    if not rows:
        raise StudyError(f"{path}: no trials")
    return rows
