"""Calibration of the report's tests and intervals by simulation: studies of the report's own design
(participants, counterbalanced interface orders, tasks, trials, time limit) drawn from a log-normal model of
trial times with the study's own spread (participant, participant x interface x task cell, trial), run
through the report's analysis, and counted: how often each test rejects when nothing differs (its Type I
error), how often each interval holds the value it estimates (its coverage), and how often each test
rejects at a known effect (its power). Pure: a design, a model and a generator in; counts out.

The model, on log seconds, for participant p, interface i at position o of p's order, task t and trial r::

    log T = mu + log(interface_ratio[i]) + log(position_ratio[o]) + log(task_ratio[t])
            + u_p + v_pit + e_pitr,   u ~ N(0, sd_person), v ~ N(0, sd_cell), e ~ N(0, sd_trial)

and a trial longer than the time limit is a timeout (recorded at the limit, as a session records one). Under
the null every ratio is 1, so every true value an interval estimates is known exactly: a time, hazard or odds
ratio of 1, a rank-biserial r of 0, a Kaplan-Meier median of exp(mu) and a success rate of
Phi((log limit - mu) / sd_total) in every cell.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from armcli.analysis import stats
from armcli.analysis.analyse import Analysis, Columns, analyse


@dataclass(frozen=True)
class Design:
    """What a study runs: each participant's interface order (``orders``, one tuple per participant), the
    tasks, the trials per session and the time limit (s)."""

    orders: tuple[tuple[str, ...], ...]
    tasks: tuple[int, ...]
    trials: int
    time_limit_s: float

    @property
    def interfaces(self) -> list[str]:
        return sorted(self.orders[0])


@dataclass(frozen=True)
class TimeModel:
    """The spread of log trial times (natural log of seconds): ``mu`` the log of the median time; the
    standard deviations of a participant's own level, of a participant's cell (interface x task) about it,
    and of a trial about its cell."""

    mu: float
    sd_person: float
    sd_cell: float
    sd_trial: float

    @property
    def sd_total(self) -> float:
        return math.sqrt(self.sd_person**2 + self.sd_cell**2 + self.sd_trial**2)


@dataclass(frozen=True)
class Effect:
    """Time ratios the simulated study holds: per interface, per position in the order (1-based) and per
    task; a name missing from a mapping has ratio 1. ``Effect()`` is the null."""

    interface: dict[str, float] = field(default_factory=dict)
    position: dict[int, float] = field(default_factory=dict)
    task: dict[int, float] = field(default_factory=dict)

    def describe(self) -> str:
        parts = [f"{name} {ratio:g}x" for name, ratio in self.interface.items() if ratio != 1]
        parts += [f"position {pos} {ratio:g}x" for pos, ratio in self.position.items() if ratio != 1]
        parts += [f"task {task} {ratio:g}x" for task, ratio in self.task.items() if ratio != 1]
        return ", ".join(parts) or "none (the null)"


def fit_time_model(trials: pd.DataFrame, *, time: str = "task_time_s", success: str = "success") -> TimeModel:
    """The spread of a study's successful log times by moments: the cells' fixed means (interface x task)
    taken out, the trial SD is the pooled SD within participant cells, the cell SD what the cells' means
    vary beyond it, and the participant SD what participants' means vary beyond that (each at least 0).
    ``mu`` is the mean log time. Raises ValueError when there are too few trials to tell them apart."""
    ok = trials[trials[success].astype(bool)]
    y = np.log(ok[time].to_numpy(float))
    key = ok["interface"].astype(str) + "/" + ok["task"].astype(str)
    y = y - pd.Series(y).groupby(key.to_numpy()).transform("mean").to_numpy()
    frame = pd.DataFrame({"p": ok["participant"].astype(str).to_numpy(), "c": key.to_numpy(), "y": y})
    cells = frame.groupby(["p", "c"])["y"].agg(["mean", "var", "size"])
    if len(cells) < 4 or (cells["size"] < 2).all() or frame["p"].nunique() < 3:
        raise ValueError("too few participants or trials to estimate the spread of the times")
    within = float(np.average(cells["var"].fillna(0), weights=cells["size"] - 1))
    per_cell = float(np.mean(1 / cells["size"]))
    person_means = cells.groupby(level="p")["mean"].mean()
    cells_per_person = len(cells) / len(person_means)
    # a cell's mean less its participant's: (1 - 1/C) of the cell's own variance and its trials' mean's
    cell_spread = float(np.square(cells["mean"].sub(person_means, level="p")).sum()) / (len(cells) - len(person_means))
    cell_var = max(cell_spread - within * per_cell, 0.0)
    person_var = max(float(person_means.var()) - (cell_var + within * per_cell) / cells_per_person, 0.0)
    mu = float(np.mean(np.log(ok[time].to_numpy(float))))
    return TimeModel(mu, math.sqrt(person_var), math.sqrt(cell_var), math.sqrt(within))


def simulate_trials(design: Design, model: TimeModel, effect: Effect, rng: np.random.Generator) -> pd.DataFrame:
    """One simulated study's trials table (one row per trial; the columns the report reads)."""
    people = len(design.orders)
    width = max(2, len(str(people)))
    k, tasks, n = len(design.orders[0]), len(design.tasks), design.trials
    shape = (people, k, tasks)
    # each participant's interfaces in their order: the interface's and the position's ratios together
    ratios = np.array(
        [
            [effect.interface.get(name, 1.0) * effect.position.get(pos, 1.0) for pos, name in enumerate(order, 1)]
            for order in design.orders
        ]  # fmt: skip
    )
    task_ratios = np.array([effect.task.get(t, 1.0) for t in design.tasks])
    level = (
        model.mu + rng.normal(0.0, model.sd_person, size=(people, 1, 1)) + rng.normal(0.0, model.sd_cell, size=shape)
    )
    level = level + np.log(ratios)[:, :, None] + np.log(task_ratios)[None, None, :]
    log_time = level[..., None] + rng.normal(0.0, model.sd_trial, size=(*shape, n))
    seconds = np.exp(log_time)
    success = seconds <= design.time_limit_s
    p, o, t, r = np.indices((people, k, tasks, n)).reshape(4, -1)
    names = np.array(design.orders)  # (people, k): the interface at each position
    return pd.DataFrame(
        {
            "participant": np.char.add("P", np.char.zfill((p + 1).astype(str), width)),
            "interface": names[p, o],
            "task": np.asarray(design.tasks)[t],
            "trial": r + 1,
            "task_time_s": np.where(success, seconds, design.time_limit_s).reshape(-1),
            "success": success.reshape(-1),
            "timeout": ~success.reshape(-1),
            "collisions": 0,
            "order": o + 1,
        }
    )


