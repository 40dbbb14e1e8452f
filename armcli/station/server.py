"""The participant's station: one page in a browser, served by armcli on 127.0.0.1; the simulation stays in
Python at its fixed tick, paced to the wall clock, and streams its state to the page, which only draws it
and sends back what the participant does.

Safe by default: it binds 127.0.0.1 only, every path carries a random token made for this station, the
WebSocket accepts only the page's own origin and one page at a time, and the static route serves the
bundled files and nothing else. aiohttp is the station's one server library (the ``station`` extra).

A session run here is an ordinary live session: its recording is the format every other session writes,
and it replays headless to the same trials.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import queue
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from armcli.errors import ArmcliError, DeviceError
from armcli.kinematics import joint_positions
from armcli.speech.audio import SAMPLE_RATE_HZ
from armcli.station.bundle import BUNDLE, HANDS_FILES, STATIC, hands_content_type
from armcli.station.protocol import (
    ACTIONS,
    DEFAULT_INPUT_LAG_MS,
    MAX_MESSAGE,
    PageClock,
    PageInput,
    ProtocolError,
    audio_message,
    message_type,
    page_ms,
)

#: How often the page is sent the state, Hz (a screen's rate; the simulation ticks at its own).
STATE_HZ = 60.0
#: How long the participant reaches about for the webcam's calibration, s.
REACH_SECONDS = 10.0
INSTALL_HINT = "the browser station needs the station extra: pip install 'armcli[station]'"


def _aiohttp():
    try:
        from aiohttp import WSMsgType, web
    except ImportError:
        raise DeviceError(INSTALL_HINT) from None
    return web, WSMsgType


class Station:
    """A loopback server for one participant's page (see the module's docstring).

    Parameters
    ----------
    port : int
        The port on 127.0.0.1 (0: any free one).
    speed : float
        Simulated seconds per wall-clock second. 1 for people; a test may run a scripted session faster
        (test-only: a person cannot act at another speed than their own).
    status : callable, optional
        Called with a one-line status (participant, interface, block, trial, clock) for the experimenter.
    input_lag_ms : float
        How long after its wall-clock time a tick is computed, ms: an input that reaches armcli within it is
        applied at the very tick it happened at, a later one at the tick being computed (counted in the
        timing as a late input). It delays what the page shows by as much. The default covers loopback with
        a page that renders in software; a lab whose timing shows late inputs raises it.
    microphone : bool
        The depth interface's spoken commands from the page's microphone.
    webcam : bool
        The depth interface's hand from the page's webcam (MediaPipe Hands in the page, or a hand source a
        test or a lab's own tracker gives it as ``window.armcliHandSource``): before the first depth block
        the participant calibrates the input box by reaching about for ``reach_seconds``
        (:meth:`calibrate_reach`), and the block's settings take that box.
    hands : pathlib.Path, optional
        The folder of MediaPipe Hands' files the page loads (:func:`armcli.station.bundle.hands_folder`);
        without it the page needs a hand source of its own.
    enroll : bool
        With the microphone: before the first depth block the participant says the enrollment prompts
        (:meth:`enroll_speech`) and the recogniser's verifier adapts to that voice.
    """

    def __init__(
        self,
        port: int = 0,
        speed: float = 1.0,
        status: Callable[[str], None] | None = None,
        input_lag_ms: float = DEFAULT_INPUT_LAG_MS,
        microphone: bool = False,
        webcam: bool = False,
        hands=None,
        reach_seconds: float = REACH_SECONDS,
        enroll: bool = False,
    ) -> None:
        if not 0.1 <= speed <= 20.0:
            raise ArmcliError(f"the station's speed must be from 0.1 to 20, got {speed!r}")
        if not (isinstance(input_lag_ms, (int, float)) and 0.0 <= input_lag_ms <= 500.0):
            raise ArmcliError(f"the station's input lag must be from 0 to 500 ms, got {input_lag_ms!r}")
        self.speed, self.status = speed, status
        self.input_lag_s = float(input_lag_ms) / 1000.0
        #: The depth interface's spoken commands from the page's microphone (the recogniser runs here).
        self.microphone = microphone
        self.microphone_problem: str | None = None
        self.webcam, self.hands, self.reach_seconds = webcam, hands, float(reach_seconds)
        self.webcam_problem: str | None = None
        #: The input box from the participant's reach (:meth:`calibrate_reach`), once made.
        self.reach: dict | None = None
        self.enroll = enroll and microphone
        #: The participant's speech enrollment (:meth:`enroll_speech`), once made, and the verifier adapted to it.
        self.enrollment: Any = None
        self._adapted_verifier: Any = None
        self.token = secrets.token_urlsafe(18)
        self.inbox: queue.Queue = queue.Queue()
        self.connected = threading.Event()
        self._socket: Any = None
        self._observers: list = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: Any = None
        self._requested_port = port
        self.port = 0
        self._thread: threading.Thread | None = None
        self.refused: list[str] = []  # why each refused request was refused (for the experimenter, and tests)
        #: The wall clock (time.monotonic) at the running block's simulated time 0 (a test drives by it).
        self.clock_zero: float | None = None
        #: Set by :meth:`stop` (a signal: a closed terminal, Ctrl-C): the running block ends at its next tick.
        self.stopping = threading.Event()
        #: Each trial's first tick in the running block, simulated s (a test drives each trial from it).
        self.trial_ticks: dict[int, float] = {}
        #: The page's clock on this one, learnt from its messages (one page per station).
        self.page_clock = PageClock()

    # -- the server ------------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """The page's address (with its token)."""
        return f"http://127.0.0.1:{self.port}/{self.token}/"

    @property
    def observer_url(self) -> str:
        """The experimenter's read-only page (the same token; any number may watch)."""
        return f"{self.url}observe/"

    @property
    def origin(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> Station:
        """Serve on 127.0.0.1 in a thread of its own; returns self once listening."""
        web, _ = _aiohttp()
        ready = threading.Event()
        failure: list[BaseException] = []

        def serve() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self._listen(web))
            except BaseException as exc:  # noqa: BLE001 - the caller learns why the station did not start
                failure.append(exc)
                ready.set()
                return
            ready.set()
            loop.run_forever()
            loop.run_until_complete(self._runner.cleanup())
            loop.close()

        self._thread = threading.Thread(target=serve, name="armcli-station", daemon=True)
        self._thread.start()
        ready.wait(10.0)
        if failure:
            raise DeviceError(f"the station could not listen on 127.0.0.1:{self._requested_port}: {failure[0]}")
        return self

    async def _listen(self, web) -> None:
        app = web.Application()
        app.router.add_get("/{token}/", self._page)
        app.router.add_get("/{token}/static/{name}", self._static)
        app.router.add_get("/{token}/static/hands/{name}", self._hands_file)
        app.router.add_get("/{token}/ws", self._websocket)
        app.router.add_get("/{token}/observe/", self._page)
        app.router.add_get("/{token}/observe/static/{name}", self._static)
        app.router.add_get("/{token}/observe/ws", self._observer_socket)
        app.router.add_get("/favicon.ico", self._no_icon)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, "127.0.0.1", self._requested_port)  # loopback only
        await site.start()
        self.port = self._runner.addresses[0][1]

    def stop(self) -> None:
        """End the running block at its next tick, its trials kept (safe from a signal handler: it only
        sets a flag and queues a message); a block not yet started does not start."""
        self.stopping.set()
        self.inbox.put((time.monotonic(), {"type": "stopped"}))

    def close(self) -> None:
        """Stop serving (the page is told the session ended)."""
        if self._loop is not None and self._loop.is_running():
            self.send({"type": "closed"})
            self._loop.call_soon_threadsafe(self._loop.stop)
        if self._thread is not None:
            self._thread.join(5.0)

    def __enter__(self) -> Station:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _refuse(self, web, status: int, why: str):
        self.refused.append(why)
        return web.Response(status=status, text=why + "\n")

    def _token_ok(self, request) -> bool:
        return secrets.compare_digest(request.match_info["token"], self.token)

    async def _no_icon(self, request):
        web, _ = _aiohttp()
        return web.Response(status=204)  # a browser asks for one; the station has none

    async def _page(self, request):
        web, _ = _aiohttp()
        if not self._token_ok(request):
            return self._refuse(web, 404, "wrong token")
        text = (STATIC / "station.html").read_text(encoding="utf-8")
        return web.Response(text=text, content_type="text/html", headers=_NO_STORE)

    async def _static(self, request):
        web, _ = _aiohttp()
        name = request.match_info["name"]
        if not self._token_ok(request):
            return self._refuse(web, 404, "wrong token")
        if name not in BUNDLE:
            return self._refuse(web, 404, f"not a file of the station: {name[:80]!r}")
        return web.Response(body=(STATIC / name).read_bytes(), content_type=BUNDLE[name], headers=_NO_STORE)

    async def _hands_file(self, request):
        """One of MediaPipe Hands' files (only those :data:`HANDS_FILES` names, from the checked folder)."""
        web, _ = _aiohttp()
        name = request.match_info["name"]
        if not self._token_ok(request):
            return self._refuse(web, 404, "wrong token")
        if self.hands is None or name not in HANDS_FILES:
            return self._refuse(web, 404, f"not a file of the station: hands/{name[:80]!r}")
        body = (self.hands / name).read_bytes()
        return web.Response(body=body, content_type=hands_content_type(name), headers=_NO_STORE)

    def _socket_refused(self, web, request):
        """Why a WebSocket is refused (a response), or None: the token, then the page's own origin."""
        if not self._token_ok(request):
            return self._refuse(web, 404, "wrong token")
        if request.headers.get("Origin") != self.origin:
            return self._refuse(web, 403, f"another origin: {request.headers.get('Origin', '')[:80]!r}")
        return None

    async def _websocket(self, request):
        web, kinds = _aiohttp()
        refused = self._socket_refused(web, request)
        if refused is not None:
            return refused
        if self._socket is not None:
            return self._refuse(web, 409, "a page is connected already")
        socket = web.WebSocketResponse(max_msg_size=MAX_MESSAGE, heartbeat=10.0)
        await socket.prepare(request)
        self._socket = socket
        self.page_clock = PageClock()  # a new page, a new clock
        self.connected.set()
        try:
            async for message in socket:
                try:
                    if message.type == kinds.BINARY:
                        data = audio_message(message.data)  # the microphone's next chunk
                    elif message.type == kinds.TEXT:
                        data = json.loads(message.data)
                    else:
                        break
                except (ValueError, ProtocolError):
                    break  # not the page's: the connection ends
                arrived = time.monotonic()
                if isinstance(data, dict) and _finite(data.get("page_ms")):
                    self.page_clock.heard(float(data["page_ms"]), arrived)  # every message tells the page's clock
                if isinstance(data, dict) and data.get("type") == "ping":  # the transport alone, answered now
                    await socket.send_str(json.dumps({"type": "pong", "page_ms": data.get("page_ms")}))
                self.inbox.put((arrived, data))
        finally:
            self.inbox.put((time.monotonic(), {"type": "gone"}))
        return socket

    async def _observer_socket(self, request):
        """A read-only copy of what the page is sent, for the experimenter's second screen."""
        web, _ = _aiohttp()
        refused = self._socket_refused(web, request)
        if refused is not None:
            return refused
        socket = web.WebSocketResponse(max_msg_size=MAX_MESSAGE, heartbeat=10.0)
        await socket.prepare(request)
        self._observers.append(socket)
        try:
            async for _ in socket:  # what an observer sends is ignored: it only watches
                pass
        finally:
            self._observers.remove(socket)
        return socket

    def send(self, message: dict) -> None:
        """Send the page (and every observer) a message (from any thread; dropped when none is connected)."""
        if self._loop is None or (self._socket is None and not self._observers):
            return
        text = json.dumps(message, separators=(",", ":"))

        async def push() -> None:
            for socket in [self._socket, *self._observers]:
                if socket is not None and not socket.closed:
                    await socket.send_str(text)

        asyncio.run_coroutine_threadsafe(push(), self._loop)

    def wait_for_page(self, timeout_s: float = 600.0) -> None:
        """Block until the participant's page has connected."""
        if not self.connected.wait(timeout_s):
            raise DeviceError(f"no page connected to {self.url} in {timeout_s:g} s")

    # -- a session on the page -------------------------------------------------------------------------
    def run_block(self, plan, block: str, say_first: str = "space") -> BlockOutcome:
        """Run ``plan`` on the page as one block (``practice`` or ``timed``): the page shows the block's
        screen and waits for Space (``say_first``), then the session runs at the simulation's tick, paced
        to the wall clock; Esc pauses it, Esc again ends it (its trials are kept), Space resumes it."""
        from armcli.study.build import run_plan

        self.wait_for_page()
        listening = self.microphone and plan.config.interface == "depth"
        webcam = self.webcam and plan.config.interface == "depth"
        if webcam:
            if self.reach is None:
                self.reach = self.calibrate_reach()
            if self.reach is None:
                return BlockOutcome(None, interrupted=True, lost=True, stopped=self.stopping.is_set())
            plan = _with_reach(plan, self.reach)
        if listening and self.enroll and self.enrollment is None:
            self.enrollment = self.enroll_speech()
            if self.enrollment is None:
                return BlockOutcome(None, interrupted=True, lost=True, stopped=self.stopping.is_set())
        self.send({**_scene(plan, block), "speed": self.speed, "microphone": listening, "webcam": webcam})
        if say_first == "space" and not self._wait_for("space"):
            return BlockOutcome(None, interrupted=True, lost=True, stopped=self.stopping.is_set())
        self.trial_ticks = {}
        source = PageSource(self, PageInput(plan.settings), plan.config.dt_s, self._listener() if listening else None)
        pacer = PagePacer(self, plan, block, source)
        run = run_plan(plan, live=source, observer=pacer)
        run.parts[-1] = dataclasses.replace(run.parts[-1], input_times=source.input_times)
        self.send({"type": "microphone_off"})
        run.segments[-1] = dataclasses.replace(
            run.segments[-1], timing=pacer.timing(), reach_calibration=self.reach if webcam else None
        )
        self.send(
            {
                "type": "block_done",
                "block": block,
                "trials": len(run.trials),
                "succeeded": sum(r.success for r in run.trials),
                "ended": pacer.ended,
            }
        )
        return BlockOutcome(
            run,
            interrupted=pacer.ended == "escape",
            lost=pacer.ended == "gone",
            stopped=pacer.ended == "signal",
            audio=source.audio() if listening else None,
            audio_start_t=source.audio_start_t,
            enrollment=self.enrollment if listening else None,
        )

    def _listener(self):
        """A speech stream of armcli's recogniser (the speech extra; a one-line hint when it is missing), with
        the verifier adapted to the participant's enrollment when there is one."""
        from armcli.speech.recognizer import Recognizer
        from armcli.speech.verifier import CommandVerifier

        if self.enrollment is None:
            return Recognizer().stream()
        if self._adapted_verifier is None:
            from armcli.speech.enrollment import label_of

            utterances = [(u, label_of(p["say"])) for u, p in zip(self.enrollment.samples, self.enrollment.prompts)]
            self._adapted_verifier = CommandVerifier().adapted(utterances, self.enrollment.strength)
        return Recognizer(verifier=self._adapted_verifier).stream()

    def enroll_speech(self):
        """The speech enrollment screen (:func:`armcli.station.screens.enroll_speech`)."""
        from armcli.station.screens import enroll_speech

        return enroll_speech(self)

    def calibrate_reach(self) -> dict | None:
        """The webcam's reach calibration (:func:`armcli.station.screens.calibrate_reach`)."""
        from armcli.station.screens import calibrate_reach

        return calibrate_reach(self)

    def ask(self, items: list, interface: str) -> dict:
        """Ask questionnaire ``items`` (:func:`armcli.study.questionnaire.asked`) on the page: NASA-TLX as
        21-point sliders, its pairwise weights and SUS as choices, the demographics; every answer checked
        as the terminal checks it, the page asked again for those that do not pass. Returns the values."""
        from armcli.study.questionnaire import check_answers

        self.wait_for_page()
        self.send({"type": "questionnaire", "interface": interface, "items": [_form_item(q) for q in items]})
        while True:
            _, message = self.inbox.get()
            kind = message_type(message)
            if kind == "gone":
                raise DeviceError("the participant's page closed during the questionnaires")
            if kind != "answers" or not isinstance(message.get("answers"), list):
                continue
            given = {
                tuple(pair[0]): pair[1]
                for pair in message["answers"]
                if isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], list)
            }
            values, problems = check_answers(items, given)
            if not problems:
                self.send({"type": "questionnaire_done"})
                return values
            self.send({"type": "questionnaire_problems", "problems": [[list(k), v] for k, v in problems.items()]})

    def map_gamepad(self) -> dict:
        """The gamepad mapping page: the page shows each prompt (:class:`~armcli.station.mapping.GamepadMapper`)
        and the pad's live values while the experimenter works the pad; returns the joystick settings'
        device fields. Esc on the page, or the page closing, stops it (a DeviceError)."""
        from armcli.station.mapping import GamepadMapper

        self.wait_for_page()
        mapper = GamepadMapper()
        shown = None
        while True:
            view = {"prompt": mapper.prompt, "problem": mapper.problem, "assigned": mapper.assigned}
            if view != shown:
                self.send({"type": "mapping", **view})
                shown = view
            if mapper.done:
                return mapper.result()
            _, message = self.inbox.get()
            kind = message_type(message)
            if kind in ("gone", "escape"):
                raise DeviceError("the gamepad mapping was stopped before it finished; nothing written")
            if kind == "gamepad" and isinstance(message.get("axes"), list) and isinstance(message.get("buttons"), list):
                mapper.feed(message["axes"][:16], message["buttons"][:32])

    def _wait_for(self, action: str) -> bool:
        """Drop inputs until the page sends ``action``; False if the page went away first."""
        while True:
            _, message = self.inbox.get()
            kind = message_type(message)
            if kind == action:
                return True
            if kind in ("gone", "stopped"):
                return False


