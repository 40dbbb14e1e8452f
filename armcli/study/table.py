"""A study's results: the tidy trials table (one row per trial, long format) and its exports."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from armcli.errors import ArmcliError, StudyError
from armcli.formats.atomic import atomic_write, default_file_mode
from armcli.formats.names import spreadsheet_frame
from armcli.formats.session_meta import read_session_meta
from armcli.formats.trials import read_trials_csv, session_damage
from armcli.sim.tasks import TRIAL_FIELDS
from armcli.study.spec import SESSION_DIR, StudySpec, session_folder


@dataclass
class StudyData:
    """The tidy trials table and what was left out, with the reason, file by file."""

    trials: Any  # pandas.DataFrame
    problems: list[str]
    missing: list[tuple[str, str, int]]
    orders: dict[str, list[str]]
    sources: dict[str, list[str]] = field(default_factory=dict)
    overrides: dict[str, list[str]] = field(default_factory=dict)  # sessions recorded out of the planned order


def load_study_trials(spec: StudySpec) -> StudyData:
    """Every valid session's trials in one long table (one row per trial), with each participant's
    interface order; malformed, missing, duplicated or unexpected sessions are listed, not fatal."""
    import pandas as pd

    rows: list[dict] = []
    problems: list[str] = []
    missing: list[tuple[str, str, int]] = []
    sources: dict[str, list[str]] = {}
    overrides: dict[str, list[str]] = {}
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
            again = "`armcli study record --redo`" if spec.kind_of(participant) == "human" else "`armcli study run`"
            problems.append(f"{folder}: {damage}; session left out ({again} runs it again)")
            continue
        trial_numbers = [r["trial"] for r in records]
        if len(set(trial_numbers)) != len(trial_numbers):
            problems.append(f"{folder / 'trials.csv'}: duplicated trial numbers; session left out")
            continue
        order = orders[participant].index(interface) + 1
        meta = read_session_meta(folder)
        for record in records:
            record["order"] = order
            record["source"] = trial_source(meta.segments, record["trial"])
        rows += records
        if meta.order_override:
            overrides.setdefault(participant, []).append(f"{interface} task {task}")
        if meta.partial:
            problems.append(
                f"{folder}: a partial session ({len(records)} of {spec.trials} trials, stopped early); its trials "
                "are included"
            )
        kinds = sources.setdefault(participant, [])
        for segment in meta.segments:
            if segment.source not in kinds:
                kinds.append(segment.source)
    columns = list(TRIAL_FIELDS) + ["order", "source"]
    frame = pd.DataFrame(rows, columns=columns)
    return StudyData(frame, problems, missing, orders, sources, overrides)


def trial_source(segments, trial: int) -> str:
    """Who made trial number ``trial``: the source of the segment that holds it (its last segment's past the
    end, which a version-1 session.json, one segment to the end, leaves open)."""
    for segment in segments:
        if segment.trials is None or trial < segment.first_trial + segment.trials:
            return segment.source
    return segments[-1].source


def _session_key(participant: str, name: str):
    interface, _, task = name.rpartition("-task")
    if not task.isdigit():
        return None
    return (participant, interface, int(task))


#: The long table's columns: what each means, and its unit.
LONG_CODEBOOK = {
    "participant": ("participant id", ""),
    "interface": ("the interface used", ""),
    "task": ("1: reach and grab; 2: pick and drop into the bin", ""),
    "trial": ("trial number in the session", ""),
    "object_x_m": ("object position on the floor, x", "m"),
    "object_z_m": ("object position on the floor, z", "m"),
    "spawn_time_s": ("when the object appeared, from the session's start", "s"),
    "grab_time_s": ("when it was grabbed (empty: never)", "s"),
    "drop_time_s": ("when it was dropped (empty: never)", "s"),
    "task_time_s": ("appearance to grab (task 1) or to landing in the bin (task 2); the time limit on a timeout", "s"),
    "success": ("the trial succeeded (True/False)", ""),
    "timeout": ("the trial ran out of time (True/False)", ""),
    "collisions": ("end-effector collisions with the bin or obstacles", "count"),
    "path_length_m": ("distance the end effector travelled", "m"),
    "pick_commands": ("pick commands given", "count"),
    "drop_commands": ("drop commands given", "count"),
    "ik_failures": ("ticks on which the IK refused a step (out of reach)", "count"),
    "grab_ee_x_m": ("end-effector centre at the (last) grab, x (empty: never grabbed, or an older table)", "m"),
    "grab_ee_y_m": ("end-effector centre at the (last) grab, y (height)", "m"),
    "grab_ee_z_m": ("end-effector centre at the (last) grab, z", "m"),
    "order": ("the interface's position in the participant's order (1 = first)", ""),
    "source": (
        "who made the trial: human (a person at a live device), recorded (a person's recording replayed) or "
        "scripted (a simulated operator: not human data)",
        "",
    ),
}
EXPORT_FORMATS = ("csv", "parquet", "wide", "sav")
_SOURCE_MEANING = "who made the participant's trials: human, recorded, scripted (simulated: not human data), or mixed"


#: The questionnaire scores the exports carry, per interface: what each means, and its range.
SCORE_CODEBOOK = {
    "tlx_raw": ("NASA-TLX workload, raw: the mean of the six subscale ratings", "0-100"),
    "tlx_weighted": ("NASA-TLX workload, weighted by the 15 pairwise comparisons (empty: not asked)", "0-100"),
    "sus": ("System Usability Scale score (Brooke 1996)", "0-100"),
}


def _demographic_columns(demographics) -> tuple[list[str], dict]:
    """The demographic questions answered (in the form's order) and each participant's answers."""
    from armcli.formats.questionnaires import DEMOGRAPHIC_ANSWERS

    answers: dict = {}
    for row in demographics or []:
        answers.setdefault(row["participant"], {})[row["question"]] = row["answer"]
    asked = {q for given in answers.values() for q in given}
    return [q for q in DEMOGRAPHIC_ANSWERS if q in asked] + sorted(asked - set(DEMOGRAPHIC_ANSWERS)), answers


def with_answers(frame, scores=None, demographics=None):
    """The long table with each trial's participant's demographic answers and the questionnaire scores of
    its participant and interface (columns after the trial's own). Returns (table, codebook rows added)."""
    questions, answers = _demographic_columns(demographics)
    book = {q: (f"demographics: {q.replace('_', ' ')} (empty: not answered)", "") for q in questions}
    frame = frame.copy()
    for q in questions:
        frame[q] = frame["participant"].map(lambda p, q=q: answers.get(p, {}).get(q, ""))
    if scores is not None and len(scores):
        keyed = scores.set_index(["participant", "interface"])
        for measure, (meaning, unit) in SCORE_CODEBOOK.items():
            lookup = keyed[measure].to_dict()
            frame[measure] = [lookup.get(key, float("nan")) for key in zip(frame["participant"], frame["interface"])]
            book[measure] = (f"{meaning}, of the participant's interface (empty: not answered)", unit)
    return frame, book


def wide_table(frame, interfaces=None, scores=None, demographics=None):
    """One row per participant (for JASP, jamovi, SPSS), its columns in this order: ``participant``,
    ``source``, the demographic answers (one column per question, in the form's order), then per interface
    (in the study's order, else sorted) its position in the participant's order ``<interface>_order``, per
    task ``<interface>_task<N>_time_s`` (geometric mean of the successful trials' times), ``_success``
    (rate) and ``_trials``, and the questionnaire scores ``<interface>_tlx_raw``, ``_tlx_weighted`` and
    ``_sus`` (``scores``: one row per participant and interface). Returns (table, codebook rows)."""
    import numpy as np
    import pandas as pd

    questions, answers = _demographic_columns(demographics)
    rows: dict = {}
    book = {"participant": ("participant id", ""), "source": (_SOURCE_MEANING, "")}
    for q in questions:
        book[q] = (f"demographics: {q.replace('_', ' ')} (empty: not answered)", "")
    present = set(frame["interface"])
    order = [i for i in (interfaces or sorted(present)) if i in present]
    tasks = sorted(frame["task"].unique())
    for interface in order:
        book[f"{interface}_order"] = (f"position of {interface} in the participant's order (1 = first)", "")
        for task in tasks:
            stem = f"{interface}_task{task}"
            book[f"{stem}_time_s"] = (
                f"{interface}, task {task}: geometric mean task time of the successful trials",
                "s",
            )
            book[f"{stem}_success"] = (f"{interface}, task {task}: share of trials that succeeded", "0-1")
            book[f"{stem}_trials"] = (f"{interface}, task {task}: trials run", "count")
        if scores is not None and len(scores):
            for measure, (meaning, unit) in SCORE_CODEBOOK.items():
                book[f"{interface}_{measure}"] = (f"{interface}: {meaning}", unit)
    for (person, interface, task), group in frame.groupby(["participant", "interface", "task"], sort=True):
        row = rows.setdefault(person, {"participant": person, **answers.get(person, {})})
        ok = group[group["success"].astype(bool)]
        stem = f"{interface}_task{task}"
        row[f"{stem}_time_s"] = float(np.exp(np.log(ok["task_time_s"]).mean())) if len(ok) else np.nan
        row[f"{stem}_success"] = float(group["success"].astype(bool).mean())
        row[f"{stem}_trials"] = len(group)
        row[f"{interface}_order"] = int(group["order"].iloc[0])
        if "source" in group:
            kinds = set(group["source"]) | ({row["source"]} if "source" in row else set())
            row["source"] = kinds.pop() if len(kinds) == 1 else "mixed"
    if scores is not None and len(scores):
        for _, score in scores.iterrows():
            if score["participant"] in rows and score["interface"] in present:
                for measure in SCORE_CODEBOOK:
                    rows[score["participant"]][f"{score['interface']}_{measure}"] = score[measure]
    table = pd.DataFrame(list(rows.values()))
    for q in questions:
        table[q] = table[q].fillna("") if q in table else ""
    return table.reindex(columns=[c for c in book if c in table.columns or c.endswith(tuple(SCORE_CODEBOOK))]), book


def codebook_text(book: dict, provenance: list[str]) -> str:
    """The codebook of an export: where it came from, then every column with its meaning and unit."""
    lines = ["# Codebook", ""] + provenance + ["", "| column | meaning | unit |", "| --- | --- | --- |"]
    lines += [f"| {name} | {meaning} | {unit} |" for name, (meaning, unit) in book.items()]
    return "\n".join(lines) + "\n"


def export_trials(
    frame,
    path: Path,
    fmt: str,
    provenance: list[str] | None = None,
    *,
    interfaces: list[str] | None = None,
    scores=None,
    demographics: list[dict] | None = None,
) -> Path:
    """Write the tidy table (``csv``, ``parquet``: one row per trial) or the wide one (``wide``: CSV,
    ``sav``: SPSS with variable labels) atomically, and its codebook beside it (``<name>.codebook.md``);
    returns the codebook's path. Both carry the demographic answers (``demographics``: rows of
    demographics.csv) and the questionnaire scores (``scores``: one row per participant and interface)."""
    if fmt not in EXPORT_FORMATS:
        raise ArmcliError(f"unknown export format {fmt!r}; choose {', '.join(EXPORT_FORMATS)}")
    if fmt in ("wide", "sav"):
        table, book = wide_table(frame, interfaces, scores, demographics)
    else:
        table, added = with_answers(frame, scores, demographics)
        book = {c: LONG_CODEBOOK.get(c, ("", "")) for c in frame.columns} | added
    if fmt in ("csv", "wide"):
        with atomic_write(path) as handle:
            handle.write(spreadsheet_frame(table).to_csv(index=False))
    elif fmt == "parquet":
        try:
            import pyarrow  # type: ignore[import-untyped]  # noqa: F401
        except ImportError:
            raise ArmcliError("Parquet needs pyarrow: pip install pyarrow") from None
        with atomic_write(path, "wb") as handle:
            table.to_parquet(handle, index=False)
    else:
        _write_sav(table, book, path)
    codebook = path.with_name(path.name + ".codebook.md")
    with atomic_write(codebook) as handle:
        handle.write(codebook_text(book, provenance or []))
    return codebook


def _write_sav(table, book: dict, path: Path) -> None:
    """An SPSS .sav file with each column's meaning as its variable label (pyreadstat, the ``spss`` extra),
    written under a temporary name and renamed into place."""
    import os
    import tempfile

    try:
        import pyreadstat
    except ImportError:
        raise ArmcliError("SPSS files need pyreadstat: pip install 'armcli[spss]'") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        labels = {name: (f"{meaning} ({unit})" if unit else meaning) for name, (meaning, unit) in book.items()}
        pyreadstat.write_sav(table, tmp, column_labels=[labels.get(c, c) for c in table.columns])
        os.chmod(tmp, default_file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


#: Where ``study export`` writes each format when no file is named (inside the study folder).
DEFAULT_EXPORT_NAMES = {
    "csv": "trials.csv",
    "parquet": "trials.parquet",
    "wide": "trials-wide.csv",
    "sav": "trials-wide.sav",
}


@dataclass
class Export:
    """What ``export_study`` wrote: the table, its codebook, how many rows (trials, or participants for the
    wide formats), and the study (its spec, its data with what was left out)."""

    target: Path
    codebook: Path
    rows: int
    data: StudyData
    spec: StudySpec


def export_study(folder: str | Path, fmt: str = "csv", out: str | Path | None = None) -> Export:
    """Export a study's trials (``fmt``: csv, parquet, wide or sav) to ``out`` (default: the study folder's
    :data:`DEFAULT_EXPORT_NAMES`), with its codebook beside it; every row says who made it (``source``)."""
    from armcli.study.provenance import export_lines, provenance
    from armcli.study.spec import load_study

    folder = Path(folder)
    spec = load_study(folder)
    if fmt not in EXPORT_FORMATS:
        raise ArmcliError(f"unknown export format {fmt!r}; choose {', '.join(EXPORT_FORMATS)}")
    data = load_study_trials(spec)
    target = Path(out) if out is not None else folder / DEFAULT_EXPORT_NAMES[fmt]
    from armcli.formats.outputs import check_output

    check_output("--out", target, study=folder)
    check_output("--out", target.with_name(target.name + ".codebook.md"), study=folder)
    lines = export_lines(provenance(folder, data.sources, spec.seed), folder, spec.seed)
    from armcli.formats.questionnaires import answers_path, read_answers
    from armcli.study.questionnaire import study_questionnaires

    scores, _ = study_questionnaires(folder)
    demographics = read_answers(answers_path(folder, "demographics"), "demographics")
    from armcli.study.lock import study_lock

    inside = target.resolve().is_relative_to(folder.resolve())
    with study_lock(folder, "study export", wait_s=30.0) if inside else contextlib.nullcontext():
        codebook = export_trials(
            data.trials, target, fmt, lines, interfaces=list(spec.interfaces), scores=scores, demographics=demographics
        )
    rows = len(data.trials) if fmt in ("csv", "parquet") else data.trials["participant"].nunique()
    return Export(target, codebook, rows, data, spec)
