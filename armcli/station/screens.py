"""The screens the station's page shows before a depth block: the webcam's reach calibration and the speech
enrollment. Each sends the page what to show and reads what it sends back from the station's inbox; how a
screen ends when the page goes away, armcli is stopped or the page cannot open its device is one rule
(:func:`next_message`).
"""

from __future__ import annotations

import queue
import time
from typing import Any

import numpy as np

from armcli.errors import DeviceError
from armcli.station.protocol import ProtocolError, hand_frame_events, message_type

#: The page's messages that say it could not open a device, and the device.
DEVICE_FAILED = {"webcam_failed": "a webcam", "microphone_failed": "a microphone"}


class PageEnded(Exception):
    """The page went away, or a signal stopped armcli, before the screen was done."""


def next_message(station, timeout: float | None = None) -> dict | None:
    """The page's next message (None when none came within ``timeout`` s). PageEnded when the page went
    away or armcli was stopped; a DeviceError when the page could not open its camera or microphone."""
    try:
        _, message = station.inbox.get(timeout=timeout)
    except queue.Empty:
        return None
    kind = message_type(message)
    if kind in ("gone", "stopped"):
        raise PageEnded
    if kind in DEVICE_FAILED:
        raise DeviceError(
            f"the participant's page could not open {DEVICE_FAILED[kind]}: {str(message.get('why'))[:200]}"
        )
    return message


def wait_for_space(station) -> None:
    """Drop the page's messages until it sends Space (see :func:`next_message` for how it ends otherwise: a
    camera that could not be opened before Space is said at once, not dropped)."""
    while message_type(next_message(station)) != "space":
        pass


def calibrate_reach(station) -> dict | None:
    """The webcam's input box from the participant's own reach: the page shows the camera's picture and asks
    for Space, then for the station's ``reach_seconds`` the participant moves the hand through all the space
    they can comfortably reach; the box is :func:`armcli.vision.webcam.reach_box` of the hand's positions. A
    calibration that cannot give a box says why on the page and asks again. Returns the box (``x_range_m``,
    ``y_range_m``, ``z_range_m``, ``frames``, ``seconds``), or None if the page went away or a signal stopped
    armcli; a DeviceError if the page could not open a camera."""
    from armcli.vision.webcam import CalibrationError, reach_box

    station.wait_for_page()
    wall_s = station.reach_seconds / station.speed
    station.send({"type": "calibration", "seconds": wall_s})
    try:
        while True:
            wait_for_space(station)
            station.send({"type": "calibrating", "seconds": wall_s})
            positions = _hand_positions_for(station, wall_s)
            try:
                box = reach_box(positions)
            except CalibrationError as why:
                station.send({"type": "calibration_problem", "why": str(why)})
                continue
            station.send({"type": "calibration_done"})
            ranges = {name: list(span) for name, span in zip(("x_range_m", "y_range_m", "z_range_m"), box)}
            return {**ranges, "frames": len(positions), "seconds": station.reach_seconds}
    except PageEnded:
        return None


def _hand_positions_for(station, wall_s: float) -> list:
    """The hand's positions in the webcam frames that arrive in the next ``wall_s`` s."""
    end = time.monotonic() + wall_s
    positions: list = []
    while (left := end - time.monotonic()) > 0:
        message = next_message(station, timeout=left)
        if message is None:
            break
        if message_type(message) == "hand_frame":
            try:
                hand = hand_frame_events(message, 0.0)[0]
            except ProtocolError:
                continue  # a frame no camera gives: not part of the reach
            positions.append((hand.x, hand.y, hand.z))
    return positions


def enroll_speech(station) -> Any:
    """The enrollment screen: the page shows each of :data:`~armcli.speech.enrollment.ENROLLMENT_PROMPTS` in
    turn and streams its microphone; when the recogniser's endpointer has cut an utterance, the page asks the
    participant to confirm it (Space) or to say it again (Backspace). Returns the
    :class:`~armcli.speech.enrollment.Enrollment` (the screen's audio and the confirmed prompts), None if the
    page went away or armcli was stopped; a DeviceError if the page could not open a microphone."""
    from armcli.speech.enrollment import ENROLLMENT_PROMPTS, Enrollment
    from armcli.speech.recognizer import UtteranceCutter

    station.wait_for_page()
    station.send({"type": "enrollment", "prompts": len(ENROLLMENT_PROMPTS)})
    cutter, chunks = UtteranceCutter(), []
    enrollment = Enrollment(np.zeros(0, np.int16))
    heard = None  # the utterance said for the prompt shown, until it is confirmed
    shown = None
    try:
        wait_for_space(station)
        while len(enrollment.prompts) < len(ENROLLMENT_PROMPTS):
            done = len(enrollment.prompts)
            word = ENROLLMENT_PROMPTS[done]
            if shown != (done, heard is None):
                shown = (done, heard is None)
                screen = "say" if heard is None else "heard_you"
                station.send({"type": screen, "word": word, "n": done + 1, "of": len(ENROLLMENT_PROMPTS)})
            message = next_message(station) or {}  # with no timeout there is always one
            kind = message_type(message)
            if kind == "audio":
                samples = np.frombuffer(message["pcm"], np.int16)
                chunks.append(samples)
                cut = cutter.feed(samples)
                heard = heard if heard is not None or not cut else cut[0]  # the first utterance after the prompt
            elif kind == "space" and heard is not None:
                enrollment.prompts.append({"say": word, "start_s": heard.start_s, "end_s": heard.end_s})
                enrollment.samples.append(heard.samples)
                heard = None
            elif kind == "keydown" and message.get("key") == "Backspace":
                heard = None  # say it again: the next utterance is the one
    except PageEnded:
        return None
    station.send({"type": "microphone_off"})
    station.send({"type": "enrollment_done"})
    enrollment.audio = np.concatenate(chunks) if chunks else enrollment.audio
    return enrollment
