"""Every file format armcli reads, fuzzed with hypothesis: a valid file mutated (bytes flipped, cut,
inserted; a line dropped or repeated; a value replaced by a hostile one: 1e308, nan, a 10,000-character
string, a control character, a formula, an empty table) either reads as a valid result or fails with one
ArmcliError line naming the file, within bounded time (hypothesis's deadline) and memory (tracemalloc).

``make test`` tries 40 files per format; ``make bench`` sets ARMCLI_FUZZ_EXAMPLES for the long run.
"""

from __future__ import annotations

import os
import re
import shutil
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import pytest
from helpers import rehearsal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armcli.errors import ArmcliError

EXAMPLES = int(os.environ.get("ARMCLI_FUZZ_EXAMPLES", "40"))
#: What one read may allocate at its peak: a file of these sizes (at most ~200 kB) needs a few MB.
MAX_PEAK_BYTES = 256 * 2**20
#: Values a field may hold instead of its own: bounds, non-numbers, huge and hostile text, other types.
HOSTILE = [
    "0", "-1", "1e308", "-1e308", "1e-300", "nan", "inf", "-inf", "NaN", "Infinity", "null", "9" * 40,
    "1.5", "-0.0", "true", "false", '""', '"' + "x" * 10_000 + '"', '"\\u0000"', '"\\u001b[31m"',
    '"=HYPERLINK(1)"', '"__DATA__"', '"<img src=x onerror=alert(1)>"', '"../../etc/passwd"', "[]", "{}",
    "[1, [2, [3]]]", '"\u202e"', '"P01"', "2026-12-25", "0x10", "1_000",
]  # fmt: skip
#: A token a mutation may replace: a quoted string, a number, a boolean.
TOKEN = re.compile(r'"(?:[^"\\\n]|\\.)*"|-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|\btrue\b|\bfalse\b|\bTrue\b|\bFalse\b')


@dataclass(frozen=True)
class Format:
    """A file format: its file name, a valid example's text, and how armcli reads it."""

    name: str
    text: str
    read: Callable[[Path], object]


@st.composite
def mutated(draw, text: str) -> bytes:
    """``text`` with one to four mutations, at the byte, line or value level."""
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["value", "value", "value", "drop line", "repeat line", "cut", "insert", "flip"]))
        lines = text.splitlines(keepends=True)
        if kind == "value" and (tokens := list(TOKEN.finditer(text))):
            token = tokens[draw(st.integers(0, len(tokens) - 1))]
            text = text[: token.start()] + draw(st.sampled_from(HOSTILE)) + text[token.end() :]
        elif kind in ("drop line", "repeat line") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i : i + 1] = [] if kind == "drop line" else [lines[i]] * draw(st.integers(2, 50))
            text = "".join(lines)
        elif kind == "cut":
            text = text[: draw(st.integers(0, len(text)))]
        elif kind == "insert":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.text(max_size=12)) + text[at:]
        elif kind == "flip" and text:
            data = bytearray(text.encode("utf-8", "surrogatepass"))
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
            return bytes(data)  # perhaps no longer UTF-8: the readers must say so
    return text.encode("utf-8", "surrogatepass")


def _formats(root: Path) -> list[Format]:
    """Each format with a valid example made in ``root``."""
    from armcli.formats.hand_csv import read_hand_csv
    from armcli.formats.population import load_population
    from armcli.formats.questionnaires import read_answers
    from armcli.formats.recording import read_recording
    from armcli.formats.session_meta import read_session_meta
    from armcli.formats.toml_files import load_arm, load_interface_settings, load_world, package_data
    from armcli.study import load_study, run_study
    from armcli.study.report import CsvColumns, read_trials_table

    study = root / "study"
    study.mkdir()
    (study / "study.toml").write_text(
        'format_version = 1\nname = "fuzz"\ninterfaces = ["keyboard", "joystick"]\ntasks = [1, 2]\ntrials = 2\n'
        'time_limit_s = 20.0\npractice_trials = 1\ncounterbalance = "latin"\n[participants]\ncount = 2\nseed = 3\n'
        '[analysis]\nprimary = "rm_anova"\n[questionnaires]\nsus = true\n'
    )
    run_study(load_study(study))
    session = next(study.glob("sessions/P01/*-task1"))
    recording = rehearsal(root, "keyboard", 1, 1, seed=2)

    def folder_of(name: str) -> Callable[[Path], object]:
        def read(path: Path) -> object:  # a folder's file: study.toml, session.json
            return {"study.toml": load_study, "session.json": read_session_meta}[name](path.parent)

        return read

    def trials(path: Path) -> object:
        return read_trials_table(path, CsvColumns("participant", "interface", "task", "task_time_s", None, None))

    sus = "participant,interface,item,rating\n" + "".join(f"P01,keyboard,{i},{3 + i % 2}\n" for i in range(1, 11))
    hand = "t,x,y,z,speech\n" + "".join(f"{i / 10:.1f},0.05,0.02,0.7,{'pick' if i == 5 else ''}\n" for i in range(30))
    formats = [
        Format("study.toml", (study / "study.toml").read_text(), folder_of("study.toml")),
        Format("session.json", (session / "session.json").read_text(), folder_of("session.json")),
        Format("recording.jsonl", recording.read_text(), read_recording),
        Format("world.toml", package_data("worlds", "default.toml").read_text(), load_world),
        Format("arm.toml", package_data("arms", "titan4.toml").read_text(), load_arm),
        Format("population.toml", package_data("population.toml").read_text(), load_population),
        Format("trials.csv", (session / "trials.csv").read_text(), trials),
        Format("sus.csv", sus, lambda path: read_answers(path, "sus")),
        Format("hand.csv", hand, read_hand_csv),
    ]
    for interface in ("keyboard", "joystick", "depth"):
        text = package_data("interfaces", f"{interface}.toml").read_text()
        formats.append(Format(f"{interface}.toml", text, lambda path, i=interface: load_interface_settings(i, path)))
    return formats


