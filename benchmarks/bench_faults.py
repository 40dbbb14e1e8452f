"""The long runs of the lab's safety tests: fault injection at every N, and the file formats fuzzed.

Run with ``make bench``. ``make test`` injects each fault at N = 1-3, the middle and the last of every
operation a writing command makes, and fuzzes 40 files per format; this runs the same tests with every N
(ARMCLI_FAULTS_EVERY) and 2,000 random files per format (ARMCLI_FUZZ_EXAMPLES), one PASS/FAIL line per test
file. No timing target: the time is printed for information.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

from checks import print_checks

ROOT = Path(__file__).resolve().parent.parent
RUNS = {
    "fault injection, every N of every write, fsync, rename and mkdir": (
        "tests/study/test_injected_faults.py",
        {"ARMCLI_FAULTS_EVERY": "1"},
    ),
    "fuzzing, 2,000 mutated files of every format": ("tests/formats/test_fuzz.py", {"ARMCLI_FUZZ_EXAMPLES": "2000"}),
}


def main() -> int:
    targets = []
    for name, (tests, env) in RUNS.items():
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", tests],
            cwd=ROOT,
            env={**os.environ, **env},
            capture_output=True,
            text=True,
        )
        took = time.perf_counter() - start
        summary = (done.stdout.strip().splitlines() or ["no output"])[-1]
        print(f"{name}: {summary} ({took:.0f} s)")
        if done.returncode != 0:
            print("\n".join(line for line in done.stdout.splitlines() if re.match(r"(E |FAILED)", line))[:4000])
        targets.append((f"{name}: {re.sub(r' in [0-9.]+s.*', '', summary)}", done.returncode == 0))
    return print_checks(targets)


if __name__ == "__main__":
    sys.exit(main())
