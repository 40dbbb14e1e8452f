"""The closed-form planar solver, one target at a time.

For an end-effector pitch ``phi`` the wrist is fixed and the elbow follows from the law of cosines. ``phi``
is chosen as close as possible to the warm-start pitch within the interval that the elbow limits allow
(computed exactly), then searched over (see :mod:`armcli.kinematics.vectorised`) when a limit or the floor
rules it out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from armcli.kinematics.arm import LIMIT_ROUNDING_RAD, TWO_PI
from armcli.kinematics.forward import planar_end, world_point
from armcli.kinematics.results import IKResult
from armcli.kinematics.workspace import _Model, _nearest_on_boundary, _wrap_pi


def _pitch_window(model: _Model, pr: float, ph: float, branch: int):
    """Pitches (absolute, rad) for which the wrist lies within the elbow's reach on one branch.

    The wrist is ``p - l3 u(phi)``; its squared distance from the shoulder is
    ``|p|^2 + l3^2 - 2 l3 |p| cos(phi - theta)`` with ``theta`` the direction of ``p``, so the elbow's range
    of wrist distances bounds ``|phi - theta|`` (wrapped) between ``inner`` and ``outer``.

    Returns
    -------
    (theta, inner, outer) or None
        None when no pitch works on this branch.
    """
    span = model.wrist_sq_range[branch]
    if span is None:
        return None
    w_lo, w_hi = span
    l3 = model.lengths[2]
    rho = math.hypot(pr, ph)
    if rho < 1e-12:
        return (0.0, 0.0, math.pi) if w_lo <= l3 * l3 <= w_hi else None
    denom = 2.0 * l3 * rho
    c_min = (rho * rho + l3 * l3 - w_hi) / denom  # cos(delta) >= c_min
    c_max = (rho * rho + l3 * l3 - w_lo) / denom  # cos(delta) <= c_max
    if c_min > 1.0 or c_max < -1.0 or c_min > c_max:
        return None
    return math.atan2(ph, pr), math.acos(min(c_max, 1.0)), math.acos(max(c_min, -1.0))


def _closest_pitch(phi0: float, theta: float, inner: float, outer: float) -> float:
    """The pitch with ``inner <= |phi - theta| <= outer`` nearest to ``phi0`` around the circle."""
    delta = _wrap_pi(phi0 - theta)
    size = abs(delta)
    if inner <= size <= outer:
        return phi0
    side = -1.0 if delta < 0.0 else 1.0
    return theta + side * (inner if size < inner else outer)


def _wrap_window(angle: float, lo: float) -> float:
    """Representative of ``angle`` in [lo - eps, lo - eps + 2 pi), eps = LIMIT_ROUNDING_RAD: inside the
    limits when any representative is, and an angle a rounding error below ``lo`` stays next to it."""
    lo -= LIMIT_ROUNDING_RAD
    if lo <= angle < lo + TWO_PI:
        return angle
    return angle - math.floor((angle - lo) / TWO_PI) * TWO_PI


def _planar_pose(model: _Model, pr: float, ph: float, phi: float, branch: int):
    """Pitch angles that put the end effector at (pr, ph) with absolute pitch ``phi`` on ``branch``.

    Angles are wrapped into each joint's limit window, not clipped; the caller checks the limits.
    """
    l1, l2, l3 = model.lengths
    wx = pr - l3 * math.cos(phi)
    wy = ph - l3 * math.sin(phi)
    c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if c2 > 1.0:
        c2 = 1.0
    elif c2 < -1.0:
        c2 = -1.0
    s2 = branch * math.sqrt(1.0 - c2 * c2)
    lo1, _, lo2, _, lo3, _ = model.pitch_bounds
    q2 = _wrap_window(math.atan2(s2, c2), lo2)
    q1 = _wrap_window(math.atan2(wy, wx) - math.atan2(l2 * s2, l1 + l2 * c2), lo1)
    q3 = _wrap_window(phi - q1 - q2, lo3)
    return q1, q2, q3


def _feasible_pose(model: _Model, pr: float, ph: float, phi: float, branch: int, floor: bool):
    """The pose of :func:`_planar_pose` when it keeps the limits (and, with ``floor``, the floor), or None."""
    q1, q2, q3 = _planar_pose(model, pr, ph, phi, branch)
    lo1, hi1, lo2, hi2, lo3, hi3 = model.pitch_bounds
    eps = LIMIT_ROUNDING_RAD
    if not (lo1 - eps <= q1 <= hi1 + eps and lo2 - eps <= q2 <= hi2 + eps and lo3 - eps <= q3 <= hi3 + eps):
        return None
    # A pitch at the edge of its window puts a joint on its limit, give or take rounding: clip it there.
    q1, q2, q3 = min(max(q1, lo1), hi1), min(max(q2, lo2), hi2), min(max(q3, lo3), hi3)
    if floor:
        l1, l2, _ = model.lengths
        elbow_y = model.base + l1 * math.sin(q1)
        if elbow_y < 0.0 or elbow_y + l2 * math.sin(q1 + q2) < 0.0:
            return None
    return q1, q2, q3


def _clip_pose(model: _Model, q: Sequence[float]) -> tuple[float, float, float]:
    lo1, hi1, lo2, hi2, lo3, hi3 = model.pitch_bounds
    return (min(max(q[0], lo1), hi1), min(max(q[1], lo2), hi2), min(max(q[2], lo3), hi3))


def _planar_error(model: _Model, pr: float, ph: float, q: Sequence[float]) -> float:
    er, eh = planar_end(model.lengths, q[0], q[1], q[2])
    return math.hypot(er - pr, eh - ph)


@dataclass(frozen=True)
class AnalyticOptions:
    """Options of the analytic solver.

    Attributes
    ----------
    tolerance_m : float
        A pose within this distance of the target counts as reaching it, m.
    samples : int
        Pitch samples per interval when no preferred pitch works (a limit or the floor rules it out).
    refinements : int
        Rounds of finer sampling that move the pitch toward the preferred one, or into a narrow gap.
    polish_iterations : int
        Damped least-squares steps from the nearest boundary point before a target is declared unreachable.
    """

    tolerance_m: float = 1e-9
    samples: int = 32
    refinements: int = 4
    polish_iterations: int = 30


_ANALYTIC_DEFAULT = AnalyticOptions()


def _warm_pitch(model: _Model, warm: Sequence[float], pr: float, ph: float) -> float:
    """Pitch a warm start prefers for the planar target (pr, ph): the warm pose's hand angle relative to
    the line from the shoulder to its own end, turned onto the line to the new target. The arm keeps its
    shape while the target moves round the shoulder (over the top, too) instead of running into a limit
    by holding the hand at a fixed world angle."""
    er, eh = planar_end(model.lengths, warm[0], warm[1], warm[2])
    phi = warm[0] + warm[1] + warm[2]
    if math.hypot(er, eh) < 1e-9 or math.hypot(pr, ph) < 1e-9:
        return phi
    return phi + _wrap_pi(math.atan2(ph, pr) - math.atan2(eh, er))


def _preferred_pitches(phi0, theta, cold: bool, held=None) -> tuple:
    """Pitches tried, in order, before a search. From a warm start: its shape-keeping pitch ``phi0`` (see
    :func:`_warm_pitch`), then the hand angle it ``held``; both stay close to the start. From a cold start:
    ``phi0`` (the home pitch), then pitches along, above and below the line from the shoulder to the
    target. Works on floats and arrays."""
    if not cold:
        return (phi0, held)
    return (phi0, theta, theta - 0.5 * math.pi, theta + 0.5 * math.pi)


def _polish(model: _Model, pr: float, ph: float, q: Sequence[float], iterations: int):
    """Damped least-squares steps toward (pr, ph), clipped to the limits; returns (best q, its error).

    Used after the boundary search in case the target lies just inside the workspace; a step that does
    not bring the end closer is not kept, so the result is never worse than the starting pose.
    """
    l1, l2, l3 = model.lengths
    best = tuple(q)
    best_error = _planar_error(model, pr, ph, best)
    q1, q2, q3 = best
    damping = 1e-6  # m^2: keeps steps bounded at the stretched (singular) poses on the outer boundary
    for _ in range(iterations):
        a2 = q1 + q2
        a3 = a2 + q3
        ex, ey = planar_end(model.lengths, q1, q2, q3)
        dx, dy = pr - ex, ph - ey
        # Columns of the planar Jacobian: d(end)/d(q_j) is the perpendicular of (end - joint j).
        j3 = (-l3 * math.sin(a3), l3 * math.cos(a3))
        j2 = (j3[0] - l2 * math.sin(a2), j3[1] + l2 * math.cos(a2))
        j1 = (-ey, ex)
        # dq = J^T (J J^T + damping I)^-1 e
        a = j1[0] ** 2 + j2[0] ** 2 + j3[0] ** 2 + damping
        b = j1[0] * j1[1] + j2[0] * j2[1] + j3[0] * j3[1]
        d = j1[1] ** 2 + j2[1] ** 2 + j3[1] ** 2 + damping
        det = a * d - b * b
        ux = (d * dx - b * dy) / det
        uy = (a * dy - b * dx) / det
        q1, q2, q3 = _clip_pose(
            model, (q1 + j1[0] * ux + j1[1] * uy, q2 + j2[0] * ux + j2[1] * uy, q3 + j3[0] * ux + j3[1] * uy)
        )
        error = _planar_error(model, pr, ph, (q1, q2, q3))
        if error < best_error:
            best, best_error = (q1, q2, q3), error
        if best_error <= 1e-15:
            break
    return best, best_error


def _limit_edge(model: _Model, pr: float, ph: float, phi0: float, branch: int, window, floor: bool):
    """The pose at the pitch nearest ``phi0`` where the one joint limit it breaks stops being broken.

    A warm start that runs into a joint limit (a shape drifting to a fully bent wrist, say) wants the pitch
    at which that joint just reaches its limit: steps away from the start bracket the crossing of that
    joint's slack along the pitch, within the elbow's window, and a root finder closes in on it. Returns
    the pose when it keeps every limit (and the floor with ``floor``), else None, and the caller falls back
    to the full search.
    """
    if window is None:
        return None
    theta, inner, outer = window
    start = _closest_pitch(phi0, theta, inner, outer)
    bounds = model.pitch_bounds

    q = _planar_pose(model, pr, ph, start, branch)
    slack = [min(q[i] - bounds[2 * i], bounds[2 * i + 1] - q[i]) for i in range(3)]
    joint = min(range(3), key=slack.__getitem__)  # the joint furthest past a limit
    if slack[joint] >= 0.0:
        return None  # not a limit problem (the floor, or nothing): leave it to the search
    lo, hi = bounds[2 * joint], bounds[2 * joint + 1]

    def joint_slack(phi) -> float:  # >= 0: that joint within its limits at this pitch
        angle = _planar_pose(model, pr, ph, phi, branch)[joint]
        return min(angle - lo, hi - angle)

    # Step away from start both ways, by doubling steps up to half a turn (the pitch is an angle, so the two
    # ways cover it all), until that joint's slack turns positive.
    # (step that cleared it, (pitch, slack) before it, (pitch, slack) that cleared it)
    brackets: list[tuple[float, tuple[float, float], tuple[float, float]]] = []
    for direction in (1.0, -1.0):
        step, before = 0.01, (start, slack[joint])
        while True:
            if brackets and abs(before[0] - start) >= brackets[0][0]:
                break  # this way's crossing lies beyond the step before: farther than the one found
            candidate = start + direction * step
            delta = _wrap_pi(candidate - theta)
            if not inner <= abs(delta) <= outer:
                break
            value = joint_slack(candidate)
            if value >= 0.0:
                brackets.append((step, before, (candidate, value)))
                break
            if step >= math.pi:
                break
            before = (candidate, value)
            step = min(2.0 * step, math.pi)
    # A bracket whose crossing is surely farther than another's (its crossing lies beyond the step before the
    # one that cleared it) is not refined: the nearer one wins either way.
    best = None
    for _, before, cleared in brackets:
        if any(other < abs(before[0] - start) - 1e-9 for other, _, _ in brackets):
            continue
        # Near the limit the wrapped angle can jump by 2 pi; measured from the representative nearest the
        # angle where it cleared, the slack is smooth through the crossing, as the root finder needs.
        reference = _planar_pose(model, pr, ph, cleared[0], branch)[joint]

        def smooth_slack(phi, reference=reference) -> float:
            angle = _planar_pose(model, pr, ph, phi, branch)[joint]
            angle += TWO_PI * round((reference - angle) / TWO_PI)
            return min(angle - lo, hi - angle)

        edge = _crossing(smooth_slack, (before[0], smooth_slack(before[0])), cleared)
        if best is None or abs(edge - start) < abs(best - start):
            best = edge
    if best is None:
        return None
    return _feasible_pose(model, pr, ph, best, branch, floor)


#: A joint this close to its limit counts as on it (rad): well inside LIMIT_ROUNDING_RAD, which the pose check
#: allows before it clips the joint onto the limit.
_ON_LIMIT_RAD = 1e-13


def _crossing(f, outside: tuple[float, float], inside: tuple[float, float], tolerance: float = 1e-14) -> float:
    """Where ``f`` (a joint's slack) turns from negative (at ``outside``) to >= 0 (at ``inside``), each a
    (pitch, f) pair. The Illinois variant of regula falsi, superlinear where the slack is smooth (bisection
    only halves the bracket each time), with a bisection step whenever the bracket fails to halve, so a jump
    in the slack (a joint angle wrapping round its window) costs no more than bisection. Returns a pitch
    where ``|f| <= _ON_LIMIT_RAD``, or the bracket's end where ``f >= 0`` once it is ``tolerance`` wide."""
    (a, fa), (b, fb) = outside, inside
    kept = 0  # the end kept by the last false-position step (+1: a, -1: b), for the Illinois halving
    for _ in range(200):
        width = abs(b - a)
        if width <= tolerance:
            break
        x = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not min(a, b) < x < max(a, b):
            x = 0.5 * (a + b)
            if x in (a, b):
                break  # adjacent floats: nothing lies between
        fx = f(x)
        if abs(fx) <= _ON_LIMIT_RAD:
            return x
        if fx >= 0.0:
            b, fb = x, fx
            if kept == 1:
                fa *= 0.5
            kept = 1
        else:
            a, fa = x, fx
            if kept == -1:
                fb *= 0.5
            kept = -1
        if abs(b - a) > 0.5 * width:  # the false position crept: halve the bracket as bisection would
            x = 0.5 * (a + b)
            fx = f(x)
            if abs(fx) <= _ON_LIMIT_RAD:
                return x
            if fx >= 0.0:
                b, fb = x, fx
            else:
                a, fa = x, fx
            kept = 0
    return b


def _nearest_planar(model: _Model, pr: float, ph: float, options: AnalyticOptions):
    """Pose reaching the reachable planar point nearest (pr, ph): the nearest point on the workspace's
    boundary arcs, then a few damped least-squares steps in case the point lies just inside.

    Returns (q1, q2, q3, end_r, end_h).
    """
    _, q = _nearest_on_boundary(model, pr, ph)
    q, _ = _polish(model, pr, ph, _clip_pose(model, q), options.polish_iterations)
    er, eh = planar_end(model.lengths, q[0], q[1], q[2])
    return q[0], q[1], q[2], er, eh


def _world_result(model: _Model, yaw: float, planar, target, evaluations: int, options) -> IKResult:
    q1, q2, q3, er, eh = planar
    end = world_point(yaw, er, eh + model.base)
    error = math.dist(end, target)
    return IKResult((yaw, q1, q2, q3), end, error, evaluations, error <= options.tolerance_m, "analytic")


#: The last fast solve's pose and the planar point its pitches reach, (model, angles, r, h): a control loop
#: warm-starts each solve from the last one's pose, whose planar end the warm pitch needs again. One tuple,
#: replaced whole, so that a thread never reads half of another's.
_LAST_FAST: tuple = (None, None, 0.0, 0.0)


def _fast_solve(model: _Model, x: float, y: float, z: float, start, cold: bool, tolerance: float):
    """The first thing :func:`_solve_analytic` tries, written out in one piece because it is the common
    case: the first plane, the start's branch, the pitch nearest the start's. Returns an IKResult or None.

    The helpers it stands for (:func:`_pitch_window`, :func:`_warm_pitch`, :func:`_feasible_pose`,
    :func:`~armcli.kinematics.forward.planar_end`, :func:`~armcli.kinematics.forward.world_point`) are
    inlined with the very same arithmetic, so it agrees with them to the last bit (a session runs it every
    tick the ball moves; tests/kinematics compare the two on random targets and starts).
    """
    global _LAST_FAST
    rho = math.hypot(x, z)
    if rho < 1e-12:
        return None
    ylo, yhi = model.limits[0]
    yaw = math.atan2(-z, x)
    pr = rho
    if not cold:
        back = yaw - math.copysign(math.pi, yaw)
        if abs(back - start[0]) < abs(yaw - start[0]):
            yaw, pr = back, -rho
    if not ylo <= yaw <= yhi:
        return None
    ph = y - model.base
    branch = 1 if start[2] >= 0.0 else -1
    # _pitch_window
    span = model.wrist_sq_range[branch]
    if span is None:
        return None
    l1, l2, l3 = model.lengths
    distance = math.hypot(pr, ph)
    if distance < 1e-12:
        if not span[0] <= l3 * l3 <= span[1]:
            return None
        theta, inner, outer = 0.0, 0.0, math.pi
    else:
        denom = 2.0 * l3 * distance
        c_min = (distance * distance + l3 * l3 - span[1]) / denom
        c_max = (distance * distance + l3 * l3 - span[0]) / denom
        if c_min > 1.0 or c_max < -1.0 or c_min > c_max:
            return None
        theta = math.atan2(ph, pr)
        inner, outer = math.acos(min(c_max, 1.0)), math.acos(max(c_min, -1.0))
    q1w, q2w, q3w = start[1], start[2], start[3]
    a2 = q1w + q2w
    phi = a2 + q3w
    if not cold:
        # _warm_pitch, reusing the window's direction to the target and, when the start is the last solve's
        # pose, the planar point it reaches.
        last_model, last_angles, erw, ehw = _LAST_FAST
        if last_angles is not start or last_model is not model:
            a3 = phi
            erw = l1 * math.cos(q1w) + l2 * math.cos(a2) + l3 * math.cos(a3)
            ehw = l1 * math.sin(q1w) + l2 * math.sin(a2) + l3 * math.sin(a3)
        if erw * erw + ehw * ehw >= 1e-18 and pr * pr + ph * ph >= 1e-18:
            phi += (theta - math.atan2(ehw, erw) + math.pi) % TWO_PI - math.pi
    delta = (phi - theta + math.pi) % TWO_PI - math.pi
    size = abs(delta)
    if size < inner:
        phi = theta + math.copysign(inner, delta)
    elif size > outer:
        phi = theta + math.copysign(outer, delta)
    # _feasible_pose (and _planar_pose in it)
    wx = pr - l3 * math.cos(phi)
    wy = ph - l3 * math.sin(phi)
    c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if c2 > 1.0:
        c2 = 1.0
    elif c2 < -1.0:
        c2 = -1.0
    s2 = branch * math.sqrt(1.0 - c2 * c2)
    lo1, hi1, lo2, hi2, lo3, hi3 = model.pitch_bounds
    q2 = _wrap_window(math.atan2(s2, c2), lo2)
    q1 = _wrap_window(math.atan2(wy, wx) - math.atan2(l2 * s2, l1 + l2 * c2), lo1)
    q3 = _wrap_window(phi - q1 - q2, lo3)
    eps = LIMIT_ROUNDING_RAD
    if not (lo1 - eps <= q1 <= hi1 + eps and lo2 - eps <= q2 <= hi2 + eps and lo3 - eps <= q3 <= hi3 + eps):
        return None
    q1, q2, q3 = min(max(q1, lo1), hi1), min(max(q2, lo2), hi2), min(max(q3, lo3), hi3)
    s1 = math.sin(q1)
    a2 = q1 + q2
    s12 = math.sin(a2)
    if y >= 0.0:
        elbow_y = model.base + l1 * s1
        if elbow_y < 0.0 or elbow_y + l2 * s12 < 0.0:
            return None
    # planar_end and world_point
    a3 = a2 + q3
    er = l1 * math.cos(q1) + l2 * math.cos(a2) + l3 * math.cos(a3)
    eh = l1 * s1 + l2 * s12 + l3 * math.sin(a3)
    end = (er * math.cos(yaw), eh + model.base, -er * math.sin(yaw))
    error = math.dist(end, (x, y, z))
    if error > tolerance:
        return None
    angles = (yaw, q1, q2, q3)
    _LAST_FAST = (model, angles, er, eh)
    return IKResult(angles, end, error, 1, True, "analytic")