@pytest.fixture(scope="module")
def formats(tmp_path_factory) -> dict[str, Format]:
    return {f.name: f for f in _formats(tmp_path_factory.mktemp("formats"))}


NAMES = [
    "study.toml", "session.json", "recording.jsonl", "world.toml", "arm.toml", "population.toml", "trials.csv",
    "sus.csv", "hand.csv", "keyboard.toml", "joystick.toml", "depth.toml",
]  # fmt: skip


def read_or_refuse(form: Format, folder: Path, data: bytes) -> str | None:
    """Write ``data`` as the format's file in a fresh ``folder`` and read it: None when it read, the error's
    text when refused. Anything but an ArmcliError, a message of more than one line or one that does not
    name the file, or a peak allocation over MAX_PEAK_BYTES fails the test."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    path = folder / form.name
    path.write_bytes(data)
    tracemalloc.start()
    try:
        form.read(path)
        refused = None
    except ArmcliError as exc:
        refused = str(exc)
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < MAX_PEAK_BYTES, f"{form.name}: {peak / 2**20:.0f} MB to read {len(data):,} bytes"
    if refused is not None:
        assert "\n" not in refused and refused.strip(), f"{form.name}: {refused!r}"
        assert form.name in refused or str(folder) in refused, f"{form.name}: the error names no file: {refused}"
    return refused


@pytest.mark.parametrize("name", NAMES)
def test_the_valid_example_reads(formats, name, tmp_path):
    assert read_or_refuse(formats[name], tmp_path / "ok", formats[name].text.encode()) is None


@pytest.mark.parametrize("name", NAMES)
def test_a_mutated_file_reads_or_is_refused_in_one_line(formats, name, tmp_path):
    form = formats[name]

    @settings(
        max_examples=EXAMPLES,
        deadline=timedelta(seconds=5),
        derandomize=not os.environ.get("ARMCLI_FUZZ_EXAMPLES"),  # make test: the same files every run
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
        database=None,
    )
    @given(mutated(form.text))
    def reads_or_refuses(data: bytes) -> None:
        read_or_refuse(form, tmp_path / "case", data)

    reads_or_refuses()


def test_the_fuzz_check_fails_on_a_reader_that_leaks_an_exception(tmp_path):
    """The check can fail: a reader that lets a KeyError out, one whose message spans lines, one that names
    no file, and one that holds too much memory, are each caught."""

    def leaks(path: Path) -> object:
        return {}["x"]

    def two_lines(path: Path) -> object:
        raise ArmcliError(f"{path}: bad\nsecond line")

    def anonymous(path: Path) -> object:
        raise ArmcliError("bad value")

    def hoards(path: Path) -> object:
        return bytearray(MAX_PEAK_BYTES + 1)

    with pytest.raises(KeyError):
        read_or_refuse(Format("a.toml", "", leaks), tmp_path / "a", b"")
    with pytest.raises(AssertionError, match="second line"):
        read_or_refuse(Format("b.toml", "", two_lines), tmp_path / "b", b"")
    with pytest.raises(AssertionError, match="names no file"):
        read_or_refuse(Format("c.toml", "", anonymous), tmp_path / "c", b"")
    with pytest.raises(AssertionError, match="MB to read"):
        read_or_refuse(Format("d.toml", "", hoards), tmp_path / "d", b"")
