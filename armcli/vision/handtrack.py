"""The hand in a depth image: the nearest blob, deprojected to 3D with the camera's intrinsics.

The operator faces the camera with the hand held out in front of the body, so the hand is the nearest thing
the camera sees. The tracker takes the valid pixels (depth > 0) within ``band_m`` of the nearest one, uses
their centroid and median depth, and deprojects that pixel with the pinhole intrinsics. The result is in the
depth interface's camera frame: x toward the operator's right (the camera's image is a mirror: its +x is the
operator's left), y up (image rows grow downward), z the distance from the camera, m. Pure: numpy in, numbers
out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth stream (pixels); distortion is not modelled."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float


def track_hand(
    depth_m: np.ndarray, intrinsics: Intrinsics, band_m: float = 0.06, min_pixels: int = 20, max_range_m: float = 2.5
) -> tuple[float, float, float] | None:
    """The hand's position (x right of the operator, y up, z from the camera) in m, or None if no hand.

    Parameters
    ----------
    depth_m : numpy.ndarray, shape (height, width)
        Depth in m, 0 where the camera has no reading.
    """
    valid = (depth_m > 0) & (depth_m < max_range_m)
    if not valid.any():
        return None
    nearest = float(depth_m[valid].min())
    blob = valid & (depth_m <= nearest + band_m)
    rows, cols = np.nonzero(blob)
    if len(rows) < min_pixels:
        return None
    u, v = float(cols.mean()), float(rows.mean())
    z = float(np.median(depth_m[blob]))
    x_cam = (u - intrinsics.ppx) / intrinsics.fx * z
    y_cam = (v - intrinsics.ppy) / intrinsics.fy * z
    return (-x_cam, -y_cam, z)
