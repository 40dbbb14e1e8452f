"""The questionnaire answers of a study, as tidy CSV files in ``DIR/questionnaires/`` (one row per answer):

- ``tlx.csv``: participant, interface, subscale, rating (NASA-TLX, 0-100 in steps of 5)
- ``tlx_weights.csv``: participant, interface, subscale, weight (the weighted TLX's counts, 0-5, 15 in all)
- ``sus.csv``: participant, interface, item, rating (System Usability Scale, items 1-10, ratings 1-5)
- ``demographics.csv``: participant, question, answer

Read with every value checked (errors name the file and line); written whole and atomically, a
participant's (and interface's) new answers replacing their old ones.
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

from armcli.errors import FormatError
from armcli.formats.atomic import atomic_write
from armcli.formats.fields import Fields

#: The six NASA-TLX subscales (Hart & Staveland 1988), in the form's order.
TLX_SUBSCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
#: The demographic questions a study may ask, and the answers each takes (None: free text, one line).
DEMOGRAPHIC_ANSWERS: dict[str, tuple[str, ...] | None] = {
    "age_band": ("18-24", "25-34", "35-44", "45-54", "55-64", "65+"),
    "gender": None,
    "handedness": ("right", "left", "both"),
    "gaming": ("never", "monthly", "weekly", "daily"),
    "robot_experience": ("none", "some", "regular"),
}
QUESTIONNAIRE_DIR = "questionnaires"
#: Each kind of answer: its file, its columns, and the columns that say whose answers they are.
KINDS = {
    "tlx": ("tlx.csv", ("participant", "interface", "subscale", "rating"), ("participant", "interface")),
    "tlx_weights": (
        "tlx_weights.csv",
        ("participant", "interface", "subscale", "weight"),
        ("participant", "interface"),
    ),
    "sus": ("sus.csv", ("participant", "interface", "item", "rating"), ("participant", "interface")),
    "demographics": ("demographics.csv", ("participant", "question", "answer"), ("participant",)),
}


def answers_path(study: str | os.PathLike, kind: str) -> Path:
    return Path(study) / QUESTIONNAIRE_DIR / KINDS[kind][0]


def read_answers(path: str | os.PathLike, kind: str) -> list[dict]:
    """Every row of an answers file, checked; a missing file has none."""
    path = Path(path)
    if not path.exists():
        return []
    columns = KINDS[kind][1]
    try:
        text = path.read_text(encoding="utf-8-sig")  # Excel's "CSV UTF-8" starts with a byte-order mark
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: cannot read ({exc})") from None
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != columns:
        raise FormatError(f"{path}: line 1: the columns must be {', '.join(columns)}, got {reader.fieldnames}")
    rows, seen = [], set()
    for line, raw in enumerate(reader, start=2):
        row = _checked(raw, kind, f"{path}: line {line}")
        key = tuple(row[c] for c in columns[:-1])
        if key in seen:
            raise FormatError(f"{path}: line {line}: a second answer for {', '.join(map(str, key))}")
        seen.add(key)
        rows.append(row)
    return rows


def _checked(raw: dict, kind: str, where: str) -> dict:
    """One answer row, every value checked (:class:`~armcli.formats.fields.Fields`; numbers arrive as text)."""
    if any(value is None for value in raw.values()) or None in raw:
        raise FormatError(f"{where}: the row has the wrong number of fields")
    row = {k: v.strip() for k, v in raw.items()}
    fields = Fields(row, where)
    fields.text("participant", longest=200)
    if kind in ("tlx", "tlx_weights"):
        fields.choice("subscale", TLX_SUBSCALES)
        if kind == "tlx":
            row["rating"] = _whole_text(fields, "rating", 0, 100, 5)
        else:
            row["weight"] = _whole_text(fields, "weight", 0, 5)
    elif kind == "sus":
        row["item"], row["rating"] = _whole_text(fields, "item", 1, 10), _whole_text(fields, "rating", 1, 5)
    else:
        question = fields.choice("question", DEMOGRAPHIC_ANSWERS)
        allowed = DEMOGRAPHIC_ANSWERS[question]
        if allowed is not None:
            fields.choice("answer", allowed)
        else:
            fields.text("answer", longest=200)
    return row


_WHOLE = re.compile(r"-?[0-9]+", re.ASCII)


def _whole_text(fields: Fields, name: str, low: int, high: int, step: int = 1) -> int:
    """A whole number written as text, from ``low`` to ``high`` in steps of ``step``."""
    text = fields.data[name]
    # ASCII digits only: int() would take "٣", "0_3" and "+3" as 3, which no form's mark says
    value = int(text) if _WHOLE.fullmatch(text) and len(text) < 10 else None
    if value is None or not low <= value <= high or value % step:
        steps = f" in steps of {step}" if step > 1 else ""
        raise fields.fail(name, f"must be a whole number from {low} to {high}{steps}, got {text[:40]!r}")
    return value


def save_answers(study: str | os.PathLike, kind: str, rows: list[dict]) -> Path:
    """Store ``rows`` (all of one participant and, but for demographics, one interface), replacing that
    participant's (and interface's) earlier answers; the file is rewritten whole, atomically."""
    path = answers_path(study, kind)
    _, columns, owner = KINDS[kind]
    checked = [_checked({c: str(r[c]) for c in columns}, kind, f"{path}: new answer") for r in rows]
    owners = {tuple(r[c] for c in owner) for r in checked}
    kept = [r for r in read_answers(path, kind) if tuple(r[c] for c in owner) not in owners]
    path.parent.mkdir(parents=True, exist_ok=True)
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in sorted(kept + checked, key=lambda r: tuple(str(r[c]).zfill(3) for c in columns[:-1])):
        writer.writerow(row)
    with atomic_write(path) as handle:
        handle.write(out.getvalue())
    return path
