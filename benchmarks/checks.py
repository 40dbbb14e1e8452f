"""What every benchmark script ends with: its targets, one PASS/FAIL line each, and its exit code."""

from __future__ import annotations

import os


def print_checks(checks: list[tuple[str, bool]]) -> int:
    """Print one PASS/FAIL line per target, then the host's load average (what a timing ratio ran beside);
    returns the script's exit code: 1 when any target failed."""
    print()
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    one, five, fifteen = os.getloadavg()
    print(f"(host load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores)")
    return 0 if all(ok for _, ok in checks) else 1
