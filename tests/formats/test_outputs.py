"""Outputs never overwrite inputs or special files (issue 39): each refusal is one line naming the option and
the path, and the input is still whole afterwards."""

from __future__ import annotations

import shutil

import pytest
from helpers import ROOT

from armcli.cli.app import invoke


@pytest.fixture
def study(tmp_path):
    copy = tmp_path / "pilot"
    shutil.copytree(ROOT / "studies" / "pilot", copy, ignore=shutil.ignore_patterns("report", "power", "calibration"))
    return copy


def test_replay_never_writes_over_its_recording_or_into_its_session(study, tmp_path, capsys):
    session = study / "sessions" / "P01" / "keyboard-task1"
    recording = session / "events.jsonl.gz"
    before = recording.read_bytes()
    loose = tmp_path / "rec.jsonl.gz"
    shutil.copy(recording, loose)
    cases = [
        ([str(loose), "--html", str(loose)], f"--html {loose}: is this command's input"),
        ([str(session), "--png", str(recording)], f"--png {recording}: is this command's input"),
        ([str(session), "--html", str(session / "trials.csv")], "is this command's input"),
        ([str(loose), "--html", "/dev/null"], "--html /dev/null: is not a regular file"),
        ([str(loose), "--html", ""], "--html .: is a folder; give a file name"),  # typer reads "" as "."
        ([str(loose), "--html", str(tmp_path)], f"--html {tmp_path}: is a folder"),
    ]
    for args, message in cases:
        assert invoke(["replay", *args]) == 2, args
        assert message in capsys.readouterr().err, args
    assert recording.read_bytes() == before and loose.read_bytes() == before


@pytest.mark.parametrize("at", ["nan", "inf", "-1"])
def test_a_still_at_no_time_is_refused(study, tmp_path, capsys, at):
    session = study / "sessions" / "P01" / "keyboard-task1"
    assert invoke(["replay", str(session), "--png", str(tmp_path / "s.png"), "--at", at]) == 2
    assert "--at must be a time of 0 s or more" in capsys.readouterr().err
    assert not (tmp_path / "s.png").exists()


def test_export_never_writes_over_the_studys_own_files(study, capsys):
    toml = (study / "study.toml").read_bytes()
    for target in (study / "study.toml", study / "sessions" / "P01" / "x.csv", study / "questionnaires" / "sus.csv"):
        assert invoke(["study", "export", str(study), "--out", str(target)]) == 2
        assert "is the study's own" in capsys.readouterr().err
    assert (study / "study.toml").read_bytes() == toml
    assert invoke(["study", "export", str(study), "--out", str(study / "export.csv")]) == 0  # beside them: fine


def test_report_tables_from_a_trials_csv_never_carry_a_formula(tmp_path):
    """Interface names that a spreadsheet runs (=HYPERLINK(...), @b) reach the report's CSVs quoted, whatever
    pandas' dtype for text (pandas 3 reads it as "str", which the guard skipped)."""
    import pandas as pd

    from armcli.formats.names import spreadsheet_frame

    frame = pd.DataFrame({"name": pd.array(["=HYPERLINK(1)", "@b", "ok"], dtype="str"), "n": [1, 2, 3]})
    safe = spreadsheet_frame(frame)
    assert list(safe["name"]) == ["'=HYPERLINK(1)", "'@b", "ok"] and list(safe["n"]) == [1, 2, 3]
    rows = [
        {"participant": f"P{p}", "interface": name, "task": 1, "task_time_s": 2.0 + p + i}
        for p in range(4)
        for i, name in enumerate(['=HYPERLINK("x")', "@b"])
    ]
    csv = tmp_path / "t.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    assert invoke(["report", str(csv), "--out", str(tmp_path / "r")]) == 0
    for table in (tmp_path / "r").glob("*.csv"):
        for line in table.read_text().splitlines():
            for cell in line.split(","):
                assert not cell.strip('"').startswith(("=", "@")), (table.name, line)


