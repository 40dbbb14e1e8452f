"""Scripted participants: simulated operators that watch the scene and produce device-level input events.

Each participant perceives the scene as a person at a screen would: positions with noise, worse along the
screen's depth axis, and a depth misjudgement per trial that shrinks as the end effector comes close to
the target (things side by side are easier to judge). They decide every ``decision_interval_s`` and their
actions land ``reaction_s`` later; they get faster and steadier over the trials (learning). The policies:

keyboard
    hold the movement keys of the axes where the ball is off (one or two at a time), release them early by
    the distance the ball travels in a reaction time (anticipation), press pick when aligned.
joystick
    think in joints: the pose that would put the end effector at the goal; the base from the X axis, one
    pitch joint at a time from the Y axis (selecting it with buttons 1-3 costs time), button 4 to grip.
depth
    move the hand to the grid cells that move the ball toward the goal (the hand is sampled at the
    camera's 30 Hz with tremor, and passes through the cells between); say "pick"/"drop" (with a speech
    latency and occasional misrecognition) or show thumbs-up/down.

Task times come out of running this loop against the simulated arm and world, never from a formula.
Pure: the random generator is passed in; no clocks or files.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import asdict, dataclass

import numpy as np

from .events import Gesture, HandSample, JoyAxis, JoyButton, KeyDown, KeyUp, Speech
from .interfaces import DepthSettings, JoystickSettings, KeyboardSettings, view_axes
from .interfaces.depth import cell_centre
from .kinematics import ArmSpec, solve
from .layout import WorldLayout
from .tasks import TaskRules, grab_point

HAND_RATE_HZ = 30.0
AXES = ("right", "up", "far")
#: Operators approach an object from this high above its top until within this horizontal distance, m.
HOVER_HEIGHT_M = 0.06
HOVER_RADIUS_M = 0.03
#: A joystick operator whose arm is stuck this low lifts it with the shoulder before going on, m.
LOW_M = 0.12
#: A joystick operator switches joints once the selected one is within this of where they want it, rad.
SWITCH_RAD = 0.05
#: Operators drop once the object is this close (horizontally) to over the bin's centre, m.
DROP_TOLERANCE_M = 0.03
#: Keyboard action for driving a view axis in each direction.
AXIS_KEYS = {"right": {1: "right", -1: "left"}, "up": {1: "up", -1: "down"}, "far": {1: "far", -1: "near"}}


@dataclass(frozen=True)
class Observation:
    """What the operator sees at time ``t``: positions in m, the pose in rad."""

    t: float
    end_effector: tuple[float, float, float]
    ball: tuple[float, float, float]
    pose: tuple[float, float, float, float]
    object: tuple[float, float, float] | None
    carrying: bool
    trial: int


@dataclass(frozen=True)
class ParticipantParams:
    """One simulated operator. Times in s, distances in m."""

    participant: str
    reaction_s: float
    decision_interval_s: float
    position_noise_m: float
    depth_noise_factor: float
    deadband_m: float
    anticipation: float
    max_keys: int
    learning_amount: float
    learning_trials: float
    hand_move_s: float
    hand_jitter_m: float
    speech_latency_s: float
    misrecognition: float
    grip_mode: str
    select_s: float
    stick_time_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def draw_participant(participant: str, rng: np.random.Generator) -> ParticipantParams:
    """Draw one operator from the population (distributions chosen to span typical human figures)."""
    return ParticipantParams(
        participant=participant,
        reaction_s=float(rng.lognormal(math.log(0.28), 0.2)),
        decision_interval_s=float(rng.uniform(0.08, 0.15)),
        position_noise_m=float(rng.uniform(0.002, 0.006)),
        depth_noise_factor=float(rng.uniform(2.0, 4.0)),
        deadband_m=float(rng.uniform(0.006, 0.012)),
        anticipation=float(rng.uniform(0.8, 1.2)),
        max_keys=int(rng.choice([1, 2])),
        learning_amount=float(rng.uniform(0.2, 0.8)),
        learning_trials=float(rng.uniform(2.0, 6.0)),
        hand_move_s=float(rng.uniform(0.2, 0.4)),
        hand_jitter_m=float(rng.uniform(0.003, 0.01)),
        speech_latency_s=float(rng.uniform(0.45, 0.8)),
        misrecognition=float(rng.uniform(0.02, 0.12)),
        grip_mode=str(rng.choice(["speech", "gesture"])),
        select_s=float(rng.uniform(0.3, 0.6)),
        stick_time_s=float(rng.uniform(0.35, 0.6)),
    )


#: The longer way of saying each grip command.
SPOKEN_LONG = {"pick": "pick it up", "drop": "drop it"}


class ScriptedParticipant:
    """Closes the loop: observations in, timestamped device events out.

    Parameters
    ----------
    params : ParticipantParams
    interface : {"keyboard", "joystick", "depth"}
    arm, layout, rules
        What the operator knows about the task.
    settings
        The interface's settings (key map, rates, input box).
    rng : numpy.random.Generator
        The participant's own noise.
    dt_s : float
        The simulation tick, s.
    listener : callable, optional
        Speech through a real recogniser: ``listener(phrase)`` returns the ``(seconds after starting to
        speak, command)`` pairs it accepts. Without it, speech is heard with the participant's fixed
        misrecognition rate and latency.
    """

    def __init__(self, params: ParticipantParams, interface: str, arm: ArmSpec, layout: WorldLayout,
                 rules: TaskRules, settings, rng: np.random.Generator, dt_s: float, listener=None) -> None:
        self.p = params
        self.listener = listener
        self.interface = interface
        self.arm = arm
        self.layout = layout
        self.rules = rules
        self.settings = settings or {"keyboard": KeyboardSettings, "joystick": JoystickSettings,
                                     "depth": DepthSettings}[interface]()
        self.rng = rng
        self.dt_s = dt_s
        self.queue: list = []
        self.sequence = 0
        self.next_decision = 0.0
        self.trial = 0
        self.stick = {"x": 0.0, "y": 0.0}
        self.selected = 1
        self.busy_until = 0.0
        self.grip_wait_until = 0.0
        self.hand = [cell_centre(0, self.settings.x_range_m), cell_centre(0, self.settings.y_range_m),
                     cell_centre(0, self.settings.z_range_m)] if interface == "depth" else None
        self._tremor: list = []
        self._target, self._target_until = None, -math.inf
        self._gain, self._gain_trial = 0.0, None
        self.segments: dict[str, list] = {axis: [] for axis in AXES}
        self.busy: dict[str, float] = {}
        self.blocked: dict[int, float] = {}
        self.descending = False
        self.last_seen = (0.0, (0.0, 0.0, 0.0))
        self.next_sample = 0.0
        self.bias = np.zeros(3)

    # -- timing and events ----------------------------------------------------------------------------

    def _emit(self, t: float, event_factory, *args) -> None:
        heapq.heappush(self.queue, (t, self.sequence, event_factory, args))
        self.sequence += 1

    def _factor(self) -> float:
        """Learning: early trials are slower and noisier, settling toward the participant's best."""
        return 1.0 + self.p.learning_amount * math.exp(-(max(self.trial, 1) - 1) / self.p.learning_trials)

    def wants_observation(self, t: float) -> bool:
        return t >= self.next_decision

    def events_until(self, t: float, observation: Observation | None) -> list:
        """Decide if it is time to, then return every event due by ``t``, in time order."""
        if observation is not None:
            if observation.trial != self.trial:
                self._new_trial(observation)
            self._decide(observation)
            jitter = self.rng.uniform(0.8, 1.2)
            self.next_decision = t + self.p.decision_interval_s * jitter
        if self.hand is not None and t >= self.next_sample:
            self._sample_hand(t)
        out = []
        while self.queue and self.queue[0][0] <= t:
            when, _, factory, args = heapq.heappop(self.queue)
            out.append(factory(when, *args))
        return out

    def _new_trial(self, obs: Observation) -> None:
        self.trial = obs.trial
        self.grip_wait_until = 0.0
        self.busy = {}
        self.descending = False
        # A fresh misjudgement of depth for the new object, along the screen's depth axis.
        forward, _ = view_axes(0.0)
        sigma = self.p.position_noise_m * self.p.depth_noise_factor * 4.0 * self._factor()
        self.bias = np.array(forward) * self.rng.normal(0.0, sigma)

    # -- perception -----------------------------------------------------------------------------------

    def _goal(self, obs: Observation) -> np.ndarray | None:
        """Where the end effector should go now: the object's top, or above the bin when carrying."""
        if obs.carrying:
            b = self.layout.bin
            height = b.wall_height_m + self.layout.obj.height_m + self.arm.end_effector_radius_m + 0.05
            return np.array([b.x_m, height, b.z_m])
        if obs.object is None:
            return None
        x, _, z = obs.object
        goal = np.array(grab_point(self.layout, self.arm, x, z))
        # Come in from above: hover over the object until roughly over it, then go down onto it (and only
        # climb back to hover height when well off to the side again).
        ex, _, ez = obs.ball if self.interface != "joystick" else obs.end_effector
        off = math.hypot(x - ex, z - ez)
        if off < HOVER_RADIUS_M:
            self.descending = True
        elif off > 2.0 * HOVER_RADIUS_M:
            self.descending = False
        if not self.descending:
            goal[1] += HOVER_HEIGHT_M
        return goal

    def _perceived_error(self, obs: Observation, reference) -> np.ndarray | None:
        """Goal minus ``reference`` as the operator judges it (noise, depth misjudgement), m."""
        goal = self._goal(obs)
        if goal is None:
            return None
        true = goal - np.asarray(reference)
        distance = math.sqrt(true[0] * true[0] + true[1] * true[1] + true[2] * true[2])
        sigma = self.p.position_noise_m * self._factor()
        # Isotropic noise plus extra noise along the screen's depth axis (forward, +X in the default view);
        # one draw of four normals per look.
        n = self.rng.standard_normal(4) * sigma
        n[0] += n[3] * self.p.depth_noise_factor
        # The misjudgement fades as the two things come side by side.
        near, fade = min(1.0, distance / 0.05 + 0.2), min(1.0, distance / 0.15)
        return true + n[:3] * near + self.bias * fade

    # -- policies -------------------------------------------------------------------------------------

    def _decide(self, obs: Observation) -> None:
        if self.interface == "keyboard":
            self._keyboard(obs)
        elif self.interface == "joystick":
            self._joystick(obs)
        else:
            self._depth(obs)

    def _act_time(self, obs: Observation) -> float:
        return obs.t + self.p.reaction_s * self._factor()

    def _aligned(self, error: np.ndarray, carrying: bool = False) -> bool:
        """Close enough to act: within the deadband to grab; over the bin to drop (anywhere well inside its
        walls, and roughly at the planned height)."""
        if carrying:
            return bool(math.hypot(error[0], error[2]) < DROP_TOLERANCE_M and abs(error[1]) < 2 * DROP_TOLERANCE_M)
        return bool(np.all(np.abs(error) < self.p.deadband_m))

    def _view_components(self, error: np.ndarray) -> dict[str, float]:
        forward, side = view_axes(0.0)
        return {"right": float(error @ side), "up": float(error[1]), "far": float(error @ forward)}

    # Ball-moving interfaces (keyboard, depth) share one planner: per view axis a list of segments
    # (start, until, direction) saying which way the operator drives that axis from when to when.

    def _direction_at(self, axis: str, t: float) -> int:
        for start, until, direction in reversed(self.segments[axis]):
            if start <= t:
                return direction if t < until else 0
        return 0

    def _plan_axes(self, obs: Observation, error: np.ndarray, act: float) -> dict[str, tuple[float, float, int]]:
        """Decide each axis: hold the control toward a far target, to be released early by the distance the
        ball covers in a reaction time (anticipation); a short pulse timed to cover a near one; nothing
        within the deadband. An axis whose pulse is under way is left alone until its effect shows. At most
        ``max_keys`` axes are driven at once, the largest errors first. Returns the new segments by axis."""
        comps = self._view_components(error)
        speed = self.settings.step_m / self.dt_s
        reaction = self.p.reaction_s * self._factor()
        # The ball goes on moving for a reaction time plus the wait for the next look (plus, for a hand,
        # the time it takes to leave the cell).
        brake = self.p.anticipation * speed * (reaction + self.p.decision_interval_s + self._hand_delay())
        wanted = {}
        for axis in AXES:
            if obs.t < self.busy.get(axis, -1.0):
                continue
            size = abs(comps[axis])
            direction = 1 if comps[axis] > 0 else -1
            if size > brake:
                wanted[axis] = (size, math.inf, direction)
            elif size > self.p.deadband_m * 0.6:
                length = size / speed * self.rng.uniform(0.7, 1.2)
                wanted[axis] = (size, act + self._pulse_length(length), direction)
            else:
                wanted[axis] = (size, act, 0)
        locked = sum(1 for a in AXES if a not in wanted and self._direction_at(a, act) != 0)
        ranked = sorted(((w[0], a) for a, w in wanted.items() if w[2] != 0), reverse=True)
        chosen = {a for _, a in ranked[: max(self.p.max_keys - locked, 0)]}
        plan = {}
        for axis, (_, until, direction) in wanted.items():
            if direction != 0 and axis not in chosen:
                until, direction = act, 0
            current = self._direction_at(axis, act)
            if direction == current and (until == math.inf or direction == 0):
                continue  # keep doing what this axis does
            plan[axis] = (act, until, direction)
            self.segments[axis].append((act, until, direction))
            self._target_until = -math.inf  # the hand's plan changed
            if direction != 0 and until != math.inf:
                self.busy[axis] = until + reaction
            elif direction == 0 or current != 0:
                self.busy[axis] = act + reaction  # stopped or turned round: watch where it ends up first
        return plan

    def _pulse_length(self, moving_s: float) -> float:
        """How long to drive an axis for the ball to move for ``moving_s``. A key acts at once; a hand
        only moves the ball once it has crossed into the next cell, about 0.7 of its time constant after
        it starts (and stops as long after it turns back), so a pulse shorter than that does nothing."""
        if self.interface != "depth":
            return max(moving_s, 2 * self.dt_s)
        entry = self._hand_delay()
        return max(moving_s + 0.5 * entry, 1.5 * entry)

    def _hand_delay(self) -> float:
        """Time for the hand to cross from a cell's centre into the next cell, s (0 for other devices)."""
        if self.interface != "depth":
            return 0.0
        return 0.7 * self.p.hand_move_s * self._factor() / 3.0

    def _keyboard(self, obs: Observation) -> None:
        act = self._act_time(obs)
        error = self._perceived_error(obs, obs.ball)
        if error is None:
            return
        keys = self.settings.keys
        before = {axis: self._direction_at(axis, act) for axis in AXES}
        for axis, (start, until, direction) in self._plan_axes(obs, error, act).items():
            if before[axis] != 0 and before[axis] != direction:
                self._emit(start, KeyUp, keys[AXIS_KEYS[axis][before[axis]]])
            if direction != 0:
                key = keys[AXIS_KEYS[axis][direction]]
                if before[axis] != direction:
                    self._emit(start, KeyDown, key)
                if until != math.inf:
                    self._emit(until, KeyUp, key)
        self._maybe_grip(obs, error, act)

    def _maybe_grip(self, obs: Observation, error: np.ndarray, act: float) -> None:
        idle = all(self._direction_at(a, act) == 0 and act >= self.busy.get(a, -1.0) for a in AXES)
        arrived = math.dist(obs.end_effector, obs.ball) < 0.006
        if idle and self._aligned(error, obs.carrying) and arrived:
            self._grip(obs, act, "drop" if obs.carrying else "pick")

    def _grip(self, obs: Observation, when: float, action: str) -> None:
        """Ask for a grip action, then wait to see whether it worked before asking again."""
        if obs.t < self.grip_wait_until:
            return
        self.grip_wait_until = when + 0.5
        if self.interface == "keyboard":
            key = self.settings.keys[action]
            self._emit(when, KeyDown, key)
            self._emit(when + 0.08, KeyUp, key)
        elif self.interface == "joystick":
            self._emit(when, JoyButton, 4, True)
            self._emit(when + 0.1, JoyButton, 4, False)
        elif self.p.grip_mode == "speech" and self.listener is not None:
            phrase = action if self.rng.random() < 0.5 else SPOKEN_LONG[action]
            heard = self.listener(phrase)
            for delay, command in heard:
                self._emit(when + delay, Speech, command)
            # Not understood (or understood late): they wait, see nothing happen, and say it again.
            self.grip_wait_until = when + max((d for d, _ in heard), default=1.0) + 0.5
        elif self.p.grip_mode == "speech":
            heard = action
            if self.rng.random() < self.p.misrecognition:
                heard = str(self.rng.choice(["", "drop" if action == "pick" else "pick", "kick", "stop"]))
            when += self.p.speech_latency_s
            self.grip_wait_until = when + 0.5
            if heard:
                self._emit(when, Speech, heard)
        else:
            when += 0.35  # forming the gesture and holding it until it is recognised
            self.grip_wait_until = when + 0.5
            gesture = "thumbs_up" if action == "pick" else "thumbs_down"
            if self.rng.random() < self.p.misrecognition / 3:
                gesture = "unknown"
            self._emit(when, Gesture, gesture)

    def _joystick(self, obs: Observation) -> None:
        act = self._act_time(obs)
        if act < self.busy_until:
            return
        error = self._perceived_error(obs, obs.end_effector)
        if error is None:
            self._stick(0.0, 0.0, act)
            return
        perceived_goal = np.asarray(obs.end_effector) + error
        # The pose they picture for the goal: the arm's usual shape (a cold solve), not a warm one.
        desired = list(solve(self.arm, perceived_goal).angles_rad)
        self._notice_blocked(obs)
        if any(obs.t < until for until in self.blocked.values()) and obs.end_effector[1] < LOW_M:
            desired[1:] = obs.pose[1:]
            desired[1] = obs.pose[1] + 0.4  # stuck low against the floor: lift with the shoulder first
        joint_error = [d - q for d, q in zip(desired, obs.pose)]
        st = self.settings
        tolerance = 0.01
        x = self._deflection(joint_error[0], st.yaw_rate_rad_s, tolerance, self.stick["x"])
        pitch = sorted(((abs(e) * (0.2 if obs.t < self.blocked.get(j, -1.0) else 1.0), j)
                        for j, e in enumerate(joint_error[1:], start=1) if abs(e) > tolerance), reverse=True)
        current = abs(joint_error[self.selected])
        if self._aligned(error, obs.carrying):
            self._stick(0.0, 0.0, act)
            self._grip(obs, act, "drop" if obs.carrying else "pick")
            return
        # Finish the joint in hand before switching, unless another is much further off.
        if pitch and pitch[0][1] != self.selected and (current < SWITCH_RAD or pitch[0][0] > 2.0 * current):
            # Switching joints: let go of the stick, press the button, then carry on.
            joint = pitch[0][1]
            self._stick(0.0, 0.0, act)
            self._emit(act + 0.05, JoyButton, joint, True)
            self._emit(act + 0.15, JoyButton, joint, False)
            self.selected = joint
            self.busy_until = act + self.p.select_s * self._factor()
            return
        y = -self._deflection(joint_error[self.selected], st.joint_rate_rad_s, tolerance, -self.stick["y"])
        self._stick(x, y, act)

    def _notice_blocked(self, obs: Observation) -> None:
        """A joint pushed for a while without the arm moving (the floor stops it) is set aside for a bit."""
        moved = math.dist(obs.end_effector, self.last_seen[1]) > 0.002
        if moved or self.stick["y"] == 0.0:
            self.last_seen = (obs.t, obs.end_effector)
        elif obs.t - self.last_seen[0] > 0.6:
            self.blocked[self.selected] = obs.t + 2.0
            self.last_seen = (obs.t, obs.end_effector)

    def _deflection(self, error_rad: float, full_rate: float, tolerance: float, current: float) -> float:
        """Stick deflection (beyond the dead zone) that closes ``error_rad`` in the stick time, let go early
        by what the joint turns in a reaction time at its present speed (``current`` deflection, signed)."""
        if abs(error_rad) <= tolerance:
            return 0.0
        dz = self.settings.dead_zone
        moving = max(abs(current) - dz, 0.0) / (1.0 - dz) * full_rate
        if current * error_rad > 0:
            coast = moving * (self.p.reaction_s * self._factor() + self.p.decision_interval_s) * self.p.anticipation
            if abs(error_rad) <= coast:
                return 0.0
        wanted = min(abs(error_rad) / (full_rate * self.p.stick_time_s), 1.0)
        return math.copysign(dz + (1.0 - dz) * wanted, error_rad)

    def _stick(self, x: float, y: float, when: float) -> None:
        for axis, value in (("x", x), ("y", y)):
            if abs(value - self.stick[axis]) > 0.05 or (value == 0.0 and self.stick[axis] != 0.0):
                self._emit(when, JoyAxis, axis, round(value, 3))
                self.stick[axis] = value

    def _depth(self, obs: Observation) -> None:
        act = self._act_time(obs)
        error = self._perceived_error(obs, obs.ball)
        if error is None:
            return
        self._plan_axes(obs, error, act)
        self._maybe_grip(obs, error, act)

    def _hand_target(self, t: float) -> tuple[float, float, float]:
        """Where the hand is headed at time ``t``: the centre of the cell the planned directions name."""
        st = self.settings
        right, up, far = (self._direction_at(a, t) for a in AXES)
        # Far is toward the camera, i.e. the low-z cell.
        return (cell_centre(right, st.x_range_m), cell_centre(up, st.y_range_m), cell_centre(-far, st.z_range_m))

    def _next_change(self, t: float) -> float:
        """When the planned hand target next changes after ``t``: a pulse ends or a planned segment starts."""
        soonest = math.inf
        for axis in AXES:
            for start, until, _ in reversed(self.segments[axis]):
                if start > t:
                    soonest = min(soonest, start)
                    continue
                if t < until:
                    soonest = min(soonest, until)
                break
        return soonest

    def _jitter(self) -> tuple[float, float, float]:
        """Hand tremor for one camera frame, m (drawn in blocks: one generator call per 256 frames)."""
        if not self._tremor:
            block = self.rng.normal(0.0, self.p.hand_jitter_m, size=(256, 3)).tolist()
            self._tremor = block[::-1]
        return self._tremor.pop()

    def _sample_hand(self, t: float) -> None:
        """The hand moves toward its goal (a first-order lag) and the camera samples it at 30 Hz."""
        period = 1.0 / HAND_RATE_HZ
        while self.next_sample <= t:
            ts = self.next_sample
            if self._gain_trial != self.trial:  # the hand's speed changes with learning, trial by trial
                self._gain = 1.0 - math.exp(-period / (self.p.hand_move_s * self._factor() / 3.0))
                self._gain_trial = self.trial
            gain = self._gain
            if ts >= self._target_until:
                self._target, self._target_until = self._hand_target(ts), self._next_change(ts)
            target = self._target
            hand = self.hand
            jitter = self._jitter()
            for i in range(3):
                hand[i] += (target[i] - hand[i]) * gain
            # The camera reports to 0.1 mm (finer than its noise), which also keeps recordings small.
            self._emit(ts, HandSample, round(hand[0] + jitter[0], 4), round(hand[1] + jitter[1], 4),
                       round(hand[2] + jitter[2], 4))
            self.next_sample = round((ts + period) * HAND_RATE_HZ) / HAND_RATE_HZ
