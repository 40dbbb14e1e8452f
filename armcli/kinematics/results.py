"""What an inverse-kinematics solve returns: an unreachable target is an answer, not an error."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

SOLVERS = ("analytic", "ccd", "ccd-restart")


DEFAULT_SOLVER = "analytic"


class IKResult(NamedTuple):
    """Outcome of one inverse-kinematics solve.

    Attributes
    ----------
    angles_rad : tuple of 4 float
        Pose ``(yaw, q1, q2, q3)``, rad, within the joint limits.
    position_m : tuple of 3 float
        End-effector centre that the pose reaches (forward kinematics of ``angles_rad``), m.
    error_m : float
        Distance from ``position_m`` to the target, m: the distance left when ``reachable`` is False.
    iterations : int
        Solver iterations (CCD sweeps; for ``analytic``, pitch candidates evaluated).
    reachable : bool
        True when the pose reaches the target within the solver tolerance.
    solver : str
        Name of the solver that produced the pose.
    """

    angles_rad: tuple[float, float, float, float]
    position_m: tuple[float, float, float]
    error_m: float
    iterations: int
    reachable: bool
    solver: str


@dataclass(frozen=True)
class BatchIKResult:
    """Outcome of a batch solve of N targets.

    Attributes
    ----------
    angles_rad : numpy.ndarray, shape (N, 4)
    position_m : numpy.ndarray, shape (N, 3)
    error_m : numpy.ndarray, shape (N,)
    reachable : numpy.ndarray of bool, shape (N,)
    solver : str
    """

    angles_rad: np.ndarray
    position_m: np.ndarray
    error_m: np.ndarray
    reachable: np.ndarray
    solver: str = field(default=DEFAULT_SOLVER)
