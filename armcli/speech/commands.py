"""Recognising the grip commands in WAV files (``armcli speech``; the microphone's are
:func:`armcli.devices.microphone.listen_for_commands`), and what was heard, one line (or one JSON object)
per utterance; with ``transcribe``, also the words pocketsphinx's grammar heard."""

from __future__ import annotations

from pathlib import Path

from armcli.speech.audio import read_wav
from armcli.speech.recognizer import Heard, Recognizer, SpeechSettings


def command_recognizer(min_confidence: float | None, transcribe: bool) -> Recognizer:
    settings = SpeechSettings() if min_confidence is None else SpeechSettings(min_confidence=min_confidence)
    return Recognizer(settings, transcribe=transcribe)


def recognize_files(
    files: list[Path], min_confidence: float | None, chunk_s: float, transcribe: bool = False
) -> list[tuple[Path, list[Heard]]]:
    """Every file's utterances, streamed in chunks of ``chunk_s`` s; all files are read before any is judged,
    so a bad file fails before the recogniser loads."""
    audio = [(path, read_wav(path)) for path in files]
    recognizer = command_recognizer(min_confidence, transcribe)
    return [(path, recognizer.recognize(samples, chunk_s=chunk_s)) for path, samples in audio]


def heard_line(name: str, h: Heard) -> str:
    """One utterance as a line of text: when, what the grammar heard (if transcribed), the verdict and its
    latency."""
    verdict = h.command if h.command else f"rejected (no command {h.other_prob:.2f})"
    transcript = "" if h.grammar_text is None else f"  grammar heard {h.grammar_text or 'nothing'!r}"
    return (
        f"{name}: {h.start_s:.2f}-{h.end_s:.2f} s{transcript}"
        f"  {h.candidate} {h.confidence:.2f} -> {verdict}, known at {h.known_s:.2f} s "
        f"({h.latency_s:.2f} s after speech)"
    )


def heard_json(h: Heard) -> dict:
    """One utterance as a JSON-ready mapping (rounded to what the measurement supports); ``heard`` and
    ``grammar_score`` are null unless transcribed."""
    return {
        "command": h.command,
        "candidate": h.candidate,
        "confidence": round(h.confidence, 4),
        "no_command_prob": round(h.other_prob, 4),
        "heard": h.grammar_text,
        "grammar_score": None if h.grammar_score is None else round(h.grammar_score, 4),
        "start_s": round(h.start_s, 3),
        "end_s": round(h.end_s, 3),
        "known_s": round(h.known_s, 3),
        "latency_s": round(h.latency_s, 3),
    }
