"""The hand from a webcam: MediaPipe Hands' landmarks turned into the depth interface's hand position, and
the input box calibrated from the participant's own reach. Pure: numbers in, numbers out.

A webcam has no depth reading, but MediaPipe gives each hand twice: its 21 landmarks in the image (``x``
across, ``y`` down, each normalised to the image's width or height) and the same 21 in metres about the
hand's centre (its "world" landmarks, in the camera's orientation). Projected by a pinhole camera, each
landmark's place in the image is its place in metres over its distance, so the 21 pairs give the hand's
centre in the camera's frame by linear least squares: a perspective fit with the hand's pose known, so the
hand's own depth and its turning are taken into account. The palm's centre is then where the hand is.

The camera's focal length is not known to the page: :data:`ASSUMED_FOV_DEG` is a typical webcam's. A
longer or shorter one mostly stretches ``z`` (a single scale would stretch it exactly), and the reach
calibration (:func:`reach_box`), made from the same estimates, takes that out: at fields of view from 55
to 78 degrees the cells agree with the assumed one's for nearly every frame (``tests/vision``). The
world landmarks' metres come from MediaPipe's model of an average hand, so a hand 10% larger than it reads
10% nearer; the calibration absorbs that too, for the participant it was made with.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armcli.errors import ArmcliError

#: The horizontal field of view taken for the webcam, degrees (a laptop camera's is 55-78). The reach
#: calibration takes out most of what a wrong one does (see the module's docstring).
ASSUMED_FOV_DEG = 65.0
#: The palm's landmarks (wrist and the four fingers' knuckles): their mean is where the hand is.
PALM = (0, 5, 9, 13, 17)
#: The calibration's edges: these percentiles of the hand's positions along each axis, so that a stray
#: frame (a hand leaving the picture, a misdetection) does not stretch the box.
REACH_PERCENTILES = (5.0, 95.0)
#: The fewest frames a calibration takes (2 s at 15 frames per second).
MIN_REACH_FRAMES = 30
#: The least reach along each axis a calibration accepts, m: a box thinner than this would put every cell
#: within a hand's tremor of its neighbour (a hand held still is steady to about 1 cm).
MIN_REACH_M = 0.05
AXES = ("left and right", "up and down", "nearer and farther")


class CalibrationError(ArmcliError):
    """A reach calibration that cannot give a box (too few frames, a direction the hand did not move in)."""


def focal_length(fov_deg: float = ASSUMED_FOV_DEG) -> float:
    """The pinhole focal length in image widths for a horizontal field of view, degrees."""
    return 0.5 / math.tan(math.radians(fov_deg) / 2.0)


def hand_position(
    image: Sequence[Sequence[float]],
    world: Sequence[Sequence[float]],
    aspect: float,
    fov_deg: float = ASSUMED_FOV_DEG,
) -> tuple[float, float, float]:
    """The hand's position in the depth interface's camera frame, m (x toward the operator's right, y up,
    z away from the camera), from one frame's landmarks.

    Parameters
    ----------
    image : array_like, shape (21, 2) or (21, 3)
        The landmarks in the image: x across, y down, normalised to the image's width and height (MediaPipe's
        ``multiHandLandmarks``; a third column is ignored). The image is the camera's own, not mirrored.
    world : array_like, shape (21, 3)
        The same landmarks in metres about the hand's centre, x across and y down (``multiHandWorldLandmarks``).
    aspect : float
        The image's width over its height.
    fov_deg : float
        The camera's horizontal field of view, degrees.

    Returns
    -------
    (float, float, float)
        x, y, z in m. A ValueError for a hand whose landmarks have no spread.

    Examples
    --------
    A hand 0.6 m from the camera, centred in the image: its palm (2 mm to the image's left of the hand's
    centre and 6 mm above it) is 2 mm to the operator's right and 6 mm up:

    >>> world = [[0.01 * (i % 5) - 0.02, 0.01 * (i // 5) - 0.02, 0.0] for i in range(21)]
    >>> f = focal_length()
    >>> image = [[0.5 + f * x / 0.6, 0.5 + f * y / 0.6 * (4 / 3)] for x, y, _ in world]
    >>> [round(v, 6) for v in hand_position(image, world, 4 / 3)]
    [0.002, 0.006, 0.6]
    """
    pixels = np.asarray(image, float)[:, :2].copy()
    metres = np.asarray(world, float)
    pixels[:, 1] /= aspect  # both axes in image widths
    f = focal_length(fov_deg)
    spread_px = pixels - pixels.mean(axis=0)
    spread_m = metres[:, :2] - metres[:, :2].mean(axis=0)
    if float((spread_px * spread_m).sum()) <= 0 or not np.isfinite(pixels).all() or not np.isfinite(metres).all():
        raise ValueError("a hand whose landmarks have no spread in the image, or the image turned over")
    # Each point projects as u = f (X + wx) / (Z + wz) about the image's centre, and likewise v: linear in the
    # hand's centre (X, Y, Z), so 42 equations give it by least squares, the hand's own depth included.
    u, v = pixels[:, 0] - 0.5, pixels[:, 1] - 0.5 / aspect
    n = len(u)
    a = np.zeros((2 * n, 3))
    a[:n, 0] = a[n:, 1] = f
    a[:n, 2], a[n:, 2] = -u, -v
    b = np.concatenate([u * metres[:, 2] - f * metres[:, 0], v * metres[:, 2] - f * metres[:, 1]])
    centre = np.linalg.lstsq(a, b, rcond=None)[0]
    across, down, z = centre + metres[list(PALM)].mean(axis=0)
    if not z > 0:
        raise ValueError("a hand that would be behind the camera")
    return (-float(across), -float(down), float(z))


def reach_box(positions: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    """The depth interface's input box from the hand's positions while the participant reached through the
    space they can comfortably reach: along each axis, the :data:`REACH_PERCENTILES` of the positions.

    Parameters
    ----------
    positions : array_like, shape (n, 3)
        The hand's positions from :func:`hand_position`, m.

    Returns
    -------
    ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)), m
        A :class:`CalibrationError` with a sentence for the participant when there are fewer than
        :data:`MIN_REACH_FRAMES` positions or the hand moved less than :data:`MIN_REACH_M` along an axis.

    Examples
    --------
    >>> corners = [(x, y, z) for x in (-0.2, 0.2) for y in (-0.1, 0.3) for z in (0.5, 0.9)] * 5
    >>> reach_box(corners)
    ((-0.2, 0.2), (-0.1, 0.3), (0.5, 0.9))
    >>> try:
    ...     reach_box(corners[:8])
    ... except CalibrationError as why:
    ...     print(why)
    the camera saw your hand in 8 frames; hold it up in front of the camera and try again
    """
    points = np.asarray(positions, float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < MIN_REACH_FRAMES:
        raise CalibrationError(
            f"the camera saw your hand in {len(points)} frames; hold it up in front of the camera and try again"
        )
    low, high = np.percentile(points, REACH_PERCENTILES, axis=0)
    for axis, (lo, hi) in enumerate(zip(low, high)):
        if hi - lo < MIN_REACH_M:
            raise CalibrationError(
                f"your hand moved only {100 * (hi - lo):.0f} cm {AXES[axis]}; reach as far as you comfortably "
                "can that way too, and try again"
            )
    return tuple((float(lo), float(hi)) for lo, hi in zip(low, high))
