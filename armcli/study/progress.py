"""Where a study stands: each session done, partial or to do, and who does what next (``armcli study
next`` and ``armcli study status``), from the counterbalancing in study.toml and the sessions on disk."""

from __future__ import annotations

from dataclasses import dataclass

from armcli.formats.session_meta import read_session_meta
from armcli.formats.trials import session_damage
from armcli.study.spec import StudySpec, session_folder, session_seed

DONE, PARTIAL, TO_DO = "done", "partial", "to do"


def session_state(spec: StudySpec, participant: str, interface: str, task: int) -> str:
    """``done`` (a complete session), ``partial`` (a folder that is not complete: stopped early or
    damaged) or ``to do`` (no folder)."""
    folder = session_folder(spec, participant, interface, task)
    if not folder.exists():
        return TO_DO
    if session_damage(folder) is not None:
        return PARTIAL
    return (
        PARTIAL if read_session_meta(folder).partial else DONE
    )  # a live session stopped early is kept, marked partial


@dataclass(frozen=True)
class NextCondition:
    """What a participant does next: the condition, its place in their order, its seed, and whether the
    questionnaires about the interface follow it (after its last task)."""

    participant: str
    interface: str
    task: int
    position: int  # 1-based, among the participant's sessions
    sessions: int
    trials: int
    practice_trials: int
    seed: int
    state: str  # to do, or partial (to redo or continue)
    questionnaires_after: bool


def participant_sessions(spec: StudySpec, participant: str) -> list[tuple[str, int]]:
    """The participant's (interface, task) sessions in their counterbalanced order."""
    orders, tasks = spec.orders(), spec.task_orders()
    return [(i, t) for i in orders[participant] for t in tasks[participant]]


def next_condition(spec: StudySpec, participant: str | None = None) -> NextCondition | None:
    """The next session to run: the participant's first session not done (or, without a participant, the
    first participant's in study order with one left). None when everything is done."""
    people = [participant] if participant is not None else list(spec.participants)
    for person in people:
        order = participant_sessions(spec, person)
        for position, (interface, task) in enumerate(order, start=1):
            state = session_state(spec, person, interface, task)
            if state == DONE:
                continue
            later = [t for i, t in order[position:] if i == interface]
            return NextCondition(
                participant=person,
                interface=interface,
                task=task,
                position=position,
                sessions=len(order),
                trials=spec.trials,
                practice_trials=spec.practice_trials,
                seed=session_seed(spec, person, interface, task),
                state=state,
                questionnaires_after=spec.kind_of(person) == "human" and not later,
            )
    return None


def study_progress(spec: StudySpec) -> list[dict]:
    """One row per participant: sessions done, partial and to do, and the next condition (or None)."""
    # The orders once for everyone (asking them per participant made 2,000 participants take 42 s and the
    # allowed 10,000 never end): linear in the participants' sessions.
    orders, tasks = spec.orders(), spec.task_orders()
    rows = []
    for person in spec.participants:
        order = [(i, t) for i in orders[person] for t in tasks[person]]
        states = [session_state(spec, person, i, t) for i, t in order]
        upcoming = next((session for session, state in zip(order, states) if state != DONE), None)
        rows.append(
            {
                "participant": person,
                DONE: states.count(DONE),
                PARTIAL: states.count(PARTIAL),
                TO_DO: states.count(TO_DO),
                "next": None if upcoming is None else f"{upcoming[0]} task {upcoming[1]}",
            }
        )
    return rows


def next_step(spec: StudySpec, missing: list[tuple[str, str, int]]) -> str:
    """The command that makes the ``missing`` sessions: ``study run`` simulates scripted participants'; a
    person's is recorded with ``study record`` (``study run`` runs nothing for them)."""
    people = sorted({p for p, _, _ in missing if spec.kind_of(p) == "human"})
    scripted = sorted({p for p, _, _ in missing if spec.kind_of(p) != "human"})
    steps = []
    if scripted:
        steps.append(f"run `armcli study run {spec.folder}`")
    if people:
        more = f" (and {', '.join(people[1:4])}{' ...' if len(people) > 4 else ''})" if len(people) > 1 else ""
        steps.append(f"record with `armcli study record {spec.folder} --participant {people[0]}`{more}")
    return "; ".join(steps)
