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

from armcli.analysis.stats import (
    average_ranks,
    chi2_sf,
    f_sf,
    norm_ppf,
    norm_sf,
    t_ppf,
    t_two_sided_p,
    text_categories,
)


def km_medians(
    df: pd.DataFrame,
    *,
    time: str,
    event: str,
    by: list[str],
    confidence: float = 0.95,
    cluster: str | None = None,
) -> pd.DataFrame:
    """Kaplan-Meier median time per group, with its CI (Brookmeyer-Crowley, log-log transform, as SAS's
    LIFETEST and statsmodels' ``SurvfuncRight.quantile_ci`` give it; tested against the latter); censored
    trials (``event`` False) count as still running.

    With ``cluster`` (the participant column) the interval allows for trials that are not independent: the
    variance of log S is the cluster-robust one (each participant's summed influence, squared; times
    K / (K - 1)) and the interval's limits are t on K - 1 degrees of freedom, K the group's participants.
    Greenwood's variance takes a participant's 15 trials for 15 independent ones: in null studies of 12
    participants its intervals held the true median 85-92% of the time.

    Returns one row per group: ``*by, trials, events, censored, km_median, km_ci_low, km_ci_high`` (NaN where
    the median is not reached: the curve never falls below 0.5, as when half the trials or more are censored
    before it does; an upper limit of inf where the curve never leaves the interval).

    Examples
    --------
    >>> frame = pd.DataFrame({"t": [1.0, 2.0, 3.0, 4.0, 5.0], "ok": [True, True, False, True, False], "g": 1})
    >>> round(float(km_medians(frame, time="t", event="ok", by=["g"])["km_median"].iloc[0]), 3)
    4.0
    """
    rows = []
    for key, group in df.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        t = group[time].to_numpy(float)
        e = group[event].astype(bool).to_numpy()
        events = int(e.sum())
        row = dict(zip(by, key)) | {"trials": len(t), "events": events, "censored": len(t) - events}
        median = low = high = math.nan
        if events:
            who = None if cluster is None else pd.factorize(group[cluster])[0]
            median, low, high = _km_median(t, e, confidence, who)
        rows.append(row | {"km_median": median, "km_ci_low": low, "km_ci_high": high})
    return pd.DataFrame(rows)


#: The clustered Kaplan-Meier interval keeps at most this many (participants x event times) numbers at
#: once; above it, the variance is found at a grid of event times around the median (see _km_median).
KM_CLUSTER_CELLS = 20_000_000


