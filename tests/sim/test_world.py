"""The pymunk scene: pushing, grabbing, dropping (bin, rim, floor), collision counts, determinism."""

from __future__ import annotations

import math

import pytest

from armcli.formats.toml_files import load_arm, load_world
from armcli.sim.world import World

ARM = load_arm()
LAYOUT = load_world()
DT = 1.0 / 60.0
R = ARM.end_effector_radius_m
H = LAYOUT.obj.height_m


def move(world: World, start, end, seconds: float, t0: float = 0.0):
    """Drive the end effector in a straight line; returns all world events and the end time."""
    steps = max(int(round(seconds / DT)), 1)
    events = []
    for k in range(1, steps + 1):
        f = k / steps
        point = tuple(a + (b - a) * f for a, b in zip(start, end))
        events += world.step(point, t0 + k * DT)
    return events, t0 + steps * DT


def fresh(x=0.6, z=0.0):
    world = World(ARM, LAYOUT, DT)
    world.place_end_effector((0.3, 0.5, 0.0))
    world.spawn(x, z)
    return world


def test_end_effector_pushes_an_object_at_its_height():
    world = fresh()
    move(world, (0.45, H / 2, 0.0), (0.70, H / 2, 0.0), 1.0)
    x, _, _ = world.object_position()
    assert x > 0.6 + 0.02  # pushed along +x


def test_end_effector_above_the_object_does_not_push_it():
    world = fresh()
    move(world, (0.45, H + R + 0.01, 0.0), (0.75, H + R + 0.01, 0.0), 1.0)
    assert world.object_position()[:1] == (0.6,)


def test_pick_grabs_only_when_touching():
    world = fresh()
    world.place_end_effector((0.6, H + R + 0.05, 0.0))
    assert world.pick() == []
    world.place_end_effector((0.6, H + R + 0.005, 0.0))
    events = world.pick()
    assert [e.kind for e in events] == ["grab"] and world.carrying


def carry_to(world, point, t0=0.0):
    world.place_end_effector((0.6, H + R, 0.0))
    assert world.pick()
    events, t = move(world, (0.6, H + R, 0.0), point, 1.5, t0)
    return events, t


def drop_and_wait(world, t):
    """Hold still for a moment (a moving hand throws the object), drop, and wait for the landing."""
    _, t = move(world, world_ee(world), world_ee(world), 0.1, t)
    events = world.drop()
    more, t = move(world, world_ee(world), world_ee(world), 1.0, t)
    return events + more


def world_ee(world):
    x, z = world.ee_xz
    return (x, world.ee_y, z)


def test_drop_over_the_bin_lands_in_it():
    world = fresh()
    b = LAYOUT.bin
    _, t = carry_to(world, (b.x_m, 0.45, b.z_m))
    events = drop_and_wait(world, t)
    landed = [e for e in events if e.kind == "landed"]
    assert [e.what for e in landed] == ["bin"]
    # It fell from the carried height: t = sqrt(2 y0 / g) after the drop (the hand was still).
    drop_t = next(e.t for e in events if e.kind == "drop")
    y0 = 0.45 - R - H
    assert landed[0].t - drop_t == pytest.approx(math.sqrt(2 * y0 / 9.81), abs=DT)
    assert world.object_position() is None


def test_drop_outside_stays_on_the_floor_and_can_be_picked_again():
    world = fresh()
    _, t = carry_to(world, (0.7, 0.4, -0.2))
    events = drop_and_wait(world, t)
    assert [e.what for e in events if e.kind == "landed"] == ["floor"]
    x, y, z = world.object_position()
    assert (x, y, z) == pytest.approx((0.7, 0.0, -0.2), abs=1e-6)
    world.place_end_effector((x, H + R, z))
    assert world.pick()


def test_a_moving_hand_throws_the_object():
    world = fresh()
    world.place_end_effector((0.6, H + R, 0.0))
    world.pick()
    move(world, (0.6, H + R, 0.0), (0.6, 0.4, 0.0), 0.5)
    # Moving at 0.5 m/s along +x at the release.
    move(world, (0.6, 0.4, 0.0), (0.6 + 0.5 * DT, 0.4, 0.0), DT, 0.5)
    world.drop()
    fall = math.sqrt(2 * (0.4 - R - H) / 9.81)
    _, x, z = world.falling
    assert x == pytest.approx(0.6 + 0.5 * DT + 0.5 * fall, abs=1e-9) and z == pytest.approx(0.0, abs=1e-12)


def test_drop_on_the_rim_counts_as_a_miss_and_ends_outside():
    world = fresh()
    b = LAYOUT.bin
    wall_x = b.x_m + b.inner_half_x_m + b.wall_thickness_m / 2
    _, t = carry_to(world, (wall_x, 0.45, b.z_m))
    events = drop_and_wait(world, t)
    assert [e.what for e in events if e.kind == "landed"] == ["rim"]
    x, _, z = world.object_position()
    assert not LAYOUT.bin.outer().contains(x, z)


def test_collisions_with_obstacles_and_walls_are_counted_once_per_contact():
    world = fresh()
    ob = LAYOUT.obstacles[0]
    start = (ob.x_m - 0.3, ob.height_m / 2, ob.z_m)
    end = (ob.x_m + 0.3, ob.height_m / 2, ob.z_m)
    events, t = move(world, start, end, 1.0)
    hits = [e for e in events if e.kind == "collision"]
    assert [(e.who, e.what) for e in hits] == [("end_effector", "obstacle")]
    events, _ = move(world, end, start, 1.0, t)
    assert len([e for e in events if e.kind == "collision"]) == 1
    # Above the obstacle: no contact.
    events, _ = move(
        world, (start[0], ob.height_m + R + 0.01, start[2]), (end[0], ob.height_m + R + 0.01, end[2]), 1.0, t
    )
    assert not [e for e in events if e.kind == "collision"]


def test_a_carried_object_hitting_a_wall_is_counted():
    world = fresh()
    b = LAYOUT.bin
    # Carry the object low, its bottom below the wall top, across the bin's -x wall.
    height = R + H + 0.05
    _, t = carry_to(world, (b.x_m - 0.3, height, b.z_m))
    events, _ = move(world, (b.x_m - 0.3, height, b.z_m), (b.x_m, height, b.z_m), 1.0, t)
    whos = {e.who for e in events if e.kind == "collision"}
    assert "carried" in whos


def test_same_inputs_give_bit_identical_results():
    def run():
        world = fresh(0.55, 0.05)
        move(world, (0.40, H / 2, 0.0), (0.75, H / 2, 0.1), 2.0)
        return world.object_position(), tuple(world.object_body.velocity)

    assert run() == run()
