"""The one session builder and the session record: every kind of session, replayed from its recording
alone (``armcli session --recording``, ``armcli replay``, ``report --replays``), gives its trials.csv byte
for byte; a caller's settings that differ from the recording's are refused with the field; sources are
honest in session.json, the report and every export."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from armcli.analysis.replay import replay_frames
from armcli.cli.app import invoke
from armcli.errors import ArmcliError
from armcli.formats.recording import read_recording_segments
from armcli.formats.toml_files import load_arm, load_world
from armcli.formats.trials import read_trials_csv, trials_csv_text
from armcli.sim.session import run_session
from armcli.study import load_study
from armcli.study.build import build_session, plan_replay, run_plan
from armcli.study.record import LiveRun, record_participant
from armcli.study.template import init_study

FAST_KEYBOARD = 'format_version = 1\ninterface = "keyboard"\nstep_m = 0.010\n'


def replayed_csv(recording: Path, **options) -> str:
    """trials.csv text of a recording replayed alone."""
    return trials_csv_text(run_plan(plan_replay(recording, **options)).trials)


def page_trials(recording: Path, settings=None) -> list[tuple[int, float, bool]]:
    """(trial, time, success) as the replay page shows them."""
    data = replay_frames(plan_replay(recording, settings=settings), 10.0)
    return [(t["trial"], t["time_s"], t["success"]) for t in data["trials"]]


def csv_trials(path: Path) -> list[tuple[int, float, bool]]:
    return [(r["trial"], round(r["task_time_s"], 3), r["success"]) for r in read_trials_csv(path)]


def test_a_session_with_custom_settings_replays_alone(tmp_path, capsys):
    settings = tmp_path / "fast.toml"
    settings.write_text(FAST_KEYBOARD)
    out, rec = tmp_path / "run", tmp_path / "rec.jsonl"
    args = ["session", "--trials", "3", "--seed", "4", "--settings", str(settings)]
    assert invoke([*args, "--out", str(out), "--save-recording", str(rec)]) == 0
    measured = (out / "trials.csv").read_text()
    again = tmp_path / "again"
    assert invoke(["session", "--recording", str(rec), "--out", str(again)]) == 0  # no --settings
    assert (again / "trials.csv").read_text() == measured
    assert replayed_csv(rec) == measured
    assert page_trials(rec) == csv_trials(out / "trials.csv")
    # The check can fail: the same events with the shipped settings are another session ...
    plan = plan_replay(rec)
    shipped = run_session(plan.arm, plan.layout, plan.config, recording=plan.replayed[0][1])
    assert trials_csv_text(shipped.trials) != measured
    # ... so a caller's settings that differ from the recording's are refused, naming the field.
    plain = tmp_path / "plain.toml"
    plain.write_text('format_version = 1\ninterface = "keyboard"\n')
    capsys.readouterr()
    assert invoke(["session", "--recording", str(rec), "--settings", str(plain)]) == 2
    assert "recorded with settings step_m = 0.01, not 0.004" in capsys.readouterr().err
    assert invoke(["replay", str(rec), "--settings", str(plain), "--html", str(tmp_path / "x.html")]) == 2
    assert not (tmp_path / "x.html").exists()
    assert invoke(["replay", str(rec), "--html", str(tmp_path / "r.html")]) == 0


def lab(tmp_path: Path, trials: int = 3, limit: float = 60.0, simulated: bool = False, extra: str = "") -> Path:
    folder = tmp_path / "lab"
    init_study(
        folder,
        interfaces=["keyboard", "joystick", "depth"],
        tasks=[1],
        trials=trials,
        participants=6,
        simulated=simulated,
    )
    text = (folder / "study.toml").read_text().replace("time_limit_s = 60.0", f"time_limit_s = {limit}")
    (folder / "study.toml").write_text(text + extra)
    return folder


class Idle:
    """A person at the device who does nothing: each trial times out."""

    def wants_observation(self, t):
        return False

    def events_until(self, t, observation=None):
        return []


def live_until(last_trial: int):
    """A live runner (``study record``'s) whose person stops the session once trial ``last_trial`` is done."""

    def live(plan, practice):
        run = run_plan(plan, live=Idle(), observer=lambda t, trial, controller, world: trial > last_trial)
        return LiveRun(run, lost=False, interrupted=True)

    return live


def test_a_continued_live_plus_scripted_session_replays_alone(tmp_path, capsys):
    folder = lab(tmp_path, trials=3, limit=2.0)
    summary, interrupted = record_participant(folder, "P01", live=live_until(1))
    assert interrupted and "partial: 1 trial(s), 0 succeeded" in summary
    first = load_study(folder).orders()["P01"][0]
    session = folder / "sessions" / "P01" / f"{first}-task1"
    summary, _ = record_participant(folder, "P01", source="scripted", resume=True)
    assert "(from trial 2)" in summary
    meta = json.loads((session / "session.json").read_text())
    assert meta["source"] == "mixed" and meta["partial"] is False
    segments = [(s["source"], s["first_trial"], s["trials"]) for s in meta["segments"]]
    assert segments == [("human", 1, 1), ("scripted", 2, 2)]
    assert meta["segments"][0]["started_utc"].endswith("UTC") and "started_utc" not in meta["segments"][1]
    header, parts = read_recording_segments(session / "events.jsonl.gz")
    assert [s["source"] for s in header["segments"]] == ["human", "scripted"] and len(parts) == 2
    measured = (session / "trials.csv").read_text()
    rows = read_trials_csv(session / "trials.csv")
    assert [r["timeout"] for r in rows][:1] == [True]
    assert replayed_csv(session / "events.jsonl.gz") == measured
    assert page_trials(session / "events.jsonl.gz") == csv_trials(session / "trials.csv")
    assert invoke(["replay", str(session), "--html", str(tmp_path / "x.html")]) == 0
    # The report's pages come from the same replays, and every trial is labelled by who made it.
    assert invoke(["report", str(folder), "--replays"]) == 0
    assert (folder / "report" / "replays" / f"P01-{first}-task1.html").exists()
    stats = json.loads((folder / "report" / "stats.json").read_text())
    assert stats["provenance"]["simulated_participants"] == ["P01"]
    assert invoke(["study", "export", str(folder), "--out", str(tmp_path / "t.csv")]) == 0
    table = pd.read_csv(tmp_path / "t.csv")
    assert list(table["source"]) == ["human", "scripted", "scripted"]


@pytest.mark.slow
def test_a_session_with_a_population_override_replays_alone(tmp_path):
    text = "[participants]\n"
    folder = lab(tmp_path, trials=2, simulated=True)
    study = (folder / "study.toml").read_text()
    assert text in study
    (folder / "study.toml").write_text(study.replace(text, text + "population = { reaction_s = 0.6 }\n", 1))
    spec = load_study(folder)
    assert spec.population == {"reaction_s": 0.6}
    assert invoke(["study", "run", str(folder)]) == 0
    sessions = sorted((folder / "sessions").glob("P0[12]/*-task1"))
    assert len(sessions) == 6
    for session in sessions:
        header, _ = read_recording_segments(session / "events.jsonl.gz")
        assert header["segments"][0]["participant_params"]["reaction_s"] == 0.6
        assert replayed_csv(session / "events.jsonl.gz") == (session / "trials.csv").read_text()
        assert page_trials(session / "events.jsonl.gz") == csv_trials(session / "trials.csv")
    assert invoke(["report", str(folder), "--replays"]) == 0


def test_a_study_session_with_settings_replays_alone_and_through_the_report(tmp_path, capsys):
    folder = lab(tmp_path, trials=2, simulated=True, extra='\n[settings]\nkeyboard = "fast.toml"\n')
    (folder / "fast.toml").write_text(FAST_KEYBOARD)
    assert invoke(["study", "run", str(folder)]) == 0
    for session in sorted((folder / "sessions").glob("*/keyboard-task1")):
        measured = (session / "trials.csv").read_text()
        assert replayed_csv(session / "events.jsonl.gz") == measured
        assert page_trials(session / "events.jsonl.gz", folder / "fast.toml") == csv_trials(session / "trials.csv")
    assert invoke(["report", str(folder), "--replays"]) == 0
    # The check can fail: settings changed after the sessions ran no longer describe them.
    (folder / "fast.toml").write_text(FAST_KEYBOARD.replace("0.010", "0.006"))
    capsys.readouterr()
    assert invoke(["report", str(folder), "--replays", "--out", str(tmp_path / "r2")]) == 2
    assert "recorded with settings step_m = 0.01, not 0.006" in capsys.readouterr().err


def test_a_rehearsal_study_is_marked_simulated_everywhere(tmp_path):
    folder = lab(tmp_path, trials=2)
    for _ in range(3):
        assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", "scripted"]) == 0
    assert invoke(["report", str(folder)]) == 0
    stats = json.loads((folder / "report" / "stats.json").read_text())
    assert stats["provenance"]["simulated_participants"] == ["P01"]
    assert "Simulated participants" in stats["banner"]
    assert "Simulated participants" in (folder / "report" / "report.md").read_text()
    # the sessions still missing are people's: the report names the command that records them
    missing = [note for note in stats["left_out"] if "session(s) missing" in note]
    assert missing and "armcli study record" in missing[0] and "study run" not in missing[0]
    for fmt, name in (("csv", "t.csv"), ("wide", "w.csv")):
        out = tmp_path / name
        assert invoke(["study", "export", str(folder), "--format", fmt, "--out", str(out)]) == 0
        assert set(pd.read_csv(out)["source"]) == {"scripted"}
        codebook = (tmp_path / f"{name}.codebook.md").read_text()
        assert "Simulated participants: not human data (1 scripted)." in codebook and "| source |" in codebook


def test_a_replayed_plan_refuses_another_arm_or_world(tmp_path):
    rec = tmp_path / "r.jsonl"
    run_plan(build_session("joystick", trials=1, seed=2, time_limit_s=1.0)).write_recording(rec)
    other = load_arm()

    with pytest.raises(ArmcliError, match="recorded with another arm: base_height_m"):
        plan_replay(rec, arm=replace(other, base_height_m=other.base_height_m + 0.01))
    world = load_world()
    with pytest.raises(ArmcliError, match="recorded with another world: name"):
        plan_replay(rec, world=replace(world, name="elsewhere"))
    assert plan_replay(rec, arm=other, world=world).source == "recorded"


def test_help_texts_keep_their_brackets():
    from typer.testing import CliRunner

    from armcli.cli.app import app

    runner = CliRunner()
    assert "'armcli[dask]'" in runner.invoke(app, ["study", "run", "--help"]).output
    assert "[analysis]" in runner.invoke(app, ["report", "--help"]).output


def test_a_redone_session_keeps_the_attempt_it_replaces(tmp_path):
    from armcli.formats.trials import session_damage
    from armcli.study.table import load_study_trials

    folder = lab(tmp_path, trials=3, limit=2.0)
    record_participant(folder, "P01", live=live_until(1))  # stopped after one timed-out trial
    first = load_study(folder).orders()["P01"][0]
    session = folder / "sessions" / "P01" / f"{first}-task1"
    attempt = (session / "trials.csv").read_text()
    record_participant(folder, "P01", source="scripted", redo=True)
    meta = json.loads((session / "session.json").read_text())
    assert meta["source"] == "scripted" and [s["first_trial"] for s in meta["segments"]] == [1]
    [kept] = meta["abandoned"]
    assert kept["kept_in"] == "abandoned-1" and kept["trials"] == 1 and kept["segments"][0]["source"] == "human"
    assert (session / "abandoned-1" / "trials.csv").read_text() == attempt
    assert (session / "abandoned-1" / "events.jsonl.gz").exists() and session_damage(session) is None
    assert replayed_csv(session / "events.jsonl.gz") == (session / "trials.csv").read_text()
    assert replayed_csv(session / "abandoned-1" / "events.jsonl.gz") == attempt  # the attempt still replays
    assert len(load_study_trials(load_study(folder)).trials) == 3  # the abandoned attempt is not analysed


def test_an_older_armclis_partial_session_continues(tmp_path):
    """A partial session written before the session record (recording and session.json version 1, no
    settings, no segments) continues, and the merged recording replays to its trials.csv."""
    import hashlib

    from armcli.formats.recording import write_recording
    from armcli.formats.trials import write_session
    from armcli.study.spec import session_seed

    folder = lab(tmp_path, trials=3)
    spec = load_study(folder)
    first = spec.orders()["P01"][0]
    seed = session_seed(spec, "P01", first, 1)
    plan = build_session(first, trials=3, seed=seed, participant="P01", source="scripted")
    head = run_plan(dataclasses.replace(plan, config=dataclasses.replace(plan.config, last_trial=2)))
    session = folder / "sessions" / "P01" / f"{first}-task1"
    session.mkdir(parents=True)
    write_session(session, head, compress=True)
    v1 = {k: v for k, v in head.header().items() if k not in ("armcli_version", "practice", "settings", "segments")}
    write_recording(session / "events.jsonl.gz", {**v1, "version": 1}, head.parts[0].events, head.parts[0].camera)
    files = {n: hashlib.sha256((session / n).read_bytes()).hexdigest() for n in ("trials.csv", "events.jsonl.gz")}
    meta = {
        "participant": "P01",
        "interface": first,
        "task": 1,
        "order": 1,
        "seed": seed,
        "source": "live",
        "device": "terminal keyboard",
        "partial": True,
        "files": files,
    }
    (session / "session.json").write_text(json.dumps(meta))
    summary, _ = record_participant(folder, "P01", source="scripted", resume=True)
    assert "(from trial 3)" in summary
    merged = json.loads((session / "session.json").read_text())
    assert [(s["source"], s["first_trial"], s["trials"]) for s in merged["segments"]] == [
        ("human", 1, 2),
        ("scripted", 3, 1),
    ]
    assert replayed_csv(session / "events.jsonl.gz") == (session / "trials.csv").read_text()


def test_a_live_sessions_microphone_audio_is_filed_beside_it(tmp_path):
    """``study record --mic``: the microphone's audio of the live segment lands in the session folder as
    microphone-1.wav, named in its segment (it was dropped), and a continued session keeps it."""
    import numpy as np

    from armcli.speech.audio import read_wav

    folder = lab(tmp_path, trials=3, limit=2.0)
    spoken = (np.sin(np.arange(16000) / 5.0) * 8000).astype(np.int16)

    def live(plan, practice):
        run = run_plan(plan, live=Idle(), observer=lambda t, trial, controller, world: trial > 1)
        return LiveRun(run, lost=False, interrupted=True, audio=spoken)

    record_participant(folder, "P01", live=live)
    first = load_study(folder).orders()["P01"][0]
    session = folder / "sessions" / "P01" / f"{first}-task1"
    meta = json.loads((session / "session.json").read_text())
    assert meta["segments"][0]["microphone_audio"] == "microphone-1.wav"
    assert np.array_equal(read_wav(session / "microphone-1.wav"), spoken)
    header, _ = read_recording_segments(session / "events.jsonl.gz")
    assert header["segments"][0]["microphone_audio"] == "microphone-1.wav"
    record_participant(folder, "P01", source="scripted", resume=True)
    assert (session / "microphone-1.wav").exists()
    assert json.loads((session / "session.json").read_text())["segments"][0]["microphone_audio"] == "microphone-1.wav"


def test_a_box_calibrated_from_the_participants_reach_replays_with_the_studys_settings(tmp_path):
    """A depth recording whose segment says its box came from the participant's reach (the station's webcam)
    replays with the study's settings though its box differs; without that mark the same box is refused,
    and a mark that is not the header's box is refused too."""
    from armcli.errors import RecordingError
    from armcli.interfaces.depth import DepthSettings

    run = run_plan(build_session("depth", trials=2, seed=3))
    own = {"x_range_m": [-0.21, 0.24], "y_range_m": [-0.1, 0.3], "z_range_m": [0.5, 0.93]}
    box = {name: tuple(span) for name, span in own.items()}
    plan = dataclasses.replace(run.plan, settings=dataclasses.replace(run.plan.settings, **box))
    calibrated = replace(run, plan=plan)
    marked = [replace(run.segments[0], reach_calibration={**own, "frames": 150, "seconds": 10.0})]
    replace(calibrated, segments=marked).write_recording(tmp_path / "marked.jsonl")
    calibrated.write_recording(tmp_path / "unmarked.jsonl")
    study_settings = DepthSettings()
    kept = plan_replay(tmp_path / "marked.jsonl", settings=study_settings)
    assert kept.settings.z_range_m == (0.5, 0.93)  # the participant's box is the one replayed
    assert kept.replayed[0][0].reach_calibration["frames"] == 150  # and the segment says where it came from
    with pytest.raises(ArmcliError, match="recorded with settings x_range_m"):
        plan_replay(tmp_path / "unmarked.jsonl", settings=study_settings)
    wrong = [replace(marked[0], reach_calibration={**own, "z_range_m": [0.5, 0.9]})]
    replace(calibrated, segments=wrong).write_recording(tmp_path / "wrong.jsonl")
    with pytest.raises(RecordingError, match="is not the box its reach calibration made"):
        plan_replay(tmp_path / "wrong.jsonl")
