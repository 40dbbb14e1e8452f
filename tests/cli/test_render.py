"""Exact terminal output, against golden files that only `make golden` rewrites."""

from __future__ import annotations

from io import StringIO

from helpers import assert_golden
from rich.console import Console

from armcli import kinematics as K
from armcli.cli.render import print_solve, solve_json


def render(fn, *args) -> str:
    console = Console(file=StringIO(), width=80, color_system=None)
    fn(console, *args)
    return console.file.getvalue()


def test_solve_table_reachable(arm):
    result = K.solve(arm, (0.6, 0.2, 0.1))
    assert_golden("solve_reachable.txt", render(print_solve, result, (0.6, 0.2, 0.1), arm.name))


def test_solve_table_unreachable(arm):
    result = K.solve(arm, (3.0, 0.0, 0.0))
    assert_golden("solve_unreachable.txt", render(print_solve, result, (3.0, 0.0, 0.0), arm.name))


def test_solve_json_keys(arm):
    data = solve_json(K.solve(arm, (0.6, 0.2, 0.1)), (0.6, 0.2, 0.1), arm.name)
    assert list(data) == [
        "target_m",
        "angles_rad",
        "angles_deg",
        "position_m",
        "error_m",
        "iterations",
        "reachable",
        "solver",
        "arm",
    ]
