"""The analysis of a trials table: every statistic of :mod:`armcli.analysis.stats`, as plain values."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import pandas as pd

from armcli.analysis import mixed, outcomes, stats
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

    @classmethod
    def plain(
        cls, *, subject: str, condition: str, task: str, time: str, success: str | None, trial: str | None
    ) -> Columns:
        """The columns of a table from elsewhere (a CSV): it names no timeout, collisions or order column."""
        return cls(subject, condition, task, time, success, trial, timeout=None, collisions=None, order=None)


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
    primary: str = "rm_anova"
    censored: pd.DataFrame | None = None
    cox: dict = field(default_factory=dict)
    success_models: dict = field(default_factory=dict)
    success_tests: dict = field(default_factory=dict)  # per task: outcomes.success_permutation_test
    success_rates: pd.DataFrame | None = None
    order_effect: dict | None = None
    provenance: dict = field(default_factory=dict)
    bootstrap: tuple[int, int] = (2000, 1)
    effects: dict = field(default_factory=dict)
    questionnaires: dict = field(default_factory=dict)  # see analysis.questionnaires.analyse_questionnaires
    replays: list[str] = field(default_factory=list)  # the report's replay pages, relative to its folder
    demographics: list[str] = field(default_factory=list)  # see analysis.questionnaires.demographics_summary
    demographic_counts: pd.DataFrame | None = None
    order_overrides: dict = field(default_factory=dict)  # participant -> sessions recorded out of their order


#: The analyses a study may name as its primary one (study.toml ``[analysis] primary``).
PRIMARY = {
    "rm_anova": "the repeated-measures ANOVA on log time",
    "lmm": "the linear mixed model on log time",
    "friedman": "Friedman's test per task, with pairwise Wilcoxon tests (Holm)",
}


#: The longest participant or interface id a trials table may hold, characters.
MAX_ID = 200
#: The times a trials table may hold, s.
MIN_TIME_S, MAX_TIME_S = 1e-6, 1e7


def prepare_table(df: pd.DataFrame, cols: Columns, source: str) -> pd.DataFrame:
    """Check and normalise a trials table: the named columns exist, times are positive where successful,
    success is boolean. Raises ArmcliError naming ``source`` and the column."""
    _check_roles(df, cols, source)
    out = df.copy(deep=False)  # columns are replaced, never written into: the caller's frame stays as it was
    for name in (cols.subject, cols.condition):
        out[name] = _checked_ids(out[name], name, source)
    out[cols.task] = _whole_numbers(out[cols.task], cols.task, source)
    out[cols.time] = pd.to_numeric(out[cols.time], errors="coerce")
    if cols.success is None:
        out["_success"] = out[cols.time].notna()
        cols_success = "_success"
    else:
        cols_success = cols.success
        out[cols_success] = _checked_success(out[cols_success], cols_success, source)
    _check_times(out[cols.time], out[cols_success].astype(bool), df[cols.time], cols.time, source)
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


def _check_roles(df: pd.DataFrame, cols: Columns, source: str) -> None:
    """Every named column exists, none is named for two roles, and the table has rows."""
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


def _checked_ids(column: pd.Series, name: str, source: str) -> pd.Categorical:
    """A participant or interface column as categories: none empty, none over MAX_ID characters, none
    holding a control character."""
    ids = _ids(column)
    if (ids.codes < 0).any():
        row = int(np.flatnonzero(ids.codes < 0)[0])
        raise ArmcliError(f"{source}: row {row + 2}: column '{name}' is empty")
    long = [str(c) for c in ids.categories if len(str(c)) > MAX_ID]
    if long:  # a 100 kB id made a report take a minute: every table, page and figure repeats it
        row = int(np.flatnonzero(np.asarray(ids.astype(str)) == long[0])[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' is {len(long[0]):,} characters; ids are at most {MAX_ID}"
        )
    unprintable = [str(c) for c in ids.categories if not str(c).isprintable()]
    if unprintable:  # an escape sequence would reach the terminal and the pages as commands, not text
        row = int(np.flatnonzero(np.asarray(ids.astype(str)) == unprintable[0])[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' holds a control character ({unprintable[0][:40]!r}); "
            "ids are printable text"
        )
    return ids


def _checked_success(values: pd.Series, name: str, source: str) -> pd.Series:
    """A success column as booleans (true/false, 1/0, yes/no in any case)."""
    if values.dtype == bool:
        return values
    words = {"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False}
    mapped = values.astype(str).str.strip().str.lower().map(words)
    if mapped.isna().any():
        bad = values[mapped.isna()].iloc[0]
        raise ArmcliError(f"{source}: column '{name}' has a value {_shown(bad)} that is not true/false")
    return mapped.astype(bool)


def _check_times(times: pd.Series, ok: pd.Series, raw: pd.Series, name: str, source: str) -> None:
    """A successful trial has a positive, finite time; any time given lies in MIN_TIME_S..MAX_TIME_S."""
    bad_time = ok & ~(times > 0) | ok & ~np.isfinite(times.fillna(np.nan))
    if bad_time.any():
        row = int(np.flatnonzero(bad_time.to_numpy())[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' must be a positive time for a "
            f"successful trial, got {_shown(raw.iloc[row])}"
        )
    # A trial takes more than a microsecond and less than four months: 1e308 s and 1e-300 s are not times,
    # and their logs and squares overflow the statistics.
    beyond = times.notna() & ~times.between(MIN_TIME_S, MAX_TIME_S)
    if beyond.any():
        row = int(np.flatnonzero(beyond.to_numpy())[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' must be a time from {MIN_TIME_S:g} to "
            f"{MAX_TIME_S:g} s, got {_shown(raw.iloc[row])}"
        )


def _shown(value: object) -> str:
    """A cell as a message shows it: its Python value's repr, not numpy's (``1e+308``, not
    ``np.float64(1e+308)``)."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def _ids(column: pd.Series) -> pd.Categorical:
    """Ids (participants, conditions) as a categorical of their text, stripped, with the levels sorted and an
    empty or missing id coded -1: a study repeats each id in many rows, so a code per row and a string per id
    take a fraction of the memory and time of a string per row."""
    text = stats.text_categories(column)  # the ids that occur, as text
    levels, merged = np.unique(
        np.array([level.strip() for level in text.categories], dtype=object), return_inverse=True
    )
    named = levels != ""  # " a" and "a" are one id; "" is none
    renumbered = np.r_[np.where(named, np.cumsum(named) - 1, -1), -1]  # the last entry: for the missing (-1)
    codes = renumbered[np.r_[merged.reshape(-1), -1][text.codes]]
    return pd.Categorical.from_codes(codes, categories=pd.Index(levels[named], dtype=str))


