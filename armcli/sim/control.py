"""The arm controller: commands in, joint angles out, within the joint limits and speed limits.

IK interfaces move a target ball; the ball stays inside the reachable workspace and above the floor (a step
that would leave it is refused and counted as an IK failure), IK runs warm-started from the last solution,
and the joints move toward that solution no faster than their speed limits. The FK interface integrates
joint rates. Pure: no physics, files or clocks.
"""

from __future__ import annotations

import math

from armcli.interfaces.command import Command
from armcli.kinematics import ArmSpec, forward_tuple, track

#: The ball (the end-effector centre) is kept this far above touching the floor, m.
FLOOR_CLEARANCE_M = 0.002


class ArmController:
    """Joint state of the arm and the target ball, advanced one tick at a time.

    Parameters
    ----------
    arm : ArmSpec
    kind : {"ik", "fk"}
    dt_s : float
        Tick length, s.
    """

    def __init__(self, arm: ArmSpec, kind: str, dt_s: float) -> None:
        self.arm = arm
        self.kind = kind
        self.dt_s = dt_s
        self.limits = arm.limits_rad
        self.max_step = tuple(rate * dt_s for rate in arm.speed_limits_rad_s)
        self.floor_y = arm.end_effector_radius_m + FLOOR_CLEARANCE_M
        self.shoulder = arm.shoulder_m
        self.reach = arm.reach_m
        self.reset()

    def reset(self) -> None:
        """Back to the home pose, the ball on the end effector."""
        self.pose = tuple(self.arm.home_rad)
        self.goal = self.pose
        #: Where the goal pose puts the end effector when the solver said so (its forward kinematics to the
        #: last bit; tests/sim/test_tasks_control.py checks that), else None: the arm often reaches its goal in a tick.
        self.goal_end: tuple[float, float, float] | None = None
        self.ball = forward_tuple(self.arm, self.pose)
        self.end_effector = self.ball

    def apply(self, command: Command) -> bool:
        """Advance one tick under ``command``; returns False when an IK step was refused."""
        ok = True
        if self.kind == "ik":
            step = command.ball_step_m
            if step[0] or step[1] or step[2]:
                ok = self._move_ball(step)
        elif command.joint_rates_rad_s is not None:
            dt = self.dt_s
            self.goal = tuple(
                min(max(q + rate * dt, lo), hi)
                for q, rate, (lo, hi) in zip(self.pose, command.joint_rates_rad_s, self.limits)
            )
            self.goal_end = None
        self._move_joints()
        return ok

    def _move_ball(self, step) -> bool:
        bx, by, bz = self.ball
        target = (bx + step[0], max(by + step[1], self.floor_y), bz + step[2])
        if math.dist(target, self.shoulder) > self.reach:
            return False  # beyond the arm's reach: no need to ask the solver
        result = track(self.arm, target, self.goal)
        if not result.reachable:
            return False
        self.ball = target
        self.goal = result.angles_rad
        self.goal_end = result.position_m
        return True

    def _move_joints(self) -> None:
        pose, goal = self.pose, self.goal
        if pose == goal:
            return
        m0, m1, m2, m3 = self.max_step
        new = (
            pose[0] + min(max(goal[0] - pose[0], -m0), m0),
            pose[1] + min(max(goal[1] - pose[1], -m1), m1),
            pose[2] + min(max(goal[2] - pose[2], -m2), m2),
            pose[3] + min(max(goal[3] - pose[3], -m3), m3),
        )
        # Equal angles that are not zero are the same bits (a +0.0 yaw and the goal's -0.0 are equal, but put the
        # end effector's z at 0.0 and -0.0, which a trial table writes differently).
        goal_end = self.goal_end
        end = goal_end if goal_end is not None and new == goal and 0.0 not in new else forward_tuple(self.arm, new)
        if self.kind == "fk" and end[1] < self.floor_y:
            self.goal = pose  # the floor stops the end effector
            return
        self.pose = new
        self.end_effector = end
