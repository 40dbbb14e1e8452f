"""The station in headless Chromium (WebGL by software rendering; every request but the station's own on
127.0.0.1 aborted): a keyboard session driven by keyboard.down/up at a scripted participant's times, a
joystick through an injected gamepad, the depth interface through injected hand positions, the practice
block, the pause screen and Esc Esc. Every browser session's own recording replays headless to its
trials.csv byte for byte."""

from __future__ import annotations

import os
import shutil
import threading
import time
from contextlib import contextmanager

import pytest
from helpers import CHROMIUM_FLAGS, ROOT

pytest.importorskip("aiohttp", reason="the station extra is not installed")
pytest.importorskip("playwright", reason="playwright is not installed")
if shutil.which("chromium") is None:
    pytest.skip("Debian's chromium is not installed (make test installs it when it can)", allow_module_level=True)

from armcli.formats.trials import trials_csv_text  # noqa: E402
from armcli.station.server import Station  # noqa: E402
from armcli.study.build import build_session, plan_replay, run_plan  # noqa: E402

pytestmark = pytest.mark.slow

#: Chromium for the station: WebGL through SwiftShader, and every host name but 127.0.0.1 unresolvable.
FLAGS = [f for f in CHROMIUM_FLAGS if not f.startswith("--host-resolver-rules")] + [
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
PLAYWRIGHT_KEYS = {"up": "ArrowUp", "down": "ArrowDown", "left": "ArrowLeft", "right": "ArrowRight",
                   "page_up": "PageUp", "page_down": "PageDown"}  # fmt: skip


@contextmanager
def station_page(station: Station, init_script: str | None = None):
    """The station's page in headless Chromium; yields (page, errors, requests outside the station)."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    outside: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=FLAGS)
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


def test_a_keyboard_session_driven_by_key_events(tmp_path):
    scripted = run_plan(build_session("keyboard", task=1, trials=2, seed=11, participant="P02"))
    human = build_session("keyboard", task=1, trials=2, seed=11, participant="P02", source="human")
    with Station() as station:
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station) as (page, errors, outside):
            start(station, page)
            for event in scripted.parts[0].events:  # at the scripted participant's times
                target = station.clock_zero + event.t
                while time.monotonic() < target:
                    time.sleep(0.0005)
                press = page.keyboard.down if event.type == "key_down" else page.keyboard.up
                press(PLAYWRIGHT_KEYS.get(event.key, event.key))
                if event is scripted.parts[0].events[len(scripted.parts[0].events) // 2]:
                    shot = tmp_path / "station.png"  # mid-session: the scene, the clock and the legend
                    page.screenshot(path=str(shot))
                    if os.environ.get("ARMCLI_UPDATE_GOLDEN"):  # the docs' picture, refreshed by make golden
                        shutil.copy(shot, ROOT / "docs" / "station.png")
            thread.join(120)
            wait_title(page, "Done")
    run = out["value"].run
    assert errors == [] and outside == []
    assert len(run.trials) == 2 and replays_alone(run, tmp_path)
    timing = run.segments[-1].timing  # what the station measured, kept in the recording's segment
    assert timing["ticks"] > 100 and timing["round_trips"] >= 4 and timing["frames_per_s"] > 0
    measured, wanted = holds(run.parts[0].events), holds(scripted.parts[0].events)
    assert [k for k, _ in measured] == [k for k, _ in wanted]  # every press arrived, in order
    # Holds are exact to the page's stamping: within two ticks (33 ms), whatever the latency.
    close = sum(abs(a - b) <= 2 / 60 + 1e-9 for (_, a), (_, b) in zip(measured, wanted))
    assert close >= 0.9 * len(wanted), (close, len(wanted))


PAD = """
window.__pad = {axes: [0, 0], buttons: [false, false, false, false]};
navigator.getGamepads = () => [{axes: window.__pad.axes, buttons: window.__pad.buttons.map(p => ({pressed: p}))}];
"""


def test_a_joystick_session_through_an_injected_gamepad(tmp_path):
    human = build_session("joystick", trials=1, seed=3, time_limit_s=2.0, source="human")
    with Station() as station:
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station, PAD) as (page, errors, outside):
            start(station, page)
            for at, script in [
                (0.3, "__pad.axes = [0.8, 0]"),
                (0.8, "__pad.buttons = [false, true, false, false]"),
                (1.0, "__pad.axes = [0, -0.6]"),
                (1.4, "__pad.axes = [0, 0]; __pad.buttons = [false, false, false, false]"),
            ]:
                while time.monotonic() < station.clock_zero + at:
                    time.sleep(0.001)
                page.evaluate(script)
            thread.join(30)
    run = out["value"].run
    kinds = [(e.type, getattr(e, "axis", getattr(e, "button", None))) for e in run.parts[0].events]
    assert ("joy_axis", "x") in kinds and ("joy_button", 2) in kinds and ("joy_axis", "y") in kinds
    pushed = [e.value for e in run.parts[0].events if e.type == "joy_axis" and e.axis == "y"]
    assert pushed[0] == pytest.approx(0.6)  # the Gamepad API's forward (-) is the joystick's + (device_y_sign)
    assert errors == [] and outside == [] and replays_alone(run, tmp_path)


def test_a_depth_session_through_injected_hand_positions(tmp_path):
    human = build_session("depth", trials=1, seed=5, time_limit_s=2.0, source="human")
    with Station() as station:
        thread, out = in_thread(lambda: station.run_block(human, "timed"))
        with station_page(station) as (page, errors, outside):
            start(station, page)
            for i in range(12):
                while time.monotonic() < station.clock_zero + 0.1 * i:
                    time.sleep(0.001)
                page.evaluate(f"armcliStation.hand({0.25 if i < 8 else 0.0}, 0.05, 0.75)")
            thread.join(30)
    run = out["value"].run
    hands = [e for e in run.parts[0].events if e.type == "hand"]
    assert len(hands) == 12 and hands[0].x == pytest.approx(0.25)
    assert errors == [] and outside == [] and replays_alone(run, tmp_path)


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
