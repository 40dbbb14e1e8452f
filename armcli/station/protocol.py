"""What the station's page sends, turned into armcli's input events (pure: no server, no clock).

The page sends one JSON object per input: a key's ``keydown``/``keyup`` (its ``key`` as the browser names
it; auto-repeats are dropped by the page), a gamepad's state (``axes`` and ``buttons``, as the Gamepad API
gives them), a hand position (``hand``: x, y, z in the camera frame, m), a hand's gesture (``gesture``:
one of :data:`~armcli.vision.gestures.GESTURES`), a webcam frame's hand (``hand_frame``: MediaPipe Hands'
21 landmarks in the image and in metres, and the image's aspect; armcli makes the hand's position and its
landmarks for the gesture classifier of them, :mod:`armcli.vision.webcam`), or a screen action (``space``,
``escape``). Each input
carries ``page_ms``: when it happened on the page's own clock (the event's ``timeStamp``, the gamepad's
``timestamp``, a camera frame's capture time; ``performance.now()`` time, ms). :class:`PageClock` turns
that into the server's clock, from the messages' arrival times alone, so a key held for 0.4 s is held for
0.4 s of simulation whatever the network's or the page's delay.

Examples
--------
>>> from armcli.interfaces import JoystickSettings
>>> reader = PageInput(JoystickSettings())
>>> reader.events({"type": "keydown", "key": "ArrowUp", "page_ms": 1000.0}, 1.0)
[KeyDown(t=1.0, key='up')]
>>> reader.events({"type": "gamepad", "axes": [0.5, -1.0], "buttons": [False, True, False, False],
...                "page_ms": 2000.0}, 2.0)
[JoyAxis(t=2.0, axis='x', value=0.5), JoyAxis(t=2.0, axis='y', value=1.0), JoyButton(t=2.0, button=2, pressed=True)]
>>> clock = PageClock()
>>> clock.heard(page_ms=5000.0, arrived_s=105.0004)  # the page's clock runs 100 s behind, plus the wire
>>> clock.heard(page_ms=5250.0, arrived_s=105.2502)
>>> round(clock.server_s(5100.0), 4)
105.1002
"""

from __future__ import annotations

import math
from typing import Any

from armcli.errors import ArmcliError
from armcli.events import Gesture, HandLandmarks, HandSample, JoyAxis, JoyButton, KeyDown, KeyUp

#: Browser key names (``KeyboardEvent.key``) of the named keys armcli's interfaces use.
BROWSER_KEYS = {
    "ArrowUp": "up",
    "ArrowDown": "down",
    "ArrowLeft": "left",
    "ArrowRight": "right",
    "PageUp": "page_up",
    "PageDown": "page_down",
}
#: The screen actions the page may send.
ACTIONS = ("space", "escape", "ready")
#: How long after its time a tick is computed by default, ms (the station's ``input_lag_ms``). Every frame the
#: participant sees is that much later, so it is kept small: a page drawn by a GPU gets its inputs to armcli
#: in a few ms; one drawn in software at 640x400 took 10 ms (median) and 34 ms (p99) in
#: ``benchmarks/bench_station``, 4 of 98 inputs later than 25 ms. A late input is applied at the next tick,
#: and the recording keeps when it happened, so nothing is lost; a lab whose timing shows late inputs raises it.
DEFAULT_INPUT_LAG_MS = 25.0
#: The most a message may hold, in characters: an input is a few dozen.
MAX_MESSAGE = 4096


class ProtocolError(ArmcliError):
    """A message from the page that is not one of the station's (the connection is closed)."""


def key_name(key: Any) -> str | None:
    """armcli's name of a browser key (one printable character, lower-cased, or a named key), or None for
    a key armcli does not use."""
    if not isinstance(key, str):
        return None
    if key in BROWSER_KEYS:
        return BROWSER_KEYS[key]
    return key.lower() if len(key) == 1 and key.isprintable() and key != " " else None


def message_type(message: Any) -> str | None:
    """A message's ``type`` (None for anything that is not a JSON object)."""
    return message.get("type") if isinstance(message, dict) else None