_NO_STORE = {"Cache-Control": "no-store"}


@dataclass
class BlockOutcome:
    """How a block ended: its run (None if it never started), Esc Esc, the page gone, or stopped by a
    signal to armcli (:meth:`Station.stop`)."""

    run: Any
    interrupted: bool
    lost: bool
    stopped: bool = False
    #: The microphone's audio, 16 kHz int16 samples from the block's simulated time 0 (None without one).
    audio: Any = None
    #: When the microphone's first chunk began, simulated s (the audio before it is silence, not heard).
    audio_start_t: float | None = None
    #: The participant's speech enrollment, when the block's recogniser was adapted to it.
    enrollment: Any = None


def _with_reach(plan, reach: dict):
    """The plan with the depth interface's input box made from the participant's reach."""
    box = {name: tuple(reach[name]) for name in ("x_range_m", "y_range_m", "z_range_m")}
    return dataclasses.replace(plan, settings=dataclasses.replace(plan.settings, **box))


def _scene(plan, block: str) -> dict:
    """What the page draws that does not move: the bin, obstacles, object and end-effector sizes, the
    interface, the block, its trial count and the interface's legend."""
    from armcli.analysis.replay import view_scene

    return {
        "type": "scene",
        "block": block,
        "interface": plan.config.interface,
        "task": plan.config.rules.task,
        "trials": plan.config.rules.trials,
        "participant": plan.config.participant,
        **view_scene(plan.arm, plan.layout),
        "legend": _legend(plan),
    }


