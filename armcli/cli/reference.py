"""The CLI reference (``docs/cli-reference.md``): every command's help as the commands give it, at a fixed
width, so that the page is the same bytes on every machine; ``python -m armcli.cli.reference`` (``make docs``)
rewrites it, and a test fails when it is stale."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

#: The page's width in characters (the help's wrapping).
WIDTH = 100
HEADER = """# CLI reference

Every command's `--help`, generated from the commands themselves by `make docs`
(`python -m armcli.cli.reference`); a test fails when this page and the commands disagree.
"""


def _pages(command, ctx, path: list[str]):
    """(command path, help text) for ``command`` and, for a group, each of its commands in listing order."""
    yield " ".join(path), ctx.get_help()
    if hasattr(command, "list_commands"):
        for name in command.list_commands(ctx):
            child = command.get_command(ctx, name)
            child_ctx = child.make_context(name, [], parent=ctx, resilient_parsing=True)
            yield from _pages(child, child_ctx, [*path, name])


def cli_reference() -> str:
    """The reference page's markdown."""
    from armcli.cli.app import app

    command = typer.main.get_command(app)
    ctx = command.make_context("armcli", [], resilient_parsing=True, terminal_width=WIDTH, max_content_width=WIDTH)
    parts = [HEADER]
    for name, text in _pages(command, ctx, ["armcli"]):
        parts.append(f"## `{name}`\n\n```text\n{text.rstrip()}\n```\n")
    return "\n".join(parts)


def main() -> None:
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs") / "cli-reference.md"
    target.write_text(cli_reference(), encoding="utf-8")
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
