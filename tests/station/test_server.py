"""The station's server: loopback only, a token on every path, the page's own origin, one page at a time,
the bundled files and nothing else; and its page source keeps a recording's order."""

from __future__ import annotations

import asyncio
import queue

import pytest

pytest.importorskip("aiohttp", reason="the station extra is not installed")

import aiohttp  # noqa: E402

from armcli.errors import DeviceError  # noqa: E402
from armcli.events import KeyDown, KeyUp  # noqa: E402
from armcli.station.protocol import PageInput  # noqa: E402
from armcli.station.server import Station  # noqa: E402


async def _get(url: str) -> int:
    async with aiohttp.ClientSession() as session:
        async with session.get(url) as response:
            return response.status


async def _socket(url: str, origin: str):
    session = aiohttp.ClientSession()
    try:
        return session, await session.ws_connect(url, headers={"Origin": origin})
    except aiohttp.WSServerHandshakeError as exc:
        await session.close()
        return None, exc.status


def test_only_the_token_the_origin_one_page_and_the_bundle_get_in():
    async def probe(station: Station) -> dict:
        base, origin = station.url, station.origin
        wrong = base.replace(station.token, "x" * len(station.token))
        found = {
            "page": await _get(base),
            "wrong token": await _get(wrong),
            "bundle file": await _get(base + "static/station.js"),
            "not in the bundle": await _get(base + "static/server.py"),
            "outside the bundle": await _get(base + "static/..%2F..%2Fserver.py"),
            "wrong token, bundle": await _get(wrong + "static/station.js"),
        }
        _, found["another origin"] = await _socket(base + "ws", "http://evil.example")
        _, found["wrong token, socket"] = await _socket(wrong + "ws", origin)
        session, first = await _socket(base + "ws", origin)
        found["first page"] = 101 if first is not None and not isinstance(first, int) else first
        _, found["second page"] = await _socket(base + "ws", origin)
        await first.close()
        await session.close()
        return found

    with Station() as station:
        assert station.url.startswith("http://127.0.0.1:")
        found = asyncio.run(probe(station))
        bound = [address[0] for address in station._runner.addresses]
    assert found == {
        "page": 200,
        "wrong token": 404,
        "bundle file": 200,
        "not in the bundle": 404,
        "outside the bundle": 404,
        "wrong token, bundle": 404,
        "another origin": 403,
        "wrong token, socket": 404,
        "first page": 101,
        "second page": 409,
    }
    assert bound == ["127.0.0.1"]
    assert any("another origin" in why for why in station.refused)


def flat(pairs: list) -> list:
    return [v for pair in pairs for v in pair]


class FakeStation:
    """What a PageSource needs of a station: its inbox, the page's clock, the block's clock and speed."""

    def __init__(self) -> None:
        from armcli.station.protocol import PageClock

        self.inbox: queue.Queue = queue.Queue()
        self.page_clock = PageClock()
        self.page_clock.heard(0.0, 100.0)  # the page's 0 ms is the server's 100 s
        self.clock_zero, self.speed = 100.0, 1.0


def test_the_page_source_applies_each_input_at_the_tick_it_happened_at_in_order():
    from armcli.station.server import PageSource

    station = FakeStation()
    source = PageSource(station, PageInput(), 1 / 60)  # type: ignore[arg-type]
    station.inbox.put((100.530, {"type": "keydown", "key": "w", "page_ms": 520.0}))
    station.inbox.put((100.535, {"type": "keyup", "key": "w", "page_ms": 510.0}))  # stamped earlier: kept in order
    station.inbox.put((100.536, {"type": "escape", "page_ms": 536.0}))
    assert source.events_until(31 / 60) == []  # 0.5167: before either happened
    tick = 32 / 60  # 0.5333: the first tick at or after 0.52
    assert source.events_until(tick) == [KeyDown(tick, "w"), KeyUp(tick, "w")]
    assert flat(source.input_times) == pytest.approx([0.52, 0.53, 0.51, 0.535])
    # the key-up happened at 0.51, before the tick of 0.5167, but came after it: late (the key-down is not)
    assert source.actions == ["escape"] and source.late_inputs == 1
    # one that happened at 0.1 s but came only now is applied at this tick, and counted late
    station.inbox.put((100.6, {"type": "keydown", "key": "a", "page_ms": 100.0}))
    assert source.events_until(37 / 60) == [KeyDown(37 / 60, "a")]
    assert source.late_inputs == 2 and source.input_times[-1] == pytest.approx((0.1, 0.6))


