"""The station in headless Chromium (WebGL by software rendering; every request but the station's own on
127.0.0.1 aborted): a keyboard session driven by keyboard.down/up at a scripted participant's times, a
joystick through an injected gamepad, the depth interface through injected hand positions, the practice
block, the pause screen and Esc Esc. Every browser session's own recording replays headless to its
trials.csv byte for byte."""

from __future__ import annotations

import bisect
import math
import os
import shutil
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
from helpers import CHROMIUM_FLAGS, ROOT, WEBGL_FLAGS, launch_chromium

pytest.importorskip("aiohttp", reason="the station extra is not installed")
pytest.importorskip("playwright", reason="playwright is not installed")
if shutil.which("chromium") is None:
    pytest.skip("Debian's chromium is not installed (make test installs it when it can)", allow_module_level=True)

from armcli.formats.trials import trials_csv_text  # noqa: E402
from armcli.station.server import Station  # noqa: E402
from armcli.study.build import build_session, plan_replay, run_plan  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.browser]

#: Chromium for the station: WebGL through SwiftShader, and every host name but 127.0.0.1 unresolvable.
FLAGS = [f for f in CHROMIUM_FLAGS if not f.startswith("--host-resolver-rules")] + [
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    *WEBGL_FLAGS,
]
PLAYWRIGHT_KEYS = {"up": "ArrowUp", "down": "ArrowDown", "left": "ArrowLeft", "right": "ArrowRight",
                   "page_up": "PageUp", "page_down": "PageDown"}  # fmt: skip


@contextmanager
def station_page(station: Station, init_script: str | None = None, flags: tuple = ()):
    """The station's page in headless Chromium (``flags``: more of Chromium's); yields (page, errors, requests
    outside the station)."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    outside: list[str] = []
    with sync_playwright() as p:
        browser = launch_chromium(p, FLAGS + list(flags))
        # small: software rendering is slow; the page's CSP forbids eval, which playwright's checks use
        size = (800, 480) if os.environ.get("ARMCLI_UPDATE_GOLDEN") else (320, 240)  # the docs' picture is larger
        context = browser.new_context(viewport={"width": size[0], "height": size[1]}, bypass_csp=True)
        page = context.new_page()
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))

        def route(request_route):
            url = request_route.request.url
            if url.startswith(station.origin + "/"):
                request_route.continue_()
            else:
                outside.append(url)
                request_route.abort()

        page.route("**/*", route)
        if init_script:
            page.add_init_script(init_script)
        page.goto(station.url)
        try:
            yield page, errors, outside
        finally:
            browser.close()


def in_thread(work):
    """Run ``work()`` in a thread; returns (thread, result holder)."""
    out: dict = {}

    def run():
        try:
            out["value"] = work()
        except BaseException as exc:  # noqa: BLE001 - the test reads it
            out["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, out


def wait_title(page, title: str, timeout_ms: int = 20000) -> None:
    page.wait_for_function(f"document.getElementById('title').textContent === {title!r}", timeout=timeout_ms)


def start(station: Station, page) -> None:
    """Press Space on the block's screen and wait for its simulated time 0."""
    wait_title(page, "Timed trials")
    page.keyboard.press("Space")
    while station.clock_zero is None:
        time.sleep(0.001)


def replays_alone(run, tmp_path) -> bool:
    path = tmp_path / "station.jsonl"
    run.write_recording(path)
    return trials_csv_text(run_plan(plan_replay(path)).trials) == trials_csv_text(run.trials)


#: How much later than playwright's call the page stamps its event, s (measured: 1.9-2.4 ms on loopback).
DISPATCH_S = 0.002
#: Simulated seconds per wall-clock second in these tests (test-only; see Station's speed): at 4x a tick is
#: 4.2 ms of wall clock, which playwright's dispatch (1-3 ms) still hits most of the time. At 8x it does not.
SPEED = 4.0