def audio_message(data: bytes) -> dict:
    """A binary message from the page: its microphone's next chunk, a little-endian float64 ``page_ms`` (when
    the chunk ended, on the page's clock) then 16 kHz int16 mono samples. ProtocolError if it is not one."""
    import struct

    if len(data) < 10 or (len(data) - 8) % 2:
        raise ProtocolError(f"an audio chunk is 8 bytes of time then 16-bit samples, got {len(data)} bytes")
    (stamp,) = struct.unpack("<d", data[:8])
    if not math.isfinite(stamp) or stamp < 0:
        raise ProtocolError(f"an audio chunk needs a finite page_ms, got {stamp!r}")
    return {"type": "audio", "page_ms": stamp, "pcm": bytes(data[8:])}


def page_ms(message: dict) -> float:
    """When an input happened on the page's clock (``page_ms``, ms), checked finite."""
    stamp = message.get("page_ms")
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or not math.isfinite(stamp):
        raise ProtocolError(f"an input needs a finite page_ms, got {stamp!r}")
    return float(stamp)


def _landmarks(value: Any, what: str) -> list[tuple[float, float, float]]:
    """21 (x, y, z) landmarks of a hand_frame message, each a finite number within 10 (ProtocolError if not)."""
    if not (isinstance(value, list) and len(value) == 21):
        raise ProtocolError(f"a hand frame's {what} landmarks are 21 points")
    points = []
    for point in value:
        if not (
            isinstance(point, list)
            and len(point) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= 10 for v in point)
        ):
            raise ProtocolError(f"a hand frame's {what} landmarks are 21 points of 3 finite numbers within 10")
        points.append((float(point[0]), float(point[1]), float(point[2])))
    return points


def hand_frame_events(message: dict, t: float) -> list:
    """A webcam frame's hand (``image`` and ``world`` landmarks, the image's ``aspect``): the hand's
    position (:func:`armcli.vision.webcam.hand_position`) and its world landmarks for the gesture
    classifier, both at ``t``. ProtocolError for a frame no camera gives.

    Examples
    --------
    >>> world = [[0.01 * (i % 5) - 0.02, 0.01 * (i // 5) - 0.02, 0.0] for i in range(21)]
    >>> image = [[0.6 + 1.2 * x, 0.4 + 1.6 * y, 0.0] for x, y, _ in world]
    >>> hand, landmarks = hand_frame_events({"image": image, "world": world, "aspect": 4 / 3}, 2.0)
    >>> [round(v, 3) for v in hand[1:]], landmarks.type  # right of the image's centre: the operator's left
    ([-0.081, 0.068, 0.654], 'hand_landmarks')
    """
    from armcli.vision.webcam import hand_position  # here: it loads numpy, which the CLI loads late

    aspect = message.get("aspect")
    if isinstance(aspect, bool) or not isinstance(aspect, (int, float)) or not 0.2 <= aspect <= 5.0:
        raise ProtocolError(f"a hand frame needs the image's aspect (width / height, 0.2-5), got {aspect!r}")
    image, world = _landmarks(message.get("image"), "image"), _landmarks(message.get("world"), "world")
    try:
        x, y, z = hand_position(image, world, float(aspect))
    except ValueError as why:
        raise ProtocolError(f"a hand frame with no usable hand: {why}") from None
    if not all(math.isfinite(v) and abs(v) <= 10 for v in (x, y, z)):
        raise ProtocolError("a hand frame that puts the hand more than 10 m from the camera")
    return [HandSample(t, x, y, z), HandLandmarks(t, tuple(world))]


