"""Linear mixed models of log task time, fitted by armcli's own REML: the report's model (condition x task,
trial, random intercepts and, where estimable, random condition slopes per participant) and the order
effect's random-intercept model. Pure: frames in, dicts and fits out (conventions as in
:mod:`armcli.analysis.stats`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pandas as pd

from armcli.analysis.design import Design, Factor, Term, treatment_design
from armcli.analysis.stats import NOT_ESTIMABLE, t_ppf, t_two_sided_p, text_categories

#: Random slopes are fitted for up to this many participants: the fit takes about 0.3 s at 1,000 and 2.5 s
#: at 5,000 on one core, and grows faster than the study, so a larger one gets the random intercept.
MAX_SLOPE_GROUPS = 5_000
#: The most random effects (an intercept and the condition's slopes) the model attempts.
MAX_SLOPE_EFFECTS = 8


def mixed_model(
    df: pd.DataFrame,
    *,
    dv: str,
    subject: str,
    condition: str,
    task: str,
    trial: str,
    success: str,
    confidence: float = 0.95,
    slopes: bool = True,
) -> dict:
    """Linear mixed model on log time of successful trials, matching the within-subject design: condition,
    task and their interaction (treatment-coded, first level the reference) and trial (linear) fixed; a
    random intercept and, where estimable, random slopes for condition per participant. Coefficients are
    reported as time ratios exp(b) with Wald CIs and p values on t (``df``): participants - 1 degrees of
    freedom for the condition and task terms, the residual ones for trial.

    When the slopes cannot be estimated (the fit fails, does not converge, or their covariance is singular)
    the model falls back to a random intercept, and ``random`` says so and why.

    Returns ``{"terms": DataFrame(term, estimate, se, ratio, ratio_ci_low, ratio_ci_high, p, df), "n_obs",
    "n_groups", "converged", "random", "formula", "reference"}``.
    """
    ok = df[success].astype(bool).to_numpy()
    rows = pd.DataFrame(
        {
            "log_time": np.log(df[dv].to_numpy(dtype=float)[ok]),
            "_subject": text_categories(df[subject])[ok],  # a code per row, not a string
            "_condition": text_categories(df[condition][ok]),
            "_task": text_categories(df[task][ok]),
            "_trial": df[trial].to_numpy(dtype=float)[ok],
        }
    )
    # The reference level: the first condition in the frame's category order (else alphabetical).
    order = list(df[condition].cat.categories) if hasattr(df[condition], "cat") else sorted(df[condition].unique())
    present = set(rows["_condition"].cat.categories)
    reference = next(str(c) for c in order if str(c) in present)
    factor = Factor("_condition", reference)
    coded = factor.label
    several_tasks = rows["_task"].nunique() > 1
    formula = f"log_time ~ {coded} * C(_task) + _trial" if several_tasks else f"log_time ~ {coded} + _trial"
    model_terms: list[Term] = (
        [(factor,), (Factor("_task"),), (factor, Factor("_task"))] if several_tasks else [(factor,)]
    )
    design = treatment_design(rows, "log_time", [*model_terms, ("_trial",)])
    who = rows["_subject"].cat.codes.to_numpy()
    # The random effects: an intercept and the condition's own dummies (not their interactions with task).
    random_columns = [
        j
        for j, name in enumerate(design.names)
        if name == "Intercept" or (name.startswith(f"{coded}[T.") and ":" not in name)
    ]
    fit, random = None, "a random intercept per participant"
    groups = rows["_subject"].nunique()
    if slopes and groups > MAX_SLOPE_GROUPS:
        random = (
            f"a random intercept per participant ({condition} slopes not attempted above {MAX_SLOPE_GROUPS:,} "
            "participants, to keep the report fast: the fit's time grows with them)"
        )
    elif slopes and len(random_columns) > min(groups - 1, MAX_SLOPE_EFFECTS):
        # k random effects need more than k participants, and the fit's search grows as k^2: with 20
        # interfaces and 4 participants it ran a minute, with 30 it never ended
        random = (
            f"a random intercept per participant ({condition} slopes not attempted: {len(random_columns)} random "
            f"effects need more than that many participants and at most {MAX_SLOPE_EFFECTS}; {groups} here)"
        )
    elif slopes and rows["_condition"].nunique() > 1:
        why = None
        try:
            fit = random_slopes_reml(design, who, random_columns)
            # Singular first: at a singular optimum the search creeps along a flat valley and may stop short.
            if singular_fit(fit) or not np.all(np.isfinite(fit.bse_fe)):
                why = "their covariance is singular (too few participants or too little spread)"
            elif not fit.converged:
                why = "the fit did not converge"
        except NOT_ESTIMABLE as exc:
            why = f"the fit failed ({exc})"
        if why is None:
            random = f"a random intercept and random {condition} slopes per participant"
        elif why.startswith("their covariance is singular"):
            # A correlation at +-1 alone makes the fit singular: keep the slopes, drop only their correlations.
            fit, random = _uncorrelated_slopes(design, who, random_columns, condition)
        else:
            fit = None
        if fit is None:
            random = f"a random intercept per participant ({condition} slopes not estimable: {why})"
    if fit is None:
        fit = random_intercept_reml(design, who)
    task_reference = rows["_task"].cat.categories[0]
    terms = []
    within_df = max(int(fit.nobs) - len(fit.fe_params), 1)
    for name in fit.fe_params.index:
        b, se = float(fit.fe_params[name]), float(fit.bse_fe[name])
        # The condition and task terms vary between a participant's cells, whose own deviations the model
        # does not fully hold: each contrast is replicated by the participants, so t on participants - 1
        # degrees of freedom. On the normal, null studies of 12 participants rejected 6-8%; on their error
        # strata's df ((participants - 1) x (levels - 1)), 5.2-6.7%. Trial varies within cells: the residual df.
        df_term = within_df if name == "_trial" else max(groups - 1, 1)
        z = t_ppf(0.5 + confidence / 2, df_term)
        label = (
            name.replace(f"{coded}[T.", f"{condition}=")
            .replace("C(_task)[T.", f"{task}=")
            .replace("]", "")
            .replace(":", " x ")
            .replace("_trial", f"{trial} (per trial)")
        )
        if name == "Intercept":  # exp(intercept) is a time, not a ratio: say which
            label = f"baseline time s ({condition}={reference}, {task}={task_reference}, {trial}=0)"
        terms.append(
            {
                "term": label,
                "estimate": b,
                "se": se,
                "ratio": math.exp(b),
                "ratio_ci_low": math.exp(b - z * se),
                "ratio_ci_high": math.exp(b + z * se),
                "p": t_two_sided_p(b / se, df_term),
                "df": df_term,
            }
        )
    return {
        "terms": pd.DataFrame(terms),
        "n_obs": int(fit.nobs),
        "n_groups": groups,
        "converged": bool(fit.converged),
        "random": random,
        "formula": formula.replace(coded, condition).replace("C(_task)", task).replace("_trial", trial),
        "group_var": float(fit.cov_re.iloc[0, 0]),
        "resid_var": float(fit.scale),
        "reference": {condition: reference, task: task_reference},
    }


def _uncorrelated_slopes(design: Design, who: np.ndarray, random_columns: list[int], condition: str):
    """The random slopes without their correlations, when the correlated fit was singular: (fit, what was
    fitted and why), or (None, "") when these too are singular or do not converge (a variance at zero)."""
    try:
        fit = random_slopes_reml(design, who, random_columns, uncorrelated=True)
    except NOT_ESTIMABLE:
        return None, ""
    if singular_fit(fit) or not fit.converged or not np.all(np.isfinite(fit.bse_fe)):
        return None, ""
    return fit, (
        f"a random intercept and random {condition} slopes per participant, uncorrelated (with their "
        "correlations the fit was singular: a correlation at +-1)"
    )


@dataclass
class MixedFit:
    """A linear mixed model fitted by REML (the attributes statsmodels' results have): ``cov_re`` and
    ``scale`` are the random effects' covariance and the residual variance, both absolute."""

    fe_params: pd.Series
    bse_fe: pd.Series
    nobs: int
    converged: bool
    cov_re: pd.DataFrame
    scale: float
    cov_fe: pd.DataFrame


#: The random-intercept fit forms the design's products over blocks of this many rows (a block of a
#: seven-column design is 56 MB); a smaller study is one block, its products formed at once.
DESIGN_BLOCK_ROWS = 1_000_000


def _group_moments(design: Design, codes: np.ndarray, count: int, random: list[int]):
    """Each group's Z'X (count, q, p) and Z'y (count, q), Z the design's columns ``random``, and the totals
    X'X and X'y, formed a block of rows at a time (``codes``: each design row's group, 0..count-1): a large
    study never holds the whole design matrix."""
    p, q = len(design.names), len(random)
    ztx, zty = np.zeros((count, q, p)), np.zeros((count, q))
    xtx, xty = np.zeros((p, p)), np.zeros(p)
    for rows, x in design.blocks(DESIGN_BLOCK_ROWS):
        where, part = codes[rows], design.y[rows]
        for a, column in enumerate(random):
            z = x[:, column]
            for b in range(p):
                ztx[:, a, b] += np.bincount(where, weights=z * x[:, b], minlength=count)
            zty[:, a] += np.bincount(where, weights=z * part, minlength=count)
        xtx += x.T @ x
        xty += x.T @ part
    return ztx, zty, xtx, xty


def random_intercept_reml(design: Design, groups: np.ndarray) -> MixedFit:
    """y = X b + u_group + e with u ~ N(0, tau^2), e ~ N(0, sigma^2), fitted by REML in closed form per group
    (``groups``: the group of each of the design's frame rows, (N,)).

    Each group's covariance is sigma^2 (I + g J) with g = tau^2 / sigma^2, whose inverse and determinant have
    closed forms; X'V^-1 X, X'V^-1 y and y'V^-1 y then need only the groups' sums, and the restricted
    likelihood, profiled over sigma^2, is a function of g alone, maximised on a bounded log scale. The same
    estimates as statsmodels' ``mixedlm(...).fit(reml=True)`` (tested), in a fraction of the time on large
    studies.
    """
    y = design.y
    n, p = len(y), len(design.names)
    codes = pd.factorize(np.asarray(groups)[design.kept])[0]
    sizes = np.bincount(codes).astype(float)
    sums, sums_y, xtx, xty = _group_moments(design, codes, len(sizes), [design.names.index("Intercept")])
    sum_x, sum_y = sums[:, 0, :], sums_y[:, 0]  # each group's sums of X and of y
    yty = float(y @ y)

    def pieces(log_g):
        c = np.exp(log_g) / (1 + sizes * np.exp(log_g))
        a = xtx - (sum_x * c[:, None]).T @ sum_x
        b = xty - (sum_x * c[:, None]).T @ sum_y
        beta = np.linalg.solve(a, b)
        q = yty - float((c * sum_y**2).sum()) - float(b @ beta)
        return a, beta, q

    def negative_reml(log_g):
        a, _, q = pieces(log_g)
        sign, logdet = np.linalg.slogdet(a)
        if sign <= 0 or q <= 0:
            return math.inf
        g = math.exp(log_g)
        return 0.5 * ((n - p) * math.log(q / (n - p)) + float(np.log1p(sizes * g).sum()) + logdet)

    from scipy.optimize import minimize_scalar

    best = minimize_scalar(negative_reml, bounds=(-25.0, 12.0), method="bounded", options={"xatol": 1e-10})
    a, beta, q = pieces(best.x)
    sigma2 = q / (n - p)
    cov = sigma2 * np.linalg.inv(a)
    names = design.names
    return MixedFit(
        fe_params=pd.Series(beta, index=names),
        bse_fe=pd.Series(np.sqrt(np.diag(cov)), index=names),
        nobs=n,
        converged=bool(best.success),
        cov_re=pd.DataFrame([[math.exp(best.x) * sigma2]], index=["Group"], columns=["Group"]),
        scale=float(sigma2),
        cov_fe=pd.DataFrame(cov, index=names, columns=names),
    )


def singular_fit(fit: MixedFit, tolerance: float = 1e-4) -> bool:
    """Whether a mixed model's random-effects covariance is singular (a boundary fit): as lme4's
    ``isSingular`` judges it, a diagonal entry of the Cholesky factor of the covariance relative to the
    residual variance below ``tolerance`` (lme4's default), which is a variance or a correlation of +-1 at
    the boundary."""
    relative = np.asarray(fit.cov_re, dtype=float) / fit.scale
    try:
        return bool(np.abs(np.diag(np.linalg.cholesky(relative))).min() < tolerance)
    except np.linalg.LinAlgError:  # not positive definite: on or past the boundary
        return True


def at_a_minimum(criterion: Callable[[np.ndarray], float], x: np.ndarray, tolerance: float = 2e-3) -> bool:
    """Whether ``x`` minimises ``criterion`` (a deviance: -2 log-likelihood) by lme4's convergence test
    (``check.conv.grad``): the gradient scaled by the Hessian, max |R^-1 g| with H = R'R, below ``tolerance``
    (lme4's default 2e-3), both from central differences with lme4's step of 1e-4. False where the Hessian
    is not positive definite (not a minimum).

    Examples
    --------
    >>> bowl = lambda v: float((v[0] - 1.0) ** 2 + 3 * (v[1] + 2.0) ** 2)
    >>> at_a_minimum(bowl, np.array([1.0, -2.0])), at_a_minimum(bowl, np.array([1.1, -2.0]))
    (True, False)
    """
    x = np.asarray(x, dtype=float)
    k, step = len(x), 1e-4
    unit = np.eye(k) * step
    centre = criterion(x)
    up = np.array([criterion(x + unit[i]) for i in range(k)])
    down = np.array([criterion(x - unit[i]) for i in range(k)])
    gradient = (up - down) / (2 * step)
    hessian = np.diag((up - 2 * centre + down) / step**2)
    for i, j in combinations(range(k), 2):
        mixed = (
            criterion(x + unit[i] + unit[j])
            - criterion(x + unit[i] - unit[j])
            - criterion(x - unit[i] + unit[j])
            + criterion(x - unit[i] - unit[j])
        ) / (4 * step**2)
        hessian[i, j] = hessian[j, i] = mixed
    if not (np.all(np.isfinite(gradient)) and np.all(np.isfinite(hessian))):
        return False
    try:
        upper = np.linalg.cholesky(hessian).T  # H = R'R
    except np.linalg.LinAlgError:
        return False
    return bool(np.abs(np.linalg.solve(upper, gradient)).max() < tolerance)


def random_slopes_reml(design: Design, groups: np.ndarray, random: list[int], uncorrelated: bool = False) -> MixedFit:
    """y = X b + Z u_group + e with u ~ N(0, sigma^2 G), e ~ N(0, sigma^2 I), fitted by REML, where Z is the
    design's columns ``random`` (an intercept and a condition's dummies: random slopes) and ``groups`` the
    group of each of the design's frame rows, (N,).

    With G = L L' (L lower triangular, q x q), each group's V / sigma^2 is I + Z L L' Z'; by Woodbury and
    Sylvester, X'V^-1 X, X'V^-1 y, y'V^-1 y and log|V| need only each group's Z'X and Z'y (q x p and q), so
    one evaluation of the restricted likelihood, profiled over sigma^2 and b, costs a few q x q solves per
    group whatever the trials. It is minimised over L's entries (L-BFGS-B, the diagonal kept >= 0, as lme4
    does). The same model as statsmodels' ``mixedlm(..., re_formula=...).fit(reml=True)`` and the same
    estimates to its tolerance (tested); 0.3 s for 1,000 participants on one core. ``uncorrelated``: L (so
    G) diagonal, as lme4's ``||`` or statsmodels' diagonal ``free`` pattern fit it (tested).
    """
    y = design.y
    n, p, q = len(y), len(design.names), len(random)
    codes = pd.factorize(np.asarray(groups)[design.kept])[0]
    count = int(codes.max()) + 1 if len(codes) else 0
    if n <= p or count == 0:
        raise ValueError("too few observations for the model")
    ztx, zty, xtx, xty = _group_moments(design, codes, count, random)
    yty = float(y @ y)
    ztz = ztx[:, :, random]
    zt = np.concatenate([ztx, zty[:, :, None]], axis=2)  # Z'[X y] per group
    lower = (np.arange(q), np.arange(q)) if uncorrelated else np.tril_indices(q)
    identity = np.eye(q)

    def pieces(theta):
        factor = np.zeros((q, q))
        factor[lower] = theta
        zl = factor.T @ zt  # L'Z'[X y] per group, (groups, q, p + 1)
        inner = identity + factor.T @ ztz @ factor  # I + L'Z'Z L, (groups, q, q)
        solved = np.linalg.solve(inner, zl)
        products = np.tensordot(zl, solved, axes=([0, 1], [0, 1]))  # sum over groups of (L'Z'[X y])' solved
        xvx = xtx - products[:p, :p]
        xvy = xty - products[:p, p]
        yvy = yty - float(products[p, p])
        beta = np.linalg.solve(xvx, xvy)
        return factor, inner, xvx, beta, yvy - float(xvy @ beta)

    def negative_reml(theta):  # -2 log restricted likelihood, less constants
        try:
            _, inner, xvx, _, q_res = pieces(theta)
        except np.linalg.LinAlgError:
            return math.inf
        sign_inner, log_inner = np.linalg.slogdet(inner)
        sign_xvx, log_xvx = np.linalg.slogdet(xvx)
        if q_res <= 0 or np.any(sign_inner <= 0) or sign_xvx <= 0:
            return math.inf
        return (n - p) * math.log(q_res / (n - p)) + float(log_inner.sum()) + float(log_xvx)

    from scipy.optimize import minimize

    start = (identity * 0.5)[lower]  # random effects about half the residual SD; L's diagonal kept >= 0:
    # L-BFGS-B, stopping when the criterion no longer falls (a relative change of 1e-12): a numerical gradient
    # of a sum over many groups is too noisy for a gradient test (plain BFGS ends "precision lost" at the
    # optimum). As in lme4, a boundary optimum (a zero variance, a correlation of +-1) is reached exactly.
    bounds = [(0.0, None) if i == j else (None, None) for i, j in zip(*lower)]
    best = minimize(
        negative_reml, start, method="L-BFGS-B", bounds=bounds, options={"ftol": 1e-12, "gtol": 1e-6, "maxiter": 1000}
    )
    # L-BFGS-B may end its line search "abnormally" at the optimum itself (the numerical gradient is noise
    # there): the fit has converged when the point passes lme4's test of a minimum.
    converged = bool(best.success) or at_a_minimum(negative_reml, best.x)
    factor, _, xvx, beta, q_res = pieces(best.x)
    spread = yty - float(y.sum()) ** 2 / n
    if not q_res > 1e-12 * max(spread, 1e-300):  # the fixed effects alone fit every trial: no residual left
        raise ValueError("the model fits the data exactly, leaving no residual variance")
    sigma2 = q_res / (n - p)
    cov = sigma2 * np.linalg.inv(xvx)
    names = design.names
    effects = [names[j] for j in random]
    return MixedFit(
        fe_params=pd.Series(beta, index=names),
        bse_fe=pd.Series(np.sqrt(np.diag(cov)), index=names),
        nobs=n,
        converged=converged,
        cov_re=pd.DataFrame(sigma2 * factor @ factor.T, index=effects, columns=effects),
        scale=float(sigma2),
        cov_fe=pd.DataFrame(cov, index=names, columns=names),
    )


def order_effect(
    df: pd.DataFrame, *, dv: str, subject: str, condition: str, task: str, order: str, success: str
) -> dict:
    """Whether the position of an interface in a participant's order changes its time (practice, fatigue,
    carry-over that the Latin square balances but does not remove), tested where the position varies: once
    per participant and interface.

    Each participant x interface cell is one number, the mean over its tasks of the mean log time of its
    successful trials, each task's mean log time over the whole study taken out first (so a cell missing a
    task is not made faster or slower by it). Those cells are fitted by least squares with participant,
    interface and position as factors (the crossover design's analysis: participants and interfaces
    absorbed, the position tested by F on the residual degrees of freedom). A test on the trials instead
    treats a participant x interface cell's trials as independent evidence about its position, which they
    are not: it found order effects in a quarter of null studies.

    Returns ``{"f", "df", "df_resid", "p", "ratios": {position: geometric-mean time ratio vs position 1},
    "cells"}``; raises a NOT_ESTIMABLE error when the positions cannot be told apart from the participants
    and interfaces (each interface always in the same position) or no degree of freedom is left.
    """
    from armcli.analysis.stats import f_sf

    rows = df[df[success].astype(bool)]
    log_time = np.log(rows[dv].to_numpy(float))
    tasks = rows[task].astype(str).to_numpy()
    centred = log_time - pd.Series(log_time).groupby(tasks).transform("mean").to_numpy()
    keys = pd.DataFrame({"p": rows[subject].astype(str).to_numpy(), "c": rows[condition].astype(str).to_numpy(),
                         "t": tasks, "o": rows[order].astype(int).to_numpy(), "y": centred})  # fmt: skip
    by_task = keys.groupby(["p", "c", "t"], sort=True).agg(y=("y", "mean"), o=("o", "first")).reset_index()
    cells = by_task.groupby(["p", "c"], sort=True).agg(y=("y", "mean"), o=("o", "first")).reset_index()
    positions = sorted(cells["o"].unique())
    if len(positions) < 2:
        raise np.linalg.LinAlgError("every cell has the same position in the order")

    def dummies(column: str, levels: list) -> np.ndarray:  # treatment coding: the first level is the base
        values = cells[column].to_numpy()
        return np.array([values == level for level in levels[1:]], dtype=float).reshape(-1, len(cells)).T

    base = np.column_stack(
        [np.ones(len(cells)), dummies("p", sorted(cells["p"].unique())), dummies("c", sorted(cells["c"].unique()))]
    )
    full = np.column_stack([base, dummies("o", positions)])
    y = cells["y"].to_numpy()
    rank_base, rank_full = np.linalg.matrix_rank(base), np.linalg.matrix_rank(full)
    df_effect, df_resid = rank_full - rank_base, len(cells) - rank_full
    if df_effect == 0:
        raise np.linalg.LinAlgError("the positions cannot be told apart from the interfaces and participants")
    if df_resid <= 0:
        raise np.linalg.LinAlgError("no residual degree of freedom is left to test the positions on")
    fit_full, *_ = np.linalg.lstsq(full, y, rcond=None)
    fit_base, *_ = np.linalg.lstsq(base, y, rcond=None)
    rss_full = float(np.sum((y - full @ fit_full) ** 2))
    rss_base = float(np.sum((y - base @ fit_base) ** 2))
    f = ((rss_base - rss_full) / df_effect) / (rss_full / df_resid) if rss_full > 0 else math.inf
    position_terms = fit_full[base.shape[1] :]
    return {
        "f": float(f),
        "df": int(df_effect),
        "df_resid": int(df_resid),
        "p": float(f_sf(f, df_effect, df_resid)) if math.isfinite(f) else 0.0,
        "ratios": {int(pos): float(math.exp(v)) for pos, v in zip(positions[1:], position_terms)},
        "cells": len(cells),
    }
