"""Session benchmark: scripted 15-trial sessions per interface and task against the physics engine's own
speed, measured in the same run: a bare loop stepping the same scene in pymunk (the end effector's kinematic
body given a velocity each tick, the trial's object on the floor), interleaved with the sessions and
repeated, on one core and on two (two worker processes each, as ``armcli study run --workers 2`` runs).

Run with ``make bench``. The targets are ratios, which a busy host changes far less than absolute figures
(the same sessions ran 1,212-2,751x real time on a quiet host and 259-733x on a busy one): each cell's
sessions at >= SESSION_SHARE of the bare loop's real-time factor (the median of REPEATS interleaved
pairs). The real-time factors and the host's load average are printed for information.
"""

from __future__ import annotations

import functools
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from checks import print_checks

from armcli.formats.population import load_population
from armcli.formats.toml_files import load_arm, load_world
from armcli.sim.session import DEFAULT_DT_S
from armcli.sim.world import World
from armcli.study.build import build_session, run_plan

PARTICIPANTS = [f"P{i:02d}" for i in range(1, 7)]
SEED = 20261214
CELLS = [(interface, task) for interface in ("keyboard", "joystick", "depth") for task in (1, 2)]
#: Each cell's sessions against the bare pymunk loop: the issue's target (today 13-27% on one core).
SESSION_SHARE = 0.5
CORES = 2
REPEATS = 3
#: Steps of the bare loop per measurement: about as long as a cell's six sessions on a quiet host.
BARE_STEPS = 60_000


@functools.cache
def _inputs():
    return load_arm(), load_world(), load_population()


def simulated_seconds(job: tuple[str, int, str]) -> float:
    """One scripted session (interface, task, participant) in a worker process; its simulated time, s."""
    interface, task, participant = job
    arm, layout, population = _inputs()
    plan = build_session(
        interface, arm=arm, world=layout, task=task, participant=participant, seed=SEED, population=population
    )
    return run_plan(plan).simulated_s


def bare_pymunk(steps: int = BARE_STEPS) -> float:
    """The bare loop's real-time factor: the default scene (bin walls, obstacle, an object on the floor
    0.3 m from the end effector's circle), the kinematic body given a velocity each tick and the space
    stepped, as a session's world steps it when something may touch, and nothing else."""
    arm, layout, _ = _inputs()
    world = World(arm, layout, DEFAULT_DT_S)
    world.spawn(0.6, 0.0)
    world.place_end_effector((0.3, 0.05, 0.0))
    body, space, dt = world.ee_body, world.space, DEFAULT_DT_S
    start = time.perf_counter()
    for tick in range(steps):
        body.velocity = (0.05 if (tick // 600) % 2 == 0 else -0.05, 0.0)  # to and fro, 10 s each way
        space.step(dt)
    return steps * dt / (time.perf_counter() - start)


def cell_factor(cell: tuple[str, int]) -> tuple[float, list]:
    """A cell's six sessions in this process: their real-time factor and their results."""
    arm, layout, population = _inputs()
    wall = simulated = 0.0
    results = []
    for participant in PARTICIPANTS:
        plan = build_session(
            cell[0], arm=arm, world=layout, task=cell[1], participant=participant, seed=SEED, population=population
        )
        start = time.perf_counter()
        result = run_plan(plan)
        wall += time.perf_counter() - start
        simulated += result.simulated_s
        results.append(result)
    return simulated / wall, results


def on_one_core() -> dict[tuple[str, int], tuple[float, float, list]]:
    """Per cell: (the median ratio of REPEATS interleaved session/bare pairs, the median session factor,
    the last results)."""
    out = {}
    for cell in CELLS:
        ratios, factors = [], []
        for _ in range(REPEATS):
            bare = bare_pymunk()
            factor, results = cell_factor(cell)
            ratios.append(factor / bare)
            factors.append(factor)
        out[cell] = (statistics.median(ratios), statistics.median(factors), results)
    return out


def _bare_in_worker(_: int) -> float:
    return bare_pymunk()


def on_two_cores() -> dict[tuple[str, int], tuple[float, float]]:
    """Per cell on two worker processes: (the median ratio of REPEATS interleaved pairs of the cell's
    sessions shared by both workers against the bare loop run in both at once, the median factor)."""
    out: dict[tuple[str, int], tuple[float, float]] = {}
    with ProcessPoolExecutor(CORES) as pool:
        list(pool.map(simulated_seconds, [("keyboard", 1, PARTICIPANTS[0])] * CORES))  # start both workers
        for cell in CELLS:
            ratios, factors = [], []
            for _ in range(REPEATS):
                bare = sum(pool.map(_bare_in_worker, range(CORES)))  # each worker's factor, run side by side
                jobs = [(*cell, participant) for participant in PARTICIPANTS]
                start = time.perf_counter()
                factor = sum(pool.map(simulated_seconds, jobs)) / (time.perf_counter() - start)
                ratios.append(factor / bare)
                factors.append(factor)
            out[cell] = (statistics.median(ratios), statistics.median(factors))
    return out


def main() -> int:
    load = os.getloadavg()
    print(f"host load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} cores)")
    print(f"{len(PARTICIPANTS)} scripted participants x 15 trials, time limit 60 s, seed {SEED}; one process:")
    print(f"{'interface':10} {'task':>4} {'of bare pymunk':>15} {'real-time x':>12} {'success':>8} {'median s':>9}")
    checks = []
    for (interface, task), (ratio, factor, results) in on_one_core().items():
        trials = [r for result in results for r in result.trials]
        times = sorted(r.task_time_s for r in trials if r.success)
        median = times[len(times) // 2] if times else float("nan")
        success = sum(r.success for r in trials) / len(trials)
        print(f"{interface:10} {task:>4} {ratio:>15.0%} {factor:>12.0f} {success:>8.0%} {median:>9.1f}")
        checks.append(
            (
                f"{interface} task {task}, 1 core: {ratio:.0%} of bare pymunk >= {SESSION_SHARE:.0%}",
                ratio >= SESSION_SHARE,
            )
        )
    print(f"\nOn {CORES} cores ({CORES} worker processes, the same sessions; the bare loop in both at once):")
    print(f"{'interface':10} {'task':>4} {'of bare pymunk':>15} {'real-time x':>12}")
    for (interface, task), (ratio, factor) in on_two_cores().items():
        print(f"{interface:10} {task:>4} {ratio:>15.0%} {factor:>12.0f}")
        checks.append(
            (
                f"{interface} task {task}, {CORES} cores: {ratio:.0%} of bare pymunk >= {SESSION_SHARE:.0%}",
                ratio >= SESSION_SHARE,
            )
        )
    load = os.getloadavg()
    print(f"\nhost load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