def drive(station: Station, page, scripted, dt_s: float, act, quiet=None) -> None:
    """Send a scripted session's events to the page at the times they were applied at, each trial's from
    when that trial began on the station (as a person acts on what appears), aimed at the middle of the
    tick before the one they were applied at (an input is applied at the first tick at or after it
    happened). ``act(page, batch)`` sends a batch of (event, page_ms): the events due by now, each with
    the time it is meant to happen at on the page's clock (a device that stamps its own inputs, as a
    gamepad or a camera does, gives that time; a key gets the time it is pressed). A trial's first events,
    sent before the station's start of it is known (the input lag), keep the previous trial's shift.
    ``quiet(page)`` is called once, in the first pause of more than 2.5 s between events after 20 s."""
    spawns = [r.spawn_time_s for r in scripted.trials]
    events = scripted.parts[0].events
    shift, known, index = 0.0, 0, 0
    while index < len(events):
        batch: list = []
        while index < len(events):
            event = events[index]
            tick = math.ceil(event.t / dt_s - 1e-9)
            trial = bisect.bisect_right(spawns, event.t - 1e-9) or 1  # the trial running when it was applied
            while known < trial and known + 1 in station.trial_ticks:
                known += 1
                shift = station.trial_ticks[known] - (spawns[known - 1] + dt_s)
            at = station.clock_zero + (tick - 0.5 + shift / dt_s) * dt_s / station.speed
            if time.monotonic() < at - DISPATCH_S * (not batch):
                break
            batch.append((event, (at - station.page_clock.offset_s) * 1000.0))
            index += 1
        if batch:
            act(page, batch)
            gap = events[index].t - batch[-1][0].t if index < len(events) else 0.0
            if quiet is not None and batch[-1][0].t > 20 and gap > 2.5:
                quiet(page)
                quiet = None
        else:
            time.sleep(0.0002)


def press_keys(page, batch) -> None:
    """playwright's keyboard.down/up: the key is stamped when Chromium takes it in, which waits for the
    page's last event to be handled (at 4x, up to 5 ticks late while the page renders in software)."""
    for event, _ in batch:
        press = page.keyboard.down if event.type == "key_down" else page.keyboard.up
        press(PLAYWRIGHT_KEYS.get(event.key, event.key))


#: Virtual key codes of the named keys (a letter's is its capital's code point).
KEY_CODES = {"ArrowLeft": 37, "ArrowUp": 38, "ArrowRight": 39, "ArrowDown": 40, "PageUp": 33, "PageDown": 34}


def stamped_keys(page):
    """Keys as keyboard.down/up send them (CDP's Input.dispatchKeyEvent, through Chromium's input
    pipeline to the page's keydown/keyup), each with the time stamp a keyboard's driver gives it: when it
    was pressed, not when Chromium got round to it."""
    cdp = page.context.new_cdp_session(page)
    utc_minus_page_s = page.evaluate("performance.timeOrigin") / 1000.0

    def send(_, batch) -> None:
        for event, stamp in batch:
            key = PLAYWRIGHT_KEYS.get(event.key, event.key)
            code = KEY_CODES.get(key, ord(key.upper()))
            down = event.type == "key_down"
            message = {"type": "keyDown" if down else "keyUp", "key": key, "windowsVirtualKeyCode": code,
                       "code": key if key in KEY_CODES else f"Key{key.upper()}",
                       "timestamp": utc_minus_page_s + stamp / 1000.0}  # fmt: skip
            if down and len(key) == 1:
                message["text"] = key
            cdp.send("Input.dispatchKeyEvent", message)

    return send


def assert_same_trials(browser, headless, within_s: float = 0.1) -> None:
    """The done-when's comparison: the same successes, each trial's time within ``within_s``."""
    outcomes = [[(r.success, round(r.task_time_s, 3)) for r in run] for run in (browser, headless)]
    assert [r.success for r in browser] == [r.success for r in headless], outcomes
    worst = max(abs(a.task_time_s - b.task_time_s) for a, b in zip(browser, headless))
    assert worst <= within_s, worst


def session_in_browser(
    interface: str,
    seed: int,
    trials: int,
    act,
    init_script: str | None = None,
    quiet=None,
    task: int = 2,
    speed=SPEED,
    time_limit_s: float = 60.0,
    before=None,
    **station_options,
):
    """A scripted participant's session (task 2 unless told) run headless, then its events sent to the station's page at
    their times by ``act`` (or, a callable of the page, what gives ``act``); returns (the headless run, the
    browser run). ``before(page)`` is called once the page is open, before the block's screen (the
    webcam's calibration); ``station_options`` go to the Station."""
    given = dict(task=task, trials=trials, seed=seed, participant="P02", time_limit_s=time_limit_s)
    scripted = run_plan(build_session(interface, **given))
    human = build_session(interface, **given, source="human")
    with Station(speed=speed, input_lag_ms=150.0, **station_options) as station:  # slack for a loaded machine
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station, init_script) as (page, errors, outside):
            act = act(page) if act is stamped_keys else act
            if before is not None:
                before(page)
            start(station, page)
            drive(station, page, scripted, human.config.dt_s, act, quiet)
            thread.join(120)
            wait_title(page, "Done")
    assert errors == [] and outside == []
    timing = out["value"].run.segments[-1].timing
    assert timing["ignored_messages"] == 0, timing.get("first_ignored")  # no input was refused
    return scripted, out["value"].run


