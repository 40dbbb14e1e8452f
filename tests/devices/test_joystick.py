"""The live joystick adapter, tested headless with SDL's virtual joystick (through pygame's own SDL)."""

from __future__ import annotations

import ctypes
import glob
import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
pygame = pytest.importorskip("pygame", reason="the joystick extra (pygame) is not installed")

from armcli.devices.joystick import JoystickSource  # noqa: E402
from armcli.formats.toml_files import load_arm, load_world  # noqa: E402
from armcli.sim.session import SessionConfig, run_session  # noqa: E402
from armcli.sim.tasks import TaskRules  # noqa: E402


class VirtualStick:
    """An SDL virtual game controller with 3 axes and 4 buttons."""

    def __init__(self) -> None:
        pygame.display.init()
        pygame.joystick.init()
        libs = glob.glob(os.path.join(os.path.dirname(pygame.__file__), "..", "pygame.libs", "libSDL2-*"))
        self.sdl = ctypes.CDLL(libs[0]) if libs else ctypes.CDLL("libSDL2-2.0.so.0")
        self.sdl.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        self.sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
        self.sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        self.sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        self.index = self.sdl.SDL_JoystickAttachVirtual(1, 3, 4, 0)
        assert self.index >= 0
        self.handle = ctypes.c_void_p(self.sdl.SDL_JoystickOpen(self.index))
        pygame.event.pump()

    def axis(self, n: int, value: float) -> None:
        self.sdl.SDL_JoystickSetVirtualAxis(self.handle, n, max(-32768, min(32767, int(value * 32767))))

    def button(self, n: int, pressed: bool) -> None:
        self.sdl.SDL_JoystickSetVirtualButton(self.handle, n, int(pressed))

    def detach(self) -> None:
        self.sdl.SDL_JoystickDetachVirtual(self.index)


def test_virtual_stick_drives_the_arm_and_the_grip():
    stick = VirtualStick()
    source = JoystickSource(stick.index)
    arm, layout = load_arm(), load_world()
    seen = {}

    def driver(t, trial, controller, world):
        # The operator's hand on the stick, by time: base right, select joint 3, pull it back, press 4.
        stick.axis(0, 1.0 if 0.5 <= t < 2.0 else 0.0)
        stick.button(2, 2.2 <= t < 2.3)
        stick.axis(1, 1.0 if 2.5 <= t < 3.5 else 0.0)  # device +1 is pulled back: opens the joint
        stick.button(3, 4.0 <= t < 4.1)
        pygame.event.pump()
        if "home" not in seen:
            seen["home"] = controller.pose
            real_pick = world.pick
            seen["picks"] = []

            def counting_pick():  # the grip request reaching the world
                seen["picks"].append(world.t)
                return real_pick()

            world.pick = counting_pick
        if 3.9 < t < 3.95:
            seen["moved"] = controller.pose
        if t >= 5.0 and not seen.get("detached"):
            stick.detach()
            seen["detached"] = t
        return source.lost_at is not None

    config = SessionConfig("joystick", TaskRules(1, 3, 30.0))
    result = run_session(arm, layout, config, source=source, observer=driver)
    home, moved = seen["home"], seen["moved"]
    # The base turned at the full rate for 1.5 s (one tick of delay aside); joint 3 opened for a second.
    assert moved[0] - home[0] == pytest.approx(0.8 * 1.5, abs=0.05)
    assert moved[3] - home[3] == pytest.approx(0.8 * 1.0, abs=0.05)
    assert moved[1] == pytest.approx(home[1]) and moved[2] == pytest.approx(home[2])
    kinds = [(e.type, getattr(e, "button", None), getattr(e, "pressed", None)) for e in result.events]
    assert ("joy_button", 3, True) in kinds and ("joy_button", 4, True) in kinds
    assert len(seen["picks"]) == 1 and 4.0 <= seen["picks"][0] <= 4.1  # button 4 toggled a pick (empty-handed)
    assert source.lost_at == pytest.approx(seen["detached"] + 1 / 60, abs=1e-9)
    assert result.simulated_s < 5.1  # the session stopped when the stick went away
    assert result.trials == []  # the first trial was still running: nothing half-done is recorded


def test_no_joystick_is_a_clear_error():
    pygame.display.init()
    pygame.joystick.init()
    from armcli.errors import ArmcliError

    with pytest.raises(ArmcliError, match="no joystick 7 connected"):
        JoystickSource(7)


def test_layout_comes_from_the_settings_file(tmp_path):
    from armcli.devices.joystick import StickLayout, layout_from_settings
    from armcli.formats.toml_files import load_interface_settings

    assert layout_from_settings(load_interface_settings("joystick")) == StickLayout()
    path = tmp_path / "js.toml"
    path.write_text("device_axis_y = 3\ndevice_y_sign = 1\ndevice_buttons = [4, 5, 6, 7]\n")
    layout = layout_from_settings(load_interface_settings("joystick", path))
    assert layout.axes["y"] == (3, 1.0) and layout.buttons == {1: 4, 2: 5, 3: 6, 4: 7}
    path.write_text("device_y_sign = 2\n")
    with pytest.raises(Exception, match="device_y_sign"):
        load_interface_settings("joystick", path)
