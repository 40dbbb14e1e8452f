"""Joystick + FK: the X axis turns the base, the Y axis turns the selected joint; buttons 1-3 select the
joint, button 4 toggles pick/drop. Axis values are in [-1, 1]; Y = +1 is the stick pushed forward, and
pushing forward closes the arm (the selected joint's angle decreases, bending it down)."""

from __future__ import annotations

from dataclasses import dataclass

from armcli.events import JoyAxis, JoyButton
from armcli.interfaces.command import Command
from armcli.interfaces.setting import fraction, indices, one_of, positive, whole


@dataclass(frozen=True)
class JoystickSettings:
    """Settings of the joystick interface.

    Attributes
    ----------
    dead_zone : float
        Axis deflection below which nothing moves (fraction of full scale).
    yaw_rate_rad_s : float
        Base speed at full X deflection, rad/s.
    joint_rate_rad_s : float
        Selected joint's speed at full Y deflection, rad/s.
    device_axis_x, device_axis_y : int
        A live stick's axis indices for X and Y (Extreme 3D Pro: 0 and 1).
    device_y_sign : int
        +1 if the device's Y axis is positive pushed forward, -1 if negative (most sticks, the 3D Pro too).
    device_buttons : tuple of 4 int
        The device's button indices for armcli's buttons 1-4 (Extreme 3D Pro: 0-3, labelled 1-4).
    """

    dead_zone: float = fraction(0.1)
    yaw_rate_rad_s: float = positive(0.8)
    joint_rate_rad_s: float = positive(0.8)
    device_axis_x: int = whole(0, low=0)
    device_axis_y: int = whole(1, low=0)
    device_y_sign: int = one_of(-1, (1, -1))
    device_buttons: tuple = indices((0, 1, 2, 3))


class JoystickInterface:
    """Stick deflection -> joint rates; buttons -> joint selection and grip toggle."""

    kind = "fk"
    camera = None

    def __init__(self, settings: JoystickSettings) -> None:
        self.settings = settings
        self.axes = {"x": 0.0, "y": 0.0}
        self.selected = 1
        self._grip: str | None = None

    def handle(self, event) -> None:
        if isinstance(event, JoyAxis):
            if event.axis in self.axes:
                self.axes[event.axis] = max(-1.0, min(1.0, event.value))
        elif isinstance(event, JoyButton) and event.pressed:
            if event.button in (1, 2, 3):
                self.selected = event.button
            elif event.button == 4:
                self._grip = "toggle"

    def _shaped(self, value: float) -> float:
        dz = self.settings.dead_zone
        if abs(value) <= dz:
            return 0.0
        return (abs(value) - dz) / (1.0 - dz) * (1.0 if value > 0 else -1.0)

    def tick(self, dt_s: float, now_s: float) -> Command:
        st = self.settings
        pitch = [0.0, 0.0, 0.0]
        pitch[self.selected - 1] = -st.joint_rate_rad_s * self._shaped(self.axes["y"])
        grip, self._grip = self._grip, None
        yaw = st.yaw_rate_rad_s * self._shaped(self.axes["x"])
        return Command(joint_rates_rad_s=(yaw, pitch[0], pitch[1], pitch[2]), grip=grip)
