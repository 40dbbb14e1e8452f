"""Speech enrollment: the output layer's adaptation (pure), the station's enrollment screen fed a spoken
stream, and ``armcli speech STUDY`` on a study whose session filed an enrollment."""

from __future__ import annotations

import json
import queue
import shutil
import threading
import time

import numpy as np
import pytest

from armcli.speech.enrollment import ENROLLMENT_PROMPTS, adapt_weights, hidden_features, label_of
from armcli.speech.verifier import EMBEDDING_SHAPE, judge_window, read_weights

SPEECH_INSTALLED = all(__import__("importlib").util.find_spec(m) for m in ("pocketsphinx", "onnxruntime", "livekit"))
needs_voice = pytest.mark.skipif(
    not SPEECH_INSTALLED or shutil.which("espeak-ng") is None,
    reason="the speech extra or espeak-ng is not installed",
)


def speaker_windows(rng: np.random.Generator, words, shift: np.ndarray) -> list[np.ndarray]:
    """Embedding windows (21, 96) of one made-up speaker saying ``words``: the shipped weights' input mean,
    moved by ``shift`` (the voice) and by a pattern of each word's class (what the words sound like), with
    noise."""
    weights = read_weights()
    centre = weights.mean.reshape(EMBEDDING_SHAPE)
    base = np.concatenate([centre[:5], centre, centre[:5]])  # 21 embeddings
    patterns = {label: np.random.default_rng(i).normal(0, 1.5, (1, 96)) for i, label in enumerate(("", "pick", "drop"))}
    return [base + shift + patterns[label_of(w)] + rng.normal(0, 0.2, base.shape) for w in words]


def test_the_adaptation_moves_toward_the_speakers_confirmed_words_and_no_further_than_its_pull():
    rng = np.random.default_rng(5)
    weights = read_weights()
    shift = rng.normal(0, 1.0, (1, 96))
    windows = speaker_windows(rng, ENROLLMENT_PROMPTS, shift)
    examples = [(w, label_of(word)) for w, word in zip(windows, ENROLLMENT_PROMPTS)]
    index = {"": 0, "pick": 1, "drop": 2}

    def right(fitted) -> float:  # the mean probability of each example's own class
        return float(np.mean([judge_window(fitted, w)[index[label]] for w, label in examples]))

    adapted = adapt_weights(weights, examples)
    assert right(adapted) > right(weights) + 0.05
    assert np.array_equal(adapted.hidden_w, weights.hidden_w) and np.array_equal(adapted.mean, weights.mean)
    loose, tight = adapt_weights(weights, examples, 0.1), adapt_weights(weights, examples, 1000.0)
    assert right(loose) > right(adapted) > right(tight)
    assert np.abs(tight.out_w - weights.out_w).max() < np.abs(adapted.out_w - weights.out_w).max()
    # The check can fail: the same commands with their words swapped are taken for each other.
    swap = {"pick": "drop", "drop": "pick"}
    swapped = [(w, swap.get(label, label)) for w, label in examples]

    def right_over_wrong(fitted) -> float:
        p = [judge_window(fitted, w) for w, label in examples if label]
        return float(
            np.mean(
                [q[index[label]] - q[index[swap[label]]] for q, (_, label) in zip(p, [e for e in examples if e[1]])]
            )
        )

    loosely = 0.01  # fitted closely to the nine, so that the direction the labels pull in shows
    assert (
        right_over_wrong(adapt_weights(weights, swapped, loosely))
        < 0
        < right_over_wrong(adapt_weights(weights, examples, loosely))
    )
    assert adapt_weights(weights, []) is weights
    with pytest.raises(ValueError, match="strength"):
        adapt_weights(weights, examples, 0.0)


def test_hidden_features_are_the_perceptrons_own():
    """The adaptation's features give the shipped probabilities back through the shipped output layer."""
    rng = np.random.default_rng(1)
    weights = read_weights()
    slices = np.stack([w[5:16] for w in speaker_windows(rng, ENROLLMENT_PROMPTS[:4], np.zeros((1, 96)))])
    logits = hidden_features(weights, slices) @ weights.out_w + weights.out_b
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    assert np.allclose(p / p.sum(axis=1, keepdims=True), weights.probabilities(slices))


def spoken_stream(words, gap_s: float = 1.6):
    """espeak-ng saying ``words`` one after another, each after ``gap_s`` of quiet: 16 kHz int16."""
    from armcli.speech.audio import SAMPLE_RATE_HZ
    from armcli.speech.synth import Voice, synthesize

    quiet = np.zeros(int(gap_s * SAMPLE_RATE_HZ), np.int16)
    parts = [quiet]
    for word in words:
        parts += [synthesize(word, Voice("espeak", "en-us")).astype(np.int16), quiet]
    return np.concatenate(parts)