def _whole_numbers(column: pd.Series, name: str, source: str) -> pd.Series:
    """A column of whole numbers >= 1 (tasks, trials), as ints; anything else is an error naming the row."""
    numbers = pd.to_numeric(column, errors="coerce")
    bad = numbers.isna() | (numbers < 1) | (numbers != numbers.round()) | (numbers > 10**9)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise ArmcliError(
            f"{source}: row {row + 2}: column '{name}' must be a whole number >= 1, got {_shown(column.iloc[row])}"
        )
    return numbers.astype(int)


def describe(
    df: pd.DataFrame,
    cols: Columns,
    title: str,
    orders: dict | None = None,
    left_out: list[str] | None = None,
    condition_order: list | None = None,
) -> Analysis:
    """The descriptive part of :func:`analyse`, no test: the cell summaries, each participant's cell means and
    the learning curves. It is all the figures draw, so they can be drawn beside the tests (and equal)."""
    success = cols.success or "_success"
    df = df.copy(deep=False)  # (as in prepare_table) no column is written into, only replaced
    if condition_order:
        df[cols.condition] = pd.Categorical(df[cols.condition], categories=condition_order, ordered=True)
    participants = sorted(str(p) for p in df[cols.subject].unique())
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
    if cols.trial and df[success].sum() >= 10 and len(participants) >= 3:
        analysis.curve, analysis.fits = stats.learning_curves(
            df,
            dv=cols.time,
            subject=cols.subject,
            condition=cols.condition,
            trial=cols.trial,
            success=success,
            task=cols.task,
        )
    return analysis


