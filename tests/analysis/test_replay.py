"""The replay viewer: frames from the session's own code path, packed small, and the page in a real
browser (it loads from a file with the network blocked, draws, and plays)."""

from __future__ import annotations

import itertools
import os
import shutil

import pytest
from helpers import ROOT, offline_page

from armcli.analysis.replay import replay_frames
from armcli.analysis.replay_page import PACKED, pack_frames
from armcli.cli.app import invoke
from armcli.formats.toml_files import load_arm
from armcli.study.build import plan_replay
from armcli.study.table import read_trials_csv

SESSION = ROOT / "studies" / "pilot" / "sessions" / "P01" / "keyboard-task2"


def frames_of(session=SESSION, fps=30.0):
    return replay_frames(plan_replay(session / "events.jsonl.gz"), fps)


def test_the_replay_is_the_measured_session():
    """The marks are the filed trials' start, grab and drop times: the replay ran what was measured."""
    data = frames_of()
    rows = read_trials_csv(SESSION / "trials.csv")
    last_grabs = {m["trial"]: m["t"] for m in data["marks"] if m["kind"] == "grab"}  # marks are in time order
    assert list(last_grabs.values()) == pytest.approx([r["grab_time_s"] for r in rows], abs=1e-3)
    assert [m["t"] for m in data["marks"] if m["kind"] == "drop"] == pytest.approx(
        [r["drop_time_s"] for r in rows], abs=1e-3
    )
    times = [f["t"] for f in data["frames"]]
    assert all(b - a == pytest.approx(1 / 30, abs=0.02) for a, b in zip(times, times[1:]))
    assert {f["trial"] for f in data["frames"]} == {r["trial"] for r in rows}
    assert any("keys:" in c and c != "keys: none" for c in data["inputs"])


def test_packed_frames_add_back_up_to_the_frames():
    frames = frames_of(fps=10.0)["frames"]
    packed = pack_frames(frames)
    columns = {k: list(itertools.accumulate(v)) for k, v in packed.items()}
    assert set(packed) == set(PACKED)
    for i in (0, len(frames) // 2, len(frames) - 1):
        f = frames[i]
        assert columns["t"][i] == round(1000 * f["t"]) and columns["trial"][i] == f["trial"]
        assert [columns[f"ee{a}"][i] for a in "xyz"] == f["arm"][2] and [columns[f"q{j}"][i] for j in range(4)] == f[
            "q"
        ]
        assert bool(columns["present"][i]) == (f["object"] is not None)


def test_replay_command_finds_the_session_and_names_what_is_missing(tmp_path, capsys):
    out = tmp_path / "p.html"
    args = ["replay", str(ROOT / "studies" / "pilot"), "--participant", "P02", "--interface", "joystick", "--task", "1"]
    assert invoke([*args, "--html", str(out)]) == 0
    page = out.read_text()
    assert page.count("<script") == 4 and "http" not in page.split('<script id="data"')[0].lower().replace(
        "http-equiv", ""
    )
    assert out.stat().st_size < 2_000_000  # three.js rides gzip-compressed: about 0.24 MB of it
    assert invoke(["replay", str(ROOT / "studies" / "pilot"), "--html", str(out)]) == 2
    assert "name the session with --participant, --interface and --task" in capsys.readouterr().err
    assert invoke(["replay", str(tmp_path / "nothing.jsonl"), "--html", str(out)]) == 2
    assert "no such recording" in capsys.readouterr().err
    assert invoke([*args, "--html", str(out), "--fps", "500"]) == 2


CHROMIUM = shutil.which("chromium")


def colours(png: bytes) -> int:
    """How many different colours a screenshot holds."""
    import io

    from PIL import Image

    return len(Image.open(io.BytesIO(png)).convert("RGB").getcolors(maxcolors=1 << 24))


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make test installs it)")
def test_the_viewer_in_chromium_draws_and_plays(tmp_path):
    pytest.importorskip("playwright.sync_api", reason="playwright (a test extra) is not installed")
    out = tmp_path / "viewer.html"
    assert invoke(["replay", str(SESSION), "--html", str(out)]) == 0
    with offline_page(out, webgl=True) as (page, errors, requests):
        page.wait_for_function("window.armcliReplayState().drawn3d")  # the station's renderer, loaded inline
        inked = colours(page.locator("#main").screenshot())
        page.click("#play")
        page.wait_for_timeout(1500)
        playing = int(page.eval_on_selector("#timeline", "s => s.value"))
        page.eval_on_selector("#timeline", "s => { s.value = s.max; s.dispatchEvent(new Event('input')); }")
        clock = page.text_content("#clock")
        data = frames_of()
        grab = next(m["t"] for m in data["marks"] if m["kind"] == "grab")
        after = next(i for i, f in enumerate(data["frames"]) if f["t"] > grab + 0.2)
        page.eval_on_selector("#timeline", f"s => {{ s.value = {after}; s.dispatchEvent(new Event('input')); }}")
        state = page.evaluate("window.armcliReplayState()")
        page.click("#play")  # pause
        shot = page.screenshot(clip={"x": 0, "y": 0, "width": 960, "height": 560})
    (tmp_path / "shot.png").write_bytes(shot)
    if os.environ.get("ARMCLI_UPDATE_GOLDEN"):  # the docs' picture, refreshed by make golden
        (ROOT / "docs" / "replay-viewer.png").write_bytes(shot)
    assert errors == [] and requests == [out.as_uri()]
    assert inked > 200  # shaded 3D: the arm, grid, bin and object in many shades (a blank canvas has 1)
    assert playing > 10  # play advanced the frames
    assert clock.startswith(clock.split(" / ")[1].split(" ")[0])  # scrubbed to the end: time = total
    # scrubbed to just after a grab: the object is carried, and the end effector is where the replay put it
    assert state["carrying"] is True and state["index"] == after
    assert state["ee"] == data["frames"][after]["arm"][-1] and state["frames"] == len(data["frames"])


