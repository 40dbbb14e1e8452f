"""`armcli session`: table, JSON, written files, recordings, and one-line errors with nothing written."""

from __future__ import annotations

import csv
import json

from typer.testing import CliRunner

from armcli.cli.app import app

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args))


def test_session_table_and_summary():
    result = invoke("session", "--interface", "keyboard", "--trials", "2", "--seed", "1")
    assert result.exit_code == 0, result.output
    assert "P01, keyboard, task 1" in result.output
    assert "2 trials," in result.output and "median task time" in result.output


def test_session_json_out_and_replay(tmp_path):
    out = tmp_path / "s1"
    rec = tmp_path / "rec.jsonl"
    result = invoke(
        "session",
        "-i",
        "depth",
        "--task",
        "2",
        "--trials",
        "2",
        "--seed",
        "4",
        "--json",
        "--out",
        str(out),
        "--save-recording",
        str(rec),
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [r["trial"] for r in rows] == [1, 2] and rows[0]["interface"] == "depth"
    with (out / "trials.csv").open() as handle:
        table = list(csv.DictReader(handle))
    assert [float(r["task_time_s"]) for r in table] == [r["task_time_s"] for r in rows]
    assert (out / "events.jsonl").read_text() == rec.read_text()
    replay = invoke("session", "-i", "depth", "--recording", str(rec), "--json")
    assert replay.exit_code == 0
    assert json.loads(replay.output) == rows


def test_bad_recording_exits_two_and_writes_nothing(tmp_path):
    rec = tmp_path / "rec.jsonl"
    rec.write_text('{"format": "armcli.recording", "version": 1}\n')
    out = tmp_path / "never"
    result = invoke("session", "-i", "keyboard", "--recording", str(rec), "--out", str(out))
    assert result.exit_code == 2
    assert result.output.strip().startswith(f"Error: {rec}:1: header field")
    assert not out.exists()


def test_recording_disagreeing_with_options(tmp_path):
    rec = tmp_path / "rec.jsonl"
    assert invoke("session", "-i", "keyboard", "--trials", "1", "--save-recording", str(rec)).exit_code == 0
    result = invoke("session", "-i", "keyboard", "--recording", str(rec), "--task", "2")
    assert result.exit_code == 2 and "recorded with --task 1, not 2" in result.output
    result = invoke("session", "-i", "joystick", "--recording", str(rec))
    assert result.exit_code == 2 and "recorded with interface 'keyboard', not 'joystick'" in result.output


def test_bad_options():
    assert invoke("session", "-i", "mouse").exit_code == 2
    result = invoke("session", "--task", "3")
    assert result.exit_code == 2 and "task must be 1" in result.output
    result = invoke("session", "--world", "nowhere.toml")
    assert result.exit_code == 2 and "nowhere.toml: file not found" in result.output


def test_a_failing_save_recording_writes_nothing(tmp_path):
    """Before, the --out folder was written and then --save-recording failed."""
    (tmp_path / "f").write_text("a file, not a folder")
    result = invoke(
        "session",
        "--trials",
        "1",
        "--time-limit",
        "1",
        "--out",
        str(tmp_path / "out"),
        "--save-recording",
        str(tmp_path / "f" / "r.jsonl"),
    )
    assert result.exit_code == 2 and "cannot write the recording" in result.output
    assert not (tmp_path / "out").exists()