def test_a_keyboard_session_driven_by_key_events(tmp_path):
    """15 task-2 trials, each key sent at a scripted participant's time with the time stamp a keyboard
    gives it: the same successes, each trial within 0.1 s (the done-when); with no input late, the very
    same trials. The keys' own times are kept beside the ticks they were applied at."""
    shots: list = []

    def quiet(page):  # a pause in the keys: the scene, the clock and the legend mid-session
        shots.append(tmp_path / "station.png")
        page.screenshot(path=str(shots[0]))
        if os.environ.get("ARMCLI_UPDATE_GOLDEN"):  # the docs' picture, refreshed by make golden
            shutil.copy(shots[0], ROOT / "docs" / "station.png")

    scripted, run = session_in_browser("keyboard", 11, 15, stamped_keys, quiet=quiet)
    assert len(run.trials) == 15 and shots
    assert_same_trials(run.trials, scripted.trials)
    timing = run.segments[-1].timing  # what the station measured, kept in the recording's segment
    if timing["late_inputs"] == 0:  # every key came within the input lag: applied at the tick it happened
        assert trials_csv_text(run.trials) == trials_csv_text(scripted.trials)
    assert replays_alone(run, tmp_path)
    assert timing["ticks"] > 1000 and timing["round_trips"] >= 4 and timing["frames_per_s"] > 0
    assert timing["inputs"] == len(scripted.parts[0].events)
    times = run.parts[0].input_times
    assert len(times) == len(run.parts[0].events)
    assert all(h <= a for h, a in times)
    late = sum(h < e.t - 1 / 60 - 1e-9 for e, (h, _) in zip(run.parts[0].events, times))  # not at its tick
    assert late == timing["late_inputs"]
    assert [(e.type, e.key) for e in run.parts[0].events] == [(e.type, e.key) for e in scripted.parts[0].events]


def test_keyboard_down_and_up_hold_a_key_as_long_as_it_is_pressed(tmp_path):
    """playwright's own keyboard.down/up at a scripted participant's times, in real time: every press
    arrives in order, and nine in ten holds last what the script held them to two ticks."""
    scripted, run = session_in_browser("keyboard", 11, 2, press_keys, task=1, speed=1.0, time_limit_s=10.0)
    measured, wanted = holds(run.parts[0].events), holds(scripted.parts[0].events)
    assert [k for k, _ in measured] == [k for k, _ in wanted]
    close = sum(abs(a - b) <= 2 / 60 + 1e-9 for (_, a), (_, b) in zip(measured, wanted))
    assert close >= 0.9 * len(wanted), (close, len(wanted))
    assert replays_alone(run, tmp_path)


def holds(events) -> list[tuple[str, float]]:
    """(key, seconds held) for each press, in order."""
    down: dict = {}
    out = []
    for e in events:
        if e.type == "key_down":
            down[e.key] = e.t
        elif e.type == "key_up" and e.key in down:
            out.append((e.key, e.t - down.pop(e.key)))
    return out


PAD = """
// A gamepad the test works: the states it gives ([axes, buttons, timestamp]), one per poll of the page.
const pad = {axes: [0, 0], buttons: [false, false, false, false], timestamp: 0};
const queue = [];
window.armcliPad = states => { queue.push(...states); };
navigator.getGamepads = () => {
  const next = queue.shift();
  if (next) Object.assign(pad, {axes: next[0], buttons: next[1], timestamp: next[2]});
  return [{axes: pad.axes, buttons: pad.buttons.map(p => ({pressed: p})), timestamp: pad.timestamp}];
};
"""


