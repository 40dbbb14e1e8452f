"""The station's page messages as input events: names, gamepad changes, time stamps, refusals."""

from __future__ import annotations

import pytest

from armcli.events import JoyAxis, JoyButton, KeyDown, KeyUp
from armcli.interfaces import JoystickSettings
from armcli.station.protocol import PageClock, PageInput, ProtocolError, key_name, page_ms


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


def test_a_message_is_stamped_as_the_caller_says_and_an_unused_key_gives_nothing():
    reader = PageInput()
    assert reader.events({"type": "keydown", "key": "w", "page_ms": 500.0}, 2.0) == [KeyDown(2.0, "w")]
    assert reader.events({"type": "keyup", "key": "w", "page_ms": 9.0}, 3.0) == [KeyUp(3.0, "w")]
    assert reader.events({"type": "keydown", "key": "Shift", "page_ms": 1.0}, 1.0) == []


def test_the_page_clock_is_the_least_offset_heard():
    clock = PageClock()
    with pytest.raises(ValueError):
        clock.server_s(0.0)  # nothing heard: no guess
    for page, arrived in [(1000.0, 51.030), (1250.0, 51.2502), (1500.0, 51.512)]:  # 30, 0.2, 12 ms on the way
        clock.heard(page, arrived)
    assert clock.server_s(2000.0) == pytest.approx(52.0002)
    clock.heard(3000.0, 53.0)  # a message faster than any before (0 ms): the estimate moves to it
    assert clock.server_s(2000.0) == pytest.approx(52.0)


def test_an_input_needs_a_finite_page_time():
    assert page_ms({"page_ms": 12}) == 12.0
    for bad in ({}, {"page_ms": float("nan")}, {"page_ms": True}, {"page_ms": "1"}):
        with pytest.raises(ProtocolError):
            page_ms(bad)


def test_a_gamepad_sends_only_what_changed_with_the_settings_y_sign():
    reader = PageInput(JoystickSettings(device_y_sign=1))
    first = reader.events({"type": "gamepad", "axes": [0.0, 0.5], "buttons": [True]}, 1.0)
    assert first == [JoyAxis(1.0, "y", 0.5), JoyButton(1.0, 1, True)]
    assert reader.events({"type": "gamepad", "axes": [0.0, 0.5], "buttons": [True]}, 1.1) == []
    assert reader.events({"type": "gamepad", "axes": [2.0, 0.5], "buttons": [False]}, 1.2) == [
        JoyAxis(1.2, "x", 1.0),
        JoyButton(1.2, 1, False),
    ]


@pytest.mark.parametrize(
    "message",
    [
        [1, 2],
        {"type": "telepathy"},
        {"type": "gamepad", "axes": [0.1], "buttons": []},
        {"type": "gamepad", "axes": [0.1, "x"], "buttons": []},
        {"type": "hand", "x": 0.0, "y": 0.0, "z": 99.0},
    ],
)
def test_a_message_that_is_not_the_stations_is_refused(message):
    with pytest.raises(ProtocolError):
        PageInput().events(message, 1.0)


def test_an_audio_chunk_is_a_time_then_16_bit_samples():
    import struct

    from armcli.station.protocol import audio_message

    chunk = audio_message(struct.pack("<d", 1234.5) + b"\x01\x00\xff\xff")
    assert chunk == {"type": "audio", "page_ms": 1234.5, "pcm": b"\x01\x00\xff\xff"}
    one = struct.pack("<d", 1.0)
    for bad in (b"", one, one + b"\x01", struct.pack("<d", float("nan")) + b"\0\0"):
        with pytest.raises(ProtocolError):
            audio_message(bad)


def _frame(where=(0.1, 0.05, 0.7), **changes) -> dict:
    from fixtures import webcam_frame

    image, world = webcam_frame(where)
    return {"type": "hand_frame", "image": image, "world": world, "aspect": 4 / 3, "page_ms": 10.0, **changes}


def test_a_webcam_frame_gives_the_hand_and_its_landmarks():
    from armcli.events import HandLandmarks, HandSample
    from armcli.interfaces import make_interface
    from armcli.interfaces.depth import DepthSettings

    hand, landmarks = PageInput(DepthSettings()).events(_frame(), 1.5)
    assert isinstance(hand, HandSample) and isinstance(landmarks, HandLandmarks)
    assert hand.t == landmarks.t == 1.5
    assert (hand.x, hand.y, hand.z) == pytest.approx((0.1, 0.05, 0.7), abs=1e-9)
    depth = make_interface("depth")
    depth.handle(hand)
    depth.handle(landmarks)
    assert depth.cell == (0, 0, 0) and depth.last_gesture == "open_hand"  # the model hand is an open one


@pytest.mark.parametrize(
    "changes",
    [
        {"aspect": 0},
        {"aspect": True},
        {"aspect": float("nan")},
        {"image": [[0.5, 0.5, 0.0]] * 20},
        {"world": [[0.0, 0.0]] * 21},
        {"image": [[float("inf"), 0.5, 0.0]] * 21},
        {"world": [[0.0, 0.0, 0.0]] * 21},  # a hand with no size
        {"image": None},
    ],
)
def test_a_webcam_frame_no_camera_gives_is_refused(changes):
    with pytest.raises(ProtocolError):
        PageInput().events(_frame(**changes), 1.0)
