"""The gesture classifier on synthetic hands (finger flexion, thumb direction, rotation, scale, noise), the
debouncer, and gestures reaching the depth interface from landmark frames."""

from __future__ import annotations

import json
import math
import zlib
from collections import Counter

import numpy as np
import pytest
from fixtures import rotation_taking, synthetic_hand
from typer.testing import CliRunner

from armcli.cli.app import app
from armcli.events import HandLandmarks
from armcli.interfaces import make_interface
from armcli.vision.gestures import Debouncer, classify

Z = np.array([0.0, 0.0, 1.0])
Y = np.array([0.0, 1.0, 0.0])


def _axis_rotation(axis, angle):
    from fixtures import _rotation

    return _rotation(np.asarray(axis, float), angle)


def make_hand(kind: str, rng: np.random.Generator, noise: float) -> np.ndarray:
    """A random hand of one kind, in a random position, scale, handedness and pose."""
    mirror = bool(rng.integers(2))
    if kind in ("open_hand", "fist"):
        if kind == "open_hand":
            hand = synthetic_hand(
                list(rng.uniform(0, 0.2, 4)), rng.uniform(0, 0.3), rng.uniform(0.2, 0.8), mirror=mirror
            )
        else:
            hand = synthetic_hand(
                list(rng.uniform(0.9, 1.3, 4)), rng.uniform(0.85, 1.2), rng.uniform(-0.3, 0.2), mirror=mirror
            )
        rotation = _axis_rotation(Z, rng.uniform(-0.7, 0.7)) @ _axis_rotation(Y, rng.uniform(-1.0, 1.0))
    else:
        hand = synthetic_hand(
            list(rng.uniform(0.9, 1.3, 4)), rng.uniform(0, 0.25), rng.uniform(0.3, 0.7), mirror=mirror
        )
        target = {"thumbs_up": -Y, "thumbs_down": Y, "sideways": np.array([rng.choice([-1.0, 1.0]), 0, 0])}[kind]
        tilt_axis = np.cross(target, rng.normal(size=3))
        target = _axis_rotation(tilt_axis, rng.uniform(0, math.radians(25))) @ target
        rotation = rotation_taking(hand[4] - hand[2], target, rng.uniform(-math.pi, math.pi))
    points = hand @ rotation.T + rng.normal(0.0, noise, hand.shape)
    return points * rng.uniform(0.05, 300.0) + rng.uniform(-500, 500, 3)


@pytest.mark.parametrize("kind", ["open_hand", "fist", "thumbs_up", "thumbs_down"])
def test_classifier_is_right_at_two_percent_noise(kind):
    rng = np.random.default_rng(zlib.crc32(kind.encode()))
    counts = Counter(classify(make_hand(kind, rng, 0.02)) for _ in range(400))
    assert counts[kind] / 400 >= 0.95, counts


@pytest.mark.parametrize("kind", ["open_hand", "sideways"])
def test_never_a_thumbs_command_from_an_open_hand_or_a_sideways_thumb(kind):
    rng = np.random.default_rng(7)
    counts = Counter(classify(make_hand(kind, rng, 0.02)) for _ in range(600))
    assert counts["thumbs_up"] == 0 and counts["thumbs_down"] == 0, counts


def test_invariant_to_scale_position_handedness_and_2d():
    rng = np.random.default_rng(3)
    for kind in ("thumbs_up", "thumbs_down", "open_hand", "fist"):
        hand = make_hand(kind, rng, 0.0)
        label = classify(hand)
        assert classify(hand * 0.001 + 7.0) == label
        mirrored = hand.copy()
        mirrored[:, 0] = -mirrored[:, 0]  # the other hand
        assert classify(mirrored) == label


def test_upside_down_thumb_flips_the_command():
    hand = synthetic_hand([1.1] * 4, 0.1, 0.5)
    up = rotation_taking(hand[4] - hand[2], -Y)
    assert classify(hand @ up.T) == "thumbs_up"
    assert classify(hand @ (_axis_rotation(Z, math.pi) @ up).T) == "thumbs_down"