def test_a_joystick_session_through_an_injected_gamepad(tmp_path):
    """A scripted joystick participant's task-2 session through a gamepad the test page injects (the
    Gamepad API's forward is -1: the settings' device_y_sign turns it into the joystick's +1)."""
    axes, buttons = [0.0, 0.0], [False] * 4

    def act(page, batch):  # the pad's states one after another, each at its own time stamp
        states = []
        for event, stamp in batch:
            if event.type == "joy_axis":
                axes["xy".index(event.axis)] = event.value * (1 if event.axis == "x" else -1)
            else:
                buttons[event.button - 1] = event.pressed
            state = f"[{axes}, {str(buttons).lower()}, {stamp!r}]"
            if states and states[-1][0] == stamp:
                states[-1] = (stamp, state)  # one state per moment: the pad reports where it ended
            else:
                states.append((stamp, state))
        page.evaluate(f"armcliPad([{', '.join(state for _, state in states)}])")

    scripted, run = session_in_browser("joystick", 3, 5, act, PAD)
    assert_same_trials(run.trials, scripted.trials)
    assert replays_alone(run, tmp_path)
    assert {e.type for e in run.parts[0].events} == {"joy_axis", "joy_button"}


def test_a_depth_session_through_injected_hand_positions(tmp_path):
    """A scripted depth participant's hand positions and gestures, given to the page as a webcam adapter
    gives them."""

    def act(page, batch):  # as a camera adapter gives them: each with its frame's time
        calls = [
            f"armcliStation.hand({e.x!r}, {e.y!r}, {e.z!r}, {stamp!r})"
            if e.type == "hand"
            else f"armcliStation.gesture({e.name!r}, {stamp!r})"
            for e, stamp in batch
        ]
        page.evaluate("; ".join(calls))

    scripted, run = session_in_browser("depth", 3, 5, act)
    assert_same_trials(run.trials, scripted.trials)
    assert replays_alone(run, tmp_path)
    assert {e.type for e in run.parts[0].events} == {"hand", "gesture"}


#: A hand source for the page's webcam (webcam.js takes window.armcliHandSource before MediaPipe): the test
#: gives each frame's landmarks, as MediaPipe Hands reports them, through window.armcliWebcamFrame.
HAND_SOURCE = """
window.armcliHandSource = { frames: 0, hands: 0,
  start(onFrame) {
    window.armcliWebcamFrame = (...frame) => { this.frames += 1; this.hands += 1; onFrame(...frame); };
    return Promise.resolve();
  },
  stop() {} };
"""


def webcam_calls(frames) -> str:
    """The page calls giving webcam frames: (image, world, page_ms) each, the image 4:3."""
    import json

    calls = (f"armcliWebcamFrame({json.dumps(i)}, {json.dumps(w)}, {4 / 3!r}, {stamp!r})" for i, w, stamp in frames)
    return "; ".join(calls)


def test_a_depth_session_through_the_webcam_after_the_reach_calibration(tmp_path):
    """The webcam path: the participant calibrates the box by reaching to the corners of the study's own box
    (so the cells are the study's), then a scripted depth participant's hand positions go to the page as a
    webcam's frames of a model hand there, and each thumbs-up/down as five frames of that hand showing it:
    armcli makes the hand's position and gesture of the landmarks. The same successes, each trial within
    0.1 s; the recording keeps the calibrated box and replays to its trials."""
    from fixtures import THUMBS_UP_HAND, _rotation, webcam_frame

    from armcli.interfaces.depth import DepthSettings

    box = DepthSettings()
    corners = [(x, y, z) for x in box.x_range_m for y in box.y_range_m for z in box.z_range_m]
    down = _rotation(np.array([0.0, 0.0, 1.0]), math.pi)  # the thumbs-up hand turned over: thumbs down
    last = [(0.0, 0.0, 0.75)]

    def calibrate(page) -> None:
        wait_title(page, "Reach calibration")
        page.keyboard.press("Space")
        wait_title(page, "Reaching")
        page.evaluate(webcam_calls([(*webcam_frame(c), 1.0) for c in corners * 5]))

    def act(page, batch):
        frames = []
        for e, stamp in batch:
            if e.type == "hand":
                last[0] = (e.x, e.y, e.z)
                frames.append((*webcam_frame(last[0]), stamp))
            else:
                turn = None if e.name == "thumbs_up" else down
                frames += [(*webcam_frame(last[0], turn, pose=THUMBS_UP_HAND), stamp)] * 5
        page.evaluate(webcam_calls(frames))

    # 8 simulated s of reaching are 2 s of wall clock at 4x: time for the 40 frames to arrive on a busy machine
    scripted, run = session_in_browser(
        "depth", 3, 5, act, HAND_SOURCE, before=calibrate, webcam=True, reach_seconds=8.0
    )
    reach = run.segments[-1].reach_calibration
    assert reach["frames"] == 40 and np.allclose(reach["z_range_m"], box.z_range_m, atol=1e-9)
    assert_same_trials(run.trials, scripted.trials)
    assert replays_alone(run, tmp_path)
    assert {e.type for e in run.parts[0].events} == {"hand", "hand_landmarks"}
    assert run.segments[-1].timing["webcam_hand_share"] == 1.0


