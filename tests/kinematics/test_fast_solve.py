"""The analytic solver's fast path is its helpers written out in one piece: it must agree with them to the
last bit, from a cold start, a warm start and a chain of warm starts (where it reuses the last pose's planar
end), since a session's trial tables are compared byte for byte."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armcli.kinematics import analytic, default_arm
from armcli.kinematics.analytic import _fast_solve, _feasible_pose, _pitch_window
from armcli.kinematics.forward import forward_tuple, planar_end, world_point
from armcli.kinematics.results import IKResult
from armcli.kinematics.workspace import _model, _wrap_pi


def composed(model, x, y, z, start, cold, tolerance):
    """The fast path as the helpers compose it: _fast_solve as it was before it was written out."""
    rho = math.hypot(x, z)
    if rho < 1e-12:
        return None
    ylo, yhi = model.limits[0]
    yaw, pr = math.atan2(-z, x), rho
    if not cold:
        back = yaw - math.copysign(math.pi, yaw)
        if abs(back - start[0]) < abs(yaw - start[0]):
            yaw, pr = back, -rho
    if not ylo <= yaw <= yhi:
        return None
    ph = y - model.base
    branch = 1 if start[2] >= 0.0 else -1
    window = _pitch_window(model, pr, ph, branch)
    if window is None:
        return None
    theta, inner, outer = window
    phi = start[1] + start[2] + start[3]
    if not cold:
        er, eh = planar_end(model.lengths, *start[1:])
        if er * er + eh * eh >= 1e-18 and pr * pr + ph * ph >= 1e-18:
            phi += _wrap_pi(theta - math.atan2(eh, er))
    delta = _wrap_pi(phi - theta)
    if abs(delta) < inner:
        phi = theta + math.copysign(inner, delta)
    elif abs(delta) > outer:
        phi = theta + math.copysign(outer, delta)
    q = _feasible_pose(model, pr, ph, phi, branch, y >= 0.0)
    if q is None:
        return None
    er, eh = planar_end(model.lengths, *q)
    end = world_point(yaw, er, eh + model.base)
    error = math.dist(end, (x, y, z))
    return None if error > tolerance else IKResult((yaw, *q), end, error, 1, True, "analytic")


def random_pose(arm, rng):
    return tuple(float(rng.uniform(lo, hi)) for lo, hi in arm.limits_rad)


@pytest.mark.parametrize("cold", [False, True])
def test_the_fast_path_is_its_helpers_to_the_last_bit(cold):
    arm = default_arm()
    model = _model(arm)
    rng = np.random.default_rng(4)
    solved = 0
    for _ in range(3000):
        start = random_pose(arm, rng)
        near = rng.random() < 0.5  # a target near the start (the loop's case) or anywhere
        target = forward_tuple(arm, random_pose(arm, rng))
        if near:
            target = tuple(a + float(rng.normal(0, 0.01)) for a in forward_tuple(arm, start))
        mine = _fast_solve(model, *target, start, cold, 1e-9)
        assert mine == composed(model, *target, start, cold, 1e-9)
        solved += mine is not None
    assert solved > 1000  # the fast path answered often enough to be compared


def test_a_chain_of_warm_starts_reuses_the_last_planar_end_exactly():
    arm = default_arm()
    model = _model(arm)
    rng = np.random.default_rng(9)
    start = tuple(arm.home_rad)
    ball = forward_tuple(arm, start)
    hits = 0
    for _ in range(2000):
        ball = tuple(b + s for b, s in zip(ball, rng.normal(0, 0.004, 3)))
        mine = _fast_solve(model, *ball, start, False, 1e-9)
        assert mine == composed(model, *ball, start, False, 1e-9)
        if mine is not None:
            hits += analytic._LAST_FAST[1] is mine.angles_rad
            start = mine.angles_rad
        else:
            ball = forward_tuple(arm, start)
    assert hits > 1000


def test_the_reused_planar_end_belongs_to_the_pose_it_was_computed_for():
    """A stale reuse (another arm's, or a pose that is equal but not the same tuple) would show here."""
    arm = default_arm()
    model = _model(arm)
    first = _fast_solve(model, 0.6, 0.3, 0.1, tuple(arm.home_rad), False, 1e-9)
    assert first is not None and analytic._LAST_FAST[1] is first.angles_rad
    analytic._LAST_FAST = (model, first.angles_rad, 123.0, -45.0)  # a planar end that is wrong for it
    wrong = _fast_solve(model, 0.61, 0.3, 0.1, first.angles_rad, False, 1e-9)
    right = composed(model, 0.61, 0.3, 0.1, first.angles_rad, False, 1e-9)
    assert wrong != right  # the cache is used, so this test can tell a stale one
    analytic._LAST_FAST = (None, None, 0.0, 0.0)
    assert _fast_solve(model, 0.61, 0.3, 0.1, first.angles_rad, False, 1e-9) == right
    copy = tuple(list(first.angles_rad))
    analytic._LAST_FAST = (model, first.angles_rad, 123.0, -45.0)
    assert _fast_solve(model, 0.61, 0.3, 0.1, copy, False, 1e-9) == right  # equal but not the same: not reused
