"""Keyboard + IK: held keys move the target ball one step per frame; the arm follows by IK.

Key map (configurable; defaults in ``data/interfaces/keyboard.toml``): W/S up/down, A/D left/right, Z/X
near/far, E pick, Q drop; arrow keys turn and tilt the camera, PageUp/PageDown zoom it. Left and right
follow the standard game convention, A = left and D = right, relative to the camera's view, so the ball
moves the way it looks on screen; the camera pose is part of the state and goes into the session log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from armcli.events import KeyDown, KeyUp
from armcli.interfaces.command import Command, view_axes
from armcli.interfaces.setting import key_map, positive

DEFAULT_KEYS = {
    "up": "w",
    "down": "s",
    "left": "a",
    "right": "d",
    "near": "z",
    "far": "x",
    "pick": "e",
    "drop": "q",
    "camera_left": "left",
    "camera_right": "right",
    "camera_up": "up",
    "camera_down": "down",
    "zoom_in": "page_up",
    "zoom_out": "page_down",
}

CAMERA_ACTIONS = frozenset({"camera_left", "camera_right", "camera_up", "camera_down", "zoom_in", "zoom_out"})


@dataclass(frozen=True)
class KeyboardSettings:
    """Settings of the keyboard interface.

    Attributes
    ----------
    keys : dict
        Action -> key name (``w``, ``page_up``, ``left`` ...).
    step_m : float
        Ball step per frame per held movement key, m.
    camera_yaw_rate_rad_s, camera_pitch_rate_rad_s, zoom_rate_m_s : float
        How fast held camera keys turn, tilt and zoom the view.
    """

    keys: dict = key_map(DEFAULT_KEYS)
    step_m: float = positive(0.004)
    camera_yaw_rate_rad_s: float = positive(1.2)
    camera_pitch_rate_rad_s: float = positive(0.8)
    zoom_rate_m_s: float = positive(1.0)


@dataclass
class CameraPose:
    """Orbit camera round the base: yaw (as the base yaw), pitch down from horizontal (rad), distance (m)."""

    yaw_rad: float = 0.0
    pitch_rad: float = 0.5
    distance_m: float = 2.0


class KeyboardInterface:
    """Held keys -> ball steps and camera moves; edge-triggered pick and drop keys."""

    kind = "ik"
    camera: CameraPose

    def __init__(self, settings: KeyboardSettings) -> None:
        self.settings = settings
        self.action_of = {key: action for action, key in settings.keys.items()}
        self.held: set[str] = set()
        self.camera = CameraPose()
        self._grip: str | None = None

    def handle(self, event) -> None:
        """Take one input event. A repeated key-down for a held key (auto-repeat) changes nothing."""
        if isinstance(event, KeyDown):
            action = self.action_of.get(event.key)
            if action is None or action in self.held:
                return
            if action in ("pick", "drop"):
                self._grip = action
            self.held.add(action)
        elif isinstance(event, KeyUp):
            action = self.action_of.get(event.key)
            self.held.discard(action)

    def tick(self, dt_s: float, now_s: float) -> Command:
        """The command for one frame of ``dt_s`` seconds (held keys need no clock: ``now_s`` is unused)."""
        held = self.held
        if held & CAMERA_ACTIONS:
            self._move_camera(dt_s)
        right = ("right" in held) - ("left" in held)
        up = ("up" in held) - ("down" in held)
        far = ("far" in held) - ("near" in held)
        grip, self._grip = self._grip, None
        if not (right or up or far):
            return Command(grip=grip)
        forward, side = view_axes(self.camera.yaw_rad)
        s = self.settings.step_m
        step = (s * (far * forward[0] + right * side[0]), s * up, s * (far * forward[2] + right * side[2]))
        return Command(ball_step_m=step, grip=grip)

    def _move_camera(self, dt_s: float) -> None:
        held, cam, st = self.held, self.camera, self.settings
        cam.yaw_rad += st.camera_yaw_rate_rad_s * dt_s * (("camera_left" in held) - ("camera_right" in held))
        cam.pitch_rad = min(
            max(
                cam.pitch_rad + st.camera_pitch_rate_rad_s * dt_s * (("camera_up" in held) - ("camera_down" in held)),
                -0.2,
            ),
            math.pi / 2 - 0.05,
        )
        cam.distance_m = min(
            max(cam.distance_m + st.zoom_rate_m_s * dt_s * (("zoom_out" in held) - ("zoom_in" in held)), 0.5), 6.0
        )