def test_mediapipe_hands_runs_in_the_page_offline(tmp_path):
    """The real webcam path: MediaPipe Hands' files from the folder ``make station-hands`` fills, served by
    the station (every other request aborted), run on Chromium's fake camera, whose picture holds no hand:
    frames are read and none has a hand, so the calibration says so and asks again."""
    from armcli.errors import DeviceError
    from armcli.station.bundle import hands_folder

    try:
        hands = hands_folder()
    except DeviceError as why:
        pytest.skip(f"MediaPipe Hands is not fetched ({why}); make test fetches it when it can")
    fake = ("--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream")
    with Station(webcam=True, hands=hands, reach_seconds=8.0) as station:
        thread, out = in_thread(station.calibrate_reach)
        with station_page(station, flags=fake) as (page, errors, outside):
            wait_title(page, "Reach calibration")
            page.keyboard.press("Space")
            retry = "document.getElementById('message').textContent.includes('try again')"
            page.wait_for_function(retry, timeout=60000)
            message = page.text_content("#message")
            frames = page.evaluate("armcliStation.webcam.source.frames")
            page.close()
            thread.join(30)
    assert "the camera saw your hand in 0 frames" in message
    assert frames >= 2, frames  # MediaPipe ran on the camera's frames (about 1 s each in software)
    assert out["value"] is None and errors == [] and outside == []


def _lab(tmp_path, practice: int):
    from armcli.study.template import init_study

    folder = tmp_path / "lab"
    init_study(folder, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=3, participants=6,
               simulated=False, practice_trials=practice)  # fmt: skip
    text = (folder / "study.toml").read_text().replace("time_limit_s = 60.0", "time_limit_s = 1.5")
    (folder / "study.toml").write_text(text)
    return folder


def test_practice_then_the_timed_block_then_pause_and_esc_esc(tmp_path):
    import json

    from armcli.station.server import live_runner
    from armcli.study import load_study
    from armcli.study.record import record_participant

    folder = _lab(tmp_path, practice=1)
    with Station() as station:
        thread, out = in_thread(lambda: record_participant(folder, "P01", live=live_runner(station)))
        with station_page(station) as (page, errors, outside):
            wait_title(page, "Practice")
            assert "not timed" in page.text_content("#message")
            page.keyboard.press("Space")
            page.wait_for_function("document.getElementById('block').textContent === 'Practice'")
            wait_title(page, "Timed trials")  # the practice trial timed out: now the timed block's screen
            page.keyboard.press("Space")
            page.wait_for_function("armcliStation.last && armcliStation.last.trial === 2", timeout=20000)
            page.keyboard.press("Escape")
            wait_title(page, "Paused")
            paused_at = page.evaluate("armcliStation.last.t")
            time.sleep(0.5)
            assert page.evaluate("armcliStation.last.t") == paused_at  # the clock stops while paused
            page.keyboard.press("Escape")
            wait_title(page, "Session ended")
            thread.join(30)
    summary, interrupted = out["value"]
    first = load_study(folder).orders()["P01"][0]
    meta = json.loads((folder / "sessions" / "P01" / f"{first}-task1" / "session.json").read_text())
    assert meta["partial"] is True and meta["source"] == "human" and not interrupted
    assert "partial: 1 trial(s)" in summary
    assert errors == [] and outside == []