def audio_message(samples: np.ndarray) -> dict:
    return {"type": "audio", "page_ms": 0.0, "pcm": samples.tobytes()}


@needs_voice
def test_the_enrollment_screen_keeps_each_confirmed_prompt_and_adapts_the_recogniser():
    """A participant says each prompt and confirms it; the second prompt is said wrong first ("stop"),
    taken back with Backspace and said again. The enrollment keeps the nine confirmed utterances, the audio
    of the whole screen, and the block's recogniser is the adapted one."""
    from armcli.station.server import Station

    station = Station(microphone=True, enroll=True)
    sent: list = []
    station.send = sent.append
    station.connected.set()

    def said(kind) -> int:
        return sum(m["type"] == kind for m in sent)

    def participant() -> None:
        station.inbox.put((0.0, {"type": "space"}))
        for n, word in enumerate(ENROLLMENT_PROMPTS):
            takes = ["stop", word] if n == 1 else [word]
            for take_index, take in enumerate(takes):
                heard_before = said("heard_you")
                audio = spoken_stream([take])
                for start in range(0, len(audio), 1024):
                    station.inbox.put((0.0, audio_message(audio[start : start + 1024])))
                while said("heard_you") == heard_before:
                    time.sleep(0.005)
                last = take_index == len(takes) - 1
                station.inbox.put((0.0, {"type": "space"} if last else {"type": "keydown", "key": "Backspace"}))

    threading.Thread(target=participant, daemon=True).start()
    enrollment = station.enroll_speech()
    assert [p["say"] for p in enrollment.prompts] == list(ENROLLMENT_PROMPTS)
    assert len(enrollment.samples) == 9 and all(p["end_s"] > p["start_s"] for p in enrollment.prompts)
    starts = [p["start_s"] for p in enrollment.prompts]
    assert starts == sorted(starts) and starts[1] > 2 * 1.6  # the second prompt's is the second take's
    assert len(enrollment.audio) > 10 * 16000 and sent[-1]["type"] == "enrollment_done"
    station.enrollment = enrollment
    stream = station._listener()
    adapted = stream._recognizer._verifier.weights
    assert not np.array_equal(adapted.out_w, read_weights().out_w)
    with pytest.raises(queue.Empty):
        station.inbox.get_nowait()  # every message was read


@needs_voice
def test_armcli_speech_measures_the_studys_enrollments(tmp_path, capsys):
    """A study session filed with its enrollment: ``armcli speech STUDY`` finds each confirmed utterance again
    in the filed audio and judges it, shipped and adapted; a study with none, or a missing file, says so."""
    from armcli.cli.app import invoke
    from armcli.speech.enrollment import Enrollment
    from armcli.speech.recognizer import cut_utterances
    from armcli.study.build import run_plan
    from armcli.study.record import LiveRun, record_participant
    from armcli.study.template import init_study

    folder = tmp_path / "lab"
    init_study(folder, interfaces=["depth"], tasks=[1], trials=1, participants=2, simulated=False)
    audio = spoken_stream(ENROLLMENT_PROMPTS)
    utterances = cut_utterances(audio, chunk_s=1024 / 16000)
    assert len(utterances) == 9
    prompts = [{"say": w, "start_s": u.start_s, "end_s": u.end_s} for w, u in zip(ENROLLMENT_PROMPTS, utterances)]
    enrollment = Enrollment(audio, prompts, [u.samples for u in utterances])

    class Idle:  # a participant who does nothing: every trial times out
        def wants_observation(self, t):
            return False

        def events_until(self, t, observation=None):
            return []

    def live(plan, practice: bool) -> LiveRun:
        return LiveRun(run_plan(plan, live=Idle()), lost=False, interrupted=False, enrollment=enrollment)

    capsys.readouterr()
    assert invoke(["speech", str(folder)]) == 2
    assert "no session has a speech enrollment" in capsys.readouterr().err
    record_participant(folder, "P01", live=live)
    session = next((folder / "sessions" / "P01").iterdir())
    assert (session / "enrollment-1.wav").is_file()
    meta = json.loads((session / "session.json").read_text())
    assert meta["segments"][-1]["speech_enrollment"]["prompts"] == prompts
    capsys.readouterr()
    assert invoke(["speech", str(folder), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert (row["commands"], row["other_words"], row["not_found"]) == (6, 3, 0)
    assert row["shipped_right"] >= 5 and row["shipped_false"] <= 1  # espeak-ng's en-us: a voice it knows
    assert invoke(["speech", str(folder)]) == 0
    table = capsys.readouterr().out
    assert "P01" in table and table.count("/6") == 4
    (session / "enrollment-1.wav").unlink()
    assert invoke(["speech", str(folder)]) == 2
    assert "enrollment-1.wav: the enrollment audio named in" in capsys.readouterr().err