def analyse(
    df: pd.DataFrame,
    cols: Columns,
    title: str,
    orders: dict | None = None,
    left_out: list[str] | None = None,
    condition_order: list | None = None,
    primary: str = "rm_anova",
    bootstrap: tuple[int, int] = (2000, 1),
    provenance: dict | None = None,
    questionnaires: pd.DataFrame | None = None,
    tlx_ratings: pd.DataFrame | None = None,
    described: Callable[[Analysis], None] | None = None,
) -> Analysis:
    """Run the whole analysis. ``df`` is long: one row per trial. ``primary`` names the primary analysis
    (a key of :data:`PRIMARY`); ``bootstrap`` is (replicates, seed) of the participant-cluster bootstrap;
    ``provenance`` says where the data came from (version, seed, each participant's source);
    ``questionnaires`` the questionnaire scores per participant and interface (and ``tlx_ratings`` the TLX
    subscale answers), when there are any. ``described(analysis)`` is called with the descriptive part (that
    of :func:`describe`, with the questionnaire scores), before any test: all the figures draw."""
    if primary not in PRIMARY:
        raise ArmcliError(f"primary analysis {primary!r}: choose one of {', '.join(PRIMARY)}")
    analysis = describe(df, cols, title, orders, left_out, condition_order)
    success = cols.success or "_success"
    df, participants, cells = analysis.trials, analysis.participants, analysis.cells
    levels = {cols.condition: sorted(cells[cols.condition].unique()), cols.task: sorted(cells[cols.task].unique())}
    keep = analysis.anova_subjects
    analysis.primary, analysis.bootstrap, analysis.provenance = primary, bootstrap, dict(provenance or {})
    answered = questionnaires is not None and not questionnaires.empty
    if answered:
        analysis.questionnaires = {"scores": questionnaires}
    if described is not None:
        described(analysis)
    if answered:
        from armcli.analysis.questionnaires import analyse_questionnaires

        analysis.questionnaires.update(analyse_questionnaires(questionnaires, cols.condition, tlx_ratings))
        analysis.questionnaires["workload_time"] = _workload_and_time(analysis, questionnaires)
    jobs = _outcomes(analysis, success, levels)
    untestable = _untestable(df, cols, success)
    if untestable:
        _finish(analysis, jobs)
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
            replicates, seed = bootstrap
            jobs[("effects", task)] = partial(
                outcomes.effect_sizes,
                kept,
                subject=cols.subject,
                condition=cols.condition,
                rng=np.random.default_rng([seed, int(task)]),
                replicates=replicates,
            )
        analysis.per_task[task] = entry
    _finish(analysis, jobs)
    if cols.trial and df[success].sum() >= 10 and len(participants) >= 3:
        try:
            analysis.mixed = mixed.mixed_model(
                df,
                dv=cols.time,
                subject=cols.subject,
                condition=cols.condition,
                task=cols.task,
                trial=cols.trial,
                success=success,
            )
        except stats.NOT_ESTIMABLE as exc:
            analysis.left_out.append(f"linear mixed model not fitted: {exc}")
    if cols.order and cols.order in df.columns and df[cols.order].nunique() > 1 and len(participants) >= 3:
        try:
            analysis.order_effect = mixed.order_effect(
                df,
                dv=cols.time,
                subject=cols.subject,
                condition=cols.condition,
                task=cols.task,
                order=cols.order,
                success=success,
            )
        except stats.NOT_ESTIMABLE as exc:
            analysis.left_out.append(f"order effect not tested: {exc}")
    analysis.conventions = conventions(cols)
    analysis.sentences = findings(analysis)
    return analysis


def _outcomes(a: Analysis, success: str, levels: dict) -> dict[tuple[str, object], Callable[[], object]]:
    """Timeouts as censored times and success with clustering by participant: every trial counts here.
    Returns the Cox model of each task as a job for :func:`_finish`."""
    c = a.columns
    df = a.trials
    finite = np.isfinite(df[c.time].to_numpy(dtype=float))
    timed = df if finite.all() else df[finite]  # (a copy only when some trial has no time)
    if len(timed) < len(df):
        a.left_out.append(f"{len(df) - len(timed)} failed trial(s) without a time are not in the censored analyses")
    conditions = [
        str(x)
        for x in (
            df[c.condition].cat.categories
            if hasattr(df[c.condition], "cat")
            else sorted(str(x) for x in df[c.condition].unique())
        )
    ]
    present = {str(x) for x in df[c.condition].unique()}
    reference = next(x for x in conditions if x in present)
    if len(timed):
        a.censored = outcomes.km_medians(
            timed.assign(**{c.condition: stats.text_categories(timed[c.condition])}),
            time=c.time,
            event=success,
            by=[c.condition, c.task],
            cluster=c.subject,
        )
    a.success_rates = outcomes.clustered_rates(
        df.assign(**{c.condition: stats.text_categories(df[c.condition])}),
        success=success,
        by=[c.condition, c.task],
        subject=c.subject,
    )
    seed = a.bootstrap[1]
    jobs: dict[tuple[str, object], Callable[[], object]] = {}
    if len(present) < 2:
        return jobs
    for task in levels[c.task]:
        sub = df[df[c.task] == task]
        if (timed[success].astype(bool) & (timed[c.task] == task)).any():
            # the job takes its task's rows when it runs: pending jobs hold no copies
            jobs[("cox", task)] = partial(_task_cox, timed, c, success, task, reference)
        try:
            a.success_models[task] = outcomes.success_gee(
                sub, success=success, condition=c.condition, subject=c.subject, reference=reference
            )
        except stats.NOT_ESTIMABLE as exc:
            a.success_models[task] = {"reason": str(exc)}
        wins, trials, _ = outcomes.success_tables(
            sub, success=success, condition=c.condition, subject=c.subject, reference=reference
        )
        if len(wins) <= outcomes.PERMUTATION_MAX_PARTICIPANTS:
            a.success_tests[task] = outcomes.success_permutation_test(
                wins, trials, np.random.default_rng([seed, int(task), 7])
            )
    return jobs


