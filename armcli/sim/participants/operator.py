"""The scripted participant's loop, shared by every interface: look, decide, act a reaction time later.

Each participant perceives the scene as a person at a screen would: positions with noise, worse along the
screen's depth axis, and a depth misjudgement per trial that shrinks as the end effector comes close to
the target (things side by side are easier to judge). They decide every ``decision_interval_s`` and their
actions land ``reaction_s`` later; they get faster and steadier over the trials (learning). What they do
with a decision is the interface's policy: a subclass per interface (:mod:`.keyboard`, :mod:`.joystick`,
:mod:`.depth`).

Task times come out of running this loop against the simulated arm and world, never from a formula.
Pure: the random generator is passed in; no clocks or files.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from armcli.interfaces import SETTINGS, view_axes
from armcli.kinematics import ArmSpec
from armcli.sim.layout import WorldLayout
from armcli.sim.participants.perception import Observation
from armcli.sim.participants.population import ParticipantParams
from armcli.sim.tasks import TaskRules, grab_point

#: Operators approach an object from this high above its top until within this horizontal distance, m.
HOVER_HEIGHT_M = 0.06
HOVER_RADIUS_M = 0.03
#: Operators drop once the object is this close (horizontally) to over the bin's centre, m.
DROP_TOLERANCE_M = 0.03


class ScriptedParticipant:
    """Closes the loop: observations in, timestamped device events out (an EventSource).

    Parameters
    ----------
    params : ParticipantParams
    arm, layout, rules
        What the operator knows about the task.
    settings
        The interface's settings (key map, rates, input box); default: the interface's defaults.
    rng : numpy.random.Generator
        The participant's own noise.
    dt_s : float
        The simulation tick, s.
    listener : callable, optional
        Speech through a real recogniser: ``listener(phrase)`` returns the ``(seconds after starting to
        speak, command)`` pairs it accepts. Without it, speech is heard with the participant's fixed
        misrecognition rate and latency.
    """

    #: The interface this policy drives (a key of :data:`armcli.interfaces.SETTINGS`).
    interface = ""

    def __init__(
        self,
        params: ParticipantParams,
        arm: ArmSpec,
        layout: WorldLayout,
        rules: TaskRules,
        settings,
        rng: np.random.Generator,
        dt_s: float,
        listener=None,
    ) -> None:
        self.p = params
        self.listener = listener
        self.arm = arm
        self.layout = layout
        self.rules = rules
        self.settings = settings or SETTINGS[self.interface]()
        self.rng = rng
        self.dt_s = dt_s
        self.queue: list = []
        self.sequence = 0
        self.next_decision = 0.0
        self.trial = 0
        self.grip_wait_until = 0.0
        self.busy: dict[str, float] = {}
        self.descending = False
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
        self._between_looks(t)
        out = []
        while self.queue and self.queue[0][0] <= t:
            when, _, factory, args = heapq.heappop(self.queue)
            out.append(factory(when, *args))
        return out

    def _between_looks(self, t: float) -> None:
        """What the device does between decisions (a hand keeps moving and the camera samples it)."""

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

    def _steered(self, obs: Observation) -> tuple[float, float, float]:
        """What the operator moves toward the goal: the target ball (IK interfaces), m."""
        return obs.ball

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
        ex, _, ez = self._steered(obs)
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

    # -- acting ---------------------------------------------------------------------------------------

    def _decide(self, obs: Observation) -> None:
        """One look at the scene: the interface's policy."""
        raise TypeError(f"{type(self).__name__} has no policy")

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

    def _grip(self, obs: Observation, when: float, action: str) -> None:
        """Ask for a grip action, then wait to see whether it worked before asking again."""
        if obs.t < self.grip_wait_until:
            return
        self.grip_wait_until = when + 0.5
        self._ask_grip(obs, when, action)

    def _ask_grip(self, obs: Observation, when: float, action: str) -> None:
        """The device events of a grip action at ``when`` (the interface's)."""
        raise TypeError(f"{type(self).__name__} has no grip")
