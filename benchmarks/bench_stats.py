"""Statistics benchmark: armcli's RM-ANOVA, Friedman and pairwise Wilcoxon (Holm) against pingouin 0.7 on
the same tables (the pilot's cell means and those of 1,000 synthetic participants), side by side in one
run, each the best of 5. Prints both times, their ratio, whether the numbers agree, and PASS/FAIL against
the target: armcli at least 4x faster than pingouin, over the statistics both compute the same way.

With fewer than 30 participants armcli's Friedman p is exact (the chi-square p that pingouin gives rejected
5.6% of null pilot studies at 5%), which costs more than the chi-square: its time is printed for the
pilot, and left out of the pilot's ratio, where pingouin computes something else."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from bench_study import synthetic
from checks import print_checks

from armcli.analysis import stats
from armcli.study import load_study, load_study_trials

ROOT = Path(__file__).resolve().parent.parent


def best_of(fn, repeats: int = 5) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), result


def compare(name: str, cells, checks: list) -> None:
    import pingouin as pg

    task1 = cells[cells["task"] == 1]
    ours = {
        "rm_anova": lambda: stats.rm_anova(cells, dv="value", subject="participant", within=["interface", "task"]),
        "friedman": lambda: stats.friedman(task1, dv="value", subject="participant", within="interface"),
        "wilcoxon": lambda: stats.wilcoxon_pairwise(task1, dv="value", subject="participant", within="interface"),
    }
    theirs = {
        "rm_anova": lambda: pg.rm_anova(
            cells, dv="value", subject="participant", within=["interface", "task"], correction=True, effsize="ng2"
        ),
        "friedman": lambda: pg.friedman(task1, dv="value", subject="participant", within="interface"),
        "wilcoxon": lambda: pg.pairwise_tests(
            task1, dv="value", subject="participant", within="interface", parametric=False, padjust="holm"
        ),
    }
    total_ours = total_theirs = 0.0
    for key in ours:
        t_ours, r_ours = best_of(ours[key])
        t_theirs, r_theirs = best_of(theirs[key])
        like_for_like = key != "friedman" or r_ours["p_method"] == "chi2"
        if like_for_like:
            total_ours += t_ours
            total_theirs += t_theirs
        if key == "rm_anova":
            agree = np.allclose(r_ours["F"].to_numpy(), r_theirs["F"].to_numpy(), rtol=1e-8)
        elif key == "friedman":
            agree = np.isclose(r_ours["kendall_w"], float(r_theirs["W"].iloc[0]), rtol=1e-8)
        else:
            agree = np.allclose(np.sort(r_ours["p_holm"].to_numpy()), np.sort(r_theirs["p_corr"].to_numpy()), rtol=1e-6)
        print(
            f"{name:>24} {key:>9}: armcli {1000 * t_ours:8.2f} ms, pingouin {1000 * t_theirs:8.2f} ms, "
            f"{t_theirs / t_ours:5.1f}x, numbers agree: {'yes' if agree else 'NO'}"
            + ("" if like_for_like else f" (armcli's p is {r_ours['p_method']}: not in the ratio)")
        )
        checks.append((f"{name} {key}: the same numbers as pingouin", bool(agree)))
    ratio = total_theirs / total_ours
    checks.append((f"{name}: armcli {ratio:.1f}x faster than pingouin >= 4x", ratio >= 4))


def main() -> int:
    try:
        import pingouin  # noqa: F401
    except ImportError:
        print("bench_stats needs pingouin (the bench extra): pip install 'armcli[bench]'")
        return 1
    checks: list = []
    pilot = load_study_trials(load_study(ROOT / "studies" / "pilot")).trials
    for name, table in (("pilot (12 participants)", pilot), ("1,000 participants", synthetic(1000))):
        cells = stats.cell_means(
            table, dv="task_time_s", subject="participant", within=["interface", "task"], success="success"
        )
        cells["interface"] = cells["interface"].astype(str)
        compare(name, cells, checks)
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