def _task_cox(timed: pd.DataFrame, c: Columns, success: str, task, reference: str) -> dict:
    """The Cox model of one task's trials (see :func:`armcli.analysis.outcomes.cox_by_participant`)."""
    part = timed[timed[c.task] == task]
    return outcomes.cox_by_participant(
        part, time=c.time, event=success, condition=c.condition, subject=c.subject, reference=reference
    )


#: From this many trials on, the bootstraps and Cox models of the tasks run on two threads: numpy leaves the
#: interpreter free in its loops, so they share two cores (1.6x on 100,000 participants, with BLAS held to a
#: thread each). Below it they run in turn, where threads gain nothing. The numbers are the same either way.
PARALLEL_TRIALS = 200_000


def _finish(a: Analysis, jobs: dict[tuple[str, object], Callable[[], object]]) -> None:
    """Run the analysis's heavy jobs (each task's effect sizes and Cox model: independent, each with its own
    seed) and store their results; a Cox model that cannot be estimated says why."""
    # Each task's effect sizes, then its Cox model: on two threads the Cox models (a few hundred MB each on a
    # large study) then fall beside a bootstrap, not beside each other; they never run at once either way.
    tasks = list(dict.fromkeys(task for _, task in jobs))
    order = sorted(jobs, key=lambda key: (tasks.index(key[1]), key[0] != "effects"))
    results = run_jobs(
        {key: jobs[key] for key in order},
        threads=2 if len(a.trials) >= PARALLEL_TRIALS else 1,
        exclusive={key for key in jobs if key[0] == "cox"},
    )
    for (kind, task), result in results.items():
        if kind == "effects":
            if isinstance(result, BaseException):
                raise result
            a.effects[task] = result
        else:
            a.cox[task] = {"reason": f"not estimable ({result})"} if isinstance(result, BaseException) else result


