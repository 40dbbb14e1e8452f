"""Outcomes beyond the successful trials' times: timeouts as censored times (Kaplan-Meier medians and a Cox
model stratified by participant) and success rates that respect clustering by participant (a GEE and a
participant-cluster bootstrap). Pure: frames in, frames out, the random generator passed in.

Conventions: a successful trial is an event at its task time; a failed trial is censored at its task time
(a timeout: the time limit), because the person was still trying when the clock ran out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from functools import partial

import numpy as np
import pandas as pd

from armcli.analysis.stats import average_ranks, chi2_sf, norm_ppf, norm_sf, text_categories


def km_medians(df: pd.DataFrame, *, time: str, event: str, by: list[str], confidence: float = 0.95) -> pd.DataFrame:
    """Kaplan-Meier median time per group, with its CI (Brookmeyer-Crowley, log-log transform, as SAS's
    LIFETEST and statsmodels' ``SurvfuncRight.quantile_ci`` give it; tested against the latter); censored
    trials (``event`` False) count as still running.

    Returns one row per group: ``*by, trials, events, censored, km_median, km_ci_low, km_ci_high`` (NaN where
    the median is not reached: the curve never falls below 0.5, as when half the trials or more are censored
    before it does; an upper limit of inf where the curve never leaves the interval).

    Examples
    --------
    >>> frame = pd.DataFrame({"t": [1.0, 2.0, 3.0, 4.0, 5.0], "ok": [True, True, False, True, False], "g": 1})
    >>> round(float(km_medians(frame, time="t", event="ok", by=["g"])["km_median"].iloc[0]), 3)
    4.0
    """
    z = norm_ppf(1 - (1 - confidence) / 2)
    rows = []
    for key, group in df.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        t = group[time].to_numpy(float)
        e = group[event].astype(bool).to_numpy()
        events = int(e.sum())
        row = dict(zip(by, key)) | {"trials": len(t), "events": events, "censored": len(t) - events}
        median = low = high = math.nan
        if events:
            median, low, high = _km_median(t, e, z)
        rows.append(row | {"km_median": median, "km_ci_low": low, "km_ci_high": high})
    return pd.DataFrame(rows)


def _km_median(times: np.ndarray, events: np.ndarray, z: float) -> tuple[float, float, float]:
    """The product-limit median of one group and its Brookmeyer-Crowley interval (seconds).

    The median is the first event time at which the survival curve falls below 0.5 (strictly, as SAS and
    statsmodels define it). The interval holds the event times whose survival S does not differ from 0.5 by
    more than ``z`` standard errors on the log(-log S) scale (Greenwood's variance), from the first such time
    to the event time after the last one (inf when the last one is the last event time).
    """
    distinct, index = np.unique(times, return_inverse=True)
    deaths = np.bincount(index, weights=events, minlength=len(distinct))
    at_risk = np.cumsum(np.bincount(index, minlength=len(distinct))[::-1])[::-1]
    keep = deaths > 0  # the curve changes only at event times
    deaths, at_risk, distinct = deaths[keep], at_risk[keep].astype(float), distinct[keep]
    # The product as a sum of logs, then exp (as statsmodels forms it, so a curve that lands on 0.5 within
    # rounding falls on the same side of it); a step to zero is kept at exactly zero.
    step = 1 - deaths / at_risk
    to_zero = step < 1e-16
    survival = np.exp(np.cumsum(np.log(np.where(to_zero, 1e-16, step))))
    survival[to_zero] = 0.0
    below = np.flatnonzero(survival < 0.5)
    median = float(distinct[below[0]]) if len(below) else math.nan
    if not (math.isfinite(median) and median > 0):
        median = math.nan
    with np.errstate(divide="ignore", invalid="ignore"):  # S = 0 or 1 has no log-log: outside the interval
        greenwood = np.cumsum(deaths / np.clip(at_risk * (at_risk - deaths), 1e-12, None))
        greenwood[at_risk == deaths] = np.nan  # after the curve reaches zero its variance is undefined
        se = survival * np.sqrt(greenwood)
        log_log = np.log(-np.log(survival))
        slope = -1 / (survival * np.log(survival))
        distance = (log_log - np.log(-np.log(0.5))) / (slope * se)
    inside = np.flatnonzero(np.abs(distance) <= z)
    if not len(inside):
        return median, math.nan, math.nan
    low = float(distinct[inside[0]])
    high = math.inf if inside[-1] == len(distinct) - 1 else float(distinct[inside[-1] + 1])
    return median, low, high


def _ratio_terms(
    params: np.ndarray, cov: np.ndarray, names: list[str], ratio: str, confidence: float, not_estimable: str
) -> dict:
    """Log-scale coefficients as ratios with Wald CIs and p values, and the joint Wald test of them all.

    Raises ValueError (``not_estimable``) when a coefficient or its error runs off (separation).
    """
    with np.errstate(invalid="ignore"):  # a negative variance is a fit that ran off: not estimable
        se = np.sqrt(np.diag(cov))
    if not (np.all(np.isfinite(se)) and np.all(np.abs(params) + 3 * se < 60)):
        raise ValueError(not_estimable)
    z = norm_ppf(0.5 + confidence / 2)
    terms = pd.DataFrame(
        {
            "term": names,
            ratio: np.exp(params),
            "ci_low": np.exp(params - z * se),
            "ci_high": np.exp(params + z * se),
            "p": 2 * norm_sf(np.abs(params / se)),
        }
    )
    chi2 = float(params @ np.linalg.solve(cov, params))
    return {"terms": terms, "wald_chi2": chi2, "df": len(params), "p": float(chi2_sf(chi2, len(params)))}


def cox_by_participant(
    df: pd.DataFrame,
    *,
    time: str,
    event: str,
    condition: str,
    subject: str,
    reference: str,
    confidence: float = 0.95,
    ties: str = "efron",
) -> dict:
    """A Cox proportional-hazards model of the time to success, stratified by participant (each person their
    own baseline hazard), with the condition as the only covariate: censoring-aware, within-subject.

    The partial likelihood is maximised by Newton's method, vectorised over all participants at once, so
    that a study of thousands fits in a second. Tied times (trial times are whole ticks, so ties happen) are
    handled by Efron's approximation (``ties="efron"``, R's and lifelines' default) or Breslow's
    (``ties="breslow"``); the result says which (``ties``).

    Returns ``{"terms": DataFrame(term, hazard_ratio, ci_low, ci_high, p), "wald_chi2", "df", "p", "n"}``.
    A hazard ratio below 1 means a lower rate of success per second: slower than ``reference``.
    """
    c = text_categories(df[condition])
    levels = [reference] + sorted(set(c.categories) - {reference})
    x = np.column_stack([c.codes == c.categories.get_loc(level) for level in levels[1:]]).astype(np.int8)
    if ties not in ("efron", "breslow"):
        raise ValueError(f"ties is 'efron' or 'breslow', not {ties!r}")
    params, cov = _stratified_cox(
        df[time].to_numpy(float), df[event].astype(bool).to_numpy(), pd.factorize(df[subject])[0], x, ties=ties
    )
    return {
        **_ratio_terms(
            params,
            cov,
            [f"{condition}={level}" for level in levels[1:]],
            "hazard_ratio",
            confidence,
            "the hazards separate (a condition whose trials all end first or last)",
        ),
        "n": len(df),
        "reference": reference,
        "ties": ties,
    }


def _stratified_cox(
    time: np.ndarray,
    event: np.ndarray,
    stratum: np.ndarray,
    x: np.ndarray,
    iterations: int = 50,
    ties: str = "efron",
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients and their covariance (the inverse information) of a stratified Cox model, Efron's or
    Breslow's ties. ``x`` (n, k) holds condition dummies: 0/1 columns, at most one 1 per row; ``stratum``
    (n,) codes.

    Rows are sorted by stratum and time, latest first, so that each row's risk set (its stratum's rows with
    a time at least its own) is a running sum; tied times share the sum at the end of their group. With
    dummies only, a risk set is described by how many of its rows are in each condition: those counts are
    found once, and each Newton step is a product of them with exp(beta) (exclusive dummies also make the
    second moments the first moments on the diagonal).

    Efron's approximation gives the l-th of a tie group's d events (l = 0 .. d-1) the risk set less l/d of
    the group's own events: in counts, d * (risk set) - l * (the group's events per condition), scaled by d
    so that they stay whole (a risk set's mean of x does not change with its scale).
    """
    # lexsort((-time, stratum)) as two stable sorts, the same order in about two thirds of the time
    by_time = np.argsort(-time, kind="stable")
    order = by_time[np.argsort(stratum[by_time], kind="stable")]
    t, e, s, x = time[order], event[order].astype(bool), stratum[order], x[order]
    n, k = x.shape
    # The last row (in this order) of each event's tie group, and where its stratum starts.
    key_change = np.r_[(s[1:] != s[:-1]) | (t[1:] != t[:-1]), True]
    group_end = np.flip(np.minimum.accumulate(np.flip(np.where(key_change, np.arange(n), n))))[e]
    start_index = np.maximum.accumulate(np.where(np.r_[True, s[1:] != s[:-1]], np.arange(n), 0))[e]
    conditions = np.column_stack([1 - x.sum(axis=1, dtype=np.int8), x])  # (n, k + 1): one-hot, reference first
    total = np.cumsum(conditions, axis=0, dtype=np.int32)  # whole counts: a quarter of floats' memory
    before = np.take(total, np.maximum(start_index - 1, 0), axis=0)
    before[start_index == 0] = 0
    at_risk = np.take(total, group_end, axis=0)
    at_risk -= before
    del total, before
    if ties == "efron":
        at_risk = _efron_risk_sets(at_risk, group_end, conditions[e])
    observed = x[e].sum(axis=0, dtype=np.int64).astype(float)  # events per condition
    # An event enters the likelihood only through its risk set's counts, and with a few trials per participant
    # and condition the same counts recur across thousands of events: each Newton step runs over the distinct
    # ones, weighted by how many events share them.
    risk_sets, shared = _distinct_rows(at_risk)

    beta = np.zeros(k)
    for _ in range(iterations):
        # Under separation beta runs off and exp overflows: the NaN that follows is returned, and the caller
        # reports the model as not estimable.
        with np.errstate(over="ignore", invalid="ignore"):
            w = np.exp(np.r_[0.0, beta])
            mean = risk_sets[:, 1:] * w[1:] / (risk_sets @ w)[:, None]  # (sets, k): each risk set's mean of x
        expected = shared @ mean
        gradient = observed - expected
        information = np.diag(expected) - mean.T @ (shared[:, None] * mean)
        if not np.all(np.isfinite(information)):
            return np.full(k, np.nan), np.full((k, k), np.nan)
        step = np.linalg.solve(information, gradient)
        beta = beta + step
        if np.max(np.abs(step)) < 1e-10:
            break
    return beta, np.linalg.inv(information)


def _efron_risk_sets(at_risk: np.ndarray, group: np.ndarray, events: np.ndarray) -> np.ndarray:
    """Efron's risk sets of the events (rows, in their sorted order, tie groups contiguous): ``at_risk``
    (events, k + 1) each event's whole risk set, ``group`` (events,) its tie group's key, ``events``
    (events, k + 1) its one-hot condition. Returns d * at_risk - l * (the group's events per condition)."""
    starts = np.r_[True, group[1:] != group[:-1]]
    gid = np.cumsum(starts) - 1
    rank = np.arange(len(group)) - np.flatnonzero(starts)[gid]  # l: 0 .. d - 1 within the group
    size = np.bincount(gid)
    tied = np.column_stack(
        [np.bincount(gid, weights=events[:, c], minlength=len(size)) for c in range(events.shape[1])]
    )
    return size[gid, None].astype(np.int64) * at_risk - rank[:, None] * tied[gid].astype(np.int64)


def _distinct_rows(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of a (rows, columns) array of non-negative whole numbers, and how often each occurs."""
    base = int(counts.max(initial=0)) + 1
    if base ** counts.shape[1] >= 2**62:  # too many combinations for one integer key
        distinct, shared = np.unique(counts, axis=0, return_counts=True)
        return distinct.astype(float), shared.astype(float)
    places = base ** np.arange(counts.shape[1], dtype=np.int64)
    key = np.zeros(len(counts), dtype=np.int64)
    for column, place in enumerate(places):  # a column at a time: no int64 copy of the whole array
        key += counts[:, column].astype(np.int64) * place
    keys, shared = np.unique(key, return_counts=True)
    digits = (keys[:, None] // places) % base
    return digits.astype(float), shared.astype(float)


def success_gee(df: pd.DataFrame, *, success: str, condition: str, subject: str, reference: str) -> dict:
    """Success by condition with trials clustered in participants: a binomial GEE with an exchangeable
    working correlation and robust (sandwich) standard errors.

    Returns ``{"terms": DataFrame(term, odds_ratio, ci_low, ci_high, p), "wald_chi2", "df", "p",
    "within_correlation"}``. Raises ValueError when a condition's rate is 0% or 100% (the odds ratio is not
    estimable).
    """
    y = df[success].astype(bool).to_numpy(float)
    codes, names = pd.factorize(df[condition])
    names = [str(name) for name in names]
    levels = [reference] + sorted(set(names) - {reference})
    level = np.array([levels.index(name) for name in names])[codes]  # 0: the reference
    clusters = pd.factorize(df[subject])[0]
    cells = clusters * len(levels) + level
    size = (clusters.max() + 1) * len(levels)
    wins = np.bincount(cells, weights=y, minlength=size).reshape(-1, len(levels))
    trials = np.bincount(cells, minlength=size).reshape(-1, len(levels)).astype(float)
    return success_gee_tables(wins, trials, levels, condition)


def success_gee_tables(wins: np.ndarray, trials: np.ndarray, levels: list[str], condition: str = "condition") -> dict:
    """:func:`success_gee` from (clusters x conditions) tables of successes and trials, the first column
    the reference; ``levels`` names the columns."""
    if trials[:, 0].sum() == 0:
        raise ValueError(f"no trial of {levels[0]} here: the odds ratios have no reference")
    rates = wins.sum(axis=0) / trials.sum(axis=0)
    if ((rates == 0) | (rates == 1)).any():
        raise ValueError("a condition succeeded in every trial or in none: its odds ratio is not estimable")
    # start where statsmodels starts, at the independence (GLM) fit; with condition dummies only, that is the
    # logit of each condition's success rate
    logit = np.log(rates / (1 - rates))
    params, cov_full, rho = exchangeable_logit_gee(wins, trials, np.r_[logit[0], logit[1:] - logit[0]])
    params, cov = params[1:], cov_full[1:, 1:]
    return {
        **_ratio_terms(
            params,
            cov,
            [f"{condition}={level}" for level in levels[1:]],
            "odds_ratio",
            0.95,
            "the odds ratios are not estimable (the success rates separate)",
        ),
        "within_correlation": rho,
        "reference": levels[0],
    }


def exchangeable_logit_gee(
    wins: np.ndarray, trials: np.ndarray, start: np.ndarray, *, max_iterations: int = 60
) -> tuple[np.ndarray, np.ndarray, float]:
    """A logistic GEE of success on the condition (an intercept and a dummy per condition but the first) with
    an exchangeable working correlation within clusters, from each cluster's successes and trials per
    condition.

    The iteration is statsmodels' ``GEE(..., Binomial(), Exchangeable()).fit()`` step for step (Fisher
    scoring of the mean parameters, then the moment estimate of the correlation, until the score's norm is
    below 1e-6 after at least one correlation update), but each step is arithmetic on the (clusters x
    conditions) tables instead of a Python loop over clusters: with the condition the only covariate every
    trial of a cell has the same mean, and the exchangeable correlation's inverse is (I - c J) / (1 - rho)
    with c = rho / (1 + (m - 1) rho) for a cluster of m trials.

    Parameters
    ----------
    wins, trials : (G, k) successes and trials per cluster and condition; start : (k,) start values.

    Returns
    -------
    params (k,), the robust (sandwich) covariance (k, k) and the within-cluster correlation rho.
    """
    k = trials.shape[1]
    design = np.column_stack([np.ones(k), np.eye(k)[:, 1:]])  # (conditions, parameters)
    sizes = trials.sum(axis=1)
    n, per_condition = float(sizes.sum()), trials.sum(axis=0)
    pairs = float((sizes * (sizes - 1) / 2).sum())

    def pieces(beta: np.ndarray, rho: float):
        mean = 1 / (1 + np.exp(-(design @ beta)))  # (k,): the success probability per condition
        variance = mean * (1 - mean)
        sd = np.sqrt(variance)
        residual = wins - trials * mean  # (G, k): summed y - mean per cell
        # Per cluster, the sums of the design and residuals scaled to unit variance (z = x sd, r = (y - mean)/sd)
        z_sum, r_sum, zr_sum = (trials * sd) @ design, (residual / sd).sum(axis=1), residual @ design
        squares = float(((wins * (1 - mean) ** 2 + (trials - wins) * mean**2) / variance).sum())  # sum of r^2
        c = rho / (1 + (sizes - 1) * rho)
        ztz = design.T @ (design * (per_condition * variance)[:, None])
        bread = (ztz - (z_sum * c[:, None]).T @ z_sum) / (1 - rho)
        scores = (zr_sum - z_sum * (c * r_sum)[:, None]) / (1 - rho)  # (G, k): each cluster's score
        return bread, scores, squares, r_sum

    beta, rho, updates = np.asarray(start, dtype=float).copy(), 0.0, 0
    for _ in range(max_iterations):
        bread, scores, _, _ = pieces(beta, rho)
        score = scores.sum(axis=0)
        beta = beta + np.linalg.solve(bread, score)
        if np.sqrt((score**2).sum()) < 1e-6 and updates > 0:
            break
        _, _, squares, r_sum = pieces(beta, rho)
        scale = squares / (n - k)
        rho = float(((r_sum**2).sum() - squares) / 2 / scale / (pairs - k)) if pairs > k else 0.0
        updates += 1
    bread, scores, _, _ = pieces(beta, rho)
    inverse = np.linalg.inv(bread)
    return beta, inverse @ (scores.T @ scores) @ inverse, rho


#: A bootstrap draws participants in chunks of at most this many (replicates x participants) at a time:
#: small enough that memory stays bounded and the chunk's arrays stay in cache, which is faster too.
DRAW_CHUNK = 4_000_000


def _draw_counts(rng: np.random.Generator, replicates: int, n: int) -> Iterator[np.ndarray]:
    """The bootstrap's draws of ``n`` participants with replacement, ``replicates`` times, as counts (how
    often each participant was drawn: a float array of rows of ``n``), made in chunks so that memory stays
    bounded; the same numbers as one call for all the draws."""
    per_chunk = max(1, DRAW_CHUNK // max(n, 1))
    done = 0
    while done < replicates:
        size = min(per_chunk, replicates - done)
        draws = rng.integers(0, n, size=(size, n), dtype=np.int32)  # int32: a quarter of int64's time
        flat = (np.arange(size)[:, None] * n + draws).ravel()
        yield np.bincount(flat, minlength=size * n).reshape(size, n).astype(float)
        done += size


def cluster_bootstrap_rates(
    df: pd.DataFrame,
    *,
    success: str,
    by: list[str],
    subject: str,
    rng: np.random.Generator,
    replicates: int = 2000,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Success rate per group with a participant-cluster bootstrap CI (percentile): participants are drawn
    with replacement, each bringing all their trials, so the interval is as wide as the clustering makes it.

    Returns ``*by, success_rate, boot_ci_low, boot_ci_high, design_effect``: the design effect is the
    bootstrap variance over the binomial variance p(1-p)/n that independent trials would have.
    """
    who = text_categories(df[subject])  # the participants sorted as text, a code per row
    grouped = df.groupby(by, observed=True, sort=True)
    keys = list(grouped.size().index)  # the groups in order, as ngroup numbers them
    number = grouped.ngroup().to_numpy()
    # Per participant and group: successes and trials; a draw's totals are its counts times these.
    cell = number * len(who.categories) + who.codes
    size = len(keys) * len(who.categories)
    won = df[success].astype(bool).to_numpy(float)
    wins_of = np.bincount(cell, weights=won, minlength=size).reshape(len(keys), -1).T
    trials_of = np.bincount(cell, minlength=size).reshape(len(keys), -1).T.astype(float)
    # Each chunk of draws is reduced to its totals at once, so only (replicates x groups) is ever kept.
    totals = [(counts @ wins_of, counts @ trials_of) for counts in _draw_counts(rng, replicates, len(who.categories))]
    wins_all = np.vstack([wins for wins, _ in totals])
    trials_all = np.vstack([trials for _, trials in totals])
    rows = []
    for g, key in enumerate(keys):
        key = key if isinstance(key, tuple) else (key,)
        wins, sizes = wins_all[:, g], trials_all[:, g]
        rates = np.divide(wins, sizes, out=np.full(replicates, np.nan), where=sizes > 0)
        rates = rates[np.isfinite(rates)]
        n = int(trials_of[:, g].sum())
        p = float(wins_of[:, g].sum() / n)
        tail = 100 * (1 - confidence) / 2
        low, high = np.percentile(rates, [tail, 100 - tail]) if len(rates) else (math.nan, math.nan)
        binomial = p * (1 - p) / n
        rows.append(
            dict(zip(by, key))
            | {
                "success_rate": p,
                "boot_ci_low": float(low),
                "boot_ci_high": float(high),
                "design_effect": float(np.var(rates, ddof=1) / binomial)
                if binomial > 0 and len(rates) > 1
                else math.nan,
            }
        )
    return pd.DataFrame(rows)


