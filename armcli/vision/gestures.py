"""Hand gestures from 21 hand landmarks (MediaPipe's layout): thumbs-up, thumbs-down, open hand, fist, unknown.

Landmarks are 21 points, in image or world coordinates, with y pointing *down* (the image convention that
MediaPipe uses for both): 0 wrist; thumb 1-4 (CMC, MCP, IP, tip); index 5-8, middle 9-12, ring 13-16 and pinky
17-20 (MCP, PIP, DIP, tip). The classifier uses only joint angles and distances relative to the palm's size,
so it does not depend on the hand's position, scale, or which hand it is (a mirror image has the same
angles); only the thumb's direction is read against the image's vertical, which is what makes a thumb point
"up" or "down". A thumb pointing sideways is not a command. Pure: numpy in, labels out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

GESTURES = ("thumbs_up", "thumbs_down", "open_hand", "fist", "unknown")
COMMAND_OF = {"thumbs_up": "pick", "thumbs_down": "drop"}
FINGERS = ((5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))
THUMB = (1, 2, 3, 4)


@dataclass(frozen=True)
class GestureThresholds:
    """Decision thresholds (angles in rad, distances in palm lengths).

    Attributes
    ----------
    extended_bend_rad, folded_bend_rad : float
        A finger whose summed bend at MCP, PIP and DIP is below the first is extended; above the second, folded.
    thumb_straight_rad : float
        Largest summed bend at the thumb's MCP and IP for an extended thumb (a fist's thumb wraps, bent at
        both).
    vertical_cos : float
        The thumb must point within acos(this) of straight up or down to be a thumbs command.
    """

    extended_bend_rad: float = 1.5
    folded_bend_rad: float = 2.3
    thumb_straight_rad: float = 0.95
    vertical_cos: float = 0.8


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors, rad."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(a @ b) / float(na * nb))))


def _bend(points: np.ndarray, chain: tuple[int, ...], base: np.ndarray) -> float:
    """Summed bend along a joint chain, starting from the direction ``base`` -> first joint, rad."""
    total = 0.0
    previous = points[chain[0]] - base
    for i in range(len(chain) - 1):
        segment = points[chain[i + 1]] - points[chain[i]]
        total += _angle(previous, segment)
        previous = segment
    return total


def features(landmarks: np.ndarray | Sequence[Sequence[float]]) -> dict:
    """The quantities the classifier decides on: finger bends (rad), the thumb's bend (rad) and how
    vertical it points (+1 straight up in the image, -1 straight down)."""
    p = np.asarray(landmarks, dtype=float).reshape(21, -1)[:, :3]
    wrist = p[0]
    palm = float(np.linalg.norm(p[9] - wrist))
    if not math.isfinite(palm) or palm < 1e-9:
        raise ValueError("degenerate hand: the wrist and the middle finger's knuckle coincide")
    # Each finger's bend is measured from the palm's axis (wrist to middle knuckle), so that the spread of
    # the knuckles across the palm does not count as bending.
    bends = [_bend(p, finger, p[finger[0]] - (p[9] - wrist)) for finger in FINGERS]
    thumb_bend = _angle(p[3] - p[2], p[4] - p[3]) + _angle(p[2] - p[1], p[3] - p[2])
    direction = p[4] - p[2]
    norm = float(np.linalg.norm(direction[:2]))
    vertical = -direction[1] / norm if norm > 1e-12 else 0.0  # +1 straight up in the image, -1 straight down
    return {"bends": bends, "thumb_bend": thumb_bend, "thumb_vertical": vertical}


def classify(
    landmarks: np.ndarray | Sequence[Sequence[float]], thresholds: GestureThresholds = GestureThresholds()
) -> str:
    """One of :data:`GESTURES` for one hand.

    Parameters
    ----------
    landmarks : array_like, shape (21, 2) or (21, 3)
        MediaPipe hand landmarks, y down. A degenerate hand (the wrist on the middle knuckle, as a tracker
        can report for a frame) is ``"unknown"``: no gesture, and no command.
    """
    try:
        f = features(landmarks)
    except ValueError:
        return "unknown"
    t = thresholds
    extended = [b < t.extended_bend_rad for b in f["bends"]]
    folded = [b > t.folded_bend_rad for b in f["bends"]]
    thumb_extended = f["thumb_bend"] < t.thumb_straight_rad
    if all(extended):
        return "open_hand"
    if all(folded):
        if thumb_extended:
            if f["thumb_vertical"] >= t.vertical_cos:
                return "thumbs_up"
            if f["thumb_vertical"] <= -t.vertical_cos:
                return "thumbs_down"
            return "unknown"  # a thumb out sideways, or at a slant: not a command
        return "fist"
    return "unknown"


class Debouncer:
    """Turns per-frame gestures into commands: a gesture becomes one command after it has held for
    ``frames`` consecutive frames, and again only after the hand has shown something else in between."""

    def __init__(self, frames: int = 5) -> None:
        if frames < 1:
            raise ValueError("frames must be >= 1")
        self.frames = frames
        self.current: str | None = None
        self.count = 0
        self.fired = False

    def update(self, gesture: str) -> str | None:
        """Feed one frame's gesture; returns ``"pick"``/``"drop"`` on the frame the command is decided."""
        if gesture != self.current:
            self.current, self.count, self.fired = gesture, 0, False
        self.count += 1
        if not self.fired and self.count >= self.frames and gesture in COMMAND_OF:
            self.fired = True
            return COMMAND_OF[gesture]
        return None
