"""The questionnaires in the terminal (answers typed, checked, gone back over, reviewed, saved as tidy CSV)
and imported from paper forms."""

from __future__ import annotations

import io

import pytest

from armcli.cli.app import invoke
from armcli.errors import FormatError
from armcli.formats.questionnaires import answers_path, read_answers
from armcli.study.template import init_study

TLX = ["70", "20", "55", "30", "65", "40"]
SUS = ["4", "2", "3", "3", "5", "1", "4", "2", "5", "4"]  # SUS 72.5 (odd items 3,2,4,3,4; even 3,2,4,3,1)


@pytest.fixture
def lab(tmp_path):
    folder = tmp_path / "lab"
    init_study(
        folder, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=5, participants=6, simulated=False
    )
    return folder


def answer(monkeypatch, lines):
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(lines) + "\n"))


def test_answers_are_checked_gone_back_over_reviewed_and_saved(lab, monkeypatch, capsys):
    # a bad rating (72) asked again; "b" goes back over SUS 1; the review changes answer 1 (mental) to 75
    lines = [TLX[0], "72", *TLX[1:], SUS[0], "b", SUS[0], *SUS[1:], "25-34", "left", "1", "75", ""]
    answer(monkeypatch, lines)
    assert invoke(["study", "questionnaire", str(lab), "--participant", "P02", "--interface", "depth"]) == 0
    out = capsys.readouterr().out
    assert "please answer 0 to 100 in steps of 5" in out
    assert "SUS 72.5 (good)" in out and "raw TLX 47.5" in out  # (75+20+55+30+65+40)/6
    tlx = read_answers(answers_path(lab, "tlx"), "tlx")
    assert {(r["subscale"], r["rating"]) for r in tlx} >= {("mental", 75), ("physical", 20)}
    sus = read_answers(answers_path(lab, "sus"), "sus")
    assert [r["rating"] for r in sorted(sus, key=lambda r: r["item"])] == [int(x) for x in SUS]
    demo = read_answers(answers_path(lab, "demographics"), "demographics")
    assert {(r["question"], r["answer"]) for r in demo} == {("age_band", "25-34"), ("handedness", "left")}
    # a second interface: no demographics again, and the first interface's answers stay
    answer(monkeypatch, [*TLX, *SUS, ""])
    assert invoke(["study", "questionnaire", str(lab), "--participant", "P02", "--interface", "keyboard"]) == 0
    assert len(read_answers(answers_path(lab, "sus"), "sus")) == 20


def test_paper_forms_import_and_bad_files_name_the_line(lab, tmp_path, capsys):
    good = tmp_path / "sus.csv"
    good.write_text(
        "participant,interface,item,rating\n" + "".join(f"P03,joystick,{i},{r}\n" for i, r in enumerate(SUS, 1))
    )
    assert invoke(["study", "import-questionnaires", str(lab), str(good), "--kind", "sus"]) == 0
    assert len(read_answers(answers_path(lab, "sus"), "sus")) == 10
    bad = tmp_path / "bad.csv"
    bad.write_text("participant,interface,item,rating\nP03,joystick,1,4\nP03,joystick,2,9\n")
    assert invoke(["study", "import-questionnaires", str(lab), str(bad), "--kind", "sus"]) == 2
    assert "bad.csv: line 3: field 'rating': must be a whole number from 1 to 5, got '9'" in capsys.readouterr().err
    stranger = tmp_path / "who.csv"
    stranger.write_text("participant,question,answer\nZ9,handedness,left\n")
    assert invoke(["study", "import-questionnaires", str(lab), str(stranger), "--kind", "demographics"]) == 2
    assert "'Z9' is not a participant" in capsys.readouterr().err
    with pytest.raises(FormatError, match="line 3: a second answer"):
        twice = tmp_path / "twice.csv"
        twice.write_text("participant,question,answer\nP01,handedness,left\nP01,handedness,right\n")
        read_answers(twice, "demographics")