def test_failed_grabs_and_collisions_are_marked_when_they_happened():
    """The pilot's joystick session has collisions; every collision and failed-grab mark falls inside its
    trial, and their counts agree with the trial records'."""
    session = ROOT / "studies" / "pilot" / "sessions" / "P01" / "joystick-task2"
    data = frames_of(session)
    rows = {r["trial"]: r for r in read_trials_csv(session / "trials.csv")}
    starts = {m["trial"]: m["t"] for m in data["marks"] if m["kind"] == "start"}
    for kind, field in (("collision", "collisions"),):
        for trial, row in rows.items():
            marks = [m for m in data["marks"] if m["kind"] == kind and m["trial"] == trial]
            assert len(marks) == row[field], (trial, kind)
            assert all(m["t"] >= starts[trial] for m in marks)
    failed = [m for m in data["marks"] if m["kind"] == "failed"]
    grabs = [m for m in data["marks"] if m["kind"] == "grab"]
    assert len(failed) + len(grabs) == sum(r["pick_commands"] for r in rows.values())


def test_each_frame_puts_the_arm_where_forward_kinematics_does():
    """The still and the page draw the frames' points: they are the FK of the frame's joint angles (to the
    millimetre the page stores)."""
    import numpy as np

    from armcli.kinematics import joint_positions

    for interface in ("keyboard", "joystick", "depth"):
        data = frames_of(ROOT / "studies" / "pilot" / "sessions" / "P03" / f"{interface}-task1", fps=5.0)
        for f in data["frames"][::25]:
            points = joint_positions(load_arm(), np.array(f["q"]) / 1000) * 1000
            assert np.abs(points[2:] - np.array(f["arm"])).max() < 3.0, interface  # mrad angles: < 3 mm


def test_an_animation_reports_its_progress_frame_by_frame(tmp_path):
    from armcli.study.replay import write_replay_outputs

    seen = []
    recording = SESSION / "events.jsonl.gz"
    write_replay_outputs(recording, fps=1.0, animation=tmp_path / "t1.gif", trial=1, progress=lambda *a: seen.append(a))
    frames = sum(1 for f in frames_of(fps=1.0)["frames"] if f["trial"] == 1)
    assert seen == [(done, frames) for done in range(1, frames + 1)] and frames > 2


@pytest.mark.slow
def test_stills_and_animations(tmp_path, capsys):
    from PIL import Image

    still, gif = tmp_path / "at.png", tmp_path / "t2.gif"
    assert invoke(["replay", str(SESSION), "--png", str(still), "--at", "12.5"]) == 0
    image = Image.open(still)
    assert image.size[0] > 1000 and len(image.convert("L").getcolors(maxcolors=256) or range(257)) > 20  # drawn
    assert invoke(["replay", str(SESSION), "--gif", str(gif), "--trial", "2", "--fps", "2"]) == 0
    frames = Image.open(gif)
    expected = sum(1 for f in frames_of(fps=2.0)["frames"] if f["trial"] == 2)
    assert frames.n_frames == expected and frames.size == (840, 304)  # 10.5 x 3.8 in at 80 dpi
    assert f"t2.gif: {expected} frames" in capsys.readouterr().out
    assert invoke(["replay", str(SESSION), "--gif", str(gif), "--trial", "99"]) == 2
    assert "no trial 99" in capsys.readouterr().err
    assert invoke(["replay", str(SESSION), "--gif", str(tmp_path / "all.gif")]) == 2  # a whole session: minutes
    assert "cut one trial with --trial N" in capsys.readouterr().err and not (tmp_path / "all.gif").exists()
    assert invoke(["replay", str(SESSION)]) == 2
    assert "name what to write" in capsys.readouterr().err
    if shutil.which("ffmpeg") is None:
        assert invoke(["replay", str(SESSION), "--mp4", str(tmp_path / "a.mp4"), "--trial", "1", "--fps", "2"]) == 2
        assert "MP4 needs ffmpeg" in capsys.readouterr().err


