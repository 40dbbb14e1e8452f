"""The terminal's live view: a person drives the arm in real time (keyboard, joystick or depth camera), a
recording plays back at a chosen speed, and a scripted session runs behind a progress bar.

The terminal is put in cbreak mode (keys arrive at once, not echoed); keys are read without blocking each
tick and turned into held keys by :class:`armcli.devices.terminal.HeldKeys`; the session loop is paced to the
wall clock; the view (top and side, trial clock) is redrawn about 15 times a second. Everything the person
typed is the session's recording, replayable like any other.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armcli.devices.base import LiveDevice
from armcli.devices.terminal import TerminalKeys, cbreak, stdin_fd
from armcli.errors import ArmcliError
from armcli.sim.session import SessionResult
from armcli.station.protocol import DEFAULT_INPUT_LAG_MS
from armcli.study.build import SessionPlan, SessionRun

#: The signals that end a live session with its trials kept: Ctrl-C, kill, and a closed terminal or dropped
#: SSH link (SIGHUP: without it, closing the window lost the whole session).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Pacer:
    """Keeps simulation time in step with the wall clock and redraws the view at ``fps``."""

    def __init__(self, draw, fps: float = 15.0, clock=time.monotonic, sleep=time.sleep, stop=None) -> None:
        self.draw = draw
        self.stop = stop
        self.period = 1.0 / fps
        self.clock, self.sleep = clock, sleep
        self.start = None
        self.next_draw = 0.0

    def __call__(self, t: float, trial: int, controller, world) -> bool:
        """Wait for the wall clock, redraw when due; True when the operator asked to stop."""
        if self.start is None:
            self.start = self.clock() - t
        ahead = self.start + t - self.clock()
        if ahead > 0:
            self.sleep(ahead)
        if t >= self.next_draw:
            self.draw(t, trial, controller, world)
            self.next_draw = t + self.period
        return bool(self.stop and self.stop())


@dataclass
class LiveOutcome:
    """How a live session ended: its run (the trials done so far), when its device went away (None if it
    did not), the microphone's audio (None without one) and whether Ctrl-C or SIGTERM ended it."""

    run: SessionRun
    lost_at: float | None
    audio: np.ndarray | None
    interrupted: bool

    @property
    def result(self) -> SessionResult:
        return self.run.result


def run_live(plan, microphone: bool = False) -> LiveOutcome:
    """A live session in this terminal: the keyboard, a joystick or a depth camera drives the arm; the
    terminal shows the scene, and Esc Esc ends the session. With ``microphone`` (depth interface) spoken
    commands go through the recogniser too. Ctrl-C (or SIGTERM) ends the session the same way, keeping the
    trials done so far, and says so in the outcome."""
    from armcli.cli.render_live import LiveScreen
    from armcli.study.build import run_plan

    fd = stdin_fd()
    with cbreak(fd):
        keys = TerminalKeys(fd)
        device: LiveDevice = keys
        if plan.config.interface == "joystick":
            from armcli.devices.joystick import JoystickSource, layout_from_settings

            device = JoystickSource(layout=layout_from_settings(plan.settings))
        elif plan.config.interface == "depth":
            from armcli.devices.realsense import CameraSource

            device = CameraSource()
            if microphone:
                from armcli.devices.microphone import SpokenCommands
                from armcli.speech.recognizer import Recognizer

                try:
                    device = SpokenCommands(device, Recognizer())
                except ArmcliError:
                    device.close()
                    raise
        source = keys if device is keys else WithQuitKeys(device, keys)

        def stop_here(signum, frame) -> None:
            keys.quit = keys.interrupted = True  # the session ends at its next tick, keeping its trials

        previous = {sig: signal.signal(sig, stop_here) for sig in STOP_SIGNALS}
        try:
            with LiveScreen(plan.arm, plan.layout, plan.config.rules.trials) as screen:
                pacer = Pacer(screen.draw, stop=lambda: keys.quit or device.lost_at is not None)
                run = run_plan(plan, live=source, observer=pacer)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            device.close()
    return LiveOutcome(run, device.lost_at, device.audio(), keys.interrupted)


class WithQuitKeys(LiveDevice):
    """A device's events, with the terminal read too so that Esc Esc can end the session."""

    def __init__(self, device: LiveDevice, keys: TerminalKeys) -> None:
        self.device, self.keys = device, keys

    def events_until(self, t: float, observation=None) -> list:
        self.keys.events_until(t)
        return self.device.events_until(t)


def record_live(plan, out: Path, microphone: bool) -> LiveOutcome:
    """``armcli record``: a live session written as a recording (the microphone's audio, with
    ``microphone``, beside it as ``OUT.wav``), however it ended; a recording that cannot be written there
    is kept whole in the user's temporary folder. A folder that cannot be written is refused first."""
    from armcli.formats.outputs import check_writable

    check_writable(out.parent)
    outcome = run_live(plan, microphone=microphone)
    run, audio = outcome.run, outcome.audio
    if audio is not None:
        from armcli.speech.audio import write_wav

        stem = out.name.removesuffix(".gz").removesuffix(".jsonl")
        wav = out.with_name(stem + ".wav")
        try:
            write_wav(wav, audio)
            # For listening again or re-analysis; replay uses the recognised speech events themselves.
            run.segments[-1] = dataclasses.replace(run.segments[-1], microphone_audio=wav.name)
        except OSError as exc:
            run.write_or_keep(out)  # the session's events matter more than its audio
            why = exc.strerror or exc
            raise ArmcliError(f"{wav}: cannot write the audio ({why}); the recording is in {out}") from None
    run.write_or_keep(out)
    return outcome


