"""What every interface is: a pure mapping from input events to one :class:`Command` per simulation tick."""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from armcli.interfaces.command import Command
from armcli.interfaces.keyboard import CameraPose


class Interface(Protocol):
    """An interface keeps only device state (keys held, stick deflection, selected joint, hand cell).

    Attributes
    ----------
    kind : {"ik", "fk"}
        ``ik``: its commands move the target ball and the arm follows by IK; ``fk``: they turn joints.
    settings
        The interface's settings dataclass (key map, rates, input box).
    camera : CameraPose or None
        The view the operator controls, if the interface has camera keys (it goes into the session log).
    """

    kind: ClassVar[str]
    settings: Any
    camera: CameraPose | None

    def handle(self, event: Any) -> None:
        """Take one input event (the events of other devices are ignored)."""
        ...

    def tick(self, dt_s: float, now_s: float) -> Command:
        """The command for the tick of ``dt_s`` seconds that ends at simulation time ``now_s``."""
        ...
