"""Engines and power benchmark, side by side in one run: the pilot's `study run` on the local process pool
and on a 2-worker Dask LocalCluster (127.0.0.1, no dashboard), 3 alternated pairs, in scratch copies; then
`armcli power` on a 48-participant design (N = 6..48, 200 replicates, pool mode) from a cold start, as a
user runs it. Prints sessions/s per engine, Dask's overhead per session, the analysis time per cohort and
what fresh mode would cost on a 100-core cluster, with PASS/FAIL against the targets, each a ratio measured
in this run: the Dask engine keeps >= 80% of the local pool's throughput (cluster start excluded; the median
of 3 alternated pairs), and the power run takes <= POWER_OVER_STUDY_RUN times the pilot's study run on the
local pool (the issue's 2 minutes, over that run's 4.6 s on a quiet host)."""

from __future__ import annotations

import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checks import print_checks

from armcli.study.runner import run_study
from armcli.study.spec import load_study

ROOT = Path(__file__).resolve().parent.parent
ARMCLI = Path(sys.executable).with_name("armcli")
WORKERS = 2
#: The power run: the issue's 48-participant design and its target, s.
POWER_SIZES, POWER_REPLICATES = "6,12,18,24,36,48", 200
#: The power run against the pilot's study run on the local pool (best of the pairs): the issue's target of 2
#: minutes over the 4.6 s that run took on a quiet host (2026-12-25), when the power run took 81 s (17.6x).
POWER_OVER_STUDY_RUN = 26.0
PAIRS = 3


def pilot_copy(scratch: Path, name: str) -> Path:
    copy = scratch / name
    copy.mkdir()
    shutil.copy(ROOT / "studies" / "pilot" / "study.toml", copy / "study.toml")
    return copy


def timed_run(folder: Path, **engine) -> tuple[int, float]:
    start = time.perf_counter()
    done = run_study(load_study(folder), workers=WORKERS, **engine)
    return len(done), time.perf_counter() - start


def fresh_sessions(sizes: list[int], replicates: int, conditions: int) -> int:
    return replicates * sum(sizes) * conditions


def main() -> int:
    from distributed import Client

    from armcli.study.dask_engine import _ready, local_cluster

    checks = []
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        local, dask, start_up = [], [], []
        for attempt in range(PAIRS):  # alternated, so that a noisy moment hits both engines alike
            sessions, took = timed_run(pilot_copy(scratch, f"local-{attempt}"))
            local.append(took)
            begin = time.perf_counter()
            with local_cluster(WORKERS) as cluster:  # armcli's own: the workers do not profile themselves
                with Client(cluster) as client:
                    client.run(_ready)  # the workers import what a session runs, as forked ones inherit it
                start_up.append(time.perf_counter() - begin)
                _, took = timed_run(
                    pilot_copy(scratch, f"dask-{attempt}"), engine="dask", scheduler=cluster.scheduler_address
                )
                dask.append(took)
        best_local, best_dask = min(local), min(dask)
        print(f"pilot study run, {sessions} sessions, {WORKERS} workers (best of {PAIRS}):")
        print(f"  local process pool: {best_local:.1f} s, {sessions / best_local:.1f} sessions/s")
        print(
            f"  Dask LocalCluster:  {best_dask:.1f} s, {sessions / best_dask:.1f} sessions/s "
            f"(cluster start and the workers' imports {min(start_up):.1f} s, not included)"
        )
        overhead_ms = 1000 * (best_dask - best_local) * WORKERS / sessions
        print(f"  Dask's overhead: {overhead_ms:+.1f} ms per session per worker")
        ratio = statistics.median(a / b for a, b in zip(local, dask))  # each pair run side by side
        checks.append((f"Dask keeps {ratio:.0%} of the local pool's sessions/s (>= 80%)", ratio >= 0.8))
        core_s = best_local * WORKERS / sessions  # what one session costs one core
        print(f"  one session costs {core_s:.3f} core-seconds")

        folder = pilot_copy(scratch, "power")
        begin = time.perf_counter()
        run = subprocess.run(
            [
                str(ARMCLI),
                "power",
                str(folder),
                "--participants",
                POWER_SIZES,
                "--replicates",
                str(POWER_REPLICATES),
                "--workers",
                str(WORKERS),
            ],
            capture_output=True,
            text=True,
        )
        took = time.perf_counter() - begin
        if run.returncode:
            raise SystemExit(f"armcli power failed: {run.stderr.strip()}")
        analysis = re.search(r"analysis: (\d+) cohorts in ([\d.]+) s \(([\d.]+) ms per cohort\)", run.stderr)
        pool = re.search(r"pool: (\d+) simulated participants, (\d+) session", run.stderr)
        assert analysis and pool, run.stderr
        print(
            f"armcli power, pilot design, N = {POWER_SIZES}, {POWER_REPLICATES} replicates, pool mode, cold: "
            f"{took:.0f} s ({pool.group(2)} pool sessions; analysis {analysis.group(2)} s, "
            f"{analysis.group(3)} ms per cohort)"
        )
        over = took / best_local
        checks.append(
            (
                f"power, 48-participant design, 200 replicates {took:.0f} s = {over:.1f}x the pilot's study run "
                f"({best_local:.1f} s) <= {POWER_OVER_STUDY_RUN:g}x",
                over <= POWER_OVER_STUDY_RUN,
            )
        )

    conditions = 6  # the pilot: 3 interfaces x 2 tasks
    per_session = core_s + max(overhead_ms, 0.0) / 1000  # a session and Dask's share of it, core-seconds
    for sizes, replicates in (([6, 12, 18, 24], 200), ([6, 12, 18, 24, 36, 48], 500)):
        count = fresh_sessions(sizes, replicates, conditions)
        minutes = count * per_session / 100 / 60
        print(
            f"fresh mode, N = {','.join(map(str, sizes))}, {replicates} replicates: {count:,} sessions, "
            f"about {minutes:.0f} min on 100 cores at {per_session:.3f} core-s each (Dask's overhead included)"
        )
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