def live_runner(microphone: bool = False):
    """The live runner ``study record`` takes (:data:`armcli.study.record.LiveRunner`): this terminal's
    view and the interface's device; the practice block without the microphone."""
    from armcli.study.record import LiveRun

    def run(plan, practice: bool) -> LiveRun:
        outcome = run_live(plan, microphone=microphone and not practice)
        return LiveRun(outcome.run, outcome.lost_at is not None, outcome.interrupted, outcome.audio)

    return run


def play_in_terminal(recording: Path, speed: float, settings: Path | None = None) -> str:
    """Play ``recording`` in this terminal, in the live view ``armcli session --live`` shows, at ``speed``
    times real time; returns a summary line."""
    import time

    from armcli.cli.render_live import LiveScreen
    from armcli.study.build import run_plan

    if not 0.1 <= speed <= 100.0:
        raise ArmcliError(f"--speed must be from 0.1 to 100, got {speed!r}")
    from armcli.study.replay import replay_plan

    plan = replay_plan(recording, settings)
    with LiveScreen(plan.arm, plan.layout, plan.config.rules.trials) as screen:
        pacer = Pacer(screen.draw, clock=lambda: time.monotonic() * speed, sleep=lambda s: time.sleep(s / speed))
        run = run_plan(plan, observer=pacer)
    done = sum(r.success for r in run.trials)
    return f"{recording}: {len(run.trials)} trial(s) replayed, {done} succeeded, at {speed:g}x"


def run_in_browser(
    plan: SessionPlan, port: int = 0, input_lag_ms: float = DEFAULT_INPUT_LAG_MS, webcam: bool = False
) -> LiveOutcome:
    """A live session on the participant's station (a page served on 127.0.0.1): the address is printed for
    the experimenter, with a one-line status while the session runs; with ``webcam``, the depth interface's
    hand from the page's webcam."""
    import sys

    from armcli.station.server import announce

    with _station(port, input_lag_ms, webcam=webcam) as station, _stopped_by(station):
        announce(station, lambda line: print(line, file=sys.stderr, flush=True))
        outcome = station.run_block(plan, "timed")
        print(file=sys.stderr)
    if outcome.run is None:
        why = "stopped" if outcome.stopped else "the participant's page closed"
        raise ArmcliError(f"{why} before the session started")
    lost_at = outcome.run.simulated_s if outcome.lost else None
    return LiveOutcome(outcome.run, lost_at, None, outcome.stopped)


def _station(port: int, input_lag_ms: float, microphone: bool = False, webcam: bool = False, enroll: bool = False):
    """The station for a live session, its status on this terminal (MediaPipe Hands' files checked first
    when the webcam gives the hand)."""
    import sys

    from armcli.station.bundle import hands_folder
    from armcli.station.server import Station, status_printer

    hands = hands_folder() if webcam else None
    return Station(
        port=port,
        status=status_printer(sys.stderr),
        microphone=microphone,
        input_lag_ms=input_lag_ms,
        webcam=webcam,
        hands=hands,
        enroll=enroll,
    )


@contextlib.contextmanager
def _stopped_by(station):
    """Ctrl-C, kill and a closed terminal (SIGHUP) end the station's block at its next tick with its trials
    kept, as they end a terminal session, instead of losing it."""

    def stop_here(signum, frame) -> None:
        station.stop()

    previous = {sig: signal.signal(sig, stop_here) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run_prepared(
    plan: SessionPlan,
    live: bool,
    browser: bool = False,
    port: int = 0,
    input_lag_ms: float = DEFAULT_INPUT_LAG_MS,
    webcam: bool = False,
):
    """Run a prepared plan: live in this terminal or on the browser station (returns the run and the live
    outcome), or with a progress bar (the run and None)."""
    if live and browser:
        outcome = run_in_browser(plan, port, input_lag_ms, webcam)
        return outcome.run, outcome
    if live:
        from armcli.cli.live import run_live

        outcome = run_live(plan)
        return outcome.run, outcome
    from armcli.cli.render import TrialProgress
    from armcli.study.build import run_plan

    with TrialProgress(f"{plan.config.interface} task {plan.config.rules.task}", plan.config.rules.trials) as bar:
        return run_plan(plan, progress=bar.update), None


@contextlib.contextmanager
def station_runner(
    browser: bool,
    port: int = 0,
    input_lag_ms: float = DEFAULT_INPUT_LAG_MS,
    microphone: bool = False,
    webcam: bool = False,
    enroll: bool = False,
):
    """With ``browser``, the station for ``study record``: (its live runner, its questionnaires), the page
    served while the context lasts and its address printed; otherwise (None, None)."""
    if not browser:
        yield None, None
        return
    import sys

    from armcli.station.server import announce, live_runner

    with (
        _station(port, input_lag_ms, microphone=microphone, webcam=webcam, enroll=enroll) as station,
        _stopped_by(station),
    ):
        announce(station, lambda line: print(line, file=sys.stderr, flush=True))
        yield live_runner(station), station.ask
        print(file=sys.stderr)


def map_gamepad_on_station(port: int = 0) -> dict:
    """The gamepad mapping page on the station (its address printed): the device fields it found."""
    import sys

    from armcli.station.server import Station, announce

    with Station(port=port) as station:
        announce(station, lambda line: print(line, file=sys.stderr, flush=True))
        return station.map_gamepad()
