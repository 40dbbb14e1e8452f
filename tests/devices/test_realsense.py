"""RealSense recordings: a synthetic moving hand written with pyrealsense2's software device and recorder,
tracked back to within 5 mm, driving the depth interface; bad files are one-line errors."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures import render_hand
from typer.testing import CliRunner

from armcli.cli.app import app
from armcli.errors import FormatError
from armcli.formats.recording import read_recording
from armcli.interfaces.depth import DepthSettings, cell_of
from armcli.vision.handtrack import Intrinsics, track_hand

rs = pytest.importorskip("pyrealsense2", reason="the realsense extra (pyrealsense2 + libusb) is not installed")

from armcli.devices.realsense import hand_samples  # noqa: E402

K = Intrinsics(320, 240, 280.0, 280.0, 160.0, 120.0)


def path_of_hand(frames=150):
    return [
        (0.25 * math.sin(i / 15), 0.05 + 0.22 * math.sin(i / 23), 0.75 + 0.27 * math.sin(i / 31)) for i in range(frames)
    ]


def test_tracker_on_a_rendered_hand():
    for truth in [(0.0, 0.0, 0.7), (0.2, -0.1, 0.5), (-0.25, 0.2, 1.0)]:
        found = track_hand(render_hand(truth, K), K)
        assert math.dist(found, truth) < 0.005
    assert track_hand(np.zeros((240, 320)), K) is None


WRITE_HAND = """
import math, sys
from armcli.vision.handtrack import Intrinsics
from fixtures import render_hand, write_depth_recording
k = Intrinsics(320, 240, 280.0, 280.0, 160.0, 120.0)
truth = [(0.25 * math.sin(i / 15), 0.05 + 0.22 * math.sin(i / 23), 0.75 + 0.27 * math.sin(i / 31)) for i in range(150)]
write_depth_recording(sys.argv[1], [render_hand(p, k) for p in truth], k)
"""

WRITE_COLOR_ONLY = """
import sys, time
import numpy as np
import pyrealsense2 as rs
device = rs.software_device()
sensor = device.add_sensor("Color")
k = rs.intrinsics()
k.width, k.height, k.fx, k.fy, k.ppx, k.ppy = 64, 48, 50.0, 50.0, 32.0, 24.0
stream = rs.video_stream()
stream.type, stream.index, stream.uid, stream.width, stream.height = rs.stream.color, 0, 1, 64, 48
stream.fps, stream.bpp, stream.fmt, stream.intrinsics = 30, 3, rs.format.rgb8, k
profile = sensor.add_video_stream(stream)
recorder = rs.recorder(sys.argv[1], device)
queue = rs.frame_queue()
sensor.open(profile)
sensor.start(queue)
for i in range(5):
    frame = rs.software_video_frame()
    frame.pixels = np.zeros((48, 64, 3), np.uint8)
    frame.stride, frame.bpp, frame.timestamp, frame.frame_number = 64 * 3, 3, i * 33.3, i
    frame.domain = rs.timestamp_domain.hardware_clock
    frame.profile = profile.as_video_stream_profile()
    sensor.on_video_frame(frame)
    time.sleep(0.002)
sensor.stop()
sensor.close()
del recorder
"""


def write_file(script: str, path) -> None:
    """Write a test recording in a child process: librealsense's software device now and then crashes on
    shutdown, and a crash there must not take the test run with it. Up to three tries."""
    tests = str(Path(__file__).parent.parent)  # the child imports tests/fixtures.py
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([tests, os.environ.get("PYTHONPATH", "")])}
    for _ in range(3):
        if path.exists():
            path.unlink()
        done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, env=env)
        if done.returncode == 0 and path.exists() and path.stat().st_size > 0:
            return
    raise AssertionError(f"could not write {path}: {done.stderr[-500:]}")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rs") / "hand.db3"
    write_file(WRITE_HAND, path)
    return path, path_of_hand()


@pytest.mark.slow
def test_tracked_positions_within_5_mm_and_cells_right(recorded):
    """Playback may drop a frame now and then (150, 148, 150 frames on three reads of one file), the first
    one too, which shifts every time stamp (they count from the first frame delivered). So each sample is
    checked against the truth of its own frame: its time stamp's frame, plus the frames dropped at the
    start (the shift that fits best, at most a few frames)."""
    path, truth = recorded
    samples = hand_samples(path)
    assert len(samples) >= 0.95 * len(truth)
    stamps = [round(s.t * 30) for s in samples]
    assert all(abs(s.t - f / 30) < 1e-6 for s, f in zip(samples, stamps))
    assert stamps == sorted(set(stamps))

    def worst(shift):
        return max(math.dist((s.x, s.y, s.z), truth[f + shift]) for s, f in zip(samples, stamps))

    shift = min(range(0, len(truth) - stamps[-1]), key=worst)
    assert shift <= 5
    frames = [f + shift for f in stamps]
    assert worst(shift) < 0.005
    d = DepthSettings()
    cell = lambda x, y, z: (cell_of(x, d.x_range_m), cell_of(y, d.y_range_m), cell_of(z, d.z_range_m))
    right = np.mean([cell(s.x, s.y, s.z) == cell(*truth[f]) for s, f in zip(samples, frames)])
    assert right >= 0.99


@pytest.mark.slow
def test_session_from_a_realsense_file_and_import(recorded, tmp_path):
    path, truth = recorded
    runner = CliRunner()
    saved = tmp_path / "saved.jsonl"
    result = runner.invoke(
        app,
        [
            "session",
            "-i",
            "depth",
            "--recording",
            str(path),
            "--trials",
            "1",
            "--time-limit",
            "4",
            "--json",
            "--save-recording",
            str(saved),
        ],
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)[0]["path_length_m"] > 0.05
    # What the camera file gave, saved as a recording, replays to the same trials.
    replay = runner.invoke(app, ["session", "-i", "depth", "--recording", str(saved), "--json"])
    assert json.loads(replay.output) == json.loads(result.output)
    out = tmp_path / "rec.jsonl"
    assert (
        runner.invoke(app, ["import", str(path), "--out", str(out), "--trials", "1", "--time-limit", "4"]).exit_code
        == 0
    )
    _, events = read_recording(out, "depth")
    assert len(events) >= 0.95 * len(truth) and all(e.type == "hand" for e in events)
    wrong = runner.invoke(app, ["session", "-i", "keyboard", "--recording", str(path)])
    assert wrong.exit_code == 2 and "drives the depth interface" in wrong.output


@pytest.mark.slow
def test_corrupt_or_truncated_file_is_a_clear_error(recorded, tmp_path):
    path, _ = recorded
    truncated = tmp_path / "cut.db3"
    truncated.write_bytes(path.read_bytes()[:3000])
    garbage = tmp_path / "junk.bag"
    garbage.write_bytes(b"not a bag at all" * 100)
    for bad in (truncated, garbage):
        with pytest.raises(FormatError) as info:
            hand_samples(bad)
        assert str(info.value).startswith(str(bad))
        result = CliRunner().invoke(app, ["import", str(bad), "--out", str(tmp_path / "x.jsonl")])
        assert result.exit_code == 2 and "Traceback" not in result.output
        assert not (tmp_path / "x.jsonl").exists()


@pytest.mark.slow
def test_recording_without_a_depth_stream(tmp_path):
    path = tmp_path / "color.db3"
    write_file(WRITE_COLOR_ONLY, path)
    with pytest.raises(FormatError, match="no depth stream"):
        hand_samples(path)
