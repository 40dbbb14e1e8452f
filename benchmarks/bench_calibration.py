"""The calibration suite of the report's tests and intervals on the pilot's design, as `armcli calibrate
studies/pilot` runs it: 2,000 null studies (12 participants, the pilot's counterbalancing, its spread of
times, a time limit at which 10% of null trials time out) and 500 with a known effect (each interface 1.25x
slower than the one before, practice 0.95x per position, task 2 1.5x), on 2 worker processes. Measured here:
376 s on a quiet host (2,583 analyses' time), every test and interval inside its target.

Targets (PASS/FAIL): every test's Type I error at 5% within 3.5-6.5%; every 95% interval's coverage within
93-97%; and the whole suite costs at most 4,000 single study analyses' time (a same-run ratio: one study's
report analysis is timed before and after the suite, best of 5 each, the slower of the two), which is
about 10 minutes on 2 cores when one analysis takes 0.15 s. Absolute times are printed as information, with
the host's load beside them."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from checks import print_checks

ROOT = Path(__file__).resolve().parent.parent
STUDIES, POWER_STUDIES, WORKERS = 2000, 500, 2
#: The suite may cost this many single analyses (wall time on WORKERS processes against one analysis).
BUDGET_ANALYSES = 4000


def one_analysis_s(design, model) -> float:
    """The best of 5 timings of one simulated study analysed as the suite analyses it (the baseline)."""
    import numpy as np

    from armcli.analysis.calibration import Effect, run_studies

    times = []
    for seed in range(5):
        start = time.perf_counter()
        run_studies(design, model, Effect(), studies=1, rng=np.random.default_rng(seed), bootstrap=500)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    from armcli.study import load_study
    from armcli.study.calibrate import run_calibration, study_design
    from armcli.study.table import load_study_trials

    with tempfile.TemporaryDirectory() as scratch:
        study = Path(scratch) / "pilot"
        shutil.copytree(
            ROOT / "studies" / "pilot", study, ignore=shutil.ignore_patterns("report", "power", "calibration")
        )
        spec = load_study(study)
        design, model = study_design(spec, 0.10, load_study_trials(spec).trials)
        before = one_analysis_s(design, model)
        load = os.getloadavg()[0]
        start = time.perf_counter()
        result = run_calibration(study, studies=STUDIES, power_studies=POWER_STUDIES, workers=WORKERS)
        took = time.perf_counter() - start
        after = one_analysis_s(design, model)
        baseline = max(before, after)  # timed on both sides of the suite: a load that came and went counts
        table = result.table
    print(f"Calibration suite: {STUDIES} null studies + {POWER_STUDIES} with the effect, {WORKERS} workers")
    print(f"{'kind':9} {'test or interval':62} {'rate':>7} {'95% CI':>13} {'power':>7}")
    for _, row in table.iterrows():
        if row["kind"] == "not run":
            print(f"{'not run':9} {row['name']:62} in {row['studies']} studies")
            continue
        power = row.get("power", float("nan"))
        print(
            f"{row['kind']:9} {row['name']:62} {100 * row['rate']:6.1f}% "
            f"{100 * row['ci_low']:5.1f}-{100 * row['ci_high']:5.1f}% "
            f"{'' if power != power else f'{100 * power:6.1f}%':>7} {'PASS' if row['passed'] else 'FAIL'}"
        )
    ratio = took / baseline
    print(
        f"\nsuite {took:.0f} s; one analysis {1000 * before:.0f} ms before, {1000 * after:.0f} ms after; ratio "
        f"{ratio:,.0f} analyses "
        f"(load average {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the end; {os.cpu_count()} CPUs)"
    )
    tests = table[table["kind"] == "type I"]
    intervals = table[table["kind"] == "coverage"]
    checks = [
        (
            f"Type I error within 3.5-6.5% for all {len(tests)} tests "
            f"(range {100 * tests['rate'].min():.1f}-{100 * tests['rate'].max():.1f}%)",
            bool(tests["passed"].all()),
        ),
        (
            f"coverage within 93-97% for all {len(intervals)} intervals "
            f"(range {100 * intervals['rate'].min():.1f}-{100 * intervals['rate'].max():.1f}%)",
            bool(intervals["passed"].all()),
        ),
        (f"the suite costs <= {BUDGET_ANALYSES:,} single analyses (measured {ratio:,.0f})", ratio <= BUDGET_ANALYSES),
    ]
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
