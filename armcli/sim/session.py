"""Run one session: input source -> interface -> controller -> world -> trial records.

The source is a scripted participant (which watches the scene and reacts) or a recording (which replays the
same events). Either way events reach the interface on the first tick at or after their time stamp, so a
scripted session saved as a recording replays to identical trial records.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from armcli.errors import ArmcliError
from armcli.interfaces import INTERFACES, make_interface
from armcli.kinematics import ArmSpec
from armcli.sim.control import ArmController
from armcli.sim.layout import WorldLayout
from armcli.sim.participants import (
    STREAM_NOISE,
    STREAM_SESSION_PARAMS,
    Observation,
    ParticipantParams,
    Population,
    draw_participant,
    make_participant,
    participant_rng,
)
from armcli.sim.tasks import TaskRules, TrialRecord, TrialTracker, spawn_positions
from armcli.sim.world import World

DEFAULT_DT_S = 1.0 / 60.0
#: The simulation step's bounds, s: below 0.1 ms a session would take hours; above 0.1 s a hand's
#: movement is no longer followed.
MIN_DT_S = 1e-4
MAX_DT_S = 0.1


@dataclass(frozen=True)
class SessionConfig:
    """What a session runs: interface, task rules, who, the seed (object positions and the participant's
    parameters and noise all derive from it) and the simulation step."""

    interface: str
    rules: TaskRules = field(default_factory=TaskRules)
    participant: str = "P01"
    seed: int = 0
    dt_s: float = DEFAULT_DT_S
    #: Trials the participant did before this session: in the whole study, and with this interface (a
    #: scripted participant's practice carries over; see ScriptedParticipant._factor).
    practice: tuple[int, int] = (0, 0)
    #: The first trial this session runs (a session continued after a stop runs the rest: the same object
    #: positions, since they derive from the seed for every trial).
    first_trial: int = 1
    #: The last trial this session runs (None: ``rules.trials``). A segment of a continued session replays
    #: only the trials it completed, so that its replay stops where the segment stopped.
    last_trial: int | None = None

    def __post_init__(self) -> None:
        if self.interface not in INTERFACES:
            raise ArmcliError(f"unknown interface {self.interface!r}; choose one of: {', '.join(INTERFACES)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ArmcliError(f"seed must be a whole number >= 0, got {self.seed!r}")
        if not (isinstance(self.dt_s, (int, float)) and MIN_DT_S <= self.dt_s <= MAX_DT_S):
            raise ArmcliError(f"time step must be in [{MIN_DT_S:g}, {MAX_DT_S:g}] s, got {self.dt_s!r}")
        if type(self.first_trial) is not int or not 1 <= self.first_trial <= self.rules.trials:
            raise ArmcliError(
                f"first trial must be a whole number from 1 to {self.rules.trials}, got {self.first_trial!r}"
            )
        last = self.last_trial
        if last is not None and (type(last) is not int or not self.first_trial - 1 <= last <= self.rules.trials):
            raise ArmcliError(
                f"last trial must be a whole number from {self.first_trial - 1} to {self.rules.trials}, got {last!r}"
            )

    @property
    def final_trial(self) -> int:
        """The last trial this session runs (``last_trial``, else ``rules.trials``)."""
        return self.rules.trials if self.last_trial is None else self.last_trial


@dataclass
class SessionResult:
    """Trial records and the input events as delivered (a recording), with what made them.

    Attributes
    ----------
    config, arm, layout
        What the session ran.
    trials : list of TrialRecord
    events : list of input events
        In delivery order; written out, they are the session's recording.
    simulated_s : float
        Simulated time at the end, s.
    camera : list of (t, yaw_rad, pitch_rad, distance_m)
        The keyboard camera's pose each time it changed.
    params : ParticipantParams or None
        The scripted participant (None for a recording or a live device).
    listener : dict or None
        The voice and recogniser a scripted participant spoke through, if any.
    moments : list of (t, trial, what)
        Grabs (every one: in task 2 a trial may drop the object off the bin and grab it again), failed grabs
        (a pick that touched nothing), collisions and landings, s.
    settings : interface settings
        The interface's settings the session ran with (a recording's header keeps them by value).
    input_times : list of (happened_t, arrived_t), or None
        A live device's own times for each of ``events`` (in step with it), s: when the input happened by the
        device's clock and when it reached armcli; each event's ``t`` is the tick it was applied at.
    """

    config: SessionConfig
    arm: ArmSpec
    layout: WorldLayout
    trials: list[TrialRecord]
    events: list
    simulated_s: float
    camera: list = field(default_factory=list)
    params: ParticipantParams | None = None
    listener: dict | None = None
    moments: list = field(default_factory=list)
    settings: Any = None
    input_times: list | None = None


class EventSource(Protocol):
    """Where a session's input events come from: a scripted participant, a recording or a live device."""

    def wants_observation(self, t: float) -> bool:
        """Whether the source looks at the scene at time ``t`` (s); a recording never does."""
        ...

    def events_until(self, t: float, observation: Observation | None) -> list:
        """Every event due by time ``t`` (s), in time order."""
        ...


class RecordedSource:
    """Replays a list of events in order; never looks at the scene."""

    def __init__(self, events: list) -> None:
        if any(e.type == "speech_audio" for e in events):
            # Audio must go through the recogniser first (armcli.speech.replay.read_replay); skipping it would
            # silently lose the participant's grip commands.
            raise ArmcliError("a recording's speech_audio events must be recognised before the session replays it")
        self.events = events
        self.index = 0

    def wants_observation(self, t: float) -> bool:
        return False

    def events_until(self, t: float, observation=None) -> list:
        start = self.index
        events = self.events
        while self.index < len(events) and events[self.index].t <= t:
            self.index += 1
        return events[start : self.index]


