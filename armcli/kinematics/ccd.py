"""Cyclic Coordinate Descent, the paper's solver, and a variant that restarts when it stalls."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armcli.kinematics.analytic import _clip_pose
from armcli.kinematics.arm import ArmSpec
from armcli.kinematics.forward import forward_tuple, planar_end, planar_joints
from armcli.kinematics.results import IKResult
from armcli.kinematics.workspace import _Model, _model, _wrap_pi, _yaw_candidates


@dataclass(frozen=True)
class CCDOptions:
    """Options of the CCD solvers.

    Attributes
    ----------
    tolerance_m : float
        Stop when the end effector is this close to the target, m.
    max_iterations : int
        Sweeps (end to root over the three pitch joints) per run.
    restarts : int
        Extra runs from fixed restart poses when a run stalls (``ccd-restart``).
    stall_sweeps : int
        ``ccd-restart`` abandons a run whose error fell by less than 1% over this many sweeps.
    """

    tolerance_m: float = 1e-6
    max_iterations: int = 100
    restarts: int = 16
    stall_sweeps: int = 10


def _ccd_planar(lengths, limits, pr, ph, q, tolerance, max_iterations, stall_sweeps=0):
    """Cyclic Coordinate Descent on the arm plane, from pitches ``q``; returns (q, error, sweeps).

    Each step turns one joint so that the line from it to the end effector points at the target: the angle
    between the two lines comes from their dot product (cos theta = a.b / |a||b|, the paper's equation 1)
    and its sense from their cross product (the paper's equation 2). Joints go end to root, and each new
    angle is clipped to its limits. With ``stall_sweeps`` > 0 a run also stops when the error has not fallen
    by 1% over that many sweeps (used by the restart variant; the paper's CCD runs to the cap).
    """
    q = list(q)
    error = math.inf
    history = []
    for sweep in range(1, max_iterations + 1):
        for j in (2, 1, 0):
            # Joint positions for the current pose (shoulder at the origin).
            elbow, wrist, (ex, ey) = planar_joints(lengths, q[0], q[1], q[2])
            jx, jy = ((0.0, 0.0), elbow, wrist)[j]
            ax, ay = ex - jx, ey - jy
            bx, by = pr - jx, ph - jy
            na = math.hypot(ax, ay)
            nb = math.hypot(bx, by)
            if na < 1e-12 or nb < 1e-12:
                continue
            cos_theta = max(-1.0, min(1.0, (ax * bx + ay * by) / (na * nb)))
            theta = math.acos(cos_theta)
            if ax * by - ay * bx < 0.0:
                theta = -theta
            lo, hi = limits[j]
            q[j] = min(max(q[j] + theta, lo), hi)
        ex, ey = planar_end(lengths, q[0], q[1], q[2])
        error = math.hypot(ex - pr, ey - ph)
        if error <= tolerance:
            return q, error, sweep
        if stall_sweeps:
            history.append(error)
            if len(history) > stall_sweeps and error > 0.99 * history[-1 - stall_sweeps]:
                return q, error, sweep
    return q, error, max_iterations


def _restart_poses(spec: ArmSpec, count: int) -> list[tuple[float, float, float]]:
    """Fixed restart pitches drawn once from a seeded generator, uniform within the limits."""
    rng = np.random.default_rng(20240611)
    lows = np.array([p[0] for p in spec.pitch_limits_rad])
    highs = np.array([p[1] for p in spec.pitch_limits_rad])
    return [(float(a), float(b), float(c)) for a, b, c in rng.uniform(lows, highs, size=(count, 3))]


def _reach_seeds(model: _Model, pr: float, ph: float) -> list[tuple[float, float, float]]:
    """Two starting poses shaped by the target, for the CCD variant: the arm as a two-link chain (upper
    arm; forearm and hand in line) with the elbow bent either way to span the distance. CCD converges
    slowly from far-off poses near the edge of the workspace, and these start it close."""
    l1, l2, l3 = model.lengths
    outer = l2 + l3
    d = min(max(math.hypot(pr, ph), abs(l1 - outer) + 1e-9), l1 + outer)
    c = max(-1.0, min(1.0, (d * d - l1 * l1 - outer * outer) / (2.0 * l1 * outer)))
    theta = math.atan2(ph, pr)
    seeds = []
    for sign in (1.0, -1.0):
        q2 = sign * math.acos(c)
        q1 = theta - math.atan2(outer * math.sin(q2), l1 + outer * math.cos(q2))
        seeds.append(_clip_pose(model, (_wrap_pi(q1), q2, 0.0)))
    return seeds


def _solve_ccd(spec, x, y, z, start, cold, options: CCDOptions, name: str) -> IKResult:
    """CCD in the atan2 plane (nearest the warm yaw when warm); ``ccd-restart`` also tries fixed restart
    poses and the plane over the top, stopping a run early when it stalls."""
    model = _model(spec)
    h = y - model.base
    planes = [p for p in _yaw_candidates(model, x, z, start[0], cold) if p[2] == 0.0] or [
        _yaw_candidates(model, x, z, start[0], cold)[0]
    ]
    limits = model.limits[1:]
    first = tuple(min(max(v, lo), hi) for v, (lo, hi) in zip(start[1:], limits))
    restarting = options.restarts > 0
    if not restarting:
        planes = planes[:1]
    best: tuple[float, tuple[float, float, float, float]] = (math.inf, (start[0], first[0], first[1], first[2]))
    sweeps = 0
    for yaw, r, off in planes:
        seeds = [first]
        if restarting:
            seeds += _reach_seeds(model, r, h) + _restart_poses(spec, options.restarts)
        for seed in seeds:
            q, err, n = _ccd_planar(
                model.lengths,
                limits,
                r,
                h,
                seed,
                options.tolerance_m,
                options.max_iterations,
                options.stall_sweeps if restarting else 0,
            )
            sweeps += n
            total = math.hypot(err, off)
            if total < best[0]:
                best = (total, (yaw, q[0], q[1], q[2]))
            if err <= options.tolerance_m:
                break
        if best[0] <= options.tolerance_m:
            break
    pose = best[1]
    end = forward_tuple(spec, pose)
    error = math.dist(end, (x, y, z))
    return IKResult(pose, end, error, sweeps, error <= options.tolerance_m, name)
