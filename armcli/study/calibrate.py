"""What ``armcli calibrate`` does: simulate studies of a study's own design under the null and under a
known effect (:mod:`armcli.analysis.calibration`), on worker processes, and write each test's Type I error,
each interval's coverage and each test's power into ``DIR/calibration/``."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from armcli.analysis.calibration import Tally
from armcli.errors import ArmcliError

#: A 5% test passes when it rejects 3.5-6.5% of null studies; a 95% interval when it holds its true value in
#: 93-97% of them. With 2,000 studies a test that is exactly right lands outside its band once in ~500. An
#: exact discrete test (the signed-rank test of 12 pairs can reach 4.25%, not 5%) gets the same band around
#: its attainable size.
TYPE_I_TARGET = (0.035, 0.065)
COVERAGE_TARGET = (0.93, 0.97)
#: Effect sizes and rank statistics with no population value under the model, so no coverage to count.
NOT_CALIBRATED = (
    "partial eta squared and Kendall's W: their bootstrap intervals are not calibrated (both are bounded at 0 "
    "and biased upward, so under the null, where their population value is 0, an interval can only hold it "
    "when the estimate is 0); read the RM-ANOVA's and Friedman's p instead",
    "the questionnaire tests (NASA-TLX, SUS): the same Friedman and Wilcoxon tests on one score per "
    "participant and interface, calibrated here on the time cell means",
)


@dataclass(frozen=True)
class Calibration:
    """The suite's results: ``table`` one row per test or interval (``kind``: type I, coverage;
    ``name``; ``rate`` with its Wilson ``ci_low``/``ci_high``; ``studies`` counted; ``target``; ``passed``;
    ``power`` at the effect for tests), and what the run assumed."""

    table: object  # pandas.DataFrame
    assumptions: dict
    target: Path


def _chunk(args) -> Tally:
    """One worker's share: ``studies`` studies from its own seed (a process-pool job)."""
    import warnings

    import numpy as np

    from armcli.analysis.calibration import run_studies

    design, model, effect, studies, seed, alpha, bootstrap, coverage = args
    # Thousands of REML fits: scipy's finite differences warn when a trial step leaves the likelihood's
    # domain, which the optimiser then steps back from. The fits' own checks say when one failed.
    warnings.simplefilter("ignore", RuntimeWarning)
    return run_studies(
        design,
        model,
        effect,
        studies=studies,
        rng=np.random.default_rng(seed),
        alpha=alpha,
        bootstrap=bootstrap,
        coverage=coverage,
    )