def test_the_report_summarises_and_tests_the_questionnaires(tmp_path):
    """TLX and SUS per interface in the report: medians against numpy's, the SUS adjective, Friedman."""
    import shutil

    import numpy as np
    import pandas as pd
    from helpers import ROOT

    from armcli.analysis.questionnaires import sus_score

    study = tmp_path / "pilot"
    shutil.copytree(ROOT / "studies" / "pilot", study, ignore=shutil.ignore_patterns("report"))
    rng = np.random.default_rng(4)
    sus_rows, tlx_rows, scores = [], [], {}
    for n in range(1, 13):
        for shift, interface in enumerate(["keyboard", "joystick", "depth"]):
            items = [int(v) for v in rng.integers(2, 5, size=10)]
            if shift == 0:  # keyboard: agree more with the positive (odd) statements
                items = [min(5, v + 1) if i % 2 == 0 else v for i, v in enumerate(items)]
            sus_rows += [f"P{n:02d},{interface},{i},{v}\n" for i, v in enumerate(items, start=1)]
            scores.setdefault(interface, []).append(sus_score(items))
            tlx_rows += [
                f"P{n:02d},{interface},{s},{5 * int(rng.integers(2, 18))}\n"
                for s in ("mental", "physical", "temporal", "performance", "effort", "frustration")
            ]
    (study / "questionnaires").mkdir()
    (study / "questionnaires" / "sus.csv").write_text("participant,interface,item,rating\n" + "".join(sus_rows))
    (study / "questionnaires" / "tlx.csv").write_text("participant,interface,subscale,rating\n" + "".join(tlx_rows))
    out = tmp_path / "report"
    assert invoke(["report", str(study), "--out", str(out)]) == 0
    summary = pd.read_csv(out / "questionnaire_summary.csv")
    sus = summary[summary["measure"] == "SUS"].set_index("interface")
    for interface, values in scores.items():
        assert sus.loc[interface, "median"] == pytest.approx(np.median(values))
    text = (out / "report.md").read_text()
    assert "SUS by interface, median [IQR]: " in text and "raw NASA-TLX, Friedman: chi2(2, N = 12)" in text
    assert "SUS, depth vs joystick: Wilcoxon V =" in text
    assert "Workload and time: repeated-measures correlation of raw NASA-TLX with log task time" in text
    assert (out / "questionnaires.png").exists()
    mental = summary[summary["measure"] == "TLX mental"].set_index("interface")
    ratings = pd.read_csv(study / "questionnaires" / "tlx.csv")
    for interface in scores:
        own = ratings[(ratings["interface"] == interface) & (ratings["subscale"] == "mental")]["rating"]
        assert mental.loc[interface, "median"] == pytest.approx(own.median())


def test_imported_forms_take_a_byte_order_mark_and_only_plain_whole_numbers(lab, tmp_path, capsys):
    """Excel's "CSV UTF-8" (a byte-order mark first) imports; "٣", "0_3" and "+3" are not 3 (int() took
    them) and TLX weights that do not add up to the 15 comparisons are refused, naming the file."""
    rows = "".join(f"P01,depth,{item},3\n" for item in range(1, 11))
    good = tmp_path / "sus.csv"
    good.write_bytes(b"\xef\xbb\xbf" + f"participant,interface,item,rating\n{rows}".encode())
    assert invoke(["study", "import-questionnaires", str(lab), str(good), "--kind", "sus"]) == 0
    assert len(read_answers(answers_path(lab, "sus"), "sus")) == 10
    for odd in ("٣", "0_3", "+3"):
        bad = tmp_path / "odd.csv"
        bad.write_text("participant,interface,item,rating\n" + rows.replace("P01,depth,1,3", f"P01,depth,1,{odd}"))
        assert invoke(["study", "import-questionnaires", str(lab), str(bad), "--kind", "sus"]) == 2
        err = capsys.readouterr().err
        assert f"{bad}: line 2: field 'rating': must be a whole number from 1 to 5" in err, odd
    weights = tmp_path / "weights.csv"
    doubled = {"mental": 5, "physical": 5, "temporal": 5, "performance": 5, "effort": 5, "frustration": 5}
    weights.write_text(
        "participant,interface,subscale,weight\n" + "".join(f"P01,depth,{s},{w}\n" for s, w in doubled.items())
    )
    assert invoke(["study", "import-questionnaires", str(lab), str(weights), "--kind", "tlx_weights"]) == 2
    assert "P01, depth: TLX weights must give each of the six subscales a count, 15 in all; got 30" in (
        capsys.readouterr().err
    )


@pytest.mark.parametrize("kind", ["tlx", "tlx_weights", "sus"])
def test_a_report_whose_forms_are_all_incomplete(kind, tmp_path, capsys):
    """Only incomplete forms (no score can be computed): the report is written, without a questionnaire
    figure (it raised ValueError drawing one of no panels, or KeyError summarising none)."""
    import shutil

    from helpers import ROOT

    from armcli.formats.questionnaires import save_answers

    study = tmp_path / "pilot"
    shutil.copytree(ROOT / "studies" / "pilot", study, ignore=shutil.ignore_patterns("report", "power", "calibration"))
    column, value = {"tlx": ("subscale", 50), "tlx_weights": ("subscale", 3), "sus": ("item", 3)}[kind]
    keys = ["mental", "physical"] if column == "subscale" else [1, 2, 3]
    measure = {"tlx": "rating", "tlx_weights": "weight", "sus": "rating"}[kind]
    save_answers(
        study, kind, [{"participant": "P01", "interface": "keyboard", column: k, measure: value} for k in keys]
    )
    assert invoke(["report", str(study), "--out", str(tmp_path / "r")]) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert not (tmp_path / "r" / "questionnaires.png").exists()
