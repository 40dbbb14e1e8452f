"""Synthesised speech for tests, benchmarks and scripted participants: espeak-ng and flite, run as programs.

Both are Debian packages (``apt install espeak-ng flite``); armcli never needs them to analyse real audio.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import tempfile
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ArmcliError
from .speech import to_16k

PROGRAMS = {"espeak": "espeak-ng", "flite": "flite"}


class SynthError(ArmcliError):
    """The synthesiser is missing or failed."""


@dataclass(frozen=True)
class Voice:
    """A synthetic voice and how it speaks.

    Attributes
    ----------
    engine : str
        ``espeak`` or ``flite``.
    name : str
        The engine's voice, e.g. ``en-us+f2`` (espeak-ng) or ``slt`` (flite).
    rate : float
        Speaking rate relative to the engine's default (1.0); 0.75 is slower.
    pitch : int
        0-99, the voice's pitch (espeak-ng's ``-p``; flite maps it to a mean F0 of 70 + 2 * pitch Hz).
    """

    engine: str
    name: str
    rate: float = 1.0
    pitch: int = 50


def available(engine: str) -> bool:
    """Whether the engine's program is installed."""
    return shutil.which(PROGRAMS[engine]) is not None


def synthesize(text: str, voice: Voice) -> np.ndarray:
    """``text`` spoken by ``voice``, as 16 kHz mono int16 samples (the engine's own silences kept).

    Raises
    ------
    SynthError
        The program is missing (with the Debian package to install) or failed.
    """
    if voice.engine not in PROGRAMS:
        raise SynthError(f"unknown speech engine {voice.engine!r}; choose one of: {', '.join(PROGRAMS)}")
    program = PROGRAMS[voice.engine]
    if not available(voice.engine):
        raise SynthError(f"{program} is not installed (Debian: apt install {program})")
    try:
        if voice.engine == "espeak":
            command = [program, "-v", voice.name, "-s", str(int(round(175 * voice.rate))), "-p",
                       str(int(voice.pitch)), "--stdout", text]
            data = subprocess.run(command, capture_output=True, check=True, timeout=60).stdout
        else:
            with tempfile.TemporaryDirectory() as folder:
                out = Path(folder) / "speech.wav"
                command = [program, "-voice", voice.name, "--setf", f"duration_stretch={1.0 / voice.rate:g}",
                           "--setf", f"int_f0_target_mean={70 + 2 * voice.pitch:g}", "-t", text, "-o", str(out)]
                subprocess.run(command, capture_output=True, check=True, timeout=60)
                data = out.read_bytes()
    except subprocess.CalledProcessError as exc:
        message = exc.stderr.decode("utf-8", "replace").strip().splitlines()
        raise SynthError(f"{program} failed for voice {voice.name!r}: {message[-1] if message else exc}") from None
    except subprocess.TimeoutExpired:
        raise SynthError(f"{program} did not finish within 60 s") from None
    with wave.open(io.BytesIO(data)) as handle:
        rate = handle.getframerate()
        samples = np.frombuffer(handle.readframes(handle.getnframes()), "<i2")
    return to_16k(samples, rate)
