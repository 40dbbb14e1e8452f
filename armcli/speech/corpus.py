"""The speech test corpus: grip commands, other words and noise, spoken by synthetic voices.

Every clip is made from a seed, so the corpus is the same on every machine with the same espeak-ng, flite,
Kokoro and piper. Voices are split in two halves: ``tune`` (used to choose the recogniser's settings) and
``held`` (never used for tuning). The held-out half also has other words that the tuning half never says.
Training (:mod:`armcli.speech.training`) uses none of the corpus's held-out voices, nor its natural voices.

Each clip is 0.4 s of quiet, the speech (its level drawn at random), 0.8 s of quiet, and white noise over all
of it at the clip's signal-to-noise ratio (60 dB for "clean").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armcli.speech.audio import SAMPLE_RATE_HZ
from armcli.speech.recognizer import COMMAND_PHRASES
from armcli.speech.synth import Voice, available, place_speech, synthesize

OTHER_WORDS = (
    "stop",
    "kick",
    "shop",
    "hello robot",
    "top",
    "chop",
    "lick",
    "tick",
    "rock",
    "block",
    "trip",
    "quick",
    "pink",
    "drip",
    "crop",
    "go",
    "left",
    "right",
    "move it",
    "grab it",
    "okay",
    "wait",
    "yes",
    "no",
)
#: Only in the held-out half.
HELD_OUT_WORDS = ("sick", "click", "stock", "prop", "pickle", "hello", "open it", "lock")
ESPEAK_VOICES = ("en-us", "en-us+m3", "en-us+f2", "en-us+m7", "en-us+f4", "en-gb-x-rp", "en-us+klatt", "en-us-nyc+m2")
FLITE_VOICES = ("kal16", "awb", "rms", "slt")
#: Natural voices, (engine, voice, half): each its own speaker, none of them heard by training. Held out:
#: two of Kokoro's Japanese-package styles, piper's joe, and the first (alphabetically) of Kokoro's American
#: and British, female and male English speakers; tuning: a third Japanese-package style and the second
#: American female and male (so that the tuning half, too, measures voices training never heard). Training
#: blends none of them. (New voices go at the end: each voice's clips come from its place in this list.)
NATURAL_VOICES = (
    ("kokoro", "jf_gongitsune", "tune"),
    ("kokoro", "jf_tebukuro", "held"),
    ("kokoro", "jm_kumo", "held"),
    ("piper", "joe", "held"),
    ("kokoro", "af_aoede", "tune"),
    ("kokoro", "am_echo", "tune"),
    ("kokoro", "af_alloy", "held"),
    ("kokoro", "am_adam", "held"),
    ("kokoro", "bf_alice", "held"),
    ("kokoro", "bm_daniel", "held"),
)
NATURAL_ENGINES = ("kokoro", "piper")
NOISES = ("white", "pink", "brown", "hum", "bursts")
NOISE_LEVELS = (100.0, 1000.0, 3000.0, 10000.0)  # rms, int16 units (speech peaks at 4000-20000)
SNRS_DB = (None, 30.0, 20.0, 12.0)


@dataclass(frozen=True)
class Clip:
    """One corpus clip: what it says and how it was made. ``label`` is the command it means, or ``""``."""

    name: str
    half: str
    kind: str  # "command", "other" or "noise"
    text: str
    label: str
    engine: str
    voice: str
    rate: float
    pitch: int
    warp: float  # vocal-tract scale: the audio is resampled as if recorded at rate * warp
    snr_db: float | None
    seed: int
    noise_rms: float = 0.0  # a noise clip's level (int16 units)


def corpus_voices(engines) -> list[tuple[str, str, str, np.random.Generator]]:
    """(engine, voice, half, its clips' random stream) of every corpus voice whose engine is in ``engines``."""
    voices = []
    for engine, names in (("espeak", ESPEAK_VOICES), ("flite", FLITE_VOICES)):
        if engine in engines:
            for index, voice in enumerate(names):
                half = "tune" if index % 2 == 0 else "held"
                voices.append((engine, voice, half, np.random.default_rng([index, len(engine)])))
    for index, (engine, voice, half) in enumerate(NATURAL_VOICES):
        if engine in engines:
            voices.append((engine, voice, half, np.random.default_rng([index, len(engine), 2026])))
    return voices


def spoken_clip(name: str, half: str, text: str, label: str, engine: str, voice: str, rng) -> Clip:
    """A clip of ``text`` said by a corpus voice, its delivery drawn from ``rng`` as every corpus clip's is:
    the rate (natural voices keep their own pitch and speak within 20% of their own pace, synthetic ones
    within 25%), the pitch, the vocal-tract warp, the noise, and the seed of its audio."""
    natural = engine in NATURAL_ENGINES
    rate = float(rng.uniform(0.8, 1.2) if natural else rng.uniform(0.75, 1.25))
    pitch = int(rng.integers(20, 80))
    warp, snr = float(rng.uniform(0.9, 1.1)), SNRS_DB[int(rng.integers(len(SNRS_DB)))]
    kind = "command" if label else "other"
    seed = int(rng.integers(2**31))
    return Clip(name, half, kind, text, label, engine, voice, round(rate, 3), pitch, round(warp, 3), snr, seed)


def corpus_clips(engines=("espeak", "flite")) -> list[Clip]:
    """The corpus's clips, in a fixed order (without their audio)."""
    clips = []
    for engine, voice, half, rng in corpus_voices(engines):
        words = OTHER_WORDS + (HELD_OUT_WORDS if half == "held" else ())
        takes = 4 if engine == "flite" else 3  # each voice says everything several times, differently
        for take in range(takes):
            for text in list(COMMAND_PHRASES) + list(words):
                name = f"{engine}-{voice}-{take}-{text.replace(' ', '_')}"
                clips.append(spoken_clip(name, half, text, COMMAND_PHRASES.get(text, ""), engine, voice, rng))
        for noise in NOISES:
            for level in NOISE_LEVELS:
                clips.append(
                    Clip(
                        f"{engine}-{voice}-noise-{noise}-{int(level)}",
                        half,
                        "noise",
                        noise,
                        "",
                        engine,
                        voice,
                        0.0,
                        0,
                        1.0,
                        None,
                        int(rng.integers(2**31)),
                        level,
                    )
                )
    return clips


def engines_available() -> tuple:
    """The synthesisers installed here (espeak-ng, flite, and the natural voices' Kokoro and piper)."""
    return tuple(e for e in ("espeak", "flite", *NATURAL_ENGINES) if available(e))


def clip_audio(clip: Clip) -> np.ndarray:
    """Make the clip's 16 kHz int16 audio."""
    rng = np.random.default_rng(clip.seed)
    if clip.kind == "noise":
        return noise(clip.text, clip.noise_rms, rng)
    speech = synthesize(clip.text, Voice(clip.engine, clip.voice, clip.rate, clip.pitch)).astype(np.float64)
    return place_speech(speech, clip.warp, clip.snr_db, rng)


def noise(kind: str, rms: float, rng: np.random.Generator, seconds: float = 2.0) -> np.ndarray:
    """Two seconds of noise with no speech: white, pink (1/f), brown (1/f^2), mains hum or bursts."""
    n = int(seconds * SAMPLE_RATE_HZ)
    white = rng.standard_normal(n)
    t = np.arange(n) / SAMPLE_RATE_HZ
    if kind == "white":
        sound = white
    elif kind == "pink":
        spectrum = np.fft.rfft(white) / np.sqrt(np.arange(1, n // 2 + 2))
        sound = np.fft.irfft(spectrum, n)
    elif kind == "brown":
        sound = np.cumsum(white)
        sound -= np.linspace(sound[0], sound[-1], n)
    elif kind == "hum":
        sound = np.sin(2 * np.pi * 60 * t) + 0.5 * np.sin(2 * np.pi * 120 * t) + 0.1 * white
    elif kind == "bursts":
        sound = white * (np.sin(2 * np.pi * 3 * t) > 0.7)
    else:
        raise ValueError(f"unknown noise {kind!r}; choose one of: {', '.join(NOISES)}")
    sound *= rms / np.sqrt(np.mean(sound**2))
    return np.clip(np.round(sound), -32768, 32767).astype(np.int16)
