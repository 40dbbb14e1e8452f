"""Input events: what a device (or a scripted participant, or a recording) says, stamped with sim time.

Every event has ``t`` (simulation seconds since the session started) and a ``type``. The on-disk form is one
JSON object per event (see :mod:`armcli.formats.recording`): ``{"t": 1.25, "type": "key_down", "key": "w"}``.
"""

from __future__ import annotations

from typing import NamedTuple


class KeyDown(NamedTuple):
    t: float
    key: str

    @property
    def type(self) -> str:
        return "key_down"


class KeyUp(NamedTuple):
    t: float
    key: str

    @property
    def type(self) -> str:
        return "key_up"


class JoyAxis(NamedTuple):
    """A joystick axis moved to ``value`` in [-1, 1]: axis ``x`` (+1 right) or ``y`` (+1 pushed forward)."""

    t: float
    axis: str
    value: float

    @property
    def type(self) -> str:
        return "joy_axis"


class JoyButton(NamedTuple):
    """Joystick button 1-4 pressed (``pressed=True``) or released."""

    t: float
    button: int
    pressed: bool

    @property
    def type(self) -> str:
        return "joy_button"


class HandSample(NamedTuple):
    """The tracked hand in the depth camera's frame, m: x right, y up, z away from the camera."""

    t: float
    x: float
    y: float
    z: float

    @property
    def type(self) -> str:
        return "hand"


class Speech(NamedTuple):
    """A recognised spoken word (after the recogniser): ``pick``, ``drop`` or anything else."""

    t: float
    token: str

    @property
    def type(self) -> str:
        return "speech"


class SpeechAudio(NamedTuple):
    """Something said, as audio: ``audio`` names a 16 kHz (or any-rate PCM) WAV file beside the recording,
    starting at ``t``. A session runs the recogniser on it; each accepted command becomes a :class:`Speech`
    event at ``t`` plus the recogniser's time to know it (end of speech plus the endpointer's wait)."""

    t: float
    audio: str

    @property
    def type(self) -> str:
        return "speech_audio"


class Gesture(NamedTuple):
    """A recognised hand gesture: ``thumbs_up``, ``thumbs_down``, ``open_hand``, ``fist``, ``unknown``."""

    t: float
    name: str

    @property
    def type(self) -> str:
        return "gesture"


class HandLandmarks(NamedTuple):
    """A camera frame's 21 hand landmarks (MediaPipe layout, y down), for the gesture classifier."""

    t: float
    landmarks: tuple

    @property
    def type(self) -> str:
        return "hand_landmarks"


#: Each event class by its ``type``, as it is written in a recording.
EVENT_TYPES: dict[str, type] = {
    "key_down": KeyDown,
    "key_up": KeyUp,
    "joy_axis": JoyAxis,
    "joy_button": JoyButton,
    "hand": HandSample,
    "speech": Speech,
    "speech_audio": SpeechAudio,
    "gesture": Gesture,
    "hand_landmarks": HandLandmarks,
}
