"""The station's page messages as input events: names, gamepad changes, time stamps, refusals."""

from __future__ import annotations

import pytest

from armcli.events import JoyAxis, JoyButton, KeyDown, KeyUp
from armcli.interfaces import JoystickSettings
from armcli.station.protocol import PageInput, ProtocolError, key_name


def test_browser_key_names_become_armcli_names():
    assert [key_name(k) for k in ("w", "W", "ArrowLeft", "PageDown", " ", "Shift", 5)] == [
        "w",
        "w",
        "left",
        "page_down",
        None,
        None,
        None,
    ]


def test_an_input_is_never_applied_before_it_arrives_nor_far_ahead():
    reader = PageInput()
    assert reader.events({"type": "keydown", "key": "w", "sim_t": 0.5}, now_s=2.0) == [KeyDown(2.0, "w")]
    assert reader.events({"type": "keyup", "key": "w", "sim_t": 99.0}, now_s=2.0) == [KeyUp(3.0, "w")]
    assert reader.events({"type": "keydown", "key": "Shift", "sim_t": 1.0}, now_s=1.0) == []


def test_a_gamepad_sends_only_what_changed_with_the_settings_y_sign():
    reader = PageInput(JoystickSettings(device_y_sign=1))
    first = reader.events({"type": "gamepad", "axes": [0.0, 0.5], "buttons": [True], "sim_t": 1.0}, 1.0)
    assert first == [JoyAxis(1.0, "y", 0.5), JoyButton(1.0, 1, True)]
    assert reader.events({"type": "gamepad", "axes": [0.0, 0.5], "buttons": [True], "sim_t": 1.1}, 1.1) == []
    assert reader.events({"type": "gamepad", "axes": [2.0, 0.5], "buttons": [False], "sim_t": 1.2}, 1.2) == [
        JoyAxis(1.2, "x", 1.0),
        JoyButton(1.2, 1, False),
    ]


@pytest.mark.parametrize(
    "message",
    [
        [1, 2],
        {"type": "telepathy", "sim_t": 1.0},
        {"type": "keydown", "key": "w"},
        {"type": "keydown", "key": "w", "sim_t": float("nan")},
        {"type": "keydown", "key": "w", "sim_t": True},
        {"type": "gamepad", "axes": [0.1], "buttons": [], "sim_t": 1.0},
        {"type": "gamepad", "axes": [0.1, "x"], "buttons": [], "sim_t": 1.0},
        {"type": "hand", "x": 0.0, "y": 0.0, "z": 99.0, "sim_t": 1.0},
    ],
)
def test_a_message_that_is_not_the_stations_is_refused(message):
    with pytest.raises(ProtocolError):
        PageInput().events(message, now_s=1.0)
