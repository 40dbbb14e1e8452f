"""Solving one target: input checks, the solver by name, and ``track`` for a control loop.

Inverse kinematics is position-only: the yaw comes from ``atan2`` and turns the 3D target into a target on
the arm's plane, where the three pitch joints solve the planar problem.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armcli.errors import SolverOptionError, TargetError
from armcli.kinematics.analytic import (
    _ANALYTIC_DEFAULT,
    AnalyticOptions,
    _clip_pose,
    _closest_pitch,
    _fast_solve,
    _feasible_pose,
    _limit_edge,
    _nearest_planar,
    _pitch_window,
    _planar_pose,
    _preferred_pitches,
    _warm_pitch,
    _world_result,
)
from armcli.kinematics.arm import ArmSpec
from armcli.kinematics.ccd import CCDOptions, _solve_ccd
from armcli.kinematics.forward import planar_end
from armcli.kinematics.results import DEFAULT_SOLVER, SOLVERS, IKResult
from armcli.kinematics.vectorised import _search_rows
from armcli.kinematics.workspace import _model, _yaw_candidates


def _check_target(target_m: Sequence[float]) -> tuple[float, float, float]:
    try:
        if len(target_m) != 3:
            raise ValueError
        x, y, z = float(target_m[0]), float(target_m[1]), float(target_m[2])
    except (TypeError, ValueError):
        raise TargetError(f"a target needs 3 numbers (x, y, z) in m, got {target_m!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise TargetError(f"target must be finite, got ({x}, {y}, {z})")
    if max(abs(x), abs(y), abs(z)) > 1e300:  # its distance must be a finite number too
        raise TargetError(f"target must be within 1e300 m of the origin, got ({x:g}, {y:g}, {z:g})")
    return x, y, z


def _check_pose(spec: ArmSpec, pose: Sequence[float] | None) -> tuple[float, float, float, float]:
    if pose is None:
        return spec.home_rad
    try:
        q = tuple(float(v) for v in pose)
    except (TypeError, ValueError):
        raise TargetError(f"a starting pose needs 4 angles in rad, got {pose!r}") from None
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        raise TargetError(f"a starting pose needs 4 finite angles (yaw, q1, q2, q3) in rad, got {pose!r}")
    return q[0], q[1], q[2], q[3]


def solve(
    spec: ArmSpec,
    target_m: Sequence[float],
    start_rad: Sequence[float] | None = None,
    solver: str = DEFAULT_SOLVER,
    *,
    tolerance_m: float | None = None,
    max_iterations: int | None = None,
) -> IKResult:
    """Joint angles that put the end-effector centre at ``target_m``.

    Parameters
    ----------
    spec : ArmSpec
    target_m : sequence of 3 float
        Target ``(x, y, z)`` in the world frame, m.
    start_rad : sequence of 4 float, optional
        Warm start ``(yaw, q1, q2, q3)``, rad; the solver keeps to its solution branch. Default: home pose.
    solver : {"analytic", "ccd", "ccd-restart"}
    tolerance_m : float, optional
        Distance that counts as reached, m (analytic 1e-9, CCD 1e-6 by default).
    max_iterations : int, optional
        CCD sweep cap per run (default 100); ignored by ``analytic``.

    Returns
    -------
    IKResult
        For an unreachable target: ``reachable=False``, the pose that reaches the nearest reachable point
        (``analytic``: exactly; CCD: where it stalls) and the distance left in ``error_m``.

    Raises
    ------
    TargetError
        For a target or start that is not finite or of the wrong length.
    SolverOptionError
        For an unknown solver or a tolerance or iteration cap out of range.

    Examples
    --------
    >>> from armcli.kinematics import default_arm, solve
    >>> result = solve(default_arm(), (0.6, 0.2, 0.1))
    >>> result.reachable, result.error_m < 1e-9
    (True, True)
    """
    target = _check_target(target_m)
    start = _check_pose(spec, start_rad)
    x, y, z = _pulled_in(spec, target)
    if solver == "analytic":
        analytic = (
            _ANALYTIC_DEFAULT if tolerance_m is None else AnalyticOptions(tolerance_m=_check_tolerance(tolerance_m))
        )
        result = _solve_analytic(spec, x, y, z, start, start_rad is None, analytic)
    elif solver in ("ccd", "ccd-restart"):
        options = CCDOptions(
            tolerance_m=_check_tolerance(1e-6 if tolerance_m is None else tolerance_m),
            max_iterations=_check_iterations(100 if max_iterations is None else max_iterations),
            restarts=0 if solver == "ccd" else CCDOptions.restarts,
        )
        result = _solve_ccd(spec, x, y, z, start, start_rad is None, options, solver)
    else:
        raise SolverOptionError(f"unknown solver {solver!r}; choose one of: {', '.join(SOLVERS)}")
    if (x, y, z) != target:  # a far target: the distance left is to the target itself
        result = result._replace(error_m=math.dist(result.position_m, target), reachable=False)
    return result


#: Beyond this many reaches from the shoulder a target is pulled in along its own direction before it is
#: solved: the nearest reachable point is the same, and the solvers' squares of distances stay finite.
FAR_REACHES = 1e4


def _pulled_in(spec: ArmSpec, target: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = target
    dy = y - spec.base_height_m
    far = FAR_REACHES * spec.reach_m
    distance = math.hypot(x, dy, z)
    if distance <= far:
        return target
    k = far / distance
    return (x * k, spec.base_height_m + dy * k, z * k)


def track(spec: ArmSpec, target_m: tuple[float, float, float], start_rad: Sequence[float]) -> IKResult:
    """The analytic solve warm-started from ``start_rad``, for a control loop that calls it every tick.

    The same result as ``solve(spec, target_m, start_rad)``, without re-checking inputs that the loop
    already keeps finite (a target of three floats, a pose of four).
    """
    x, y, z = target_m
    return _solve_analytic(spec, x, y, z, start_rad, False, _ANALYTIC_DEFAULT)


def _check_tolerance(tolerance_m: float) -> float:
    t = float(tolerance_m)
    if not math.isfinite(t) or t <= 0.0:
        raise SolverOptionError(f"tolerance must be a positive finite distance in m, got {tolerance_m!r}")
    return t


def _check_iterations(n: int) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise SolverOptionError(f"iteration cap must be a whole number >= 1, got {n!r}")
    return int(n)


def _solve_planar(model, pr, ph, warm, cold, floor, options: AnalyticOptions):
    """Planar IK for (pr, ph) relative to the shoulder, from pitches ``warm``.

    Preference order: links above the floor (with ``floor``); from a warm start its elbow branch and the
    pitch nearest its own; from a cold start a few preferred pitches on either branch (see
    :func:`_preferred_pitches`), then the search.

    Returns
    -------
    ((q1, q2, q3, end_r, end_h) or None, evaluations)
        Pitches (rad) and the planar point they reach (m), or None when no pose reaches (pr, ph).
    """
    phi0 = warm[0] + warm[1] + warm[2] if cold else _warm_pitch(model, warm, pr, ph)
    branch0 = 1 if warm[1] >= 0.0 else -1
    tolerance = options.tolerance_m
    lengths = model.lengths
    windows: dict[int, tuple[float, float, float] | None] = {}
    evaluations = 0
    order = (branch0, -branch0) if cold else (branch0,)
    for phi_pref in _preferred_pitches(phi0, math.atan2(ph, pr), cold, warm[0] + warm[1] + warm[2]):
        for branch in order:
            if branch not in windows:
                windows[branch] = _pitch_window(model, pr, ph, branch)
            window = windows[branch]
            if window is None:
                continue
            evaluations += 1
            q = _feasible_pose(model, pr, ph, _closest_pitch(phi_pref, *window), branch, floor)
            if q is not None:
                er, eh = planar_end(lengths, q[0], q[1], q[2])
                if math.hypot(er - pr, eh - ph) <= tolerance:
                    return (q[0], q[1], q[2], er, eh), evaluations
    if not cold:
        q = _limit_edge(model, pr, ph, phi0, branch0, windows.get(branch0), floor)
        if q is not None:
            er, eh = planar_end(lengths, q[0], q[1], q[2])
            if math.hypot(er - pr, eh - ph) <= tolerance:
                return (q[0], q[1], q[2], er, eh), evaluations + 1
    one = np.array([0.0])
    phi, branch, found = _search_rows(model, one + pr, one + ph, one + phi0, one + branch0, np.array([floor]), options)
    evaluations += 4 * options.samples * (1 + options.refinements)
    if found[0]:
        q = _clip_pose(model, _planar_pose(model, pr, ph, float(phi[0]), int(branch[0])))
        er, eh = planar_end(lengths, q[0], q[1], q[2])
        if math.hypot(er - pr, eh - ph) <= tolerance:
            return (q[0], q[1], q[2], er, eh), evaluations
    return None, evaluations


def _solve_analytic(spec, x, y, z, start, cold, options) -> IKResult:
    model = _model(spec)
    fast = _fast_solve(model, x, y, z, start, cold, options.tolerance_m)
    if fast is not None:
        return fast
    h = y - model.base
    floor = y >= 0.0  # a target below the floor puts the hand through it: no floor preference then
    planes = _yaw_candidates(model, x, z, start[0], cold)
    evaluations = 0
    for yaw, r, off in planes:
        if off != 0.0:
            continue
        found, n = _solve_planar(model, r, h, start[1:], cold, floor, options)
        evaluations += n
        if found is not None:
            result = _world_result(model, yaw, found, (x, y, z), evaluations, options)
            if result.reachable:
                return result
    # Unreachable in every plane: the nearest reachable point over the planes (the first, on a tie).
    nearest = (
        _world_result(model, yaw, _nearest_planar(model, r, h, options), (x, y, z), evaluations, options)
        for yaw, r, _ in planes
    )
    return min(nearest, key=lambda result: result.error_m)