def test_esc_esc_in_practice_stops_the_session(tmp_path):
    from armcli.station.server import live_runner
    from armcli.study.record import record_participant

    folder = _lab(tmp_path, practice=2)
    with Station() as station:
        thread, out = in_thread(lambda: record_participant(folder, "P01", live=live_runner(station)))
        with station_page(station) as (page, _, _):
            wait_title(page, "Practice")
            page.keyboard.press("Space")
            page.wait_for_function("armcliStation.last !== null")
            page.keyboard.press("Escape")
            wait_title(page, "Paused")
            page.keyboard.press("Escape")
            thread.join(30)
    summary, _ = out["value"]
    assert "stopped during the practice block; nothing filed" in summary
    assert not (folder / "sessions" / "P01").exists()


def test_the_cli_serves_a_live_session_on_the_station(tmp_path):
    """``armcli session --live --browser``: the address on stderr, the page drives the session, the trials
    printed, the recording written."""
    import subprocess
    import sys

    rec = tmp_path / "live.jsonl"
    command = [sys.executable, "-m", "armcli", "session", "--live", "--browser", "-i", "keyboard", "--trials", "1",
               "--time-limit", "1.5", "--save-recording", str(rec)]  # fmt: skip
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        assert line.startswith("The participant's page: http://127.0.0.1:"), line
        url = line.split(": ", 1)[1].strip()

        class Address:  # what station_page needs of a station
            origin = url.split("/", 3)[0] + "//" + url.split("/", 3)[2]

        Address.url = url
        with station_page(Address) as (page, errors, outside):
            wait_title(page, "Timed trials")
            page.keyboard.press("Space")
            wait_title(page, "Done")
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "1 trials, 0 succeeded, 1 timed out" in out and errors == [] and outside == []
    assert trials_csv_text(run_plan(plan_replay(rec)).trials).count("\n") == 2


@pytest.mark.parametrize("how", ["SIGHUP", "SIGTERM"])
def test_a_closed_terminal_keeps_the_station_session(tmp_path, how):
    """The experimenter's terminal closed (SIGHUP) or the process killed (SIGTERM) mid-session: the session
    ends at its next tick, its trials so far written (it used to lose the whole session)."""
    import signal
    import subprocess
    import sys

    rec = tmp_path / "live.jsonl"
    command = [sys.executable, "-m", "armcli", "session", "--live", "--browser", "-i", "keyboard", "--trials", "20",
               "--time-limit", "0.4", "--save-recording", str(rec)]  # fmt: skip
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        url = process.stderr.readline().split(": ", 1)[1].strip()

        class Address:
            origin = url.split("/", 3)[0] + "//" + url.split("/", 3)[2]

        Address.url = url
        with station_page(Address) as (page, errors, outside):
            wait_title(page, "Timed trials")
            page.keyboard.press("Space")
            page.wait_for_function("armcliStation.last && armcliStation.last.trial >= 3", timeout=20000)
            process.send_signal(getattr(signal, how))
            out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert "interrupted at" in err and str(rec) in err
    trials = trials_csv_text(run_plan(plan_replay(rec)).trials).count("\n") - 1
    assert 2 <= trials < 20


def test_spoken_commands_from_the_pages_microphone(tmp_path):
    """A depth block with the microphone: the page streams its audio (Chromium's fake capture plays a WAV
    of "pick" said after 2 s of silence), the audio is kept from the block's time 0 with the word where it
    was said, the recogniser's live verdicts are its verdicts on that audio, each accepted command an input
    at the time it was known; the recording replays to its trials."""
    import subprocess

    import numpy as np

    pytest.importorskip("pocketsphinx", reason="the speech extra is not installed")
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make test installs it)")
    from armcli.speech.audio import SAMPLE_RATE_HZ, read_wav, to_16k, write_wav
    from armcli.speech.recognizer import Recognizer

    said = tmp_path / "said.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "140", "-w", str(said), "pick"], check=True)
    import wave

    with wave.open(str(said)) as w:
        voice = to_16k(np.frombuffer(w.readframes(w.getnframes()), np.int16), w.getframerate())
    clip = tmp_path / "clip.wav"
    silence = np.zeros(SAMPLE_RATE_HZ, np.int16)  # 1 s
    write_wav(clip, np.concatenate([silence, silence, voice, *[silence] * 4]))
    fake = ("--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
            f"--use-file-for-fake-audio-capture={clip}%noloop")  # fmt: skip
    human = build_session("depth", trials=1, seed=5, time_limit_s=5.0, source="human")
    with Station(microphone=True) as station:
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station, flags=fake) as (page, errors, outside):
            start(station, page)
            thread.join(30)
    outcome = out["value"]
    assert station.microphone_problem is None and outcome.audio is not None
    audio, offset = outcome.audio, round(outcome.audio_start_t * SAMPLE_RATE_HZ)
    loud = np.flatnonzero(np.abs(audio.astype(int)) > 1000) / SAMPLE_RATE_HZ
    assert loud.size and 1.5 < loud[0] < loud[-1] < 4.0  # the word, where the block's clock says it was said
    # What armcli heard live is what its recogniser hears in the kept audio, fed as the page fed it (whether
    # this synthetic voice's "pick" is accepted varies with the chunks' alignment: 3 of 5 runs here).
    stream = Recognizer().stream()
    offline = [h for i in range(offset, len(audio), 1024) for h in stream.feed(audio[i : i + 1024])]
    assert [h.candidate for h in offline] == ["pick"]  # the utterance was found, and pick is likelier than drop
    live = [(e, times) for e, times in zip(outcome.run.parts[0].events, outcome.run.parts[0].input_times)
            if e.type == "speech"]  # fmt: skip
    assert [e.token for e, _ in live] == [h.command for h in offline if h.command]
    for (event, (happened, arrived)), heard in zip(live, [h for h in offline if h.command]):
        assert event.t >= outcome.audio_start_t + heard.known_s - 1e-9 and happened <= arrived
    assert errors == [] and outside == [] and replays_alone(outcome.run, tmp_path)
    write_wav(tmp_path / "kept.wav", audio)
    assert len(read_wav(tmp_path / "kept.wav")) == len(audio)


