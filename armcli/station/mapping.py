"""The gamepad mapping page's logic (pure: no server, no clock): which of a pad's axes and buttons are
armcli's X and Y axes and buttons 1-4, found from the raw states the pad gives while the experimenter
works it as each prompt asks.

Examples
--------
>>> mapper = GamepadMapper()
>>> mapper.prompt
'Push the stick fully to the right and hold it there.'
>>> for axes, buttons in [([0, 0, 0], []), ([0, 0, 0.9], []), ([0, 0, 0], []), ([0, -0.8, 0], []),
...                       ([0, 0, 0], [])] + [([0, 0, 0], [i == b for i in range(6)]) for b in (5, 4, 3, 2)]:
...     _ = mapper.feed(axes, buttons)
...     _ = mapper.feed([0, 0, 0], [False] * 6)
>>> mapper.result()
{'device_axis_x': 2, 'device_axis_y': 1, 'device_y_sign': -1, 'device_buttons': [5, 4, 3, 2]}
"""

from __future__ import annotations

import math

#: How far an axis must move from where it rested to be the one the prompt asks for (fraction of full scale),
#: and how near its rest every axis must come back before the next prompt.
PUSHED, RESTING = 0.5, 0.2
BUTTON_ROLES = ("1 (selects joint 1)", "2 (selects joint 2)", "3 (selects joint 3)", "4 (pick / drop)")


class GamepadMapper:
    """The mapping's steps: the X axis (pushed right), the Y axis and its sign (pushed forward), then
    armcli's buttons 1-4 in turn. Feed it every state the pad gives; :attr:`prompt` says what to do next,
    :attr:`problem` why the last move was not taken."""

    def __init__(self) -> None:
        self.step = 0
        self.rest: list[float] | None = None
        self.waiting_release = False
        self.axis_x: int | None = None
        self.axis_y: int | None = None
        self.y_sign = -1
        self.buttons: list[int] = []
        self.problem = ""

    @property
    def done(self) -> bool:
        return self.step == 2 + len(BUTTON_ROLES)

    @property
    def prompt(self) -> str:
        if self.done:
            return "Done: the mapping is complete (armcli writes it to the settings file)."
        if self.waiting_release:
            return "Let go: the stick back to the centre, no button pressed."
        if self.step == 0:
            return "Push the stick fully to the right and hold it there."
        if self.step == 1:
            return "Push the stick fully forward (away from you) and hold it there."
        return f"Press the button for armcli's button {BUTTON_ROLES[self.step - 2]}."

    @property
    def assigned(self) -> str:
        """What the mapping has found so far, in words for the page."""
        parts = []
        if self.axis_x is not None:
            parts.append(f"X: axis {self.axis_x}")
        if self.axis_y is not None:
            parts.append(f"Y: axis {self.axis_y} (forward reads {'+' if self.y_sign > 0 else '-'})")
        if self.buttons:
            parts.append("buttons 1-4: " + ", ".join(map(str, self.buttons)))
        return "; ".join(parts)

    def feed(self, axes: list, buttons: list) -> bool:
        """One state of the pad (axes in [-1, 1], buttons pressed or not); True when it completed a step."""
        axes = [float(a) if isinstance(a, (int, float)) and math.isfinite(a) else 0.0 for a in axes]
        pressed = [i for i, b in enumerate(buttons) if b]
        if self.waiting_release:
            if not pressed and (self.rest is None or _deflection(axes, self.rest) < RESTING):
                self.waiting_release, self.rest = False, axes
            return False
        if self.rest is None or len(self.rest) != len(axes):
            self.rest = axes
            return False
        if self.done:
            return False
        if self.step < 2:
            return self._axis(axes)
        return self._button(pressed)

    def _axis(self, axes: list[float]) -> bool:
        assert self.rest is not None
        moved = [a - r for a, r in zip(axes, self.rest)]
        index = max(range(len(moved)), key=lambda i: abs(moved[i])) if moved else None
        if index is None or abs(moved[index]) < PUSHED:
            return False
        if self.step == 0:
            if moved[index] < 0:
                self.problem = f"axis {index} reads negative to the right; armcli's X needs +1 right: try another"
                self.waiting_release = True
                return False
            self.axis_x = index
        else:
            if index == self.axis_x:
                self.problem = f"axis {index} is the X axis already: push straight forward"
                self.waiting_release = True
                return False
            self.axis_y, self.y_sign = index, (1 if moved[index] > 0 else -1)
        return self._next()

    def _button(self, pressed: list[int]) -> bool:
        if not pressed:
            return False
        if len(pressed) > 1:
            self.problem = "two buttons at once: press one"
            self.waiting_release = True
            return False
        if pressed[0] in self.buttons:
            self.problem = f"button {pressed[0]} is armcli's button {self.buttons.index(pressed[0]) + 1} already"
            self.waiting_release = True
            return False
        self.buttons.append(pressed[0])
        return self._next()

    def _next(self) -> bool:
        self.step += 1
        self.problem = ""
        self.waiting_release = True
        return True

    def result(self) -> dict:
        """The joystick settings' device fields (``device_axis_x``, ``device_axis_y``, ``device_y_sign``,
        ``device_buttons``); a ValueError before every step is done."""
        if not self.done:
            raise ValueError("the mapping is not finished")
        return {
            "device_axis_x": self.axis_x,
            "device_axis_y": self.axis_y,
            "device_y_sign": self.y_sign,
            "device_buttons": list(self.buttons),
        }


def _deflection(axes: list[float], rest: list[float]) -> float:
    return max((abs(a - r) for a, r in zip(axes, rest)), default=0.0)
