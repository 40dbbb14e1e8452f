"""Session benchmark: scripted 15-trial sessions per interface and task; sessions per second and the
real-time factor (simulated seconds per wall second), first in one process (one core), then on two cores
(two worker processes sharing the sessions, as ``armcli study run --workers 2`` and ``armcli power`` run them).

Run with ``make bench``. Prints both tables and PASS/FAIL against the target, >= 1000x real time on 2 cores
(best of 3 runs, since the machines are shared), with the 3000x that the power analysis wants reported.
"""

from __future__ import annotations

import functools
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from checks import print_checks

from armcli.formats.population import load_population
from armcli.formats.toml_files import load_arm, load_world
from armcli.study.build import build_session, run_plan

PARTICIPANTS = [f"P{i:02d}" for i in range(1, 7)]
SEED = 20261214
CELLS = [(interface, task) for interface in ("keyboard", "joystick", "depth") for task in (1, 2)]
TARGET, WANTED = 1000, 3000
CORES = 2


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


def on_two_cores() -> dict[tuple[str, int], float]:
    """Each cell's sessions shared by two worker processes: the best real-time factor of 3 runs."""
    best: dict[tuple[str, int], float] = {}
    with ProcessPoolExecutor(CORES) as pool:
        list(pool.map(simulated_seconds, [("keyboard", 1, PARTICIPANTS[0])] * CORES))  # start both workers
        for _ in range(3):
            for cell in CELLS:
                jobs = [(*cell, participant) for participant in PARTICIPANTS]
                start = time.perf_counter()
                simulated = sum(pool.map(simulated_seconds, jobs))
                best[cell] = max(best.get(cell, 0.0), simulated / (time.perf_counter() - start))
    return best


def main() -> int:
    arm, layout, population = load_arm(), load_world(), load_population()
    print(f"{len(PARTICIPANTS)} scripted participants x 15 trials, time limit 60 s, seed {SEED}; one process:")
    print(
        f"{'interface':10} {'task':>4} {'sessions/s':>11} {'sim s/session':>14} {'real-time x':>12} "
        f"{'success':>8} {'median s':>9}"
    )
    for interface, task in CELLS:
        wall = simulated = 0.0
        times, successes, trials = [], 0, 0
        for participant in PARTICIPANTS:
            plan = build_session(
                interface, arm=arm, world=layout, task=task, participant=participant, seed=SEED, population=population
            )
            start = time.perf_counter()
            result = run_plan(plan)
            wall += time.perf_counter() - start
            simulated += result.simulated_s
            successes += sum(r.success for r in result.trials)
            trials += len(result.trials)
            times += [r.task_time_s for r in result.trials if r.success]
        times.sort()
        median = times[len(times) // 2] if times else float("nan")
        factor = simulated / wall
        print(
            f"{interface:10} {task:>4} {len(PARTICIPANTS) / wall:>11.2f} {simulated / len(PARTICIPANTS):>14.0f} "
            f"{factor:>12.0f} {successes / trials:>8.0%} {median:>9.1f}"
        )
    print(f"\nOn {CORES} cores ({CORES} worker processes, the same sessions, best of 3):")
    print(f"{'interface':10} {'task':>4} {'real-time x':>12}")
    checks = []
    for (interface, task), factor in on_two_cores().items():
        print(f"{interface:10} {task:>4} {factor:>12.0f}")
        wanted = "" if factor >= WANTED else f" (the power analysis wants {WANTED}x)"
        checks.append(
            (
                f"{interface} task {task}: {factor:.0f}x real time on {CORES} cores >= {TARGET}x{wanted}",
                factor >= TARGET,
            )
        )
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