def test_an_input_never_happens_after_it_arrived_nor_without_a_known_clock():
    from armcli.station.server import PageSource

    station = FakeStation()
    source = PageSource(station, PageInput(), 1 / 60)  # type: ignore[arg-type]
    station.inbox.put((100.2, {"type": "keydown", "key": "w", "page_ms": 900.0}))  # a page clock run ahead
    assert source.events_until(13 / 60) == [KeyDown(13 / 60, "w")]
    assert flat(source.input_times) == pytest.approx([0.2, 0.2])
    station.page_clock.offset_s = None  # a new page, not heard from yet: its inputs cannot be placed
    station.inbox.put((100.3, {"type": "keyup", "key": "w", "page_ms": 300.0}))
    station.inbox.put((100.3, {"type": "keyup", "key": "w", "page_ms": float("nan")}))
    assert source.ignored_messages == 0
    assert source.events_until(19 / 60) == []
    assert source.ignored_messages == 2  # neither is lost silently: counted, with why the first was refused
    assert source.first_ignored == "keyup: the page's clock is not known before its first message"


def test_the_speed_is_bounded():
    from armcli.errors import ArmcliError

    with pytest.raises(ArmcliError, match="speed must be from 0.1 to 20"):
        Station(speed=100.0)


def test_an_input_during_a_pause_is_applied_at_the_tick_after_it():
    """A key pressed while paused happened before the session went on; it can only be applied once it
    does, so it gets that tick's time (a replay applies it there too), its own time kept beside."""
    from armcli.station.server import PageSource

    station = FakeStation()
    source = PageSource(station, PageInput(), 1 / 60)  # type: ignore[arg-type]
    station.inbox.put((103.0, {"type": "keydown", "key": "w", "page_ms": 3000.0}))
    source.poll()  # during the pause: read, not yet an event
    assert source.pending == [] and len(source.unread) == 1
    station.clock_zero = 100.5  # the pause took half a second: the block's clock moved on by as much
    assert source.events_until(3.5) == [KeyDown(3.5, "w")]
    assert flat(source.input_times) == pytest.approx([2.5, 2.5])


def test_an_observer_watches_what_the_page_is_sent_and_cannot_drive_it():
    async def watch(station: Station) -> tuple:
        page_session, page = await _socket(station.url + "ws", station.origin)
        seen_session, seen = await _socket(station.observer_url + "ws", station.origin)
        _, stranger = await _socket(station.observer_url + "ws", "http://evil.example")
        await seen.send_str('{"type": "keydown", "key": "w", "sim_t": 0}')  # ignored: it only watches
        await asyncio.sleep(0.2)
        station.send({"type": "state", "t": 1.0})
        got = (await page.receive_json(timeout=5), await seen.receive_json(timeout=5))
        for socket, session in ((page, page_session), (seen, seen_session)):
            await socket.close()
            await session.close()
        return got, stranger, await _get(station.observer_url)

    with Station() as station:
        (to_page, to_observer), stranger, page_status = asyncio.run(watch(station))
        inbox = [station.inbox.get_nowait()[1]["type"] for _ in range(station.inbox.qsize())]
    assert to_page == to_observer == {"type": "state", "t": 1.0}
    assert stranger == 403 and page_status == 200
    assert "keydown" not in inbox


def test_the_gamepad_mapping_stops_on_escape_or_a_closed_page():
    from armcli.errors import DeviceError

    for ending in ("escape", "gone"):
        station = Station()
        station.connected.set()  # as if a page were there: the mapping reads its inbox
        station.inbox.put((0.0, {"type": "gamepad", "axes": [0, 0], "buttons": []}))
        station.inbox.put((0.0, {"type": ending}))
        with pytest.raises(DeviceError, match="stopped before it finished"):
            station.map_gamepad()


