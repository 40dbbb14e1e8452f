"""A live microphone for the speech recogniser, with sounddevice (the only module that imports it).

sounddevice comes with the ``speech`` extra (pocketsphinx depends on it) and needs the PortAudio library
(Debian: ``apt install libportaudio2``). Blocks of 16 kHz int16 samples go to a :class:`SpeechStream` as
they arrive; nothing is kept once it has been recognised.
"""

from __future__ import annotations

import queue
from collections.abc import Callable, Iterator

import numpy as np

from armcli.devices.base import LiveDevice
from armcli.errors import SpeechError
from armcli.events import Speech
from armcli.speech.audio import SAMPLE_RATE_HZ
from armcli.speech.recognizer import Heard, SpeechStream

HINT = "the microphone needs sounddevice and PortAudio: pip install 'armcli[speech]' and apt install libportaudio2"


def _sounddevice():
    try:
        import sounddevice
    except (ImportError, OSError):  # OSError: sounddevice is there but PortAudio is not
        raise SpeechError(HINT) from None
    return sounddevice


def _open_input(block_s: float, device) -> tuple:
    """An (unstarted) 16 kHz int16 mono input stream whose blocks land in the returned queue."""
    sd = _sounddevice()
    blocks: queue.Queue = queue.Queue()

    def arrived(data, frames, time_info, status):  # PortAudio's thread: hand the block over, nothing else
        blocks.put(bytes(data))

    try:
        source = sd.RawInputStream(
            samplerate=SAMPLE_RATE_HZ,
            channels=1,
            dtype="int16",
            device=device,
            blocksize=int(round(block_s * SAMPLE_RATE_HZ)),
            callback=arrived,
        )
    except (sd.PortAudioError, ValueError) as exc:
        raise SpeechError(f"no microphone: {exc}") from None
    return source, blocks


def listen(
    stream: SpeechStream, block_s: float = 0.02, device=None, stop: Callable[[], bool] = lambda: False
) -> Iterator[Heard]:
    """Open the default (or the given) input device; iterate the result for each utterance judged.

    Runs until ``stop()`` is true or Ctrl-C; the utterance open at that moment is judged on what was heard
    of it.

    Raises
    ------
    SpeechError
        No sounddevice/PortAudio (with the install hint), or no input device, named.
    """
    source, blocks = _open_input(block_s, device)
    return _utterances(source, blocks, stream, stop)


class SpokenCommands(LiveDevice):
    """A live session's event source with a microphone added: the device's events, plus a ``Speech`` event
    for each command the recogniser accepts, at the session time it was known.

    The session time of stream time 0 is the time of the first ``events_until`` call (when the microphone
    opens). Everything heard is kept, so that :meth:`audio` can be saved beside the recording.
    """

    def __init__(self, device: LiveDevice, recognizer, block_s: float = 0.02, input_device=None) -> None:
        self.device = device
        self._input, self._blocks = _open_input(block_s, input_device)
        self._stream = recognizer.stream()
        self._kept: list[bytes] = []
        self.started_t: float | None = None

    def wants_observation(self, t: float) -> bool:
        return self.device.wants_observation(t)

    def events_until(self, t: float, observation=None) -> list:
        if self.started_t is None:
            self.started_t = t
            self._input.__enter__()
        events = list(self.device.events_until(t, observation))
        self.lost_at = self.device.lost_at
        while not self._blocks.empty():
            block = self._blocks.get()
            self._kept.append(block)
            for heard in self._stream.feed(np.frombuffer(block, np.int16)):
                if heard.command:
                    # Known at stream time known_s; delivered now at the latest (events cannot go back).
                    events.append(Speech(max(t, self.started_t + heard.known_s), heard.command))
        return sorted(events, key=lambda e: e.t)

    def audio(self) -> np.ndarray:
        """Everything the microphone delivered, 16 kHz int16."""
        while not self._blocks.empty():
            self._kept.append(self._blocks.get())
        return np.frombuffer(b"".join(self._kept), np.int16)

    def close(self) -> None:
        if self.started_t is not None:
            self._input.__exit__(None, None, None)
        else:
            self._input.close()
        self.device.close()


def _utterances(source, blocks: queue.Queue, stream: SpeechStream, stop) -> Iterator[Heard]:
    with source:
        try:
            while not stop():
                try:
                    block = blocks.get(timeout=0.2)
                except queue.Empty:
                    continue
                yield from stream.feed(np.frombuffer(block, np.int16))
        except KeyboardInterrupt:
            pass
    while not blocks.empty():  # the device has stopped: what it delivered is still heard
        yield from stream.feed(np.frombuffer(blocks.get(), np.int16))
    yield from stream.close()


def listen_for_commands(min_confidence: float | None, block_s: float, transcribe: bool = False) -> Iterator[Heard]:
    """The microphone's utterances as they end, until Ctrl-C."""
    from armcli.speech.commands import command_recognizer

    return listen(command_recognizer(min_confidence, transcribe).stream(), block_s=block_s)
