"""The analysis of a trials table: every statistic of :mod:`armcli.analysis.stats`, as plain values."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from armcli.analysis import stats
from armcli.errors import ArmcliError


@dataclass(frozen=True)
class Columns:
    """Which columns of the trials table mean what."""

    subject: str = "participant"
    condition: str = "interface"
    task: str = "task"
    time: str = "task_time_s"
    success: str | None = "success"
    trial: str | None = "trial"
    timeout: str | None = "timeout"
    collisions: str | None = "collisions"
    order: str | None = "order"


@dataclass
class Analysis:
    """Everything a report shows, as values: frames for tables, dicts for tests, sentences."""

    title: str
    columns: Columns
    trials: pd.DataFrame
    participants: list
    orders: dict
    left_out: list[str]
    summary: pd.DataFrame
    cells: pd.DataFrame
    anova: pd.DataFrame | None
    anova_subjects: list
    anova_dropped: list
    per_task: dict = field(default_factory=dict)
    mixed: dict | None = None
    curve: pd.DataFrame | None = None
    fits: pd.DataFrame | None = None
    sentences: list[str] = field(default_factory=list)
    conventions: list[str] = field(default_factory=list)


def prepare_table(df: pd.DataFrame, cols: Columns, source: str) -> pd.DataFrame:
    """Check and normalise a trials table: the named columns exist, times are positive where successful,
    success is boolean. Raises ArmcliError naming ``source`` and the column."""
    roles = {
        "subject": cols.subject,
        "condition": cols.condition,
        "task": cols.task,
        "time": cols.time,
        "success": cols.success,
        "trial": cols.trial,
    }
    named = {role: name for role, name in roles.items() if name}
    for name in named.values():
        if name not in df.columns:
            raise ArmcliError(f"{source}: no column '{name}' (columns: {', '.join(map(str, df.columns))})")
    twice = sorted({n for n in named.values() if list(named.values()).count(n) > 1})
    if twice:
        both = [r for r, n in named.items() if n == twice[0]]
        raise ArmcliError(f"{source}: column '{twice[0]}' is given for two roles ({' and '.join(both)})")
    if df.empty:
        raise ArmcliError(f"{source}: no trials (the table has a header and no rows)")
    out = df.copy()
    for name in (cols.subject, cols.condition):
        text = out[name].astype(str).str.strip()
        empty = (text == "") | out[name].isna()
        if empty.any():
            row = int(np.flatnonzero(empty.to_numpy())[0])
            raise ArmcliError(f"{source}: row {row + 2}: column '{name}' is empty")
        out[name] = text
    out[cols.task] = _whole_numbers(out[cols.task], cols.task, source)
    out[cols.time] = pd.to_numeric(out[cols.time], errors="coerce")
    if cols.success is None:
        out["_success"] = out[cols.time].notna()
        cols_success = "_success"
    else:
        cols_success = cols.success
        values = out[cols_success]
        if values.dtype != bool:
            mapped = (
                values.astype(str)
                .str.strip()
                .str.lower()
                .map({"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False})
            )
            if mapped.isna().any():
                bad = values[mapped.isna()].iloc[0]
                raise ArmcliError(f"{source}: column '{cols_success}' has a value {bad!r} that is not true/false")
            out[cols_success] = mapped.astype(bool)
    ok = out[cols_success].astype(bool)
    bad_time = ok & ~(out[cols.time] > 0) | ok & ~np.isfinite(out[cols.time].fillna(np.nan))
    if bad_time.any():
        row = int(np.flatnonzero(bad_time.to_numpy())[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{cols.time}' must be a positive time for a "
            f"successful trial, got {df[cols.time].iloc[row]!r}"
        )
    if cols.trial:
        out[cols.trial] = _whole_numbers(out[cols.trial], cols.trial, source)
        key = [cols.subject, cols.condition, cols.task, cols.trial]
        duplicated = out.duplicated(subset=key)
        if duplicated.any():
            row = int(np.flatnonzero(duplicated.to_numpy())[0])
            first = out[key].iloc[row].tolist()
            raise ArmcliError(
                f"{source}: row {row + 2}: a second row for {', '.join(map(str, first))} "
                f"({', '.join(key)}): each trial is one row"
            )
    return out


def _whole_numbers(column: pd.Series, name: str, source: str) -> pd.Series:
    """A column of whole numbers >= 1 (tasks, trials), as ints; anything else is an error naming the row."""
    numbers = pd.to_numeric(column, errors="coerce")
    bad = numbers.isna() | (numbers < 1) | (numbers != numbers.round()) | (numbers > 10**9)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' must be a whole number >= 1, got {column.iloc[row]!r}"
        )
    return numbers.astype(int)


def analyse(
    df: pd.DataFrame,
    cols: Columns,
    title: str,
    orders: dict | None = None,
    left_out: list[str] | None = None,
    condition_order: list | None = None,
) -> Analysis:
    """Run the whole analysis. ``df`` is long: one row per trial."""
    success = cols.success or "_success"
    df = df.copy()
    if condition_order:
        df[cols.condition] = pd.Categorical(df[cols.condition], categories=condition_order, ordered=True)
    participants = sorted(df[cols.subject].astype(str).unique())
    summary = stats.summarise_cells(
        df,
        dv=cols.time,
        subject=cols.subject,
        condition=cols.condition,
        task=cols.task,
        success=success,
        timeout=cols.timeout,
        collisions=cols.collisions,
    )
    cells = stats.cell_means(
        df, dv=cols.time, subject=cols.subject, within=[cols.condition, cols.task], success=success
    )
    cells[cols.condition] = cells[cols.condition].astype(str)
    levels = {cols.condition: sorted(cells[cols.condition].unique()), cols.task: sorted(cells[cols.task].unique())}
    keep, dropped = stats.complete_subjects(
        cells, subject=cols.subject, within=[cols.condition, cols.task], levels=levels
    )
    analysis = Analysis(
        title, cols, df, participants, orders or {}, list(left_out or []), summary, cells, None, keep, dropped
    )
    untestable = _untestable(df, cols, success)
    if untestable:
        analysis.left_out.append(untestable)
        analysis.conventions = conventions(cols)
        analysis.sentences = findings(analysis) + [untestable[0].upper() + untestable[1:] + "."]
        return analysis
    complete = cells[cells[cols.subject].isin(keep)]
    within = [cols.condition, cols.task] if len(levels[cols.task]) > 1 else [cols.condition]
    if len(keep) >= 3 and len(levels[cols.condition]) >= 2:
        frame = complete if len(within) == 2 else complete.drop(columns=[cols.task])
        analysis.anova = stats.rm_anova(frame, dv="value", subject=cols.subject, within=within)
    for task in levels[cols.task]:
        sub = cells[cells[cols.task] == task]
        wide = sub.pivot(index=cols.subject, columns=cols.condition, values="value").dropna()
        entry = {"subjects": len(wide), "dropped": sorted(set(sub[cols.subject]) - set(wide.index))}
        if len(wide) >= 3 and wide.shape[1] >= 2:
            kept = sub[sub[cols.subject].isin(wide.index)]
            if wide.shape[1] >= 3:
                entry["friedman"] = stats.friedman(kept, dv="value", subject=cols.subject, within=cols.condition)
            entry["wilcoxon"] = stats.wilcoxon_pairwise(kept, dv="value", subject=cols.subject, within=cols.condition)
        analysis.per_task[task] = entry
    if cols.trial and df[success].sum() >= 10 and len(participants) >= 3:
        try:
            analysis.mixed = stats.mixed_model(
                df,
                dv=cols.time,
                subject=cols.subject,
                condition=cols.condition,
                task=cols.task,
                trial=cols.trial,
                success=success,
            )
        except (np.linalg.LinAlgError, ValueError) as exc:
            analysis.left_out.append(f"linear mixed model not fitted: {exc}")
        analysis.curve, analysis.fits = stats.learning_curves(
            df, dv=cols.time, subject=cols.subject, condition=cols.condition, trial=cols.trial, success=success
        )
    analysis.conventions = conventions(cols)
    analysis.sentences = findings(analysis)
    return analysis


def _untestable(df: pd.DataFrame, cols: Columns, success: str) -> str | None:
    """Why no test of task time can run (None when tests can): no successful trial, or every successful
    time equal (to rounding), so that there is no variance to test."""
    log_time = np.log(df.loc[df[success].astype(bool), cols.time].to_numpy(dtype=float))
    if len(log_time) == 0:
        return "no trial succeeded, so there is no task time to compare: no test of time was run"
    if np.ptp(log_time) <= 1e-12 * max(1.0, float(np.abs(log_time).max())):
        return (
            f"every successful trial took the same time ({np.exp(log_time[0]):.6g} s): there is no variance to "
            "test, so no test of time was run"
        )
    return None


def conventions(cols: Columns) -> list[str]:
    return [
        f"Task time is `{cols.time}`: from the object's appearance to the grab (task 1) or to its landing in "
        "the bin (task 2).",
        "Only successful trials count in the time analyses; trials that timed out or failed count in the "
        "success rate (with a Wilson 95% CI) and nowhere else.",
        "Times are analysed on the log scale. Each participant x interface x task cell is averaged as the mean "
        "of log time over its successful trials (its geometric mean); the RM-ANOVA, Friedman and Wilcoxon "
        "tests use these cell means.",
        "A participant with an empty cell (no successful trial there) is left out of the RM-ANOVA (and of the "
        "Friedman and Wilcoxon tests of that task); the linear mixed model keeps them and uses every "
        "successful trial.",
        "RM-ANOVA: Mauchly's test and Greenhouse-Geisser and Huynh-Feldt (1976, capped at 1) epsilon per "
        "effect; generalized eta squared (Olejnik & Algina 2003) and partial eta squared.",
        "Friedman's test uses the tie correction (as R's friedman.test); Kendall's W = chi2 / (n (k - 1)). "
        "Pairwise Wilcoxon signed-rank tests are two-sided with Holm's correction; r is the matched-pairs "
        "rank-biserial correlation.",
        "The linear mixed model is log time ~ interface + task + trial with a random intercept per participant "
        "(REML); coefficients are shown as time ratios exp(b) with 95% Wald CIs.",
        "Learning: T = a * trial^(-b), least squares on log time and log trial over successful trials.",
    ]


def _p(p: float) -> str:
    return "p < .001" if p < 0.001 else f"p = {p:.3f}"


def findings(a: Analysis) -> list[str]:
    """Plain sentences that state what the numbers say."""
    c = a.columns
    out = [
        f"{len(a.participants)} participants, {len(a.trials)} trials; "
        f"{int(a.trials[c.success or '_success'].sum())} successful."
    ]
    s = a.summary
    for task, group in s.groupby(c.task):
        ranked = group.dropna(subset=["geo_mean"]).sort_values("geo_mean")
        rates = f"{group['success_rate'].min():.0%} to {group['success_rate'].max():.0%}"
        if ranked.empty:
            out.append(f"Task {task}: no successful trial; success rates ranged from {rates}.")
            continue
        fastest, slowest = ranked.iloc[0], ranked.iloc[-1]
        if fastest["geo_mean"] == slowest["geo_mean"]:
            out.append(
                f"Task {task}: every condition had the same geometric mean ({fastest['geo_mean']:.2f} s); "
                f"success rates ranged from {rates}."
            )
            continue
        out.append(
            f"Task {task}: {fastest[c.condition]} was fastest (geometric mean {fastest['geo_mean']:.2f} s, "
            f"95% CI {fastest['geo_ci_low']:.2f} to {fastest['geo_ci_high']:.2f}) and {slowest[c.condition]} "
            f"slowest ({slowest['geo_mean']:.2f} s); success rates ranged from "
            f"{group['success_rate'].min():.0%} to {group['success_rate'].max():.0%}."
        )
    if a.anova is not None:
        for _, row in a.anova.iterrows():
            if not row["testable"]:
                out.append(
                    f"RM-ANOVA on log time, {row['effect']}: no variance to test (the values are equal); no statistic."
                )
                continue
            corrected = row["df1"] > 1 and row["p_spher"] < 0.05
            p = row["p_gg"] if corrected else row["p"]
            note = f", Greenhouse-Geisser corrected (epsilon = {row['eps_gg']:.2f})" if corrected else ""
            out.append(
                f"RM-ANOVA on log time ({len(a.anova_subjects)} participants), {row['effect']}: "
                f"F({row['df1']:.0f}, {row['df2']:.0f}) = {row['F']:.2f}, {_p(p)}{note}, "
                f"generalized eta squared = {row['ng2']:.3f}."
            )
    if a.anova_dropped:
        out.append(f"Left out of the RM-ANOVA for an empty cell: {', '.join(map(str, a.anova_dropped))}.")
    for task, entry in a.per_task.items():
        if "friedman" in entry:
            f = entry["friedman"]
            if not math.isfinite(f["chi2"]):
                out.append(f"Task {task}, Friedman: every participant tied across the conditions; no statistic.")
            else:
                out.append(
                    f"Task {task}, Friedman: chi2({f['df']}) = {f['chi2']:.2f}, {_p(f['p'])}, Kendall's W = "
                    f"{f['kendall_w']:.2f} (n = {f['n']})."
                )
        if "wilcoxon" in entry:
            for _, w in entry["wilcoxon"].iterrows():
                if w["median_diff"] == 0:
                    direction = "no difference by the median"
                else:
                    direction = f"{w['a'] if w['median_diff'] < 0 else w['b']} faster by the median"
                out.append(
                    f"Task {task}, {w['a']} vs {w['b']}: Wilcoxon V = {w['V']:.0f}, Holm-corrected "
                    f"{_p(w['p_holm'])}, r = {w['rank_biserial']:.2f} ({direction})."
                )
    if a.mixed is not None:
        for _, t in a.mixed["terms"].iterrows():
            if t["term"].startswith("baseline time"):
                continue
            out.append(
                f"Mixed model: {t['term']} multiplies task time by {t['ratio']:.3f} (95% CI "
                f"{t['ratio_ci_low']:.3f} to {t['ratio_ci_high']:.3f}), {_p(t['p'])}."
            )
    if a.fits is not None:
        for _, f in a.fits.iterrows():
            out.append(f"Learning, {f[c.condition]}: T = {f['a']:.2f} * trial^-{f['b']:.3f} (R^2 = {f['r2']:.2f}).")
    return out
