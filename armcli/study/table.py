"""A study's results: the tidy trials table (one row per trial, long format) and its exports."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from armcli.errors import ArmcliError, StudyError
from armcli.formats.atomic import atomic_write
from armcli.formats.names import spreadsheet_frame
from armcli.formats.trials import SESSION_META, read_trials_csv, session_damage
from armcli.sim.tasks import TRIAL_FIELDS
from armcli.study.spec import SESSION_DIR, StudySpec, session_folder


@dataclass
class StudyData:
    """The tidy trials table and what was left out, with the reason, file by file."""

    trials: object  # pandas.DataFrame
    problems: list[str]
    missing: list[tuple[str, str, int]]
    orders: dict[str, list[str]]
    sources: dict[str, list[str]] = field(default_factory=dict)


def load_study_trials(spec: StudySpec) -> StudyData:
    """Every valid session's trials in one long table (one row per trial), with each participant's
    interface order; malformed, missing, duplicated or unexpected sessions are listed, not fatal."""
    import pandas as pd

    rows: list[dict] = []
    problems: list[str] = []
    missing: list[tuple[str, str, int]] = []
    sources: dict[str, list[str]] = {}
    orders = spec.orders()
    expected = {(p, i, t) for p, i, t in spec.sessions()}
    root = spec.folder / SESSION_DIR
    if root.exists():
        for person in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            for folder in sorted(f for f in person.iterdir() if not f.name.startswith(".")):
                key = _session_key(person.name, folder.name)
                if key not in expected:
                    problems.append(
                        f"{folder}: not a session of this study (expected "
                        f"<participant>/<interface>-task<N> from study.toml); left out"
                    )
    for participant, interface, task in spec.sessions():
        folder = session_folder(spec, participant, interface, task)
        if not folder.exists():
            missing.append((participant, interface, task))
            continue
        try:
            records = read_trials_csv(folder / "trials.csv")
        except StudyError as exc:
            problems.append(f"{exc}; session left out")
            continue
        wrong = [r for r in records if (r["participant"], r["interface"], r["task"]) != (participant, interface, task)]
        if wrong:
            problems.append(
                f"{folder / 'trials.csv'}: holds trials of {wrong[0]['participant']}/"
                f"{wrong[0]['interface']}/task {wrong[0]['task']}, not of this folder; session left out"
            )
            continue
        damage = session_damage(folder)
        if damage is not None:
            problems.append(f"{folder}: {damage}; session left out (`armcli study run` runs it again)")
            continue
        trial_numbers = [r["trial"] for r in records]
        if len(set(trial_numbers)) != len(trial_numbers):
            problems.append(f"{folder / 'trials.csv'}: duplicated trial numbers; session left out")
            continue
        order = orders[participant].index(interface) + 1
        for record in records:
            record["order"] = order
        rows += records
        meta = json.loads((folder / SESSION_META).read_text(encoding="utf-8"))
        kinds = sources.setdefault(participant, [])
        if meta.get("source", "unknown") not in kinds:
            kinds.append(meta.get("source", "unknown"))
    columns = list(TRIAL_FIELDS) + ["order"]
    frame = pd.DataFrame(rows, columns=columns)
    return StudyData(frame, problems, missing, orders, sources)


def _session_key(participant: str, name: str):
    interface, _, task = name.rpartition("-task")
    if not task.isdigit():
        return None
    return (participant, interface, int(task))


def export_trials(frame, path: Path, fmt: str) -> None:
    """Write the tidy table as CSV or Parquet, atomically."""
    if fmt == "csv":
        with atomic_write(path) as handle:
            handle.write(spreadsheet_frame(frame).to_csv(index=False))
    elif fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ArmcliError("Parquet needs pyarrow: pip install pyarrow") from None
        with atomic_write(path, "wb") as handle:
            frame.to_parquet(handle, index=False)
    else:
        raise ArmcliError(f"unknown export format {fmt!r}; choose csv or parquet")
