"""Every writing command under injected I/O faults: the N-th write, fsync, rename or mkdir fails (ENOSPC,
EROFS, EIO in turn), for N across every call the command makes. After each run nothing filed before is lost
or changed, no partial or staging file is left, and a failure is one ``Error:`` line naming the user's path.

``make test`` tries N = 1-3, the middle and the last of each operation; ``make bench`` sets
ARMCLI_FAULTS_EVERY=1 and tries every N (the slow-marked long run).
"""

from __future__ import annotations

import csv
import errno
import gzip
import io
import json
import re
import shutil
import tomllib
from pathlib import Path

import pytest
from helpers import rehearsal, study_for_people
from injection import ERRORS, OPERATIONS, failing, schedule, snapshot

from armcli.cli.app import invoke
from armcli.formats.trials import session_damage
from armcli.study import load_study, run_study

STUDY = """format_version = 1
name = "faults"
interfaces = ["keyboard", "joystick"]
tasks = [1]
trials = 2
time_limit_s = 20.0
[participants]
count = 4
seed = 3
"""
SUS = ["4", "2", "3", "3", "5", "1", "4", "2", "5", "4"]
#: A person's answers in the terminal: NASA-TLX, SUS, the demographics, and the review accepted.
ANSWERS = ["70", "20", "55", "30", "65", "40", *SUS, "25-34", "left", ""]
#: Files a command may create and remove as it works (a lock), never an output.
TRANSIENT = re.compile(r"(^|/)\.armcli-lock$")
#: A staging file or folder, or a write probe, left behind.
STAGING = re.compile(r"(^|/)\.[^/]*\.(tmp|old)(/|$)|\.armcli-write-check\.|(^|/)\.[^/]*\.part\.")


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """What the commands work on: a simulated study run whole (with a report), one with sessions to run, a
    study for people, a recording, hand positions and paper forms."""
    root = tmp_path_factory.mktemp("template")
    for name in ("st", "todo"):
        (root / name).mkdir()
        (root / name / "study.toml").write_text(STUDY)
    run_study(load_study(root / "st"))
    assert invoke(["report", str(root / "st")]) == 0
    run_study(load_study(root / "todo"))
    for session in (root / "todo" / "sessions").glob("P0[34]"):
        shutil.rmtree(session)
    study_for_people(root, trials=1)
    shutil.copy(rehearsal(root, "keyboard", 1, 1, seed=2), root / "rec.jsonl")
    (root / "hand.csv").write_text("t,x,y,z\n" + "".join(f"{i / 10:.1f},0.05,0.02,0.7\n" for i in range(40)))
    (root / "forms.csv").write_text(
        "participant,interface,item,rating\n" + "".join(f"P02,joystick,{i},{r}\n" for i, r in enumerate(SUS, 1))
    )
    return root


COMMANDS = {
    "session --out": ["session", "--trials", "1", "--out", "{W}/out", "--save-recording", "{W}/saved.jsonl"],
    "replay --html": ["replay", "{W}/rec.jsonl", "--html", "{W}/page.html"],
    "replay --png": ["replay", "{W}/rec.jsonl", "--png", "{W}/still.png", "--at", "1"],
    "replay --gif": ["replay", "{W}/rec.jsonl", "--gif", "{W}/anim.gif", "--fps", "1"],
    "import": ["import", "{W}/hand.csv", "--out", "{W}/hand.jsonl", "--trials", "1", "--time-limit", "3"],
    "study init": ["study", "init", "{W}/new", "--participants", "2", "--trials", "1"],
    "study run": ["study", "run", "{W}/todo", "-w", "1"],
    "study record": ["study", "record", "{W}/lab", "--participant", "P01", "--input", "scripted"],
    "study import-questionnaires": ["study", "import-questionnaires", "{W}/st", "{W}/forms.csv", "--kind", "sus"],
    "study export": ["study", "export", "{W}/st", "--out", "{W}/wide.csv", "--format", "wide"],
    "report": ["report", "{W}/st"],
    "power": ["power", "{W}/st", "--participants", "4", "--replicates", "10", "-w", "1"],
    "study questionnaire": ["study", "questionnaire", "{W}/lab", "--participant", "P02", "--interface", "depth"],
    "map-gamepad": ["map-gamepad", "--out", "{W}/pad.toml"],
    "calibrate": ["calibrate", "{W}/st", "--studies", "100", "--power-studies", "0", "--bootstrap", "100"],
}


def _simulate_once(monkeypatch) -> None:
    """calibrate's simulated studies (seconds of arithmetic on a process pool, no I/O) computed once and
    reused by every run: its writing is what is under test."""
    import armcli.study.calibrate as calibrate

    simulate, done = calibrate._run, {}

    def once(*args, **kwargs):
        if "tally" not in done:
            done["tally"] = simulate(*args, **kwargs)
        return done["tally"]

    monkeypatch.setattr(calibrate, "_run", once)