@dataclass
class Tally:
    """Counts per test (rejections at alpha) and per interval (coverage), over simulated studies."""

    rejections: dict[str, list[int]] = field(default_factory=dict)  # name -> [rejected, tested]
    covered: dict[str, list[int]] = field(default_factory=dict)  # name -> [covered, estimated]
    not_tested: dict[str, int] = field(default_factory=dict)  # name -> studies where it could not run
    attainable: dict[str, float] = field(default_factory=dict)  # name -> an exact discrete test's true size

    def test(self, name: str, p: float, alpha: float) -> None:
        if not math.isfinite(p):
            self.not_tested[name] = self.not_tested.get(name, 0) + 1
            return
        counts = self.rejections.setdefault(name, [0, 0])
        counts[0] += int(p < alpha)
        counts[1] += 1

    def interval(self, name: str, low: float, high: float, truth: float) -> None:
        if not (math.isfinite(low) and not math.isnan(high)):
            self.not_tested[name] = self.not_tested.get(name, 0) + 1
            return
        counts = self.covered.setdefault(name, [0, 0])
        counts[0] += int(low <= truth <= high)
        counts[1] += 1


def score_study(a: Analysis, tally: Tally, *, alpha: float, truth: dict[str, float], coverage: bool) -> None:
    """Count one analysed study: each test the report prints (p < alpha) and, with ``coverage``, whether each
    interval holds its true value (``truth``: ``km_median``, ``success_rate``; every ratio's truth is 1 and
    every r's 0 under the null)."""
    if a.anova is not None:
        for _, row in a.anova.iterrows():
            tally.test(f"RM-ANOVA {row['effect']}", float(row["p_gg"]), alpha)
    for task, entry in a.per_task.items():
        if "friedman" in entry:
            tally.test(f"Friedman, task {task}", float(entry["friedman"]["p"]), alpha)
        if "wilcoxon" in entry:
            pairs = entry["wilcoxon"]
            for _, row in pairs.iterrows():
                name = f"Wilcoxon {row['a']} vs {row['b']}, task {task}"
                tally.test(name, float(row["p"]), alpha)
                if int(row["n"]) <= 50:  # exact below 50 pairs: it rejects at its attainable size, not alpha
                    tally.attainable.setdefault(name, stats.signed_rank_size(int(row["n"]), alpha))
            tally.test(f"Wilcoxon pairs with Holm (any), task {task}", float(pairs["p_holm"].min()), alpha)
    for task, test in a.success_tests.items():
        tally.test(f"success rates (permutation), task {task}", float(test["p"]), alpha)
    for task, model in a.success_models.items():
        tally.test(f"success GEE, task {task}", float(model.get("p", math.nan)), alpha)
        if coverage and "terms" in model:
            for _, row in model["terms"].iterrows():
                tally.interval(f"success GEE odds ratio {row['term']}, task {task}", row["ci_low"], row["ci_high"], 1.0)
    for task, model in a.cox.items():
        tally.test(f"Cox (stratified), task {task}", float(model.get("p", math.nan)), alpha)
        if coverage and "terms" in model:
            for _, row in model["terms"].iterrows():
                tally.interval(f"Cox hazard ratio {row['term']}, task {task}", row["ci_low"], row["ci_high"], 1.0)
    if a.mixed is not None:
        for _, row in a.mixed["terms"].iterrows():
            if row["term"].startswith("baseline"):
                continue
            tally.test(f"LMM {row['term']}", float(row["p"]), alpha)
            if coverage:
                tally.interval(f"LMM time ratio {row['term']}", row["ratio_ci_low"], row["ratio_ci_high"], 1.0)
    if a.order_effect is not None:
        tally.test("order (cell means, F)", float(a.order_effect["p"]), alpha)
    if not coverage:
        return
    for task, table in a.effects.items():
        for _, row in table.iterrows():
            if row["effect"].startswith("time ratio"):
                tally.interval(f"{row['effect']}, task {task}", row["ci_low"], row["ci_high"], 1.0)
            elif row["effect"].startswith("rank-biserial"):
                tally.interval(f"{row['effect']}, task {task}", row["ci_low"], row["ci_high"], 0.0)
    if a.censored is not None:
        for _, row in a.censored.iterrows():
            name = f"Kaplan-Meier median {row['interface']}, task {row['task']}"
            tally.interval(name, row["km_ci_low"], row["km_ci_high"], truth["km_median"])
    if a.success_rates is not None:
        for _, row in a.success_rates.iterrows():
            name = f"success rate {row['interface']}, task {row['task']}"
            tally.interval(name, row["ci_low"], row["ci_high"], truth["success_rate"])


