"""What every benchmark script ends with: its targets, one PASS/FAIL line each, and its exit code."""

from __future__ import annotations


def print_checks(checks: list[tuple[str, bool]]) -> int:
    """Print one PASS/FAIL line per target; returns the script's exit code: 1 when any target failed."""
    print()
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if all(ok for _, ok in checks) else 1
