"""Depth camera + IK: the hand's cell in a 3x3x3 grid over a calibrated input box moves the ball one step
per frame; the centre cell stops it. Speech ("pick", "drop") and thumbs-up / thumbs-down work the gripper.

Hand positions are in the camera's frame, m: x toward the operator's right, y up, z the distance from the
camera (which faces the operator). A hand pushed toward the camera (small z) moves the ball far, pulled
back moves it near. Ball directions are those of the default view (forward +X, right +Z, up +Y).
"""

from __future__ import annotations

from dataclasses import dataclass

from armcli.events import Gesture, HandLandmarks, HandSample, Speech
from armcli.interfaces.command import Command, view_axes
from armcli.interfaces.setting import interval, positive, whole
from armcli.vision.gestures import Debouncer, classify

GRIP_WORDS = {"pick": "pick", "drop": "drop"}
GRIP_GESTURES = {"thumbs_up": "pick", "thumbs_down": "drop"}


@dataclass(frozen=True)
class DepthSettings:
    """Settings of the depth-camera interface.

    Attributes
    ----------
    x_range_m, y_range_m, z_range_m : (float, float)
        The calibrated input box in the camera frame, m; each axis splits into three equal cells.
    step_m : float
        Ball step per frame along each axis whose cell is off-centre, m.
    hand_timeout_s : float
        With no hand sample for this long the ball stops (hand lost).
    gesture_frames : int
        Landmark frames a thumbs-up/down must hold before it becomes one grip command.
    """

    x_range_m: tuple[float, float] = interval((-0.30, 0.30))
    y_range_m: tuple[float, float] = interval((-0.25, 0.35))
    z_range_m: tuple[float, float] = interval((0.45, 1.05))
    step_m: float = positive(0.004)
    hand_timeout_s: float = positive(0.25)
    gesture_frames: int = whole(5, low=1)


def cell_of(value: float, bounds: tuple[float, float]) -> int:
    """-1, 0 or +1: the third of [lo, hi] that ``value`` falls in (outside counts as the nearest third)."""
    lo, hi = bounds
    third = (hi - lo) / 3.0
    if value < lo + third:
        return -1
    if value > hi - third:
        return 1
    return 0


def cell_centre(cell: int, bounds: tuple[float, float]) -> float:
    """Middle of a cell (-1, 0, +1) along one axis, m: where a participant aims the hand."""
    lo, hi = bounds
    third = (hi - lo) / 3.0
    return lo + third * (cell + 1.5)


class DepthInterface:
    """Hand cell -> ball steps; recognised words and gestures -> grip commands."""

    kind = "ik"
    camera = None

    def __init__(self, settings: DepthSettings) -> None:
        self.settings = settings
        self.cell = (0, 0, 0)
        self.last_hand_t = -1e9
        self._grip: str | None = None
        self.debouncer = Debouncer(settings.gesture_frames)
        self.last_gesture = "unknown"

    def handle(self, event) -> None:
        if isinstance(event, HandSample):
            st = self.settings
            self.cell = (
                cell_of(event.x, st.x_range_m),
                cell_of(event.y, st.y_range_m),
                -cell_of(event.z, st.z_range_m),
            )  # toward the camera = far
            self.last_hand_t = event.t
        elif isinstance(event, Speech):
            self._grip = GRIP_WORDS.get(event.token.strip().lower(), self._grip)
        elif isinstance(event, Gesture):
            self._grip = GRIP_GESTURES.get(event.name, self._grip)
        elif isinstance(event, HandLandmarks):
            # A raw camera frame: classify it, and let the debouncer decide when a gesture is a command.
            self.last_gesture = classify(event.landmarks)
            self._grip = self.debouncer.update(self.last_gesture) or self._grip

    def tick(self, dt_s: float, now_s: float) -> Command:
        """The command for the tick ending at ``now_s``: the hand is lost when its last sample is too old."""
        now = now_s
        grip, self._grip = self._grip, None
        if now - self.last_hand_t > self.settings.hand_timeout_s or self.cell == (0, 0, 0):
            return Command(grip=grip)
        right, up, far = self.cell
        forward, side = view_axes(0.0)
        s = self.settings.step_m
        step = (s * (far * forward[0] + right * side[0]), s * up, s * (far * forward[2] + right * side[2]))
        return Command(ball_step_m=step, grip=grip)
