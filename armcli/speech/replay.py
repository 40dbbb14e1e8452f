"""Recordings whose speech is audio: ``speech_audio`` events become the commands the recogniser accepts."""

from __future__ import annotations

import os
from pathlib import Path

from armcli.errors import SpeechError
from armcli.events import Speech, SpeechAudio
from armcli.formats.recording import read_recording, read_recording_timed
from armcli.speech.audio import read_wav
from armcli.speech.recognizer import Recognizer


def resolve_speech_audio(
    events: list,
    folder: str | os.PathLike,
    source: str,
    recognizer: Recognizer | None = None,
    audio_anywhere: bool = False,
) -> list:
    """Replace every ``speech_audio`` event by the commands the recogniser accepts in its WAV file.

    Each accepted command becomes ``Speech(t + known_s, command)``: the recogniser's latency is part of the
    simulated time. Rejected utterances give no event. Events come back in time order.

    Parameters
    ----------
    events : list of input events
    folder : path
        Where the WAV paths are relative to (the recording's folder).
    source : str
        The recording's name, for error messages.
    audio_anywhere : bool
        Let a WAV path leave the recording's folder (an absolute path, ``..``, a link out of it); by
        default a recording may only name files inside its own folder, so that a recording from elsewhere
        cannot make armcli read any file on the machine.
    """
    if not any(isinstance(e, SpeechAudio) for e in events):
        return events
    recognizer = recognizer or Recognizer()
    resolved = []
    for event in events:
        if not isinstance(event, SpeechAudio):
            resolved.append(event)
            continue
        wav = Path(folder) / event.audio
        inside = Path(folder).resolve()
        if not audio_anywhere and inside not in wav.resolve().parents:
            raise SpeechError(
                f"{source}: speech_audio at t={event.t:g} s names {event.audio!r}, outside the recording's "
                "folder (armcli reads only files beside a recording; --audio-anywhere allows more)"
            )
        try:
            samples = read_wav(wav)
        except SpeechError as exc:
            raise SpeechError(f"{source}: speech_audio at t={event.t:g} s: {exc}") from None
        resolved += [Speech(event.t + h.known_s, h.command) for h in recognizer.recognize(samples) if h.command]
    return sorted(resolved, key=lambda e: e.t)


def read_replay(
    path: str | os.PathLike, interface: str | None = None, audio_anywhere: bool = False
) -> tuple[dict, list]:
    """:func:`~armcli.formats.recording.read_recording`, then every ``speech_audio`` event recognised (see
    :func:`resolve_speech_audio`): the events a session replays. pocketsphinx loads only if there is audio."""
    header, events = read_recording(path, interface)
    return header, resolve_speech_audio(events, Path(path).parent, str(path), audio_anywhere=audio_anywhere)


def read_replay_segments(
    path: str | os.PathLike, interface: str | None = None, audio_anywhere: bool = False
) -> tuple[dict, list[list], list[list | None]]:
    """:func:`read_replay` for a recording of one or more segments: (header, each segment's events, each
    segment's input times as :func:`~armcli.formats.recording.read_recording_timed` gives them; None where
    recognising its audio changed its events)."""
    header, parts, times = read_recording_timed(path, interface)
    folder, name = Path(path).parent, str(path)
    resolved = [resolve_speech_audio(events, folder, name, audio_anywhere=audio_anywhere) for events in parts]
    times = [None if t is None or len(r) != len(t) else t for r, t in zip(resolved, times)]
    return header, resolved, times
