"""Reports: files written atomically and self-contained, the CSV entry point, bad input."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from helpers import ROOT
from typer.testing import CliRunner

from armcli.analysis.analyse import Columns, analyse, prepare_table
from armcli.analysis.documents import write_report
from armcli.cli.app import app
from armcli.errors import ArmcliError

runner = CliRunner()


def synthetic(participants=8, seed=2):
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(participants):
        u = rng.normal(0, 0.2)
        for c, e in (("keyboard", 0.0), ("joystick", 0.4), ("depth", 0.6)):
            for task in (1, 2):
                for trial in range(1, 9):
                    t = math.exp(1.8 + u + e + 0.5 * (task == 2) - 0.1 * math.log(trial) + rng.normal(0, 0.3))
                    rows.append({"who": f"S{p}", "device": c, "job": task, "n": trial, "secs": t, "done": bool(t < 40)})
    return pd.DataFrame(rows)


# The synthetic table's own column names, as `armcli report` flags.
SYNTHETIC_FLAGS = "--subject who --condition device --task job --time secs --success done --trial n".split()


@pytest.mark.slow
def test_analysis_and_files(tmp_path):
    cols = Columns.plain(subject="who", condition="device", task="job", time="secs", success="done", trial="n")
    a = analyse(
        prepare_table(synthetic(), cols, "x"), cols, "Synthetic", condition_order=["keyboard", "joystick", "depth"]
    )
    assert list(a.anova["effect"]) == ["device", "job", "device * job"]
    assert a.anova.iloc[0]["p"] < 0.001 and set(a.per_task) == {1, 2}
    assert a.mixed["reference"]["device"] == "keyboard"
    files = {p.name for p in write_report(a, tmp_path / "report")}
    for name in (
        "report.md",
        "report.html",
        "stats.json",
        "summary.csv",
        "anova.csv",
        "task_times.png",
        "task_times.svg",
        "learning.png",
        "participants.svg",
        "success.png",
        "mixed_model.csv",
    ):
        assert name in files
    page = (tmp_path / "report" / "report.html").read_text()
    assert not re.search(r"(src|href)=[\"']?https?:", page)  # nothing fetched from the network
    assert page.count("data:image/png;base64,") == 4
    data = json.loads((tmp_path / "report" / "stats.json").read_text())
    assert {"summary", "anova", "per_task", "mixed_model", "learning", "findings", "conventions"} <= set(data)
    assert any("Greenhouse-Geisser" in c for c in data["conventions"])
    # Written again: replaced whole, nothing left beside it.
    write_report(a, tmp_path / "report")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_participant_with_an_empty_cell_is_left_out_of_anova_but_not_the_mixed_model():
    frame = synthetic()
    frame.loc[(frame.who == "S0") & (frame.device == "depth") & (frame.job == 2), "done"] = False
    cols = Columns.plain(subject="who", condition="device", task="job", time="secs", success="done", trial="n")
    a = analyse(prepare_table(frame, cols, "x"), cols, "x")
    assert a.anova_dropped == ["S0"] and len(a.anova_subjects) == 7
    assert a.mixed["n_groups"] == 8
    assert any("Left out of the RM-ANOVA" in s for s in a.sentences)


@pytest.mark.slow
def test_report_from_a_plain_csv(tmp_path):
    path = tmp_path / "trials.csv"
    synthetic().to_csv(path, index=False)
    result = runner.invoke(
        app,
        ["report", str(path), *SYNTHETIC_FLAGS],
    )
    assert result.exit_code == 0, result.output
    assert "RM-ANOVA" in result.output and (tmp_path / "trials-report" / "report.html").exists()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda f: f.drop(columns=["secs"]), "no column 'secs'"),
        (lambda f: f.assign(done="perhaps"), "column 'done' has a value 'perhaps'"),
        (lambda f: f.assign(secs=-1.0), "row 2: column 'secs' must be a positive time"),
    ],
)
def test_bad_csv_is_one_line_error(tmp_path, change, message):
    path = tmp_path / "trials.csv"
    change(synthetic()).to_csv(path, index=False)
    result = runner.invoke(
        app,
        ["report", str(path), *SYNTHETIC_FLAGS],
    )
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "trials-report").exists()


def test_missing_source():
    result = runner.invoke(app, ["report", "nowhere"])
    assert result.exit_code == 2 and "nowhere: no such file or study folder" in result.output


@pytest.mark.slow
def test_report_on_the_shipped_pilot(tmp_path):
    result = runner.invoke(app, ["report", str(ROOT / "studies" / "pilot"), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "r" / "stats.json").read_text())
    assert len(data["participants"]) == 12 and len(data["orders"]) == 12
    assert [e["effect"] for e in data["anova"]["effects"]] == ["interface", "task", "interface * task"]


def test_study_cli_run_and_export(tmp_path):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / "study.toml").write_text(
        'format_version = 1\nname = "tiny"\ninterfaces = ["keyboard", "joystick"]\n'
        "tasks = [1]\ntrials = 2\n[participants]\ncount = 2\nseed = 1\n"
    )
    result = runner.invoke(app, ["study", "run", str(folder), "--workers", "2"])
    assert result.exit_code == 0 and "ran 4 session(s)" in result.output
    result = runner.invoke(app, ["study", "export", str(folder), "--format", "parquet"])
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(folder / "trials.parquet")
    assert len(table) == 8 and {"participant", "interface", "order", "task_time_s"} <= set(table.columns)
    result = runner.invoke(app, ["study", "export", str(folder), "--format", "xlsx"])
    assert result.exit_code == 2 and "unknown export format" in result.output
    result = runner.invoke(app, ["study", "run", str(tmp_path / "none")])
    assert result.exit_code == 2 and "no such study folder" in result.output


def test_the_heavy_jobs_give_the_same_numbers_on_two_threads(monkeypatch):
    import armcli.analysis.analyse as analysis_module

    cols = Columns.plain(subject="who", condition="device", task="job", time="secs", success="done", trial="n")
    table = prepare_table(synthetic(participants=30), cols, "x")
    in_turn = analyse(table, cols, "x", bootstrap=(300, 5))
    monkeypatch.setattr(analysis_module, "PARALLEL_TRIALS", 0)
    threaded = analyse(table, cols, "x", bootstrap=(300, 5))
    assert list(threaded.effects) == list(in_turn.effects) == [1, 2] and list(threaded.cox) == [1, 2]
    for task in (1, 2):
        pd.testing.assert_frame_equal(threaded.effects[task], in_turn.effects[task], check_exact=True)
        pd.testing.assert_frame_equal(threaded.cox[task]["terms"], in_turn.cox[task]["terms"], check_exact=True)
    assert threaded.sentences == in_turn.sentences


def test_a_job_that_cannot_be_estimated_gives_its_reason_and_others_still_run():
    from armcli.analysis.analyse import run_jobs

    def singular():
        raise np.linalg.LinAlgError("Singular matrix")

    for threads in (1, 2):
        results = run_jobs({"a": singular, "b": lambda: 42}, threads=threads)
        assert list(results) == ["a", "b"] and isinstance(results["a"], np.linalg.LinAlgError) and results["b"] == 42
    with pytest.raises(ZeroDivisionError):  # a bug is not a result
        run_jobs({"a": lambda: 1 / 0, "b": lambda: 2}, threads=2)


def test_exclusive_jobs_never_run_at_once():
    import threading

    from armcli.analysis.analyse import run_jobs

    inside, overlapped = threading.Semaphore(1), []

    def heavy():
        if not inside.acquire(blocking=False):  # another exclusive job is running now
            overlapped.append(True)
            return "overlap"
        try:
            threading.Event().wait(0.2)  # long enough for a second thread to start the other one
            return "alone"
        finally:
            inside.release()

    results = run_jobs({"a": heavy, "b": heavy, "c": lambda: 3}, threads=2, exclusive={"a", "b"})
    assert results == {"a": "alone", "b": "alone", "c": 3} and not overlapped


@pytest.mark.parametrize(("ids", "row"), [([None, None], 2), (["a", None], 3), (["", "b"], 2), ([" ", "b"], 2)])
def test_a_missing_or_empty_id_names_its_row(ids, row):
    cols = Columns.plain(subject="p", condition="c", task="t", time="s", success=None, trial=None)
    frame = pd.DataFrame({"p": ids, "c": ["a", "b"], "t": [1, 1], "s": [1.0, 2.0]})
    with pytest.raises(ArmcliError, match=rf"^x.csv: row {row}: column 'p' is empty$"):
        prepare_table(frame, cols, "x.csv")


def test_ids_are_stripped_text_categories_of_the_ids_that_occur():
    cols = Columns.plain(subject="p", condition="c", task="t", time="s", success=None, trial=None)
    unused = pd.Categorical([" b", "b", "a "], categories=[" b", "b", "a ", "zz"])
    table = prepare_table(pd.DataFrame({"p": unused, "c": [1, 2, 10], "t": 1, "s": 1.0}), cols, "x")
    assert list(table["p"]) == ["b", "b", "a"] and list(table["p"].cat.categories) == ["a", "b"]
    assert list(table["c"].cat.categories) == ["1", "10", "2"]  # as text, as the report always read them


def test_report_md_is_plain_text_with_only_the_datas_markup_escaped(tmp_path):
    """report.md: the report's own ``p < .001`` and ``->`` stay as written (no HTML entities), a condition
    named like a tag stays text, and one success rate for every condition reads "all 100%"."""
    frame = synthetic().replace({"device": {"depth": "<img src=x onerror=alert(1)>"}})
    frame["done"] = True
    path = tmp_path / "trials.csv"
    frame.to_csv(path, index=False)
    result = runner.invoke(app, ["report", str(path), *SYNTHETIC_FLAGS])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "trials-report" / "report.md").read_text()
    assert "p < .001" in text and "&gt;" not in text
    assert "<img" not in text and "&lt;img src=x onerror=alert(1)>" in text
    assert text.count("&lt;") == text.count("&lt;img")  # nothing else escaped
    assert "success rates were all 100%" in text and "ranged from 100% to 100%" not in text


@pytest.mark.slow
def test_timeouts_put_the_censored_ranking_first_and_say_when_the_means_disagree(tmp_path):
    """Half the joystick's trials time out, and those that finish are quick: its successful-only geometric
    mean ranks it fastest, the Kaplan-Meier median slowest. The task's findings lead with the censored
    ranking, name the timeouts per interface, and say the successful-only means mislead; with no timeout
    the headline is the geometric means' alone."""
    frame = synthetic(participants=10)
    joystick = frame["device"] == "joystick"
    slow = joystick & (frame["n"] % 2 == 0)
    frame.loc[joystick, "secs"] = frame.loc[joystick, "secs"] * 0.4  # those that finish, finish fast
    frame.loc[slow, ["secs", "done"]] = [60.0, False]  # the rest time out
    frame.loc[~joystick, "done"] = True
    path = tmp_path / "trials.csv"
    frame.to_csv(path, index=False)
    result = runner.invoke(app, ["report", str(path), *SYNTHETIC_FLAGS])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "trials-report" / "report.md").read_text()
    head = next(line for line in text.splitlines() if line.startswith("- Task 1, with timeouts counted as censored"))
    assert "joystick 40 of 80" in head and "keyboard 0 of 80" in head
    assert "keyboard was fastest" in head and "joystick slowest (not reached)" in head
    assert "rank them otherwise" in head and "censored ranking is the one to trust" in head
    assert "- Task 1 (successful trials only): joystick was fastest" in text
    assert text.index("with timeouts counted as censored") < text.index("(successful trials only)")
    clean = synthetic(participants=10).assign(done=True)
    clean.to_csv(path, index=False)
    assert runner.invoke(app, ["report", str(path), *SYNTHETIC_FLAGS]).exit_code == 0
    text = (tmp_path / "trials-report" / "report.md").read_text()
    assert "counted as censored" not in text and "(successful trials only)" not in text
