"""Recording version 3: a live device's own times of each input, kept beside the tick it was applied at,
through a replay and a continued session; refused when half there or impossible."""

from __future__ import annotations

import dataclasses
import gzip
import json

import pytest

from armcli.errors import RecordingError
from armcli.formats.recording import read_recording_segments, read_recording_timed
from armcli.study.build import build_session, continue_run, earlier_segments_plan, plan_replay, run_plan


def _timed_run():
    """A scripted session whose events are given device times as a station gives them (a few ms before
    the tick, arriving a little later)."""
    run = run_plan(build_session("keyboard", task=1, trials=2, seed=4))
    part = run.parts[0]
    times = [(max(0.0, e.t - 0.004), e.t) for e in part.events]
    run.parts[0] = dataclasses.replace(part, input_times=times)
    return run, times


def test_a_recording_with_input_times_is_version_3_and_reads_them_back(tmp_path):
    run, times = _timed_run()
    path = tmp_path / "rec.jsonl.gz"
    run.write_recording(path)
    lines = gzip.open(path, "rt").read().splitlines()
    assert json.loads(lines[0])["version"] == 3
    keys = [json.loads(line) for line in lines[1:] if '"key_' in line]
    assert keys and all({"happened_t", "arrived_t"} <= set(k) for k in keys)
    header, parts, read_times = read_recording_timed(path)
    assert parts[0] == run.parts[0].events
    assert read_times[0] == [(round(h, 6), round(a, 6)) for h, a in times]
    # a replay keeps them, so a recording written again from it loses nothing
    again = run_plan(plan_replay(path))
    assert again.parts[0].input_times == read_times[0][: len(again.parts[0].events)]


def test_without_input_times_a_recording_stays_version_2(tmp_path):
    run = run_plan(build_session("keyboard", task=1, trials=1, seed=4))
    path = tmp_path / "rec.jsonl"
    run.write_recording(path)
    assert json.loads(path.read_text().splitlines()[0])["version"] == 2
    assert read_recording_timed(path)[2] == [None]


def test_a_continued_session_keeps_the_earlier_segments_input_times(tmp_path):
    run, _ = _timed_run()
    first = tmp_path / "first.jsonl"
    run.write_recording(first)
    earlier = run_plan(earlier_segments_plan(first, "keyboard"))
    more = run_plan(build_session("keyboard", task=1, trials=3, seed=4, first_trial=3))
    both = tmp_path / "both.jsonl"
    continue_run(earlier, more).write_recording(both)
    _, parts, times = read_recording_timed(both)
    assert len(parts) == 2 and times[0] is not None and times[1] is None
    assert len(times[0]) == len(parts[0])


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("arrived_t"), "'arrived_t' is missing"),
        (lambda d: d.update(happened_t=-1.0), "'happened_t' must be a finite time >= 0"),
        (lambda d: d.update(arrived_t="soon"), "'arrived_t' must be a finite time >= 0"),
        (lambda d: d.update(happened_t=d["arrived_t"] + 1.0), "is after arrived_t"),
    ],
)
def test_broken_input_times_are_refused_with_the_line(tmp_path, change, message):
    run, _ = _timed_run()
    path = tmp_path / "rec.jsonl"
    run.write_recording(path)
    lines = path.read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if '"key_' in line)
    data = json.loads(lines[number])
    change(data)
    lines[number] = json.dumps(data)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=rf"rec.jsonl:{number + 1}: .*{message}"):
        read_recording_segments(path)


def test_a_version_2_recording_may_not_carry_input_times(tmp_path):
    run, _ = _timed_run()
    path = tmp_path / "rec.jsonl"
    run.write_recording(path)
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace('"version": 3', '"version": 2')
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"rec.jsonl:\d+: key_\w+ has unknown field 'arrived_t'"):
        read_recording_segments(path)
