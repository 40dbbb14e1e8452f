"""The physical scene, simulated with pymunk: the only module of armcli that imports pymunk.

Model (top-down 2.5D): pymunk's plane is the floor, with pymunk's (x, y) = the world's (x, z) and no
gravity. Objects are dynamic circles held back by floor friction (a pivot and a gear joint to the static
body, with no bias and a force cap of mu m g). Bin walls and obstacles are static boxes. The end effector
is a kinematic circle driven by velocity toward where the arm puts it each tick; its contact with an object
is kept only while its centre is below the object's top, so it pushes an object it meets from the side.

Contacts pymunk cannot see (a kinematic end effector against static walls, a carried object against them)
are tested in 3D each tick: the end-effector sphere against each box, the carried cylinder against each
box. That includes the paper's sphere-overlap test and goes past it. A collision is counted when a contact
begins. A released object falls under gravity in closed form and lands in the bin, on its rim or on the
floor, where it stays as a dynamic body and can be picked again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from armcli.kinematics import ArmSpec
from armcli.sim.layout import Box, WorldLayout

EE_TYPE, OBJECT_TYPE, STATIC_TYPE = 1, 2, 3
EE_CATEGORY, OBJECT_CATEGORY = 0b01, 0b10
#: How close (m) the end-effector sphere must come to an object's surface for a pick to grab it.
GRAB_MARGIN_M = 0.01


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """Something that happened in the scene at simulation time ``t``.

    ``kind`` is ``collision`` (``who`` = ``end_effector`` or ``carried``, ``what`` = ``obstacle`` or
    ``bin_wall``), ``grab``, ``drop`` or ``landed`` (``what`` = ``bin``, ``rim`` or ``floor``).
    """

    t: float
    kind: str
    who: str = ""
    what: str = ""


def _box_distance(box: Box, x: float, y: float, z: float) -> float:
    """Distance from a point to a box standing on the floor (0 inside), m."""
    dx = max(abs(x - box.x_m) - box.half_x_m, 0.0)
    dz = max(abs(z - box.z_m) - box.half_z_m, 0.0)
    dy = max(y - box.height_m, -y, 0.0)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _circle_box_overlap(box: Box, x: float, z: float, radius: float) -> bool:
    dx = max(abs(x - box.x_m) - box.half_x_m, 0.0)
    dz = max(abs(z - box.z_m) - box.half_z_m, 0.0)
    return dx * dx + dz * dz < radius * radius


class World:
    """The scene: end effector, at most one object per trial, bin walls and obstacles.

    Parameters
    ----------
    arm : ArmSpec
        For the end-effector radius.
    layout : WorldLayout
    dt_s : float
        Fixed simulation step, s.
    """

    def __init__(self, arm: ArmSpec, layout: WorldLayout, dt_s: float) -> None:
        self.layout = layout
        self.dt_s = dt_s
        self.t = 0.0
        self.ee_radius = arm.end_effector_radius_m
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.collision_slop = 5e-4  # metre units: the default 0.1 is for pixels
        self.space.sleep_time_threshold = 0.5  # an object at rest costs nothing until something touches it
        self.ee_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.ee_shape = pymunk.Circle(self.ee_body, self.ee_radius)
        self.ee_shape.collision_type = EE_TYPE
        self.ee_shape.friction = 0.3
        self.space.add(self.ee_body, self.ee_shape)
        self.ee_y = 1.0
        self.ee_xz = (0.0, 0.0)
        self.ee_synced = True
        self.ee_velocity = (0.0, 0.0, 0.0)
        self.walls = layout.bin.walls()
        self.boxes: list[tuple[Box, str]] = [(w, "bin_wall") for w in self.walls]
        self.boxes += [(b, "obstacle") for b in layout.obstacles]
        grow = max(self.ee_radius, layout.obj.radius_m) + 0.001
        self.near_bounds = [
            (b.x_m - b.half_x_m - grow, b.x_m + b.half_x_m + grow, b.z_m - b.half_z_m - grow, b.z_m + b.half_z_m + grow)
            for b, _ in self.boxes
        ]
        for box, _ in self.boxes:
            shape = pymunk.Poly(
                self.space.static_body,
                [
                    (box.x_m - box.half_x_m, box.z_m - box.half_z_m),
                    (box.x_m + box.half_x_m, box.z_m - box.half_z_m),
                    (box.x_m + box.half_x_m, box.z_m + box.half_z_m),
                    (box.x_m - box.half_x_m, box.z_m + box.half_z_m),
                ],
                radius=0.005,
            )
            shape.collision_type = STATIC_TYPE
            shape.friction = 0.5
            self.space.add(shape)
        # The end effector meets an object's side only while its centre is below the object's top: its
        # collision mask is switched as it rises above that or comes down past it.
        self.ee_shape.filter = pymunk.ShapeFilter(categories=EE_CATEGORY, mask=0)
        self.ee_low = False
        self.object_body: pymunk.Body | None = None
        self.object_parts: tuple = ()
        self.carrying = False
        self.falling: tuple[float, float, float] | None = None  # (landing time, x, z)
        self.contacts: set[tuple[str, int]] = set()
        self._carried_xz = (0.0, 0.0)

    # -- objects --------------------------------------------------------------------------------------

    def spawn(self, x_m: float, z_m: float) -> None:
        """Put the trial's object on the floor at (x, z), removing any previous one."""
        self.remove_object()
        self._add_dynamic(x_m, z_m)

    def _add_dynamic(self, x_m: float, z_m: float) -> None:
        obj = self.layout.obj
        moment = pymunk.moment_for_circle(obj.mass_kg, 0.0, obj.radius_m)
        body = pymunk.Body(obj.mass_kg, moment)
        body.position = (x_m, z_m)
        shape = pymunk.Circle(body, obj.radius_m)
        shape.collision_type = OBJECT_TYPE
        shape.filter = pymunk.ShapeFilter(categories=OBJECT_CATEGORY)
        shape.friction = 0.5
        # Floor friction: joints to the static body that resist motion with at most the friction force.
        friction = self.layout.floor_friction * obj.mass_kg * self.layout.gravity_m_s2
        pivot = pymunk.PivotJoint(self.space.static_body, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = friction
        gear = pymunk.GearJoint(self.space.static_body, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = friction * obj.radius_m * 2.0 / 3.0
        self.space.add(body, shape, pivot, gear)
        self.object_body = body
        self.object_parts = (body, shape, pivot, gear)

    def remove_object(self) -> None:
        if self.object_parts:
            self.space.remove(*self.object_parts)
        self.object_body = None
        self.object_parts = ()
        self.carrying = False
        self.falling = None
        self.contacts = {c for c in self.contacts if c[0] != "carried"}

    def object_position(self) -> tuple[float, float, float] | None:
        """Where the object's base centre is, (x, y, z) in m (y > 0 while carried), or None."""
        if self.carrying:
            return (self._carried_xz[0], self._carried_bottom(), self._carried_xz[1])
        if self.falling is not None:
            return None
        if self.object_body is None:
            return None
        x, z = self.object_body.position
        return (x, 0.0, z)

    def _carried_bottom(self) -> float:
        return max(self.ee_y - self.ee_radius - self.layout.obj.height_m, 0.0)

    def touching(self) -> bool:
        """Whether the end-effector sphere is within :data:`GRAB_MARGIN_M` of the free object's surface."""
        if self.object_body is None or self.carrying or self.falling is not None:
            return False
        obj = self.layout.obj
        ox, oz = self.object_body.position
        ex, ez = self.ee_xz
        radial = max(math.hypot(ex - ox, ez - oz) - obj.radius_m, 0.0)
        vertical = max(self.ee_y - obj.height_m, -self.ee_y, 0.0)
        return math.hypot(radial, vertical) <= self.ee_radius + GRAB_MARGIN_M

    def pick(self) -> list[WorldEvent]:
        """Grab the object if the end effector touches it."""
        if not self.touching():
            return []
        self.space.remove(*self.object_parts)  # carried: it leaves the floor simulation until it lands
        self.object_body = None
        self.object_parts = ()
        self.carrying = True
        self._carried_xz = self.ee_xz
        return [WorldEvent(self.t, "grab")]

    def drop(self) -> list[WorldEvent]:
        """Release the carried object: it falls from its height with the end effector's velocity."""
        if not self.carrying:
            return []
        self.carrying = False
        self.contacts = {c for c in self.contacts if c[0] != "carried"}
        g = self.layout.gravity_m_s2
        vx, vy, vz = self.ee_velocity
        y0 = self._carried_bottom()
        fall = (vy + math.sqrt(vy * vy + 2.0 * g * y0)) / g
        x, z = self._carried_xz
        self.falling = (self.t + fall, x + vx * fall, z + vz * fall)
        return [WorldEvent(self.t, "drop")]

    def classify_landing(self, x: float, z: float) -> str:
        """``bin`` when the object's footprint lands inside the bin, ``rim`` on a wall, else ``floor``."""
        b, r = self.layout.bin, self.layout.obj.radius_m
        dx, dz = abs(x - b.x_m), abs(z - b.z_m)
        if dx <= b.inner_half_x_m - r and dz <= b.inner_half_z_m - r:
            return "bin"
        if any(_circle_box_overlap(w, x, z, r) for w in self.walls):
            return "rim"
        return "floor"

    def _land(self) -> list[WorldEvent]:
        if self.falling is None:
            return []
        _, x, z = self.falling
        where = self.classify_landing(x, z)
        self.falling = None
        events = [WorldEvent(self.t, "landed", what=where)]
        if where == "bin":
            self.remove_object()
            return events
        if where == "rim":
            # It topples off the wall it hit, to the outside: put it just clear of the bin.
            x, z = self._outside_bin(x, z)
        self._add_dynamic(x, z)
        return events

    def _outside_bin(self, x: float, z: float) -> tuple[float, float]:
        outer, r = self.layout.bin.outer(), self.layout.obj.radius_m
        dx, dz = x - outer.x_m, z - outer.z_m
        if abs(dx) / outer.half_x_m >= abs(dz) / outer.half_z_m:
            return outer.x_m + math.copysign(outer.half_x_m + r + 0.005, dx), z
        return x, outer.z_m + math.copysign(outer.half_z_m + r + 0.005, dz)

    # -- stepping -------------------------------------------------------------------------------------

    def place_end_effector(self, position_m: tuple[float, float, float]) -> None:
        """Put the end effector somewhere without moving through the scene (a reset)."""
        x, y, z = position_m
        self.ee_xz = (x, z)
        self.ee_y = y
        self.ee_velocity = (0.0, 0.0, 0.0)
        self.ee_body.position = (x, z)
        self.ee_body.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(self.ee_body)
        self.ee_synced = True

    def step(self, ee_target_m: tuple[float, float, float], t_s: float | None = None) -> list[WorldEvent]:
        """Advance one step with the end effector moving to ``ee_target_m`` (m) by the step's end.

        ``t_s`` is the simulation time at the end of the step (default: the last time plus ``dt_s``); the
        session passes ``tick * dt`` so that time never drifts by accumulated rounding.
        """
        dt = self.dt_s
        x, y, z = ee_target_m
        ex, ez = self.ee_xz
        if (
            x == ex
            and z == ez
            and y == self.ee_y
            and not self.ee_low
            and self.object_body is not None
            and self.object_body.is_sleeping
            and self.falling is None
            and not self.contacts
        ):
            self.t = self.t + dt if t_s is None else t_s  # nothing moves and nothing touches: nothing to do
            self.ee_velocity = (0.0, 0.0, 0.0)
            return []
        vx, vz = (x - ex) / dt, (z - ez) / dt
        self.ee_velocity = (vx, (y - self.ee_y) / dt, vz)
        self.ee_y = y
        self.ee_xz = (x, z)
        # Side contact only: with its centre above the object's top the sphere bears on the top face and
        # pushes nothing sideways; with its centre below, it meets the side and shoves the object.
        low = y < self.layout.obj.height_m
        if low != self.ee_low:
            self.ee_low = low
            self.ee_shape.filter = pymunk.ShapeFilter(categories=EE_CATEGORY, mask=OBJECT_CATEGORY if low else 0)
        body = self.object_body
        if body is not None and not (body.is_sleeping and self._far_from(body, x, z)):
            if not self.ee_synced:
                self.ee_body.position = (ex, ez)
            self.ee_body.velocity = (vx, vz)
            self.space.step(dt)
            self.ee_synced = True
        else:
            self.ee_synced = False  # nothing to push: the kinematic body catches up when next needed
        self.t = self.t + dt if t_s is None else t_s
        if self.carrying:
            self._carried_xz = (x, z)
        events = self._collisions(x, y, z)
        if self.falling is not None and self.t >= self.falling[0]:
            events += self._land()
        return events

    def _far_from(self, body: pymunk.Body, x: float, z: float) -> bool:
        """Whether the end effector is well clear of a resting object: stepping would change nothing."""
        ox, oz = body.position
        clear = self.ee_radius + self.layout.obj.radius_m + 0.05
        return (x - ox) ** 2 + (z - oz) ** 2 > clear * clear

    def _collisions(self, x: float, y: float, z: float) -> list[WorldEvent]:
        # Cheap rejection first: each box's footprint grown by the farthest reach (the sphere, or a carried
        # object hanging below it).
        near = [i for i, (x0, x1, z0, z1) in enumerate(self.near_bounds) if x0 <= x <= x1 and z0 <= z <= z1]
        if not near and not self.contacts:
            return []
        now: set[tuple[str, int]] = set()
        r = self.ee_radius
        for i in near:
            box = self.boxes[i][0]
            if _box_distance(box, x, y, z) < r:
                now.add(("end_effector", i))
            if self.carrying:
                bottom = self._carried_bottom()
                if bottom < box.height_m and _circle_box_overlap(box, x, z, self.layout.obj.radius_m):
                    now.add(("carried", i))
        if not now and not self.contacts:
            return []
        events = [
            WorldEvent(self.t, "collision", who=who, what=self.boxes[i][1]) for who, i in sorted(now - self.contacts)
        ]
        self.contacts = now
        return events
