"""`armcli import`: a lab's hand-position CSV becomes a recording that the depth interface replays."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from armcli.cli.app import app
from armcli.formats.recording import read_recording
from armcli.interfaces.depth import DepthSettings, cell_centre

runner = CliRunner()


def hand_csv(path, rows, header="t,x,y,z,speech"):
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def test_csv_becomes_a_replayable_recording(tmp_path):
    d = DepthSettings()
    centre = [cell_centre(0, r) for r in (d.x_range_m, d.y_range_m, d.z_range_m)]
    far = [centre[0], centre[1], cell_centre(-1, d.z_range_m)]  # hand pushed toward the camera
    rows = [f"{k / 30:.6f},{p[0]},{p[1]},{p[2]}," for k, p in enumerate([far] * 60 + [centre] * 30)]
    rows[-1] = rows[-1] + "pick"
    source = hand_csv(tmp_path / "hands.csv", rows)
    out = tmp_path / "rec.jsonl"
    result = runner.invoke(app, ["import", str(source), "--out", str(out), "--trials", "1", "--time-limit", "5"])
    assert result.exit_code == 0, result.output
    header, events = read_recording(out, "depth")
    assert header["trials"] == 1 and len(events) == 91 and events[-1].type == "speech"
    replay = runner.invoke(app, ["session", "-i", "depth", "--recording", str(out), "--json"])
    assert replay.exit_code == 0, replay.output
    trial = json.loads(replay.output)[0]
    assert trial["path_length_m"] > 0.1  # the ball moved far while the hand was pushed forward
    assert trial["pick_commands"] == 1


@pytest.mark.parametrize(
    ("rows", "header", "message"),
    [
        (["0.0,0,0,0.7,", "0.1,zero,0,0.7,"], "t,x,y,z,speech", r":3: column 'x' is not a number"),
        (["0.5,0,0,0.7,", "0.1,0,0,0.7,"], "t,x,y,z,speech", r":3: time 0.1 goes back"),
        (["0.0,0,nan,0.7,"], "t,x,y,z,speech", r":2: column 'y' is not finite"),
        (["0.0,0,0"], "t,x,y", r":1: missing column 'z'"),
        (["0.0,0,0,0.7,1"], "t,x,y,z,colour", r":1: unknown column 'colour'"),
    ],
)
def test_bad_csv_names_file_and_line_and_writes_nothing(tmp_path, rows, header, message):
    source = hand_csv(tmp_path / "hands.csv", rows, header)
    out = tmp_path / "rec.jsonl"
    result = runner.invoke(app, ["import", str(source), "--out", str(out)])
    assert result.exit_code == 2
    assert result.output.startswith(f"Error: {source}") and "Traceback" not in result.output
    import re

    assert re.search(message, result.output)
    assert not out.exists()
