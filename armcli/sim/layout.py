"""The scene's layout: objects, bin, obstacles and the spawn region, as plain validated values.

Pure data (no physics): :mod:`armcli.sim.world` builds the pymunk model from it and :mod:`armcli.sim.tasks`
spawns objects within it; :mod:`armcli.formats.world` reads and writes world files. Horizontal positions are
``(x, z)`` on the floor, heights are ``y``; metres throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Box:
    """An axis-aligned box standing on the floor: centre ``(x, z)``, half sizes, height, m."""

    x_m: float
    z_m: float
    half_x_m: float
    half_z_m: float
    height_m: float

    def contains(self, x: float, z: float, margin_m: float = 0.0) -> bool:
        """Whether the floor point (x, z) lies within the footprint grown by ``margin_m``."""
        return abs(x - self.x_m) <= self.half_x_m + margin_m and abs(z - self.z_m) <= self.half_z_m + margin_m


@dataclass(frozen=True)
class Bin:
    """An open box: inner footprint (centre, inner half sizes), wall thickness and height, m."""

    x_m: float
    z_m: float
    inner_half_x_m: float
    inner_half_z_m: float
    wall_thickness_m: float
    wall_height_m: float

    def walls(self) -> tuple[Box, Box, Box, Box]:
        """The four walls as boxes: -x, +x, -z, +z."""
        t, hx, hz, h = self.wall_thickness_m, self.inner_half_x_m, self.inner_half_z_m, self.wall_height_m
        return (
            Box(self.x_m - hx - t / 2, self.z_m, t / 2, hz + t, h),
            Box(self.x_m + hx + t / 2, self.z_m, t / 2, hz + t, h),
            Box(self.x_m, self.z_m - hz - t / 2, hx + t, t / 2, h),
            Box(self.x_m, self.z_m + hz + t / 2, hx + t, t / 2, h),
        )

    def outer(self) -> Box:
        t = self.wall_thickness_m
        return Box(self.x_m, self.z_m, self.inner_half_x_m + t, self.inner_half_z_m + t, self.wall_height_m)


@dataclass(frozen=True)
class ObjectSpec:
    """The objects to grab: upright cylinders (or cones, whose footprint is their base) on the floor."""

    shape: str
    radius_m: float
    height_m: float
    mass_kg: float


@dataclass(frozen=True)
class SpawnRegion:
    """Where objects appear: an annulus sector around the base (distance and yaw of the floor point)."""

    min_distance_m: float
    max_distance_m: float
    min_yaw_rad: float
    max_yaw_rad: float


@dataclass(frozen=True)
class WorldLayout:
    """Everything :mod:`armcli.sim.world` and :mod:`armcli.sim.tasks` need to build and populate a scene."""

    name: str
    obj: ObjectSpec
    bin: Bin
    obstacles: tuple[Box, ...] = field(default_factory=tuple)
    spawn: SpawnRegion = SpawnRegion(0.35, 0.95, -1.2, 1.2)
    floor_friction: float = 0.5
    gravity_m_s2: float = 9.81

    def blocked(self, x: float, z: float, margin_m: float) -> bool:
        """Whether a floor point is inside the bin or an obstacle, grown by ``margin_m``."""
        if self.bin.outer().contains(x, z, margin_m):
            return True
        return any(box.contains(x, z, margin_m) for box in self.obstacles)


#: The range of a world's sizes and coordinates, m: a scene of millimetres to a kilometre.
MIN_SIZE_M, MAX_SIZE_M = 1e-3, 1e3