def _form_item(question) -> dict:
    """One question as the page's form draws it: a slider (TLX), a choice (SUS, a TLX pair, a demographic
    with its answers) or a line of text."""
    from armcli.formats.questionnaires import DEMOGRAPHIC_ANSWERS

    key = list(question.key)
    item: dict[str, Any] = {"key": key, "text": question.text}
    if key[0] == "tlx":
        item.update(kind="slider", low=0, high=100, step=5, ends=["very low", "very high"])
    elif key[0] == "sus":
        item.update(kind="choice", options=["1", "2", "3", "4", "5"], ends=["strongly disagree", "strongly agree"])
    elif key[0] == "pair":
        item.update(kind="choice", options=["1", "2"], labels=[key[1], key[2]])
    else:
        options = DEMOGRAPHIC_ANSWERS[key[1]]
        item.update(kind="choice", options=list(options)) if options else item.update(kind="text")
    return item


def _legend(plan) -> list[str]:
    interface, settings = plan.config.interface, plan.settings
    if interface == "keyboard":
        keys = settings.keys
        return [
            f"{keys['up'].upper()}/{keys['down'].upper()} up/down, {keys['left'].upper()}/{keys['right'].upper()} "
            f"left/right, {keys['near'].upper()}/{keys['far'].upper()} near/far",
            f"{keys['pick'].upper()} pick, {keys['drop'].upper()} drop; arrows turn the view, PageUp/PageDown zoom",
        ]
    if interface == "joystick":
        return ["stick X turns the base, stick Y the selected joint", "buttons 1-3 select a joint, 4 picks/drops"]
    return ["move your hand to a cell of the grid to move the ball (centre: stop)", "thumbs up picks, down drops"]


