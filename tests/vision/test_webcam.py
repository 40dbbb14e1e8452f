"""The webcam's hand: a model hand seen by a pinhole camera (as MediaPipe Hands reports it) back to its
position, the cells whatever focal length is assumed, and the reach calibration's box and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fixtures import THUMBS_UP_HAND, _rotation, webcam_frame

from armcli.interfaces.depth import cell_of
from armcli.vision.gestures import classify
from armcli.vision.webcam import MIN_REACH_FRAMES, CalibrationError, hand_position, reach_box


def turned(rng: np.random.Generator, most_rad: float) -> np.ndarray:
    """A random turn of the hand of up to ``most_rad`` about a random axis."""
    return _rotation(rng.normal(size=3), rng.uniform(-most_rad, most_rad))


def test_a_hand_facing_the_camera_is_found_where_it_is():
    for where in [(0.0, 0.0, 0.6), (0.2, -0.1, 0.5), (-0.25, 0.2, 0.9)]:
        image, world = webcam_frame(where)
        assert hand_position(image, world, 4 / 3) == pytest.approx(where, abs=1e-9)


def test_the_directions_are_the_operators():
    """The camera faces the operator: a hand moved to the operator's right, up, or away from the camera
    reads so, though the image's x grows to the operator's left and its y downward."""
    centre = hand_position(*webcam_frame((0.0, 0.0, 0.7)), 4 / 3)
    right = hand_position(*webcam_frame((0.1, 0.0, 0.7)), 4 / 3)
    up = hand_position(*webcam_frame((0.0, 0.1, 0.7)), 4 / 3)
    away = hand_position(*webcam_frame((0.0, 0.0, 0.8)), 4 / 3)
    assert right[0] > centre[0] + 0.09 and up[1] > centre[1] + 0.09 and away[2] > centre[2] + 0.09
    image, _ = webcam_frame((0.1, 0.1, 0.7))
    assert np.mean(image, axis=0)[0] < 0.5 and np.mean(image, axis=0)[1] < 0.5  # left of and above the middle


def test_a_turning_hand_stays_where_it_is():
    """The perspective fit takes the hand's own depth into account: a hand turned by up to 60 degrees reads
    where it is (a one-scale fit, which cannot see that depth, was off by up to 17%)."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        where = (rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.3), rng.uniform(0.45, 1.05))
        aspect = float(rng.choice([4 / 3, 16 / 9]))
        image, world = webcam_frame(where, rotation=turned(rng, math.radians(60)), aspect=aspect)
        found = hand_position(image, world, aspect)
        worst = max(worst, max(abs(a - b) for a, b in zip(found, where)) / where[2])
    assert worst < 1e-9


def test_the_aspect_is_the_images():
    """The same hand in a 16:9 image, read as 16:9, is where it is; read as 4:3 it is not."""
    image, world = webcam_frame((0.1, 0.15, 0.6), aspect=16 / 9)
    assert hand_position(image, world, 16 / 9) == pytest.approx((0.1, 0.15, 0.6), abs=0.01)
    assert hand_position(image, world, 4 / 3) != pytest.approx((0.1, 0.15, 0.6), abs=0.01)


def test_the_cells_hardly_hang_on_the_assumed_field_of_view():
    """Calibrated and read with the same assumed field of view, 55 to 78 degrees (laptop cameras'), a
    reaching, turning hand falls in the cells the default reads in at least 97% of frames."""
    rng = np.random.default_rng(8)
    frames = [
        webcam_frame((rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.3), rng.uniform(0.45, 1.05)), turned(rng, 0.8))
        for _ in range(400)
    ]

    def cells(assumed: float) -> list:
        positions = [hand_position(image, world, 4 / 3, assumed) for image, world in frames]
        box = reach_box(positions)
        return [tuple(cell_of(p[a], box[a]) for a in range(3)) for p in positions]

    default = cells(65.0)
    for fov in (55.0, 78.0):
        agree = np.mean([a == b for a, b in zip(default, cells(fov))])
        assert agree >= 0.97, (fov, agree)
    assert np.mean([a == b for a, b in zip(default, cells(20.0))]) < 0.97  # a telephoto lens is not a webcam


def test_the_world_landmarks_give_the_gesture():
    """The world landmarks (metres, y down) are what the gesture classifier reads: a thumbs-up is one
    wherever the hand is in the picture."""
    for where in [(0.0, 0.0, 0.6), (0.25, 0.2, 1.0)]:
        _, world = webcam_frame(where, pose=THUMBS_UP_HAND)
        assert classify(world) == "thumbs_up"


def test_a_hand_with_no_spread_is_refused():
    image, world = webcam_frame((0.0, 0.0, 0.6))
    with pytest.raises(ValueError):
        hand_position(image, [[0.0, 0.0, 0.0]] * 21, 4 / 3)
    with pytest.raises(ValueError):
        hand_position([[0.5, 0.5, 0.0]] * 21, world, 4 / 3)
    upside_down = [[1.0 - u, 1.0 - v, z] for u, v, z in image]  # the picture turned over: a negative scale
    with pytest.raises(ValueError):
        hand_position(upside_down, world, 4 / 3)


def test_the_reach_box_is_the_reachs_percentiles():
    rng = np.random.default_rng(1)
    positions = np.column_stack([rng.uniform(-0.3, 0.3, 400), rng.uniform(-0.2, 0.4, 400), rng.uniform(0.5, 1.0, 400)])
    box = reach_box(positions)
    expected = np.percentile(positions, [5, 95], axis=0).T
    assert np.allclose(box, expected)
    assert box[0] == pytest.approx((-0.27, 0.27), abs=0.02)  # 5% in from each end of a uniform reach


def test_a_stray_frame_does_not_stretch_the_box():
    rng = np.random.default_rng(2)
    positions = np.column_stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(-0.2, 0.4, 200), rng.uniform(0.5, 1.0, 200)])
    strays = np.vstack([positions, [[5.0, 5.0, 5.0]], [[np.nan, 0.0, 0.6]]])
    assert np.allclose(reach_box(strays), reach_box(positions), atol=0.01)


def test_a_calibration_that_cannot_give_a_box_says_why():
    rng = np.random.default_rng(4)
    few = rng.uniform(0.0, 1.0, (MIN_REACH_FRAMES - 1, 3))
    with pytest.raises(CalibrationError, match=f"in {MIN_REACH_FRAMES - 1} frames"):
        reach_box(few)
    flat = np.column_stack([rng.uniform(-0.3, 0.3, 100), rng.uniform(-0.2, 0.4, 100), np.full(100, 0.7)])
    with pytest.raises(CalibrationError, match="moved only 0 cm nearer and farther"):
        reach_box(flat)
    still = np.tile([0.0, 0.1, 0.6], (100, 1)) + rng.normal(0.0, 0.005, (100, 3))  # a hand held still
    with pytest.raises(CalibrationError, match="left and right"):
        reach_box(still)
    with pytest.raises(CalibrationError, match="in 0 frames"):
        reach_box([])
