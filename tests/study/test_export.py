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


def pilot_with_answers(tmp_path):
    """The pilot with two participants' demographics, P01's TLX and SUS after the keyboard, and one session
    of P02's recorded out of its order."""
    import json
    import shutil

    from armcli.formats.questionnaires import TLX_SUBSCALES, save_answers

    study = tmp_path / "pilot"
    shutil.copytree(PILOT, study, ignore=shutil.ignore_patterns("report", "power", "calibration"))
    first = [("age_band", "25-34"), ("handedness", "left")]
    save_answers(study, "demographics", [{"participant": "P01", "question": q, "answer": a} for q, a in first])
    save_answers(study, "demographics", [{"participant": "P02", "question": "age_band", "answer": "18-24"}])
    ratings = dict(zip(TLX_SUBSCALES, (70, 20, 55, 30, 65, 40)))
    save_answers(
        study,
        "tlx",
        [{"participant": "P01", "interface": "keyboard", "subscale": k, "rating": v} for k, v in ratings.items()],
    )
    sus = (4, 2, 3, 3, 5, 1, 4, 2, 5, 4)  # 72.5
    save_answers(
        study,
        "sus",
        [{"participant": "P01", "interface": "keyboard", "item": i, "rating": r} for i, r in enumerate(sus, 1)],
    )
    meta_path = study / "sessions" / "P02" / "joystick-task1" / "session.json"
    meta_path.write_text(json.dumps({**json.loads(meta_path.read_text()), "order_override": True}))
    return study


def test_the_exports_carry_demographics_and_questionnaire_scores_in_a_documented_order(tmp_path):
    study = pilot_with_answers(tmp_path)
    out = tmp_path / "wide.csv"
    assert invoke(["study", "export", str(study), "--format", "wide", "--out", str(out)]) == 0
    wide = pd.read_csv(out, keep_default_na=False, na_values=[""]).set_index("participant")
    head = ["source", "age_band", "handedness", "keyboard_order", "keyboard_task1_time_s", "keyboard_task1_success"]
    assert list(wide.columns[: len(head)]) == head
    keyboard = [c for c in wide.columns if c.startswith("keyboard_")]
    assert keyboard[-3:] == ["keyboard_tlx_raw", "keyboard_tlx_weighted", "keyboard_sus"]
    interfaces = [c.split("_")[0] for c in wide.columns if c.endswith("_order")]
    assert interfaces == ["keyboard", "joystick", "depth"]  # the study's order, each interface's columns together
    assert wide.loc["P01", "age_band"] == "25-34" and wide.loc["P01", "handedness"] == "left"
    assert wide.loc["P01", "keyboard_tlx_raw"] == pytest.approx(280 / 6) and wide.loc["P01", "keyboard_sus"] == 72.5
    assert np.isnan(wide.loc["P03", "keyboard_sus"]) and pd.isna(wide.loc["P03", "age_band"])
    codebook = (tmp_path / "wide.csv.codebook.md").read_text()
    assert "| keyboard_sus | keyboard: System Usability Scale score (Brooke 1996) | 0-100 |" in codebook
    long_out = tmp_path / "long.csv"
    assert invoke(["study", "export", str(study), "--out", str(long_out)]) == 0
    long = pd.read_csv(long_out)
    rows = long[(long.participant == "P01") & (long.interface == "keyboard")]
    assert (rows["age_band"] == "25-34").all() and (rows["sus"] == 72.5).all()
    assert long[(long.participant == "P01") & (long.interface == "depth")]["sus"].isna().all()
    # without answers there are no such columns (the pilot as shipped)
    plain = tmp_path / "plain.csv"
    assert invoke(["study", "export", str(PILOT), "--format", "wide", "--out", str(plain)]) == 0
    assert not {"age_band", "keyboard_sus"} & set(pd.read_csv(plain).columns)


def test_the_report_summarises_demographics_and_shows_sessions_out_of_order(tmp_path):
    study = pilot_with_answers(tmp_path)
    assert invoke(["report", str(study), "--out", str(tmp_path / "r")]) == 0
    text = (tmp_path / "r" / "report.md").read_text()
    assert "- 2 of 12 participants answered the demographic questions." in text
    assert "- age band: 18-24 1, 25-34 1 (ages 18 to 34)." in text and "- handedness: left 1." in text
    assert "| participant | interface order | recorded out of order |" in text
    assert "| P02 | " in text and "| joystick task 1 |" in text
    counts = pd.read_csv(tmp_path / "r" / "demographics.csv")
    assert counts.to_dict("records")[0] == {"question": "age_band", "answer": "18-24", "participants": 1}
    html = (tmp_path / "r" / "report.html").read_text()
    assert "<th>recorded out of order</th>" in html and "ages 18 to 34" in html