class PageSource:
    """The page's inputs as an event source (:class:`armcli.sim.session.EventSource`).

    Each input is stamped on the page when it happened (``page_ms``); :class:`PageClock` puts that on the
    server's clock and the block's clock turns it into simulation time. A tick is computed
    ``station.input_lag_s`` after its wall-clock time, so an input that happened before the tick and
    arrived within that lag is applied at the first tick at or after it happened: the session is what the
    participant did, to the tick, whatever the wire's delay. An input that arrives later still is applied at
    the tick being computed (and counted as late). Inputs keep their order. For each input applied,
    :attr:`input_times` keeps when it happened and when it arrived, in simulation time.
    """

    def __init__(self, station: Station, reader: PageInput, dt_s: float, listener=None) -> None:
        self.station, self.reader, self.dt_s = station, reader, dt_s
        self.listener = listener  # a SpeechStream: the page's microphone, heard here
        self.chunks: list[bytes] = []
        self.audio_start_t: float | None = None
        self.clock = station.page_clock
        self.pending: list = []  # (event, happened_t, arrived_t), in arrival order
        self.unread: list = []  # (arrived on the server's clock, message)
        self.pings: list = []
        self.measured: list[dict] = []
        self.pacer: PagePacer | None = None
        self.last_t = 0.0
        self.actions: list[str] = []
        self.input_times: list[tuple[float, float]] = []  # in step with the events delivered
        self.late_inputs = 0
        #: Messages that carried no input armcli could use (an unknown type, a value no device gives, a page
        #: not heard from yet), and why the first was refused: counted, never silent.
        self.ignored_messages = 0
        self.first_ignored: str | None = None

    def wants_observation(self, t: float) -> bool:
        return False

    def poll(self) -> None:
        """Read what the page sent: screen actions to :attr:`actions`, inputs kept to be read at the next tick."""
        while True:
            try:
                arrived, message = self.station.inbox.get_nowait()
            except queue.Empty:
                return
            kind = message_type(message)
            if kind in ACTIONS or kind == "gone":
                self.actions.append(kind)
            elif kind == "ping":  # the page's round-trip probe: echoed with the next state
                self.pings.append(message.get("page_ms"))
            elif kind == "measured":  # what the page measured: a round trip or its frame rate
                self.measured.append(message)
            elif kind == "microphone_failed":  # the page could not open it: the experimenter must know
                self.station.microphone_problem = str(message.get("why", ""))[:200]
            elif kind == "webcam_failed":
                self.station.webcam_problem = str(message.get("why", ""))[:200]
            else:
                self.unread.append((arrived, message))

    def _heard(self, pcm: bytes, ended_t: float) -> list:
        """One chunk of the microphone: kept, and heard; a Speech event for each command the recogniser
        accepts, at the simulated time its verdict was known (the audio's time 0 is the first chunk's
        start)."""
        from armcli.events import Speech

        if self.listener is None:
            return []
        samples = np.frombuffer(pcm, np.int16)
        if self.audio_start_t is None:
            self.audio_start_t = max(0.0, ended_t - len(samples) / SAMPLE_RATE_HZ)
        self.chunks.append(pcm)
        heard = self.listener.feed(samples)
        return [Speech(max(self.audio_start_t + h.known_s, self.last_t), h.command) for h in heard if h.command]

    def audio(self):
        """What the microphone gave, 16 kHz int16, from the block's simulated time 0 (silence before the
        first chunk)."""
        lead = np.zeros(round((self.audio_start_t or 0.0) * SAMPLE_RATE_HZ), np.int16)
        return np.concatenate([lead, np.frombuffer(b"".join(self.chunks), np.int16)])

    def sim_time(self, server_s: float) -> float:
        """The block's simulation time of a time on the server's clock (the pauses taken out)."""
        zero = self.station.clock_zero
        return 0.0 if zero is None else max(0.0, (server_s - zero) * self.station.speed)

    def events_until(self, t: float, observation=None) -> list:
        if self.pacer is not None:
            self.pacer.wait(t)  # the tick is computed input_lag_s after it is due, with the inputs come by then
        self.poll()
        for arrived, message in self.unread:
            try:
                arrived_t = self.sim_time(arrived)
                happened_t = min(self.sim_time(self.clock.server_s(page_ms(message))), arrived_t)
                if message.get("type") == "audio":
                    events = self._heard(message["pcm"], happened_t)
                else:
                    events = self.reader.events(message, max(happened_t, self.last_t))  # in order
            except (ProtocolError, ValueError) as why:
                # Not an input armcli knows: ignored, as a terminal ignores an unknown key, and counted.
                self.ignored_messages += 1
                self.first_ignored = self.first_ignored or f"{message_type(message)}: {why}"[:200]
                continue
            for event in events:
                self.last_t = event.t
                self.pending.append((event, happened_t, arrived_t))
        self.unread = []
        due = 0
        while due < len(self.pending) and self.pending[due][0].t <= t:
            due += 1
        delivered = []
        for event, happened_t, arrived_t in self.pending[:due]:
            if happened_t < t - self.dt_s - 1e-9:
                self.late_inputs += 1  # it happened before the last tick but is applied only now
            delivered.append(event._replace(t=t))  # t: the tick it is applied at, as a replay applies it
            self.input_times.append((happened_t, arrived_t))
        self.pending = self.pending[due:]
        return delivered


