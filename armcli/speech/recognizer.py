"""Spoken grip commands from audio, with pocketsphinx (the only module that imports it).

The recogniser listens the way a live microphone would deliver sound: 16 kHz mono 16-bit samples in
chunks of any size. pocketsphinx's endpointer cuts the stream into utterances; when one ends, the whole
utterance, with 0.4 s of the quiet before it, goes to the command verifier (:mod:`armcli.speech.verifier`:
speech embeddings and a perceptron trained on synthetic voices), which gives the probabilities of "pick",
"drop" and anything else; a command is accepted when its probability reaches ``min_confidence`` (0.8) and
beats "anything else". Its figures are in docs/speech-and-gestures.md.

On request (``transcribe=True``, ``armcli speech --transcript``) pocketsphinx also decodes each utterance
with a grammar of the command phrases (``pick``, ``pick it up``, ``drop``, ``drop it``) and of their
competitors (every dictionary word one phone away from ``pick`` or ``drop``: ``kick``, ``tick``, ``pink``,
``crop``, ...), which says what it heard, for whoever reads the transcript. The verdict never reads it, and
the decode takes about 40% of the time, so it is off by default.

The command is known when the endpointer closes the utterance, so its latency (end of speech to command)
is the endpointer's trailing window, measured in stream time; the recogniser runs more than 30 times faster
than real time on one core (about 28 times with the transcript).

Install with the ``speech`` extra (``pip install 'armcli[speech]'``); the core install does not need it.
"""

from __future__ import annotations

import collections
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armcli.errors import SpeechError
from armcli.speech.audio import SAMPLE_RATE_HZ

#: Spoken phrases and the grip command each one means.
COMMAND_PHRASES = {"pick": "pick", "pick it up": "pick", "drop": "drop", "drop it": "drop"}
COMMAND_WORDS = ("pick", "drop")
INSTALL_HINT = "speech recognition needs pocketsphinx: pip install 'armcli[speech]'"