def test_debouncer_fires_once_after_the_gesture_holds():
    d = Debouncer(frames=3)
    assert [
        d.update(g)
        for g in ["thumbs_up", "thumbs_up", "unknown", "thumbs_up", "thumbs_up", "thumbs_up", "thumbs_up", "thumbs_up"]
    ] == [None, None, None, None, None, "pick", None, None]
    assert [d.update(g) for g in ["fist", "thumbs_down", "thumbs_down", "thumbs_down"]] == [None, None, None, "drop"]
    assert [d.update(g) for g in ["open_hand"] * 5] == [None] * 5


def test_depth_interface_takes_landmark_frames():
    depth = make_interface("depth")
    hand = synthetic_hand([1.1] * 4, 0.1, 0.5)
    up = hand @ rotation_taking(hand[4] - hand[2], -Y).T
    grips = []
    for k in range(8):
        depth.handle(HandLandmarks(k / 30, tuple(map(tuple, up))))
        grips.append(depth.tick(1 / 60, k / 30).grip)
    assert grips.count("pick") == 1 and grips.index("pick") == depth.settings.gesture_frames - 1


def test_landmark_events_round_trip_through_a_recording(tmp_path):
    from armcli.formats.recording import read_recording, recording_header, write_recording
    from armcli.formats.toml_files import load_arm, load_world
    from armcli.sim.session import SessionConfig

    hand = tuple(map(tuple, synthetic_hand([1.1] * 4, 0.1, 0.5).tolist()))
    header = recording_header(load_arm(), load_world(), SessionConfig("depth"))
    write_recording(tmp_path / "r.jsonl", header, [HandLandmarks(0.5, hand)])
    _, events = read_recording(tmp_path / "r.jsonl", "depth")
    assert events == [HandLandmarks(0.5, hand)]
    bad = (tmp_path / "r.jsonl").read_text().replace('"landmarks":[[', '"landmarks":[[1,2,3,4],[', 1)
    (tmp_path / "bad.jsonl").write_text(bad)
    with pytest.raises(Exception, match=r"bad.jsonl:2: hand_landmarks field 'landmarks'"):
        read_recording(tmp_path / "bad.jsonl")


def test_gesture_command_on_a_landmark_file(tmp_path):
    hand = synthetic_hand([1.1] * 4, 0.1, 0.5)
    down = hand @ rotation_taking(hand[4] - hand[2], Y).T
    frames = [{"t": k / 30, "hands": [down.tolist()]} for k in range(6)] + [{"t": 0.2, "hands": []}]
    path = tmp_path / "hands.json"
    path.write_text(json.dumps({"format": "armcli.landmarks", "version": 1, "frames": frames}))
    result = CliRunner().invoke(app, ["gesture", str(path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["frames"][0]["gestures"] == ["thumbs_down"] and data["frames"][-1]["gestures"] == []
    assert data["commands"] == [[4 / 30, "drop"]]


def test_gesture_on_an_image_without_the_vision_adapter_is_a_hint(tmp_path):
    image = tmp_path / "hand.png"
    image.write_bytes(b"\x89PNG\r\n\x1a\n")
    result = CliRunner().invoke(app, ["gesture", str(image)])
    assert result.exit_code == 2
    assert "mediapipe 0.10.21" in result.output and "Traceback" not in result.output


def test_a_degenerate_hand_is_no_gesture(tmp_path):
    """21 equal points (a tracker's bad frame) crashed armcli gesture and any recording holding one."""
    assert classify([[0.5, 0.5, 0.0]] * 21) == "unknown"
    path = tmp_path / "h.json"
    frames = [{"t": k / 30, "hands": [[[0.5, 0.5, 0.0]] * 21]} for k in range(3)]
    path.write_text(json.dumps({"format": "armcli.landmarks", "version": 1, "frames": frames}))
    result = CliRunner().invoke(app, ["gesture", str(path), "--json"])
    assert result.exit_code == 0 and json.loads(result.output)["commands"] == []
