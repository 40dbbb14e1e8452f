"""Training the verifier: nothing of the corpus's held-out half is used; a small run makes a usable file."""

from __future__ import annotations

import importlib.util
import shutil

import numpy as np
import pytest

from armcli.speech import corpus as speech_corpus
from armcli.speech import training as speech_training
from armcli.speech.verifier import CLASSES, read_weights

TRAINING_INSTALLED = (
    all(importlib.util.find_spec(m) for m in ("pocketsphinx", "onnxruntime", "livekit", "sklearn"))
    and shutil.which("espeak-ng")
    and shutil.which("flite")
)


def test_the_held_out_voices_are_the_corpus_held_out_half():
    variants, languages, flite = speech_training.held_out_voices()
    assert variants == {"m3", "m7", "m2"}
    assert languages == {"en-gb-x-rp", "en-us-nyc"}  # en-us is also a tuning voice's accent
    assert flite == {"awb", "slt"}
    held = {(c.engine, c.voice) for c in speech_corpus.corpus_clips() if c.half == "held"}
    assert {v for e, v in held if e == "flite"} == flite


def test_training_draws_no_held_out_voice():
    languages, variants, flite = speech_training.training_voices(["m1", "m2", "m3", "f4", "klatt", "m7", "Andy"])
    assert variants == ["m1", "f4", "klatt", "Andy"]
    assert "en-gb-x-rp" not in languages and "en-us-nyc" not in languages and "en-us" in languages
    assert flite == ["kal", "kal16", "rms"]
    held = {c.voice for c in speech_corpus.corpus_clips() if c.half == "held"}
    voices = {f"{lang}+{v}" for lang in languages for v in variants} | set(flite)
    assert not voices & held


def test_training_says_no_held_out_word_and_nothing_that_starts_a_command():
    words = [
        "sick",
        "sicks",
        "clicked",
        "lock",
        "locking",
        "pickle",
        "pickup",
        "dropout",
        "stockpile",
        "tock",
        "hello",
        "kick",
        "opener",
    ]
    others = speech_training.other_words(words, ["kick", "prop", "tick"], seed=0)
    assert "tock" in others and "kick" in others and "tick" in others and "stockpile" in others
    for banned in (
        "sick",
        "sicks",
        "clicked",
        "lock",
        "locking",
        "pickle",
        "pickup",
        "dropout",
        "prop",
        "hello",
        "opener",
        "open it",
    ):
        assert banned not in others
    assert set(speech_corpus.OTHER_WORDS) - {"hello robot"} <= set(others) and "move it" in others
    assert not {w for t in others for w in t.split()} & {
        "sick",
        "click",
        "stock",
        "prop",
        "pickle",
        "hello",
        "open",
        "lock",
    }


def test_training_clips_are_seeded_and_mixed():
    voices = (["en-us", "en"], ["m1", "f4"], ["kal", "rms"])
    clips = speech_training.training_clips(2000, 5, voices, ["stop", "go"], ["kick"])
    assert clips == speech_training.training_clips(2000, 5, voices, ["stop", "go"], ["kick"])
    assert clips != speech_training.training_clips(2000, 6, voices, ["stop", "go"], ["kick"])
    labels = np.bincount([c.label for c in clips], minlength=3) / len(clips)
    assert labels[1] == pytest.approx(0.15, abs=0.03) and labels[2] == pytest.approx(0.15, abs=0.03)
    assert sum(c.text == "" for c in clips) / len(clips) == pytest.approx(0.05, abs=0.015)
    assert sum(c.engine == "flite" for c in clips) / len(clips) == pytest.approx(0.4, abs=0.04)
    assert all(CLASSES[c.label] == speech_corpus.COMMAND_PHRASES.get(c.text, "") for c in clips)


def test_colouring_tilts_and_boosts_the_spectrum():
    x = np.random.default_rng(0).normal(size=16000)
    y = speech_training.colour(x, 3.0, ((1000.0, 6.0),))
    power = lambda s, lo, hi: np.mean(np.abs(np.fft.rfft(s))[lo:hi] ** 2)  # 1 Hz bins
    gain = lambda lo, hi: 10 * np.log10(power(y, lo, hi) / power(x, lo, hi))
    # Relative to 1 kHz (+6 dB resonance): 250 Hz is two octaves down the +3 dB/octave tilt, 4 kHz two up.
    assert gain(200, 300) - gain(900, 1100) == pytest.approx(-12, abs=0.5)
    assert gain(3800, 4200) - gain(900, 1100) == pytest.approx(0, abs=0.5)
    assert np.abs(y).max() == pytest.approx(np.abs(x).max())
    assert not np.any(speech_training.colour(np.zeros(100), 3.0, ()))


def test_training_slices_are_moved_at_most_three_embeddings_and_keep_their_labels():
    windows = np.arange(4 * 21 * 96, dtype=np.float32).reshape(4, 21, 96)
    labels = np.array([0, 1, 2, 1])
    flat, sliced_labels = speech_training.moved_slices(windows, labels, seed=5)
    assert flat.shape == (12, 1056) and list(sliced_labels) == [0, 0, 0, 1, 1, 1, 2, 2, 2, 1, 1, 1]
    # Each row's first value tells which embedding its slice starts at.
    starts = (flat[:, 0] % (21 * 96)) // 96
    assert set(starts) <= set(range(5 - 3, 5 + 4)) and len(set(starts)) > 1
    assert np.array_equal(flat[0].reshape(11, 96), windows[0, int(starts[0]) : int(starts[0]) + 11])
    again, _ = speech_training.moved_slices(windows, labels, seed=5)
    assert np.array_equal(flat, again)


def test_bad_arguments_are_one_line(capsys):
    assert speech_training.main(["/tmp/never-written.npz", "--clips", "0"]) == 2
    assert capsys.readouterr().err.strip() == "Error: --clips, --workers and --natural-repeat must be >= 1"
    assert speech_training.main(["/tmp/never-written.npz", "--natural-repeat", "0"]) == 2
    assert "--natural-repeat must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(not TRAINING_INSTALLED, reason="needs espeak-ng, flite, the speech extra and scikit-learn")
def test_a_small_training_run_writes_a_usable_verifier(tmp_path, capsys):
    out = tmp_path / "verifier.npz"
    assert speech_training.main([str(out), "--clips", "120", "--workers", "1", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "120 clips (seed 3) ->" in printed and f"wrote {out}" in printed
    weights = read_weights(out)
    assert "120 clips seed 3 flite 0.4" in weights.description
    p = weights.probabilities(np.zeros((2, 11, 96)))
    assert p.shape == (2, 3) and np.allclose(p.sum(axis=1), 1)