def _run(design, model, effect, studies: int, seeds, alpha, bootstrap, coverage, workers, say) -> Tally:
    from armcli.analysis.calibration import merge

    parts = max(1, min(workers * 4, studies // 25 or 1))
    sizes = [studies // parts + (i < studies % parts) for i in range(parts)]
    jobs = [
        (design, model, effect, n, seed, alpha, bootstrap, coverage) for n, seed in zip(sizes, seeds.spawn(parts)) if n
    ]
    done = 0
    tallies: list[Tally] = []
    if workers <= 1:
        results = map(_chunk, jobs)
        for job, tally in zip(jobs, results):
            tallies.append(tally)
            done += job[3]
            say(done, studies)
        return merge(tallies)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for job, tally in zip(jobs, pool.map(_chunk, jobs)):
            tallies.append(tally)
            done += job[3]
            say(done, studies)
    return merge(tallies)


def study_design(spec, timeouts: float | None, trials):
    """The calibration's design and null model from a study: its participants' orders, tasks, trials and
    the spread of its successful times; the time limit the study's own, or (``timeouts``) the one at which
    that share of null trials time out."""
    from armcli.analysis import stats
    from armcli.analysis.calibration import Design, fit_time_model

    try:
        model = fit_time_model(trials)
    except ValueError as exc:
        raise ArmcliError(f"{spec.folder}: {exc}; run the study first (armcli study run)") from None
    orders = spec.orders()
    limit = spec.time_limit_s
    if timeouts is not None:
        limit = math.exp(model.mu + model.sd_total * float(stats.norm_ppf(1 - timeouts)))
    design = Design(tuple(tuple(orders[p]) for p in spec.participants), tuple(spec.tasks), spec.trials, limit)
    return design, model


def known_effect(interfaces: list[str], ratio: float):
    """The effect the power is counted at: each interface in the study's order ``ratio`` times slower than
    the one before, each later position in a participant's order 0.95 times the one before (practice),
    and the second task 1.5 times the first."""
    from armcli.analysis.calibration import Effect

    return Effect(
        interface={name: ratio**i for i, name in enumerate(interfaces)},
        position={pos: 0.95 ** (pos - 1) for pos in range(1, len(interfaces) + 1)},
        task={2: 1.5},
    )


def run_calibration(
    folder: str | os.PathLike,
    *,
    studies: int = 2000,
    power_studies: int = 500,
    effect: float = 1.25,
    timeouts: float | None = 0.10,
    alpha: float = 0.05,
    bootstrap: int = 500,
    seed: int = 1,
    workers: int = 2,
    say: Callable[[str], None] = lambda text: None,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
) -> Calibration:
    """The calibration suite of a study (see :mod:`armcli.analysis.calibration`); writes
    ``DIR/calibration/`` (calibration.csv, calibration.md) whole and returns the results."""
    import numpy as np

    from armcli.analysis.calibration import Effect, null_truth
    from armcli.study import load_study
    from armcli.study.table import load_study_trials

    folder = Path(folder)
    _check_options(studies, power_studies, effect, timeouts, alpha, bootstrap, workers, seed)
    spec = load_study(folder)
    data = load_study_trials(spec)
    if data.trials.empty:
        raise ArmcliError(f"{folder}: no trials yet; run the study first (armcli study run)")
    design, model = study_design(spec, timeouts, data.trials)
    truth = null_truth(design, model)
    say(
        f"null model from {folder}: median {math.exp(model.mu):.2f} s; SD of log time: participant "
        f"{model.sd_person:.3f}, cell {model.sd_cell:.3f}, trial {model.sd_trial:.3f}; time limit "
        f"{design.time_limit_s:.2f} s ({100 * (1 - truth['success_rate']):.1f}% of null trials time out)"
    )
    seeds = np.random.SeedSequence([seed, 0xCA1])
    null_seeds, effect_seeds = seeds.spawn(2)
    null = _run(
        design, model, Effect(), studies, null_seeds, alpha, bootstrap, True, workers,
        lambda done, total: progress("null studies", done, total),
    )  # fmt: skip
    shifted = known_effect(list(spec.interfaces), effect)
    powered = None
    if power_studies:
        powered = _run(
            design, model, shifted, power_studies, effect_seeds, alpha, bootstrap, False, workers,
            lambda done, total: progress("studies with the effect", done, total),
        )  # fmt: skip
    table = results_table(null, powered, alpha)
    assumptions = {
        "study": str(folder),
        "participants": len(design.orders),
        "design": f"{len(design.orders[0])} interfaces x {len(design.tasks)} task(s) x {design.trials} trials, "
        "counterbalanced as the study is",
        "null model": f"log-normal times, median {math.exp(model.mu):.3f} s, SD participant {model.sd_person:.4f}, "
        f"cell {model.sd_cell:.4f}, trial {model.sd_trial:.4f} (fitted to the study's successful trials)",
        "time limit s": round(design.time_limit_s, 3),
        "null timeouts": f"{100 * (1 - truth['success_rate']):.1f}% of trials",
        "null studies": studies,
        "studies with the effect": power_studies,
        "effect": shifted.describe(),
        "alpha": alpha,
        "bootstrap replicates": bootstrap,
        "seed": seed,
        "targets": f"type I {100 * TYPE_I_TARGET[0]:.1f}-{100 * TYPE_I_TARGET[1]:.1f}% at 5%; coverage "
        f"{100 * COVERAGE_TARGET[0]:.0f}-{100 * COVERAGE_TARGET[1]:.0f}% for 95%",
    }
    from armcli.study.lock import study_lock

    with study_lock(folder, "calibrate", wait_s=30.0):
        target = _write(folder / "calibration", table, assumptions)
    return Calibration(table, assumptions, target)


def _check_options(studies, power_studies, effect, timeouts, alpha, bootstrap, workers, seed) -> None:
    """Refuse an option out of its range, naming it and the value."""
    if not 100 <= studies <= 1_000_000:
        raise ArmcliError(f"--studies must be from 100 to 1000000, got {studies}")
    if not 0 <= power_studies <= 1_000_000:
        raise ArmcliError(f"--power-studies must be from 0 to 1000000, got {power_studies}")
    if not (math.isfinite(effect) and 1 < effect <= 10):
        raise ArmcliError(f"--effect must be a time ratio above 1 and at most 10, got {effect}")
    if timeouts is not None and not (math.isfinite(timeouts) and 0 < timeouts < 0.5):
        raise ArmcliError(f"--timeouts must be a share above 0 and below 0.5, got {timeouts}")
    if not 0 < alpha < 1:
        raise ArmcliError(f"--alpha must be between 0 and 1, got {alpha}")
    if not 100 <= bootstrap <= 100_000:
        raise ArmcliError(f"--bootstrap must be from 100 to 100000, got {bootstrap}")
    if not 1 <= workers <= 256:
        raise ArmcliError(f"--workers must be from 1 to 256, got {workers}")
    if seed < 0:
        raise ArmcliError(f"--seed must be 0 or more, got {seed}")


def results_table(null, powered, alpha: float):
    """One row per test (type I, and power with ``powered``) and per interval (coverage)."""
    import pandas as pd

    from armcli.analysis import stats

    band = TYPE_I_TARGET if abs(alpha - 0.05) < 1e-12 else (alpha * 0.7, alpha * 1.3)
    rows = []
    for name, (hits, n) in null.rejections.items():
        ci = stats.wilson_ci(hits, n)
        row = {"kind": "type I", "name": name, "rate": hits / n, "ci_low": ci[0], "ci_high": ci[1], "studies": n}
        low, high = band
        size = null.attainable.get(name)
        if size is not None and size < alpha:  # an exact discrete test: the band around what it can reach
            low, high = size - (alpha - band[0]), size + (band[1] - alpha)
            row["attainable"] = size
        row |= {"target": f"{100 * low:.1f}-{100 * high:.1f}%", "passed": low <= hits / n <= high}
        if powered is not None and name in powered.rejections:
            got, m = powered.rejections[name]
            row["power"] = got / m
        rows.append(row)
    for name, (hits, n) in null.covered.items():
        ci = stats.wilson_ci(hits, n)
        rows.append(
            {
                "kind": "coverage",
                "name": name,
                "rate": hits / n,
                "ci_low": ci[0],
                "ci_high": ci[1],
                "studies": n,
                "target": f"{100 * COVERAGE_TARGET[0]:.0f}-{100 * COVERAGE_TARGET[1]:.0f}%",
                "passed": COVERAGE_TARGET[0] <= hits / n <= COVERAGE_TARGET[1],
            }
        )
    for name, n in null.not_tested.items():
        rows.append({"kind": "not run", "name": name, "studies": n, "passed": True})
    return pd.DataFrame(rows)


def _write(target: Path, table, assumptions: dict) -> Path:
    from armcli.formats.atomic import atomic_folder

    with atomic_folder(target) as staging:
        table.to_csv(staging / "calibration.csv", index=False)
        lines = ["# Calibration of the report's tests and intervals", ""]
        lines += [f"- {k}: {v}" for k, v in assumptions.items()]
        lines += ["", "| kind | test or interval | rate | 95% CI | target | power | verdict |", "| --- " * 7 + "|"]
        for _, row in table.iterrows():
            if row["kind"] == "not run":
                lines.append(f"| not run | {row['name']} | | | | | could not run in {row['studies']} studies |")
                continue
            power = row.get("power", math.nan)
            power = f"{100 * power:.1f}%" if isinstance(power, float) and math.isfinite(power) else ""
            lines.append(
                f"| {row['kind']} | {row['name']} | {100 * row['rate']:.1f}% | "
                f"{100 * row['ci_low']:.1f}-{100 * row['ci_high']:.1f}% | {row['target']} | {power} | "
                f"{'PASS' if row['passed'] else 'FAIL'} |"
            )
        lines += ["", "Not calibrated:", ""] + [f"- {text}" for text in NOT_CALIBRATED]
        (staging / "calibration.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return target
