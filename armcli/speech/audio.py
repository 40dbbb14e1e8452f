"""Audio: WAV files read (any rate, 8/16/32-bit PCM, mono or stereo) and written, resampled to 16 kHz mono."""

from __future__ import annotations

import math
import os
import wave
from pathlib import Path

import numpy as np

from armcli.errors import SpeechError
from armcli.formats.atomic import atomic_write

SAMPLE_RATE_HZ = 16000
#: What a WAV file may declare: its sample rate (Hz) and its length (s).
MIN_RATE_HZ, MAX_RATE_HZ = 4000, 192000
MAX_WAV_S = 3600.0


def read_wav(path: str | os.PathLike) -> np.ndarray:
    """A WAV file as 16 kHz mono int16 samples (other rates are resampled, stereo is averaged).

    Raises
    ------
    SpeechError
        A missing, unreadable, empty or non-PCM file, named with the reason.
    """
    path = Path(path)
    try:
        return decode_wav(str(path))
    except FileNotFoundError:
        raise SpeechError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise SpeechError(f"{path}: is a folder, not a WAV file") from None
    except (wave.Error, EOFError) as exc:
        raise SpeechError(f"{path}: not a PCM WAV file ({exc})") from None
    except OSError as exc:
        raise SpeechError(f"{path}: cannot read: {exc}") from None
    except ValueError as exc:
        raise SpeechError(f"{path}: {exc}") from None


def decode_wav(source) -> np.ndarray:
    """PCM WAV data (a path or a binary file object) as 16 kHz mono int16 samples.

    The header is checked before any sample is read: a rate of 4-192 kHz, 1-8 channels, 8, 16 or 32-bit
    samples, at most :data:`MAX_WAV_S` of audio, and as many frames in the file as the header says.

    Raises ``wave.Error``/``OSError`` from reading, ``ValueError`` for a header out of those ranges or no
    samples.
    """
    with wave.open(source, "rb") as handle:
        rate, width, channels = handle.getframerate(), handle.getsampwidth(), handle.getnchannels()
        frames = handle.getnframes()
        if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
            raise ValueError(f"a sample rate of {rate} Hz; armcli reads {MIN_RATE_HZ}-{MAX_RATE_HZ} Hz")
        if not 1 <= channels <= 8:
            raise ValueError(f"{channels} channels; armcli reads 1-8")
        if width not in (1, 2, 4):
            raise ValueError(f"{8 * width}-bit samples; armcli reads 8, 16 or 32-bit PCM")
        limit = int(MAX_WAV_S * rate)
        raw = handle.readframes(min(frames, limit + 1))  # never more than the limit, whatever the header says
    got = len(raw) // (width * channels)
    if got > limit:
        raise ValueError(f"more than {MAX_WAV_S:g} s of audio (the limit)")
    if not raw:
        raise ValueError("no audio samples")
    # A streamed WAV (espeak-ng's on a pipe) gives a placeholder of about 2 or 4 GB for its data: its
    # length is what it holds.
    streamed = frames * width * channels >= 0x7FFF0000
    if got < frames and not streamed:
        raise ValueError(f"the header says {frames} frames, the file holds {got} (a cut file?)")
    kind = {1: np.uint8, 2: "<i2", 4: "<i4"}[width]
    samples = np.frombuffer(raw[: len(raw) - len(raw) % (width * channels)], kind).astype(np.float64)
    if width == 1:
        samples = (samples - 128.0) * 256.0
    elif width == 4:
        samples /= 65536.0
    samples = samples.reshape(-1, channels).mean(axis=1)
    return to_16k(samples, rate)


def to_16k(samples: np.ndarray, rate_hz: int) -> np.ndarray:
    """Resample float or int samples to 16 kHz int16 (polyphase filter, so no aliasing)."""
    from scipy.signal import resample_poly

    samples = np.asarray(samples, np.float64)
    if rate_hz != SAMPLE_RATE_HZ:
        common = math.gcd(int(rate_hz), SAMPLE_RATE_HZ)
        samples = resample_poly(samples, SAMPLE_RATE_HZ // common, int(rate_hz) // common)
    return np.clip(np.round(samples), -32768, 32767).astype(np.int16)


def write_wav(path: str | os.PathLike, samples: np.ndarray) -> None:
    """Write 16 kHz mono int16 samples as a WAV file, atomically."""
    with atomic_write(path, "wb") as handle:
        with wave.open(handle, "wb") as out:
            out.setnchannels(1)
            out.setsampwidth(2)
            out.setframerate(SAMPLE_RATE_HZ)
            out.writeframes(np.asarray(samples, "<i2").tobytes())
