"""Forward kinematics: the one planar chain every solver and view uses.

In the arm's plane a point has a signed horizontal coordinate ``r`` along ``(cos yaw, 0, -sin yaw)`` and a
height; pitch angles are cumulative (joint 1 from the horizontal, joints 2 and 3 from the previous link).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armcli.errors import TargetError
from armcli.kinematics.arm import ArmSpec


def joint_positions(spec: ArmSpec, angles_rad: Sequence[float] | np.ndarray) -> np.ndarray:
    """World positions of the base, shoulder, elbow, wrist and end effector.

    Parameters
    ----------
    spec : ArmSpec
    angles_rad : array_like, shape (4,) or (N, 4)
        Poses ``(yaw, q1, q2, q3)``, rad.

    Returns
    -------
    numpy.ndarray, shape (5, 3) or (N, 5, 3)
        Points in the world frame, m: base (origin), shoulder, elbow, wrist, end-effector centre.

    Examples
    --------
    >>> from armcli.kinematics import joint_positions, default_arm
    >>> joint_positions(default_arm(), [0.0, 0.0, 0.0, 0.0])[-1].round(6).tolist()  # z = -r sin(yaw): -0.0
    [1.15, 0.3, -0.0]
    """
    q = np.asarray(angles_rad, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.shape[-1] != 4:
        raise TargetError(f"a pose needs 4 angles (yaw, q1, q2, q3), got shape {q.shape}")
    lengths = np.asarray(spec.link_lengths_m)
    cumulative = np.cumsum(q[:, 1:], axis=1)  # (N, 3) absolute link angles in the arm plane
    r = np.concatenate([np.zeros((len(q), 2)), np.cumsum(lengths * np.cos(cumulative), axis=1)], axis=1)
    y = np.concatenate(
        [
            np.zeros((len(q), 1)),
            spec.base_height_m
            + np.concatenate([np.zeros((len(q), 1)), np.cumsum(lengths * np.sin(cumulative), axis=1)], axis=1),
        ],
        axis=1,
    )
    yaw = q[:, :1]
    points = np.stack([r * np.cos(yaw), y, -r * np.sin(yaw)], axis=-1)  # (N, 5, 3)
    return points[0] if single else points


def forward(spec: ArmSpec, angles_rad: Sequence[float] | np.ndarray) -> np.ndarray:
    """End-effector centre for one pose, shape (3,), or for (N, 4) poses, shape (N, 3), in m."""
    return joint_positions(spec, angles_rad)[..., -1, :]


def planar_end(lengths: Sequence[float], q1: float, q2: float, q3: float) -> tuple[float, float]:
    """End effector relative to the shoulder in the arm plane, ``(r, height)`` in m, for pitches in rad.

    The one planar chain: every scalar solver and check uses it (:func:`planar_end_np` is its twin on
    arrays), so that they all agree to the last bit.

    Examples
    --------
    >>> r, h = planar_end((0.5, 0.4, 0.25), 0.0, 0.0, 0.0)
    >>> round(r, 12), round(h, 12)
    (1.15, 0.0)
    """
    l1, l2, l3 = lengths
    a2 = q1 + q2
    a3 = a2 + q3
    return (
        l1 * math.cos(q1) + l2 * math.cos(a2) + l3 * math.cos(a3),
        l1 * math.sin(q1) + l2 * math.sin(a2) + l3 * math.sin(a3),
    )


def planar_joints(
    lengths: Sequence[float], q1: float, q2: float, q3: float
) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """Elbow, wrist and end effector relative to the shoulder in the arm plane, each ``(r, height)`` in m.

    The same arithmetic as :func:`planar_end`, so its end point agrees with it to the last bit.
    """
    l1, l2, l3 = lengths
    a2 = q1 + q2
    a3 = a2 + q3
    er, eh = l1 * math.cos(q1), l1 * math.sin(q1)
    wr, wh = er + l2 * math.cos(a2), eh + l2 * math.sin(a2)
    return (er, eh), (wr, wh), (wr + l3 * math.cos(a3), wh + l3 * math.sin(a3))


def planar_end_np(
    lengths: Sequence[float], q1: np.ndarray, q2: np.ndarray, q3: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`planar_end` on arrays of pitches (any shape, broadcast together): ``(r, height)`` in m."""
    l1, l2, l3 = lengths
    a2 = q1 + q2
    a3 = a2 + q3
    return (l1 * np.cos(q1) + l2 * np.cos(a2) + l3 * np.cos(a3), l1 * np.sin(q1) + l2 * np.sin(a2) + l3 * np.sin(a3))


def world_point(yaw: float, r: float, y: float) -> tuple[float, float, float]:
    """The world point, m, at signed horizontal coordinate ``r`` and height ``y`` in the plane of ``yaw``."""
    return (r * math.cos(yaw), y, -r * math.sin(yaw))


def forward_tuple(spec: ArmSpec, pose: Sequence[float]) -> tuple[float, float, float]:
    """End-effector centre of one pose as a tuple, m; the scalar twin of :func:`forward`."""
    r, h = planar_end(spec.link_lengths_m, pose[1], pose[2], pose[3])
    return world_point(pose[0], r, h + spec.base_height_m)
