"""What every live device is: an event source that can be lost mid-session, closed, and asked for the
audio it heard. Devices inherit the defaults (never lost, nothing to close, no audio)."""

from __future__ import annotations

import numpy as np

from armcli.sim.participants import Observation


class LiveDevice:
    """A live event source (a session's EventSource) with a device's life cycle.

    Attributes
    ----------
    lost_at : float or None
        Simulation time at which the device went away (unplugged, stopped), or None while it works.
    """

    lost_at: float | None = None

    def wants_observation(self, t: float) -> bool:
        """A device never looks at the scene: a person does."""
        return False

    def events_until(self, t: float, observation: Observation | None = None) -> list:
        """Every event the device delivered by simulation time ``t`` (s)."""
        return []

    def close(self) -> None:
        """Release the device (idempotent); the default has nothing to release."""

    def audio(self) -> np.ndarray | None:
        """What a microphone heard, 16 kHz int16, or None for a device without one."""
        return None