def test_the_speech_enrollment_on_the_page(tmp_path):
    """``--enroll``: the page asks for each prompt in turn and streams its microphone (Chromium's fake
    capture plays a WAV of the nine prompts, 3 s apart); each is confirmed with Space once the page says it
    was heard. The enrollment keeps the nine, in order, and the depth block after it hears through the
    verifier adapted to them."""
    pytest.importorskip("pocketsphinx", reason="the speech extra is not installed")
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make test installs it)")
    from armcli.speech.audio import SAMPLE_RATE_HZ, write_wav
    from armcli.speech.enrollment import ENROLLMENT_PROMPTS
    from armcli.speech.synth import Voice, synthesize

    quiet = np.zeros(int(1.5 * SAMPLE_RATE_HZ), np.int16)
    parts = [quiet]
    for word in ENROLLMENT_PROMPTS:
        spoken = synthesize(word, Voice("espeak", "en-us")).astype(np.int16)
        parts += [spoken, np.zeros(3 * SAMPLE_RATE_HZ - len(spoken), np.int16)]
    clip = tmp_path / "prompts.wav"
    write_wav(clip, np.concatenate(parts))
    fake = ("--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
            f"--use-file-for-fake-audio-capture={clip}%noloop")  # fmt: skip
    human = build_session("depth", trials=1, seed=5, time_limit_s=2.0, source="human")
    with Station(microphone=True, enroll=True) as station:
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station, flags=fake) as (page, errors, outside):
            wait_title(page, "Your voice")
            page.keyboard.press("Space")
            for word in ENROLLMENT_PROMPTS:
                wait_title(page, f"Say: {word}")
                heard = "document.getElementById('message').textContent.includes('heard')"
                page.wait_for_function(heard, timeout=20000)
                page.keyboard.press("Space")
            start(station, page)
            thread.join(30)
    outcome = out["value"]
    assert [p["say"] for p in outcome.enrollment.prompts] == list(ENROLLMENT_PROMPTS)
    starts = [p["start_s"] for p in outcome.enrollment.prompts]
    assert all(2.9 < b - a < 3.1 for a, b in zip(starts, starts[1:])), starts  # each its own word, 3 s apart
    assert station._adapted_verifier is not None and errors == [] and outside == []


def item(key: list) -> str:
    """The CSS selector of a questionnaire item by its key (the page writes it as JSON.stringify does)."""
    import json

    return f"[data-key='{json.dumps(key, separators=(',', ':'))}']"


