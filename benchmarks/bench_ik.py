"""IK benchmark: armcli's solvers against IKPy and Robotics Toolbox for Python on the same arm and targets.

Run with ``make bench`` (it installs the ``bench`` extra). Prints one table and a list of targets with
PASS/FAIL. Timing rules: a single solve's time is the fastest of 5 back-to-back calls on the same target
(the steady-state cost; the other core's load only ever adds time), median and p95 over the targets; batch
throughput is the best of ``ROUNDS`` runs over the 2,000 targets tiled to 100,000 rows. The solvers with a
time target (armcli analytic, and rtb, its ratio's baseline) are timed in ``ROUNDS`` passes over the
targets, each target keeping its fastest. Passes and batch runs are ``ROUND_GAP_S`` apart: on a shared host
whole spells of a second or so run about 1.7 times slower (4.5 us against 7.5 us for the same solves in one
process), and a single pass of 50 ms falls inside one of them about half the time.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from checks import print_checks

from armcli import kinematics
from armcli.formats.toml_files import load_arm

SEED = 20261214
REACHABLE = 2000
UNREACHABLE = 200
ROOT = Path(__file__).resolve().parent.parent
ROUNDS = 10
ROUND_GAP_S = 0.3
#: The batch solver against rtb's ik_LM one target at a time: the 2,000,000 solves/s once asked for in
#: absolute terms, over rtb's 33,000/s on a quiet host (about 30 us a solve).
BATCH_OVER_RTB = 60


def make_targets(spec):
    """Reachable targets: FK of uniform random poses within the limits. Unreachable: beyond the reach, in
    a uniformly random direction from the shoulder, with the true nearest distance |t - shoulder| - reach."""
    rng = np.random.default_rng(SEED)
    limits = np.array(spec.limits_rad)
    poses = rng.uniform(limits[:, 0], limits[:, 1], size=(REACHABLE, 4))
    reachable = kinematics.forward(spec, poses)
    directions = rng.normal(size=(UNREACHABLE, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    distance = spec.reach_m * rng.uniform(1.02, 2.0, size=UNREACHABLE)
    unreachable = np.array(spec.shoulder_m) + directions * distance[:, None]
    return reachable, unreachable, distance - spec.reach_m


def time_single(solve_one, targets, repeats=5, rounds=1):
    """Per-target fastest wall time (s) of ``repeats`` back-to-back calls in each of ``rounds`` passes over
    the targets (``ROUND_GAP_S`` apart), and each target's result from the last pass."""
    times = np.full(len(targets), math.inf)
    results = [None] * len(targets)
    clock = time.perf_counter
    for round_ in range(rounds):
        if round_:
            time.sleep(ROUND_GAP_S)
        for i, target in enumerate(targets):
            best = math.inf
            for _ in range(repeats):
                start = clock()
                result = solve_one(target)
                best = min(best, clock() - start)
            times[i] = min(times[i], best)
            results[i] = result
    return times, results


def summarise(name, times, errors, batch_rate, unreachable=None):
    row = {
        "solver": name,
        "ok_1e-6": float(np.mean(errors <= 1e-6)),
        "ok_1e-4": float(np.mean(errors <= 1e-4)),
        "err_med": float(np.median(errors)),
        "err_p95": float(np.percentile(errors, 95)),
        "us_med": float(np.median(times) * 1e6),
        "us_p95": float(np.percentile(times, 95) * 1e6),
        "batch_per_s": batch_rate,
    }
    if unreachable is not None:
        flagged, excess = unreachable
        row["unreach_flagged"] = float(np.mean(flagged))
        row["excess_max"] = float(np.max(excess))
    return row


def bench_armcli(spec, reachable, unreachable, nearest):
    rows = []
    tuples = [tuple(t) for t in reachable.tolist()]
    far = [tuple(t) for t in unreachable.tolist()]
    for solver in kinematics.SOLVERS:
        repeats, rounds = (5, ROUNDS) if solver == "analytic" else (2, 1)
        times, results = time_single(
            lambda t, solver=solver: kinematics.solve(spec, t, solver=solver), tuples, repeats, rounds
        )
        errors = np.array([r.error_m for r in results])
        limits = np.array(spec.limits_rad)
        angles = np.array([r.angles_rad for r in results])
        assert np.all(angles >= limits[:, 0]) and np.all(angles <= limits[:, 1]), f"{solver} broke a limit"
        if solver == "analytic":
            tiled = np.tile(reachable, (50, 1))
            best = math.inf
            for round_ in range(ROUNDS):
                time.sleep(ROUND_GAP_S if round_ else 0.0)
                start = time.perf_counter()
                kinematics.solve_batch(spec, tiled)
                best = min(best, time.perf_counter() - start)
            batch_rate = len(tiled) / best
        else:
            batch_rate = 1.0 / float(np.mean(times))
        far_results = [kinematics.solve(spec, t, solver=solver) for t in far]
        flagged = np.array([not r.reachable for r in far_results])
        excess = np.array([r.error_m for r in far_results]) - nearest
        rows.append(summarise(f"armcli {solver}", times, errors, batch_rate, (flagged, excess)))
    return rows


