"""``armcli study init``: a new study folder with a commented study.toml (every key explained, the shipped
defaults), a README for the experimenter (the procedure) and the empty folders the study fills."""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

from armcli.errors import StudyError
from armcli.formats.atomic import atomic_folder, atomic_write
from armcli.study.spec import study_from_mapping

STUDY_TEMPLATE = """# armcli study file, format version 1. Every key is optional unless marked; the values shown are the
# shipped defaults. `armcli study next`, `study status`, `study record` (people) or `study run` (scripted
# participants) and `armcli report` all read this file.
format_version = 1                       # required
name = {name}                          # required: a line of text, shown in the report

# The arm and world (paths relative to this folder; default: the shipped titan4 arm and default world).
# arm = "arm.toml"
# world = "world.toml"
# population = "population.toml"         # scripted participants' parameter table (default: the shipped one)

interfaces = {interfaces}   # compared within each participant
tasks = {tasks}                           # task 1: reach and grab; task 2: grab and drop in the bin
trials = {trials}                             # timed trials per session (one session = one interface x task)
practice_trials = {practice}                     # untimed trials before each session's timed ones (not analysed)
time_limit_s = 60.0                      # a trial not finished by then is a timeout (a censored time)
counterbalance = "latin"                 # balanced Latin square of the interface order ("none": as listed)
counterbalance_tasks = false             # true: alternate the task order within an interface across turns

[participants]
kind = {kind}                       # "human" (recorded live) or "scripted" (simulated operators)
count = {participants}                               # a multiple of the Latin square's orders keeps it balanced
seed = {seed}                             # every session's seed derives from it, the participant and condition
prefix = "P"                             # participant ids: P01, P02, ...

# Asked in the terminal after each interface (people only), and demographics once per participant.
[questionnaires]
tlx = true                               # NASA-TLX, raw: six 0-100 subscales in steps of 5
tlx_weighted = false                     # also the 15 pairwise comparisons of the weighted TLX
sus = true                               # System Usability Scale: 10 items, 1-5
demographics = ["age_band", "handedness"]   # any of: age_band, gender, handedness, gaming, robot_experience

[analysis]
primary = "rm_anova"                     # the primary analysis: "rm_anova", "lmm" or "friedman"
"""

README_TEMPLATE = """# {name}: running the study

This folder is an armcli study: `study.toml` says what is compared and how, `sessions/` fills with one
folder per participant and condition, `questionnaires/` with their answers, and `armcli report .` analyses
it all. Participants: {participants} ({kind}); interfaces: {interfaces}; tasks: {tasks}; {trials} timed trials
per session{practice_note}.

## For each participant

1. Consent: explain the study, what is recorded (input events, task times, questionnaire answers; no
   video), that they may stop at any time; get written consent before starting.
2. Who is next and what they do: `armcli study next . --participant P01` (the interface and task order
   come from the counterbalancing; do not change them by hand).
3. Seat them at the interface; explain its controls with the README's interface section; let them try it.
4. Run the session: `armcli study record . --participant P01` (practice trials first if study.toml asks;
   Esc twice or Ctrl-C stops a session and keeps what was done, marked partial).
5. After the last task with an interface: the questionnaires (NASA-TLX, SUS) in the terminal.
6. Offer a break between interfaces (two or three minutes); then back to step 2.

`armcli study status .` shows everyone's progress (done, partial, to do). `armcli report .` can be run at
any time; it says which sessions are missing.

## What each file holds

- `study.toml`: the design (every key explained in it).
- `sessions/P01/keyboard-task1/`: `trials.csv` (one row per trial), `events.jsonl.gz` (the recording that
  replays it), `session.json` (seed, order, source and checksums: a session without it is not complete).
- `questionnaires/`: the answers, one tidy CSV per questionnaire.
- `report/`: what `armcli report .` writes (replaced whole each time).
"""


def init_study(
    folder: str | os.PathLike,
    *,
    interfaces: list[str],
    tasks: list[int],
    trials: int,
    participants: int,
    simulated: bool,
    practice_trials: int = 0,
    seed: int = 2026,
) -> list[Path]:
    """Write a new study folder (it may exist but must not hold a study.toml); returns the files written.
    The study.toml written is checked as :func:`load_study` would read it, so a bad option is refused before any
    file is left behind."""
    folder = Path(folder)
    if (folder / "study.toml").exists():
        raise StudyError(f"{folder / 'study.toml'}: already exists; `armcli study init` starts a new study")
    name = folder.resolve().name or "study"
    values = {
        "name": json.dumps(name, ensure_ascii=False),  # \ud83d-style escapes are not TOML
        "interfaces": "[" + ", ".join(f'"{i}"' for i in interfaces) + "]",
        "tasks": "[" + ", ".join(str(t) for t in tasks) + "]",
        "trials": trials,
        "practice": practice_trials,
        "kind": json.dumps("scripted" if simulated else "human"),
        "participants": participants,
        "seed": seed,
    }
    text = STUDY_TEMPLATE.format(**values)
    # checked, as the user's file, before anything is written where the user asked
    study_from_mapping(tomllib.loads(text), folder, str(folder / "study.toml"))
    readme = README_TEMPLATE.format(
        name=name,
        participants=participants,
        kind="people" if not simulated else "scripted participants",
        interfaces=", ".join(interfaces),
        tasks=", ".join(map(str, tasks)),
        trials=trials,
        practice_note=f", after {practice_trials} practice trials" if practice_trials else "",
    )
    try:
        if not folder.exists():  # a new study is built aside and renamed into place: a full disk leaves nothing
            with atomic_folder(folder) as staging:
                _fill(staging, readme, text)
            return [folder / "README.md", folder / "study.toml"]
        return [folder / name for name in _fill(folder, readme, text)]
    except OSError as exc:
        raise StudyError(f"{folder}: cannot be written ({exc.strerror or exc}); no study.toml was written") from None


def _fill(folder: Path, readme: str, text: str) -> list[str]:
    """A study's folders, its README (unless there is one) and study.toml last; the names written."""
    written = []
    for sub in ("sessions", "questionnaires", "recordings"):
        (folder / sub).mkdir(exist_ok=True)
    if not (folder / "README.md").exists():
        with atomic_write(folder / "README.md") as handle:
            handle.write(readme)
        written.append("README.md")
    with atomic_write(folder / "study.toml") as handle:
        handle.write(text)
    return [*written, "study.toml"]
