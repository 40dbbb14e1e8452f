"""The scene's layout: objects, bin, obstacles and the spawn region, as plain validated values.

Pure data (no physics): :mod:`armcli.sim.world` builds the pymunk model from it and :mod:`armcli.sim.tasks` spawns
objects within it. Horizontal positions are ``(x, z)`` on the floor, heights are ``y``; metres throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from armcli.errors import FormatError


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


def _is_number(value) -> bool:
    return type(value) in (int, float) and abs(value) <= 1e300 and math.isfinite(value)


def _number_in(value, name: str, source: str, bounds: tuple[float, float] = (MIN_SIZE_M, MAX_SIZE_M)) -> float:
    lo, hi = bounds
    if not _is_number(value) or not lo <= value <= hi:
        raise FormatError(f"{source}: field '{name}': must be a number in [{lo:g}, {hi:g}], got {str(value)[:40]}")
    return float(value)


def _finite(value, name: str, source: str) -> float:
    if not _is_number(value) or abs(value) > MAX_SIZE_M:
        raise FormatError(
            f"{source}: field '{name}': must be a number in [-{MAX_SIZE_M:g}, {MAX_SIZE_M:g}], got {str(value)[:40]}"
        )
    return float(value)


def _table(data: dict, key: str, source: str) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise FormatError(f"{source}: field '{key}': missing or not a table")
    return value


def _only(table: dict, allowed: set[str], prefix: str, source: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise FormatError(
            f"{source}: field '{prefix}{unknown[0]}': unknown key (expected: {', '.join(sorted(allowed))})"
        )


def layout_from_mapping(data: dict, source: str = "<world>") -> WorldLayout:
    """Build a :class:`WorldLayout` from a world file's mapping, naming ``source`` and the field on error."""
    _only(
        data,
        {"format_version", "name", "object", "bin", "obstacle", "spawn", "floor_friction", "gravity_m_s2"},
        "",
        source,
    )
    if data.get("format_version") != 1:
        raise FormatError(
            f"{source}: field 'format_version': armcli reads version 1, got {data.get('format_version')!r}"
        )
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise FormatError(f"{source}: field 'name': must be a non-empty string")
    o = _table(data, "object", source)
    _only(o, {"shape", "radius_m", "height_m", "mass_kg"}, "object.", source)
    if o.get("shape") not in ("cylinder", "cone"):
        raise FormatError(f"{source}: field 'object.shape': must be 'cylinder' or 'cone', got {o.get('shape')!r}")
    obj = ObjectSpec(
        o["shape"],
        _number_in(o.get("radius_m"), "object.radius_m", source, (0.005, 1.0)),  # pymunk needs a real body
        _number_in(o.get("height_m"), "object.height_m", source, (0.005, 2.0)),
        _number_in(o.get("mass_kg"), "object.mass_kg", source, (0.001, 100.0)),
    )
    b = _table(data, "bin", source)
    keys = ("x_m", "z_m", "inner_half_x_m", "inner_half_z_m", "wall_thickness_m", "wall_height_m")
    _only(b, set(keys), "bin.", source)
    the_bin = Bin(
        _finite(b.get("x_m"), "bin.x_m", source),
        _finite(b.get("z_m"), "bin.z_m", source),
        *(_number_in(b.get(k), f"bin.{k}", source) for k in keys[2:]),
    )
    obstacles = []
    raw = data.get("obstacle", [])
    if not isinstance(raw, list):
        raise FormatError(f"{source}: field 'obstacle': must be an array of tables ([[obstacle]])")
    for i, ob in enumerate(raw):
        box_keys = ("x_m", "z_m", "half_x_m", "half_z_m", "height_m")
        if not isinstance(ob, dict):
            raise FormatError(f"{source}: field 'obstacle[{i}]': must be a table")
        _only(ob, set(box_keys), f"obstacle[{i}].", source)
        obstacles.append(
            Box(
                _finite(ob.get("x_m"), f"obstacle[{i}].x_m", source),
                _finite(ob.get("z_m"), f"obstacle[{i}].z_m", source),
                *(_number_in(ob.get(k), f"obstacle[{i}].{k}", source) for k in box_keys[2:]),
            )
        )
    s = _table(data, "spawn", source) if "spawn" in data else {}
    _only(s, {"min_distance_m", "max_distance_m", "min_yaw_rad", "max_yaw_rad"}, "spawn.", source)
    spawn = SpawnRegion(
        _number_in(s.get("min_distance_m", 0.35), "spawn.min_distance_m", source),
        _number_in(s.get("max_distance_m", 0.95), "spawn.max_distance_m", source),
        _number_in(s.get("min_yaw_rad", -1.2), "spawn.min_yaw_rad", source, (-math.pi, math.pi)),
        _number_in(s.get("max_yaw_rad", 1.2), "spawn.max_yaw_rad", source, (-math.pi, math.pi)),
    )
    if spawn.min_distance_m >= spawn.max_distance_m or spawn.min_yaw_rad >= spawn.max_yaw_rad:
        raise FormatError(f"{source}: field 'spawn': each minimum must be below its maximum")
    return WorldLayout(
        name=name,
        obj=obj,
        bin=the_bin,
        obstacles=tuple(obstacles),
        spawn=spawn,
        floor_friction=_number_in(data.get("floor_friction", 0.5), "floor_friction", source, (1e-3, 10.0)),
        gravity_m_s2=_number_in(data.get("gravity_m_s2", 9.81), "gravity_m_s2", source, (0.1, 100.0)),
    )


def layout_to_mapping(layout: WorldLayout) -> dict:
    """The inverse of :func:`layout_from_mapping` (for recording headers)."""

    def box(b: Box) -> dict:
        return {"x_m": b.x_m, "z_m": b.z_m, "half_x_m": b.half_x_m, "half_z_m": b.half_z_m, "height_m": b.height_m}

    return {
        "format_version": 1,
        "name": layout.name,
        "object": {
            "shape": layout.obj.shape,
            "radius_m": layout.obj.radius_m,
            "height_m": layout.obj.height_m,
            "mass_kg": layout.obj.mass_kg,
        },
        "bin": {
            "x_m": layout.bin.x_m,
            "z_m": layout.bin.z_m,
            "inner_half_x_m": layout.bin.inner_half_x_m,
            "inner_half_z_m": layout.bin.inner_half_z_m,
            "wall_thickness_m": layout.bin.wall_thickness_m,
            "wall_height_m": layout.bin.wall_height_m,
        },
        "obstacle": [box(b) for b in layout.obstacles],
        "spawn": {
            "min_distance_m": layout.spawn.min_distance_m,
            "max_distance_m": layout.spawn.max_distance_m,
            "min_yaw_rad": layout.spawn.min_yaw_rad,
            "max_yaw_rad": layout.spawn.max_yaw_rad,
        },
        "floor_friction": layout.floor_friction,
        "gravity_m_s2": layout.gravity_m_s2,
    }
