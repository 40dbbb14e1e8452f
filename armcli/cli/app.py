"""The ``armcli`` command: parse, call the library, render, exit. Commands are declared here (with the
shared options of :mod:`armcli.cli.options`); what they do lives in one module per command family
(:mod:`.session`, :mod:`.live`, :mod:`.report`, :mod:`.gesture`, :mod:`.speech`) and in the library.

Exit codes: 0 success; 1 a valid answer that is a failure (an unreachable target); 2 bad input (a
malformed file, a non-finite number, an unknown option), printed as one line ``Error: ...``.
Heavy libraries (pandas, pymunk, matplotlib) load inside the commands that need them.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from armcli import __version__
from armcli.cli.options import (
    ArmOption,
    EngineOption,
    InterfaceOption,
    JsonOption,
    ParticipantOption,
    SchedulerOption,
    SeedOption,
    StudyDir,
    TaskOption,
    TimeLimitOption,
    TrialsOption,
    WorldOption,
    fail,
    user_errors,
    whole_numbers,
)
from armcli.cli.population import CHECK_PARTICIPANTS
from armcli.errors import ArmcliError, Interrupted

APP_SETTINGS = dict(
    name="armcli",
    help="Robot-arm teleoperation research: IK for a yaw + three-pitch arm, batch user-study sessions, reports.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
    # Help is plain text: with rich markup, "[dask]" in "pip install 'armcli[dask]'" and "[settings]" vanish.
    rich_markup_mode=None,
)
app = typer.Typer(**APP_SETTINGS)

SOLVE_SETTINGS = {"ignore_unknown_options": True}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"armcli {__version__}")
        raise typer.Exit(0)


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """armcli: IK, sessions and study reports for robot-arm teleoperation research."""


@app.command(context_settings=SOLVE_SETTINGS)
def solve(
    x: Annotated[float, typer.Argument(help="Target x in m (world frame, Y up).", show_default=False)],
    y: Annotated[float, typer.Argument(help="Target y (height) in m.", show_default=False)],
    z: Annotated[float, typer.Argument(help="Target z in m.", show_default=False)],
    solver: Annotated[
        str, typer.Option("--solver", help="IK solver: analytic (default, exact), ccd (the paper's), ccd-restart.")
    ] = "analytic",
    arm: ArmOption = None,
    start: Annotated[
        Optional[tuple[float, float, float, float]],
        typer.Option(
            "--from", help="Warm start: YAW P1 P2 P3 in rad. Default: a cold start from home.", show_default=False
        ),
    ] = None,
    as_json: JsonOption = False,
) -> None:
    """Solve inverse kinematics for the end effector at X Y Z (m). Exit 1 when unreachable."""
    from armcli import kinematics
    from armcli.cli.render import make_console, print_solve, solve_json
    from armcli.formats.toml_files import load_arm

    with user_errors():
        spec = load_arm(arm)
        result = kinematics.solve(spec, (x, y, z), start, solver)
    if as_json:
        typer.echo(json.dumps(solve_json(result, (x, y, z), spec.name)))
    else:
        print_solve(make_console(), result, (x, y, z), spec.name)
    raise typer.Exit(0 if result.reachable else 1)


@app.command()
def session(
    interface: InterfaceOption = "keyboard",
    task: Annotated[
        Optional[int],
        typer.Option("--task", help="1: reach and grab; 2: pick and drop. Default 1.", show_default=False),
    ] = None,
    trials: Annotated[
        Optional[int], typer.Option("--trials", help="Trials in the session. Default 15.", show_default=False)
    ] = None,
    participant: Annotated[
        str,
        typer.Option("--participant", help="Participant id (names the scripted operator drawn from the population)."),
    ] = "P01",
    seed: Annotated[
        Optional[int],
        typer.Option(
            "--seed",
            help="Seed: object positions, the participant's parameters and noise. Default 0.",
            show_default=False,
        ),
    ] = None,
    time_limit: Annotated[
        Optional[float], typer.Option("--time-limit", help="Per-trial time limit in s. Default 60.", show_default=False)
    ] = None,
    recording: Annotated[
        Optional[Path],
        typer.Option(
            "--recording",
            help="Replay this recording (JSON Lines) instead of a scripted participant; a RealSense "
            ".bag/.db3 drives the depth interface with the tracked hand.",
            show_default=False,
        ),
    ] = None,
    save_recording: Annotated[
        Optional[Path],
        typer.Option("--save-recording", help="Write the session's input events as a recording.", show_default=False),
    ] = None,
    arm: ArmOption = None,
    world: WorldOption = None,
    settings: Annotated[
        Optional[Path],
        typer.Option(
            "--settings",
            help="Interface settings (TOML). Default: data/interfaces/<interface>.toml.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Optional[Path],
        typer.Option(
            "--out", help="Write trials.csv and events.jsonl into this folder (atomically).", show_default=False
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the trial records as JSON.")] = False,
    live: Annotated[
        bool,
        typer.Option(
            "--live",
            help="Drive the arm yourself in real time: the keyboard in this "
            "terminal, a joystick, or a RealSense camera; Esc Esc ends "
            "the session.",
        ),
    ] = False,
    speech_audio: Annotated[
        bool,
        typer.Option(
            "--speech-audio",
            help="A scripted depth-interface participant "
            "speaks with an espeak-ng voice through "
            "the real recogniser (its misses and "
            "latency), not a fixed rate.",
        ),
    ] = False,
    audio_anywhere: Annotated[
        bool,
        typer.Option(
            "--audio-anywhere",
            help="Let a recording's speech_audio events name WAV files outside the recording's folder.",
        ),
    ] = False,
) -> None:
    """Run one session (scripted participant, replayed recording, or live) and print its trials."""
    from armcli.cli.render import make_console, print_session
    from armcli.cli.session import finish_session, prepare_session, render_session_json, run_prepared

    with user_errors():
        if live and recording is not None:
            raise ArmcliError("--live and --recording exclude each other")
        plan = prepare_session(
            interface=interface,
            task=task,
            trials=trials,
            participant=participant,
            seed=seed,
            time_limit=time_limit,
            recording=recording,
            arm=arm,
            world=world,
            settings=settings,
            audio_anywhere=audio_anywhere,
            live=live,
            speech_audio=speech_audio,
        )
        run, outcome = run_prepared(plan, live)
        finish_session(run, out, save_recording)
    if outcome is not None and (outcome.lost_at is not None or outcome.interrupted):
        saved = [str(p) for p in (out, save_recording) if p is not None]
        kept = (
            f"; the {len(run.trials)} trial(s) done so far are in {' and '.join(saved)}"
            if saved
            else (f"; {len(run.trials)} trial(s) done (give --out to keep them)")
        )
        if outcome.interrupted:
            raise fail(f"interrupted at {run.simulated_s:.2f} s{kept}", 130)
        raise fail(f"the {plan.config.interface} device went away at {outcome.lost_at:.2f} s{kept}")
    if as_json:
        typer.echo(render_session_json(run))
    else:
        title = (
            f"{plan.config.participant}, {plan.config.interface}, task {plan.config.rules.task}"
            f"{' (replayed)' if plan.replayed is not None else ''}"
        )
        print_session(make_console(), run.trials, title)


study_app = typer.Typer(
    help="Run and export within-subject studies (study.toml + sessions/).", no_args_is_help=True, rich_markup_mode=None
)
app.add_typer(study_app, name="study")


@study_app.command("run")
def study_run(
    folder: StudyDir,
    workers: Annotated[int, typer.Option("--workers", "-w", help="Sessions run in parallel on local cores.")] = 1,
    force: Annotated[bool, typer.Option("--force", help="Run every session again, not only the missing ones.")] = False,
    engine: EngineOption = "local",
    scheduler: SchedulerOption = None,
) -> None:
    """Run every missing or damaged session of a study, in parallel; a killed run resumes where it stopped."""
    from armcli.cli.render import TrialProgress
    from armcli.study import load_study, plan_runs, run_study

    with user_errors():
        spec = load_study(folder)
        todo = plan_runs(spec, force)
        for job in todo:
            if job.damage is not None:
                typer.echo(f"Warning: {job.folder}: {job.damage}; running it again", err=True)
        with TrialProgress(f"study {spec.name}", max(len(todo), 1)) as bar:
            done = run_study(
                spec,
                workers=workers,
                force=force,
                progress=bar.update,
                planned=todo,
                engine=engine,
                scheduler=scheduler,
            )
    from armcli.study.progress import DONE, session_state

    total = len(spec.sessions())
    present = sum(session_state(spec, *session) == DONE for session in spec.sessions())
    typer.echo(f"{spec.name}: ran {len(done)} session(s); {present} of {total} present in {folder / 'sessions'}")
    people = [p for p in spec.participants if spec.kind_of(p) == "human"]
    if people and present < total:
        typer.echo(f"{spec.name}: {len(people)} participant(s) are people, recorded live (armcli study record)")


@study_app.command("init")
def study_init(
    folder: Annotated[Path, typer.Argument(help="The new study's folder.", show_default=False)],
    interfaces: Annotated[
        str, typer.Option("--interfaces", help="Interfaces, comma-separated.")
    ] = "keyboard,joystick,depth",
    tasks: Annotated[
        str, typer.Option("--tasks", help="Tasks, comma-separated (1: reach and grab; 2: drop in the bin).")
    ] = "1,2",
    trials: Annotated[int, typer.Option("--trials", help="Timed trials per session.")] = 15,
    participants: Annotated[int, typer.Option("--participants", help="How many participants.")] = 12,
    practice: Annotated[int, typer.Option("--practice", help="Untimed practice trials before each session.")] = 0,
    simulated: Annotated[bool, typer.Option("--simulated", help="Scripted participants instead of people.")] = False,
) -> None:
    """Start a study: a commented study.toml (every key explained), a README with the procedure for the
    experimenter, and the empty sessions/, questionnaires/ and recordings/ folders."""
    from armcli.study.template import init_study

    with user_errors():
        written = init_study(
            folder,
            interfaces=[i.strip() for i in interfaces.split(",") if i.strip()],
            tasks=whole_numbers(tasks, "--tasks"),
            trials=trials,
            participants=participants,
            simulated=simulated,
            practice_trials=practice,
        )
    typer.echo(f"{folder}: wrote {', '.join(p.name for p in written)}; next: armcli study next {folder}")


@study_app.command("next")
def study_next(
    folder: StudyDir,
    participant: Annotated[str | None, typer.Option("--participant", help="This participant's next session.")] = None,
) -> None:
    """Who is next and what they do: interface, task, trial count and seed, from the counterbalancing."""
    from armcli.study import load_study
    from armcli.study.progress import next_condition

    with user_errors():
        spec = load_study(folder)
        if participant is not None and participant not in spec.participants:
            raise fail(
                f"{participant!r} is not a participant of {folder} ({spec.participants[0]} ... {spec.participants[-1]})"
            )
        upcoming = next_condition(spec, participant)
    if upcoming is None:
        typer.echo(f"{participant or spec.name}: every session is done")
        return
    n = upcoming
    practice = f", {n.practice_trials} practice trials first" if n.practice_trials else ""
    redo = " (a partial session is there: redo or continue it)" if n.state == "partial" else ""
    after = "; then the questionnaires about this interface" if n.questionnaires_after else ""
    typer.echo(
        f"{n.participant}: session {n.position} of {n.sessions}: {n.interface} task {n.task}, {n.trials} trials"
        f"{practice}, seed {n.seed}{redo}{after}"
    )


@study_app.command("record")
def study_record(
    folder: StudyDir,
    participant: Annotated[str, typer.Option("--participant", help="Who takes part.", show_default=False)],
    interface: Annotated[
        str | None, typer.Option("--interface", help="Override the counterbalanced condition (breaks the order).")
    ] = None,
    source: Annotated[
        Path | None,
        typer.Option("--input", help="Rehearse from a recording (or 'scripted': a scripted participant), no device."),
    ] = None,
    redo: Annotated[bool, typer.Option("--redo", help="Run a partial session again from its first trial.")] = False,
    resume: Annotated[bool, typer.Option("--continue", help="Run a partial session's remaining trials.")] = False,
    mic: Annotated[bool, typer.Option("--mic", help="Depth: spoken commands from the microphone too.")] = False,
) -> None:
    """Run the participant's next condition live (practice trials first if study.toml asks) with the study's
    arm, world, settings, seed and time limit, and file it into sessions/ (a session stopped early is kept,
    marked partial). --input rehearses it from a recording, with no hardware."""
    from armcli.cli.study_record import record_condition

    with user_errors():
        summary, interrupted = record_condition(
            folder,
            participant,
            interface=interface,
            source=source,
            redo=redo,
            resume=resume,
            microphone=mic,
            say=lambda text: typer.echo(text, err=True),
        )
    typer.echo(summary)
    if interrupted:
        raise typer.Exit(130)


@study_app.command("questionnaire")
def study_questionnaire(
    folder: StudyDir,
    participant: Annotated[str, typer.Option("--participant", help="Who answers.", show_default=False)],
    interface: Annotated[
        str, typer.Option("--interface", help="The interface the answers are about.", show_default=False)
    ],
) -> None:
    """Ask the questionnaires about an interface in the terminal (NASA-TLX, SUS; the demographics once per
    participant), as study.toml's [questionnaires] lists; b goes back, a review changes any answer."""
    from armcli.cli.questionnaire import run_questionnaire
    from armcli.study import load_study

    with user_errors():
        spec = load_study(folder)
        if participant not in spec.participants:
            raise fail(f"{participant!r} is not a participant of {folder}")
        if interface not in spec.interfaces:
            raise fail(f"{interface!r} is not an interface of {folder} ({', '.join(spec.interfaces)})")
        summary = run_questionnaire(
            folder, participant, interface, spec.questionnaires, prompt=lambda text: input(text + " "), say=typer.echo
        )
    typer.echo(summary)


