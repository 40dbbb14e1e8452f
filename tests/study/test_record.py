"""``armcli study record``: the next condition, rehearsed from a recording (no hardware), filed into the
study as the same layout as simulated sessions, with the order, overrides and partial sessions kept straight."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import rehearsal
from helpers import study_for_people as lab

from armcli.cli.app import invoke
from armcli.formats.population import load_population
from armcli.formats.recording import session_header, write_recording
from armcli.formats.toml_files import load_arm, load_world
from armcli.formats.trials import trials_csv_text
from armcli.sim.session import SessionConfig, run_session
from armcli.sim.tasks import TaskRules
from armcli.study import load_study
from armcli.study.progress import next_condition


def test_record_files_the_next_condition_and_moves_on(tmp_path, capsys):
    folder = lab(tmp_path, trials=3)
    spec = load_study(folder)
    first = next_condition(spec, "P01")
    path = rehearsal(tmp_path, first.interface, 1, 3, first.seed)
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 0
    assert f"P01, {first.interface} task 1: 3 trial(s)" in capsys.readouterr().out
    meta = json.loads((folder / "sessions" / "P01" / f"{first.interface}-task1" / "session.json").read_text())
    # a scripted participant's recording filed for a person is still simulated data, and says so
    assert meta["source"] == "scripted" and meta["partial"] is False and meta["order_override"] is False
    assert meta["order"] == 1 and meta["armcli_version"] and meta["segments"][0]["device"] == "scripted participant"
    assert meta["tick_hz"] == 60.0
    second = next_condition(load_study(folder), "P01")
    assert second.position == 2 and second.interface == spec.orders()["P01"][1]
    # the report reads the filed session like a simulated one
    assert invoke(["report", str(folder), "--out", str(tmp_path / "r")]) == 0


def test_an_override_is_warned_and_recorded_and_a_partial_session_needs_redo(tmp_path, capsys):
    folder = lab(tmp_path, trials=2)
    spec = load_study(folder)
    last = spec.orders()["P02"][-1]
    path = rehearsal(tmp_path, last, 1, 2, 5)
    assert (
        invoke(["study", "record", str(folder), "--participant", "P02", "--interface", last, "--input", str(path)]) == 0
    )
    assert "breaks the counterbalancing" in capsys.readouterr().err
    session = folder / "sessions" / "P02" / f"{last}-task1"
    meta = json.loads((session / "session.json").read_text())
    assert meta["order_override"] is True
    # a session stopped early is kept and marked partial: recording it again needs --redo
    (session / "session.json").write_text(json.dumps({**meta, "partial": True}))
    assert (
        invoke(["study", "record", str(folder), "--participant", "P02", "--interface", last, "--input", str(path)]) == 2
    )
    assert "a partial session is there; --continue runs its remaining trials, --redo" in capsys.readouterr().err
    assert invoke(["study", "status", str(folder)]) == 0
    assert "P02" in capsys.readouterr().out
    args = ["study", "record", str(folder), "--participant", "P02", "--interface", last, "--input", str(path), "--redo"]
    assert invoke(args) == 0
    assert json.loads((session / "session.json").read_text())["partial"] is False


def test_a_recording_of_another_condition_is_refused(tmp_path, capsys):
    folder = lab(tmp_path, trials=3)
    first = next_condition(load_study(folder), "P01")
    path = rehearsal(tmp_path, first.interface, 1, 2, first.seed)  # 2 trials, not the study's 3
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 2
    assert "recorded with trials 2, not 3" in capsys.readouterr().err
    assert not (folder / "sessions" / "P01").exists()


@pytest.mark.slow
def test_a_live_session_stopped_with_ctrl_c_is_filed_partial(tmp_path):
    """In a real terminal: study record runs P01's first condition live; Ctrl-C after 3 s (1 s trials)
    keeps the trials done, filed and marked partial, and study next then offers it again."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cli"))
    from test_live import drive

    folder = lab(tmp_path, trials=5)
    text = (folder / "study.toml").read_text().replace("time_limit_s = 60.0", "time_limit_s = 1.0")
    (folder / "study.toml").write_text(text)
    spec = load_study(folder)
    first = spec.orders()["P01"][0]
    code, screen = drive(["study", "record", str(folder), "--participant", "P01"], [], interrupt_at=3.0)
    assert code == 130, screen[-1500:]
    meta = json.loads((folder / "sessions" / "P01" / f"{first}-task1" / "session.json").read_text())
    assert meta["partial"] is True and meta["source"] == "human"
    assert meta["segments"][0]["device"] == "terminal keyboard" and meta["segments"][0]["started_utc"].endswith("UTC")
    upcoming = next_condition(load_study(folder), "P01")
    assert (upcoming.interface, upcoming.state) == (first, "partial")
    # finished by a scripted participant: one recording of both parts, which replays alone to trials.csv
    session = folder / "sessions" / "P01" / f"{first}-task1"
    done = len((session / "trials.csv").read_text().splitlines()) - 1
    args = ["study", "record", str(folder), "--participant", "P01", "--continue", "--input", "scripted"]
    assert invoke(args) == 0
    meta = json.loads((session / "session.json").read_text())
    assert [s["source"] for s in meta["segments"]] == ["human", "scripted"] and meta["segments"][1][
        "first_trial"
    ] == done + 1
    from armcli.study.build import plan_replay, run_plan

    replayed = run_plan(plan_replay(session / "events.jsonl.gz"))
    assert trials_csv_text(replayed.trials) == (session / "trials.csv").read_text()