def run_jobs(jobs: dict, threads: int = 1, exclusive: set | frozenset = frozenset()) -> dict:
    """Each job's result by key, in the jobs' order; a job that raises one of
    :data:`armcli.analysis.stats.NOT_ESTIMABLE` gives that exception as its result. With ``threads`` > 1 the
    jobs share a thread pool, taken in order, and no two jobs of ``exclusive`` (the memory-heavy ones) run at
    once. BLAS runs on one thread per job either way: two levels of threads on two cores only queue, and a
    threaded product may round differently, so the numbers would depend on the machine."""
    import threading

    one_at_a_time = threading.Lock()

    def run(key):
        try:
            if key in exclusive:
                with one_at_a_time:
                    return jobs[key]()
            return jobs[key]()
        except stats.NOT_ESTIMABLE as exc:
            return exc

    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        if threads <= 1 or len(jobs) <= 1:
            return {key: run(key) for key in jobs}
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as pool:
            return dict(zip(jobs, pool.map(run, jobs)))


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
        "The geometric means, the RM-ANOVA, Friedman, Wilcoxon and the linear mixed model use successful trials "
        "only; the Kaplan-Meier medians and the Cox model count a timed-out trial as censored at the time limit, "
        "and when any cell has timeouts they lead a task's findings (a successful-only mean is then biased "
        "toward the trials that were fast enough to finish); the success rates (Wilson 95% CIs, the GEE) count "
        "every trial.",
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
        "The linear mixed model is log time ~ interface x task + trial with a random intercept and, where "
        "estimable, random interface slopes per participant (REML; the sentence says which were fitted); "
        "coefficients are shown as time ratios exp(b) with 95% Wald CIs on t: the interface and task terms "
        "on participants - 1 degrees of freedom, trial on the residual ones.",
        "The Holm family is the pairwise Wilcoxon comparisons of the interfaces within one task.",
        "Timeouts are censored observations, not dropped: Kaplan-Meier median times (95% CI, Brookmeyer-Crowley "
        "with the log-log transform, the variance cluster-robust over participants, t on participants - 1 df) "
        "count a timed-out trial as still running at the time limit; a Cox model of the time to success, "
        "stratified by participant (Efron ties; bias-reduced sandwich errors over participants, Mancl & "
        "DeRouen 2001, with t and F on participants - hazard ratios df), compares the interfaces within people.",
        "Success rates: Wilson 95% CIs per cell treat trials as independent; the clustered CIs (cluster-robust "
        "variance on the logit scale, t on participants - 1 df), the permutation test (each participant's "
        "interfaces relabelled at random, 1999 times; the pooled chi2's mid-p) and the binomial GEE "
        "(exchangeable working correlation, bias-reduced sandwich errors, t and F on participants - odds "
        "ratios df: its odds ratios) account for clustering by participant. The permutation test is the "
        "test of the success rates: the GEE's Wald test is not calibrated when a participant's trials are "
        "much alike (11-20% at 5% with 6-12 participants at an intraclass correlation near 0.5).",
        "Small-sample references: each of these intervals and tests was calibrated by simulating null studies "
        "of the pilot's design (armcli calibrate); with normal references and plain sandwich errors the GEE "
        "rejected 11-17% of them at 5%, the Cox model 7-10%, and the Greenwood and bootstrap intervals held "
        "their true values 85-92% of the time.",
        "Order: an interface's position in the participant's sequence, tested where it varies, once per "
        "participant and interface: each cell's mean log time of its successful trials (each task's study-wide "
        "mean taken out, then averaged over tasks), by least squares with participant, interface and position "
        "as factors, the position tested by F (the crossover design's analysis); ratios are geometric-mean "
        "time against the first position.",
        "Learning: T = a * trial^(-b) per interface and task, least squares on log time and log trial over "
        "successful trials; R^2 is that of the fit on the per-trial geometric means the figure shows.",
        "p values below .001 are written p < .001; Greenhouse-Geisser-corrected tests give their corrected df; "
        "Friedman's p is exact below 30 participants for 3 interfaces (below 10 for 4; a 20,000-draw "
        "permutation p below 10 for more).",
    ]


def _p(p: float) -> str:
    """A p value as APA writes it: three decimals without the leading zero, or p < .001."""
    if not math.isfinite(p):
        return "p not defined"
    return "p < .001" if p < 0.001 else f"p = {p:.3f}".replace("0.", ".", 1)


def _g(value: float, digits: int = 2) -> str:
    """A statistic at ``digits`` decimals; whole numbers (a df, a V of 46) without decimals."""
    return f"{value:.0f}" if float(value).is_integer() else f"{value:.{digits}f}"


def _interval(low: float, high: float, digits: int = 2) -> str:
    """A confidence interval, with enough digits that its two ends differ where they do."""
    while digits < 6 and f"{low:.{digits}f}" == f"{high:.{digits}f}" and low != high:
        digits += 1
    return f"[{low:.{digits}f}, {high:.{digits}f}]"


def _anova_sentences(a: Analysis) -> list[str]:
    out: list[str] = []
    if a.anova is None:
        return out
    for _, row in a.anova.iterrows():
        if not row["testable"]:
            out.append(
                f"RM-ANOVA on log time, {row['effect']}: no variance to test (the values are equal); no statistic."
            )
            continue
        corrected = row["df1"] > 1 and row["p_spher"] < 0.05
        if corrected:  # Greenhouse-Geisser: the degrees of freedom shrink with epsilon, and the sentence says so
            df1, df2, p = row["df1"] * row["eps_gg"], row["df2"] * row["eps_gg"], row["p_gg"]
            note = (
                f", Greenhouse-Geisser corrected (Mauchly's W = {row['W']:.2f}, {_p(row['p_spher'])}; "
                f"epsilon = {row['eps_gg']:.2f})"
            )
        else:
            df1, df2, p, note = row["df1"], row["df2"], row["p"], ""
        out.append(
            f"RM-ANOVA on log time ({len(a.anova_subjects)} participants), {row['effect']}: "
            f"F({_g(df1)}, {_g(df2)}) = {row['F']:.2f}, {_p(p)}{note}, generalized eta squared = "
            f"{row['ng2']:.3f}, partial eta squared = {row['np2']:.3f}."
        )
    if a.anova_dropped:
        out.append(f"Left out of the RM-ANOVA for an empty cell: {', '.join(map(str, a.anova_dropped))}.")
    return out