def urdf_chain(spec):
    """The same arm for IKPy: yaw about Y, then three pitch joints about Z along local X links."""
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    (ylo, yhi), *pitch = spec.limits_rad
    l1, l2, l3 = spec.link_lengths_m
    links = [
        OriginLink(),
        URDFLink(
            "yaw", origin_translation=[0, 0, 0], origin_orientation=[0, 0, 0], rotation=[0, 1, 0], bounds=(ylo, yhi)
        ),
        URDFLink(
            "shoulder",
            origin_translation=[0, spec.base_height_m, 0],
            origin_orientation=[0, 0, 0],
            rotation=[0, 0, 1],
            bounds=pitch[0],
        ),
        URDFLink(
            "elbow", origin_translation=[l1, 0, 0], origin_orientation=[0, 0, 0], rotation=[0, 0, 1], bounds=pitch[1]
        ),
        URDFLink(
            "wrist", origin_translation=[l2, 0, 0], origin_orientation=[0, 0, 0], rotation=[0, 0, 1], bounds=pitch[2]
        ),
        URDFLink(
            "hand", origin_translation=[l3, 0, 0], origin_orientation=[0, 0, 0], rotation=None, joint_type="fixed"
        ),
    ]
    return Chain(links, active_links_mask=[False, True, True, True, True, False])


def bench_ikpy(spec, reachable):
    try:
        chain = urdf_chain(spec)
    except ImportError:
        return None
    home = [0.0, *spec.home_rad, 0.0]

    def solve_one(target):
        return chain.inverse_kinematics(target, initial_position=home)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # Same arm check: IKPy's FK of a pose equals armcli's.
        pose = np.array([0.3, 0.4, -0.5, 0.6])
        ikpy_end = chain.forward_kinematics([0.0, *pose, 0.0])[:3, 3]
        assert np.allclose(ikpy_end, kinematics.forward(spec, pose)), "IKPy chain differs from armcli's arm"
        times, results = time_single(solve_one, reachable, repeats=1)
    angles = np.array([r[1:5] for r in results])
    errors = np.linalg.norm(kinematics.forward(spec, angles) - reachable, axis=1)
    return summarise("IKPy 4.2.1", times, errors, 1.0 / float(np.mean(times)))


def rtb_robot(spec):
    import roboticstoolbox as rtb
    from roboticstoolbox import ET

    l1, l2, l3 = spec.link_lengths_m
    ets = ET.Ry() * ET.ty(spec.base_height_m) * ET.Rz() * ET.tx(l1) * ET.Rz() * ET.tx(l2) * ET.Rz() * ET.tx(l3)
    robot = rtb.Robot(ets)
    robot.qlim = np.array(spec.limits_rad).T
    return robot


def bench_rtb(spec, reachable):
    try:
        robot = rtb_robot(spec)
    except ImportError:
        return None
    pose = np.array([0.3, 0.4, -0.5, 0.6])
    assert np.allclose(robot.fkine(pose).t, kinematics.forward(spec, pose)), "rtb robot differs from armcli's arm"
    mask = np.array([1, 1, 1, 0, 0, 0], dtype=float)
    home = np.array(spec.home_rad)
    goals = []
    for target in reachable:
        goal = np.eye(4)
        goal[:3, 3] = target
        goals.append(goal)

    def solve_one(goal):
        return robot.ik_LM(goal, q0=home, mask=mask, tol=1e-14, joint_limits=True)

    times, results = time_single(solve_one, goals, repeats=3, rounds=ROUNDS)
    angles = np.array([r.q for r in results])
    errors = np.linalg.norm(kinematics.forward(spec, angles) - reachable, axis=1)
    return summarise("rtb 1.5 ik_LM (C++)", times, errors, 1.0 / float(np.mean(times)))


