"""World files (TOML, format version 1): the scene's object, bin, obstacles and spawn region, read into a
:class:`~armcli.sim.layout.WorldLayout` with every field checked (:class:`~armcli.formats.fields.Fields`),
and written back as a mapping (a recording's header keeps the world by value).

Examples
--------
>>> from armcli.formats.toml_files import load_world
>>> layout = load_world()
>>> layout_from_mapping(layout_to_mapping(layout)) == layout
True
"""

from __future__ import annotations

import math

from armcli.formats.fields import Fields
from armcli.sim.layout import MAX_SIZE_M, MIN_SIZE_M, Bin, Box, ObjectSpec, SpawnRegion, WorldLayout

_WORLD_KEYS = ("format_version", "name", "object", "bin", "obstacle", "spawn", "floor_friction", "gravity_m_s2")
_BOX_KEYS = ("x_m", "z_m", "half_x_m", "half_z_m", "height_m")
_BIN_KEYS = ("x_m", "z_m", "inner_half_x_m", "inner_half_z_m", "wall_thickness_m", "wall_height_m")


def _size(fields: Fields, key: str, default=None, low: float = MIN_SIZE_M, high: float = MAX_SIZE_M) -> float:
    from armcli.formats.fields import REQUIRED

    return fields.number(key, REQUIRED if default is None else default, low=low, high=high)


def _place(fields: Fields, key: str) -> float:
    return fields.number(key, low=-MAX_SIZE_M, high=MAX_SIZE_M)


def layout_from_mapping(data: dict, source: str = "<world>") -> WorldLayout:
    """Build a :class:`WorldLayout` from a world file's mapping, naming ``source`` and the field on error."""
    fields = Fields(data, source)
    fields.only(_WORLD_KEYS)
    if data.get("format_version") != 1:
        raise fields.fail("format_version", f"armcli reads version 1, got {data.get('format_version')!r}")
    spawn = _spawn(fields.sub("spawn", {}))
    return WorldLayout(
        name=fields.text("name", longest=200),
        obj=_object(fields.sub("object")),
        bin=_bin(fields.sub("bin")),
        obstacles=_obstacles(fields),
        spawn=spawn,
        floor_friction=_size(fields, "floor_friction", 0.5, 1e-3, 10.0),
        gravity_m_s2=_size(fields, "gravity_m_s2", 9.81, 0.1, 100.0),
    )


def _object(o: Fields) -> ObjectSpec:
    o.only(("shape", "radius_m", "height_m", "mass_kg"))
    return ObjectSpec(
        o.choice("shape", ("cylinder", "cone")),
        _size(o, "radius_m", low=0.005, high=1.0),  # pymunk needs a real body
        _size(o, "height_m", low=0.005, high=2.0),
        _size(o, "mass_kg", low=0.001, high=100.0),
    )


def _bin(b: Fields) -> Bin:
    b.only(_BIN_KEYS)
    return Bin(_place(b, "x_m"), _place(b, "z_m"), *(_size(b, k) for k in _BIN_KEYS[2:]))


def _obstacles(fields: Fields) -> tuple[Box, ...]:
    raw = fields.data.get("obstacle", [])
    if not isinstance(raw, list):
        raise fields.fail("obstacle", "must be an array of tables ([[obstacle]])")
    boxes = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise fields.fail(f"obstacle[{i}]", "must be a table")
        box = Fields(entry, fields.where, f"obstacle[{i}].")
        box.only(_BOX_KEYS)
        boxes.append(Box(_place(box, "x_m"), _place(box, "z_m"), *(_size(box, k) for k in _BOX_KEYS[2:])))
    return tuple(boxes)


def _spawn(s: Fields) -> SpawnRegion:
    s.only(("min_distance_m", "max_distance_m", "min_yaw_rad", "max_yaw_rad"))
    spawn = SpawnRegion(
        _size(s, "min_distance_m", 0.35),
        _size(s, "max_distance_m", 0.95),
        _size(s, "min_yaw_rad", -1.2, -math.pi, math.pi),
        _size(s, "max_yaw_rad", 1.2, -math.pi, math.pi),
    )
    if spawn.min_distance_m >= spawn.max_distance_m or spawn.min_yaw_rad >= spawn.max_yaw_rad:
        raise s.error(f"{s.where}: field 'spawn': each minimum must be below its maximum")
    return spawn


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
