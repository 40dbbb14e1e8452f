"""Power by simulated cohorts: draw cohorts of N participants (with replacement, from a pool of simulated
participants, as many from each counterbalancing order) and count how often each effect the report tests
comes out significant under the report's own tests. Pure: cell means in, a power table out.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from armcli.analysis import outcomes, stats


def success_effects(success: pd.DataFrame, *, alpha: float, tasks: list) -> dict[str, bool]:
    """Per task, whether the success rate differs by interface at ``alpha``: the report's binomial GEE
    (exchangeable within participants, robust Wald test). Not significant when not estimable (an
    interface succeeded in every trial or in none: there is no difference the test can find).

    ``success``: one row per participant, interface and task with ``wins`` and ``trials``."""
    out = {}
    for task in tasks:
        part = success[success["task"] == task]
        wins = part.pivot(index="participant", columns="interface", values="wins")
        trials = part.pivot(index="participant", columns="interface", values="trials")
        try:
            p = outcomes.success_gee_tables(wins.to_numpy(float), trials.to_numpy(float), list(wins.columns))["p"]
        except stats.NOT_ESTIMABLE:
            p = math.nan
        out[f"success rate, task {task} (GEE)"] = bool(p < alpha) if math.isfinite(p) else False
    return out


def cohort_effects(
    cells: pd.DataFrame, *, primary: str, alpha: float, tasks: list, success: pd.DataFrame | None = None
) -> dict[str, bool]:
    """Which effects one cohort shows at ``alpha``: the interface main effect by the primary analysis
    (RM-ANOVA, Greenhouse-Geisser p; or Friedman per task), the interface x task interaction (RM-ANOVA),
    each pairwise interface contrast per task (Wilcoxon signed-rank, Holm within the task) and, given
    ``success``, the success-rate difference per task (:func:`success_effects`).

    ``cells``: one row per participant, interface and task with ``value``, the mean log time of the
    successful trials."""
    out: dict[str, bool] = {}
    within = ["interface", "task"] if len(tasks) > 1 else ["interface"]
    frame = cells if len(tasks) > 1 else cells.drop(columns=["task"])
    anova = stats.rm_anova(frame, dv="value", subject="participant", within=within).set_index("effect")
    if primary != "friedman":
        p = anova.loc["interface", "p_gg"]
        out["interface (RM-ANOVA)"] = bool(p < alpha) if math.isfinite(p) else False
    if len(tasks) > 1:
        p = anova.loc["interface * task", "p_gg"]
        out["interface x task (RM-ANOVA)"] = bool(p < alpha) if math.isfinite(p) else False
    for task in tasks:
        part = cells[cells["task"] == task]
        if primary == "friedman" and part["interface"].nunique() >= 3:
            f = stats.friedman(part, dv="value", subject="participant", within="interface")
            out[f"interface, task {task} (Friedman)"] = bool(f["p"] < alpha) if math.isfinite(f["p"]) else False
        for _, w in stats.wilcoxon_pairwise(part, dv="value", subject="participant", within="interface").iterrows():
            out[f"{w['a']} vs {w['b']}, task {task} (Wilcoxon, Holm)"] = bool(w["p_holm"] < alpha)
    if success is not None:
        out.update(success_effects(success, alpha=alpha, tasks=tasks))
    return out


def tally(hits: dict[int, dict[str, int]], replicates: int) -> pd.DataFrame:
    """Power from counts: ``hits[n][effect]`` significant cohorts of ``replicates`` at each size, with a
    Wilson 95% CI. Returns ``effect, n, power, ci_low, ci_high, replicates``."""
    rows = []
    for n, counts in hits.items():
        for effect, count in counts.items():
            low, high = stats.wilson_ci(count, replicates)
            rows.append(
                {
                    "effect": effect,
                    "n": n,
                    "power": count / replicates,
                    "ci_low": low,
                    "ci_high": high,
                    "replicates": replicates,
                }
            )
    return pd.DataFrame(rows)


def power_table(
    cells: pd.DataFrame,
    groups: dict[str, str],
    *,
    sizes: list[int],
    replicates: int,
    rng: np.random.Generator,
    primary: str = "rm_anova",
    alpha: float = 0.05,
    success: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Power at each cohort size: for each of ``replicates`` cohorts of N (N / groups participants drawn
    with replacement from each group, ``groups`` mapping each pool participant to its counterbalancing
    order), the effects of :func:`cohort_effects` (``success``: the pool's successes and trials per
    participant and cell, for the success-rate effects); power is the share significant (:func:`tally`)."""
    by_group: dict[str, list[str]] = {}
    for person, group in sorted(groups.items()):
        by_group.setdefault(group, []).append(person)
    tasks = sorted(cells["task"].unique())
    indexed = {p: frame for p, frame in cells.groupby("participant")}
    indexed_success = {} if success is None else {p: frame for p, frame in success.groupby("participant")}
    hits: dict[int, dict[str, int]] = {}
    for n in sizes:
        if n % len(by_group):
            raise ValueError(f"a cohort of {n} is not a multiple of the {len(by_group)} counterbalancing orders")
        per = n // len(by_group)
        counts = hits.setdefault(n, {})
        for _ in range(replicates):
            drawn, drawn_success = [], []
            for group in sorted(by_group):
                members = by_group[group]
                for j, i in enumerate(rng.integers(0, len(members), size=per)):
                    drawn.append(indexed[members[i]].assign(participant=f"{group}#{j}"))
                    if success is not None:
                        drawn_success.append(indexed_success[members[i]].assign(participant=f"{group}#{j}"))
            effects = cohort_effects(
                pd.concat(drawn),
                primary=primary,
                alpha=alpha,
                tasks=tasks,
                success=pd.concat(drawn_success) if success is not None else None,
            )
            for effect, significant in effects.items():
                counts[effect] = counts.get(effect, 0) + int(significant)
    return tally(hits, replicates)


def smallest_sizes(table: pd.DataFrame, levels=(0.8, 0.9)) -> pd.DataFrame:
    """Per effect, the smallest N whose power reaches each level (NaN: none of the sizes tried)."""
    rows = []
    for effect, part in table.groupby("effect", sort=False):
        row = {"effect": effect}
        for level in levels:
            reached = part[part["power"] >= level]["n"]
            row[f"n_for_{round(100 * level)}"] = int(reached.min()) if len(reached) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)