def run_session(
    arm: ArmSpec,
    layout: WorldLayout,
    config: SessionConfig,
    recording: list | None = None,
    params=None,
    settings=None,
    progress: Callable[[int, int], None] | None = None,
    source: EventSource | None = None,
    observer: Callable | None = None,
    listener: Callable | None = None,
    population: Population | None = None,
) -> SessionResult:
    """Run one session of ``config.rules.trials`` trials.

    Parameters
    ----------
    arm, layout, config
    recording : list of events, optional
        Replay these instead of running a scripted participant.
    params : ParticipantParams, optional
        The scripted participant (default: drawn from ``population`` by the seed and participant id).
    settings : optional
        Interface settings (default: the paper's).
    progress : callable, optional
        Called as ``progress(trials_done, trials)`` after each trial.
    source : EventSource, optional
        Another event source (a live device). Its delivered events become the session's recording.
    observer : callable, optional
        Called as ``observer(t, trial, controller, world)`` after every tick (a live display, pacing); a
        true return value ends the session there, keeping the trials completed so far. An observer with a
        ``watch_interface`` method is given the session's interface once, before the first tick.
    listener : callable, optional
        A scripted participant's speech goes through this recogniser (see
        :class:`~armcli.sim.participants.ScriptedParticipant`); its ``description()``, if it has one, is
        kept as the result's ``listener``.
    population : Population, optional
        The population table (:func:`armcli.formats.population.load_population`) a scripted participant is
        drawn from when no ``params`` are given.
    """
    dt = config.dt_s
    rules = config.rules
    interface = make_interface(config.interface, settings)
    spawns = spawn_positions(arm, layout, rules.trials, np.random.default_rng([config.seed, 1]))
    events: EventSource
    if source is not None:
        events, params = source, None
    elif recording is None:
        if params is None:
            if population is None:
                raise TypeError("a scripted session needs the participant's params or the population to draw them from")
            params = draw_participant(
                config.participant, participant_rng(config.seed, config.participant, STREAM_SESSION_PARAMS), population
            )
        events = make_participant(
            params,
            config.interface,
            arm,
            layout,
            rules,
            interface.settings,
            participant_rng(config.seed, config.participant, STREAM_NOISE),
            dt,
            listener,
            practice=config.practice,
        )
    else:
        events, params = RecordedSource(recording), None
    world = World(arm, layout, dt)
    controller = ArmController(arm, interface.kind, dt)
    tracker = TrialTracker(config.participant, config.interface, rules)
    delivered: list = []
    camera_log: list = []
    records: list[TrialRecord] = []
    moments: list[tuple[float, int, str]] = []  # (t, trial, what): grabs, failed grabs, collisions, landings
    tick = 0
    camera = interface.camera
    last_camera = None
    if observer is not None and hasattr(observer, "watch_interface"):
        observer.watch_interface(interface)  # a live view shows what the interface holds (the camera's pose)
    wants_observation, events_until = events.wants_observation, events.events_until
    handle, tick_interface, apply, step_world = interface.handle, interface.tick, controller.apply, world.step
    stopped = False
    for trial, (x, z) in enumerate(spawns[config.first_trial - 1 : config.final_trial], start=config.first_trial):
        controller.reset()
        world.place_end_effector(controller.end_effector)
        world.spawn(x, z)
        t = tick * dt
        tracker.start(trial, t, (x, z), controller.end_effector)
        while True:
            tick += 1
            t = tick * dt
            observation = None
            if wants_observation(t):
                observation = Observation(
                    t,
                    controller.end_effector,
                    controller.ball,
                    controller.pose,
                    world.object_position(),
                    world.carrying,
                    trial,
                )
            for event in events_until(t, observation):
                handle(event)
                delivered.append(event)
            command = tick_interface(dt, t)
            world_events = []
            if command.grip is not None:
                grip = command.grip
                if grip == "toggle":
                    grip = "drop" if world.carrying else "pick"
                tracker.grip_command(grip, controller.end_effector)
                world.t = t
                gripped = world.pick() if grip == "pick" else world.drop()
                if grip == "pick" and not gripped:
                    moments.append((t, trial, "failed grab"))
                world_events += gripped
            if not apply(command):
                tracker.ik_failures += 1
            end_effector = controller.end_effector
            world_events += step_world(end_effector, t)
            tracker.moved_to(end_effector)
            if camera is not None:
                pose = (camera.yaw_rad, camera.pitch_rad, camera.distance_m)
                if pose != last_camera:
                    camera_log.append((t, *pose))
                    last_camera = pose
            if world_events:
                outcome = None
                for event in world_events:
                    outcome = tracker.world_event(event) or outcome
                    if event.kind in ("grab", "collision"):  # every grab: a trial may drop and grab again
                        moments.append((t, trial, event.kind))
                    elif event.kind == "landed":
                        moments.append((t, trial, f"landed: {event.what}"))
                if outcome == "success":
                    records.append(tracker.finish(t, True))
                    break
            if observer is not None and observer(t, trial, controller, world):
                stopped = True  # the live operator ended the session: keep what was done
                break
            if tracker.timed_out(t):
                records.append(tracker.finish(t, False))
                break
        if progress is not None:
            progress(trial, rules.trials)
        if stopped:
            break
    described = listener.description() if listener is not None and hasattr(listener, "description") else None
    return SessionResult(
        config, arm, layout, records, delivered, tick * dt, camera_log, params, described, moments, interface.settings
    )
