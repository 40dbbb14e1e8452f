"""Study benchmark: the pilot's `study run` with 1 and 2 workers (in a scratch copy), `report` on the pilot,
and `report` on a synthetic table of 1,000 participants x 3 interfaces x 2 tasks x 15 trials (figures
included). Prints the times and PASS/FAIL against the targets (pilot < 30 s with 2 workers; the large report
< 10 s, and < 3 s, the target the full reviewer's report aims at)."""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from checks import print_checks

from armcli.analysis.analyse import Columns, analyse, prepare_table
from armcli.analysis.documents import write_report
from armcli.cli.report import build_report
from armcli.study.runner import run_study
from armcli.study.spec import load_study

ROOT = Path(__file__).resolve().parent.parent


def synthetic(participants: int, seed: int = 1) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    effects = {"keyboard": 0.0, "joystick": math.log(1.5), "depth": math.log(1.8)}
    for p in range(participants):
        u = rng.normal(0, 0.3)
        for interface, e in effects.items():
            for task in (1, 2):
                for trial in range(1, 16):
                    t = math.exp(1.9 + u + e + (0.6 if task == 2 else 0) - 0.2 * math.log(trial) + rng.normal(0, 0.4))
                    ok = t < 60
                    rows.append(
                        {
                            "participant": f"S{p:04d}",
                            "interface": interface,
                            "task": task,
                            "trial": trial,
                            "task_time_s": t if ok else 60.0,
                            "success": ok,
                        }
                    )
    return pd.DataFrame(rows)


def main() -> int:
    checks = []
    with tempfile.TemporaryDirectory() as scratch:
        for workers in (1, 2):
            copy = Path(scratch) / f"pilot-{workers}"
            copy.mkdir()
            shutil.copy(ROOT / "studies" / "pilot" / "study.toml", copy / "study.toml")
            start = time.perf_counter()
            done = run_study(load_study(copy), workers=workers)
            took = time.perf_counter() - start
            print(f"study run pilot, {workers} worker(s): {len(done)} sessions in {took:.1f} s")
            if workers == 2:
                checks.append((f"pilot study run with 2 workers {took:.1f} s < 30 s", took < 30))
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
        checks.append((f"1,000-participant report {took:.1f} s < 10 s", took < 10))
        checks.append((f"1,000-participant report {took:.1f} s < 3 s (the reviewer-report target)", took < 3))
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