@study_app.command("import-questionnaires")
def study_import_questionnaires(
    folder: StudyDir,
    source: Annotated[Path, typer.Argument(help="A CSV of answers in the study's own format.", show_default=False)],
    kind: Annotated[str, typer.Option("--kind", help="tlx, tlx_weights, sus or demographics.")] = "sus",
) -> None:
    """Add answers from paper forms: a CSV with the columns of DIR/questionnaires/<kind>.csv; each
    participant's (and interface's) answers replace any already stored."""
    from armcli.formats.questionnaires import KINDS, read_answers, save_answers
    from armcli.study import load_study

    with user_errors():
        if kind not in KINDS:
            raise fail(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
        spec = load_study(folder)
        rows = read_answers(source, kind) if source.exists() else None
        if rows is None:
            raise fail(f"{source}: no such file")
        strangers = sorted({r["participant"] for r in rows} - set(spec.participants))
        if strangers:
            raise fail(f"{source}: {strangers[0]!r} is not a participant of {folder}")
        owner = KINDS[kind][2]
        groups: dict = {}
        for row in rows:
            groups.setdefault(tuple(row[c] for c in owner), []).append(row)
        for group in groups.values():
            save_answers(folder, kind, group)
    typer.echo(f"{folder}: {len(rows)} {kind} answer(s) of {len(groups)} form(s) imported from {source}")


@study_app.command("status")
def study_status(folder: StudyDir) -> None:
    """Everyone's progress: sessions done, partial and to do, and each participant's next condition."""
    from armcli.cli.render import make_console, print_progress
    from armcli.study import load_study
    from armcli.study.progress import study_progress

    with user_errors():
        spec = load_study(folder)
        rows = study_progress(spec)
    print_progress(make_console(), spec.name, rows)


@study_app.command("export")
def study_export(
    folder: StudyDir,
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="csv or parquet (one row per trial), wide (one row per participant, CSV, for JASP/jamovi) or "
            "sav (the wide table for SPSS, with variable labels; the spss extra).",
        ),
    ] = "csv",
    out: Annotated[
        Optional[Path],
        typer.Option(
            "--out",
            help="Output file. Default: DIR/trials.<csv|parquet> or DIR/trials-wide.<csv|sav>.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Export a study's trials: the tidy long table or the wide one, with a codebook beside it."""
    from armcli.cli.report import provenance
    from armcli.study.spec import load_study
    from armcli.study.table import EXPORT_FORMATS, export_trials, load_study_trials

    with user_errors():
        spec = load_study(folder)
        if fmt not in EXPORT_FORMATS:
            raise ArmcliError(f"unknown export format {fmt!r}; choose {', '.join(EXPORT_FORMATS)}")
        data = load_study_trials(spec)
        default = {
            "csv": "trials.csv",
            "parquet": "trials.parquet",
            "wide": "trials-wide.csv",
            "sav": "trials-wide.sav",
        }
        target = out or folder / default[fmt]
        origin = provenance(folder, data.sources, spec.seed)
        lines = [
            f"Exported by armcli {origin['armcli_version']} on {origin['written_utc']} from {folder}; study "
            f"seed {spec.seed}."
        ]
        if origin["simulated_participants"]:
            lines.append(f"Simulated participants: not human data ({len(origin['simulated_participants'])} scripted).")
        codebook = export_trials(data.trials, target, fmt, lines)
    for problem in data.problems:
        typer.echo(f"Warning: {problem}", err=True)
    if data.missing:
        from armcli.study.progress import next_step

        typer.echo(f"Warning: {len(data.missing)} session(s) missing; {next_step(spec, data.missing)}", err=True)
    typer.echo(f"wrote {len(data.trials)} trials to {target} (codebook: {codebook})")


population_app = typer.Typer(
    help="The simulated operators' population: check it against what people do.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(population_app, name="population")


@population_app.command("check")
def population_check(
    seed: Annotated[int, typer.Option("--seed", help="The check study's seed (not the pilot's).")] = 7,
    participants: Annotated[
        int, typer.Option("--participants", help="Scripted participants (a multiple of 6; fewer widen the intervals).")
    ] = CHECK_PARTICIPANTS,
    workers: Annotated[int, typer.Option("--workers", "-w", help="Sessions run in parallel on local cores.")] = 2,
    keep: Annotated[Path | None, typer.Option("--keep", help="Keep the check's study in this new folder.")] = None,
) -> None:
    """Run a fresh simulated study and check its trials against published human performance: Fitts-like
    growth with distance, practice and transfer, individual differences, failures. Exits 1 when a check
    fails."""
    from armcli.cli.population import run_population_check
    from armcli.cli.render import make_console, print_population_checks

    with user_errors():
        checks = run_population_check(seed, participants, workers, keep)
    print_population_checks(make_console(), checks, seed, participants)
    if any(c.passed is False for c in checks):
        raise typer.Exit(1)


@population_app.command("sensitivity")
def population_sensitivity(
    seed: Annotated[int, typer.Option("--seed", help="The studies' seed (the same for every run).")] = 7,
    participants: Annotated[int, typer.Option("--participants", help="Scripted participants (a multiple of 6).")] = 12,
    workers: Annotated[int, typer.Option("--workers", "-w", help="Sessions run in parallel on local cores.")] = 2,
) -> None:
    """Which parameters carry the interface ranking: task 1 time ratios with the whole population shifted
    one SD down and up in each parameter in turn (a tornado table, largest swing first; about 30 studies)."""
    from armcli.cli.population import run_sensitivity
    from armcli.cli.render import make_console, print_sensitivity

    with user_errors():
        base, rows = run_sensitivity(seed, participants, workers)
    print_sensitivity(make_console(), base, rows, seed, participants)


@app.command()
def power(
    folder: StudyDir,
    participants: Annotated[str, typer.Option("--participants", help="Cohort sizes, comma-separated.")] = "6,12,18,24",
    replicates: Annotated[int, typer.Option("--replicates", help="Cohorts drawn per size.")] = 200,
    alpha: Annotated[float, typer.Option("--alpha", help="The significance level.")] = 0.05,
    seed: Annotated[int, typer.Option("--seed", help="The cohorts' seed.")] = 1,
    workers: Annotated[int, typer.Option("--workers", "-w", help="Sessions run in parallel.")] = 2,
    mode: Annotated[
        str,
        typer.Option(
            "--mode",
            help="pool: draw cohorts from one simulated pool (fast); fresh: simulate new participants for "
            "every cohort (exact, costly: for a cluster).",
        ),
    ] = "pool",
    engine: EngineOption = "local",
    scheduler: SchedulerOption = None,
) -> None:
    """Plan a study: power at each cohort size for every effect the report tests, from simulated cohorts:
    drawn out of a pool of simulated participants (kept in DIR/power/pool and reused while nothing it depends
    on changes), or simulated afresh; writes DIR/power/results/ (power.csv, smallest_n.csv, power.json,
    power.md, power.png and .svg)."""
    from armcli.cli.power import run_power
    from armcli.cli.render import make_console, print_power

    with user_errors():
        table, smallest, target = run_power(
            folder,
            sizes=whole_numbers(participants, "--participants"),
            replicates=replicates,
            alpha=alpha,
            seed=seed,
            workers=workers,
            say=lambda text: typer.echo(text, err=True),
            mode=mode,
            engine=engine,
            scheduler=scheduler,
        )
    print_power(make_console(), table, smallest, str(target))


@app.command()
def replay(
    source: Annotated[
        Path, typer.Argument(help="A recording, a session folder, or a study folder.", show_default=False)
    ],
    html_out: Annotated[Path | None, typer.Option("--html", help="The viewer page to write.")] = None,
    png: Annotated[Path | None, typer.Option("--png", help="A still of the scene (PNG), at --at.")] = None,
    at: Annotated[float, typer.Option("--at", help="The still's time, s.")] = 0.0,
    gif: Annotated[Path | None, typer.Option("--gif", help="An animation (GIF; Pillow).")] = None,
    mp4: Annotated[Path | None, typer.Option("--mp4", help="An animation (MP4; needs ffmpeg).")] = None,
    trial: Annotated[int | None, typer.Option("--trial", help="Only this trial.")] = None,
    terminal: Annotated[bool, typer.Option("--terminal", help="Play it in this terminal's live view.")] = False,
    speed: Annotated[float, typer.Option("--speed", help="With --terminal: times real time.")] = 1.0,
    participant: Annotated[
        str | None, typer.Option("--participant", help="In a study: the session's participant.")
    ] = None,
    interface: Annotated[str | None, typer.Option("--interface", help="In a study: the session's interface.")] = None,
    task: Annotated[int | None, typer.Option("--task", help="In a study: the session's task.")] = None,
    fps: Annotated[float, typer.Option("--fps", help="Frames per second of the replay.")] = 30.0,
    settings: Annotated[
        Path | None,
        typer.Option(
            "--settings",
            help="Interface settings (TOML) to check against the recording's own (an error names a field that "
            "differs); a version-1 recording, which kept none, replays with them.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Watch a session: replay it (the same code path as session --recording) into one self-contained HTML
    page with a 3D view of the arm, top and side views, a timeline with play/pause, speed and a mark per
    trial start, grab, drop, timeout, failed grab and collision, the input shown, and the joint angles
    against time; or a still (--png --at T) or an animation (--gif, --mp4) of the same views."""
    from armcli.cli.replay import play_in_terminal, recording_of, write_replay_outputs

    with user_errors():
        if terminal:
            typer.echo(play_in_terminal(recording_of(source, participant, interface, task), speed, settings))
            return
        if gif is not None and mp4 is not None:
            raise fail("name one animation: --gif or --mp4")
        lines = write_replay_outputs(
            recording_of(source, participant, interface, task),
            fps=fps,
            html=html_out,
            png=png,
            at_s=at,
            animation=gif or mp4,
            trial=trial,
            settings=settings,
        )
    for line in lines:
        typer.echo(line)


@app.command()
def record(
    out: Annotated[Path, typer.Option("--out", help="The recording to write (JSON Lines).", show_default=False)],
    interface: InterfaceOption = "keyboard",
    task: TaskOption = 1,
    trials: TrialsOption = 15,
    participant: ParticipantOption = "P01",
    seed: SeedOption = 0,
    time_limit: TimeLimitOption = 60.0,
    arm: ArmOption = None,
    world: WorldOption = None,
    mic: Annotated[
        bool,
        typer.Option(
            "--mic",
            help="Depth interface: spoken commands from the microphone go "
            "through the recogniser; the audio is saved beside the "
            "recording as OUT.wav.",
        ),
    ] = False,
) -> None:
    """Run a live session and write its recording (replay it with armcli session --recording)."""
    from armcli.cli.live import record_live
    from armcli.cli.session import prepare_session

    with user_errors():
        if mic and interface != "depth":
            raise ArmcliError("--mic works the depth interface's gripper; use --interface depth")
        plan = prepare_session(
            interface=interface,
            task=task,
            trials=trials,
            participant=participant,
            seed=seed,
            time_limit=time_limit,
            recording=None,
            arm=arm,
            world=world,
            settings=None,
            live=True,
        )
        outcome = record_live(plan, out, mic)
    result = outcome.result
    if outcome.interrupted:
        raise fail(
            f"interrupted at {result.simulated_s:.2f} s; the {len(result.trials)} trial(s) done so far are in {out}",
            130,
        )
    if outcome.lost_at is not None:
        raise fail(f"the {interface} device went away at {outcome.lost_at:.2f} s; what was recorded so far is in {out}")
    done = sum(r.success for r in result.trials)
    typer.echo(f"{len(result.trials)} trial(s), {done} succeeded; recording written to {out}")


@app.command()
def report(
    source: Annotated[
        Path, typer.Argument(help="A study folder (with study.toml), or a trials CSV file.", show_default=False)
    ],
    subject: Annotated[str, typer.Option("--subject", help="CSV column: participant id.")] = "participant",
    condition: Annotated[
        str, typer.Option("--condition", help="CSV column: interface (the compared condition).")
    ] = "interface",
    task: Annotated[str, typer.Option("--task", help="CSV column: task.")] = "task",
    time: Annotated[str, typer.Option("--time", help="CSV column: task time in s.")] = "task_time_s",
    success: Annotated[
        Optional[str],
        typer.Option(
            "--success",
            help="CSV column: trial succeeded (true/false). "
            "Default 'success' if present, else a "
            "trial with a time succeeded.",
            show_default=False,
        ),
    ] = None,
    trial: Annotated[
        Optional[str],
        typer.Option(
            "--trial",
            help="CSV column: trial number (for learning curves and the mixed model). Default 'trial' if present.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Optional[Path],
        typer.Option(
            "--out", help="Report folder. Default: DIR/report, or <csv>-report beside a CSV.", show_default=False
        ),
    ] = None,
    primary: Annotated[
        Optional[str],
        typer.Option(
            "--primary",
            help="The primary analysis: rm_anova, lmm or friedman. Default: study.toml's [analysis] primary, "
            "else rm_anova.",
            show_default=False,
        ),
    ] = None,
    replays: Annotated[
        bool, typer.Option("--replays", help="A study: a replay page per session, linked, and a trajectory figure.")
    ] = False,
) -> None:
    """Analyse a study (or a trials CSV) and write report.md, report.html, figures, tables and stats.json."""
    from armcli.cli.report import build_report

    summary: list[str] = []

    def render_summary(analysis, target: Path) -> None:  # while the figures are drawn; shown once written
        # rich is imported here, not before: the report's figure worker waits on what comes first
        from armcli.cli.render import make_console, print_report

        console = make_console()
        with console.capture() as captured:
            print_report(console, analysis, str(target / "report.html"))
        summary.append(captured.get())

    with user_errors():
        build_report(
            source,
            subject=subject,
            condition=condition,
            task=task,
            time=time,
            success=success,
            trial=trial,
            out=out,
            primary=primary,
            replays=replays,
            while_drawing=render_summary,
        )
    sys.stdout.write(summary[0])
    sys.stdout.flush()


@app.command()
def gesture(
    source: Annotated[
        Path,
        typer.Argument(
            help="An image or video (needs the vision adapter), or a JSON file of landmark frames.", show_default=False
        ),
    ],
    as_json: JsonOption = False,
) -> None:
    """Classify hand gestures (thumbs-up/down, open hand, fist) frame by frame and show the grip commands."""
    from armcli.cli.gesture import gesture_report

    with user_errors():
        rows, commands = gesture_report(source)
    if as_json:
        typer.echo(json.dumps({"frames": rows, "commands": commands}))
        return
    for row in rows:
        typer.echo(f"{row['t']:8.3f} s  {', '.join(row['gestures']) or 'no hand'}")
    typer.echo(f"commands: {', '.join(f'{c} at {t:.3f} s' for t, c in commands) or 'none'}")


@app.command()
def speech(
    files: Annotated[
        Optional[list[Path]],
        typer.Argument(help="WAV files (any rate, mono or stereo, 8/16/32-bit PCM).", show_default=False),
    ] = None,
    mic: Annotated[
        bool, typer.Option("--mic", help="Listen to the microphone until Ctrl-C (needs PortAudio).")
    ] = False,
    chunk_ms: Annotated[
        float,
        typer.Option("--chunk-ms", help="Stream the audio in chunks of this many ms, as a microphone delivers it."),
    ] = 20.0,
    min_confidence: Annotated[
        Optional[float],
        typer.Option(
            "--min-confidence",
            help="The verifier's probability a command needs (0-1): lower accepts more "
            "commands, and more false ones. Default 0.8.",
            show_default=False,
        ),
    ] = None,
    transcript: Annotated[
        bool,
        typer.Option(
            "--transcript",
            help="Also show the words pocketsphinx's grammar heard (the verdict does not use them; "
            "recognition is slower).",
        ),
    ] = False,
    as_json: JsonOption = False,
) -> None:
    """Recognise the spoken grip commands ("pick", "pick it up", "drop", "drop it") in WAV files or live."""
    from armcli.cli.speech import heard_json, heard_line, listen_live, recognize_files

    with user_errors():
        if not (0 < chunk_ms < float("inf")):
            raise ArmcliError(f"--chunk-ms must be a finite number > 0, got {chunk_ms}")
        if bool(files) == mic:
            raise ArmcliError("give WAV files or --mic (one of the two)")
        if mic:
            heard = listen_live(min_confidence, chunk_ms / 1000.0, transcript)
            typer.echo("listening; Ctrl-C to stop", err=True)
            for h in heard:
                typer.echo(json.dumps(heard_json(h)) if as_json else heard_line("mic", h))
            return
        results = recognize_files(files or [], min_confidence, chunk_ms / 1000.0, transcript)
    if as_json:
        typer.echo(
            json.dumps([{"file": str(path), "utterances": [heard_json(h) for h in heard]} for path, heard in results])
        )
        return
    for path, heard in results:
        if not heard:
            typer.echo(f"{path}: no speech")
        for h in heard:
            typer.echo(heard_line(str(path), h))


@app.command("import")
def import_(
    source: Annotated[
        Path,
        typer.Argument(
            help="A CSV of timestamped hand positions (columns t, x, y, z; "
            "optional speech, gesture), or a RealSense .bag/.db3 file.",
            show_default=False,
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="The recording to write (JSON Lines).", show_default=False)],
    task: TaskOption = 1,
    trials: TrialsOption = 15,
    seed: SeedOption = 0,
    time_limit: TimeLimitOption = 60.0,
    participant: ParticipantOption = "P01",
    arm: ArmOption = None,
    world: WorldOption = None,
) -> None:
    """Turn hand positions (a CSV, or a RealSense file's tracked hand) into a depth-interface recording."""
    from armcli.cli.session import import_hand_recording

    with user_errors():
        count = import_hand_recording(
            source,
            out,
            task=task,
            trials=trials,
            seed=seed,
            time_limit=time_limit,
            participant=participant,
            arm=arm,
            world=world,
        )
    typer.echo(f"wrote {count} events to {out}; replay: armcli session --interface depth --recording {out}")


def _app_for(args: list[str]) -> typer.Typer:
    """The app to run. Typer converts every registered command on each start, so a plain ``armcli solve``
    (whose start-up time matters) gets an app with only that command; everything else, help included, gets
    the full one."""
    if args[:1] == ["solve"] and not {"--help", "-h"} & set(args):
        quick = typer.Typer(**APP_SETTINGS)
        quick.callback()(main)
        quick.command(context_settings=SOLVE_SETTINGS)(solve)
        return quick
    return app


def _interrupted(signum, frame) -> None:
    """Ctrl-C and SIGTERM end armcli alike: what is half-written is thrown away, what is done is kept."""
    raise Interrupted


def invoke(args: list[str]) -> int:
    """Run the command line ``args``; returns the exit code. Every failure is one ``Error: ...`` line on
    stderr (a usage error adds the usage hint on the next line): 2 for bad input, 130 when interrupted."""
    # typer 0.26 carries its own click; its exception classes are not re-exported (typer is pinned).
    from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError

    previous = {sig: signal.signal(sig, _interrupted) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        result = _app_for(args)(args, prog_name="armcli", standalone_mode=False)
        return result if isinstance(result, int) else 0
    except NoArgsIsHelpError:
        return 2  # a group named without a command: its help is shown
    except UsageError as exc:
        typer.echo(f"Error: {exc.format_message()}", err=True)
        if exc.ctx is not None:
            typer.echo(f"{exc.ctx.get_usage()}  (see {exc.ctx.command_path} --help)", err=True)
        return 2
    except ClickException as exc:
        typer.echo(f"Error: {exc.format_message()}", err=True)
        return exc.exit_code if exc.exit_code else 2
    except (Interrupted, KeyboardInterrupt, typer.Abort):
        typer.echo("Error: interrupted", err=True)
        return 130
    except OSError as exc:  # a full disk, a folder without write permission: the system's own words
        where = f"{exc.filename}: " if exc.filename else ""
        typer.echo(f"Error: {where}{exc.strerror or exc}", err=True)
        return 2
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


#: Commands whose process ends without Python's teardown once they are done. Each closes every file it writes
#: and waits for every process it starts, and none leaves a thread or a temporary file to clean up at exit;
#: tearing down the modules they import (pandas, scipy) takes 0.1-0.15 s, a tenth of a short report.
QUICK_EXIT = frozenset({"report"})


#: Environment set for every armcli process before numpy is first imported (a value the user set is kept).
#: numpy's OpenBLAS otherwise starts a thread per core that spins while it waits for work: in a short report
#: that is 0.3 s of CPU taken from armcli's own second process (the figures), for no gain on a 100,000-
#: participant report (39 s either way, measured). One thread is also what the analysis holds its jobs to, so
#: that a product rounds the same on every machine; armcli's parallel work runs in processes.
PROCESS_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1"}


def run() -> None:
    """Console-script entry point."""
    for name, value in PROCESS_ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    code = invoke(sys.argv[1:])
    if sys.argv[1:2] and sys.argv[1] in QUICK_EXIT:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more can reach it
                pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
