"""Exports for the tools researchers use: the long table, the wide one (CSV and SPSS), and the codebook."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import ROOT

from armcli.cli.app import invoke
from armcli.study import load_study, load_study_trials

PILOT = ROOT / "studies" / "pilot"


def test_the_wide_table_has_one_row_per_participant(tmp_path):
    out = tmp_path / "wide.csv"
    assert invoke(["study", "export", str(PILOT), "--format", "wide", "--out", str(out)]) == 0
    wide = pd.read_csv(out).set_index("participant")
    long = load_study_trials(load_study(PILOT)).trials
    assert len(wide) == 12
    mine = long[(long.participant == "P03") & (long.interface == "joystick") & (long.task == 2)]
    ok = mine[mine.success]
    assert wide.loc["P03", "joystick_task2_time_s"] == pytest.approx(np.exp(np.log(ok.task_time_s).mean()))
    assert wide.loc["P03", "joystick_task2_success"] == pytest.approx(len(ok) / len(mine))
    assert set(wide.loc["P03", ["keyboard_order", "joystick_order", "depth_order"]]) == {1, 2, 3}
    codebook = (tmp_path / "wide.csv.codebook.md").read_text()
    for column in ["participant", *wide.columns]:
        assert f"| {column} |" in codebook
    assert "Simulated participants: not human data (12 scripted)." in codebook


def test_the_long_table_has_its_codebook(tmp_path):
    out = tmp_path / "long.csv"
    assert invoke(["study", "export", str(PILOT), "--out", str(out)]) == 0
    codebook = (tmp_path / "long.csv.codebook.md").read_text()
    assert "| task_time_s | appearance to grab (task 1) or to landing in the bin (task 2)" in codebook
    assert "| s |" in codebook and f"from {PILOT}; study seed 2026." in codebook


def test_spss_gets_the_wide_table_with_variable_labels(tmp_path):
    pyreadstat = pytest.importorskip("pyreadstat", reason="the spss extra is not installed")
    out = tmp_path / "wide.sav"
    assert invoke(["study", "export", str(PILOT), "--format", "sav", "--out", str(out)]) == 0
    frame, meta = pyreadstat.read_sav(str(out))
    assert frame.shape == (12, 23)  # participant, source, 3 x 2 cells x 3 measures, 3 orders
    labels = dict(zip(meta.column_names, meta.column_labels))
    assert labels["keyboard_task1_time_s"] == "keyboard, task 1: geometric mean task time of the successful trials (s)"
    csv = tmp_path / "wide.csv"
    assert invoke(["study", "export", str(PILOT), "--format", "wide", "--out", str(csv)]) == 0
    pd.testing.assert_frame_equal(frame, pd.read_csv(csv), check_dtype=False)
