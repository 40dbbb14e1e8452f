"""The ``armcli`` command: parse, call the library, render, exit. The commands are declared in one module
per family (:mod:`.sessions`, :mod:`.studies`, :mod:`.analyses`, :mod:`.signals`) on the apps of
:mod:`.options`; what they do lives in the library below the CLI.

Exit codes: 0 success; 1 a valid answer that is a failure (an unreachable target); 2 bad input (a
malformed file, a non-finite number, an unknown option), printed as one line ``Error: ...``.
Heavy libraries (pandas, pymunk, matplotlib) load inside the commands that need them.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

import typer

from armcli.cli.options import APP_SETTINGS, app, main
from armcli.cli.sessions import SOLVE_SETTINGS, solve
from armcli.errors import Interrupted
from armcli.study.processes import PROCESS_ENVIRONMENT

__all__ = ["PROCESS_ENVIRONMENT", "app", "invoke", "run"]

#: The command families, in the order --help lists them: importing one registers its commands on the apps.
COMMAND_MODULES = ("sessions", "studies", "analyses", "signals")
for _family in COMMAND_MODULES:
    importlib.import_module(f"armcli.cli.{_family}")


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
