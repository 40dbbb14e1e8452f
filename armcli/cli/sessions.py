"""The session commands: ``solve``, ``session``, ``record``, ``import`` and ``replay`` (typer glue: what
they do is :mod:`armcli.study.single`, :mod:`armcli.study.build` and :mod:`armcli.study.replay`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from armcli.cli.options import (
    ArmOption,
    InputLagOption,
    InterfaceOption,
    JsonOption,
    ParticipantOption,
    SeedOption,
    SessionBrowserOption,
    SessionPortOption,
    SessionWebcamOption,
    TaskOption,
    TimeLimitOption,
    TrialsOption,
    WorldOption,
    app,
    fail,
    user_errors,
)
from armcli.errors import ArmcliError
from armcli.station.protocol import DEFAULT_INPUT_LAG_MS

SOLVE_SETTINGS = {"ignore_unknown_options": True}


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


# The session command's own options (declared here, so that the command reads as its steps).
SessionTaskOption = Annotated[
    Optional[int],
    typer.Option("--task", help="1: reach and grab; 2: pick and drop. Default 1.", show_default=False),
]
SessionTrialsOption = Annotated[
    Optional[int], typer.Option("--trials", help="Trials in the session. Default 15.", show_default=False)
]
SessionParticipantOption = Annotated[
    str,
    typer.Option("--participant", help="Participant id (names the scripted operator drawn from the population)."),
]
SessionSeedOption = Annotated[
    Optional[int],
    typer.Option(
        "--seed",
        help="Seed: object positions, the participant's parameters and noise. Default 0.",
        show_default=False,
    ),
]
SessionTimeLimitOption = Annotated[
    Optional[float], typer.Option("--time-limit", help="Per-trial time limit in s. Default 60.", show_default=False)
]
SessionRecordingOption = Annotated[
    Optional[Path],
    typer.Option(
        "--recording",
        help="Replay this recording (JSON Lines) instead of a scripted participant; a RealSense "
        ".bag/.db3 drives the depth interface with the tracked hand.",
        show_default=False,
    ),
]
SessionSaveRecordingOption = Annotated[
    Optional[Path],
    typer.Option("--save-recording", help="Write the session's input events as a recording.", show_default=False),
]
SessionSettingsOption = Annotated[
    Optional[Path],
    typer.Option(
        "--settings",
        help="Interface settings (TOML). Default: data/interfaces/<interface>.toml.",
        show_default=False,
    ),
]
SessionOutOption = Annotated[
    Optional[Path],
    typer.Option("--out", help="Write trials.csv and events.jsonl into this folder (atomically).", show_default=False),
]
SessionAsJsonOption = Annotated[bool, typer.Option("--json", help="Print the trial records as JSON.")]
SessionLiveOption = Annotated[
    bool,
    typer.Option(
        "--live",
        help="Drive the arm yourself in real time: the keyboard in this "
        "terminal, a joystick, or a RealSense camera; Esc Esc ends "
        "the session.",
    ),
]
SessionSpeechAudioOption = Annotated[
    bool,
    typer.Option(
        "--speech-audio",
        help="A scripted depth-interface participant "
        "speaks with an espeak-ng voice through "
        "the real recogniser (its misses and "
        "latency), not a fixed rate.",
    ),
]
SessionAudioAnywhereOption = Annotated[
    bool,
    typer.Option(
        "--audio-anywhere",
        help="Let a recording's speech_audio events name WAV files outside the recording's folder.",
    ),
]


@app.command()
def session(
    interface: InterfaceOption = "keyboard",
    task: SessionTaskOption = None,
    trials: SessionTrialsOption = None,
    participant: SessionParticipantOption = "P01",
    seed: SessionSeedOption = None,
    time_limit: SessionTimeLimitOption = None,
    recording: SessionRecordingOption = None,
    save_recording: SessionSaveRecordingOption = None,
    arm: ArmOption = None,
    world: WorldOption = None,
    settings: SessionSettingsOption = None,
    out: SessionOutOption = None,
    as_json: SessionAsJsonOption = False,
    live: SessionLiveOption = False,
    browser: SessionBrowserOption = False,
    port: SessionPortOption = 0,
    input_lag_ms: InputLagOption = DEFAULT_INPUT_LAG_MS,
    webcam: SessionWebcamOption = False,
    speech_audio: SessionSpeechAudioOption = False,
    audio_anywhere: SessionAudioAnywhereOption = False,
) -> None:
    """Run one session (scripted participant, replayed recording, or live) and print its trials."""
    from armcli.cli.live import run_prepared
    from armcli.cli.render import make_console, print_session
    from armcli.study.single import check_session_outputs, finish_session, prepare_session, render_session_json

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
        if browser and not live:
            raise ArmcliError("--browser is the live view of --live")
        if webcam and not (browser and interface == "depth"):
            raise ArmcliError("--webcam is for --live --browser --interface depth (the station's hand)")
        check_session_outputs(out, save_recording, live)  # before a person starts: can the session be kept?
        run, outcome = run_prepared(plan, live, browser, port, input_lag_ms, webcam)
        finish_session(run, out, save_recording, live)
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
    from armcli.study.single import prepare_session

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
    from armcli.study.single import import_hand_recording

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
    from armcli.cli.live import play_in_terminal
    from armcli.study.replay import recording_of, write_replay_outputs

    with user_errors():
        if terminal:
            typer.echo(play_in_terminal(recording_of(source, participant, interface, task), speed, settings))
            return
        if gif is not None and mp4 is not None:
            raise fail("name one animation: --gif or --mp4")
        for option, path, suffix in (("--gif", gif, ".gif"), ("--mp4", mp4, ".mp4")):
            if path is not None and path.suffix.lower() != suffix:  # x.webm as --gif asked for ffmpeg
                raise fail(f"{option} {path}: the file's name must end in {suffix}")
        import contextlib

        from armcli.cli.render import TrialProgress

        animated = gif is not None or mp4 is not None  # an animation's frames take 0.1-0.4 s each: a bar
        with TrialProgress("drawing the animation", 0) if animated else contextlib.nullcontext() as bar:
            lines = write_replay_outputs(
                recording_of(source, participant, interface, task),
                fps=fps,
                html=html_out,
                png=png,
                at_s=at,
                animation=gif or mp4,
                trial=trial,
                settings=settings,
                progress=bar.update if bar is not None else None,
            )
    for line in lines:
        typer.echo(line)


@app.command("map-gamepad")
def map_gamepad(
    out: Annotated[Path, typer.Option("--out", help="The joystick settings file to write.", show_default=False)],
    settings: SessionSettingsOption = None,
    port: SessionPortOption = 0,
) -> None:
    """Map a gamepad on the station's page: it shows the pad's axes and buttons live and asks for the stick
    pushed right, then forward, then armcli's buttons 1-4 in turn; writes joystick settings (--settings's,
    or the shipped ones, with the pad's axes, Y sign and buttons) for --settings of a session or study."""
    from armcli.cli.live import map_gamepad_on_station
    from armcli.formats.toml_files import write_gamepad_mapping

    with user_errors():
        fields = map_gamepad_on_station(port)
        written = write_gamepad_mapping(out, fields, settings)
    typer.echo(
        f"wrote {out}: X axis {written.device_axis_x}, Y axis {written.device_axis_y} (forward reads "
        f"{'+' if written.device_y_sign > 0 else '-'}1), buttons 1-4 = device buttons "
        f"{', '.join(map(str, written.device_buttons))}"
    )
