"""Study benchmark: the pilot's `study run` with 1 and 2 workers (in a scratch copy), `report` on the pilot,
and `report` on a synthetic table of 1,000 participants x 3 interfaces x 2 tasks x 15 trials (figures
included). Then ``armcli report`` as a user runs it, in a fresh process: on a tiny CSV (start-up) and on a CSV of
100,000 participants (time, peak memory, figure sizes).

Every timing target is a ratio against a baseline measured in the same run, which a busy host slows about
as much (the tiny-CSV report took 1.41 s quiet and 8.1 s busy): the pilot's run with 2 workers against its
sessions run alone in this process; start-up and the 1,000-participant report against a fresh
``python -c "import pandas, scipy.stats, matplotlib"``; the 100,000-participant report against reading its
CSV with pandas in a fresh process. Absolute times are printed for information; memory and file sizes
keep absolute targets (< 2 GB, < 2 MB), which load does not change."""

from __future__ import annotations

import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from checks import print_checks

from armcli.analysis.analyse import Columns, analyse, prepare_table
from armcli.analysis.documents import write_report
from armcli.study.report import build_report
from armcli.study.runner import run_study
from armcli.study.spec import load_study

ROOT = Path(__file__).resolve().parent.parent
ARMCLI = Path(sys.executable).with_name("armcli")
#: The largest study the report is measured on (participants), and its targets: wall time s, peak GB.
HUGE, HUGE_GB = 100_000, 2.0
#: The ratio targets, each the absolute target it replaces over its baseline measured on this host:
#: the pilot's study run on 2 workers against the same sessions on 2 worker processes with nothing written
#: (files, checksums and the event logs' compression: 1 worker took 19.6 s against 14.0 s alone);
PILOT_OVER_ALONE = 1.5
#: report start-up on a tiny CSV against importing pandas, scipy.stats and matplotlib in a fresh process
#: (the libraries' own start-up: it was 1.5 s, the imports 1.35 s on a busy host);
STARTUP_OVER_IMPORTS = 1.5
#: the 1,000-participant report against the same imports (10 s and the reviewer-report target 3 s, over
#: 1.35 s);
THOUSAND_OVER_IMPORTS, THOUSAND_REVIEWER_OVER_IMPORTS = 7.5, 2.2
#: the 100,000-participant report against reading its CSV with pandas in a fresh process (60 s over 2.1 s).
HUGE_OVER_READ = 28.0
IMPORTS = "import pandas, scipy.stats, matplotlib"


def synthetic(participants: int, seed: int = 1) -> pd.DataFrame:
    """participants x 3 interfaces x 2 tasks x 15 trials: log-normal times with a participant effect,
    interface ratios 1.5 and 1.8, task 2 1.8x slower, a power-law learning curve and 60 s timeouts."""
    rng = np.random.default_rng(seed)
    interfaces = np.array(["keyboard", "joystick", "depth"])
    per = len(interfaces) * 2 * 15  # trials per participant
    interface = np.tile(np.repeat(np.arange(3), 30), participants)
    task = np.tile(np.repeat([1, 2], 15), 3 * participants)
    trial = np.tile(np.arange(1, 16), 6 * participants)
    effect = np.array([0.0, math.log(1.5), math.log(1.8)])[interface]
    skill = np.repeat(rng.normal(0, 0.3, participants), per)
    time = np.exp(1.9 + skill + effect + 0.6 * (task == 2) - 0.2 * np.log(trial) + rng.normal(0, 0.4, len(trial)))
    ok = time < 60
    names = np.char.add("S", np.char.zfill(np.arange(participants).astype(str), 6))
    return pd.DataFrame(
        {
            "participant": np.repeat(names, per),
            "interface": interfaces[interface],
            "task": task,
            "trial": trial,
            "task_time_s": np.where(ok, time, 60.0),
            "success": ok,
        }
    )


def write_synthetic_csv(participants: int, path: Path) -> None:
    """:func:`synthetic` as a CSV, written by a process of its own: this one stays small (see
    :func:`cli_report`)."""
    code = f"from bench_study import synthetic; synthetic({participants}).to_csv({str(path)!r}, index=False)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parent)


def cli_report(csv: Path, out: Path) -> tuple[float, float]:
    """``armcli report CSV`` in a fresh process: (wall time s, peak memory GB). Linux carries a process's
    peak across the exec that starts the child, so the figure is at least this process's own peak when the
    child starts: the large CSV is written elsewhere, to keep this process small."""
    start = time.perf_counter()
    child = subprocess.Popen(
        [str(ARMCLI), "report", str(csv), "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    _, status, usage = os.wait4(child.pid, 0)  # this child's own peak memory, not the largest child's so far
    took = time.perf_counter() - start
    if status:
        raise SystemExit(f"armcli report {csv} failed: {child.stderr.read().decode().strip() if child.stderr else ''}")
    return took, usage.ru_maxrss / 1024**2


def fresh_process(code: str, runs: int = 3) -> float:
    """The fastest of ``runs`` fresh interpreters running ``code``, s (the first run warms the page cache)."""
    subprocess.run([sys.executable, "-c", code], check=True)
    samples = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        samples.append(time.perf_counter() - start)
    return min(samples)


def _run_alone(job) -> None:
    from armcli.study.build import run_plan
    from armcli.study.runner import read_inputs

    run_plan(read_inputs(job).plan)


def sessions_alone(spec, workers: int) -> float:
    """The study's sessions run on ``workers`` processes with nothing written: s."""
    from concurrent.futures import ProcessPoolExecutor

    from armcli.study.runner import plan_runs

    jobs = plan_runs(spec)
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_run_alone, jobs[:workers]))  # the workers started and their imports done
        start = time.perf_counter()
        list(pool.map(_run_alone, jobs))
        return time.perf_counter() - start