def _km_median(
    times: np.ndarray, events: np.ndarray, confidence: float, clusters: np.ndarray | None = None
) -> tuple[float, float, float]:
    """The product-limit median of one group and its Brookmeyer-Crowley interval (seconds).

    The median is the first event time at which the survival curve falls below 0.5 (strictly, as SAS and
    statsmodels define it). The interval holds the event times whose survival S does not differ from 0.5 by
    more than the critical value's standard errors on the log(-log S) scale, from the first such time to
    the event time after the last one (inf when the last one is the last event time). The variance of log S
    is Greenwood's (the normal's critical value) or, with ``clusters`` (a code per trial), the
    cluster-robust one (t on clusters - 1 degrees of freedom; :func:`_clustered_log_variance`).
    """
    distinct, index = np.unique(times, return_inverse=True)
    deaths = np.bincount(index, weights=events, minlength=len(distinct))
    at_risk = np.cumsum(np.bincount(index, minlength=len(distinct))[::-1])[::-1]
    keep = deaths > 0  # the curve changes only at event times
    deaths, at_risk, event_times = deaths[keep], at_risk[keep].astype(float), distinct[keep]
    # The product as a sum of logs, then exp (as statsmodels forms it, so a curve that lands on 0.5 within
    # rounding falls on the same side of it); a step to zero is kept at exactly zero.
    step = 1 - deaths / at_risk
    to_zero = step < 1e-16
    survival = np.exp(np.cumsum(np.log(np.where(to_zero, 1e-16, step))))
    survival[to_zero] = 0.0
    below = np.flatnonzero(survival < 0.5)
    median = float(event_times[below[0]]) if len(below) else math.nan
    if not (math.isfinite(median) and median > 0):
        median = math.nan
    grid = np.arange(len(event_times))
    if clusters is None:
        crit = norm_ppf(0.5 + confidence / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            variance = np.cumsum(deaths / np.clip(at_risk * (at_risk - deaths), 1e-12, None))
    else:
        count = int(clusters.max()) + 1
        if count < 2:
            return median, math.nan, math.nan
        crit = t_ppf(0.5 + confidence / 2, count - 1)
        if count * len(event_times) > KM_CLUSTER_CELLS:  # a grid of event times where S is near 0.5
            near = np.flatnonzero((survival > 0.2) & (survival < 0.8))
            wanted = max(KM_CLUSTER_CELLS // count, 16)
            grid = np.unique(np.r_[near[:: max(len(near) // wanted, 1)], below[:1]]).astype(int)
        first_event = np.searchsorted(event_times, times, side="left")  # the event-time index of each trial
        last_at_risk = np.searchsorted(event_times, times, side="right") - 1
        variance = _clustered_log_variance(first_event, last_at_risk, events, clusters, count, deaths, at_risk, grid)
    with np.errstate(divide="ignore", invalid="ignore"):  # S = 0 or 1 has no log-log: outside the interval
        s_grid = survival[grid]
        variance = np.where(at_risk[grid] == deaths[grid], np.nan, variance)  # after S reaches 0: undefined
        se = s_grid * np.sqrt(variance)
        log_log = np.log(-np.log(s_grid))
        slope = -1 / (s_grid * np.log(s_grid))
        distance = (log_log - np.log(-np.log(0.5))) / (slope * se)
    inside = np.flatnonzero(np.abs(distance) <= crit)
    if not len(inside):
        return median, math.nan, math.nan
    # From the first event after the last grid point outside to the next grid point outside: on the full
    # grid, the first event time inside and the event time after the last one inside.
    first = inside[0]
    low = float(event_times[grid[first - 1] + 1] if first > 0 else event_times[0])
    last = inside[-1]
    if grid[last] == len(event_times) - 1:
        high = math.inf
    elif last + 1 < len(grid):
        high = float(event_times[grid[last + 1]])
    else:
        high = float(event_times[grid[last] + 1])
    return median, low, high


def _clustered_log_variance(
    first_event: np.ndarray,
    last_at_risk: np.ndarray,
    events: np.ndarray,
    clusters: np.ndarray,
    count: int,
    deaths: np.ndarray,
    at_risk: np.ndarray,
    grid: np.ndarray,
) -> np.ndarray:
    """The cluster-robust variance of log S at the event times ``grid`` (indices), K / (K - 1) times the sum
    over clusters of their summed influence, squared.

    A trial's influence on log S(t_k) is its event's jump, 1 / n at its own event time if that is at or
    before t_k, less its share of the hazard while it was at risk, the sum of d / n^2 over the event times
    up to both t_k and its own time (n at risk, d events at each). Each cluster's sums at the grid points
    are running sums of bincounts, so memory is clusters x grid.
    """
    hazard_share = np.cumsum(deaths / at_risk**2)  # H(k): sum of d / n^2 up to event time k
    width = len(grid)
    # the jumps: a trial's 1 / n counts from the first grid point at or after its event time
    jumps = np.zeros((count, width + 1))
    dead = events.astype(bool)
    where = np.searchsorted(grid, first_event[dead], side="left")
    np.add.at(jumps, (clusters[dead], where), 1 / at_risk[first_event[dead]])
    influence = np.cumsum(jumps, axis=1)[:, :width]
    # the hazard shares: H(own last time) once a grid point passes it, H(grid point) while still at risk
    seen = last_at_risk >= 0
    passed = np.searchsorted(grid, last_at_risk[seen], side="right")  # first grid point after its time
    finished = np.zeros((count, width + 1))
    np.add.at(finished, (clusters[seen], passed), hazard_share[last_at_risk[seen]])
    left = np.zeros((count, width + 1))
    np.add.at(left, (clusters[seen], passed), 1.0)
    still = np.bincount(clusters[seen], minlength=count)[:, None] - np.cumsum(left, axis=1)[:, :width]
    influence -= np.cumsum(finished, axis=1)[:, :width] + still * hazard_share[grid][None, :]
    return count / (count - 1) * np.square(influence).sum(axis=0)


def _ratio_terms(
    params: np.ndarray,
    cov: np.ndarray,
    names: list[str],
    ratio: str,
    confidence: float,
    not_estimable: str,
    df_resid: float | None = None,
) -> dict:
    """Log-scale coefficients as ratios with Wald CIs and p values, and the joint Wald test of them all:
    on the normal and chi-squared, or, with ``df_resid`` (a small-sample reference: the clusters less the
    parameters), on t and F with that many degrees of freedom.

    Raises ValueError (``not_estimable``) when a coefficient or its error runs off (separation).
    """
    with np.errstate(invalid="ignore"):  # a negative variance is a fit that ran off: not estimable
        se = np.sqrt(np.diag(cov))
    if not (np.all(np.isfinite(se)) and np.all(np.abs(params) + 3 * se < 60)):
        raise ValueError(not_estimable)
    chi2 = float(params @ np.linalg.solve(cov, params))
    if df_resid is None:
        crit = norm_ppf(0.5 + confidence / 2)
        p_terms = 2 * norm_sf(np.abs(params / se))
        joint = {"wald_chi2": chi2, "df": len(params), "p": float(chi2_sf(chi2, len(params)))}
    else:
        crit = t_ppf(0.5 + confidence / 2, df_resid)
        p_terms = np.array([t_two_sided_p(float(v), df_resid) for v in params / se])
        f = chi2 / len(params)
        joint = {"wald_chi2": chi2, "df": len(params), "f": f, "df_resid": df_resid}
        joint["p"] = float(f_sf(f, len(params), df_resid))
    terms = pd.DataFrame(
        {
            "term": names,
            ratio: np.exp(params),
            "ci_low": np.exp(params - crit * se),
            "ci_high": np.exp(params + crit * se),
            "p": p_terms,
        }
    )
    return {"terms": terms, **joint}


def bias_reduced_sandwich(bread: np.ndarray, scores: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """The bias-reduced sandwich covariance of Mancl & DeRouen (2001; statsmodels' GEE
    ``cov_type="bias_reduced"``) for an estimator whose estimating equations are sums over clusters.

    The plain sandwich B^-1 (sum s_i s_i') B^-1 is too small with few clusters: each cluster's residuals
    are shrunk by its own pull on the fit. Mancl and DeRouen inflate them by (I - H_ii)^-1, H_ii the
    cluster's leverage; with H_ii = D_i B^-1 D_i' V_i^-1, Woodbury's identity turns that into the score
    B (B - G_i)^-1 s_i, where G_i = D_i' V_i^-1 D_i is the cluster's own part of B: p x p algebra only.

    Parameters
    ----------
    bread : (p, p) B, the sum of the ``pieces``; scores : (G, p) each cluster's score s_i; pieces : (G, p, p)
    each cluster's G_i.
    """
    own = np.linalg.solve(bread[None, :, :] - pieces, scores[:, :, None])[:, :, 0]  # (B - G_i)^-1 s_i
    inflated = own @ bread.T
    inverse = np.linalg.inv(bread)
    return inverse @ (inflated.T @ inflated) @ inverse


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
    covariance: str = "bias_reduced",
) -> dict:
    """A Cox proportional-hazards model of the time to success, stratified by participant (each person their
    own baseline hazard), with the condition as the only covariate: censoring-aware, within-subject.

    The partial likelihood is maximised by Newton's method, vectorised over all participants at once, so
    that a study of thousands fits in a second. Tied times (trial times are whole ticks, so ties happen) are
    handled by Efron's approximation (``ties="efron"``, R's and lifelines' default) or Breslow's
    (``ties="breslow"``); the result says which (``ties``).

    A participant's trials of one condition share more than the condition (a good or a bad day with the
    device), which the model's own information takes for independent evidence: in null studies of 12
    participants its Wald test rejected 7-10% at 5%. So the errors are by default the bias-reduced
    sandwich over participants (``covariance="bias_reduced"``, see :func:`bias_reduced_sandwich`) with t
    and F references on participants - hazard ratios degrees of freedom; ``robust`` is the plain sandwich
    (statsmodels' PHReg with ``groups``) and ``model`` the inverse information (PHReg's default), both on
    the normal and chi-squared.

    Returns ``{"terms": DataFrame(term, hazard_ratio, ci_low, ci_high, p), "wald_chi2", "df", "p", "n"}``
    (and ``f``, ``df_resid`` with the bias-reduced errors).
    A hazard ratio below 1 means a lower rate of success per second: slower than ``reference``.
    """
    c = text_categories(df[condition])
    levels = [reference] + sorted(set(c.categories) - {reference})
    x = np.column_stack([c.codes == c.categories.get_loc(level) for level in levels[1:]]).astype(np.int8)
    if ties not in ("efron", "breslow"):
        raise ValueError(f"ties is 'efron' or 'breslow', not {ties!r}")
    if covariance not in ("model", "robust", "bias_reduced"):
        raise ValueError(f"covariance is 'model', 'robust' or 'bias_reduced', not {covariance!r}")
    strata, people = pd.factorize(df[subject])
    df_resid = len(people) - x.shape[1]
    if covariance == "bias_reduced" and df_resid < 1:
        raise ValueError(f"{len(people)} participant(s) cannot estimate {x.shape[1]} hazard ratios' errors")
    params, cov = _stratified_cox(
        df[time].to_numpy(float), df[event].astype(bool).to_numpy(), strata, x, ties=ties, covariance=covariance
    )
    return {
        **_ratio_terms(
            params,
            cov,
            [f"{condition}={level}" for level in levels[1:]],
            "hazard_ratio",
            confidence,
            "the hazards separate (a condition whose trials all end first or last)",
            df_resid=float(df_resid) if covariance == "bias_reduced" else None,
        ),
        "n": len(df),
        "reference": reference,
        "ties": ties,
        "covariance": covariance,
    }


def _stratified_cox(
    time: np.ndarray,
    event: np.ndarray,
    stratum: np.ndarray,
    x: np.ndarray,
    iterations: int = 50,
    ties: str = "efron",
    covariance: str = "model",
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients and their covariance of a stratified Cox model, Efron's or Breslow's ties: the inverse
    information (``covariance="model"``), the sandwich over the strata (``robust``) or its bias-reduced
    form (``bias_reduced``, see :func:`bias_reduced_sandwich`). ``x`` (n, k) holds condition dummies: 0/1
    columns, at most one 1 per row; ``stratum`` (n,) codes.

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
    risk_sets, shared, which = _distinct_rows(at_risk)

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
    if covariance == "model":
        return beta, np.linalg.inv(information)
    return beta, _stratum_sandwich(information, x[e], mean, which, s[e], int(s.max()) + 1, covariance)


def _stratum_sandwich(
    information: np.ndarray,
    x_events: np.ndarray,
    mean: np.ndarray,
    which: np.ndarray,
    who: np.ndarray,
    strata: int,
    covariance: str,
) -> np.ndarray:
    """The sandwich over strata of a stratified Cox fit (plain, or ``bias_reduced``). Stratified by
    participant, the partial likelihood is a sum over participants: each one's score and information are
    its own events' terms (x less its risk set's mean; the risk set's information), and the sandwich over
    them is the cluster-robust covariance (statsmodels' PHReg with groups = the strata). ``mean``: each
    distinct risk set's mean of x; ``which``: each event's risk set; ``who``: each event's stratum."""
    k = x_events.shape[1]
    residual = x_events - mean[which]  # (events, k): each event's score term
    scores = np.column_stack([np.bincount(who, weights=residual[:, j], minlength=strata) for j in range(k)])
    set_information = mean[:, :, None] * -mean[:, None, :]
    set_information[:, np.arange(k), np.arange(k)] += mean  # exclusive dummies: E[x x'] is diag(mean)
    per_event = set_information[which].reshape(len(which), k * k)
    own = np.column_stack([np.bincount(who, weights=per_event[:, j], minlength=strata) for j in range(k * k)])
    own = own.reshape(strata, k, k)
    if covariance == "bias_reduced":
        return bias_reduced_sandwich(information, scores, own)
    inverse = np.linalg.inv(information)
    return inverse @ (scores.T @ scores) @ inverse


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


def _distinct_rows(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct rows of a (rows, columns) array of non-negative whole numbers, how often each occurs, and
    which distinct row each row is."""
    base = int(counts.max(initial=0)) + 1
    if base ** counts.shape[1] >= 2**62:  # too many combinations for one integer key
        distinct, inverse, shared = np.unique(counts, axis=0, return_inverse=True, return_counts=True)
        return distinct.astype(float), shared.astype(float), inverse.reshape(-1)
    places = base ** np.arange(counts.shape[1], dtype=np.int64)
    key = np.zeros(len(counts), dtype=np.int64)
    for column, place in enumerate(places):  # a column at a time: no int64 copy of the whole array
        key += counts[:, column].astype(np.int64) * place
    keys, inverse, shared = np.unique(key, return_inverse=True, return_counts=True)
    digits = (keys[:, None] // places) % base
    return digits.astype(float), shared.astype(float), inverse


def success_gee(
    df: pd.DataFrame, *, success: str, condition: str, subject: str, reference: str, covariance: str = "bias_reduced"
) -> dict:
    """Success by condition with trials clustered in participants: a binomial GEE with an exchangeable
    working correlation and sandwich standard errors, by default bias-reduced with t and F references (the
    plain sandwich on the normal rejected 11-17% of null studies of 12 participants at 5%; see
    :func:`success_gee_tables`).

    Returns ``{"terms": DataFrame(term, odds_ratio, ci_low, ci_high, p), "wald_chi2", "df", "p",
    "within_correlation"}``. Raises ValueError when a condition's rate is 0% or 100% (the odds ratio is not
    estimable).
    """
    wins, trials, levels = success_tables(
        df, success=success, condition=condition, subject=subject, reference=reference
    )
    return success_gee_tables(wins, trials, levels, condition, covariance)


def success_tables(
    df: pd.DataFrame, *, success: str, condition: str, subject: str, reference: str
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Successes and trials per participant (rows) and condition (columns, ``reference`` first), and the
    conditions' names."""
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
    return wins, trials, levels


def success_gee_tables(
    wins: np.ndarray,
    trials: np.ndarray,
    levels: list[str],
    condition: str = "condition",
    covariance: str = "bias_reduced",
) -> dict:
    """:func:`success_gee` from (clusters x conditions) tables of successes and trials, the first column
    the reference; ``levels`` names the columns. ``covariance``: ``bias_reduced`` (Mancl & DeRouen, with t
    and F references on clusters - odds ratios degrees of freedom, as the Cox model's: what the report uses;
    with clusters - all parameters the calibration's null studies of 12 participants found its intervals a
    little wide, 96.1-97.2%) or ``robust`` (the
    plain sandwich on the normal and chi-squared, as statsmodels' default gives it)."""
    if trials[:, 0].sum() == 0:
        raise ValueError(f"no trial of {levels[0]} here: the odds ratios have no reference")
    rates = wins.sum(axis=0) / trials.sum(axis=0)
    if ((rates == 0) | (rates == 1)).any():
        raise ValueError("a condition succeeded in every trial or in none: its odds ratio is not estimable")
    # start where statsmodels starts, at the independence (GLM) fit; with condition dummies only, that is the
    # logit of each condition's success rate
    clusters = int((trials.sum(axis=1) > 0).sum())
    compared = trials.shape[1] - 1  # the odds ratios; as the Cox model's hazard ratios, beside each baseline
    if clusters - compared < 2:
        raise ValueError(f"{clusters} participant(s) cannot estimate {compared} odds ratios' errors")
    logit = np.log(rates / (1 - rates))
    params, cov_full, rho = exchangeable_logit_gee(
        wins, trials, np.r_[logit[0], logit[1:] - logit[0]], covariance=covariance
    )
    params, cov = params[1:], cov_full[1:, 1:]
    return {
        **_ratio_terms(
            params,
            cov,
            [f"{condition}={level}" for level in levels[1:]],
            "odds_ratio",
            0.95,
            "the odds ratios are not estimable (the success rates separate)",
            df_resid=float(clusters - compared) if covariance == "bias_reduced" else None,
        ),
        "within_correlation": rho,
        "reference": levels[0],
        "covariance": covariance,
    }


#: Above this many participants the success rates are tested by the GEE's Wald test alone: its
#: large-sample reference holds there, and permuting every participant's cells thousands of times is slow.
PERMUTATION_MAX_PARTICIPANTS = 1000


def success_permutation_test(
    wins: np.ndarray, trials: np.ndarray, rng: np.random.Generator, permutations: int = 1999
) -> dict:
    """Whether the success rates differ between conditions, tested by permuting each participant's
    conditions (within-participant, as the null makes them exchangeable): the statistic is the pooled
    Pearson chi-squared of condition x success; its p is the Monte Carlo mid-p over ``permutations``
    random relabellings (ties with the observed statistic count half, since few failures make the
    statistic discrete). Valid whatever the clustering: in null studies of 6-12 participants at an
    intraclass correlation near 0.5 it rejected 3.8-5.1% at 5%, where the GEE's Wald test, bias-reduced,
    rejected 11-20%.

    Parameters
    ----------
    wins, trials : (participants, conditions) successes and trials.

    Returns ``{"chi2", "p", "permutations", "participants"}``; p is NaN when no trial failed or none
    succeeded (nothing to compare).
    """
    from itertools import permutations as orderings

    people, k = trials.shape
    total_wins, total = wins.sum(), trials.sum()
    if total_wins in (0, total) or k < 2 or people < 1:
        return {"chi2": math.nan, "p": math.nan, "permutations": permutations, "participants": people}
    rate = total_wins / total

    def chi2(w: np.ndarray, n: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            terms = np.square(w - rate * n) / (n * rate * (1 - rate))
        return np.where(n > 0, terms, 0.0).sum(axis=-1)

    observed = float(chi2(wins.sum(axis=0), trials.sum(axis=0)))
    tolerance = 1e-9 * max(1.0, observed)
    table = np.array(list(orderings(range(k)))) if k <= 6 else None
    above = tied = 0
    chunk = max(1, 2_000_000 // (people * k))
    for start in range(0, permutations, chunk):
        size = min(chunk, permutations - start)
        if table is not None:
            pick = table[rng.integers(0, len(table), size=(size, people))]  # (size, people, k)
        else:
            pick = np.argsort(rng.random((size, people, k)), axis=-1)
        w = np.take_along_axis(np.broadcast_to(wins, (size, people, k)), pick, axis=2).sum(axis=1)
        n = np.take_along_axis(np.broadcast_to(trials, (size, people, k)), pick, axis=2).sum(axis=1)
        drawn = chi2(w, n)
        above += int((drawn > observed + tolerance).sum())
        tied += int((np.abs(drawn - observed) <= tolerance).sum())
    p = (above + 0.5 * (tied + 1)) / (permutations + 1)
    return {"chi2": observed, "p": float(p), "permutations": permutations, "participants": people}


def exchangeable_logit_gee(
    wins: np.ndarray, trials: np.ndarray, start: np.ndarray, *, max_iterations: int = 60, covariance: str = "robust"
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
    params (k,), the robust (sandwich; ``covariance="bias_reduced"``: Mancl and DeRouen's, see
    :func:`bias_reduced_sandwich`) covariance (k, k) and the within-cluster correlation rho.
    """
    if covariance not in ("robust", "bias_reduced"):
        raise ValueError(f"covariance is 'robust' or 'bias_reduced', not {covariance!r}")
    k = trials.shape[1]
    design = np.column_stack([np.ones(k), np.eye(k)[:, 1:]])  # (conditions, parameters)
    sizes = trials.sum(axis=1)
    n, per_condition = float(sizes.sum()), trials.sum(axis=0)
    pairs = float((sizes * (sizes - 1) / 2).sum())

    def pieces(beta: np.ndarray, rho: float, own_parts: bool = False):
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
        if not own_parts:
            return bread, scores, squares, r_sum
        # each cluster's own part of the bread (G, k, k): its trials' design less its exchangeable share
        own = np.einsum("gc,cp,cq->gpq", trials * variance, design, design)
        own -= c[:, None, None] * z_sum[:, :, None] * z_sum[:, None, :]
        return bread, scores, own / (1 - rho), r_sum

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
    if covariance == "bias_reduced":
        bread, scores, own, _ = pieces(beta, rho, own_parts=True)
        return beta, bias_reduced_sandwich(bread, scores, own), rho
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


def expanded_percentiles(n: int, confidence: float) -> tuple[float, float]:
    """The percentiles (0-100) of an expanded percentile bootstrap interval over ``n`` participants
    (Hesterberg 2015, "What teachers should know about the bootstrap", The American Statistician 69:371):
    the plain percentile interval is too narrow with few participants (the bootstrap's spread is that of a
    mean with the divisor n, and a normal's tails where t's belong); taking the tails at
    Phi(-sqrt(n / (n - 1)) t_{n-1}) corrects both. With 12 participants a 95% interval takes the 1.1th and
    98.9th percentiles; with 1,000, the 2.5th and 97.5th to two decimals.

    Examples
    --------
    >>> [round(v, 2) for v in expanded_percentiles(12, 0.95)]
    [1.08, 98.92]
    """
    if n < 2:
        return 100 * (1 - confidence) / 2, 100 - 100 * (1 - confidence) / 2
    tail = float(norm_sf(math.sqrt(n / (n - 1)) * t_ppf(0.5 + confidence / 2, n - 1)))
    return 100 * tail, 100 * (1 - tail)


def clustered_rates(
    df: pd.DataFrame, *, success: str, by: list[str], subject: str, confidence: float = 0.95
) -> pd.DataFrame:
    """Success rate per group with a CI that allows for participants' trials being alike: the rate's
    cluster-robust variance (each participant's successes less the rate times their trials, squared and
    summed, times K / (K - 1), over the trials squared) on the logit scale, with t on K - 1 degrees of
    freedom, K the group's participants. In null studies of 12 participants x 15 trials at a 90% rate it held
    the true rate 95.5% of the time, where a participant-cluster percentile bootstrap held it 86-94%.

    A rate of 0% or 100% has no spread to measure: its interval runs to the exact (Clopper-Pearson) limit of
    K of K participants' successes (or none), as if each participant were one trial, the most cautious
    reading of how alike a participant's trials are.

    Returns ``*by, success_rate, ci_low, ci_high, participants, design_effect``: the design effect is the
    cluster-robust variance over the binomial variance p(1-p)/n that independent trials would have.
    """
    t_crit: dict[int, float] = {}
    rows = []
    for key, group in df.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        codes = pd.factorize(group[subject])[0]
        won = group[success].astype(bool).to_numpy(float)
        wins, trials = np.bincount(codes, weights=won), np.bincount(codes).astype(float)
        k, n = len(trials), float(trials.sum())
        p = float(wins.sum() / n)
        low = high = deff = math.nan
        tail = (1 - confidence) / 2
        if k >= 2 and 0 < p < 1:
            variance = k / (k - 1) * float(np.square(wins - p * trials).sum()) / n**2
            if k not in t_crit:
                t_crit[k] = float(t_ppf(1 - tail, k - 1))
            half = t_crit[k] * math.sqrt(variance) / (p * (1 - p))
            centre = math.log(p / (1 - p))
            low, high = 1 / (1 + math.exp(-(centre - half))), 1 / (1 + math.exp(-(centre + half)))
            deff = variance / (p * (1 - p) / n)
        elif k >= 1 and p == 1:
            low, high = tail ** (1 / k), 1.0
        elif k >= 1:
            low, high = 0.0, 1 - tail ** (1 / k)
        rows.append(
            dict(zip(by, key))
            | {"success_rate": p, "ci_low": low, "ci_high": high, "participants": k, "design_effect": deff}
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
    """Effect sizes of one task with participant-bootstrap CIs (expanded percentile, see
    :func:`expanded_percentiles`): participants are drawn with replacement and every effect size
    recomputed on the draw.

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
    tails = expanded_percentiles(n, confidence)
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
        low, high = np.percentile(values, tails) if len(values) else (math.nan, math.nan)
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
