"""Station benchmark: a scripted participant's keyboard session driven through the participant's station in
headless Chromium (software WebGL, loopback only, 1x real time), and the timing the station records.

Run with ``make bench`` (it needs Debian's chromium; without it the script says so and passes nothing).
Printed: ticks, ticks run late (more than a tick behind the wall clock), the page's input-to-state round
trip (a probe sent by the page, answered with the next state: at most a tick's wait plus the transport)
as median and 99th percentile, each input's way from the page to armcli (its own time stamp to its arrival)
and how many came later than the input lag (applied a tick or more after they happened), and the page's
frames per second. Targets, as ratios to the run's own tick period or counts, so that a busy host does not
decide them: no tick run late, no input later than the default input lag, and the round trip's 99th
percentile within 1.5 tick periods (an input reaches the state the next tick draws).
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from pathlib import Path

from checks import print_checks

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from armcli.station.server import Station  # noqa: E402
from armcli.study.build import build_session, run_plan  # noqa: E402

KEYS = {"up": "ArrowUp", "down": "ArrowDown", "left": "ArrowLeft", "right": "ArrowRight", "page_up": "PageUp",
        "page_down": "PageDown"}  # fmt: skip
TRIALS, SEED = 3, 11
#: The page's size, px (software rendering's cost grows with it).
VIEWPORT = (640, 400)


def drive(station: Station, events: list, page) -> None:
    """Press and release each key at the scripted participant's time."""
    while station.clock_zero is None:
        time.sleep(0.001)
    for event in events:
        while time.monotonic() < station.clock_zero + event.t:
            time.sleep(0.0005)
        (page.keyboard.down if event.type == "key_down" else page.keyboard.up)(KEYS.get(event.key, event.key))


def main() -> int:
    if shutil.which("chromium") is None:
        print("bench_station: Debian's chromium is not installed; nothing measured")
        return 0
    from helpers import CHROMIUM_FLAGS
    from playwright.sync_api import sync_playwright

    flags = [f for f in CHROMIUM_FLAGS if not f.startswith("--host-resolver-rules")] + [
        "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
        "--use-gl=angle",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
    ]
    scripted = run_plan(build_session("keyboard", task=1, trials=TRIALS, seed=SEED))
    human = build_session("keyboard", task=1, trials=TRIALS, seed=SEED, source="human")
    out: dict = {}
    with Station() as station:
        thread = threading.Thread(target=lambda: out.update(o=station.run_block(human, "timed")), daemon=True)
        thread.start()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=flags)
            width, height = VIEWPORT
            page = browser.new_context(viewport={"width": width, "height": height}).new_page()
            page.goto(station.url)
            station.wait_for_page(30)
            time.sleep(1.0)  # the scene's screen
            page.keyboard.press("Space")
            drive(station, scripted.parts[0].events, page)
            thread.join(300)
            browser.close()
    timing = out["o"].run.segments[-1].timing
    tick_ms = 1000.0 * human.config.dt_s
    print(f"A keyboard session of {TRIALS} trials through the station (headless Chromium, software WebGL, 1x):")
    nan = float("nan")
    head = ("ticks", 7), ("late", 5), ("probes", 7), ("to state p50/p99 ms", 20), ("transport p50/p99 ms", 21)
    print(" ".join(f"{name:>{width}}" for name, width in head) + f" {'frames/s':>9}")
    print(
        f"{timing['ticks']:>7} {timing['late_ticks']:>5} {timing['round_trips']:>7} "
        f"{timing.get('round_trip_ms_p50', nan):>10.2f} {timing.get('round_trip_ms_p99', nan):>9.2f} "
        f"{timing.get('transport_ms_p50', nan):>11.2f} {timing.get('transport_ms_p99', nan):>9.2f} "
        f"{timing.get('frames_per_s', nan):>9.1f}"
    )
    print(
        f"inputs {timing['inputs']}, page to armcli p50/p99 {timing.get('input_delay_ms_p50', nan):.2f}/"
        f"{timing.get('input_delay_ms_p99', nan):.2f} ms, {timing['late_inputs']} later than the input lag "
        f"({timing['input_lag_ms']:g} ms)"
    )
    p99 = timing.get("round_trip_ms_p99", float("inf"))
    return print_checks(
        [
            (f"ticks run late: {timing['late_ticks']} of {timing['ticks']} (target 0)", timing["late_ticks"] == 0),
            (
                f"inputs later than the input lag: {timing['late_inputs']} of {timing['inputs']} (target 0: each "
                "applied at the tick it happened at)",
                timing["late_inputs"] == 0,
            ),
            (
                f"input-to-state round trip p99 {p99:.2f} ms = {p99 / tick_ms:.2f} tick periods (target <= 1.5)",
                p99 <= 1.5 * tick_ms,
            ),
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
