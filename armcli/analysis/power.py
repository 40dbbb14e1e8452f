"""Power by simulated cohorts: draw cohorts of N participants (with replacement, from a pool of simulated
participants, as many from each counterbalancing order) and count how often each effect the report tests
comes out significant under the report's own tests. Pure: cell means in, a power table out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from armcli.analysis import outcomes, stats


@dataclass(frozen=True)
class CohortArrays:
    """A pool (or a cohort) as arrays, participants x interfaces x tasks, the interfaces and tasks sorted as
    the report's tests sort them: ``times`` the mean log time of the successful trials; ``wins`` and
    ``trials`` the successes and trials (None: no success-rate effects)."""

    people: list[str]
    interfaces: list[str]
    tasks: list
    times: np.ndarray
    wins: np.ndarray | None = None
    trials: np.ndarray | None = None


def cohort_arrays(cells: pd.DataFrame, success: pd.DataFrame | None = None) -> CohortArrays:
    """:class:`CohortArrays` from one row per participant, interface and task (``value``; and ``wins``,
    ``trials`` in ``success``); every participant must have every cell."""
    people = sorted(cells["participant"].unique())
    interfaces = sorted(cells["interface"].unique())
    tasks = sorted(cells["task"].unique())
    full = pd.MultiIndex.from_product([people, interfaces, tasks])
    shape = (len(people), len(interfaces), len(tasks))

    def block(frame: pd.DataFrame, column: str) -> np.ndarray:
        table = frame.set_index(["participant", "interface", "task"])[column]
        values = table.reindex(full).to_numpy(dtype=float).reshape(shape)
        if np.isnan(values).any():
            raise ValueError("every participant needs every interface and task")
        return values

    if success is None:
        return CohortArrays(people, interfaces, tasks, block(cells, "value"))
    return CohortArrays(
        people, interfaces, tasks, block(cells, "value"), block(success, "wins"), block(success, "trials")
    )


def _significant(p: float, alpha: float) -> bool:
    return bool(p < alpha) if math.isfinite(p) else False


def array_effects(
    pool: CohortArrays, drawn: np.ndarray, *, primary: str, alpha: float, rng: np.random.Generator | None = None
) -> dict[str, bool]:
    """Which effects the cohort of the pool's participants ``drawn`` (indices, repeats allowed) shows at
    ``alpha``: the interface main effect by the primary analysis (RM-ANOVA, Greenhouse-Geisser p; or
    Friedman per task), the interface x task interaction (RM-ANOVA), each pairwise interface contrast per
    task (Wilcoxon signed-rank, Holm within the task) and, with successes, the success-rate difference per
    task (the report's test of record: the within-participant permutation test, 1999 permutations drawn
    from ``rng``; not significant when no trial failed or none succeeded)."""
    out: dict[str, bool] = {}
    y = pool.times[drawn]
    if len(pool.tasks) > 1:
        rows = {row["effect"]: row for row in stats.rm_anova_array(y, ["interface", "task"])}
        if primary != "friedman":
            out["interface (RM-ANOVA)"] = _significant(rows["interface"]["p_gg"], alpha)
        out["interface x task (RM-ANOVA)"] = _significant(rows["interface * task"]["p_gg"], alpha)
    elif primary != "friedman":
        (row,) = stats.rm_anova_array(y[:, :, 0], ["interface"])
        out["interface (RM-ANOVA)"] = _significant(row["p_gg"], alpha)
    for t, task in enumerate(pool.tasks):
        values = y[:, :, t]
        if primary == "friedman" and len(pool.interfaces) >= 3:
            out[f"interface, task {task} (Friedman)"] = _significant(stats.friedman_array(values)["p"], alpha)
        pairs = stats.wilcoxon_pairs(values, pool.interfaces)
        for pair, p_holm in zip(pairs, stats.holm([pair["p"] for pair in pairs])):
            out[f"{pair['a']} vs {pair['b']}, task {task} (Wilcoxon, Holm)"] = bool(p_holm < alpha)
    if pool.wins is not None and pool.trials is not None:
        draws = rng if rng is not None else np.random.default_rng(0)
        for t, task in enumerate(pool.tasks):
            p = outcomes.success_permutation_test(pool.wins[drawn, :, t], pool.trials[drawn, :, t], draws)["p"]
            out[f"success rate, task {task} (permutation)"] = _significant(p, alpha)
    return out


def cohort_effects(
    cells: pd.DataFrame, *, primary: str, alpha: float, success: pd.DataFrame | None = None
) -> dict[str, bool]:
    """:func:`array_effects` of one cohort given as tables: ``cells`` one row per participant, interface
    and task with ``value`` (the mean log time of the successful trials); ``success`` with ``wins`` and
    ``trials``."""
    arrays = cohort_arrays(cells, success)
    rng = np.random.default_rng(len(arrays.people))
    return array_effects(arrays, np.arange(len(arrays.people)), primary=primary, alpha=alpha, rng=rng)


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
    progress: Callable[[int, int], None] = lambda done, total: None,
) -> pd.DataFrame:
    """Power at each cohort size: for each of ``replicates`` cohorts of N (N / groups participants drawn
    with replacement from each group, ``groups`` mapping each pool participant to its counterbalancing
    order), the effects of :func:`cohort_effects` (``success``: the pool's successes and trials per
    participant and cell, for the success-rate effects); power is the share significant (:func:`tally`)."""
    by_group: dict[str, list[str]] = {}
    for person, group in sorted(groups.items()):
        by_group.setdefault(group, []).append(person)
    arrays = cohort_arrays(cells[cells["participant"].isin(groups)], success)
    position = {person: i for i, person in enumerate(arrays.people)}
    members = {group: np.array([position[p] for p in people]) for group, people in by_group.items()}
    hits: dict[int, dict[str, int]] = {}
    done, total = 0, replicates * len(sizes)
    for n in sizes:
        if n % len(by_group):
            raise ValueError(f"a cohort of {n} is not a multiple of the {len(by_group)} counterbalancing orders")
        per = n // len(by_group)
        counts = hits.setdefault(n, {})
        for _ in range(replicates):
            drawn = np.concatenate(
                [members[group][rng.integers(0, len(members[group]), size=per)] for group in sorted(by_group)]
            )
            for effect, significant in array_effects(arrays, drawn, primary=primary, alpha=alpha, rng=rng).items():
                counts[effect] = counts.get(effect, 0) + int(significant)
            done += 1
            if done % 25 == 0 or done == total:
                progress(done, total)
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


def _mean_interval(values: np.ndarray) -> tuple[float, float, float]:
    """A mean and its 95% t interval over participants."""
    n = len(values)
    mean = float(values.mean())
    if n < 2:
        return mean, math.nan, math.nan
    half = float(stats.t_ppf(0.975, n - 1)) * float(values.std(ddof=1)) / math.sqrt(n)
    return mean, mean - half, mean + half


def simulated_effects(pool: CohortArrays) -> dict[str, str]:
    """What each power row tests, as the simulated population holds it (from the pool's own participants,
    with 95% CIs): the time ratio of each pair of interfaces per task (geometric means), the interfaces'
    spread (the largest over the smallest time ratio) for the main effect and Friedman, how much the pairs'
    ratios differ between tasks for the interaction, and the interfaces' success rates."""
    out: dict[str, str] = {}
    y = pool.times  # (people, interfaces, tasks): mean log times
    names = pool.interfaces

    def ratio_text(diff: np.ndarray) -> str:
        mean, low, high = _mean_interval(diff)
        return f"time ratio {math.exp(mean):.2f} [{math.exp(low):.2f}, {math.exp(high):.2f}]"

    per_interface = y.mean(axis=(0, 2))
    slow, fast = int(np.argmax(per_interface)), int(np.argmin(per_interface))
    spread = ratio_text(y[:, slow, :].mean(axis=1) - y[:, fast, :].mean(axis=1))
    out["interface (RM-ANOVA)"] = f"{names[slow]} / {names[fast]} {spread}"
    if len(pool.tasks) > 1:
        contrasts = (y[:, slow, -1] - y[:, fast, -1]) - (y[:, slow, 0] - y[:, fast, 0])
        out["interface x task (RM-ANOVA)"] = (
            f"{names[slow]} / {names[fast]} in task {pool.tasks[-1]} over task {pool.tasks[0]}: {ratio_text(contrasts)}"
        )
    for t, task in enumerate(pool.tasks):
        values = y[:, :, t]
        by = values.mean(axis=0)
        hi, lo = int(np.argmax(by)), int(np.argmin(by))
        out[f"interface, task {task} (Friedman)"] = (
            f"{names[hi]} / {names[lo]} {ratio_text(values[:, hi] - values[:, lo])}"
        )
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                a, b = sorted((names[i], names[j]))
                ia, ib = names.index(a), names.index(b)
                out[f"{a} vs {b}, task {task} (Wilcoxon, Holm)"] = (
                    f"{a} / {b} {ratio_text(values[:, ia] - values[:, ib])}"
                )
        if pool.wins is not None and pool.trials is not None:
            rates = pool.wins[:, :, t].sum(axis=0) / pool.trials[:, :, t].sum(axis=0)
            out[f"success rate, task {task} (permutation)"] = "success " + ", ".join(
                f"{name} {100 * rate:.1f}%" for name, rate in zip(names, rates)
            )
    return out


