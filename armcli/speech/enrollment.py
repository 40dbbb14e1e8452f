"""Speech enrollment: a participant says each grip command a few times (and a few words that are not
commands), confirms each on the screen, and the verifier adapts to that voice.

The adaptation (:func:`armcli.speech.verifier.adapt_weights`) refits the verifier's output layer (its 128
hidden features to P(other), P(pick), P(drop)) on the participant's confirmed utterances, each judged at the
nine slices 80 ms apart that the perceptron's training moved over, by cross-entropy with an L2 pull toward
the shipped layer (:data:`ADAPTATION_STRENGTH`; a MAP estimate with the shipped layer as the prior's mean).
The network below it is unchanged.

What it does, measured on the speech corpus's held-out half (voices that neither training nor tuning
heard; nine enrollment utterances per voice, "pick", "drop" and "stop", "kick", "top", three each, made
like the corpus's own clips with other seeds; ``benchmarks/bench_enrollment.py``): at the default threshold
it recognises 141 of 164 commands against the shipped verifier's 124, and accepts 68 of 1,312 other words as
commands against 22 (none of 260 noises either way). At a matched rate of false commands it is no better
(at most 22 false: 121 commands against 124). So it trades false commands for heard ones: a lab that would
rather a command be heard than a word be refused may choose it, and ``armcli speech STUDY`` measures both
on the lab's own participants (the shipped verifier, and the adaptation left one prompt out at a time) from
the enrollment audio.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from armcli.speech.verifier import ADAPTATION_STRENGTH, adapt_weights, hidden_features

__all__ = ["ENROLLMENT_PROMPTS", "ADAPTATION_STRENGTH", "Enrollment", "adapt_weights", "hidden_features", "label_of"]

#: What the enrollment screen asks the participant to say, in order: each command three times and three
#: words that are not commands ("kick" one phone from "pick"; "stop" and "top" with "drop"'s vowel and final
#: stop), so that the adaptation also learns what this voice's other words sound like.
ENROLLMENT_PROMPTS = ("pick", "drop", "stop", "pick", "drop", "kick", "pick", "drop", "top")


def label_of(word: str) -> str:
    """The verifier's class of a prompt: ``pick``, ``drop``, or ``""`` (no command)."""
    return word if word in ("pick", "drop") else ""


@dataclass
class Enrollment:
    """A participant's enrollment: the audio of the whole screen and the prompts they confirmed.

    Attributes
    ----------
    audio : numpy.ndarray, shape (n,), int16
        16 kHz, from the enrollment's first chunk.
    prompts : list of dict
        Each confirmed prompt: ``say`` (the word asked for) and the utterance's ``start_s`` and ``end_s`` in
        ``audio`` as the endpointer placed them (the recogniser's endpointer finds the same utterances in it
        again).
    samples : list of numpy.ndarray
        Each confirmed utterance's audio as the recogniser cut it (not filed: the audio holds it).
    """

    audio: np.ndarray
    prompts: list[dict[str, Any]] = field(default_factory=list)
    samples: list[np.ndarray] = field(default_factory=list)
    strength: float = ADAPTATION_STRENGTH

    def record(self, audio_name: str) -> dict[str, Any]:
        """What the segment keeps of it (``speech_enrollment``), its audio filed as ``audio_name``."""
        return {"audio": audio_name, "prompts": self.prompts, "adapted": True, "strength": self.strength}
