"""Arm model, forward kinematics and inverse kinematics for a yaw + three-pitch arm (numpy only).

Conventions (docs/file-formats.md): world frame in metres, right-handed, Y up, base on the floor at the origin.
Joint 0 is the base yaw about +Y; joints 1-3 pitch about their local Z, so the arm lies in the vertical
plane that the yaw selects. In that plane a point has a signed horizontal coordinate ``r`` along
``(cos yaw, 0, -sin yaw)`` and a height ``y``. Pitch angles are cumulative: joint 1 is measured from the
horizontal, joints 2 and 3 from the previous link; positive pitch lifts the link toward +Y. A pose is
``(yaw, q1, q2, q3)`` in radians.

Inverse kinematics is position-only: the yaw comes from ``atan2`` and turns the 3D target into a target on
the arm's plane, where the three pitch joints solve the planar problem. Solvers:

``analytic`` (default)
    Closed form (:mod:`.analytic`, on arrays :mod:`.vectorised`). Unreachable targets get the exactly
    nearest reachable point, found on the workspace's boundary arcs (:mod:`.workspace`).
``ccd``
    The paper's Cyclic Coordinate Descent, end to root, with joint limits, as it is (:mod:`.ccd`).
``ccd-restart``
    CCD from the warm start, then from a fixed, seeded list of restart poses when it stalls.

Every solver clips to the joint limits, is deterministic and never returns NaN for a finite target.

The rooms: ``arm`` (ArmSpec), ``forward`` (the planar chain), ``workspace``, ``analytic``, ``vectorised``,
``ccd``, ``batch`` (:func:`solve_batch`), ``solve`` (:func:`solve`, :func:`track`, input checks).
"""

from __future__ import annotations

from armcli.kinematics.analytic import AnalyticOptions
from armcli.kinematics.arm import LIMIT_ROUNDING_RAD, ArmSpec, default_arm
from armcli.kinematics.batch import solve_batch
from armcli.kinematics.ccd import CCDOptions
from armcli.kinematics.forward import forward, forward_tuple, joint_positions
from armcli.kinematics.results import DEFAULT_SOLVER, SOLVERS, BatchIKResult, IKResult
from armcli.kinematics.solve import solve, track

__all__ = [
    "AnalyticOptions",
    "ArmSpec",
    "BatchIKResult",
    "CCDOptions",
    "DEFAULT_SOLVER",
    "IKResult",
    "LIMIT_ROUNDING_RAD",
    "SOLVERS",
    "default_arm",
    "forward",
    "forward_tuple",
    "joint_positions",
    "solve",
    "solve_batch",
    "track",
]
