"""One lock per study: two writers never lose each other's data, a session filed by another command while
one ran is kept beside the study, and a session that cannot be filed is not started (or is kept elsewhere)."""

from __future__ import annotations

import errno
import subprocess
import sys
import tempfile

import pytest
from helpers import rehearsal
from helpers import study_for_people as lab
from injection import failing

from armcli.cli.app import invoke
from armcli.errors import StudyError
from armcli.formats.questionnaires import TLX_SUBSCALES, answers_path, read_answers
from armcli.study import load_study
from armcli.study import questionnaire as questionnaire_module
from armcli.study import record as record_module
from armcli.study.lock import study_lock
from armcli.study.progress import next_condition
from armcli.study.template import init_study


def test_a_held_study_makes_a_writer_wait_then_say_who_holds_it(tmp_path, monkeypatch):
    folder = lab(tmp_path, trials=2)
    forms = tmp_path / "tlx.csv"
    forms.write_text("participant,interface,subscale,rating\n" + "".join(f"P01,depth,{s},50\n" for s in TLX_SUBSCALES))
    monkeypatch.setattr(questionnaire_module, "LOCK_WAIT_S", 0.2)
    with study_lock(folder, "study run"):
        with pytest.raises(
            StudyError, match=r"held by pid \d+ \(armcli study run\), since 20\d\d-.*Z \(waited 0.2 s\)"
        ):
            questionnaire_module.import_answers(folder, forms, "tlx")
    assert questionnaire_module.import_answers(folder, forms, "tlx") == (6, 1)  # released


def test_two_imports_at_once_keep_every_answer(tmp_path):
    """Two processes import 540 answers each into the same file at the same time: all 1,080 are there (each
    used to rewrite the file from what it had read, and one lost the other's rows)."""
    folder = tmp_path / "lab"
    init_study(
        folder, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=2, participants=60, simulated=False
    )
    files = []
    for half in (0, 1):
        rows = [
            f"P{p:02d},{interface},{subscale},{5 * ((p + len(subscale)) % 21)}\n"
            for p in range(1 + 30 * half, 31 + 30 * half)
            for interface in ("keyboard", "joystick", "depth")
            for subscale in TLX_SUBSCALES
        ]
        path = tmp_path / f"half{half}.csv"
        path.write_text("participant,interface,subscale,rating\n" + "".join(rows))
        files.append(path)
    runs = [
        subprocess.Popen(
            [sys.executable, "-m", "armcli", "study", "import-questionnaires", str(folder), str(path), "--kind", "tlx"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for path in files
    ]
    for run in runs:
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
    assert len(read_answers(answers_path(folder, "tlx"), "tlx")) == 2 * 540


def test_a_session_filed_by_another_command_meanwhile_is_kept_beside_the_study(tmp_path, monkeypatch, capsys):
    """While P01's session runs, another command files the same session: this one does not replace it but is
    kept whole in <study>/unfiled/, and the command says where (it used to say "filed" and replace it)."""
    folder = lab(tmp_path, trials=2)
    spec = load_study(folder)
    first = next_condition(spec, "P01")
    path = rehearsal(tmp_path, first.interface, 1, 2, first.seed)
    target = folder / "sessions" / "P01" / f"{first.interface}-task1"
    original = record_module._run_condition

    def meanwhile(*args, **kwargs):
        outcome = original(*args, **kwargs)
        monkeypatch.setattr(record_module, "_run_condition", original)
        # the other command: the same session, filed first
        assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 0
        return outcome

    monkeypatch.setattr(record_module, "_run_condition", meanwhile)
    code = invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "another armcli command filed this session while this one ran" in err
    theirs = (target / "session.json").read_bytes()
    kept = list((folder / "unfiled").iterdir())
    assert len(kept) == 1 and kept[0].name.startswith(f"P01-{first.interface}-task1-") and str(kept[0]) in err
    assert {p.name for p in kept[0].iterdir()} == {"trials.csv", "session.json", "events.jsonl.gz"}
    assert (target / "session.json").read_bytes() == theirs  # the first filing stays as it was
    assert invoke(["report", str(folder), "--out", str(tmp_path / "r")]) == 0  # unfiled/ is not a session


def test_a_folder_that_cannot_be_written_runs_nothing(tmp_path, monkeypatch, capsys):
    folder = lab(tmp_path, trials=2)
    spec = load_study(folder)
    first = next_condition(spec, "P01")
    path = rehearsal(tmp_path, first.interface, 1, 2, first.seed)
    ran = []
    monkeypatch.setattr(record_module, "_run_condition", lambda *a, **k: ran.append(1))

    with failing("write", 1, errno.EROFS):  # the probe's write: the disk went read-only
        assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 2
    err = capsys.readouterr().err
    assert "cannot be written (Read-only file system); nothing was run" in err and not ran


def test_a_filing_that_fails_keeps_the_session_in_the_temp_folder(tmp_path, monkeypatch, capsys):
    folder = lab(tmp_path, trials=2)
    spec = load_study(folder)
    first = next_condition(spec, "P01")
    path = rehearsal(tmp_path, first.interface, 1, 2, first.seed)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    original = record_module._file
    calls = []

    def disk_full(target, *args, **kwargs):
        calls.append(target)
        if len(calls) == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return original(target, *args, **kwargs)

    monkeypatch.setattr(record_module, "_file", disk_full)
    assert invoke(["study", "record", str(folder), "--participant", "P01", "--input", str(path)]) == 2
    err = capsys.readouterr().err
    kept = calls[1]
    assert "cannot be written (No space left on device); the session is kept whole in" in err and str(kept) in err
    assert str(kept).startswith(str(tmp_path / "tmp" / "armcli" / "unfiled"))
    assert (kept / "trials.csv").exists() and not (folder / "sessions" / "P01" / f"{first.interface}-task1").exists()
