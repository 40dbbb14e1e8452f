"""Helpers the tests share: golden files."""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

GOLDEN = Path(__file__).parent / "golden"
ROOT = Path(__file__).resolve().parent.parent


def assert_golden(name: str, text: str) -> None:
    """Compare ``text`` with ``tests/golden/<name>``; ``make golden`` (ARMCLI_UPDATE_GOLDEN=1) rewrites it."""
    path = GOLDEN / name
    if os.environ.get("ARMCLI_UPDATE_GOLDEN"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    assert path.exists(), f"golden file {path} is missing: run `make golden`"
    assert text == path.read_text(encoding="utf-8")


#: Debian's chromium, headless, with the network blocked (the browser tests load local files only).
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--host-resolver-rules=MAP * ~NOTFOUND",
]
#: WebGL without a GPU: SwiftShader through ANGLE (the station's and the replay page's 3D view).
WEBGL_FLAGS = ["--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


#: Whether the running test is marked ``browser`` (set by conftest before each test): make test runs those alone,
#: after the rest on both cores, since they keep to the wall clock and a busy core makes them late.
RUNNING_BROWSER_TEST = False


def launch_chromium(playwright, flags: list[str]):
    """Debian's chromium, headless, with ``flags``; refused in a test that is not marked ``browser``."""
    if not RUNNING_BROWSER_TEST:
        raise AssertionError("a test that drives chromium must be marked browser (pytest.mark.browser)")
    return playwright.chromium.launch(executable_path=shutil.which("chromium"), args=flags)


@contextmanager
def offline_page(path, viewport=(1280, 900), webgl: bool = False):
    """A local file in Debian's chromium, headless, every other request aborted: yields (page, console
    errors, the URLs requested). The callers skip when chromium or playwright is missing."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    requests: list[str] = []
    with sync_playwright() as p:
        flags = CHROMIUM_FLAGS + (WEBGL_FLAGS if webgl else [])
        browser = launch_chromium(p, flags)
        page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))

        def route(request_route):
            requests.append(request_route.request.url)
            if request_route.request.url == path.as_uri():
                request_route.continue_()
            else:
                request_route.abort()  # the network is blocked: nothing may leave the file

        page.route("**/*", route)
        page.goto(path.as_uri())
        try:
            yield page, errors, requests
        finally:
            browser.close()


def study_for_people(tmp_path, trials: int) -> Path:
    """A new study for people: the three interfaces, task 1, ``trials`` trials, six participants."""
    folder = tmp_path / "lab"
    from armcli.study.template import init_study

    init_study(
        folder, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=trials, participants=6, simulated=False
    )
    return folder


def rehearsal(tmp_path, interface, task, trials, seed):
    """What a person's session looks like without one: a scripted participant's recording."""
    from armcli.formats.population import load_population
    from armcli.formats.recording import session_header, write_recording
    from armcli.formats.toml_files import load_arm, load_world
    from armcli.sim.session import SessionConfig, run_session
    from armcli.sim.tasks import TaskRules

    config = SessionConfig(interface, TaskRules(task, trials, 60.0), "P01", seed)
    result = run_session(load_arm(), load_world(), config, population=load_population())
    path = tmp_path / f"{interface}-{task}.jsonl"
    write_recording(path, session_header(result), result.events, result.camera)
    return path
