"""Exact terminal output, against golden files that only `make golden` rewrites."""

from __future__ import annotations

from io import StringIO

import pytest
from helpers import assert_golden
from rich.console import Console

from armcli import kinematics as K
from armcli.cli.render import print_report, print_solve, solve_json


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


@pytest.fixture(scope="module")
def pilot_analysis():
    from helpers import ROOT

    from armcli.analysis.analyse import Columns, analyse, prepare_table
    from armcli.study import load_study, load_study_trials

    spec = load_study(ROOT / "studies" / "pilot")
    data = load_study_trials(spec)
    cols = Columns()
    provenance = {
        "armcli_version": "0.1.0",
        "written_utc": "2026-12-16 12:00 UTC",
        "source": "studies/pilot",
        "study_seed": spec.seed,
        "participant_sources": data.sources,
        "simulated_participants": sorted(data.sources),
    }
    return analyse(
        prepare_table(data.trials, cols, "pilot"),
        cols,
        f"Study '{spec.name}'",
        orders=data.orders,
        condition_order=list(spec.interfaces),
        provenance=provenance,
    )


@pytest.mark.parametrize("width", [80, 120])
def test_the_report_in_the_terminal(pilot_analysis, width):
    """Every line fits the terminal (80 columns: also what a pipe gets); the tables are not cut."""
    console = Console(file=StringIO(), width=width, color_system=None)
    print_report(console, pilot_analysis, "studies/pilot/report/report.html")
    text = console.file.getvalue()
    assert max(len(line) for line in text.splitlines()) <= width
    assert "..." not in text and "…" not in text
    assert_golden(f"report_{width}.txt", text)
