"""The three interfaces: pure mappings from input events to one :class:`Command` per simulation tick.

An interface keeps only device state (keys held, stick deflection, selected joint, hand cell); it never sees
the world. The ``ik`` interfaces (keyboard, depth) move a target ball; the ``fk`` one (joystick) turns
joints directly. Every one has the shape of :class:`~armcli.interfaces.base.Interface`; a new interface is a
file here, a line in ``_REGISTRY`` and its participant policy in :mod:`armcli.sim.participants`.
"""

from __future__ import annotations

from typing import Any

from armcli.errors import ArmcliError
from armcli.interfaces.base import Interface
from armcli.interfaces.command import IDLE, Command, view_axes
from armcli.interfaces.depth import DepthInterface, DepthSettings
from armcli.interfaces.joystick import JoystickInterface, JoystickSettings
from armcli.interfaces.keyboard import CameraPose, KeyboardInterface, KeyboardSettings

#: Each interface's class and settings class, in the paper's order.
_REGISTRY: dict[str, tuple[type, type]] = {
    "keyboard": (KeyboardInterface, KeyboardSettings),
    "joystick": (JoystickInterface, JoystickSettings),
    "depth": (DepthInterface, DepthSettings),
}
INTERFACES = tuple(_REGISTRY)
SETTINGS = {name: settings for name, (_, settings) in _REGISTRY.items()}


def make_interface(name: str, settings: Any = None) -> Interface:
    """An interface by name with its settings (default: the paper's)."""
    if name not in _REGISTRY:
        raise ArmcliError(f"unknown interface {name!r}; choose one of: {', '.join(INTERFACES)}")
    cls, settings_cls = _REGISTRY[name]
    interface: Interface = cls(settings or settings_cls())
    return interface


__all__ = [
    "Command",
    "IDLE",
    "INTERFACES",
    "Interface",
    "SETTINGS",
    "make_interface",
    "view_axes",
    "KeyboardInterface",
    "KeyboardSettings",
    "CameraPose",
    "JoystickInterface",
    "JoystickSettings",
    "DepthInterface",
    "DepthSettings",
]
