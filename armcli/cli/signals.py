"""The signal commands: ``gesture`` (hand landmarks) and ``speech`` (spoken grip commands), typer glue."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from armcli.cli.options import (
    JsonOption,
    app,
    user_errors,
)
from armcli.errors import ArmcliError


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
    from armcli.analysis.gesture_file import gesture_report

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
        typer.Argument(
            help="WAV files (any rate, mono or stereo, 8/16/32-bit PCM), or one study folder.", show_default=False
        ),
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
    """Recognise the spoken grip commands ("pick", "pick it up", "drop", "drop it") in WAV files or live; given
    a study folder, measure the recogniser on its participants' speech enrollments (the prompts each
    confirmed on the station), the shipped verifier against the one adapted to each voice."""
    from armcli.devices.microphone import listen_for_commands
    from armcli.speech.commands import heard_json, heard_line, recognize_files

    if files and len(files) == 1 and files[0].is_dir():
        _speech_of_study(files[0], min_confidence, as_json)
        return
    with user_errors():
        if not (0 < chunk_ms < float("inf")):
            raise ArmcliError(f"--chunk-ms must be a finite number > 0, got {chunk_ms}")
        if bool(files) == mic:
            raise ArmcliError("give WAV files or --mic (one of the two)")
        if mic:
            heard = listen_for_commands(min_confidence, chunk_ms / 1000.0, transcript)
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


def _speech_of_study(folder: Path, min_confidence: float | None, as_json: bool) -> None:
    """``armcli speech STUDY``: the enrollments' table (or JSON)."""
    from armcli.analysis.speech_study import speech_lines, speech_of_study

    with user_errors():
        scores = speech_of_study(folder, min_confidence)
    if as_json:
        typer.echo(json.dumps([s.to_mapping() for s in scores]))
        return
    for line in speech_lines(scores):
        typer.echo(line)
