"""The station's server: loopback only, a token on every path, the page's own origin, one page at a time,
the bundled files and nothing else; and its page source keeps a recording's order."""

from __future__ import annotations

import asyncio
import queue

import pytest

pytest.importorskip("aiohttp", reason="the station extra is not installed")

import aiohttp  # noqa: E402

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


def test_the_page_source_applies_inputs_at_their_tick_in_order():
    from armcli.station.server import PageSource

    class Fake:
        inbox: queue.Queue = queue.Queue()

    station = Fake()
    source = PageSource(station, PageInput())  # type: ignore[arg-type]
    station.inbox.put((0.0, {"type": "keydown", "key": "w", "sim_t": 0.52}))
    station.inbox.put((0.0, {"type": "keyup", "key": "w", "sim_t": 0.51}))  # stamped earlier: kept in order
    station.inbox.put((0.0, {"type": "escape"}))
    assert source.events_until(0.5) == []
    assert source.events_until(0.55) == [KeyDown(0.52, "w"), KeyUp(0.52, "w")]
    assert source.actions == ["escape"]


def test_the_speed_is_bounded():
    from armcli.errors import ArmcliError

    with pytest.raises(ArmcliError, match="speed must be from 0.1 to 20"):
        Station(speed=100.0)


def test_an_input_during_a_pause_is_applied_at_the_tick_after_it():
    """A key pressed while paused is stamped by the page before the pause's end; it can only be applied once
    the session goes on, so it gets that tick's time (a replay applies it there too)."""
    from armcli.station.server import PageSource

    class Fake:
        inbox: queue.Queue = queue.Queue()

    station = Fake()
    source = PageSource(station, PageInput())  # type: ignore[arg-type]
    station.inbox.put((0.0, {"type": "keydown", "key": "w", "sim_t": 3.0}))
    source.poll()  # during the pause: read, not yet an event
    assert source.pending == [] and len(source.unread) == 1
    assert source.events_until(3.5) == [KeyDown(3.5, "w")]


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
