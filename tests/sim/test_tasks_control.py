"""Task rules (spawning, success, timeout) and the arm controller (workspace, speed limits, floor)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armcli.errors import ArmcliError
from armcli.formats.toml_files import load_arm, load_world
from armcli.interfaces import Command
from armcli.kinematics import solve
from armcli.sim.control import ArmController
from armcli.sim.tasks import TaskRules, TrialTracker, grab_point, spawn_positions
from armcli.sim.world import WorldEvent

ARM = load_arm()
LAYOUT = load_world()
DT = 1.0 / 60.0


def test_spawns_are_reachable_free_and_seeded():
    spots = spawn_positions(ARM, LAYOUT, 200, np.random.default_rng(4))
    assert spots == spawn_positions(ARM, LAYOUT, 200, np.random.default_rng(4))
    assert spots != spawn_positions(ARM, LAYOUT, 200, np.random.default_rng(5))
    s = LAYOUT.spawn
    for x, z in spots:
        assert s.min_distance_m <= math.hypot(x, z) <= s.max_distance_m
        assert s.min_yaw_rad <= math.atan2(-z, x) <= s.max_yaw_rad
        assert not LAYOUT.blocked(x, z, LAYOUT.obj.radius_m)
        assert solve(ARM, grab_point(LAYOUT, ARM, x, z)).reachable


def test_task_rules_validate():
    with pytest.raises(ArmcliError, match="task must be 1"):
        TaskRules(task=3)
    with pytest.raises(ArmcliError, match="trials"):
        TaskRules(trials=0)
    with pytest.raises(ArmcliError, match="time limit"):
        TaskRules(time_limit_s=math.nan)


@pytest.mark.parametrize("task", [1, 2])
def test_tracker_success_and_timeout_rules(task):
    tracker = TrialTracker("P1", "keyboard", TaskRules(task=task, time_limit_s=10.0))
    tracker.start(1, 5.0, (0.5, 0.1), (0.0, 0.5, 0.0))
    assert tracker.world_event(WorldEvent(6.0, "collision", "end_effector", "obstacle")) is None
    grab = tracker.world_event(WorldEvent(7.0, "grab"))
    assert grab == ("success" if task == 1 else None)
    if task == 2:
        assert tracker.world_event(WorldEvent(8.0, "drop")) is None
        assert tracker.world_event(WorldEvent(8.3, "landed", what="floor")) is None
        assert tracker.world_event(WorldEvent(9.0, "landed", what="bin")) == "success"
    record = tracker.finish(9.0 if task == 2 else 7.0, True)
    assert record.task_time_s == pytest.approx(4.0 if task == 2 else 2.0)
    assert record.collisions == 1 and record.grab_time_s == 7.0
    assert not tracker.timed_out(14.9) and tracker.timed_out(15.0)
    timeout = tracker.finish(15.0, False)
    assert timeout.timeout and not timeout.success and timeout.task_time_s == 10.0


def test_ball_stays_in_the_workspace_and_refusals_are_counted():
    ctrl = ArmController(ARM, "ik", DT)
    refused = 0
    for _ in range(400):  # push far out along +x
        refused += not ctrl.apply(Command(ball_step_m=(0.01, 0.0, 0.0)))
    assert refused > 0
    assert math.dist(ctrl.ball, ARM.shoulder_m) <= ARM.reach_m
    for _ in range(200):  # and down into the floor
        ctrl.apply(Command(ball_step_m=(0.0, -0.01, 0.0)))
    assert ctrl.ball[1] >= ARM.end_effector_radius_m


def test_joints_move_within_speed_limits_toward_the_ik_goal():
    ctrl = ArmController(ARM, "ik", DT)
    previous = ctrl.pose
    for i in range(200):
        ctrl.apply(Command(ball_step_m=(0.0, 0.3, 0.0)) if i == 0 else Command())  # one big jump of the ball
        step = [abs(a - b) for a, b in zip(ctrl.pose, previous)]
        assert all(s <= limit * DT + 1e-12 for s, limit in zip(step, ARM.speed_limits_rad_s))
        previous = ctrl.pose
    assert math.dist(ctrl.end_effector, ctrl.ball) < 1e-9


def test_fk_rates_are_integrated_within_limits_and_the_floor_stops_the_hand():
    ctrl = ArmController(ARM, "fk", DT)
    for _ in range(600):
        ctrl.apply(Command(joint_rates_rad_s=(0.0, -0.8, 0.0, 0.0)))  # shoulder down into the floor
    assert ctrl.end_effector[1] >= ARM.end_effector_radius_m
    for _ in range(600):
        ctrl.apply(Command(joint_rates_rad_s=(5.0, 0.0, 0.0, 0.0)))
    assert ctrl.pose[0] == pytest.approx(ARM.yaw_limits_rad[1])


def test_the_solvers_end_is_its_poses_forward_kinematics_to_the_last_bit():
    """The controller takes the solver's end-effector position for the goal pose's when the arm reaches that
    pose in a tick (a session's trial tables are compared byte for byte): both paths of the solver, fast and
    full, must give exactly forward_tuple of the pose."""
    from armcli.kinematics import default_arm, forward_tuple, track

    arm = default_arm()
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(1500):
        start = tuple(float(rng.uniform(lo, hi)) for lo, hi in arm.limits_rad)
        pose = tuple(float(rng.uniform(lo, hi)) for lo, hi in arm.limits_rad)
        result = track(arm, forward_tuple(arm, pose), start)
        if result.reachable:
            assert result.position_m == forward_tuple(arm, result.angles_rad)
            checked += 1
    assert checked > 1000


def test_a_reached_goal_puts_the_end_effector_where_forward_kinematics_does():
    from armcli.kinematics import forward_tuple

    arm = load_arm()
    controller = ArmController(arm, "ik", 1 / 60)
    for _ in range(200):
        assert controller.apply(Command(ball_step_m=(0.001, 0.0005, -0.001)))
        assert controller.end_effector == pytest.approx(controller.ball, abs=0.05)
        assert controller.end_effector == forward_tuple(arm, controller.pose)  # to the last bit
    # The check above can fail: a reached goal takes its end from the cache, so a wrong one would show there.
    controller.goal_end = (9.0, 9.0, 9.0)
    controller.pose = tuple(q * (1 + 1e-12) for q in controller.goal)  # a hair from the goal: reached this tick
    controller.apply(Command())
    assert controller.pose == controller.goal and controller.end_effector == (9.0, 9.0, 9.0)
    # A yaw of +0.0 reaching a goal of -0.0: equal, yet the end effector's z is -0.0 by forward kinematics and
    # 0.0 by the goal's, and a trial table writes the two differently.
    controller.goal = (-0.0, *controller.goal[1:])
    controller.goal_end = forward_tuple(arm, controller.goal)
    controller.pose = (0.0, *(q * (1 + 1e-12) for q in controller.goal[1:]))
    controller.apply(Command())
    assert repr(controller.end_effector) == repr(forward_tuple(arm, controller.pose)) != repr(controller.goal_end)
