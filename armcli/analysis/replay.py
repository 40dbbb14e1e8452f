"""A session's replay as frames for a viewer: the session is run again from its recording's plan (the
session builder's, as ``armcli session --recording`` runs it, so what is shown is what was measured),
sampled at a fixed rate. A continued session's segments play one after the other on one timeline.

A plan in, plain lists out (positions in mm and angles in mrad, as integers, so that the page stays small).
"""

from __future__ import annotations

import math

from armcli.events import Gesture, HandSample, JoyAxis, JoyButton, KeyDown, KeyUp, Speech
from armcli.interfaces.depth import DepthSettings, cell_of
from armcli.kinematics import joint_positions
from armcli.study.build import SessionPlan, run_plan


def replay_frames(plan: SessionPlan, fps: float = 30.0) -> dict:
    """Run the session of a replay ``plan`` (:func:`armcli.study.build.plan_replay`) and sample it ``fps``
    times a second; each later segment's times follow on from the end of the one before.

    Returns a mapping for the page: ``frames`` (t s, trial, the elbow, wrist and end effector and the ball in
    mm, the object's centre in mm or None, carrying, the joint angles in mrad, and the index of the input shown
    in ``inputs``), ``marks`` (trial start, grab, drop, timeout, failed grab, collision and landing, s),
    ``trials`` (the trial records) and the scene (bin, object size), plus ``fps``.
    """
    if not 1.0 <= fps <= 120.0:
        raise ValueError(f"fps must be from 1 to 120, got {fps!r}")
    if plan.replayed is None:
        raise ValueError("replay_frames replays a recording's plan (plan_replay)")
    config = plan.config
    sampler = _Sampler(plan, 1.0 / fps)
    run = run_plan(plan, observer=sampler)
    events, moments, records = _one_timeline(run)
    samples = sampler.samples
    captions = input_captions(events, [s["t"] for s in samples], config.interface, plan.settings)
    table: dict[str, int] = {}  # each distinct caption once; a frame holds its index
    for sample, caption in zip(samples, captions):
        sample["input"] = table.setdefault(caption, len(table))
    trials = [
        {
            "trial": r.trial,
            "time_s": round(r.task_time_s, 3),
            "success": r.success,
            "collisions": r.collisions,
            "pick_commands": r.pick_commands,
        }
        for r in run.trials
    ]
    return {
        "fps": fps,
        "interface": config.interface,
        "task": config.rules.task,
        "participant": config.participant,
        "frames": samples,
        "inputs": list(table),
        "marks": _marks(records, moments),
        "trials": trials,
        "scene": _scene(plan.arm, plan.layout),
    }


class _Sampler:
    """The observer that samples the scene every ``period`` s; a segment's time starts again from 0, so it
    follows on from the last tick of the segment before."""

    def __init__(self, plan: SessionPlan, period: float) -> None:
        self.arm, self.layout, self.period = plan.arm, plan.layout, period
        self.samples: list[dict] = []
        self.next_t = self.last = self.offset = 0.0

    def __call__(self, t, trial, controller, world) -> bool:
        if t < self.last:
            self.offset += self.last
        self.last = t
        t += self.offset
        if t + 1e-9 < self.next_t:
            return False
        self.next_t += self.period
        points = joint_positions(self.arm, controller.pose)
        obj = None
        if world.object_body is not None:
            ox, oz = world.object_body.position
            obj = [round(1000 * ox), round(500 * self.layout.obj.height_m), round(1000 * oz)]
        self.samples.append(
            {
                "t": round(t, 3),
                "trial": trial,
                "arm": [[round(1000 * v) for v in p] for p in points[2:]],  # elbow, wrist, end effector
                "ball": [round(1000 * v) for v in controller.ball],
                "object": obj,
                "carrying": bool(world.carrying),
                "q": [round(1000 * a) for a in controller.pose],
            }
        )
        return False


def _one_timeline(run) -> tuple[list, list, list]:
    """Every segment's events, moments and (record, segment start) on one timeline."""
    offsets: list[float] = []
    events: list = []
    moments: list = []
    for part in run.parts:
        start = float(sum(p.simulated_s for p in run.parts[: len(offsets)]))
        offsets.append(start)
        events += [e._replace(t=e.t + start) for e in part.events]
        moments += [(t + start, trial, what) for t, trial, what in part.moments]
    records = [(record, start) for part, start in zip(run.parts, offsets) for record in part.trials]
    return events, moments, records


