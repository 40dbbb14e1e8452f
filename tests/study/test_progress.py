"""Starting a study (``study init``), who is next (``study next``) and where everyone stands
(``study status``), from the counterbalancing and the sessions on disk."""

from __future__ import annotations

import shutil

import pytest
from helpers import ROOT

from armcli.cli.app import invoke
from armcli.errors import StudyError
from armcli.study import load_study, plan_runs
from armcli.study.progress import next_condition, study_progress
from armcli.study.template import init_study


def human_study(tmp_path, participants=6):
    folder = tmp_path / "lab"
    init_study(
        folder,
        interfaces=["keyboard", "joystick", "depth"],
        tasks=[1, 2],
        trials=15,
        participants=participants,
        simulated=False,
        practice_trials=3,
    )
    return folder


def test_init_writes_a_commented_valid_study_and_the_folders(tmp_path):
    folder = human_study(tmp_path)
    spec = load_study(folder)
    assert spec.kind == "human" and spec.practice_trials == 3 and len(spec.participants) == 6
    assert spec.questionnaires["tlx"] and spec.questionnaires["sus"]
    text = (folder / "study.toml").read_text()
    assert text.count("#") > 20  # every key explained
    assert {p.name for p in folder.iterdir()} >= {"study.toml", "README.md", "sessions", "questionnaires", "recordings"}
    assert "armcli study record . --participant P01" in (folder / "README.md").read_text()


def test_init_refuses_an_existing_study_and_bad_options_leave_nothing(tmp_path):
    folder = human_study(tmp_path)
    with pytest.raises(StudyError, match="already exists"):
        human_study(tmp_path)
    with pytest.raises(StudyError, match="unknown interface 'mouse'"):
        init_study(tmp_path / "new", interfaces=["mouse"], tasks=[1], trials=5, participants=6, simulated=True)
    assert not (tmp_path / "new").exists()
    assert load_study(folder).kind == "human"


def test_a_study_of_people_is_never_simulated(tmp_path):
    assert plan_runs(load_study(human_study(tmp_path))) == []


def test_next_follows_the_latin_square_and_status_counts(tmp_path):
    spec = load_study(human_study(tmp_path))
    orders = spec.orders()
    first = next_condition(spec, "P02")
    assert (first.interface, first.task, first.position, first.sessions) == (orders["P02"][0], 1, 1, 6)
    assert first.practice_trials == 3 and not first.questionnaires_after
    # P02's first session done (a complete session copied in), the second partial (a folder, no session.json)
    pilot = spec.folder.parent / "pilot-like"
    shutil.copytree(ROOT / "studies" / "pilot" / "sessions" / "P01" / "keyboard-task1", pilot)
    done = spec.folder / "sessions" / "P02" / f"{orders['P02'][0]}-task1"
    shutil.copytree(pilot, done)
    (spec.folder / "sessions" / "P02" / f"{orders['P02'][0]}-task2").mkdir()
    second = next_condition(spec, "P02")
    assert (second.interface, second.task, second.state) == (orders["P02"][0], 2, "partial")
    assert second.questionnaires_after  # the interface's last task: the questionnaires follow
    row = next(r for r in study_progress(spec) if r["participant"] == "P02")
    assert (row["done"], row["partial"], row["to do"]) == (1, 1, 4)
    assert next_condition(spec).participant == "P01"


def test_the_commands(tmp_path, capsys):
    folder = tmp_path / "lab"
    assert invoke(["study", "init", str(folder), "--participants", "6", "--trials", "10"]) == 0
    assert invoke(["study", "next", str(folder), "--participant", "P04"]) == 0
    out = capsys.readouterr().out
    assert "P04: session 1 of 6:" in out and "10 trials" in out
    assert invoke(["study", "status", str(folder)]) == 0
    assert "0 of 36 sessions done" in capsys.readouterr().out
    assert invoke(["study", "next", str(folder), "--participant", "P99"]) == 2
    assert "'P99' is not a participant" in capsys.readouterr().err


def test_status_asks_for_the_orders_once_whatever_the_participants(tmp_path, monkeypatch):
    """study status was quadratic (every participant's row rebuilt everyone's orders: 2,000 participants took
    42 s, 10,000 never ended): the orders are asked for once, and each row is the same as next_condition's."""
    from armcli.study.spec import StudySpec

    folder = tmp_path / "lab"
    init_study(
        folder, interfaces=["keyboard", "joystick", "depth"], tasks=[1, 2], trials=2, participants=60, simulated=False
    )
    spec = load_study(folder)
    calls = []
    original = StudySpec.orders
    monkeypatch.setattr(StudySpec, "orders", lambda self: calls.append(1) or original(self))
    rows = study_progress(spec)
    assert len(rows) == 60 and len(calls) == 1
    monkeypatch.setattr(StudySpec, "orders", original)
    for row in rows[:7]:
        upcoming = next_condition(spec, row["participant"])
        assert row["next"] == f"{upcoming.interface} task {upcoming.task}" and row["to do"] == 6


def test_study_init_takes_any_name_and_leaves_nothing_on_a_full_disk(tmp_path, monkeypatch, capsys):
    """A name with an emoji was written as a \\ud83d escape, which is not TOML, and the error named a deleted
    temporary file; a full disk left the folders without a study.toml."""
    import errno

    from armcli.formats import atomic

    folder = tmp_path / "st😀"
    assert invoke(["study", "init", str(folder)]) == 0
    assert 'name = "st😀"' in (folder / "study.toml").read_text(encoding="utf-8")
    assert load_study(folder).name == "st😀"
    original = atomic.atomic_write

    def full(path, *args, **kwargs):
        if str(path).endswith("study.toml"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return original(path, *args, **kwargs)

    monkeypatch.setattr("armcli.study.template.atomic_write", full)
    other = tmp_path / "other"
    with pytest.raises(StudyError, match="cannot be written \\(No space left on device\\); no study.toml was written"):
        init_study(other, interfaces=["keyboard", "depth"], tasks=[1], trials=2, participants=2, simulated=True)
    assert not other.exists() and not list(tmp_path.glob(".other*"))
