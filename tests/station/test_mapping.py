"""The gamepad mapping's steps (pure), the page's pad read through mapped settings, and the settings file
it writes."""

from __future__ import annotations

import dataclasses

import pytest

from armcli.events import JoyAxis, JoyButton
from armcli.formats.toml_files import load_interface_settings, settings_toml_text, write_gamepad_mapping
from armcli.interfaces import JoystickSettings
from armcli.station.mapping import GamepadMapper
from armcli.station.protocol import PageInput, ProtocolError

REST = ([0.0] * 4, [False] * 8)


def work(mapper: GamepadMapper, states) -> list[str]:
    """Feed each state then the pad at rest; the problems met, in order."""
    problems = []
    mapper.feed(*REST)
    for axes, buttons in states:
        mapper.feed(axes, buttons)
        if mapper.problem:
            problems.append(mapper.problem)
        mapper.feed(*REST)
    return problems


def press(index: int) -> tuple:
    return [0.0] * 4, [i == index for i in range(8)]


def test_a_pad_is_mapped_from_the_moves_the_prompts_ask_for():
    mapper = GamepadMapper()
    assert "right" in mapper.prompt
    problems = work(mapper, [([0, 0, 0.3, 0], [False] * 8), ([0, 0, 0.95, 0], [False] * 8)])  # 0.3: not enough
    assert problems == [] and mapper.axis_x == 2 and "forward" in mapper.prompt
    work(mapper, [([0, 0, 0, 0.9], [False] * 8)])  # forward reads + on this pad
    assert (mapper.axis_y, mapper.y_sign) == (3, 1)
    work(mapper, [press(b) for b in (7, 6, 5, 4)])
    assert mapper.done and mapper.result() == {
        "device_axis_x": 2,
        "device_axis_y": 3,
        "device_y_sign": 1,
        "device_buttons": [7, 6, 5, 4],
    }


def test_the_mapping_refuses_what_armcli_cannot_use():
    mapper = GamepadMapper()
    with pytest.raises(ValueError):
        mapper.result()  # not finished
    assert "negative to the right" in work(mapper, [([-0.9, 0, 0, 0], [False] * 8)])[0]
    assert mapper.axis_x is None
    work(mapper, [([0.9, 0, 0, 0], [False] * 8)])
    assert "X axis already" in work(mapper, [([0.9, 0, 0, 0], [False] * 8)])[0]
    work(mapper, [([0, -0.9, 0, 0], [False] * 8)])
    assert (mapper.axis_y, mapper.y_sign) == (1, -1)
    work(mapper, [press(3)])
    assert "already" in work(mapper, [press(3)])[0]
    assert "two buttons" in work(mapper, [([0.0] * 4, [True, True] + [False] * 6)])[0]
    assert mapper.buttons == [3]


def test_a_step_waits_for_the_pad_to_be_let_go():
    mapper = GamepadMapper()
    mapper.feed(*REST)
    mapper.feed([0.9, 0, 0, 0], [False] * 8)
    mapper.feed([0.9, -0.9, 0, 0], [False] * 8)  # still held right: not yet the Y step
    assert mapper.axis_y is None and "Let go" in mapper.prompt


def test_the_page_reads_a_pad_through_the_mapped_settings():
    reader = PageInput(JoystickSettings(device_axis_x=2, device_axis_y=3, device_y_sign=1, device_buttons=(7, 6, 5, 4)))
    axes, buttons = [0.9, 0.9, 0.5, -0.25], [True] * 4 + [False, False, True, False]
    assert reader.events({"type": "gamepad", "axes": axes, "buttons": buttons}, 1.0) == [
        JoyAxis(1.0, "x", 0.5),
        JoyAxis(1.0, "y", -0.25),
        JoyButton(1.0, 2, True),  # device button 6 is armcli's 2; 0-3 are no one's
    ]
    with pytest.raises(ProtocolError, match="axes 2 and 3"):
        reader.events({"type": "gamepad", "axes": [0.0, 0.0], "buttons": []}, 1.0)


@pytest.mark.parametrize("interface", ["keyboard", "joystick", "depth"])
def test_settings_written_as_toml_read_back_the_same(tmp_path, interface):
    shipped = load_interface_settings(interface)
    path = tmp_path / f"{interface}.toml"
    path.write_text(settings_toml_text(interface, shipped, "a test"))
    assert load_interface_settings(interface, path) == shipped


def test_the_mapping_is_written_over_the_base_settings_and_checked(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text(settings_toml_text("joystick", dataclasses.replace(JoystickSettings(), dead_zone=0.2), "base"))
    out = tmp_path / "pad.toml"
    fields = {"device_axis_x": 2, "device_axis_y": 3, "device_y_sign": 1, "device_buttons": [7, 6, 5, 4]}
    written = write_gamepad_mapping(out, fields, base)
    assert load_interface_settings("joystick", out) == written
    assert written.dead_zone == 0.2 and written.device_buttons == (7, 6, 5, 4)
    from armcli.errors import FormatError

    with pytest.raises(FormatError, match="device_axis_x"):
        write_gamepad_mapping(tmp_path / "bad.toml", {**fields, "device_axis_x": -1})
    assert not (tmp_path / "bad.toml").exists()