def test_the_report_says_which_sessions_are_partial(tmp_path):
    from armcli.study.table import load_study_trials

    folder = lab(tmp_path, trials=3)
    first = next_condition(load_study(folder), "P01")
    path = rehearsal(tmp_path, first.interface, 1, 3, first.seed)
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 0
    session = folder / "sessions" / "P01" / f"{first.interface}-task1" / "session.json"
    session.write_text(json.dumps({**json.loads(session.read_text()), "partial": True}))
    data = load_study_trials(load_study(folder))
    assert any("a partial session (3 of 3 trials, stopped early)" in p for p in data.problems)
    assert len(data.trials) == 3


def test_people_and_scripted_controls_are_reported_apart(tmp_path, capsys):
    """[[participant]] entries mix people with scripted controls: study run simulates only the controls,
    and the report puts the people in report/ and the controls in report-simulated/, never pooled."""
    folder = lab(tmp_path, trials=3)
    controls = "".join(f'\n[[participant]]\nid = "P0{n}"\nkind = "scripted"\n' for n in (4, 5, 6))
    (folder / "study.toml").write_text((folder / "study.toml").read_text() + controls)
    spec = load_study(folder)
    assert [spec.kind_of(p) for p in spec.participants] == ["human"] * 3 + ["scripted"] * 3
    assert invoke(["study", "run", str(folder)]) == 0
    assert {p.name for p in (folder / "sessions").iterdir()} == {"P04", "P05", "P06"}
    first = next_condition(spec, "P01")
    path = rehearsal(tmp_path, first.interface, 1, 3, first.seed)
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 0
    assert invoke(["report", str(folder)]) == 0
    people = json.loads((folder / "report" / "stats.json").read_text())
    controls = json.loads((folder / "report-simulated" / "stats.json").read_text())
    assert people["participants"] == ["P01"] and controls["participants"] == ["P04", "P05", "P06"]
    assert any("report-simulated/" in note for note in people["left_out"])
    assert controls["banner"] and "Simulated participants" in controls["banner"]
    # with --replays each report holds (and links) the pages of its own participants only
    assert invoke(["report", str(folder), "--replays"]) == 0
    own = {p.name.split("-")[0] for p in (folder / "report" / "replays").iterdir()}
    others = {p.name.split("-")[0] for p in (folder / "report-simulated" / "replays").iterdir()}
    assert own == {"P01"} and others == {"P04", "P05", "P06"}


def test_a_partial_session_continues_with_the_objects_it_would_have_had(tmp_path, capsys):
    """--continue runs the remaining trials: trial 3 of a session stopped after 2 gets the object a whole
    session puts there (positions derive from the seed for every trial), and the session's one recording
    holds both segments and replays alone to its trials.csv, byte for byte."""
    import dataclasses

    from armcli.formats.trials import read_trials_csv
    from armcli.study.build import plan_replay, run_plan

    folder = lab(tmp_path, trials=3)
    first = next_condition(load_study(folder), "P01")
    whole = rehearsal(tmp_path, first.interface, 1, 3, first.seed)
    complete = run_plan(plan_replay(whole)).trials
    # the first part: a recording that stopped after trial 2 of 3
    config = SessionConfig(first.interface, TaskRules(1, 3, 60.0), "P01", first.seed, last_trial=2)
    head = run_session(load_arm(), load_world(), config, population=load_population())
    part1 = tmp_path / "first-two.jsonl"
    write_recording(part1, session_header(head), head.events, head.camera)
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(part1)]) == 0
    assert "partial: 2 trial(s)" in capsys.readouterr().out
    # the rest of the session, rehearsed: a recording that starts at trial 3
    rest = run_session(
        load_arm(),
        load_world(),
        dataclasses.replace(config, first_trial=3, last_trial=None),
        population=load_population(),
    )
    assert [r.trial for r in rest.trials] == [3]
    part = tmp_path / "rest.jsonl"
    write_recording(part, session_header(rest), rest.events, rest.camera)
    args = ["study", "record", str(folder), "--participant", "P01", "--input", str(part), "--continue"]
    assert invoke(args) == 0
    assert "(from trial 3)" in capsys.readouterr().out
    session = folder / "sessions" / "P01" / f"{first.interface}-task1"
    rows = read_trials_csv(session / "trials.csv")
    assert [r["trial"] for r in rows] == [1, 2, 3]
    assert (rows[2]["object_x_m"], rows[2]["object_z_m"]) == (complete[2].object_x_m, complete[2].object_z_m)
    meta = json.loads((session / "session.json").read_text())
    assert meta["partial"] is False
    assert [(s["first_trial"], s["trials"]) for s in meta["segments"]] == [(1, 2), (3, 1)]
    replayed = run_plan(plan_replay(session / "events.jsonl.gz"))
    assert trials_csv_text(replayed.trials) == (session / "trials.csv").read_text()