class PageClock:
    """The page's clock (``performance.now()``, ms) on the server's (s), from messages stamped on the page
    and the times they arrived: each arrival minus its stamp is the clocks' offset plus that message's
    delay, so the least of them is the offset plus the least delay (on loopback, well under a
    millisecond). It only gets better with every message, and needs no message of its own.
    """

    def __init__(self) -> None:
        self.offset_s: float | None = None

    def heard(self, page_ms: float, arrived_s: float) -> None:
        """A message stamped ``page_ms`` on the page arrived at ``arrived_s`` on the server's clock."""
        sample = arrived_s - page_ms / 1000.0
        if self.offset_s is None or sample < self.offset_s:
            self.offset_s = sample

    def server_s(self, page_ms: float) -> float:
        """The server's time of a page time (no message heard yet: a ValueError)."""
        if self.offset_s is None:
            raise ValueError("the page's clock is not known before its first message")
        return page_ms / 1000.0 + self.offset_s


class PageInput:
    """Turns the page's messages into input events for one interface's settings: a gamepad's axes and
    buttons are read through the joystick settings' ``device_axis_x``, ``device_axis_y``, ``device_y_sign``
    and ``device_buttons`` (as a pygame stick's are), so a pad mapped by ``armcli map-gamepad`` works the
    same on the page."""

    def __init__(self, settings: Any = None) -> None:
        self.axis_x = getattr(settings, "device_axis_x", 0)
        self.axis_y = getattr(settings, "device_axis_y", 1)
        self.y_sign = getattr(settings, "device_y_sign", -1)  # multiplies the Y axis: pushed forward is +1
        self.device_buttons = tuple(getattr(settings, "device_buttons", (0, 1, 2, 3)))
        self.buttons: list[bool] = [False] * 4
        self.axes = [0.0, 0.0]

    def events(self, message: Any, t: float) -> list:
        """The input events of one message, stamped ``t`` (the caller's simulation time of the message:
        :meth:`PageSource.events_until <armcli.station.server.PageSource.events_until>` gives it from
        ``page_ms``). A message of an unknown type, or with values no device gives, raises
        :class:`ProtocolError`."""
        if not isinstance(message, dict):
            raise ProtocolError("a message must be a JSON object")
        kind = message.get("type")
        if kind in ("keydown", "keyup"):
            name = key_name(message.get("key"))
            if name is None:
                return []
            return [(KeyDown if kind == "keydown" else KeyUp)(t, name)]
        if kind == "gamepad":
            return self._gamepad(message, t)
        if kind == "hand":
            values: list[Any] = [message.get(a) for a in ("x", "y", "z")]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= 10 for v in values):
                raise ProtocolError("a hand position needs x, y and z within 10 m of the camera")
            x, y, z = (float(v) for v in values)
            return [HandSample(t, x, y, z)]
        if kind == "gesture":
            from armcli.vision.gestures import GESTURES  # here: it loads numpy, which the CLI loads late

            if message.get("name") not in GESTURES:
                raise ProtocolError(f"a gesture is one of {', '.join(GESTURES)}")
            return [Gesture(t, message["name"])]
        if kind == "hand_frame":
            return hand_frame_events(message, t)
        raise ProtocolError(f"unknown message type {kind!r}")

    def _gamepad(self, message: dict, t: float) -> list:
        axes, buttons = message.get("axes"), message.get("buttons")
        if not isinstance(axes, list) or len(axes) <= max(self.axis_x, self.axis_y) or not isinstance(buttons, list):
            raise ProtocolError(
                f"a gamepad state needs axes {self.axis_x} and {self.axis_y} (the settings' X and Y) and its buttons"
            )
        out: list = []
        for slot, (axis, index) in enumerate(zip(("x", "y"), (self.axis_x, self.axis_y))):
            value = axes[index]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ProtocolError(f"gamepad axis {index} must be a finite number")
            deflection = max(-1.0, min(1.0, float(value))) * (1.0 if axis == "x" else float(self.y_sign))
            if deflection != self.axes[slot]:
                self.axes[slot] = deflection
                out.append(JoyAxis(t, axis, deflection))
        for slot, index in enumerate(self.device_buttons):
            pressed = bool(buttons[index]) if index < len(buttons) else False
            if pressed != self.buttons[slot]:
                self.buttons[slot] = pressed
                out.append(JoyButton(t, slot + 1, pressed))
        return out
