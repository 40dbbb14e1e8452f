"""A live microphone for the speech recogniser, with sounddevice (the only module that imports it).

sounddevice comes with the ``speech`` extra (pocketsphinx depends on it) and needs the PortAudio library
(Debian: ``apt install libportaudio2``). Blocks of 16 kHz int16 samples go to a :class:`SpeechStream` as
they arrive; nothing is kept once it has been recognised.
"""

from __future__ import annotations

import queue
from typing import Callable, Iterator

import numpy as np

from .speech import SAMPLE_RATE_HZ, Heard, SpeechError, SpeechStream

HINT = ("the microphone needs sounddevice and PortAudio: pip install 'armcli[speech]' and "
        "apt install libportaudio2")


def _sounddevice():
    try:
        import sounddevice
    except (ImportError, OSError):   # OSError: sounddevice is there but PortAudio is not
        raise SpeechError(HINT) from None
    return sounddevice


def listen(stream: SpeechStream, block_s: float = 0.02, device=None,
           stop: Callable[[], bool] = lambda: False) -> Iterator[Heard]:
    """Open the default (or the given) input device; iterate the result for each utterance judged.

    Runs until ``stop()`` is true or Ctrl-C; the utterance open at that moment is judged on what was heard
    of it.

    Raises
    ------
    SpeechError
        No sounddevice/PortAudio (with the install hint), or no input device, named.
    """
    sd = _sounddevice()
    blocks: queue.Queue = queue.Queue()

    def arrived(data, frames, time_info, status):  # PortAudio's thread: hand the block over, nothing else
        blocks.put(bytes(data))

    try:
        source = sd.RawInputStream(samplerate=SAMPLE_RATE_HZ, channels=1, dtype="int16", device=device,
                                   blocksize=int(round(block_s * SAMPLE_RATE_HZ)), callback=arrived)
    except (sd.PortAudioError, ValueError) as exc:
        raise SpeechError(f"no microphone: {exc}") from None
    return _utterances(source, blocks, stream, stop)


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
    while not blocks.empty():   # the device has stopped: what it delivered is still heard
        yield from stream.feed(np.frombuffer(blocks.get(), np.int16))
    yield from stream.close()