@dataclass(frozen=True)
class SpeechSettings:
    """How the recogniser cuts and judges utterances.

    Attributes
    ----------
    min_confidence : float
        0-1: the verifier's probability of a command must reach this (and beat "anything else"). 0.8 has
        the most commands with at most 2% false ones on the tuning half of the speech corpus (see
        ``benchmarks/bench_speech.py``).
    endpoint_window_s : float
        Length of the endpointer's voice-activity window, s; speech ends when the window is mostly silent.
    endpoint_ratio : float
        Fraction of the window that must be speech (or silence) to switch state; 0.9 misses a short "pick"
        in noise.
    vad_mode : int
        Voice-activity detector aggressiveness, 0-3 (3 lets the least noise through).
    silence_prob : float
        0-1: the grammar decoder's probability of a silence between words (pocketsphinx's ``silprob``,
        0.005 by default); 0.1 lets a pause or a stop's closure be silence rather than a word.
    """

    min_confidence: float = 0.8
    endpoint_window_s: float = 0.3
    endpoint_ratio: float = 0.5
    vad_mode: int = 3
    silence_prob: float = 0.1

    def __post_init__(self):
        if self.vad_mode not in (0, 1, 2, 3):
            raise SpeechError(f"speech setting vad_mode must be 0, 1, 2 or 3, got {self.vad_mode!r}")
        for name in ("endpoint_window_s", "endpoint_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SpeechError(f"speech setting {name} must be a finite number > 0, got {value!r}")
        if self.endpoint_ratio >= 1:
            raise SpeechError(f"speech setting endpoint_ratio must be < 1, got {self.endpoint_ratio}")
        for name in ("min_confidence", "silence_prob"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 <= value <= 1):
                raise SpeechError(f"speech setting {name} must be within 0-1, got {value!r}")

    def accepts(self, command_prob: float, other_prob: float) -> bool:
        """Whether an utterance whose likelier command has probability ``command_prob`` (and "anything
        else" ``other_prob``) is that command."""
        return command_prob >= self.min_confidence and command_prob > other_prob


@dataclass(frozen=True)
class Heard:
    """One utterance as the recogniser judged it. Times are seconds from the start of the stream.

    Attributes
    ----------
    command : str
        ``pick`` or ``drop``; ``""`` when the utterance was rejected.
    candidate : str
        The likelier of the two commands by the verifier (what ``command`` would be if accepted).
    confidence : float
        0-1: the verifier's probability of ``candidate``.
    other_prob : float
        0-1: the verifier's probability that the utterance is no command.
    grammar_text : str or None
        What pocketsphinx's grammar heard: a command phrase (or the start of one), a competitor word, or
        nothing (``""``); ``None`` when the recogniser does not transcribe.
    grammar_score : float or None
        0-1: the grammar search's normalised path score; ``None`` when the recogniser does not transcribe.
    start_s, end_s : float
        Speech start and end as the endpointer placed them.
    known_s : float
        When the verdict was available: the end of the chunk in which the endpointer closed the utterance.
    """

    command: str
    candidate: str
    confidence: float
    other_prob: float
    grammar_text: str | None
    grammar_score: float | None
    start_s: float
    end_s: float
    known_s: float

    @property
    def latency_s(self) -> float:
        """End of speech to the verdict, s."""
        return self.known_s - self.end_s


def command_word(grammar_text: str | None) -> str:
    """The command the grammar's text names (its first word, which may start a phrase cut short: "pick
    it"), or ``""`` when a competitor won, nothing was heard or nothing was transcribed."""
    first = grammar_text.split()[0] if grammar_text else ""
    return first if first in COMMAND_WORDS else ""


def _pocketsphinx():
    try:
        import pocketsphinx
    except ImportError:
        raise SpeechError(INSTALL_HINT) from None
    return pocketsphinx


def _one_phone_apart(a: tuple, b: tuple) -> bool:
    """Whether one substitution, insertion or deletion turns phone sequence ``a`` into ``b``."""
    if len(a) == len(b):
        return sum(x != y for x, y in zip(a, b)) == 1
    if abs(len(a) - len(b)) != 1:
        return False
    short, long = (a, b) if len(a) < len(b) else (b, a)
    i = next((k for k, (x, y) in enumerate(zip(short, long)) if x != y), len(short))
    return short[i:] == long[i + 1 :]


def competitor_words(dictionary: str | os.PathLike) -> list[str]:
    """Dictionary words one phone (substituted, added or dropped) away from a command word, sorted.

    A command followed by one more phone (``picht``, ``picky``, ``dropper``, the inflections ``picks`` and
    ``dropped``) is not a competitor: a command's release burst fits it too well, and clean commands are lost.
    Rare words and names stay: they soak up near misses that common words do not.
    """
    pronunciations: dict[str, list[tuple]] = {}
    for line in Path(dictionary).read_text(encoding="utf-8").splitlines():
        word, *phones = line.split()
        pronunciations.setdefault(word.split("(")[0], []).append(tuple(phones))
    commands = [p for word in COMMAND_WORDS for p in pronunciations[word]]
    return sorted(
        word
        for word, prons in pronunciations.items()
        if word.isalpha()
        and len(word) > 1
        and word not in COMMAND_WORDS
        and any(_one_phone_apart(p, c) and p[: len(c)] != c for p in prons for c in commands)
    )


def dictionary_path() -> Path:
    """pocketsphinx's US-English pronunciation dictionary."""
    return Path(_pocketsphinx().get_model_path()) / "en-us" / "cmudict-en-us.dict"


def grip_grammar(competitors: list[str]) -> str:
    """The JSGF grammar: a command phrase, or one competitor word."""
    return (
        "#JSGF V1.0;\ngrammar grip;\npublic <utterance> = <command> | <other>;\n"
        "<command> = pick [it up] | drop [it];\n"
        f"<other> = {' | '.join(competitors)};\n"
    )


@dataclass(frozen=True)
class Utterance:
    """Audio the endpointer cut from a stream: the speech with the quiet before it.

    Attributes
    ----------
    samples : numpy.ndarray, shape (n,), int16
    start_s, end_s, known_s : float
        As in :class:`Heard`.
    """

    samples: np.ndarray
    start_s: float
    end_s: float
    known_s: float


class UtteranceCutter:
    """pocketsphinx's endpointer over a stream of chunks: each ``feed`` returns the utterances that ended.

    Parameters
    ----------
    settings : SpeechSettings, optional
    """

    #: Audio kept from before the endpointer's speech start, s: the judges need quiet before the speech.
    LEAD_IN_S = 0.4

    def __init__(self, settings: SpeechSettings | None = None):
        settings = settings or SpeechSettings()
        self._endpointer = _pocketsphinx().Endpointer(
            window=settings.endpoint_window_s,
            ratio=settings.endpoint_ratio,
            vad_mode=settings.vad_mode,
            sample_rate=SAMPLE_RATE_HZ,
        )
        self._frame = self._endpointer.frame_bytes // 2
        self._pending = np.zeros(0, np.int16)
        self._samples_in = 0
        self._open = False
        self._start_s = 0.0
        self._recent: collections.deque = collections.deque(
            maxlen=max(1, int(self.LEAD_IN_S * SAMPLE_RATE_HZ / self._frame))
        )
        self._utterance: list[bytes] = []

    @property
    def frame_s(self) -> float:
        """The endpointer's frame, s: a verdict comes at the end of the chunk that completes a frame."""
        return self._frame / SAMPLE_RATE_HZ

    def feed(self, chunk: np.ndarray) -> list[Utterance]:
        """Take the next chunk of int16 samples; returns the utterances that ended in it."""
        chunk = np.asarray(chunk)
        if chunk.dtype != np.int16:
            raise SpeechError(f"audio chunks must be int16 samples, got {chunk.dtype}")
        self._samples_in += len(chunk)
        self._pending = np.concatenate([self._pending, chunk.ravel()])
        ended = []
        while len(self._pending) >= self._frame:
            frame, self._pending = self._pending[: self._frame].tobytes(), self._pending[self._frame :]
            utterance = self._step(frame)
            if utterance is not None:
                ended.append(utterance)
        return ended

    def close(self) -> list[Utterance]:
        """End of the stream: close an utterance still open (it is known now)."""
        tail = self._pending.tobytes()
        self._pending = np.zeros(0, np.int16)
        if not self._open:
            return []
        if tail:  # (end_stream fails on an empty frame)
            self._endpointer.end_stream(tail)
            self._utterance.append(tail)
            return [self._cut(self._endpointer.speech_end)]
        return [self._cut(self._now_s())]

    def _now_s(self) -> float:
        return self._samples_in / SAMPLE_RATE_HZ

    def _step(self, frame: bytes) -> Utterance | None:
        endpointer = self._endpointer
        was_open = self._open
        speech = endpointer.process(frame)
        if not was_open:
            if speech is None:
                self._recent.append(frame)
                return None
            self._open = True
            self._start_s = endpointer.speech_start
            self._utterance = list(self._recent)
            self._recent.clear()
        self._utterance.append(frame)
        if not endpointer.in_speech:
            return self._cut(endpointer.speech_end)
        return None

    def _cut(self, end_s: float) -> Utterance:
        samples = np.frombuffer(b"".join(self._utterance), np.int16)
        self._utterance = []
        self._open = False
        return Utterance(samples, float(self._start_s), float(end_s), self._now_s())


def cut_utterances(
    samples: np.ndarray, settings: SpeechSettings | None = None, chunk_s: float = 0.02
) -> list[Utterance]:
    """The utterances in a whole recording, streamed in ``chunk_s`` chunks.

    Parameters
    ----------
    samples : numpy.ndarray, shape (n,), int16
        16 kHz mono audio.
    """
    cutter = UtteranceCutter(settings)
    step = max(1, int(round(chunk_s * SAMPLE_RATE_HZ)))
    cut = []
    for start in range(0, len(samples), step):
        cut += cutter.feed(samples[start : start + step])
    return cut + cutter.close()


def likelier_command(probabilities) -> tuple[str, float, float]:
    """(the likelier command, its probability, P(other)) from the verifier's P(other), P(pick), P(drop)."""
    other, pick, drop = (float(p) for p in probabilities)
    candidate, confidence = ("pick", pick) if pick >= drop else ("drop", drop)
    return candidate, confidence, other


class Recognizer:
    """The verifier (and the grammar search, when transcribing), built once and reused for every stream.

    Parameters
    ----------
    settings : SpeechSettings, optional
    verifier : armcli.speech.verifier.CommandVerifier, optional
        Default: the shipped one.
    transcribe : bool
        Also decode every utterance with the grammar and report what it heard (``Heard.grammar_text``);
        the verdicts are the same either way.
    """

    def __init__(self, settings: SpeechSettings | None = None, verifier=None, transcribe: bool = False):
        from armcli.errors import VerifierError
        from armcli.speech.verifier import CommandVerifier

        ps = _pocketsphinx()
        self.settings = settings or SpeechSettings()
        try:
            self._verifier = verifier or CommandVerifier()
        except VerifierError as exc:
            raise SpeechError(str(exc)) from None
        self._grammar = None
        if transcribe:
            self._grammar = ps.Decoder(lm=None, jsgf=None, loglevel="FATAL", silprob=self.settings.silence_prob)
            self._grammar.add_jsgf_string("grip", grip_grammar(competitor_words(dictionary_path())))
            self._grammar.activate_search("grip")
            # The front end keeps state between utterances (a decoder's first utterance comes out
            # differently); every stream starts from the same state, so the same audio gives the same text.
            self._initial_cmn = self._grammar.get_cmn(False)

    def stream(self) -> SpeechStream:
        """A new stream that takes chunks of 16 kHz int16 samples."""
        self._reset()
        return SpeechStream(self)

    def recognize(self, samples: np.ndarray, chunk_s: float = 0.02) -> list[Heard]:
        """Recognise a whole recording streamed in ``chunk_s`` chunks, as a microphone would deliver it.

        Parameters
        ----------
        samples : numpy.ndarray, shape (n,), int16
            16 kHz mono audio.
        """
        self._reset()
        return [self.judge(u) for u in cut_utterances(samples, self.settings, chunk_s)]

    def _reset(self) -> None:
        if self._grammar is not None:
            self._grammar.reinit_feat()
            self._grammar.set_cmn(self._initial_cmn)

    def judge(self, utterance: Utterance) -> Heard:
        """The verdict on one utterance."""
        text, score = self._transcript(utterance) if self._grammar is not None else (None, None)
        candidate, confidence, other = likelier_command(self._verifier(utterance.samples))
        accepted = self.settings.accepts(confidence, other)
        return Heard(
            command=candidate if accepted else "",
            candidate=candidate,
            confidence=confidence,
            other_prob=other,
            grammar_text=text,
            grammar_score=score,
            start_s=utterance.start_s,
            end_s=utterance.end_s,
            known_s=utterance.known_s,
        )

    def _transcript(self, utterance: Utterance) -> tuple[str, float]:
        """What the grammar heard in the utterance, and its score."""
        # The grammar decodes the whole utterance at once so that cepstral mean normalisation is estimated
        # on it (batch CMN): with live CMN the first words of a stream are judged against the model's
        # initial mean, and half of the commands are lost.
        grammar = self._grammar
        grammar.start_utt()
        grammar.process_raw(utterance.samples.tobytes(), full_utt=True)
        grammar.end_utt()
        best = grammar.hyp()
        return (best.hypstr, float(best.score)) if best is not None else ("", 0.0)


class SpeechStream:
    """Verdicts from a stream of audio chunks (what a microphone callback would deliver)."""

    def __init__(self, recognizer: Recognizer):
        self._recognizer = recognizer
        self._cutter = UtteranceCutter(recognizer.settings)

    @property
    def frame_s(self) -> float:
        """The endpointer's frame, s: a verdict comes at the end of the chunk that completes a frame."""
        return self._cutter.frame_s

    def feed(self, chunk: np.ndarray) -> list[Heard]:
        """Take the next chunk of int16 samples; returns the verdicts on the utterances that ended in it."""
        return [self._recognizer.judge(u) for u in self._cutter.feed(chunk)]

    def close(self) -> list[Heard]:
        """End of the stream: judge an utterance still open (its verdict is known now)."""
        return [self._recognizer.judge(u) for u in self._cutter.close()]
