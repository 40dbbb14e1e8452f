"""Faults a study must survive: damaged sessions are found and run again, two runs never share a study,
workers die with their run, and folders get the permissions the umask gives."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT

from armcli.errors import StudyError
from armcli.formats.trials import session_damage
from armcli.study import load_study, plan_runs, run_study, session_folder, study_lock

SMALL = """format_version = 1
name = "small"
interfaces = ["keyboard", "joystick", "depth"]
tasks = [1]
trials = 1
time_limit_s = 20.0
[participants]
count = 2
seed = 5
"""


@pytest.fixture
def study(tmp_path) -> Path:
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "study.toml").write_text(SMALL)
    run_study(load_study(folder))
    return folder


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda f: (f / "trials.csv").unlink(), "trials.csv missing"),
        (lambda f: (f / "trials.csv").write_text((f / "trials.csv").read_text()[:40]), "trials.csv changed"),
        (lambda f: (f / "events.jsonl.gz").write_bytes(b""), "events.jsonl.gz changed"),
        (lambda f: (f / "session.json").unlink(), "no session.json"),
        (lambda f: (f / "session.json").write_text("{"), "session.json unreadable"),
        (lambda f: [p.unlink() for p in f.iterdir()], "no session.json"),
    ],
)
def test_a_damaged_session_is_found_and_run_again(study, damage, reason):
    spec = load_study(study)
    folder = session_folder(spec, "P01", "joystick", 1)
    good = {p.name: p.read_bytes() for p in folder.iterdir()}
    damage(folder)
    assert reason in session_damage(folder)
    todo = plan_runs(spec)
    assert [(Path(j.folder), reason in j.damage) for j in todo] == [(folder, True)]
    run_study(spec)
    assert session_damage(folder) is None
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == good  # the same session, byte for byte
    assert plan_runs(spec) == []


def test_the_cli_says_which_sessions_it_repairs(study):
    folder = session_folder(load_study(study), "P02", "depth", 1)
    (folder / "trials.csv").unlink()
    done = subprocess.run([sys.executable, "-m", "armcli", "study", "run", str(study)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"Warning: {folder}: trials.csv missing; running it again" in done.stderr
    assert "ran 1 session(s); 6 of 6 present" in done.stdout


def test_a_second_run_on_a_held_study_is_refused(study):
    spec = load_study(study)
    with study_lock(spec):
        with pytest.raises(StudyError, match=r"held by pid \d+ \(armcli study run\)"):
            run_study(spec, force=True)
    run_study(spec, force=True)  # released


def test_concurrent_runs_never_break_the_study(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "study.toml").write_text(SMALL.replace("count = 2", "count = 6"))
    runs = [
        subprocess.Popen(
            [sys.executable, "-m", "armcli", "study", "run", str(folder), "-w", "2"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    outcomes = [(r.wait(), r.stderr.read()) for r in runs]
    for code, err in outcomes:
        assert code == 0 or (code == 2 and "held by pid" in err), err
        assert "Traceback" not in err
    spec = load_study(folder)
    assert all(
        session_damage(session_folder(spec, *s)) is None for s in spec.sessions() if session_folder(spec, *s).exists()
    )
    assert (
        subprocess.run(
            [sys.executable, "-m", "armcli", "study", "run", str(folder)], check=True, capture_output=True
        ).returncode
        == 0
    )
    assert plan_runs(spec) == []


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_workers_die_with_their_run(tmp_path, how):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "study.toml").write_text(SMALL.replace("count = 2", "count = 12").replace("trials = 1", "trials = 6"))
    run = subprocess.Popen(
        [sys.executable, "-m", "armcli", "study", "run", str(folder), "-w", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 20
    while len(children_of(run.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = children_of(run.pid)
    assert len(workers) == 2
    os.kill(run.pid, how)
    run.wait(timeout=20)
    if how == signal.SIGTERM:
        assert run.returncode == 130 and run.stderr.read().strip().endswith("Error: interrupted")
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{w}").exists() for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(
        Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2] for w in workers
    )
    spec = load_study(folder)
    present = [session_folder(spec, *s) for s in spec.sessions() if session_folder(spec, *s).exists()]
    assert all(session_damage(p) is None for p in present)  # never a partial session


def test_no_more_workers_than_sessions(study, monkeypatch):
    import multiprocessing

    import armcli.study.runner as runner

    started = []
    real = multiprocessing.get_context

    class Context:
        def __init__(self, method):
            self.context = real(method)

        def Pool(self, processes, **kwargs):  # noqa: N802 - multiprocessing's name
            started.append(processes)
            return self.context.Pool(processes, **kwargs)

    monkeypatch.setattr(runner.multiprocessing, "get_context", Context)
    spec = load_study(study)
    for interface in ("keyboard", "depth"):
        (session_folder(spec, "P01", interface, 1) / "trials.csv").unlink()
    assert len(run_study(spec, workers=8)) == 2
    assert started == [2]


def test_folders_get_the_permissions_of_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "armcli", "report", str(ROOT / "studies" / "pilot"), "--out", str(tmp_path / "r")],
            capture_output=True,
            text=True,
        )
    finally:
        os.umask(old)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "r").stat().st_mode & 0o777 == 0o755


def test_cleaning_never_follows_a_link_out_of_the_study(study, tmp_path):
    """A participant's folder that links elsewhere: the hidden staging folders there are not the study's, and
    stay (study run deleted them); the study's own are removed."""
    from armcli.study import clean_staging

    outside = tmp_path / "elsewhere"
    (outside / ".keep.tmp").mkdir(parents=True)
    (outside / ".keep.old").mkdir()
    sessions = study / "sessions"
    (outside / "joined").mkdir()
    (sessions / "P99").symlink_to(outside, target_is_directory=True)  # a participant's folder kept elsewhere
    (sessions / "P01" / ".half.tmp").mkdir()
    assert clean_staging(load_study(study)) == 1
    assert (outside / ".keep.tmp").exists() and (outside / ".keep.old").exists()
    assert not (sessions / "P01" / ".half.tmp").exists()