def test_a_signal_during_the_pause_ends_the_block():
    """Station.stop() while the page has paused the session: the pacer ends it (it used to wait for Space)."""
    import threading

    from armcli.station.server import PagePacer, PageSource
    from armcli.study.build import build_session

    station = FakeStation()
    station.stopping = threading.Event()
    plan = build_session("keyboard", trials=1, seed=1, source="human")
    source = PageSource(station, PageInput(), plan.config.dt_s)  # type: ignore[arg-type]
    pacer = PagePacer(station, plan, "timed", source)  # type: ignore[arg-type]
    pacer.paused = True
    threading.Timer(0.05, station.stopping.set).start()
    assert pacer._screen_actions() is True and pacer.ended == "signal"


def test_a_microphone_chunk_is_kept_and_each_accepted_command_becomes_speech():
    """PageSource's microphone path with a stand-in recogniser: every chunk is kept (the audio starts at the
    first chunk's start, silence before), and a verdict with a command is a Speech event at the audio's
    start plus its known time, one without a command none."""
    from types import SimpleNamespace

    import numpy as np

    from armcli.events import Speech
    from armcli.station.server import PageSource

    class Listener:
        def __init__(self):
            self.fed = 0

        def feed(self, samples):
            self.fed += len(samples)
            if self.fed == 3200:  # the second chunk ends an utterance: accepted, and one rejected
                return [SimpleNamespace(command="pick", known_s=0.15), SimpleNamespace(command="", known_s=0.2)]
            return []

    station = FakeStation()
    source = PageSource(station, PageInput(), 1 / 60, Listener())  # type: ignore[arg-type]
    chunk = np.full(1600, 7, np.int16).tobytes()  # 0.1 s
    station.inbox.put((100.5, {"type": "audio", "page_ms": 500.0, "pcm": chunk}))  # ended at 0.5 s: began at 0.4
    station.inbox.put((100.6, {"type": "audio", "page_ms": 600.0, "pcm": chunk}))
    assert source.events_until(0.55) == [Speech(0.55, "pick")]  # known at 0.4 + 0.15 = 0.55
    audio = source.audio()
    assert len(audio) == round(0.4 * 16000) + 3200 and not audio[:6400].any() and (audio[6400:] == 7).all()


def test_mediapipes_files_are_served_only_when_the_station_has_them(tmp_path):
    """The hands route serves the pinned package's files from the checked folder, and only those; a station
    without the folder serves none of them."""
    folder = tmp_path / "hands"
    folder.mkdir()
    (folder / "hands.js").write_text("// stand-in")
    (folder / "secret.txt").write_text("not MediaPipe's")

    async def probe(station: Station) -> dict:
        base = station.url + "static/hands/"
        return {name: await _get(base + name) for name in ("hands.js", "secret.txt", "..%2Fsecret.txt")}

    with Station(hands=folder) as station:
        assert asyncio.run(probe(station)) == {"hands.js": 200, "secret.txt": 404, "..%2Fsecret.txt": 404}
    with Station() as station:
        assert asyncio.run(probe(station)) == {"hands.js": 404, "secret.txt": 404, "..%2Fsecret.txt": 404}


def test_the_hands_folder_is_checked_file_by_file(tmp_path, monkeypatch):
    from armcli.station.bundle import HANDS_FILES, HANDS_VARIABLE, hands_folder

    monkeypatch.setenv(HANDS_VARIABLE, str(tmp_path))
    with pytest.raises(DeviceError, match="hands.js: missing; .*make station-hands"):
        hands_folder()
    for name in HANDS_FILES:
        (tmp_path / name).write_bytes(b"")
    with pytest.raises(DeviceError, match="not the file of @mediapipe/hands"):
        hands_folder()


def reach_frame(where) -> dict:
    from fixtures import webcam_frame

    image, world = webcam_frame(where)
    return {"type": "hand_frame", "image": image, "world": world, "aspect": 4 / 3, "page_ms": 1.0}