def effect_sizes(
    cells: pd.DataFrame,
    *,
    subject: str,
    condition: str,
    rng: np.random.Generator,
    replicates: int = 2000,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Effect sizes of one task with participant-bootstrap CIs (percentile): participants are drawn with
    replacement and every effect size recomputed on the draw.

    ``cells`` holds one ``value`` (mean log time) per participant and condition, complete. Returns one row
    per effect: ``effect, estimate, ci_low, ci_high`` for the partial eta squared and Kendall's W of the
    condition, and per pair the time ratio (geometric mean of a over b) and the rank-biserial r.

    A draw is kept as counts (how often each participant was drawn), so that each statistic of every draw
    comes from the participants' own numbers: ranks within a participant do not change with the draw, and
    copies of one participant share a mid-rank, as ties do in the signed-rank test.
    """
    wide = cells.pivot(index=subject, columns=condition, values="value").dropna()
    names = list(wide.columns)
    y = wide.to_numpy(float)  # (n, k)
    n, k = y.shape
    tail = 100 * (1 - confidence) / 2
    within, _ = average_ranks(y)  # ranks within a participant: the same in every draw

    # Partial eta squared of the condition, from weighted sums over participants (weights: the counts).
    def partial_eta(weights):
        total = weights.sum(axis=-1, keepdims=True)
        subj = y.mean(axis=1)
        cond = (weights @ y) / total  # (B, k)
        grand = cond.mean(axis=-1, keepdims=True)
        ss_c = total[:, 0] * ((cond - grand) ** 2).sum(axis=-1)
        # residual y_ij - subj_i - cond_j + grand, squared and weighted: expanded into weighted moments
        centred = y - subj[:, None]  # (n, k)
        m1 = (weights @ centred) / total  # (B, k): weighted mean of centred values per condition
        m2 = (weights @ (centred**2)) / total
        ss_e = total[:, 0] * (m2 - m1**2).sum(axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return ss_c / (ss_c + ss_e)

    def kendall_w(weights):
        total = weights.sum(axis=-1)
        sums = weights @ within  # (B, k)
        s = ((sums - total[:, None] * (k + 1) / 2) ** 2).sum(axis=-1)
        return 12 * s / (total**2 * (k**3 - k))

    # Every effect size as a function of the weights (ones: the sample itself; counts: a draw).
    measures: dict[str, Callable[[np.ndarray], np.ndarray]] = {f"partial eta squared ({condition})": partial_eta}
    if k >= 3:
        measures[f"Kendall's W ({condition})"] = kendall_w
    for i in range(k):
        for j in range(i + 1, k):
            d = y[:, i] - y[:, j]
            measures[f"time ratio {names[i]} / {names[j]}"] = partial(_time_ratio, d)
            measures[f"rank-biserial r {names[i]} vs {names[j]}"] = partial(_signed_rank_r, d)
    boot: dict[str, list] = {effect: [] for effect in measures}
    for counts in _draw_counts(rng, replicates, n):  # chunk by chunk: memory stays bounded
        for effect, measure in measures.items():
            boot[effect].append(measure(counts))
    rows = []
    ones = np.ones((1, n))
    for effect, measure in measures.items():
        values = np.concatenate(boot[effect])
        values = values[np.isfinite(values)]
        low, high = np.percentile(values, [tail, 100 - tail]) if len(values) else (math.nan, math.nan)
        rows.append(
            {"effect": effect, "estimate": float(measure(ones)[0]), "ci_low": float(low), "ci_high": float(high)}
        )
    return pd.DataFrame(rows)


def _time_ratio(d: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """exp of the weighted mean of log-time differences: the ratio of the geometric means."""
    return np.exp((weights @ d) / weights.sum(axis=-1))


def _signed_rank_r(d: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The matched-pairs rank-biserial r, (T+ - T-) / (T+ + T-), of ``d`` taken ``weights`` times each (a row
    per draw): zero differences drop out, equal |d| (copies included) share their mid-rank."""
    kept = np.flatnonzero(d != 0)
    if not len(kept):  # every difference zero: r = 0, as the Wilcoxon table says
        return np.zeros(weights.shape[0])
    order = kept[np.argsort(np.abs(d[kept]), kind="stable")]  # one copy of the weights: kept, by |d|
    d, weights = d[order], np.take(weights, order, axis=1)
    magnitude, sign = np.abs(d), np.sign(d)
    # Sorted by |d|, each tie group is a run of columns whose copies hold the ranks after those below it:
    # their mid-rank is the cumulative count up to the group less (its count - 1) / 2. T+ + T- is the sum of
    # all N ranks, N (N + 1) / 2, whatever the ties.
    count = weights.sum(axis=1)
    total = count * (count + 1) / 2
    starts = np.flatnonzero(np.r_[True, magnitude[1:] != magnitude[:-1]])
    if len(starts) == len(d):  # no ties between participants (continuous data): a group is one column
        cumulative = np.cumsum(weights, axis=1)
        cumulative *= weights
        signed = cumulative @ sign - (np.square(weights) @ sign - weights @ sign) / 2  # T+ - T-
    else:
        group_weight = np.add.reduceat(weights, starts, axis=1)
        midrank = np.cumsum(group_weight, axis=1) - (group_weight - 1) / 2  # (B, groups)
        signed = (midrank * np.add.reduceat(weights * sign, starts, axis=1)).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return signed / total
