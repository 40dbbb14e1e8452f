"""Population benchmark: ``armcli population check`` on two seeds, each line PASS/FAIL.

Run with ``make bench``. The simulated operators are judged by what people do (see docs/simulate.md, ``armcli
population check``); the issue that built them is done when every line passes on two different seeds, so
this runs the check as a user would, 36 participants a seed on 2 cores, and prints one target per seed and
line. A reported line (``-``) has no target and is not counted. No timing: the check's time is printed for
information only.
"""

from __future__ import annotations

import sys
import time

from checks import print_checks

from armcli.study.population import CHECK_PARTICIPANTS, run_population_check

SEEDS = (7, 11)
WORKERS = 2


def main() -> int:
    targets = []
    for seed in SEEDS:
        start = time.perf_counter()
        checks = run_population_check(seed, CHECK_PARTICIPANTS, WORKERS, None)
        took = time.perf_counter() - start
        judged = [c for c in checks if c.passed is not None]
        passed = sum(bool(c.passed) for c in judged)
        print(f"seed {seed}, {CHECK_PARTICIPANTS} participants: {passed} of {len(judged)} lines pass ({took:.0f} s)")
        for check in checks:
            if check.passed is None:
                print(f"  reported: {check.name}: {check.value}")
        targets += [(f"seed {seed}: {c.name}: {c.value} (target {c.target})", bool(c.passed)) for c in judged]
    return print_checks(targets)


if __name__ == "__main__":
    sys.exit(main())