def _stand_ins(command: str, monkeypatch) -> None:
    """What stands in for the person or the hardware (and calibrate's arithmetic), so that only the
    command's own writing is under test."""
    if command == "calibrate":
        _simulate_once(monkeypatch)
    elif command == "map-gamepad":
        import armcli.cli.live

        fields = {"device_axis_x": 2, "device_axis_y": 3, "device_y_sign": 1, "device_buttons": [7, 6, 5, 4]}
        monkeypatch.setattr(armcli.cli.live, "map_gamepad_on_station", lambda port=0: dict(fields))


def _run(command: str, workspace: Path) -> int:
    """``armcli COMMAND`` on ``workspace``, in this process (where the faults are), its exit code."""
    import sys

    stdin, sys.stdin = sys.stdin, io.StringIO("\n".join(ANSWERS) + "\n")  # the person's answers
    try:
        return invoke([part.replace("{W}", str(workspace)) for part in COMMANDS[command]])
    finally:
        sys.stdin = stdin


def _workspace(template: Path, tmp_path: Path, name: str) -> Path:
    workspace = tmp_path / name
    shutil.copytree(template, workspace, symlinks=True)
    return workspace


def whole(path: Path) -> str | None:
    """Why ``path`` is not a whole file of its kind (None: it is)."""
    data = path.read_bytes()
    try:
        if path.suffix == ".gz":
            data = gzip.decompress(data)
        if path.name.endswith((".jsonl", ".jsonl.gz")):
            for line in data.decode().splitlines():
                json.loads(line)
        elif path.suffix == ".json":
            json.loads(data)
        elif path.suffix == ".toml":
            tomllib.loads(data.decode())
        elif path.suffix == ".csv":
            rows = list(csv.reader(io.StringIO(data.decode())))
            if not rows or len({len(row) for row in rows}) != 1:
                return "ragged or empty CSV"
        elif path.suffix in (".png", ".gif"):
            from PIL import Image

            with Image.open(path) as image:
                image.load()
        elif path.suffix == ".html" and not data.rstrip().endswith(b"</html>"):
            return "HTML cut short"
    except Exception as exc:  # noqa: BLE001 - any failure to read it back means it is not whole
        return f"{type(exc).__name__}: {exc}"
    return None


def _check(workspace: Path, before: dict, clean: dict, code: int, err: str, what: str) -> None:
    after = snapshot(workspace)
    staging = sorted(p for p in (str(q.relative_to(workspace)) for q in workspace.rglob("*")) if STAGING.search(p))
    assert not staging, f"{what}: staging left: {staging}"
    assert "Traceback" not in err, f"{what}: {err}"
    for name, data in after.items():
        if TRANSIENT.search(name) or data == clean.get(name) or data == before.get(name):
            continue
        assert (why := whole(workspace / name)) is None, f"{what}: {name} is not whole ({why})"
    for sessions in workspace.glob("*/sessions"):
        for folder in (p.parent for p in sessions.rglob("session.json")):
            assert session_damage(folder) is None, f"{what}: {folder} damaged: {session_damage(folder)}"
    if code == 0:
        kept = {n for n in after if not TRANSIENT.search(n)}
        assert kept == {n for n in clean if not TRANSIENT.search(n)}, f"{what}: exit 0, outputs differ"
        return
    lost = [n for n, data in before.items() if not TRANSIENT.search(n) and after.get(n) != data]
    assert not lost, f"{what}: exit {code} and filed files lost or changed: {lost}"
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("Error:")]
    assert len(errors) == 1, f"{what}: {err!r}"
    assert str(workspace) in errors[0], f"{what}: the error names no path of the user's: {errors[0]}"
    assert not STAGING.search(errors[0]), f"{what}: the error names a staging file: {errors[0]}"


#: The commands whose every-fault run takes more than about 5 s (make test-fast leaves them out).
SLOW_COMMANDS = {"calibrate", "replay --gif", "report", "power"}


@pytest.mark.parametrize(
    "command", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW_COMMANDS else c for c in sorted(COMMANDS)]
)
def test_a_command_survives_every_injected_fault(command, template, tmp_path, capsys, monkeypatch):
    _stand_ins(command, monkeypatch)
    _run(command, _workspace(template, tmp_path, "warm-up"))  # what a process does once (caches)
    reference = _workspace(template, tmp_path, "clean")
    before = snapshot(reference)
    with failing(None) as plan:
        done = _run(command, reference)
    # calibrate exits 1 when a line fails its target, as 100 studies of a 4-person study may
    assert done == 0 or (command == "calibrate" and done == 1), capsys.readouterr().err
    counts = plan.counts
    capsys.readouterr()
    clean = snapshot(reference)
    assert clean != before
    assert counts["write"] > 0 and counts["rename"] > 0, counts
    tried = 0
    for operation in OPERATIONS:
        for n in schedule(counts[operation]):
            workspace = _workspace(template, tmp_path, f"{operation}-{n}")
            before = snapshot(workspace)
            code_of_error = ERRORS[(n - 1) % len(ERRORS)]
            with failing(operation, n, code_of_error) as plan:
                code = _run(command, workspace)
            err = capsys.readouterr().err
            assert plan.fired, f"{operation} {n}: the fault never fired ({plan.counts})"
            what = f"{command}, {operation} #{n} failing at {plan.where}"
            _check(workspace, before, clean, 0 if code == done else code, err, what)
            shutil.rmtree(workspace)
            tried += 1
    assert tried >= 4