def _rank_sentences(a: Analysis) -> list[str]:
    out = []
    for task, entry in a.per_task.items():
        if "friedman" in entry:
            f = entry["friedman"]
            if not math.isfinite(f["chi2"]):
                out.append(f"Task {task}, Friedman: every participant tied across the conditions; no statistic.")
            else:
                exact = " (exact)" if f.get("p_method") == "exact" else ""
                out.append(
                    f"Task {task}, Friedman: chi2({f['df']}, N = {f['n']}) = {f['chi2']:.2f}, "
                    f"{_p(f['p'])}{exact}, Kendall's W = {f['kendall_w']:.2f}."
                )
        if "wilcoxon" in entry:
            family = len(entry["wilcoxon"])
            for _, w in entry["wilcoxon"].iterrows():
                # The direction is the test's own: the rank-biserial r (+: the first condition took longer).
                r = w["rank_biserial"]
                direction = "no difference in ranks" if r == 0 else f"{w['b'] if r > 0 else w['a']} faster (ranks)"
                out.append(
                    f"Task {task}, {w['a']} vs {w['b']}: Wilcoxon V = {_g(w['V'], 1)}, {_p(w['p_holm'])} "
                    f"(Holm, {family} comparisons within task {task}), r = {r:+.2f}: {direction}.".replace(
                        "r = +0.00", "r = 0.00"
                    )
                )
    return out


def _workload_and_time(a: Analysis, scores: pd.DataFrame) -> dict:
    """The repeated-measures correlation of raw TLX with log task time (each participant's cell means over
    the tasks) across interfaces."""
    from armcli.analysis.questionnaires import repeated_measures_correlation

    c = a.columns
    times = a.cells.groupby([c.subject, c.condition], observed=True)["value"].mean().rename("log_time").reset_index()
    joined = scores.merge(
        times.rename(columns={c.subject: "participant", c.condition: "interface"}), on=["participant", "interface"]
    )
    return repeated_measures_correlation(joined, "tlx_raw", "log_time")


def _questionnaire_sentences(a: Analysis) -> list[str]:
    """Per questionnaire score: the medians by interface, then Friedman and the Wilcoxon-Holm pairs (a
    higher TLX is more workload; a higher SUS more usable, with its adjective)."""
    if not a.questionnaires:
        return []
    out = []
    summary = a.questionnaires["summary"]
    for label, group in summary.groupby("measure", sort=False):
        medians = "; ".join(
            f"{r[a.columns.condition]} {r['median']:.1f} [{r['q1']:.1f}, {r['q3']:.1f}]"
            + (f" ({r['adjective']})" if r["adjective"] else "")
            + f", n = {r['n']}"
            for _, r in group.iterrows()
        )
        out.append(f"{label} by {a.columns.condition}, median [IQR]: {medians}.")
    from armcli.analysis.questionnaires import MEASURES

    w = a.questionnaires.get("workload_time")
    if w and math.isfinite(w["r"]):
        out.append(
            f"Workload and time: repeated-measures correlation of raw NASA-TLX with log task time "
            f"(within participants, across {a.columns.condition}s), r({w['df']}) = {w['r']:+.2f}, {_p(w['p'])}."
        )
    for measure, entry in a.questionnaires["tests"].items():
        label = MEASURES[measure]
        if "friedman" in entry and math.isfinite(entry["friedman"]["chi2"]):
            f = entry["friedman"]
            out.append(f"{label}, Friedman: chi2({f['df']}, N = {f['n']}) = {f['chi2']:.2f}, {_p(f['p'])}.")
        for _, w in entry.get("wilcoxon", pd.DataFrame()).iterrows():
            r = w["rank_biserial"]
            higher = "no difference in ranks" if r == 0 else f"higher for {w['a'] if r > 0 else w['b']}"
            out.append(
                f"{label}, {w['a']} vs {w['b']}: Wilcoxon V = {_g(w['V'], 1)}, {_p(w['p_holm'])} (Holm), "
                f"r = {r:+.2f}: {higher}.".replace("r = +0.00", "r = 0.00")
            )
    return out


