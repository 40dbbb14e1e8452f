"""Named errors that armcli raises for misuse and bad input: every one of them, in one place.

Results are values (an unreachable target, a failed trial); misuse raises one of these. The CLI catches
:class:`ArmcliError` and prints ``Error: <message>`` on one line with a non-zero exit.
"""

from __future__ import annotations


class ArmcliError(Exception):
    """Base class of every error armcli raises on purpose."""


class ArmSpecError(ArmcliError):
    """An arm specification has a field that is missing, of the wrong type, or out of range."""

    def __init__(self, field: str, message: str, source: str | None = None) -> None:
        self.field = field
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}field '{field}': {message}")


class TargetError(ArmcliError):
    """A target position or a starting pose is not a finite number of the right shape."""


class SolverOptionError(ArmcliError):
    """An IK solver name or option (tolerance, iteration cap) is unknown or out of range."""


class FormatError(ArmcliError):
    """A file is malformed: the message names the file, and the line or field where it went wrong."""


class RecordingError(FormatError):
    """A recording is malformed: the message gives file:line and what was expected."""


class StudyError(FormatError):
    """A study folder or ``study.toml`` is malformed; the message names the file."""


class DeviceError(ArmcliError):
    """A live device (terminal, joystick, camera, microphone) is missing, unusable or not installed."""


class SpeechError(ArmcliError):
    """Unreadable audio, or the recogniser is not installed."""


class VerifierError(SpeechError):
    """The speech verifier's models are missing or its weights file is unusable."""


class SynthError(SpeechError):
    """A speech synthesiser (espeak-ng, flite) is missing or failed."""


class TrainingError(SpeechError):
    """Training the speech verifier cannot run (a missing synthesiser or library)."""


class Interrupted(BaseException):
    """Ctrl-C or SIGTERM: raised by the command line's signal handlers (a BaseException, like
    KeyboardInterrupt, so that no ``except Exception`` swallows it); half-written files are thrown away."""