def test_a_scripted_participant_can_stand_in_for_the_person(tmp_path, capsys):
    folder = lab(tmp_path, trials=2)
    assert invoke(["study", "record", str(folder), "--participant", "P03", "--input", "scripted"]) == 0
    first = load_study(folder).orders()["P03"][0]
    meta = json.loads((folder / "sessions" / "P03" / f"{first}-task1" / "session.json").read_text())
    assert meta["source"] == "scripted" and meta["segments"][0]["device"] == "scripted participant"
    assert invoke(["study", "record", str(folder), "--participant", "P03", "--mic", "--input", "scripted"]) == 2
    assert "--mic works the depth interface's gripper" in capsys.readouterr().err or first == "depth"


@pytest.mark.slow
def test_a_study_with_people_end_to_end_in_a_terminal(tmp_path):
    """The procedure in a pseudo-terminal: init; P01's first two conditions live (the first stopped with
    Ctrl-C and continued), P02's rehearsed by a scripted participant; the questionnaires typed after P01's
    keyboard tasks; then the report shows SUS and TLX with the values typed."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cli"))
    from test_live import drive

    from armcli.analysis.questionnaires import raw_tlx, sus_score

    folder = tmp_path / "lab"
    assert invoke(["study", "init", str(folder), "--participants", "6", "--trials", "2"]) == 0
    text = (folder / "study.toml").read_text().replace("time_limit_s = 60.0", "time_limit_s = 1.0")
    (folder / "study.toml").write_text(text)
    spec = load_study(folder)
    assert spec.orders()["P01"][0] == "keyboard" and spec.orders()["P02"][0] != "keyboard"
    record = ["study", "record", str(folder), "--participant", "P01"]
    # Stopped during the second of 2 one-second trials, once the first is done (a fixed time failed on a
    # slow machine, whose start-up took the first trial past it).
    code, screen = drive(record, [], interrupt_on="trial 2/2")
    assert code == 130, screen[-1500:]
    assert next_condition(load_study(folder), "P01").state == "partial"
    code, screen = drive([*record, "--continue"], [])
    assert code == 0, screen[-1500:]
    code, screen = drive(record, [])  # keyboard task 2: the Latin square's next condition
    assert code == 0 and "keyboard task 2" in screen, screen[-1500:]
    tlx = {"mental": 60, "physical": 15, "temporal": 40, "performance": 25, "effort": 55, "frustration": 30}
    sus = [4, 2, 4, 1, 4, 2, 5, 2, 4, 3]
    answers = [str(v) for v in tlx.values()] + [str(v) for v in sus] + ["25-34", "right", ""]
    ask = ["study", "questionnaire", str(folder), "--participant", "P01", "--interface", "keyboard"]
    code, screen = drive(ask, [(0.8, "\n".join(answers) + "\n")])
    assert code == 0 and f"SUS {sus_score(sus):.1f}" in screen, screen[-1500:]
    for _ in range(2):
        assert invoke(["study", "record", str(folder), "--participant", "P02", "--input", "scripted"]) == 0
    sessions = sorted(str(p.relative_to(folder / "sessions")) for p in (folder / "sessions").glob("*/*"))
    first_two = {p: spec.orders()[p][0] for p in ("P01", "P02")}
    assert sessions == sorted(f"{p}/{i}-task{t}" for p, i in first_two.items() for t in (1, 2))
    assert invoke(["report", str(folder), "--out", str(tmp_path / "report")]) == 0
    summary = (tmp_path / "report" / "questionnaire_summary.csv").read_text()
    assert f"SUS,keyboard,1,{sus_score(sus)}" in summary and f"raw NASA-TLX,keyboard,1,{raw_tlx(tlx)}" in summary


def test_ctrl_c_during_the_practice_block_stops_and_files_nothing(tmp_path, monkeypatch, capsys):
    """Ctrl-C (or Esc Esc) in the practice trials ends the session there: the timed block is not started
    and nothing is filed (it used to start the timed trials)."""
    import armcli.cli.live
    from armcli.study.build import SessionRun
    from armcli.study.record import LiveRun

    folder = lab(tmp_path, trials=2)
    text = (folder / "study.toml").read_text()
    (folder / "study.toml").write_text(text.replace("practice_trials = 0", "practice_trials = 2"))
    assert load_study(folder).practice_trials == 2
    blocks = []

    def runner(microphone=False):
        def run(plan, practice):
            blocks.append("practice" if practice else "timed")
            return LiveRun(SessionRun(plan, [], []), False, True, None)  # Ctrl-C before a trial ended

        return run

    monkeypatch.setattr(armcli.cli.live, "live_runner", runner)
    assert invoke(["study", "record", str(folder), "--participant", "P01"]) == 130
    out = capsys.readouterr().out
    assert "stopped during the practice block; nothing filed" in out
    assert blocks == ["practice"] and not list((folder / "sessions").glob("P01/*"))