def _mixed_sentences(a: Analysis) -> list[str]:
    if a.mixed is None:
        return []
    m = a.mixed
    out = [
        f"Linear mixed model ({m['formula']}; {m['random']}; {m['n_obs']} successful trials of "
        f"{m['n_groups']} participants):"
    ]
    for _, t in m["terms"].iterrows():
        if t["term"].startswith("baseline time"):
            continue
        out.append(
            f"  {t['term']} multiplies task time by {t['ratio']:.3f} (95% CI "
            f"{_interval(t['ratio_ci_low'], t['ratio_ci_high'], 3)}), {_p(t['p'])}."
        )
    return out


def _outcome_sentences(a: Analysis) -> list[str]:
    c = a.columns
    out = []
    if a.censored is not None:
        for task, group in a.censored.groupby(c.task):
            cells = ", ".join(
                f"{r[c.condition]} {r['km_median']:.2f} s {_interval(r['km_ci_low'], r['km_ci_high'])}"
                if math.isfinite(r["km_median"])
                else f"{r[c.condition]} not reached"
                for _, r in group.iterrows()
            )
            out.append(f"Task {task}, Kaplan-Meier median time with timeouts censored: {cells}.")
    for task, cox in a.cox.items():
        if "reason" in cox:
            out.append(f"Task {task}, Cox model: {cox['reason']}.")
            continue
        terms = ", ".join(
            f"{t['term']} HR {t['hazard_ratio']:.2f} {_interval(t['ci_low'], t['ci_high'])}"
            for _, t in cox["terms"].iterrows()
        )
        out.append(
            f"Task {task}, Cox model stratified by participant (timeouts censored; HR < 1: slower than "
            f"{cox['reference']}; bias-reduced errors over participants): {_joint(cox)}; {terms}."
        )
    for task, test in a.success_tests.items():
        if math.isfinite(test["p"]):
            out.append(
                f"Task {task}, success rates by interface, tested by permuting each participant's interfaces "
                f"({test['permutations']} permutations, mid-p; valid however alike a participant's trials "
                f"are): pooled chi2 = {test['chi2']:.2f}, {_p(test['p'])}."
            )
    for task, gee in a.success_models.items():
        if "reason" in gee:
            out.append(f"Task {task}, success (GEE): not estimable: {gee['reason']}.")
            continue
        terms = ", ".join(
            f"{t['term']} OR {t['odds_ratio']:.2f} {_interval(t['ci_low'], t['ci_high'])}"
            for _, t in gee["terms"].iterrows()
        )
        out.append(
            f"Task {task}, success by interface (binomial GEE, exchangeable, clustered by participant; "
            f"within-participant correlation {gee['within_correlation']:.2f}; bias-reduced errors): "
            f"{_joint(gee)}; {terms}."
        )
    return out


def _joint(model: dict) -> str:
    """A model's joint Wald test as the sentence gives it: F on its small-sample df, else chi2."""
    if "f" in model:
        return f"F({model['df']}, {model['df_resid']:g}) = {model['f']:.2f}, {_p(model['p'])}"
    return f"chi2({model['df']}) = {model['wald_chi2']:.2f}, {_p(model['p'])}"


def _censored_headline(a: Analysis, task, ranked: pd.DataFrame) -> str:
    """When a task has timed-out trials: its censoring-aware ranking (Kaplan-Meier medians, a median not
    reached ranking slowest), the timeouts per condition, and a warning when the successful-only geometric
    means rank the conditions otherwise. Empty when nothing was censored."""
    c = a.columns
    if a.censored is None:
        return ""
    km = a.censored[a.censored[c.task] == task]
    if km.empty or int(km["censored"].sum()) == 0:
        return ""
    order = km.assign(_rank=km["km_median"].fillna(math.inf)).sort_values("_rank")
    first, last = order.iloc[0], order.iloc[-1]

    def median(row) -> str:
        return f"{row['km_median']:.2f} s" if math.isfinite(row["km_median"]) else "not reached"

    counts = ", ".join(f"{r[c.condition]} {int(r['censored'])} of {int(r['trials'])}" for _, r in km.iterrows())
    text = (
        f"Task {task}, with timeouts counted as censored (timed out: {counts}): by Kaplan-Meier median time "
        f"{first[c.condition]} was fastest ({median(first)}) and {last[c.condition]} slowest ({median(last)})"
    )
    by_km = [str(v) for v in order[c.condition]]
    by_mean = [str(v) for v in ranked[c.condition]]
    if set(by_km) == set(by_mean) and by_km != by_mean:
        text += (
            "; the geometric means of successful trials alone rank them otherwise (" + " < ".join(by_mean) + "): "
            "they leave out the trials too slow to finish, so the censored ranking is the one to trust"
        )
    return text + "."