def test_power_never_deletes_through_a_link_and_survives_a_damaged_stamp(tmp_path, capsys):
    from armcli.cli.app import invoke
    from armcli.study.template import init_study

    folder = tmp_path / "s"
    init_study(folder, interfaces=["keyboard", "depth"], tasks=[1], trials=2, participants=2, simulated=True)
    args = ["power", str(folder), "--participants", "2", "--replicates", "10", "-w", "1"]
    outside = tmp_path / "precious"
    (outside / "pool").mkdir(parents=True)
    (outside / "pool" / "pool.json").write_text('{"key": "old"}')
    (folder / "power").symlink_to(outside, target_is_directory=True)
    assert invoke(args) == 2
    assert f"{folder / 'power'}: is a symbolic link" in capsys.readouterr().err
    assert (outside / "pool" / "pool.json").exists()
    (folder / "power").unlink()
    assert invoke(args) == 0
    capsys.readouterr()
    (folder / "power" / "pool" / "pool.json").write_text("{not json")  # damaged: simulated again, no traceback
    assert invoke(args) == 0
    assert "simulating the pool again" in capsys.readouterr().err


def test_a_study_moved_during_its_run_is_not_split_in_two(tmp_path):
    """Moved after its first session: the run stops, names the folder, and writes nothing at the old path
    (it used to recreate it and file the rest there: 14 of 58 sessions in one place, 44 in the other)."""
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "study.toml").write_text(SMALL)
    moved = tmp_path / "moved"

    def move_after_the_first(done, total):
        if done == 1:
            folder.rename(moved)

    with pytest.raises(StudyError, match=r"moved or replaced during the run; 1 session\(s\) were filed in it first"):
        run_study(load_study(folder), progress=move_after_the_first)
    assert not folder.exists()
    spec = load_study(moved)
    assert len(plan_runs(spec)) == len(list(spec.sessions())) - 1  # the rest, to run where it is now
    run_study(spec)
    assert plan_runs(spec) == []
