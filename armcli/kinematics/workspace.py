"""The workspace: the planes a target lies in (the yaw), the numbers the solvers derive once per arm, and
the exactly nearest reachable point on the boundary arcs of the planar workspace."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armcli.kinematics.arm import TWO_PI, ArmSpec


def _nearest_in_window(angle: float, lo: float, hi: float) -> float:
    """The representative of ``angle`` (mod 2 pi) inside [lo, hi], or the nearer end of it."""
    k = math.floor((angle - lo) / TWO_PI)
    a = angle - k * TWO_PI  # now in [lo, lo + 2 pi)
    if a <= hi:
        return a
    # Outside the window: the closer end, measured around the circle.
    return hi if (a - hi) <= (lo + TWO_PI - a) else lo


def _wrap_pi(angle: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class _BoundaryArcs:
    """Circular arcs whose union contains the boundary of the planar workspace.

    The workspace is the image of the joint box under planar forward kinematics. Its boundary lies on images
    of critical points: links collinear (interior), two free joints with parallel columns (a face), or two
    joints at limits (an edge). Each such family has one joint free and traces a circular arc.
    """

    # q1 free: end = R(q1) * v, v in the link-1 frame as complex numbers; fixed (q2, q3) per arc.
    shoulder_v: np.ndarray  # complex, (A,)
    shoulder_q23: np.ndarray  # (A, 2)
    # q2 free, q1 at a limit: end = elbow + R(q1 + q2) * k
    elbow_q1: np.ndarray  # (B,)
    elbow_q3: np.ndarray  # (B,)
    elbow_k: np.ndarray  # complex, (B,)
    # q3 free, q1 and q2 at limits: end = wrist + R(q1 + q2 + q3) * l3
    wrist_q12: np.ndarray  # (C, 2)


@dataclass(frozen=True)
class _Model:
    lengths: tuple[float, float, float]
    base: float
    limits: tuple[tuple[float, float], ...]  # 4 joints
    pitch_bounds: tuple[float, float, float, float, float, float]  # lo1, hi1, lo2, hi2, lo3, hi3
    home: tuple[float, float, float, float]
    # Per elbow branch (+1, -1): range of |wrist - shoulder|^2 allowed by the elbow limits, or None if empty.
    wrist_sq_range: dict[int, tuple[float, float] | None]
    arcs: _BoundaryArcs


def _model(spec: ArmSpec) -> _Model:
    """Derived numbers of ``spec``, computed once and kept on the (immutable) spec."""
    cached = spec.__dict__.get("_model")
    if cached is None:
        cached = _build_model(spec)
        object.__setattr__(spec, "_model", cached)
    return cached


def _build_model(spec: ArmSpec) -> _Model:
    l1, l2, l3 = spec.link_lengths_m
    (lo1, hi1), (lo2, hi2), (lo3, hi3) = spec.pitch_limits_rad
    ranges: dict[int, tuple[float, float] | None] = {}
    for branch in (1, -1):
        # Elbow angle within this branch's half-turn and within the limits.
        a, b = (max(lo2, 0.0), min(hi2, math.pi)) if branch > 0 else (max(lo2, -math.pi), min(hi2, 0.0))
        if a > b:
            ranges[branch] = None
            continue
        cos_values = (math.cos(a), math.cos(b))
        c_lo, c_hi = sorted(cos_values)
        ranges[branch] = (l1 * l1 + l2 * l2 + 2 * l1 * l2 * c_lo, l1 * l1 + l2 * l2 + 2 * l1 * l2 * c_hi)
    return _Model(
        lengths=(l1, l2, l3),
        base=spec.base_height_m,
        limits=spec.limits_rad,
        pitch_bounds=(lo1, hi1, lo2, hi2, lo3, hi3),
        home=spec.home_rad,
        wrist_sq_range=ranges,
        arcs=_boundary_arcs(spec),
    )


def _critical_angles(lo: float, hi: float, extra: Sequence[float] = ()) -> list[float]:
    """Limits plus the given special angles (mod 2 pi) that fall inside [lo, hi]."""
    out = [lo, hi]
    for a in (0.0, math.pi, *extra):
        k = math.ceil((lo - a) / TWO_PI)
        candidate = a + k * TWO_PI
        while candidate <= hi:
            out.append(candidate)
            candidate += TWO_PI
    return sorted(set(out))


def _boundary_arcs(spec: ArmSpec) -> _BoundaryArcs:
    l1, l2, l3 = spec.link_lengths_m
    (lo1, hi1), (lo2, hi2), (lo3, hi3) = spec.pitch_limits_rad
    crit2 = _critical_angles(lo2, hi2)
    crit3 = _critical_angles(lo3, hi3)
    pairs: list[tuple[float, float]] = [(a, b) for a in crit2 for b in crit3]
    # Face q3 fixed: shoulder, elbow and end collinear -> q2 = -arg(l2 + l3 e^{i q3}) (+ pi).
    for q3 in (lo3, hi3):
        base_angle = -math.atan2(l3 * math.sin(q3), l2 + l3 * math.cos(q3))
        for q2 in _critical_angles(lo2, hi2, (base_angle, base_angle + math.pi)):
            pairs.append((q2, q3))
    # Face q2 fixed: shoulder, wrist and end collinear -> q2 + q3 = arg(l1 + l2 e^{i q2}) (+ pi).
    for q2 in (lo2, hi2):
        s = math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        for q3 in _critical_angles(lo3, hi3, (s - q2, s - q2 + math.pi)):
            pairs.append((q2, q3))
    pairs = sorted(set(pairs))
    q23 = np.array(pairs)
    v = l1 + l2 * np.exp(1j * q23[:, 0]) + l3 * np.exp(1j * q23.sum(axis=1))
    elbow = [(q1, q3) for q1 in (lo1, hi1) for q3 in crit3]
    e = np.array(elbow)
    return _BoundaryArcs(
        shoulder_v=v,
        shoulder_q23=q23,
        elbow_q1=e[:, 0],
        elbow_q3=e[:, 1],
        elbow_k=l2 + l3 * np.exp(1j * e[:, 1]),
        wrist_q12=np.array([(q1, q2) for q1 in (lo1, hi1) for q2 in (lo2, hi2)]),
    )


def _clamp_into(angle: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Vectorised :func:`_nearest_in_window`."""
    k = np.floor((angle - lo) / TWO_PI)
    a = angle - k * TWO_PI
    inside = a <= hi
    nearer_hi = (a - hi) <= (lo + TWO_PI - a)
    return np.where(inside, a, np.where(nearer_hi, hi, lo))


