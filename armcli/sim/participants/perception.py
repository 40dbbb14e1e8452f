"""What a simulated operator sees: the scene as a person at a screen would judge it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Observation:
    """What the operator sees at time ``t``: positions in m, the pose in rad."""

    t: float
    end_effector: tuple[float, float, float]
    ball: tuple[float, float, float]
    pose: tuple[float, ...]
    object: tuple[float, float, float] | None
    carrying: bool
    trial: int