ORDINALS = {2: "second", 3: "third", 4: "fourth", 5: "fifth", 6: "sixth"}


def _position_phrase(position: int, ratio: float) -> str:
    """'the third interface a participant used was 5% faster than the first' (a time ratio vs position 1)."""
    nth = ORDINALS.get(position, f"{position}th")
    change = abs(ratio - 1.0)
    if round(change * 100) == 0:
        return f"the {nth} interface a participant used took the same time as the first"
    return (
        f"the {nth} interface a participant used was {change:.0%} {'faster' if ratio < 1 else 'slower'} than the first"
    )


def _rates_phrase(rates: pd.Series) -> str:
    """The conditions' success rates in words, as shown (whole per cent): a range, or all one value."""
    low, high = f"{rates.min():.0%}", f"{rates.max():.0%}"
    return f"success rates were all {low}" if low == high else f"success rates ranged from {low} to {high}"


def findings(a: Analysis) -> list[str]:
    """Plain sentences that state what the numbers say: the primary analysis first, then the rest."""
    c = a.columns
    out = [
        f"{len(a.participants)} participants, {len(a.trials)} trials; "
        f"{int(a.trials[c.success or '_success'].sum())} successful."
    ]
    s = a.summary
    for task, group in s.groupby(c.task):
        ranked = group.dropna(subset=["geo_mean"]).sort_values("geo_mean")
        rates = _rates_phrase(group["success_rate"])
        if ranked.empty:
            out.append(f"Task {task}: no successful trial; {rates}.")
            continue
        censored_first = _censored_headline(a, task, ranked)
        if censored_first:
            out.append(censored_first)
        fastest, slowest = ranked.iloc[0], ranked.iloc[-1]
        if fastest["geo_mean"] == slowest["geo_mean"]:
            out.append(
                f"Task {task}: every condition had the same geometric mean ({fastest['geo_mean']:.2f} s); {rates}."
            )
            continue
        only = " (successful trials only)" if censored_first else ""
        out.append(
            f"Task {task}{only}: {fastest[c.condition]} was fastest (geometric mean {fastest['geo_mean']:.2f} s, "
            f"95% CI {_interval(fastest['geo_ci_low'], fastest['geo_ci_high'])}) and {slowest[c.condition]} "
            f"slowest ({slowest['geo_mean']:.2f} s); {rates}."
        )
    parts = {"rm_anova": _anova_sentences(a), "friedman": _rank_sentences(a), "lmm": _mixed_sentences(a)}
    out.append(f"Primary analysis ({PRIMARY[a.primary]}, as the study names it):")
    out += parts[a.primary] or ["  not run (see what was left out)."]
    out.append("Secondary analyses:")
    for name in ("rm_anova", "friedman", "lmm"):
        if name != a.primary:
            out += parts[name]
    out += _outcome_sentences(a)
    for task, effects in a.effects.items():
        listed = "; ".join(
            f"{e['effect']} {e['estimate']:.2f} {_interval(e['ci_low'], e['ci_high'])}" for _, e in effects.iterrows()
        )
        out.append(
            f"Task {task}, effect sizes with 95% participant-bootstrap CIs (expanded percentile; "
            f"{a.bootstrap[0]} replicates, seed {a.bootstrap[1]}): {listed}."
        )
    out += _questionnaire_sentences(a)
    if a.order_effect is not None:
        o = a.order_effect
        verdict = "order mattered" if o["p"] < 0.05 else "no evidence that order mattered"
        out.append(
            f"Order (an interface's position in a participant's sequence, tested on the {o['cells']} participant "
            f"x interface means): F({o['df']}, {o['df_resid']}) = {o['f']:.2f}, {_p(o['p'])}: {verdict}; "
            + "; ".join(_position_phrase(position, ratio) for position, ratio in sorted(o["ratios"].items()))
            + "."
        )
    if a.fits is not None:
        for _, f in a.fits.iterrows():
            if not math.isfinite(f["a"]):
                continue
            exponent = f"trial^-{f['b']:.3f}" if f["b"] >= 0 else f"trial^{-f['b']:.3f}"
            out.append(
                f"Learning, {f[c.condition]}, task {f[c.task]}: T = {f['a']:.2f} * {exponent} "
                f"(R^2 = {f['r2']:.2f} on the trial means)."
            )
    return out
