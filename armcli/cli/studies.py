"""The ``study`` commands (typer glue: what they do is in :mod:`armcli.study`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from armcli.cli.options import (
    EngineOption,
    EnrollOption,
    InputLagOption,
    SchedulerOption,
    SessionWebcamOption,
    StudyDir,
    fail,
    study_app,
    user_errors,
    whole_numbers,
)
from armcli.station.protocol import DEFAULT_INPUT_LAG_MS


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
    redo: Annotated[
        bool,
        typer.Option(
            "--redo",
            help="Run a partial session again from its first trial (the attempt it replaces is kept in abandoned-N/).",
        ),
    ] = False,
    resume: Annotated[bool, typer.Option("--continue", help="Run a partial session's remaining trials.")] = False,
    mic: Annotated[
        bool,
        typer.Option(
            "--mic",
            help="Depth: spoken commands from the microphone too (with --browser, the page's), its audio filed "
            "in the session folder.",
        ),
    ] = False,
    browser: Annotated[
        bool,
        typer.Option(
            "--browser",
            help="Run it on the participant's station, a page served on 127.0.0.1 (practice block, pause, 3D "
            "view); its address is printed. Without it the live view is this terminal's.",
        ),
    ] = False,
    port: Annotated[int, typer.Option("--port", help="With --browser: the port on 127.0.0.1 (0: any).")] = 0,
    input_lag_ms: InputLagOption = DEFAULT_INPUT_LAG_MS,
    webcam: SessionWebcamOption = False,
    enroll: EnrollOption = False,
) -> None:
    """Run the participant's next condition live (practice trials first if study.toml asks) with the study's
    arm, world, settings, seed and time limit, and file it into sessions/ (a session stopped early is kept,
    marked partial). --input rehearses it from a recording, with no hardware."""
    from armcli.cli.live import live_runner, station_runner
    from armcli.study.record import record_participant

    if browser and source is not None:
        raise fail("--browser is for a live session; --input rehearses one without a device")
    if webcam and not browser:
        raise fail("--webcam gives the depth interface's hand on the station: add --browser")
    if enroll and not (browser and mic):
        raise fail("--enroll is the station's speech enrollment: add --browser --mic")
    with (
        user_errors(),
        station_runner(browser, port, input_lag_ms, microphone=mic, webcam=webcam, enroll=enroll) as (
            on_station,
            ask,
        ),
    ):
        summary, interrupted = record_participant(
            folder,
            participant,
            interface=interface,
            source=source,
            redo=redo,
            resume=resume,
            say=lambda text: typer.echo(text, err=True),
            live=on_station or live_runner(mic),
            microphone=mic,
            ask=ask,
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
    from armcli.study import load_study
    from armcli.study.questionnaire import run_questionnaire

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
    from armcli.study.questionnaire import import_answers

    with user_errors():
        answers, forms = import_answers(folder, source, kind)
    typer.echo(f"{folder}: {answers} {kind} answer(s) of {forms} form(s) imported from {source}")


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
    from armcli.study.progress import next_step
    from armcli.study.table import export_study

    with user_errors():
        done = export_study(folder, fmt, out)
    data = done.data
    for problem in data.problems:
        typer.echo(f"Warning: {problem}", err=True)
    if data.missing:
        typer.echo(f"Warning: {len(data.missing)} session(s) missing; {next_step(done.spec, data.missing)}", err=True)
    what = "trials" if fmt in ("csv", "parquet") else "participants (one row each)"
    typer.echo(f"wrote {done.rows} {what} to {done.target} (codebook: {done.codebook})")