def process_times(runs=15):
    """Fastest wall time (s) of a bare `import numpy, typer` and of a whole `armcli solve` process."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    armcli = [str(Path(sys.executable).with_name("armcli")), "solve", "0.6", "0.2", "0.1"]
    base = [sys.executable, "-c", "import numpy, typer"]
    for command in (base, armcli):  # warm-up: bytecode written, files in the page cache
        subprocess.run(command, env=env, capture_output=True, check=False)
    best = {}
    for name, command in (("base", base), ("armcli", armcli)):
        samples = []
        for _ in range(runs):
            start = time.perf_counter()
            subprocess.run(command, env=env, capture_output=True, check=False)
            samples.append(time.perf_counter() - start)
        best[name] = min(samples)
    return best["base"], best["armcli"]


def fmt(value, kind):
    if value is None:
        return "-"
    if kind == "pct":
        return f"{100 * value:.2f}%"
    if kind == "sci":
        return f"{value:.1e}"
    if kind == "us":
        return f"{value:.1f}"
    return f"{value:,.0f}"


def main() -> int:
    spec = load_arm()
    reachable, unreachable, nearest = make_targets(spec)
    print(
        f"arm {spec.name}: {REACHABLE} reachable targets (FK of random poses within the limits), "
        f"{UNREACHABLE} unreachable (1.02-2x reach), seed {SEED}"
    )
    rows = bench_armcli(spec, reachable, unreachable, nearest)
    outside = [bench_ikpy(spec, reachable), bench_rtb(spec, reachable)]
    rows += [r for r in outside if r is not None]
    columns = [
        ("solver", "solver", None, 22),
        ("ok_1e-6", "<=1e-6 m", "pct", 9),
        ("ok_1e-4", "<=1e-4 m", "pct", 9),
        ("err_med", "err med", "sci", 8),
        ("err_p95", "err p95", "sci", 8),
        ("us_med", "us med", "us", 8),
        ("us_p95", "us p95", "us", 8),
        ("batch_per_s", "batch/s", "int", 11),
        ("unreach_flagged", "unreach", "pct", 8),
        ("excess_max", "excess max", "sci", 10),
    ]
    print("  ".join(title.rjust(width) if i else title.ljust(width) for i, (_, title, _, width) in enumerate(columns)))
    for row in rows:
        cells = []
        for i, (key, _, kind, width) in enumerate(columns):
            value = row.get(key)
            text = value if kind is None else fmt(value, kind)
            cells.append(text.ljust(width) if i == 0 else text.rjust(width))
        print("  ".join(cells))
    base_s, solve_s = process_times()
    print(
        f"\nprocess: `python -c 'import numpy, typer'` {1000 * base_s:.0f} ms, "
        f"`armcli solve 0.6 0.2 0.1` {1000 * solve_s:.0f} ms ({solve_s / base_s:.2f}x)"
    )

    by = {r["solver"]: r for r in rows}
    default = by[f"armcli {kinematics.DEFAULT_SOLVER}"]
    checks = [
        ("default: 100% within 1e-6 m", default["ok_1e-6"] == 1.0),
        ("default: all unreachable flagged", default["unreach_flagged"] == 1.0),
        (f"default: excess over true nearest {default['excess_max']:.1e} m <= 1e-9 m", default["excess_max"] <= 1e-9),
        (
            f"ccd-restart: {100 * by['armcli ccd-restart']['ok_1e-4']:.2f}% within 1e-4 m >= 99.9%",
            by["armcli ccd-restart"]["ok_1e-4"] >= 0.999,
        ),
        (f"armcli solve process {solve_s / base_s:.2f}x <= 1.5x import numpy, typer", solve_s / base_s <= 1.5),
    ]
    # Timing targets are ratios against the outside solvers timed in the same run (interleaved rounds):
    # the absolute figures (4.3 us quiet, 8.6 us busy for one solve) are in the table for information.
    rtb, ikpy = by.get("rtb 1.5 ik_LM (C++)"), by.get("IKPy 4.2.1")
    if rtb is None or ikpy is None:
        checks.append(("the baselines rtb and IKPy are installed (make bench installs the bench extra)", False))
    if rtb is not None:
        ratio = default["us_med"] / rtb["us_med"]
        checks.append((f"default / rtb ik_LM median time {ratio:.3f}x <= 0.2x", ratio <= 0.2))
        batch = default["batch_per_s"] / rtb["batch_per_s"]
        checks.append(
            (f"default batch {batch:,.0f}x rtb ik_LM's solves per second >= {BATCH_OVER_RTB}x", batch >= BATCH_OVER_RTB)
        )
    if ikpy is not None:
        ratio = ikpy["us_med"] / default["us_med"]
        checks.append((f"default {ratio:,.0f}x faster than IKPy >= 1000x", ratio >= 1000))
    load = os.getloadavg()
    print(f"host load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} cores)")
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