def test_the_questionnaires_filled_by_clicks_land_in_the_study(tmp_path):
    """After a person's last session with an interface, TLX (21-point sliders), SUS (five-point items) and
    the demographics on the page; an unanswered form is sent back with what to fix; the answers land in
    questionnaires/ as the terminal's do."""
    from armcli.formats.questionnaires import answers_path, read_answers
    from armcli.station.server import live_runner
    from armcli.study.record import record_participant
    from armcli.study.template import init_study

    folder = tmp_path / "lab"
    init_study(folder, interfaces=["keyboard"], tasks=[1], trials=1, participants=1, simulated=False)
    text = (folder / "study.toml").read_text().replace("time_limit_s = 60.0", "time_limit_s = 1.0")
    (folder / "study.toml").write_text(text.replace('counterbalance = "latin"', 'counterbalance = "none"'))
    with Station() as station:
        work = lambda: record_participant(folder, "P01", live=live_runner(station), ask=station.ask)  # noqa: E731
        thread, out = in_thread(work)
        with station_page(station) as (page, errors, outside):
            wait_title(page, "Timed trials")
            page.keyboard.press("Space")
            page.wait_for_selector("#questionnaire:not([hidden])", timeout=20000)
            page.click("#q-submit")  # nothing chosen yet: sent back
            page.wait_for_function("document.getElementById('q-problem').textContent !== ''")
            assert page.locator(".item.wrong").count() == 10 + 2  # the SUS items and two demographics
            sliders = page.locator("input[type=range]")
            for i in range(sliders.count()):
                box = sliders.nth(i).bounding_box()
                sliders.nth(i).click(position={"x": box["width"] * (0.1 + 0.08 * i), "y": box["height"] / 2})
            for n in range(1, 11):
                page.click(f"{item(['sus', n])} input[value='{1 + n % 5}']")
            page.click(f"{item(['demo', 'age_band'])} input[value='25-34']")
            page.click(f"{item(['demo', 'handedness'])} input[value='left']")
            page.click("#q-submit")
            wait_title(page, "Thank you")
            thread.join(30)
    summary, _ = out["value"]
    assert "questionnaires: P01, keyboard: raw TLX" in summary and "SUS" in summary
    tlx = read_answers(answers_path(folder, "tlx"), "tlx")
    sus = read_answers(answers_path(folder, "sus"), "sus")
    demo = read_answers(answers_path(folder, "demographics"), "demographics")
    assert len(tlx) == 6 and all(r["rating"] % 5 == 0 for r in tlx) and len({r["rating"] for r in tlx}) > 1
    assert [r["rating"] for r in sorted(sus, key=lambda r: r["item"])] == [1 + n % 5 for n in range(1, 11)]
    assert {(r["question"], r["answer"]) for r in demo} == {("age_band", "25-34"), ("handedness", "left")}
    assert errors == [] and outside == []


def test_a_gamepad_is_mapped_on_the_page(tmp_path):
    """The mapping page: the prompts, the pad's live values, and the settings it writes read the pad as
    mapped (here a pad whose stick is axes 2 and 3, forward +, and whose buttons 7, 6, 5, 4 are armcli's)."""
    from armcli.formats.toml_files import load_interface_settings, write_gamepad_mapping

    rest = "[[0, 0, 0, 0], [false, false, false, false, false, false, false, false], 0]"
    with Station() as station:
        thread, out = in_thread(station.map_gamepad)
        with station_page(station, PAD) as (page, errors, outside):
            page.wait_for_function("document.getElementById('m-prompt').textContent.includes('right')")
            page.evaluate(f"armcliPad([{rest}, [[0, 0, 0.95, 0], [], 0]])")
            page.wait_for_function("document.getElementById('m-live').textContent.includes('2: 0.95')")
            page.evaluate(f"armcliPad([{rest}])")
            page.wait_for_function("document.getElementById('m-prompt').textContent.includes('forward')")
            assert "X: axis 2" in page.text_content("#m-assigned")
            states = [rest, "[[0, 0, 0, 0.9], [], 0]", rest]
            for button in (7, 6, 5, 4):
                states += [f"[[0, 0, 0, 0], {str([i == button for i in range(8)]).lower()}, 0]", rest]
            page.evaluate(f"armcliPad([{', '.join(states)}])")
            page.wait_for_function("document.getElementById('m-prompt').textContent.startsWith('Done')")
            thread.join(10)
    assert out["value"] == {"device_axis_x": 2, "device_axis_y": 3, "device_y_sign": 1, "device_buttons": [7, 6, 5, 4]}
    written = write_gamepad_mapping(tmp_path / "pad.toml", out["value"])
    assert load_interface_settings("joystick", tmp_path / "pad.toml") == written
    assert errors == [] and outside == []