def test_replay_names_a_session_by_the_studys_own_names(study, capsys):
    for args, message in (
        (["--participant", "../..", "--interface", "keyboard", "--task", "1"], "--participant '../..': not a"),
        (["--participant", "P01", "--interface", "../../x", "--task", "1"], "--interface '../../x': not an"),
        (["--participant", "P01", "--interface", "keyboard", "--task", "7"], "--task 7: not a task"),
    ):
        assert invoke(["replay", str(study), "--html", str(study.parent / "x.html"), *args]) == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("times", "shown"), [((1e-300, 1e308), "1e-300"), ((1e308, 1e308), "1e+308"), ((2.0, 3e7), "30000000.0")]
)
def test_times_beyond_any_trial_are_refused_with_the_value_as_written(tmp_path, capsys, times, shown):
    """1e308 and 1e-300 s overflowed the statistics (OverflowError); all 1e308 gave a median of inf. The
    message shows the value, not numpy's repr of it (np.float64(...))."""
    import pandas as pd

    rows = [
        {"participant": f"P{p}", "interface": c, "task": 1, "task_time_s": times[(p + i) % 2]}
        for p in range(4)
        for i, c in enumerate("ab")
    ]
    csv = tmp_path / "t.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    assert invoke(["report", str(csv), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"must be a time from 1e-06 to 1e+07 s, got {shown}" in err and "np.float64" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "meta",
    [
        {"participant": "P01", "interface": "keyboard", "task": 1, "source": ["scripted"]},
        {"participant": "P01", "interface": "keyboard", "task": 1, "practice_trials_before": [3]},
        {"participant": "P01", "interface": "keyboard", "task": 1, "practice_trials_before": {"study": "x"}},
    ],
)
def test_a_damaged_session_json_is_named_not_a_traceback(study, tmp_path, capsys, meta):
    import json

    path = study / "sessions" / "P01" / "keyboard-task1" / "session.json"
    path.write_text(json.dumps(meta))
    code = invoke(["report", str(study), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert "Traceback" not in err and "TypeError" not in err and "AttributeError" not in err
    text = (tmp_path / "r" / "report.md").read_text() if code == 0 else err
    assert f"{path.parent}: session.json unreadable" in text  # the session is left out, and the report says why


def test_names_from_a_csv_never_become_links_images_or_terminal_commands(tmp_path, capsys):
    """A Markdown link or image as an interface name stays text in report.md; an escape sequence in an id
    is refused (it reached the terminal: a colour, a window title)."""
    import pandas as pd

    names = ["[x](javascript:alert(1))", "![i](http://example.invalid/x.png)"]
    rows = [
        {"participant": f"P{p}", "interface": name, "task": 1, "task_time_s": 2.0 + p + i}
        for p in range(4)
        for i, name in enumerate(names)
    ]
    csv = tmp_path / "t.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    assert invoke(["report", str(csv), "--out", str(tmp_path / "r")]) == 0
    text = (tmp_path / "r" / "report.md").read_text()
    assert "[x]\\(javascript:alert(1))" in text and "[x](javascript" not in text
    assert "![i]\\(http" in text and "![i](http" not in text
    assert "95% CI [" in text  # the report's own brackets stay as written
    for bad in ("\x1b[31mRED\x1b[0m", "b\x1b]0;title\x07"):
        rows = [
            {"participant": f"P{p}", "interface": n, "task": 1, "task_time_s": 2.0 + p}
            for p in range(4)
            for n in (bad, "ok")
        ]
        pd.DataFrame(rows).to_csv(csv, index=False)
        capsys.readouterr()
        assert invoke(["report", str(csv), "--out", str(tmp_path / "r2")]) == 2
        captured = capsys.readouterr()
        assert "holds a control character" in captured.err and "\x1b" not in captured.out + captured.err


def test_more_hostile_names_each_one_line(study, tmp_path, capsys):
    """An interface the study has not in imported forms; a 100 kB id; a FIFO as a recording; an animation
    whose name says another format (x.webm as --gif asked for ffmpeg)."""
    import os

    import pandas as pd

    forms = tmp_path / "sus.csv"
    forms.write_text("participant,interface,item,rating\n" + "".join(f"P01,@evil,{i},3\n" for i in range(1, 11)))
    assert invoke(["study", "import-questionnaires", str(study), str(forms), "--kind", "sus"]) == 2
    assert "'@evil' is not an interface of" in capsys.readouterr().err
    csv = tmp_path / "t.csv"
    rows = [{"participant": "P" * 100_000 if p == 0 else f"P{p}", "interface": c, "task": 1, "task_time_s": 2.0 + p}
            for p in range(4) for c in "ab"]  # fmt: skip
    pd.DataFrame(rows).to_csv(csv, index=False)
    assert invoke(["report", str(csv), "--out", str(tmp_path / "r")]) == 2
    assert "column 'participant' is 100,000 characters; ids are at most 200" in capsys.readouterr().err
    fifo = tmp_path / "rec.fifo"
    os.mkfifo(fifo)
    assert invoke(["replay", str(fifo), "--html", str(tmp_path / "x.html")]) == 2
    assert "not a regular file" in capsys.readouterr().err
    session = study / "sessions" / "P01" / "keyboard-task1"
    assert invoke(["replay", str(session), "--gif", str(tmp_path / "x.webm")]) == 2
    assert "--gif" in (err := capsys.readouterr().err) and "must end in .gif" in err and "ffmpeg" not in err


def test_a_header_only_recording_of_a_day_is_refused_at_once(study, tmp_path, capsys):
    """24 trials of up to an hour and no events: its replay ran 8 minutes into a 5.2 GB page; the most frames
    it may draw are known from its header, and past the limit it is refused before replaying."""
    import gzip
    import json

    lines = gzip.decompress((study / "sessions" / "P01" / "keyboard-task1" / "events.jsonl.gz").read_bytes())
    header = json.loads(lines.decode().splitlines()[0])
    header |= {"trials": 24, "time_limit_s": 3600.0}
    header.get("segments", [{}])[0].pop("trials", None)
    loose = tmp_path / "long.jsonl"
    loose.write_text(json.dumps(header) + "\n")
    assert invoke(["replay", str(loose), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "24 trials of up to 3600 s at 30 frames/s may be 2,592,000 frames; a replay draws at most 216,000" in err
    assert not (tmp_path / "x.html").exists()