def _marks(records: list, moments: list) -> list[dict]:
    """Trial starts, drops and timeouts from the records; grabs, failed grabs, collisions and landings from
    the moments; in time order."""
    marks: list[dict] = []
    for record, start in records:
        marks.append({"trial": record.trial, "kind": "start", "t": round(start + record.spawn_time_s, 3)})
        if math.isfinite(record.drop_time_s):
            marks.append({"trial": record.trial, "kind": "drop", "t": round(start + record.drop_time_s, 3)})
        if record.timeout:
            end = start + record.spawn_time_s + record.task_time_s
            marks.append({"trial": record.trial, "kind": "timeout", "t": round(end, 3)})
    kinds = {"grab": "grab", "failed grab": "failed", "collision": "collision"}
    marks += [
        {"trial": trial, "kind": kinds.get(what, "landed"), "t": round(t, 3), "what": what}
        for t, trial, what in moments
    ]
    marks.sort(key=lambda m: float(m["t"]))
    return marks


def view_scene(arm, layout) -> dict:
    """What the 3D renderer (the station's ``scene.js``) draws that does not move, in m: the bin (centre x,
    z, inner half-widths, wall thickness and height), the obstacles, the object (radius, height, shape)
    and the end effector's radius. The station's page and the replay page both draw from it."""
    b = layout.bin
    return {
        "bin": [b.x_m, b.z_m, b.inner_half_x_m, b.inner_half_z_m, b.wall_thickness_m, b.wall_height_m],
        "obstacles": [[o.x_m, o.z_m, o.half_x_m, o.half_z_m, o.height_m] for o in layout.obstacles],
        "object": [layout.obj.radius_m, layout.obj.height_m, layout.obj.shape],
        "ee_radius": arm.end_effector_radius_m,
    }


def _scene(arm, layout) -> dict:
    b = layout.bin
    return {
        "bin": [round(1000 * v) for v in (b.x_m, b.z_m, b.inner_half_x_m, b.inner_half_z_m, b.wall_height_m)],
        "object_radius": round(1000 * layout.obj.radius_m),
        "object_height": round(1000 * layout.obj.height_m),
        "ee_radius": round(1000 * arm.end_effector_radius_m),
        "obstacles": [
            [round(1000 * v) for v in (o.x_m, o.z_m, o.half_x_m, o.half_z_m, o.height_m)] for o in layout.obstacles
        ],
        "shoulder": [round(1000 * v) for v in joint_positions(arm, [0.0, 0.0, 0.0, 0.0])[1]],
        "view": view_scene(arm, layout),
    }


def input_captions(events: list, times: list[float], interface: str, settings=None) -> list[str]:
    """What the operator was doing at each time: keys held; the stick's deflection and the selected joint;
    the hand's cell in the camera's 3x3x3 grid (of ``settings``' box, default the paper's); the last spoken
    word or gesture (for two seconds)."""
    held: set[str] = set()
    stick, joint, hand, said, said_t = [0.0, 0.0], 1, None, "", -math.inf
    out, i = [], 0
    ordered = sorted(events, key=lambda e: e.t)
    for t in times:
        while i < len(ordered) and ordered[i].t <= t:
            e = ordered[i]
            if isinstance(e, KeyDown):
                held.add(e.key)
            elif isinstance(e, KeyUp):
                held.discard(e.key)
            elif isinstance(e, JoyAxis):
                stick[0 if e.axis == "x" else 1] = e.value
            elif isinstance(e, JoyButton) and e.pressed:
                joint = e.button if e.button in (1, 2, 3) else joint
                if e.button == 4:
                    said, said_t = "button 4 (grip)", e.t
            elif isinstance(e, HandSample):
                hand = (e.x, e.y, e.z)
            elif isinstance(e, Speech):
                said, said_t = f'said "{e.token}"', e.t
            elif isinstance(e, Gesture):
                said, said_t = f"gesture {e.name}", e.t
            i += 1
        parts = []
        if interface == "keyboard":
            parts.append("keys: " + (" ".join(sorted(held)) or "none"))
        elif interface == "joystick":
            parts.append(f"stick x {stick[0]:+.2f} y {stick[1]:+.2f}, joint {joint}")
        elif hand is not None:
            st = settings if isinstance(settings, DepthSettings) else DepthSettings()
            cell = [cell_of(v, r) for v, r in zip(hand, (st.x_range_m, st.y_range_m, st.z_range_m))]
            where = "centre (stop)" if cell == [0, 0, 0] else "cell " + " ".join(f"{c:+d}" for c in cell)
            parts.append(f"hand in {where}")
        if said and t - said_t < 2.0:
            parts.append(said)
        out.append("; ".join(parts))
    return out
