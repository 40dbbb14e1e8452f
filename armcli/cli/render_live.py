"""The terminal's live view: top and side views of the scene in characters, the trial clock, pushed into a
rich Live display (the live session's and a terminal replay's screen; :mod:`.render` draws the rest)."""

from __future__ import annotations

import math

from rich.text import Text

from armcli.cli.render import make_console


def _grid(width: int, height: int) -> list[list[str]]:
    return [[" "] * width for _ in range(height)]


def _plot(grid, x: float, y: float, extent: tuple[float, float, float, float], ch: str) -> None:
    x0, x1, y0, y1 = extent
    h, w = len(grid), len(grid[0])
    col = int(round((x - x0) / (x1 - x0) * (w - 1)))
    row = int(round((y1 - y) / (y1 - y0) * (h - 1)))
    if 0 <= row < h and 0 <= col < w:
        grid[row][col] = ch


def live_view(t: float, trial: int, trials: int, spawn_t: float, controller, world, arm, layout):
    """The live screen: a top view (x right, z down the screen) and a side view in the arm's plane, the
    trial clock and the keys."""

    from rich.columns import Columns
    from rich.panel import Panel

    from armcli.kinematics import joint_positions

    points = joint_positions(arm, controller.pose)
    reach = arm.reach_m + 0.1
    top, side = _grid(41, 21), _grid(41, 21)
    top_extent = (-reach, reach, -reach, reach)
    for box in layout.obstacles:
        for dx in (-box.half_x_m, 0.0, box.half_x_m):
            for dz in (-box.half_z_m, 0.0, box.half_z_m):
                _plot(top, box.x_m + dx, -(box.z_m + dz), top_extent, "#")
    for wall in layout.bin.walls():
        for f in (-1.0, -0.5, 0.0, 0.5, 1.0):
            _plot(top, wall.x_m + f * wall.half_x_m, -(wall.z_m + f * wall.half_z_m), top_extent, "+")
    obj = world.object_position()
    yaw = controller.pose[0]
    side_extent = (-reach, reach, 0.0, reach + arm.base_height_m)
    for a, b in zip(points[:-1], points[1:]):
        for f in [i / 8 for i in range(9)]:
            p = a + (b - a) * f
            _plot(top, p[0], -p[2], top_extent, ".")
            r = p[0] * math.cos(yaw) - p[2] * math.sin(yaw)
            _plot(side, r, p[1], side_extent, ".")
    ball = controller.ball
    _plot(top, ball[0], -ball[2], top_extent, "o")
    _plot(side, ball[0] * math.cos(yaw) - ball[2] * math.sin(yaw), ball[1], side_extent, "o")
    end = points[-1]
    _plot(top, end[0], -end[2], top_extent, "@")
    _plot(side, end[0] * math.cos(yaw) - end[2] * math.sin(yaw), end[1], side_extent, "@")
    if obj is not None:
        _plot(top, obj[0], -obj[2], top_extent, "X")
        _plot(side, obj[0] * math.cos(yaw) - obj[2] * math.sin(yaw), obj[1] + layout.obj.height_m / 2, side_extent, "X")
    for c in range(41):
        side[-1][c] = "_" if side[-1][c] == " " else side[-1][c]
    views = Columns(
        [
            Panel(Text("\n".join("".join(r) for r in top)), title="top (x right, z down)"),
            Panel(Text("\n".join("".join(r) for r in side)), title="side (arm plane)"),
        ]
    )
    status = (
        f"trial {trial}/{trials}   time {t - spawn_t:5.1f} s   "
        f"{'carrying' if world.carrying else 'empty'}   "
        "W/S up/down  A/D left/right  Z/X near/far  E pick  Q drop  arrows/PgUp/PgDn camera  Esc Esc stop"
    )
    from rich.console import Group

    return Group(views, Text(status))


class LiveScreen:
    """A rich Live display on stdout that :func:`live_view` frames are pushed into."""

    def __init__(self, arm, layout, trials: int) -> None:
        from rich.live import Live

        self.arm, self.layout, self.trials = arm, layout, trials
        self.live = Live(auto_refresh=False, console=make_console(), transient=False)
        self.spawn_t = 0.0
        self.trial = 0

    def __enter__(self):
        self.live.__enter__()
        return self

    def __exit__(self, *exc):
        return self.live.__exit__(*exc)

    def draw(self, t: float, trial: int, controller, world) -> None:
        if trial != self.trial:
            self.trial, self.spawn_t = trial, t
        self.live.update(
            live_view(t, trial, self.trials, self.spawn_t, controller, world, self.arm, self.layout), refresh=True
        )