def null_truth(design: Design, model: TimeModel) -> dict[str, float]:
    """The true values the null model gives every cell."""
    z = (math.log(design.time_limit_s) - model.mu) / model.sd_total
    return {"km_median": math.exp(model.mu), "success_rate": 1 - stats.norm_sf(z)}


def run_studies(
    design: Design,
    model: TimeModel,
    effect: Effect,
    *,
    studies: int,
    rng: np.random.Generator,
    alpha: float = 0.05,
    bootstrap: int = 500,
    coverage: bool = True,
    done: Callable[[int], None] = lambda count: None,
) -> Tally:
    """Simulate and analyse ``studies`` studies; the intervals are scored only with ``coverage`` (their
    true values are known under the null). ``done(count)`` is told after each study."""
    tally = Tally()
    truth = null_truth(design, model)
    for number in range(studies):
        trials = simulate_trials(design, model, effect, rng)
        seed = int(rng.integers(0, 2**31))
        a = analyse(trials, Columns(), "calibration", condition_order=design.interfaces, bootstrap=(bootstrap, seed))
        score_study(a, tally, alpha=alpha, truth=truth, coverage=coverage)
        done(number + 1)
    return tally


def merge(tallies: Iterable[Tally]) -> Tally:
    """One tally of several (the parts of a run split over workers)."""
    out = Tally()
    for tally in tallies:
        for mine, theirs in ((out.rejections, tally.rejections), (out.covered, tally.covered)):
            for name, (hits, n) in theirs.items():
                counts = mine.setdefault(name, [0, 0])
                counts[0] += hits
                counts[1] += n
        for name, n in tally.not_tested.items():
            out.not_tested[name] = out.not_tested.get(name, 0) + n
        for name, size in tally.attainable.items():
            out.attainable.setdefault(name, size)
    return out