class PagePacer:
    """The session's observer: keeps simulation time in step with the wall clock (times ``speed``), sends
    the page the state at :data:`STATE_HZ`, tells the experimenter where the session is, and pauses or
    ends the session on the page's Esc."""

    def __init__(self, station: Station, plan, block: str, source: PageSource, clock=time.monotonic) -> None:
        self.station, self.plan, self.block, self.source, self.clock = station, plan, block, source, clock
        source.pacer = self
        self.start: float | None = None
        self.next_state = 0.0
        self.trial, self.trial_start = 0, 0.0
        self.camera = None
        self.ended: str | None = None
        self.paused, self.paused_at = False, 0.0
        self.late_ticks = 0
        self.ticks = 0

    def watch_interface(self, interface) -> None:
        self.camera = interface.camera

    def wait(self, t: float) -> None:
        """Wait for the wall clock's time of tick ``t`` plus the input lag (its inputs are then those that
        came by then, and its state goes out at once)."""
        if self.start is None:
            self.start = self.clock() - t / self.station.speed
            self.station.clock_zero = self.start
        ahead = self.start + t / self.station.speed + self.station.input_lag_s - self.clock()
        self.ticks += 1
        if ahead > 0:
            time.sleep(ahead)
        elif -ahead > self.plan.config.dt_s / self.station.speed:
            self.late_ticks += 1  # more than a tick behind the wall clock

    def __call__(self, t: float, trial: int, controller, world) -> bool:
        if self.station.stopping.is_set():
            self.ended = "signal"  # the experimenter's terminal went away or was interrupted: keep what was done
            return True
        if trial != self.trial:
            self.trial, self.trial_start = trial, t
            self.station.trial_ticks[trial] = t
        if self._screen_actions():
            return True
        if t >= self.next_state:
            self.next_state = t + self.station.speed / STATE_HZ
            self.station.send(self._state(t, trial, controller, world))
        return False

    def _screen_actions(self) -> bool:
        """Esc pauses (the clock stops), Esc again ends, Space resumes; the page gone ends. True to end."""
        while self.source.actions or self.paused:
            if self.station.stopping.is_set():
                self.ended = "signal"  # a signal to armcli during the pause: end it, the trials kept
                return True
            if not self.source.actions:
                time.sleep(0.01)
                self.source.poll()  # inputs during the pause wait for the tick after it
                continue
            action = self.source.actions.pop(0)
            if action == "gone":
                self.ended = "gone"
                return True
            if action == "escape" and self.paused:
                self.ended = "escape"
                return True
            if action == "escape":
                self.paused, self.paused_at = True, self.clock()
                self.station.send({"type": "paused"})
            elif action == "space" and self.paused:
                self.paused = False
                if self.start is not None:
                    self.start += self.clock() - self.paused_at  # the pause takes no simulated time
                    self.station.clock_zero = self.start
                self.station.send({"type": "resumed"})
        return False

    def timing(self) -> dict:
        """The block's timing: ticks, ticks run late, the page's round trips (p50, p99, ms, how many) and
        frames per second (median of its once-a-second counts)."""
        import numpy as np

        trips = [m["ms"] for m in self.source.measured if m.get("what") == "round_trip" and _finite(m.get("ms"))]
        wire = [m["ms"] for m in self.source.measured if m.get("what") == "transport" and _finite(m.get("ms"))]
        rates = [m["fps"] for m in self.source.measured if m.get("what") == "frames" and _finite(m.get("fps"))]
        camera = [m for m in self.source.measured if m.get("what") == "webcam" and _finite(m.get("fps"))]
        out: dict[str, Any] = {"ticks": self.ticks, "late_ticks": self.late_ticks, "round_trips": len(trips)}
        speed, times = self.station.speed, self.source.input_times
        out.update(inputs=len(times), late_inputs=self.source.late_inputs, input_lag_ms=self.station.input_lag_s * 1e3)
        out["ignored_messages"] = self.source.ignored_messages
        if self.source.first_ignored is not None:
            out["first_ignored"] = self.source.first_ignored
        if times:  # each input's way from the page to armcli, wall-clock ms
            delays = [(arrived - happened) / speed * 1e3 for happened, arrived in times]
            out["input_delay_ms_p50"] = round(float(np.percentile(delays, 50)), 3)
            out["input_delay_ms_p99"] = round(float(np.percentile(delays, 99)), 3)
        if trips:
            out["round_trip_ms_p50"] = round(float(np.percentile(trips, 50)), 3)
            out["round_trip_ms_p99"] = round(float(np.percentile(trips, 99)), 3)
        if wire:
            out["transport_ms_p50"] = round(float(np.percentile(wire, 50)), 3)
            out["transport_ms_p99"] = round(float(np.percentile(wire, 99)), 3)
        if rates:
            out["frames_per_s"] = round(float(np.median(rates)), 1)
        if camera:  # the webcam's frames through MediaPipe each second, and the share with a hand found
            out["webcam_frames_per_s"] = round(float(np.median([m["fps"] for m in camera])), 1)
            seen = sum(min(m["fps"], m["hands"]) for m in camera if _finite(m.get("hands")))
            out["webcam_hand_share"] = round(seen / max(1, sum(m["fps"] for m in camera)), 3)
        return out

    def _state(self, t: float, trial: int, controller, world) -> dict:
        points = joint_positions(self.plan.arm, controller.pose)
        obj = None
        if world.object_body is not None:
            x, z = world.object_body.position
            obj = [float(x), float(z)]
        camera = self.camera
        state = {
            "type": "state",
            "t": t,
            "trial": trial,
            "clock": t - self.trial_start,
            "arm": [[round(float(v), 5) for v in p] for p in points],
            "ball": [round(float(v), 5) for v in controller.ball],
            "object": obj,
            "carrying": bool(world.carrying),
            "camera": None if camera is None else [camera.yaw_rad, camera.pitch_rad, camera.distance_m],
        }
        if self.source.pings:
            state["echo"] = self.source.pings.pop(0)
        if self.station.status is not None:
            config = self.plan.config
            problem, camera_problem = self.station.microphone_problem, self.station.webcam_problem
            self.station.status(
                (f"NO MICROPHONE ({problem})  " if problem else "")
                + (f"NO WEBCAM ({camera_problem})  " if camera_problem else "")
                + f"{config.participant}  {config.interface} task {config.rules.task}  {self.block}  "
                f"trial {trial}/{config.final_trial}  {t - self.trial_start:5.1f} s"
            )
        return state


