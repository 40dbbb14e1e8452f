"""The population of simulated operators: one participant's parameters, drawn from seeded distributions,
and the one way every participant's random numbers are derived."""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass

import numpy as np

#: The streams of :func:`participant_rng`, one per purpose, so that no two purposes share random numbers.
STREAM_SESSION_PARAMS = 2  # a standalone session draws its participant's parameters
STREAM_NOISE = 3  # the operator's own noise (perception, timing, hand) within a session
STREAM_STUDY_PARAMS = 7  # a study draws each participant's parameters once, for all their sessions
STREAM_VOICE = 8  # a scripted participant's synthetic voice


def participant_rng(seed: int, participant: str, stream: int) -> np.random.Generator:
    """The random generator of one participant and purpose: ``default_rng([seed, stream, crc32(id)])``.

    Stable across runs, processes and machines (CRC-32 of the UTF-8 id, not Python's salted ``hash``), so
    a session or a study gives the same numbers whatever runs it. ``stream`` is one of the ``STREAM_*``
    constants.

    Examples
    --------
    >>> a = participant_rng(2026, "P01", STREAM_NOISE).random()
    >>> b = participant_rng(2026, "P01", STREAM_NOISE).random()
    >>> a == b, a == participant_rng(2026, "P02", STREAM_NOISE).random()
    (True, False)
    """
    return np.random.default_rng([seed, stream, zlib.crc32(participant.encode("utf-8"))])


@dataclass(frozen=True)
class ParticipantParams:
    """One simulated operator. Times in s, distances in m."""

    participant: str
    reaction_s: float
    decision_interval_s: float
    position_noise_m: float
    depth_noise_factor: float
    deadband_m: float
    anticipation: float
    max_keys: int
    learning_amount: float
    learning_trials: float
    hand_move_s: float
    hand_jitter_m: float
    speech_latency_s: float
    misrecognition: float
    grip_mode: str
    select_s: float
    stick_time_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def draw_participant(participant: str, rng: np.random.Generator) -> ParticipantParams:
    """Draw one operator from the population (distributions chosen to span typical human figures)."""
    return ParticipantParams(
        participant=participant,
        reaction_s=float(rng.lognormal(math.log(0.28), 0.2)),
        decision_interval_s=float(rng.uniform(0.08, 0.15)),
        position_noise_m=float(rng.uniform(0.002, 0.006)),
        depth_noise_factor=float(rng.uniform(2.0, 4.0)),
        deadband_m=float(rng.uniform(0.006, 0.012)),
        anticipation=float(rng.uniform(0.8, 1.2)),
        max_keys=int(rng.choice([1, 2])),
        learning_amount=float(rng.uniform(0.2, 0.8)),
        learning_trials=float(rng.uniform(2.0, 6.0)),
        hand_move_s=float(rng.uniform(0.2, 0.4)),
        hand_jitter_m=float(rng.uniform(0.003, 0.01)),
        speech_latency_s=float(rng.uniform(0.45, 0.8)),
        misrecognition=float(rng.uniform(0.02, 0.12)),
        grip_mode=str(rng.choice(["speech", "gesture"])),
        select_s=float(rng.uniform(0.3, 0.6)),
        stick_time_s=float(rng.uniform(0.35, 0.6)),
    )