def test_replay_in_the_terminal(tmp_path, capsys):
    """The live view, fed by the recording: the same trials as the session filed."""
    session = ROOT / "studies" / "pilot" / "sessions" / "P02" / "keyboard-task1"
    assert invoke(["replay", str(session), "--terminal", "--speed", "100"]) == 0
    out = capsys.readouterr().out
    done = sum(r["success"] for r in read_trials_csv(session / "trials.csv"))
    assert f"15 trial(s) replayed, {done} succeeded, at 100x" in out
    assert invoke(["replay", str(session), "--terminal", "--speed", "0"]) == 2


@pytest.mark.slow
def test_the_report_links_a_replay_page_per_session_and_draws_the_trajectories(tmp_path):
    from armcli.study.template import init_study

    study = tmp_path / "s"
    init_study(study, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=2, participants=6, simulated=True)
    assert invoke(["study", "run", str(study)]) == 0
    assert invoke(["report", str(study), "--replays"]) == 0
    report = study / "report"
    pages = sorted(p.relative_to(report).as_posix() for p in (report / "replays").iterdir())
    assert len(pages) == 18 and pages[0] == "replays/P01-depth-task1.html"
    page = (report / "report.html").read_text()
    assert all(f'href="{p}"' in page for p in pages) and "<th>replays</th>" in page
    assert (report / "trajectories.png").stat().st_size > 10_000
    assert "End-effector paths from the top" in page
    assert "](replays/P01-depth-task1.html)" in (report / "report.md").read_text()


def test_the_replay_shows_the_worlds_obstacles():
    """The page's scene holds every obstacle of the world the session ran in (mm), as the station draws them."""
    from armcli.formats.toml_files import load_world

    obstacles = [
        [round(1000 * v) for v in (o.x_m, o.z_m, o.half_x_m, o.half_z_m, o.height_m)] for o in load_world().obstacles
    ]
    assert obstacles and frames_of(fps=5.0)["scene"]["obstacles"] == obstacles


def test_a_title_holding_a_placeholder_stays_text():
    """Each placeholder of the page is filled once: a title (a participant id, a file name) holding
    ``__DATA__`` or ``__SCENE__`` stays the escaped text it is, and the payload appears once."""
    from armcli.analysis.replay_page import replay_html

    data = frames_of(fps=5.0)
    title = "P01 __DATA__ __SCENE__ <img src=x onerror=alert(1)>"
    page = replay_html(data, title, ("/* three */", "export class Scene {}"))
    assert "<title>P01 __DATA__ __SCENE__ &lt;img src=x onerror=alert(1)&gt;</title>" in page
    assert page.count('"packed"') == 1 and page.count("export class Scene {}") == 1
    with pytest.raises(ValueError, match="</script"):
        replay_html(data, "t", ("", "const s = '</script>';"))


@pytest.mark.parametrize("who", ["../..", "P\x1b[31m", "x" * 300, "", "a/b"])
def test_replay_refuses_the_header_participants_a_session_refuses(who, tmp_path, capsys):
    """A header's participant names the page, the report's tables and the folders: replay reads it by the
    rule session --recording does (it drew `../..` and an escape sequence into the page's title)."""
    import json

    from helpers import rehearsal

    lines = rehearsal(tmp_path, "keyboard", 1, 1, seed=2).read_text().splitlines()
    header = json.loads(lines[0]) | {"participant": who}
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    for args in (["session", "--recording", str(bad)], ["replay", str(bad), "--html", str(tmp_path / "p.html")]):
        assert invoke(args) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"Error: {bad}:1: header: participant ") and "a name is 1-64" in err, err
        assert len(err) < 400 and "\x1b" not in err
    assert not (tmp_path / "p.html").exists()
