"""A live joystick through pygame (SDL 2): its axes and buttons become joystick input events.

Default layout: a Logitech Extreme 3D Pro, whose stick reports axis 0 (x, +1 right) and axis 1 (y, -1 pushed
forward, so armcli flips it to +1 forward), and whose buttons labelled 1-4 are indices 0-3; all of it is
configurable. pygame is the optional ``joystick`` extra; without it a one-line hint. SDL is told to deliver
joystick events without a focused window (``SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS=1``) and to need no display
(``SDL_VIDEODRIVER=dummy`` unless one is set), so it runs in a terminal and headless.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from armcli.devices.base import LiveDevice
from armcli.errors import DeviceError
from armcli.events import JoyAxis, JoyButton


@dataclass(frozen=True)
class StickLayout:
    """Which device axis and button is which: ``axes`` maps armcli's ``x``/``y`` to (index, sign)."""

    axes: dict = field(default_factory=lambda: {"x": (0, 1.0), "y": (1, -1.0)})
    buttons: dict = field(default_factory=lambda: {1: 0, 2: 1, 3: 2, 4: 3})
    resolution: float = 0.004  # axis changes smaller than this are not reported (sensor noise)


def _pygame():
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError:
        raise DeviceError("a live joystick needs pygame: pip install 'armcli[joystick]'") from None
    return pygame


def layout_from_settings(settings) -> StickLayout:
    """The device layout a joystick settings file gives (see ``data/interfaces/joystick.toml``): the Y axis
    is multiplied by ``device_y_sign`` so that pushed forward is +1."""
    return StickLayout(
        axes={"x": (settings.device_axis_x, 1.0), "y": (settings.device_axis_y, float(settings.device_y_sign))},
        buttons={i + 1: b for i, b in enumerate(settings.device_buttons)},
    )


class JoystickSource(LiveDevice):
    """A live event source: the stick's axes and buttons, stamped with simulation time, on change."""

    def __init__(self, index: int = 0, layout: StickLayout | None = None) -> None:
        pg = self.pg = _pygame()
        pg.display.init()
        pg.joystick.init()
        pg.event.pump()
        if pg.joystick.get_count() <= index:
            raise DeviceError(f"no joystick {index} connected ({pg.joystick.get_count()} found)")
        self.stick = pg.joystick.Joystick(index)
        self.stick.init()
        self.instance = self.stick.get_instance_id()
        self.layout = layout or StickLayout()
        self.axes = {name: 0.0 for name in self.layout.axes}
        self.buttons = {label: False for label in self.layout.buttons}
        self.lost_at: float | None = None

    def events_until(self, t: float, observation=None) -> list:
        pg = self.pg
        for event in pg.event.get():
            if event.type == pg.JOYDEVICEREMOVED and getattr(event, "instance_id", None) == self.instance:
                self.lost_at = t
        if self.lost_at is not None:
            return []
        events = []
        for name, (axis, sign) in self.layout.axes.items():
            value = max(-1.0, min(1.0, sign * self.stick.get_axis(axis)))
            if abs(value - self.axes[name]) >= self.layout.resolution:
                self.axes[name] = value
                events.append(JoyAxis(t, name, round(value, 4)))
        for label, index in self.layout.buttons.items():
            pressed = bool(self.stick.get_button(index))
            if pressed != self.buttons[label]:
                self.buttons[label] = pressed
                events.append(JoyButton(t, label, pressed))
        return events