CORNERS = [(x, y, z) for x in (-0.2, 0.2) for y in (-0.1, 0.3) for z in (0.5, 0.9)]


def calibrating_station() -> tuple[Station, list]:
    """A station (not serving) whose page is a queue: what it would send is kept in the list."""
    station = Station(webcam=True, reach_seconds=0.3)
    sent: list = []
    station.send = sent.append
    station.connected.set()
    return station, sent


def test_the_reach_calibration_asks_again_until_it_can_make_a_box():
    """A hand held still cannot give a box: the page is told why and asked again; the next try's frames
    give it."""
    import threading
    import time

    station, sent = calibrating_station()

    def participant() -> None:
        station.inbox.put((0.0, {"type": "space"}))
        for _ in range(40):
            station.inbox.put((0.0, reach_frame((0.0, 0.1, 0.6))))  # a hand held still
        while "calibration_problem" not in [m["type"] for m in sent]:
            time.sleep(0.01)
        station.inbox.put((0.0, {"type": "space"}))
        for where in CORNERS * 5:
            station.inbox.put((0.0, reach_frame(where)))

    threading.Thread(target=participant, daemon=True).start()
    reach = station.calibrate_reach()
    kinds = [m["type"] for m in sent]
    assert kinds == ["calibration", "calibrating", "calibration_problem", "calibrating", "calibration_done"]
    assert "left and right" in sent[2]["why"]
    assert reach is not None and reach["frames"] == 40


def test_the_reach_calibration_makes_the_box_from_the_frames_after_space():
    station, sent = calibrating_station()
    station.inbox.put((0.0, reach_frame((0.0, 0.0, 0.3))))  # before Space: not part of the reach
    station.inbox.put((0.0, {"type": "space"}))
    for where in CORNERS * 5:
        station.inbox.put((0.0, reach_frame(where)))
    reach = station.calibrate_reach()
    assert [m["type"] for m in sent] == ["calibration", "calibrating", "calibration_done"]
    assert reach["frames"] == 40 and reach["seconds"] == 0.3
    for name, span in zip(("x_range_m", "y_range_m", "z_range_m"), [(-0.2, 0.2), (-0.1, 0.3), (0.5, 0.9)]):
        assert reach[name] == pytest.approx(span, abs=1e-9)
    station.inbox.put((0.0, {"type": "gone"}))
    assert station.calibrate_reach() is None  # the page gone: no box
    station.inbox.put((0.0, {"type": "space"}))
    station.inbox.put((0.0, {"type": "webcam_failed", "why": "NotAllowedError: permission denied"}))
    with pytest.raises(DeviceError, match="could not open a webcam: NotAllowedError"):
        station.calibrate_reach()
    # The page opens the camera when the calibration screen shows, so it fails before Space: said at once
    # (it used to be dropped while waiting for Space, and the calibration asked again for ever).
    station.inbox.put((0.0, {"type": "webcam_failed", "why": "NotFoundError: no camera"}))
    with pytest.raises(DeviceError, match="could not open a webcam: NotFoundError"):
        station.calibrate_reach()


def test_the_webcam_option_says_what_it_needs(tmp_path, monkeypatch, capsys):
    """--webcam is the station's, for the depth interface; without MediaPipe Hands' files it says how to get
    them before anything is served, in one line."""
    from armcli.cli.app import invoke
    from armcli.station.bundle import HANDS_VARIABLE

    assert invoke(["session", "--interface", "depth", "--webcam"]) == 2
    assert "--webcam is for --live --browser --interface depth" in capsys.readouterr().err
    assert invoke(["session", "--live", "--browser", "--webcam"]) == 2  # the keyboard has no hand
    monkeypatch.setenv(HANDS_VARIABLE, str(tmp_path / "nowhere"))
    capsys.readouterr()
    assert invoke(["session", "--interface", "depth", "--live", "--browser", "--webcam"]) != 0
    err = capsys.readouterr().err
    assert "make station-hands" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    folder = tmp_path / "lab"
    assert invoke(["study", "init", str(folder), "--participants", "2"]) == 0
    capsys.readouterr()
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--webcam"]) == 2
    assert "add --browser" in capsys.readouterr().err