def _finite(value) -> bool:
    import math

    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0


def announce(station: Station, say: Callable[[str], None], open_page: bool = True) -> None:
    """Tell the experimenter where the page is, and open it in this machine's browser when there is a screen
    to show it on (the webbrowser module; otherwise the address is for a browser the experimenter opens)."""
    import os
    import webbrowser

    say(f"The participant's page: {station.url}")
    say(f"Watch it (read-only): {station.observer_url}")
    if open_page and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        webbrowser.open(station.url)


def live_runner(station: Station):
    """The live runner ``study record`` takes (:data:`armcli.study.record.LiveRunner`): each block on the
    station's page (the practice block labelled as such, then the timed one after Space)."""
    from armcli.study.record import LiveRun

    def run(plan, practice: bool) -> LiveRun:
        outcome = station.run_block(plan, "practice" if practice else "timed")
        if outcome.run is None and outcome.stopped:
            raise DeviceError("stopped before the block started; nothing recorded")
        if outcome.run is None:
            raise DeviceError(f"the participant's page closed before the {'practice' if practice else 'timed'} block")
        # Esc Esc ends a block as it does in the terminal: the trials so far are kept (partial), no Ctrl-C; a
        # signal to armcli (a closed terminal, Ctrl-C) keeps them too, and stops the command as Ctrl-C does.
        return LiveRun(
            outcome.run,
            lost=outcome.lost,
            interrupted=outcome.stopped,
            audio=outcome.audio,
            enrollment=outcome.enrollment,
        )

    return run


def status_printer(stream) -> Callable[[str], None]:
    """The experimenter's one-line status, rewritten in place at most 4 times a second."""
    last = [0.0]

    def show(line: str) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.25:
            last[0] = now
            stream.write("\r" + line.ljust(78)[:78])
            stream.flush()

    return show