def smallest_p(effect: str, n: int, interfaces: int, alpha: float) -> str:
    """Why an effect cannot be significant at cohort size ``n`` whatever the data, or "" when it can: an
    exact signed-rank test of n pairs cannot go below 2 / 2^n, which Holm multiplies by the pairs in the
    family; an exact Friedman test of n participants cannot go below (k!)^(1 - n)."""
    if "(Wilcoxon, Holm)" in effect:
        pairs = interfaces * (interfaces - 1) // 2
        floor = pairs * 2.0 / 2.0**n
        if floor >= alpha:
            return (
                f"an exact Wilcoxon test of {n} pairs cannot reach p < {alpha:g} after Holm over {pairs} pairs "
                f"(its smallest p is {pairs} x 2 / 2^{n} = {floor:.3f})"
            )
    if "(Friedman)" in effect:
        floor = float(math.factorial(interfaces)) ** (1 - n)
        if floor >= alpha:
            return (
                f"an exact Friedman test of {n} participants cannot reach p < {alpha:g} (its smallest p is {floor:.3f})"
            )
    return ""


def explain(table: pd.DataFrame, pool: CohortArrays | None, interfaces: int, alpha: float) -> pd.DataFrame:
    """The power table with ``effect_size`` (what each effect row tests, see :func:`simulated_effects`) and
    ``why`` (where power is under 5%: the test's floor at that size, else that the simulated effect is too
    small for it there)."""
    sizes = simulated_effects(pool) if pool is not None else {}
    reasons = []
    for _, row in table.iterrows():
        reason = ""
        if row["power"] < 0.05:
            reason = smallest_p(row["effect"], int(row["n"]), interfaces, alpha) or (
                "the simulated effect is too small for this test at this size"
            )
        reasons.append(reason)
    return table.assign(effect_size=[sizes.get(e, "") for e in table["effect"]], why=reasons)
