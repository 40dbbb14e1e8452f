"""Recording a participant: run their next condition (live, from a recording, or scripted in their place)
with the study's arm, world, settings, seed and time limit, and file the session into the study
(``armcli study record``).

A session stopped early is kept, marked partial; continued later (``resume``), its recording holds every
segment (who made which trials, with which device, when), so it replays alone to its ``trials.csv``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armcli.errors import ArmcliError
from armcli.formats.outputs import check_writable, temporary_base, unfiled_place
from armcli.study.build import LIVE_DEVICES, SessionPlan, SessionRun, build_session, continue_run, plan_replay

#: ``source="scripted"``: a scripted participant takes the person's place (a rehearsal with no recording).
SCRIPTED = "scripted"


@dataclass
class LiveRun:
    """How a live segment ended: its run, whether its device went away, whether Ctrl-C ended it, and the
    microphone's audio (16 kHz int16 samples from the segment's start) when one was listening, and the
    participant's speech enrollment (:class:`armcli.speech.enrollment.Enrollment`) when its recogniser was
    adapted to one."""

    run: SessionRun
    lost: bool
    interrupted: bool
    audio: Any = None
    enrollment: Any = None


#: ``live(plan, practice)`` runs a plan on the live device (the CLI's terminal or station) and returns a
#: LiveRun; ``practice`` says it is the untimed practice block.
LiveRunner = Callable[[SessionPlan, bool], LiveRun]


@dataclass(frozen=True)
class Condition:
    """The session a participant records: interface, task, the folder it goes to, and the practice before."""

    interface: str
    task: int
    folder: Path
    position: int
    order: int
    practice: tuple[int, int]
    order_override: bool


def choose_condition(spec, participant: str, interface: str | None, say: Callable[[str], None]) -> Condition:
    """The participant's next counterbalanced condition, or their next ``interface`` session (which breaks
    the order: ``say`` warns, and session.json records it)."""
    from armcli.study.progress import DONE, next_condition, participant_sessions, session_state
    from armcli.study.spec import session_folder

    if participant not in spec.participants:
        raise ArmcliError(f"{participant!r} is not a participant of {spec.folder}")
    order = participant_sessions(spec, participant)
    planned = next_condition(spec, participant)
    if interface is None:
        if planned is None:
            raise ArmcliError(f"{participant}: every session is done")
        chosen, task = planned.interface, planned.task
    else:
        if interface not in spec.interfaces:
            raise ArmcliError(f"{interface!r} is not an interface of {spec.folder} ({', '.join(spec.interfaces)})")
        left = [t for i, t in order if i == interface and session_state(spec, participant, i, t) != DONE]
        if not left:
            raise ArmcliError(f"{participant}: every {interface} session is done")
        chosen, task = interface, left[0]
    broken = planned is not None and (planned.interface, planned.task) != (chosen, task)
    if broken:
        assert planned is not None
        say(
            f"Warning: {participant}'s order says {planned.interface} task {planned.task} next; recording "
            f"{chosen} task {task} breaks the counterbalancing (session.json says so)"
        )
    position = order.index((chosen, task))
    before = [i for i, _ in order[:position]]
    practice = (position * spec.trials, before.count(chosen) * spec.trials)
    order_position = spec.orders()[participant].index(chosen) + 1
    folder = session_folder(spec, participant, chosen, task)
    return Condition(chosen, task, folder, position, order_position, practice, broken)


def _earlier(spec, target: Path, condition: Condition) -> tuple[SessionRun | None, list[str]]:
    """A partial session's earlier segments, replayed from its recording, and its trials.csv rows (text);
    refused when the folder is damaged or its recording does not replay to its trials."""
    from armcli.formats.toml_files import load_interface_settings
    from armcli.formats.trials import read_trials_csv, session_damage, trials_csv_text
    from armcli.study.build import earlier_segments_plan, run_plan

    damage = session_damage(target)
    if damage is not None:
        raise ArmcliError(f"{target}: cannot be continued ({damage}); --redo runs it again")
    text = (target / "trials.csv").read_text(encoding="utf-8")
    rows = text.splitlines()[1:]
    if len(read_trials_csv(target / "trials.csv")) != len(rows):
        raise ArmcliError(f"{target / 'trials.csv'}: cannot be continued (unexpected lines); --redo runs it again")
    settings = load_interface_settings(condition.interface, spec.settings_paths.get(condition.interface))
    recording = target / "events.jsonl.gz"
    earlier = run_plan(earlier_segments_plan(recording, condition.interface, settings, trials=len(rows)))
    if trials_csv_text(earlier.trials) != text:
        raise ArmcliError(
            f"{target}: its recording does not replay to its trials.csv, so it cannot be continued; --redo runs it "
            "again"
        )
    assert earlier.plan.recording is not None
    if earlier.plan.recording["version"] == 1:  # its recording kept no segment: session.json says who it was
        from armcli.formats.session_meta import read_session_meta

        (said,) = read_session_meta(target).segments
        earlier.segments = [dataclasses.replace(said, first_trial=1, trials=len(rows))]
    return earlier, rows


def record_participant(
    folder: Path,
    participant: str,
    *,
    interface: str | None = None,
    source: Path | str | None = None,
    redo: bool = False,
    resume: bool = False,
    say: Callable[[str], None] = lambda text: None,
    live: LiveRunner | None = None,
    microphone: bool = False,
    ask: Callable[[list, str], dict] | None = None,
) -> tuple[str, bool]:
    """Run and file one session; returns a one-line summary and whether it was interrupted (Ctrl-C).

    ``interface`` overrides the counterbalanced condition (session.json records the broken order);
    ``source`` rehearses the session from a recording (its own seed and settings, so that it replays what
    was measured: source ``recorded``), or, as ``"scripted"``, with a scripted participant drawn for this id
    (source ``scripted``); otherwise ``live`` runs it on the person's device (source ``human``), after the
    study's practice trials. ``microphone``: the depth interface's spoken commands (the live runner's to use).
    ``ask(questions, interface)``, when given, asks a person the study's questionnaires once their last
    session with the interface is filed whole (the station's page does), and saves the answers.
    """
    from armcli.study import load_study
    from armcli.study.progress import PARTIAL, session_state

    spec = load_study(folder)
    condition = choose_condition(spec, participant, interface, say)
    if microphone and condition.interface != "depth":
        raise ArmcliError(
            f"--mic works the depth interface's gripper; {participant}'s session is {condition.interface}"
        )
    target = condition.folder
    state = session_state(spec, participant, condition.interface, condition.task)
    if state == PARTIAL and not (redo or resume):
        raise ArmcliError(
            f"{target}: a partial session is there; --continue runs its remaining trials, --redo runs it again "
            "from its first trial"
        )
    earlier, rows = _earlier(spec, target, condition) if resume and state == PARTIAL else (None, [])
    abandoned = _abandoned(target) if redo and state == PARTIAL else _kept(target) if earlier else ()
    first_trial = len(rows) + 1
    check_writable(target.parent)  # before anyone starts: a session that cannot be filed is not run
    before = _fingerprint(target)
    run, lost, interrupted, *spoken = _run_condition(spec, participant, condition, source, first_trial, live, say)
    heard = dict(zip(("audio", "enrollment"), spoken))  # the microphone's audio and the speech enrollment
    if run is None:  # stopped in the practice block: there is nothing to file
        what = f"{participant}, {condition.interface} task {condition.task}"
        return f"{what}: stopped during the practice block; nothing filed", interrupted
    whole = continue_run(earlier, run)
    partial = lost or interrupted or len(whole.trials) < spec.trials
    from armcli.study.lock import study_lock

    with study_lock(spec.folder, f"study record {participant}", wait_s=60.0):
        if _fingerprint(target) != before:  # another command filed this session while this one ran
            kept = _unfiled_folder(spec.folder, participant, condition)
            _file(kept, whole, condition, partial, keep_beside=False, **heard)
            raise ArmcliError(
                f"{target}: another armcli command filed this session while this one ran; this session is kept "
                f"whole in {kept} (not in the study: compare the two and move one in by hand)"
            )
        try:
            _file(target, whole, condition, partial, keep_beside=earlier is not None, abandoned=abandoned, **heard)
        except OSError as exc:  # the disk filled or went read-only during the session: keep it elsewhere
            kept = _unfiled_folder(temporary_base(), participant, condition)
            _file(kept, whole, condition, partial, keep_beside=False, **heard)
            raise ArmcliError(
                f"{target}: cannot be written ({exc.strerror or exc}); the session is kept whole in {kept}"
            ) from None
    done = sum(r.success for r in run.trials)
    asked_about = _questionnaires(spec, participant, condition, ask) if ask is not None and not partial else ""
    status = "partial: " if partial else ""
    trials = f"{len(run.trials)} trial(s), {done} succeeded" + (f" (from trial {first_trial})" if rows else "")
    filed = f"{participant}, {condition.interface} task {condition.task}: {status}{trials}; filed in {target}"
    return filed + (f"; questionnaires: {asked_about}" if asked_about else ""), interrupted


def _fingerprint(target: Path) -> bytes | None:
    """What a session folder's session.json holds (None: no session there): what filing checks has not
    changed since the session started."""
    try:
        return (target / "session.json").read_bytes()
    except FileNotFoundError:
        return None


def _unfiled_folder(base: Path, participant: str, condition: Condition) -> Path:
    """Where a session that cannot go into its folder is kept whole, a name that says whose it is and when."""
    return unfiled_place(base, f"{participant}-{condition.interface}-task{condition.task}")


def _questionnaires(spec, participant: str, condition: Condition, ask) -> str:
    """Once a person's every session with the interface is filed whole, the study's questionnaires about it
    (and the demographics the first time), asked by ``ask`` and saved; their summary ("" if none)."""
    from armcli.study.progress import DONE, session_state
    from armcli.study.questionnaire import asked, save_all

    if spec.kind_of(participant) != "human":
        return ""
    tasks = spec.task_orders()[participant]
    if any(session_state(spec, participant, condition.interface, t) != DONE for t in tasks):
        return ""
    items = asked(spec.folder, participant, spec.questionnaires)
    if not items:
        return ""
    return save_all(spec.folder, participant, condition.interface, ask(items, condition.interface))


def _run_condition(spec, participant, condition: Condition, source, first_trial: int, live, say):
    """The new segment: (run, device lost, interrupted, the microphone's audio or None, the speech enrollment
    or None)."""
    from armcli.study.build import run_plan
    from armcli.study.spec import participant_params, session_seed

    common = dict(
        arm=spec.arm_path,
        world=spec.world_path,
        settings=spec.settings_paths.get(condition.interface),
        task=condition.task,
        trials=spec.trials,
        time_limit_s=spec.time_limit_s,
        participant=participant,
        seed=session_seed(spec, participant, condition.interface, condition.task),
        practice=condition.practice,
        first_trial=first_trial,
    )
    if source is not None and str(source) == SCRIPTED:
        params = participant_params(spec, participant)
        plan = build_session(condition.interface, **common, params=params)
        return run_plan(plan), False, False, None, None
    if source is not None:
        return _rehearse(spec, participant, condition, Path(source), first_trial, common), False, False, None, None
    if live is None:
        raise ArmcliError("a live session needs a live device")
    plan = build_session(condition.interface, **common, source="human", device=LIVE_DEVICES[condition.interface])
    if spec.practice_trials and first_trial == 1:
        say(f"{spec.practice_trials} practice trials first (not analysed)")
        practice = build_session(
            condition.interface,
            **{**common, "trials": spec.practice_trials, "seed": common["seed"] + 1, "practice": (0, 0)},
            source="human",
        )
        warm_up = live(practice, True)
        if warm_up.interrupted or warm_up.lost or len(warm_up.run.trials) < spec.practice_trials:
            return None, warm_up.lost, warm_up.interrupted, None, None  # Esc Esc in practice ends it, as timed
    outcome = live(plan, False)
    return outcome.run, outcome.lost, outcome.interrupted, outcome.audio, outcome.enrollment


def _rehearse(spec, participant, condition: Condition, source: Path, first_trial: int, common: dict) -> SessionRun:
    """A recording replayed as this session (with the study's arm, world and settings, which it must match)."""
    from armcli.study.build import run_plan

    plan = plan_replay(
        source,
        interface=condition.interface,
        arm=common["arm"],
        world=common["world"],
        settings=common["settings"] if common["settings"] is not None else _shipped(condition.interface),
        expect={"task": condition.task, "trials": spec.trials},
        participant=participant,
        practice=condition.practice,
    )
    if plan.config.first_trial != first_trial:
        raise ArmcliError(
            f"{source}: starts at trial {plan.config.first_trial}; this session goes on from trial {first_trial}"
        )
    return run_plan(plan)


def _shipped(interface: str):
    from armcli.formats.toml_files import load_interface_settings

    return load_interface_settings(interface)


def _abandoned(target: Path) -> tuple:
    """The attempts a redo leaves behind: the partial session there now (kept in ``abandoned-N/``, its
    trials and segments as far as its files tell) after those it had itself abandoned."""
    from armcli.errors import FormatError
    from armcli.formats.session_meta import Abandoned, read_session_meta
    from armcli.formats.trials import read_trials_csv

    try:
        meta = read_session_meta(target)
        before, segments = meta.abandoned, meta.segments
    except FormatError:  # a damaged session.json: its files are kept all the same
        before, segments = (), ()
    try:
        trials = len(read_trials_csv(target / "trials.csv"))
    except ArmcliError:
        trials = 0
    return (*before, Abandoned(f"abandoned-{len(before) + 1}", trials, segments))


def _kept(target: Path) -> tuple:
    """The attempts a session being continued had abandoned before (they stay with it)."""
    from armcli.formats.session_meta import read_session_meta

    return read_session_meta(target).abandoned


def _keep_abandoned(target: Path, staging: Path, abandoned: tuple, redo: bool) -> None:
    """Copy the older attempts into ``staging`` as they were and, for a redo, the attempt it replaces into
    ``staging/abandoned-N/``."""
    import shutil

    older = abandoned[:-1] if redo else abandoned
    newest = staging / abandoned[-1].kept_in
    if redo:
        newest.mkdir()
    for old in target.iterdir():
        if old.is_dir() and any(old.name == a.kept_in for a in older):
            shutil.copytree(old, staging / old.name)
        elif old.is_file() and redo:
            shutil.copy2(old, newest / old.name)


def _file(
    target: Path,
    run: SessionRun,
    condition: Condition,
    partial: bool,
    keep_beside: bool,
    abandoned: tuple = (),
    audio=None,
    enrollment=None,
) -> None:
    """Write the session's folder whole: its recording (every segment), trials.csv, the new segment's
    microphone audio (``microphone-N.wav``, N its segment, named in the segment), session.json last. A
    continued session keeps what else its folder held (an older armcli's recording of a later segment, an
    earlier segment's audio); a redone one keeps the attempt it replaces, whole, in ``abandoned-N/``."""
    from armcli.formats.atomic import atomic_folder
    from armcli.formats.trials import trials_csv_text, write_session_meta

    with atomic_folder(target) as staging:
        if abandoned:
            _keep_abandoned(target, staging, abandoned, redo=not keep_beside)
        if keep_beside:
            import shutil

            for old in target.iterdir():
                if old.is_file() and old.name not in ("trials.csv", "session.json", "events.jsonl.gz"):
                    shutil.copy2(old, staging / old.name)
        if audio is not None:
            from armcli.speech.audio import write_wav

            name = f"microphone-{len(run.segments)}.wav"
            write_wav(staging / name, audio)  # for listening again and for measuring the recogniser on people
            run.segments[-1] = dataclasses.replace(run.segments[-1], microphone_audio=name)
        if enrollment is not None:
            from armcli.speech.audio import write_wav

            name = f"enrollment-{len(run.segments)}.wav"
            write_wav(staging / name, enrollment.audio)  # the confirmed prompts: the recogniser measured on people
            run.segments[-1] = dataclasses.replace(run.segments[-1], speech_enrollment=enrollment.record(name))
        run.write_recording(staging / "events.jsonl.gz")
        # The earlier segments' rows are those of their trials.csv: their replay was checked to give them.
        (staging / "trials.csv").write_text(trials_csv_text(run.trials), encoding="utf-8")
        meta = run.session_meta(
            condition.order, partial=partial, order_override=condition.order_override, abandoned=abandoned
        )
        write_session_meta(staging, meta)