def ratio_check(what: str, took: float, base: float, base_name: str, target: float) -> tuple[str, bool]:
    ratio = took / base
    return f"{what} {took:.2f} s = {ratio:.2f}x {base_name} ({base:.2f} s) <= {target:g}x", ratio <= target


def main() -> int:
    checks = []
    load = os.getloadavg()
    print(f"host load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as scratch:
        for workers in (1, 2):
            copy = Path(scratch) / f"pilot-{workers}"
            copy.mkdir()
            shutil.copy(ROOT / "studies" / "pilot" / "study.toml", copy / "study.toml")
            alone = sessions_alone(load_study(copy), workers)
            print(f"the pilot's sessions alone on {workers} worker process(es), nothing written: {alone:.1f} s")
            start = time.perf_counter()
            done = run_study(load_study(copy), workers=workers)
            took = time.perf_counter() - start
            print(f"study run pilot, {workers} worker(s): {len(done)} sessions in {took:.1f} s")
            if workers == 2:
                checks.append(
                    ratio_check("pilot study run, 2 workers", took, alone, "its sessions alone", PILOT_OVER_ALONE)
                )
        start = time.perf_counter()
        build_report(
            ROOT / "studies" / "pilot",
            subject="participant",
            condition="interface",
            task="task",
            time="task_time_s",
            success=None,
            trial=None,
            out=Path(scratch) / "pilot-report",
        )
        print(f"report pilot: {time.perf_counter() - start:.1f} s")
        table = synthetic(1000)
        start = time.perf_counter()
        cols = Columns(timeout=None, collisions=None, order=None)
        analysis = analyse(
            prepare_table(table, cols, "synthetic"),
            cols,
            "1,000 synthetic participants",
            condition_order=["keyboard", "joystick", "depth"],
        )
        write_report(analysis, Path(scratch) / "big-report")
        took = time.perf_counter() - start
        print(f"report, 1,000 participants x 3 x 2 x 15 = {len(table):,} trials, figures included: {took:.1f} s")
        imports = fresh_process(IMPORTS)
        print(f"a fresh `python -c {IMPORTS!r}`: {imports:.2f} s (best of 3)")
        checks.append(ratio_check("1,000-participant report", took, imports, "the imports", THOUSAND_OVER_IMPORTS))
        checks.append(
            ratio_check(
                "1,000-participant report (reviewer target)",
                took,
                imports,
                "the imports",
                THOUSAND_REVIEWER_OVER_IMPORTS,
            )
        )
        # Start-up: the whole command on a tiny CSV (4 participants), best of 3, beside a bare interpreter's start.
        tiny = Path(scratch) / "tiny.csv"
        synthetic(4).query("trial <= 3").to_csv(tiny, index=False)
        runs = [cli_report(tiny, Path(scratch) / f"tiny-{i}")[0] for i in range(3)]
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        bare = time.perf_counter() - start
        print(f"report on a tiny CSV: {min(runs):.2f} s (best of 3; a bare interpreter starts in {bare:.2f} s)")
        checks.append(
            ratio_check("report start-up on a tiny CSV", min(runs), imports, "the imports", STARTUP_OVER_IMPORTS)
        )
        huge = Path(scratch) / "huge.csv"
        write_synthetic_csv(HUGE, huge)
        # The baseline brackets the report (best of 2 before and best of 2 after, averaged): the host's load
        # changes over the report's minute, and a baseline taken only before it flipped this line (25x, 33x).
        reading = f"import pandas; pandas.read_csv({str(huge)!r})"
        before = fresh_process(reading, runs=2)
        took, peak = cli_report(huge, Path(scratch) / "huge-report")
        after = fresh_process(reading, runs=2)
        read = (before + after) / 2
        print(f"reading its CSV with pandas in a fresh process: {before:.1f} s before the report, {after:.1f} s after")
        own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
        if own >= peak:  # (see cli_report) the child's figure could then be this process's, not its own
            print(f"warning: this benchmark's own peak ({own:.2f} GB) bounds the report's measured peak")
        files = sorted((Path(scratch) / "huge-report").glob("*.*g"))
        biggest = max(f.stat().st_size for f in files) / 1e6
        print(
            f"report, {HUGE:,} participants ({HUGE * 90:,} trials) from a CSV: {took:.0f} s, peak {peak:.2f} GB, "
            f"largest figure file {biggest:.2f} MB"
        )
        checks.append(ratio_check(f"{HUGE:,}-participant report", took, read, "reading its CSV", HUGE_OVER_READ))
        checks.append((f"{HUGE:,}-participant report peak {peak:.2f} GB < {HUGE_GB} GB", peak < HUGE_GB))
        checks.append((f"every figure file {biggest:.2f} MB < 2 MB", biggest < 2))
    load = os.getloadavg()
    print(f"host load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
