"""What every command shares: the apps (``armcli``, ``armcli study``, ``armcli population``), the options
declared once, and the one translator from a named error to ``Error: ...`` on stderr with exit code 2."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Optional

import typer

from armcli import __version__
from armcli.errors import ArmcliError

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


study_app = typer.Typer(
    help="Run and export within-subject studies (study.toml + sessions/).", no_args_is_help=True, rich_markup_mode=None
)

population_app = typer.Typer(
    help="The simulated operators' population: check it against what people do.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(study_app, name="study")
app.add_typer(population_app, name="population")

ArmOption = Annotated[
    Optional[Path],
    typer.Option("--arm", help="Arm file (TOML). Default: the shipped data/arms/titan4.toml.", show_default=False),
]
WorldOption = Annotated[
    Optional[Path],
    typer.Option(
        "--world", help="World file (TOML). Default: the shipped data/worlds/default.toml.", show_default=False
    ),
]
InputLagOption = Annotated[
    float,
    typer.Option(
        "--input-lag-ms",
        help="With --browser: how long after its time a tick is computed, ms; an input that reaches armcli "
        "within it is applied at the very tick it happened at (the session's timing counts the late ones).",
    ),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")]
InterfaceOption = Annotated[str, typer.Option("--interface", "-i", help="keyboard, joystick or depth.")]
TaskOption = Annotated[int, typer.Option("--task", help="1: reach and grab; 2: pick and drop.")]
TrialsOption = Annotated[int, typer.Option("--trials", help="Trials in the session.")]
ParticipantOption = Annotated[str, typer.Option("--participant", help="Participant id.")]
SeedOption = Annotated[
    int, typer.Option("--seed", help="Seed: object positions (and a scripted participant's parameters and noise).")
]
TimeLimitOption = Annotated[float, typer.Option("--time-limit", help="Per-trial time limit in s.")]
EngineOption = Annotated[
    str,
    typer.Option(
        "--engine",
        help="Where sessions run: local (processes on this machine) or dask (a Dask cluster; pip install "
        "'armcli[dask]').",
    ),
]
SchedulerOption = Annotated[
    Optional[str],
    typer.Option(
        "--scheduler",
        help="With --engine dask: the scheduler, tcp://HOST:8786 (default $ARMCLI_DASK_SCHEDULER, else a "
        "local cluster of --workers processes on 127.0.0.1).",
        show_default=False,
    ),
]
StudyDir = Annotated[Path, typer.Argument(help="The study folder (holds study.toml).", show_default=False)]


def whole_numbers(text: str, option: str) -> list[int]:
    """A comma-separated list of whole numbers given to ``option`` (e.g. ``--tasks 1,2``); raises the
    one-line error (see :func:`fail`) for anything else."""
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise fail(f"{option} must be whole numbers separated by commas, got {text!r}") from None


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``Error: message`` on stderr and return the Exit to raise."""
    typer.echo(f"Error: {message}", err=True)
    return typer.Exit(code)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn a named armcli error (bad input, misuse) into ``Error: <message>`` and exit code 2."""
    try:
        yield
    except ArmcliError as exc:
        raise fail(str(exc)) from None


# The station's options of `armcli session --live` (kept here: the session module is at its length).
SessionBrowserOption = Annotated[
    bool,
    typer.Option(
        "--browser",
        help="With --live: the participant's station, a page served on 127.0.0.1 (3D view, exact key and "
        "gamepad timing); its address is printed. Without it the live view is this terminal's.",
    ),
]
SessionWebcamOption = Annotated[
    bool,
    typer.Option(
        "--webcam",
        help="With --browser, depth interface: the hand from the page's webcam through MediaPipe Hands "
        "(make station-hands), the grid fitted to the participant's reach by a calibration first.",
    ),
]
SessionPortOption = Annotated[
    int, typer.Option("--port", help="With --browser: the port on 127.0.0.1 (0: any free one).")
]
EnrollOption = Annotated[
    bool,
    typer.Option(
        "--enroll",
        help="With --browser --mic: the participant first says each command a few times on the page; "
        "the recogniser adapts to that voice (it hears more commands, and takes more other words for "
        "commands), and the enrollment audio is filed for armcli speech STUDY.",
    ),
]
