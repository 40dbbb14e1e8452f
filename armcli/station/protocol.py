"""What the station's page sends, turned into armcli's input events (pure: no server, no clock).

The page sends one JSON object per input: a key's ``keydown``/``keyup`` (its ``key`` as the browser names
it; auto-repeats are dropped by the page), a gamepad's state (``axes`` and ``buttons``, as the Gamepad API
gives them), a hand position (``hand``: x, y, z in the camera frame, m), or a screen action (``space``,
``escape``). Each input carries ``sim_t``: the simulation time at which it happened, which the page
estimates from the last state it was sent and the event's own time stamp, so that a key held for 0.4 s
is held for 0.4 s of simulation whatever the network's delay.

Examples
--------
>>> from armcli.interfaces import JoystickSettings
>>> reader = PageInput(JoystickSettings())
>>> reader.events({"type": "keydown", "key": "ArrowUp", "sim_t": 1.0}, now_s=1.0)
[KeyDown(t=1.0, key='up')]
>>> reader.events({"type": "gamepad", "axes": [0.5, -1.0], "buttons": [False, True, False, False], "sim_t": 2.0},
...               now_s=2.0)
[JoyAxis(t=2.0, axis='x', value=0.5), JoyAxis(t=2.0, axis='y', value=1.0), JoyButton(t=2.0, button=2, pressed=True)]
"""

from __future__ import annotations

import math
from typing import Any

from armcli.errors import ArmcliError
from armcli.events import HandSample, JoyAxis, JoyButton, KeyDown, KeyUp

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


def _time(message: dict, now_s: float) -> float:
    """When the input happened, in simulation time: the page's estimate, never before ``now_s`` (an input
    cannot be applied in the past) nor later than a second ahead (a page whose clock ran away)."""
    stamp = message.get("sim_t")
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or not math.isfinite(stamp):
        raise ProtocolError(f"an input needs a finite sim_t, got {stamp!r}")
    return min(max(float(stamp), now_s), now_s + 1.0)


class PageInput:
    """Turns the page's messages into input events for one interface's settings (the gamepad's Y axis sign
    and button map come from the joystick settings)."""

    def __init__(self, settings: Any = None) -> None:
        self.y_sign = getattr(settings, "device_y_sign", -1)  # multiplies the Y axis: pushed forward is +1
        self.buttons: list[bool] = [False] * 4
        self.axes = [0.0, 0.0]

    def events(self, message: Any, now_s: float) -> list:
        """The input events of one message (``now_s``: the simulation's time when it arrived)."""
        if not isinstance(message, dict):
            raise ProtocolError("a message must be a JSON object")
        kind = message.get("type")
        if kind in ("keydown", "keyup"):
            name = key_name(message.get("key"))
            if name is None:
                return []
            return [(KeyDown if kind == "keydown" else KeyUp)(_time(message, now_s), name)]
        if kind == "gamepad":
            return self._gamepad(message, _time(message, now_s))
        if kind == "hand":
            t = _time(message, now_s)
            values: list[Any] = [message.get(a) for a in ("x", "y", "z")]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= 10 for v in values):
                raise ProtocolError("a hand position needs x, y and z within 10 m of the camera")
            x, y, z = (float(v) for v in values)
            return [HandSample(t, x, y, z)]
        raise ProtocolError(f"unknown message type {kind!r}")

    def _gamepad(self, message: dict, t: float) -> list:
        axes, buttons = message.get("axes"), message.get("buttons")
        if not isinstance(axes, list) or len(axes) < 2 or not isinstance(buttons, list):
            raise ProtocolError("a gamepad state needs two or more axes and a list of buttons")
        out: list = []
        for index, (axis, value) in enumerate(zip(("x", "y"), axes[:2])):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ProtocolError(f"gamepad axis {index} must be a finite number")
            deflection = max(-1.0, min(1.0, float(value))) * (1.0 if axis == "x" else float(self.y_sign))
            if deflection != self.axes[index]:
                self.axes[index] = deflection
                out.append(JoyAxis(t, axis, deflection))
        for index in range(4):
            pressed = bool(buttons[index]) if index < len(buttons) else False
            if pressed != self.buttons[index]:
                self.buttons[index] = pressed
                out.append(JoyButton(t, index + 1, pressed))
        return out