def _nearest_on_boundary(model: _Model, pr: float, ph: float) -> tuple[float, tuple[float, float, float]]:
    """Exactly nearest reachable planar point to (pr, ph) (relative to the shoulder) when it lies outside.

    Returns
    -------
    distance : float
        Distance from the point to the nearest point on the boundary arcs, m.
    pose : (q1, q2, q3)
        Pitch angles that reach that nearest point, rad.
    """
    arcs = model.arcs
    (lo1, hi1), (lo2, hi2), (lo3, hi3) = model.limits[1:]
    l1, l2, l3 = model.lengths
    p = complex(pr, ph)
    candidates: list[np.ndarray] = []
    # q1 free: ideal q1 = arg(p) - arg(v).
    q1 = _clamp_into(np.angle(p) - np.angle(arcs.shoulder_v), lo1, hi1)
    candidates.append(np.column_stack([q1, arcs.shoulder_q23]))
    # q2 free around the elbow.
    elbow = l1 * np.exp(1j * arcs.elbow_q1)
    q2 = _clamp_into(np.angle(p - elbow) - arcs.elbow_q1 - np.angle(arcs.elbow_k), lo2, hi2)
    candidates.append(np.column_stack([arcs.elbow_q1, q2, arcs.elbow_q3]))
    # q3 free around the wrist.
    a1, a2 = arcs.wrist_q12[:, 0], arcs.wrist_q12[:, 1]
    wrist = l1 * np.exp(1j * a1) + l2 * np.exp(1j * (a1 + a2))
    q3 = _clamp_into(np.angle(p - wrist) - a1 - a2, lo3, hi3)
    candidates.append(np.column_stack([a1, a2, q3]))
    poses = np.concatenate(candidates)
    c1 = poses[:, 0]
    c12 = c1 + poses[:, 1]
    c123 = c12 + poses[:, 2]
    ends = l1 * np.exp(1j * c1) + l2 * np.exp(1j * c12) + l3 * np.exp(1j * c123)
    d = np.abs(ends - p)
    best = int(np.argmin(d))  # first minimum: deterministic
    q = poses[best]
    return float(d[best]), (float(q[0]), float(q[1]), float(q[2]))


def _yaw_candidates(model: _Model, x: float, z: float, warm_yaw: float, cold: bool = False):
    """Planes to try, best first: (yaw, signed horizontal coordinate r, off-plane distance).

    From a warm start the plane whose yaw is nearer the warm yaw comes first, so that a target passing over
    the base does not swing the arm round; from a cold start the forward plane (r >= 0) comes first.
    """
    lo, hi = model.limits[0]
    rho = math.hypot(x, z)
    if rho < 1e-12:
        return [(min(max(warm_yaw, lo), hi), 0.0, 0.0)]
    forward_yaw = math.atan2(-z, x)
    if lo <= forward_yaw <= hi and lo <= forward_yaw - math.copysign(math.pi, forward_yaw) <= hi:
        # Both sides allowed: forward first unless the warm yaw is nearer the side over the top.
        back_yaw = forward_yaw - math.copysign(math.pi, forward_yaw)
        forward_plane, back_plane = (forward_yaw, rho, 0.0), (back_yaw, -rho, 0.0)
        # Raw differences, not wrapped: the base turns within its limits and cannot wrap past them.
        if not cold and abs(back_yaw - warm_yaw) < abs(forward_yaw - warm_yaw):
            return [back_plane, forward_plane]
        return [forward_plane, back_plane]
    planes = []
    for yaw, r in ((forward_yaw, rho), (forward_yaw + math.pi, -rho)):
        y = _nearest_in_window(yaw, lo, hi)
        if abs(_wrap_pi(y - yaw)) < 1e-12:
            planes.append((y, r, 0.0))
    # Prefer the plane whose yaw is closest to the warm start: no flip over the top for nearby targets.
    if not cold:
        planes.sort(key=lambda p: abs(p[0] - warm_yaw))
    if len(planes) < 2:
        # A yaw limit rules a side out: the nearest reachable point may lie in a limit plane.
        for y in (lo, hi):
            delta = forward_yaw - y
            planes.append((y, rho * math.cos(delta), abs(rho * math.sin(delta))))
    return planes
