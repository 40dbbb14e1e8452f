"""The analysis of a trials table: every statistic of :mod:`armcli.analysis.stats`, as plain values."""

from __future__ import annotations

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
    needed = [cols.subject, cols.condition, cols.task, cols.time] + [c for c in (cols.success, cols.trial) if c]
    for name in needed:
        if name not in df.columns:
            raise ArmcliError(f"{source}: no column '{name}' (columns: {', '.join(map(str, df.columns))})")
    out = df.copy()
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
        out[cols.trial] = pd.to_numeric(out[cols.trial], errors="coerce")
        if out[cols.trial].isna().any():
            raise ArmcliError(f"{source}: column '{cols.trial}' must hold trial numbers")
    return out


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
        ranked = group.sort_values("geo_mean")
        fastest, slowest = ranked.iloc[0], ranked.iloc[-1]
        out.append(
            f"Task {task}: {fastest[c.condition]} was fastest (geometric mean {fastest['geo_mean']:.2f} s, "
            f"95% CI {fastest['geo_ci_low']:.2f} to {fastest['geo_ci_high']:.2f}) and {slowest[c.condition]} "
            f"slowest ({slowest['geo_mean']:.2f} s); success rates ranged from "
            f"{group['success_rate'].min():.0%} to {group['success_rate'].max():.0%}."
        )
    if a.anova is not None:
        for _, row in a.anova.iterrows():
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
            out.append(
                f"Task {task}, Friedman: chi2({f['df']}) = {f['chi2']:.2f}, {_p(f['p'])}, Kendall's W = "
                f"{f['kendall_w']:.2f} (n = {f['n']})."
            )
        if "wilcoxon" in entry:
            for _, w in entry["wilcoxon"].iterrows():
                faster = w["a"] if w["median_diff"] < 0 else w["b"]
                out.append(
                    f"Task {task}, {w['a']} vs {w['b']}: Wilcoxon V = {w['V']:.0f}, Holm-corrected "
                    f"{_p(w['p_holm'])}, r = {w['rank_biserial']:.2f} ({faster} faster by the median)."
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