def test_the_check_fails_on_a_writer_that_leaves_a_partial_file(tmp_path):
    """The checks can fail: a plain, non-atomic writer cut short by ENOSPC mid-row leaves half a CSV."""
    workspace = tmp_path / "w"
    workspace.mkdir()
    before = snapshot(workspace)

    def plain_writer():
        with open(workspace / "t.csv", "wb", buffering=0) as handle:
            for piece in (b"a,b\n", b"1,2\n", b"1", b",2\n"):
                handle.write(piece)  # unbuffered: each piece one raw write

    with failing("write", 4) as plan, pytest.raises(OSError):
        plain_writer()
    assert plan.fired and (workspace / "t.csv").read_text() == "a,b\n1,2\n1"
    with pytest.raises(AssertionError, match="not whole"):
        _check(workspace, before, {}, 2, f"Error: {workspace}/t.csv: No space left on device", "plain")
    (workspace / "t.csv").unlink()
    (workspace / ".t.csv.abc.tmp").write_text("")
    with pytest.raises(AssertionError, match="staging left"):
        _check(workspace, before, {}, 2, "Error: x", "plain")
    (workspace / ".t.csv.abc.tmp").unlink()
    with pytest.raises(AssertionError, match="names no path"):
        _check(workspace, before, {}, 2, "Error: No space left on device", "plain")
    (workspace / "kept.csv").write_text("a\n1\n")
    with pytest.raises(AssertionError, match="lost or changed"):
        _check(workspace, snapshot(workspace) | {"kept.csv": b"a\n1\n2\n"}, {}, 2, f"Error: {workspace}: x", "p")


@pytest.fixture
def person(monkeypatch, tmp_path):
    """``armcli record`` and ``session --live`` with a scripted participant standing in for the person (the
    live run replaced), and the temporary folder inside the test's own."""
    import tempfile

    import armcli.cli.live
    from armcli.study.build import run_plan
    from armcli.study.single import prepare_session

    temporary = tmp_path / "tmp"
    temporary.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temporary))
    ran = []

    def scripted_live(plan, microphone=False):
        ran.append(plan.config.participant)
        options = dict(task=1, trials=1, participant="P01", seed=0, time_limit=20.0, recording=None)
        stand_in = prepare_session(interface="keyboard", arm=None, world=None, settings=None, **options)
        return armcli.cli.live.LiveOutcome(run_plan(stand_in), None, None, False)

    monkeypatch.setattr(armcli.cli.live, "run_live", scripted_live)
    return temporary, ran


def test_a_persons_recording_that_cannot_be_written_is_kept_whole(person, tmp_path, capsys):
    from armcli.formats.recording import read_recording

    temporary, ran = person
    out = tmp_path / "people" / "p01.jsonl"
    with failing("rename", 1, errno.EROFS):  # the recording's rename into place: the disk went read-only
        assert invoke(["record", "--out", str(out), "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip()
    [kept] = (temporary / "armcli" / "unfiled").glob("P01-keyboard-task1-*.jsonl")
    assert err == (
        f"Error: {out}: cannot write the recording (Read-only file system); the session is kept whole in {kept} "
        "(replay it with armcli session --recording)"
    )
    assert ran == ["P01"] and not out.exists()
    header, events = read_recording(kept)
    assert header["participant"] == "P01" and events


def test_a_persons_session_folder_that_cannot_be_written_keeps_the_recording(person, tmp_path, capsys):
    temporary, _ = person
    out = tmp_path / "out"
    with failing("rename", 1, errno.ENOSPC):  # the --out folder's rename into place
        assert invoke(["session", "--live", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    [kept] = (temporary / "armcli" / "unfiled").glob("P01-keyboard-task1-*.jsonl")
    assert err.startswith(f"Error: {out}: cannot write the session: No space left on device; the session is kept")
    assert str(kept) in err and not any(out.iterdir())


def test_a_folder_that_cannot_be_written_is_refused_before_anyone_starts(person, tmp_path, capsys):
    _, ran = person
    for args in (["record", "--out", str(tmp_path / "r.jsonl")], ["session", "--live", "--out", str(tmp_path / "o")]):
        with failing("fsync", 1, errno.EIO):  # the probe's fsync: the disk cannot take the session
            assert invoke(args) == 2
        err = capsys.readouterr().err.strip()
        assert err == f"Error: {tmp_path}: cannot be written (Input/output error); nothing was run", args
    assert ran == [] and sorted(p.name for p in tmp_path.iterdir()) == ["tmp"]
