"""Each interface's mapping from input events to per-tick commands."""

from __future__ import annotations

import math

import pytest

from armcli.errors import ArmcliError
from armcli.events import Gesture, HandSample, JoyAxis, JoyButton, KeyDown, KeyUp, Speech
from armcli.interfaces import DepthSettings, KeyboardSettings, make_interface, view_axes
from armcli.interfaces.depth import cell_centre, cell_of

DT = 1.0 / 60.0


def test_keyboard_held_keys_step_the_ball_once_per_frame():
    kb = make_interface("keyboard")
    s = kb.settings.step_m
    assert kb.tick(DT, 0.0).ball_step_m == (0.0, 0.0, 0.0)
    kb.handle(KeyDown(0.0, "w"))
    assert kb.tick(DT, 0.0).ball_step_m == (0.0, s, 0.0)
    kb.handle(KeyDown(0.01, "w"))  # auto-repeat: still one step a frame
    assert kb.tick(DT, 0.0).ball_step_m == (0.0, s, 0.0)
    kb.handle(KeyUp(0.02, "w"))
    assert kb.tick(DT, 0.0).ball_step_m == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("key", "expected"), [("d", (0, 0, 1)), ("a", (0, 0, -1)), ("x", (1, 0, 0)), ("z", (-1, 0, 0)), ("s", (0, -1, 0))]
)
def test_keyboard_directions_in_the_default_view(key, expected):
    kb = make_interface("keyboard")
    kb.handle(KeyDown(0.0, key))
    step = kb.tick(DT, 0.0).ball_step_m
    assert step == pytest.approx(tuple(kb.settings.step_m * e for e in expected))


def test_keyboard_left_right_follow_the_camera():
    kb = make_interface("keyboard")
    kb.handle(KeyDown(0.0, "left"))  # turn the camera
    for _ in range(30):
        kb.tick(DT, 0.0)
    kb.handle(KeyUp(0.5, "left"))
    assert kb.camera.yaw_rad == pytest.approx(30 * DT * kb.settings.camera_yaw_rate_rad_s)
    kb.handle(KeyDown(0.6, "d"))
    step = kb.tick(DT, 0.0).ball_step_m
    _, right = view_axes(kb.camera.yaw_rad)
    assert step == pytest.approx(tuple(kb.settings.step_m * r for r in right))


def test_keyboard_camera_zoom_and_tilt_are_bounded():
    kb = make_interface("keyboard")
    kb.handle(KeyDown(0.0, "page_up"))
    kb.handle(KeyDown(0.0, "up"))
    for _ in range(600):
        kb.tick(DT, 0.0)
    assert kb.camera.distance_m == 0.5 and kb.camera.pitch_rad == pytest.approx(math.pi / 2 - 0.05)


def test_keyboard_pick_and_drop_are_edge_triggered():
    kb = make_interface("keyboard")
    kb.handle(KeyDown(0.0, "e"))
    assert kb.tick(DT, 0.0).grip == "pick"
    kb.handle(KeyDown(0.01, "e"))  # held / repeated
    assert kb.tick(DT, 0.0).grip is None
    kb.handle(KeyUp(0.02, "e"))
    kb.handle(KeyDown(0.03, "q"))
    assert kb.tick(DT, 0.0).grip == "drop"


def test_keyboard_map_is_configurable():
    keys = dict(KeyboardSettings().keys, left="d", right="a")
    kb = make_interface("keyboard", KeyboardSettings(keys=keys))
    kb.handle(KeyDown(0.0, "a"))
    assert kb.tick(DT, 0.0).ball_step_m[2] > 0  # now "a" is right


def test_joystick_axes_buttons_and_dead_zone():
    js = make_interface("joystick")
    st = js.settings
    js.handle(JoyAxis(0.0, "x", 0.05))
    assert js.tick(DT, 0.0).joint_rates_rad_s == (0.0, 0.0, 0.0, 0.0)
    js.handle(JoyAxis(0.0, "x", 1.0))
    js.handle(JoyAxis(0.0, "y", 1.0))  # forward closes the arm: the selected joint turns down
    assert js.tick(DT, 0.0).joint_rates_rad_s == (st.yaw_rate_rad_s, -st.joint_rate_rad_s, 0.0, 0.0)
    js.handle(JoyButton(0.1, 3, True))
    assert js.tick(DT, 0.0).joint_rates_rad_s == (st.yaw_rate_rad_s, 0.0, 0.0, -st.joint_rate_rad_s)
    js.handle(JoyAxis(0.2, "y", -0.55))
    half = (0.55 - st.dead_zone) / (1 - st.dead_zone)
    assert js.tick(DT, 0.0).joint_rates_rad_s[3] == pytest.approx(st.joint_rate_rad_s * half)
    js.handle(JoyButton(0.3, 4, True))
    assert js.tick(DT, 0.0).grip == "toggle"
    js.handle(JoyButton(0.4, 4, False))
    assert js.tick(DT, 0.0).grip is None


def test_depth_cells_and_combinations():
    d = DepthSettings()
    assert [cell_of(v, d.x_range_m) for v in (-0.29, 0.0, 0.29, -5.0, 5.0)] == [-1, 0, 1, -1, 1]
    assert cell_of(cell_centre(1, d.y_range_m), d.y_range_m) == 1
    dep = make_interface("depth")
    s = dep.settings.step_m
    centre = [cell_centre(0, r) for r in (d.x_range_m, d.y_range_m, d.z_range_m)]
    dep.handle(HandSample(0.0, *centre))
    assert dep.tick(DT, 0.0).ball_step_m == (0.0, 0.0, 0.0)
    # Right and up and pushed toward the camera (far) at once: a diagonal step.
    dep.handle(HandSample(0.1, cell_centre(1, d.x_range_m), cell_centre(1, d.y_range_m), cell_centre(-1, d.z_range_m)))
    assert dep.tick(DT, 0.1).ball_step_m == pytest.approx((s, s, s))
    # The hand lost for longer than the timeout: stop.
    assert dep.tick(DT, 0.1 + d.hand_timeout_s + 0.01).ball_step_m == (0.0, 0.0, 0.0)


def test_depth_speech_and_gestures_work_the_gripper():
    dep = make_interface("depth")
    dep.handle(Speech(0.0, "Pick"))
    assert dep.tick(DT, 0.0).grip == "pick"
    dep.handle(Speech(0.1, "kick"))  # not a command
    assert dep.tick(DT, 0.1).grip is None
    dep.handle(Gesture(0.2, "thumbs_down"))
    assert dep.tick(DT, 0.2).grip == "drop"
    dep.handle(Gesture(0.3, "open_hand"))
    assert dep.tick(DT, 0.3).grip is None


def test_unknown_interface():
    with pytest.raises(ArmcliError, match="unknown interface"):
        make_interface("mouse")
