"""Censored times and clustered success rates, each against an independent computation."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize

from armcli.analysis.outcomes import clustered_rates, cox_by_participant, km_medians, success_gee


def product_limit_median(times, events):
    """The Kaplan-Meier median written out: the first time the survival curve reaches 0.5 or below."""
    order = np.lexsort((~np.asarray(events), np.asarray(times)))
    t, e = np.asarray(times)[order], np.asarray(events)[order]
    survival, at_risk = 1.0, len(t)
    for time in np.unique(t):
        here = t == time
        deaths = int(e[here].sum())
        survival *= 1 - deaths / at_risk
        at_risk -= int(here.sum())
        if survival <= 0.5:
            return time
    return np.nan


@pytest.mark.parametrize("seed", range(5))
def test_km_median_against_the_product_limit_written_out(seed):
    rng = np.random.default_rng(seed)
    times = np.round(rng.lognormal(2.0, 0.6, 60), 2)
    censored = times > 12.0  # a time limit of 12 s
    times[censored] = 12.0
    frame = pd.DataFrame({"t": times, "ok": ~censored, "g": "a"})
    got = km_medians(frame, time="t", event="ok", by=["g"])
    expected = product_limit_median(times, ~censored)
    assert (
        got["km_median"].iloc[0] == pytest.approx(expected)
        if np.isfinite(expected)
        else np.isnan(got["km_median"].iloc[0])
    )
    assert got["censored"].iloc[0] == censored.sum()
    assert got["km_ci_low"].iloc[0] <= got["km_median"].iloc[0] <= got["km_ci_high"].iloc[0]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(1, 12), st.booleans()),  # few distinct times: ties between events and censorings
        min_size=1,
        max_size=40,
    ),
    st.sampled_from([0.9, 0.95, 0.99]),
)
def test_km_median_and_interval_match_statsmodels(trials, confidence):
    """The median and its Brookmeyer-Crowley (log-log) interval, against statsmodels' SurvfuncRight, with
    ties, heavy censoring and curves that land on 0.5."""
    from statsmodels.duration.survfunc import SurvfuncRight

    times = np.array([t for t, _ in trials], float)
    events = np.array([e for _, e in trials])
    frame = pd.DataFrame({"t": times, "ok": events, "g": "a"})
    got = km_medians(frame, time="t", event="ok", by=["g"], confidence=confidence).iloc[0]
    if not events.any():
        assert np.isnan(got["km_median"]) and np.isnan(got["km_ci_low"]) and np.isnan(got["km_ci_high"])
        return
    fit = SurvfuncRight(times, events.astype(int))
    expected = fit.quantile(0.5)
    assert got["km_median"] == expected or (np.isnan(got["km_median"]) and np.isnan(expected))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # statsmodels warns of the log of 0 where the curve reaches 0 or 1
        low, high = fit.quantile_ci(0.5, alpha=1 - confidence, method="cloglog")
    assert (got["km_ci_low"], got["km_ci_high"]) == pytest.approx((low, high), nan_ok=True)


def clustered_times(seed, people=12, trials=15, spread=0.5):
    rng = np.random.default_rng(seed)
    lift = np.repeat(rng.normal(0, spread, people), trials)
    t = np.round(np.exp(2.0 + lift + rng.normal(0, 0.4, people * trials)), 1)  # rounded: ties
    return pd.DataFrame({"t": np.minimum(t, 12.0), "ok": t < 12.0, "s": np.repeat(np.arange(people), trials), "g": 1})


@pytest.mark.parametrize("grid", ["every event time", "a grid"])
def test_clustered_km_variance_against_each_trials_influence_written_out(grid, monkeypatch):
    """The cluster-robust variance of log S at each event time against its definition in plain loops: each
    trial's influence (its jump less its hazard share while at risk), summed per participant, squared,
    summed, times K / (K - 1); on a grid of event times as well (as a large study's is found)."""
    from armcli.analysis import outcomes

    frame = clustered_times(3)
    t, e, who = frame["t"].to_numpy(), frame["ok"].to_numpy(), frame["s"].to_numpy()
    times = np.unique(t[e])
    n = np.array([(t >= u).sum() for u in times], float)
    d = np.array([((t == u) & e).sum() for u in times], float)
    expected = []
    for k in range(len(times)):
        per_person = np.zeros(12)
        for j in range(len(t)):
            jump = 1 / n[np.searchsorted(times, t[j])] if e[j] and t[j] <= times[k] else 0.0
            share = sum(d[m] / n[m] ** 2 for m in range(k + 1) if times[m] <= t[j])
            per_person[who[j]] += jump - share
        expected.append(12 / 11 * np.square(per_person).sum())
    keep = np.arange(len(times)) if grid == "every event time" else np.arange(2, len(times), 3)
    ours = outcomes._clustered_log_variance(
        np.searchsorted(times, t, side="left"),
        np.searchsorted(times, t, side="right") - 1,
        e.astype(float),
        who,
        12,
        d,
        n,
        keep,
    )
    assert ours == pytest.approx(np.array(expected)[keep], rel=1e-9)


def test_clustered_km_interval_is_wider_than_greenwoods_when_participants_differ():
    """Participants who differ make a participant's trials alike: the clustered interval is wider than
    Greenwood's; when every trial is its own participant it is close to Greenwood's. The same median."""
    clustered = clustered_times(5, spread=0.6)
    plain = km_medians(clustered, time="t", event="ok", by=["g"]).iloc[0]
    robust = km_medians(clustered, time="t", event="ok", by=["g"], cluster="s").iloc[0]
    assert robust["km_median"] == plain["km_median"]
    assert robust["km_ci_high"] - robust["km_ci_low"] > 1.5 * (plain["km_ci_high"] - plain["km_ci_low"])
    alone = clustered_times(5, people=180, trials=1, spread=0.0)
    plain = km_medians(alone, time="t", event="ok", by=["g"]).iloc[0]
    robust = km_medians(alone, time="t", event="ok", by=["g"], cluster="s").iloc[0]
    assert robust["km_ci_low"] == pytest.approx(plain["km_ci_low"], abs=0.21)
    assert robust["km_ci_high"] == pytest.approx(plain["km_ci_high"], abs=0.21)


def test_more_than_half_censored_is_a_median_not_reached():
    frame = pd.DataFrame({"t": [1.0, 60, 60, 60], "ok": [True, False, False, False], "g": "a"})
    assert np.isnan(km_medians(frame, time="t", event="ok", by=["g"])["km_median"].iloc[0])


def test_cox_against_its_partial_likelihood_maximised_directly():
    """One participant (one stratum), no ties: the partial likelihood written out and maximised by scipy."""
    rng = np.random.default_rng(3)
    n = 80
    slow = np.arange(n) % 2 == 1
    times = rng.exponential(np.where(slow, 2.0, 1.0)) + rng.uniform(0, 1e-6, n)
    events = times < 2.5
    times = np.minimum(times, 2.5)
    frame = pd.DataFrame({"t": times, "ok": events, "c": np.where(slow, "slow", "fast"), "s": "P1"})
    fit = cox_by_participant(
        frame, time="t", event="ok", condition="c", subject="s", reference="fast", covariance="model"
    )

    def negative_log_partial(beta):
        x = slow.astype(float)
        total = 0.0
        for i in np.flatnonzero(events):
            risk = times >= times[i]
            total += beta[0] * x[i] - np.log(np.exp(beta[0] * x[risk]).sum())
        return -total

    beta = optimize.minimize(negative_log_partial, [0.0], method="BFGS").x[0]
    assert fit["terms"]["hazard_ratio"].iloc[0] == pytest.approx(np.exp(beta), rel=1e-4)
    assert fit["terms"]["hazard_ratio"].iloc[0] < 1  # the slow condition succeeds at a lower rate


def clustered_trials(seed, people=20, trials=15, spread=1.5):
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(people):
        skill = rng.normal(0, spread)
        for c, shift in (("a", 0.0), ("b", -0.8)):
            chance = 1 / (1 + np.exp(-(1.5 + skill + shift)))
            rows += [{"s": f"P{p}", "c": c, "ok": rng.random() < chance} for _ in range(trials)]
    return pd.DataFrame(rows)


def test_gee_against_statsmodels_own_formula_fit():
    import statsmodels.api as sm
    import statsmodels.formula.api as smf

    frame = clustered_trials(1)
    ours = success_gee(frame, success="ok", condition="c", subject="s", reference="a", covariance="robust")
    theirs = smf.gee(
        "ok ~ C(c)",
        groups="s",
        data=frame.assign(ok=frame["ok"].astype(float)),
        family=sm.families.Binomial(),
        cov_struct=sm.cov_struct.Exchangeable(),
    ).fit()
    assert ours["terms"]["odds_ratio"].iloc[0] == pytest.approx(np.exp(theirs.params["C(c)[T.b]"]), rel=1e-6)
    assert ours["terms"]["p"].iloc[0] == pytest.approx(theirs.pvalues["C(c)[T.b]"], rel=1e-6)
    assert ours["within_correlation"] > 0.05  # the clustering is there, and the model sees it


def test_vectorised_gee_matches_statsmodels_on_unequal_clusters():
    """Three conditions, clusters of 3 to 40 trials: the same estimates, robust errors and correlation as
    statsmodels' cluster-by-cluster GEE."""

    rng = np.random.default_rng(5)
    rows = []
    for p in range(40):
        skill = rng.normal(0, 1.2)
        for c, shift in (("a", 0.0), ("b", -0.6), ("c", 0.5)):
            chance = 1 / (1 + np.exp(-(1.0 + skill + shift)))
            rows += [{"s": f"P{p}", "c": c, "ok": rng.random() < chance} for _ in range(int(rng.integers(1, 14)))]
    frame = pd.DataFrame(rows).sort_values("s", kind="stable")
    ours = success_gee(frame, success="ok", condition="c", subject="s", reference="a", covariance="robust")
    theirs = statsmodels_gee(frame)
    terms = ours["terms"]
    assert np.log(terms["odds_ratio"]).to_numpy() == pytest.approx(theirs.params[1:], rel=1e-7)
    assert terms["p"].to_numpy() == pytest.approx(theirs.pvalues[1:], rel=1e-6)
    assert ours["within_correlation"] == pytest.approx(theirs.cov_struct.dep_params, rel=1e-7)
    cov = np.asarray(theirs.cov_params())[1:, 1:]
    chi2 = theirs.params[1:] @ np.linalg.solve(cov, theirs.params[1:])
    assert ours["wald_chi2"] == pytest.approx(chi2, rel=1e-6)


def statsmodels_gee(frame, cov_type="robust"):
    import warnings

    import statsmodels.api as sm

    design = np.column_stack([np.ones(len(frame)), frame["c"] == "b", frame["c"] == "c"]).astype(float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sm.GEE(
            frame["ok"].to_numpy(float),
            design,
            groups=frame["s"].to_numpy(),
            family=sm.families.Binomial(),
            cov_struct=sm.cov_struct.Exchangeable(),
        ).fit(cov_type=cov_type)


def few_clusters(seed, people=12):
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(people):
        skill = rng.normal(0, 1.0)
        for c, shift in (("a", 0.0), ("b", -0.4), ("c", 0.3)):
            chance = 1 / (1 + np.exp(-(1.2 + skill + shift)))
            rows += [{"s": f"P{p:02d}", "c": c, "ok": rng.random() < chance} for _ in range(int(rng.integers(5, 16)))]
    return pd.DataFrame(rows).sort_values("s", kind="stable")


def test_bias_reduced_gee_errors_against_statsmodels():
    """Mancl and DeRouen's covariance (statsmodels' cov_type="bias_reduced", computed there cluster by
    cluster with each cluster's leverage matrix) to 1e-6, and t and F on clusters - parameters degrees of
    freedom; its errors are larger than the plain sandwich's, as few clusters need."""
    from scipy import stats as sps

    frame = few_clusters(4)
    ours = success_gee(frame, success="ok", condition="c", subject="s", reference="a")
    plain = success_gee(frame, success="ok", condition="c", subject="s", reference="a", covariance="robust")
    theirs = statsmodels_gee(frame, "bias_reduced")
    cov = np.asarray(theirs.cov_params())[1:, 1:]
    se = np.sqrt(np.diag(cov))
    terms = ours["terms"]
    assert np.log(terms["odds_ratio"]).to_numpy() == pytest.approx(theirs.params[1:], rel=1e-7)
    assert ours["df_resid"] == 12 - 2  # participants less the odds ratios
    assert terms["p"].to_numpy() == pytest.approx(2 * sps.t.sf(np.abs(theirs.params[1:] / se), 10), rel=1e-6)
    upper = np.exp(theirs.params[1:] + sps.t.ppf(0.975, 10) * se)
    assert terms["ci_high"].to_numpy() == pytest.approx(upper, rel=1e-6)
    chi2 = theirs.params[1:] @ np.linalg.solve(cov, theirs.params[1:])
    assert ours["p"] == pytest.approx(sps.f.sf(chi2 / 2, 2, 10), rel=1e-6)
    assert (terms["ci_high"] > plain["terms"]["ci_high"]).all()


def test_gee_refuses_a_perfect_condition():
    frame = pd.DataFrame({"s": ["P1", "P2"] * 4, "c": ["a"] * 4 + ["b"] * 4, "ok": [True] * 4 + [True, False] * 2})
    with pytest.raises(ValueError, match="not estimable"):
        success_gee(frame, success="ok", condition="c", subject="s", reference="a")


def test_clustered_rates_widen_with_clustering_and_match_the_formula_written_out():
    """The clustered interval against its formula in plain numbers (scipy's t, the logit written out); it
    widens when participants differ (the design effect); a 100% rate runs to the exact limit of K of K."""
    from scipy import stats as sps

    independent = clustered_trials(2, spread=0.0)
    clustered = clustered_trials(2, spread=2.5)
    rates = [clustered_rates(f, success="ok", by=["c"], subject="s") for f in (independent, clustered)]
    assert rates[0]["design_effect"].iloc[0] == pytest.approx(1.0, abs=0.5)
    assert rates[1]["design_effect"].iloc[0] > 2.0
    part = clustered[clustered["c"] == "a"]
    wins = part.groupby("s")["ok"].sum().to_numpy(float)
    trials = part.groupby("s")["ok"].size().to_numpy(float)
    p = wins.sum() / trials.sum()
    k = len(wins)
    se = np.sqrt(k / (k - 1) * ((wins - p * trials) ** 2).sum()) / trials.sum() / (p * (1 - p))
    logit = np.log(p / (1 - p)) + np.array([-1, 1]) * sps.t.ppf(0.975, k - 1) * se
    row = rates[1].iloc[0]
    assert [row["ci_low"], row["ci_high"]] == pytest.approx(1 / (1 + np.exp(-logit)), rel=1e-12)
    for r in rates:
        assert (r["ci_low"] <= r["success_rate"]).all() and (r["success_rate"] <= r["ci_high"]).all()
    perfect = clustered_rates(part.assign(ok=True), success="ok", by=["c"], subject="s").iloc[0]
    assert perfect["ci_high"] == 1.0 and perfect["ci_low"] == pytest.approx(sps.beta.ppf(0.025, k, 1), rel=1e-12)


@pytest.mark.parametrize("ties", ["efron", "breslow"])
def test_the_stratified_cox_against_statsmodels_phreg(ties):
    """Many participants (strata), tied and censored times: statsmodels' PHReg agrees, with Efron's ties
    (the default) and with Breslow's; the two differ here, so each check can tell them apart."""
    from statsmodels.duration.hazard_regression import PHReg

    rng = np.random.default_rng(11)
    rows = []
    for p in range(25):
        frailty = rng.normal(0, 0.5)
        for c, rate in (("a", 1.0), ("b", 0.6), ("c", 0.4)):
            for _ in range(6):
                t = round(rng.exponential(1 / (rate * np.exp(frailty))), 1)  # rounded: ties
                rows.append({"s": f"P{p}", "c": c, "t": min(t, 3.0), "ok": t < 3.0})
    frame = pd.DataFrame(rows)
    ours = cox_by_participant(
        frame, time="t", event="ok", condition="c", subject="s", reference="a", ties=ties, covariance="model"
    )
    design = np.column_stack([(frame["c"] == level).to_numpy(float) for level in ("b", "c")])

    def phreg(method):
        return PHReg(
            frame["t"].to_numpy(),
            design,
            status=frame["ok"].to_numpy().astype(int),
            strata=frame["s"].to_numpy(),
            ties=method,
        ).fit()

    theirs, other = phreg(ties), phreg("breslow" if ties == "efron" else "efron")
    assert ours["ties"] == ties
    assert np.log(ours["terms"]["hazard_ratio"]).to_numpy() == pytest.approx(theirs.params, rel=1e-8)
    assert ours["terms"]["p"].to_numpy() == pytest.approx(theirs.pvalues, rel=1e-6)
    assert np.max(np.abs(theirs.params - other.params)) > 1e-3  # the ties matter in this data
    if ties == "efron":
        return  # PHReg's score residuals are Breslow's whatever its ties: its Efron sandwich mixes the two
    robust = cox_by_participant(
        frame, time="t", event="ok", condition="c", subject="s", reference="a", ties=ties, covariance="robust"
    )
    clustered = PHReg(
        frame["t"].to_numpy(),
        design,
        status=frame["ok"].to_numpy().astype(int),
        strata=frame["s"].to_numpy(),
        ties=ties,
    ).fit(groups=frame["s"].to_numpy())
    assert robust["terms"]["p"].to_numpy() == pytest.approx(clustered.pvalues, rel=1e-6)
    assert not np.allclose(clustered.bse, theirs.bse, rtol=1e-3)  # the sandwich is not the model's errors


def test_bias_reduced_cox_errors_against_each_participants_leverage():
    """The bias-reduced sandwich of the stratified Cox model against its definition computed plainly: each
    participant's score and information from their own partial likelihood (a stratum fitted alone at the
    joint estimate, by finite differences), then B^-1 sum (B (B - G_i)^-1 s_i)(...)' B^-1; and t on
    participants - parameters degrees of freedom."""
    from scipy import stats as sps

    rng = np.random.default_rng(8)
    rows = []
    for p in range(6):
        for c, rate in (("a", 1.0), ("b", 0.7)):
            lift = rng.normal(0, 0.4)
            for _ in range(7):
                t = rng.exponential(1 / (rate * np.exp(lift)))
                rows.append({"s": f"P{p}", "c": c, "t": min(t, 2.0), "ok": t < 2.0})
    frame = pd.DataFrame(rows)
    ours = cox_by_participant(frame, time="t", event="ok", condition="c", subject="s", reference="a")
    beta = float(np.log(ours["terms"]["hazard_ratio"].iloc[0]))

    def log_partial(b, part):  # no ties: continuous times
        x = (part["c"] == "b").to_numpy(float)
        t, ok = part["t"].to_numpy(), part["ok"].to_numpy()
        return sum(b * x[i] - np.log(np.exp(b * x[t >= t[i]]).sum()) for i in np.flatnonzero(ok))

    h = 1e-4
    parts = [part for _, part in frame.groupby("s")]
    score = np.array([(log_partial(beta + h, q) - log_partial(beta - h, q)) / (2 * h) for q in parts])
    own = np.array(
        [-(log_partial(beta + h, q) - 2 * log_partial(beta, q) + log_partial(beta - h, q)) / h**2 for q in parts]
    )
    bread = own.sum()
    variance = (np.square(bread * score / (bread - own))).sum() / bread**2
    se = float(np.sqrt(variance))
    assert abs(score.sum()) < 1e-6
    assert ours["terms"]["p"].iloc[0] == pytest.approx(2 * sps.t.sf(abs(beta) / se, 5), rel=1e-4)
    assert ours["terms"]["ci_low"].iloc[0] == pytest.approx(np.exp(beta - sps.t.ppf(0.975, 5) * se), rel=1e-4)


def test_cox_ties_are_efron_or_breslow():
    frame = pd.DataFrame({"t": [1.0, 2.0], "ok": [True, True], "c": ["a", "b"], "s": "P1"})
    with pytest.raises(ValueError, match="efron"):
        cox_by_participant(frame, time="t", event="ok", condition="c", subject="s", reference="a", ties="exact")


@pytest.mark.parametrize("tied", [False, True], ids=["distinct", "tied"])
def test_effect_size_bootstrap_against_recomputing_each_draw(tied):
    """The counts-based bootstrap against the plain one: every draw's effect sizes recomputed from scratch
    with scipy (the same draws: the same generator calls). Tied: whole-number values, so that |d| ties
    across participants too, not only between copies of one."""
    from scipy import stats as sps

    from armcli.analysis.outcomes import effect_sizes

    rng = np.random.default_rng(4)
    n, k, replicates = 14, 3, 300
    y = rng.normal(0, 1, (n, 1)) + np.array([0.0, 0.3, 0.5]) + rng.normal(0, 0.4, (n, k))
    if tied:
        y = np.round(y * 3)
        assert len(np.unique(np.abs(y[:, 0] - y[:, 1]))) < n - 4  # several tie groups
    y[3, 1] = y[3, 0]  # a zero difference, which the signed-rank statistics drop
    cells = pd.DataFrame([{"s": f"P{i:02d}", "c": "abc"[j], "value": y[i, j]} for i in range(n) for j in range(k)])
    got = effect_sizes(cells, subject="s", condition="c", rng=np.random.default_rng(9), replicates=replicates)
    draws = np.random.default_rng(9).integers(0, n, size=(replicates, n), dtype=np.int32)

    def np2(a):
        grand, subj, cond = a.mean(), a.mean(axis=1, keepdims=True), a.mean(axis=0, keepdims=True)
        ss_c = len(a) * ((cond - grand) ** 2).sum()
        return ss_c / (ss_c + ((a - subj - cond + grand) ** 2).sum())

    def r(d):
        d = d[d != 0]
        ranks = sps.rankdata(np.abs(d))
        return (ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum()

    def w(a):
        sums = sps.rankdata(a, axis=1).sum(axis=0)
        return 12 * ((sums - len(a) * (k + 1) / 2) ** 2).sum() / (len(a) ** 2 * (k**3 - k))

    naive = {
        "partial eta squared (c)": [np2(y[i]) for i in draws],
        "Kendall's W (c)": [w(y[i]) for i in draws],
        "rank-biserial r a vs b": [r(y[i, 0] - y[i, 1]) for i in draws],
        "time ratio a / c": [np.exp((y[i, 0] - y[i, 2]).mean()) for i in draws],
    }
    table = got.set_index("effect")
    tail = 100 * sps.norm.sf(np.sqrt(n / (n - 1)) * sps.t.ppf(0.975, n - 1))  # Hesterberg's expanded percentile
    for effect, values in naive.items():
        assert table.loc[effect, ["ci_low", "ci_high"]].to_numpy() == pytest.approx(
            np.percentile(values, [tail, 100 - tail]), rel=1e-9
        ), effect
    assert table.loc["rank-biserial r a vs b", "estimate"] == pytest.approx(r(y[:, 0] - y[:, 1]))


def test_drawing_in_small_chunks_gives_the_same_numbers(monkeypatch):
    """The bootstrap draws participants chunk by chunk to bound memory; a chunk of a few draws must give the
    same intervals as one chunk for all of them (the same generator stream, the same statistics)."""
    from armcli.analysis import outcomes

    rng = np.random.default_rng(3)
    cells = pd.DataFrame(
        [{"s": f"P{i:02d}", "c": c, "value": rng.normal()} for i in range(11) for c in ("a", "b", "c")]
    )

    def effects():
        return outcomes.effect_sizes(cells, subject="s", condition="c", rng=np.random.default_rng(9), replicates=500)

    whole = effects()
    monkeypatch.setattr(outcomes, "DRAW_CHUNK", 3 * 11)  # a few draws per chunk, many chunks
    pd.testing.assert_frame_equal(effects(), whole)


def test_gee_without_reference_trials_is_not_estimable():
    frame = clustered_trials(2)
    with pytest.raises(ValueError, match="no trial of z"):
        success_gee(frame, success="ok", condition="c", subject="s", reference="z")


@pytest.mark.parametrize("largest", [3, 40, 2**40])  # the last: too many combinations for one integer key
def test_distinct_risk_sets_and_their_counts(largest):
    from armcli.analysis.outcomes import _distinct_rows

    rng = np.random.default_rng(3)
    rows = rng.integers(0, 4, size=(500, 3)).astype(float)
    rows[0, 0] = largest
    distinct, counts, which = _distinct_rows(rows)
    expected, expected_counts = np.unique(rows, axis=0, return_counts=True)
    order = np.lexsort(distinct.T[::-1])
    assert np.array_equal(distinct[order], expected) and np.array_equal(counts[order], expected_counts)
    assert np.array_equal(distinct[which], rows)


def test_two_stable_sorts_give_the_cox_fit_lexsorts_order():
    """The Cox fit sorts rows by stratum, latest first, with two stable sorts in place of lexsort (faster on
    millions of rows); with many tied times and strata, the order is lexsort's, row for row."""
    rng = np.random.default_rng(5)
    time = rng.integers(1, 6, 3000).astype(float)
    stratum = rng.integers(0, 40, 3000)
    by_time = np.argsort(-time, kind="stable")
    assert np.array_equal(by_time[np.argsort(stratum[by_time], kind="stable")], np.lexsort((-time, stratum)))


def test_the_success_permutation_test_against_every_relabelling():
    """Five participants, two conditions: all 2^5 within-participant relabellings enumerated give the exact
    mid-p; the Monte Carlo p of 40,000 random ones is within 0.01 of it. A condition that fails more gives
    a small p; identical tables a p near 1."""
    from itertools import product

    from armcli.analysis.outcomes import success_permutation_test

    wins = np.array([[9, 4], [8, 6], [10, 5], [7, 7], [9, 3]], float)
    trials = np.full_like(wins, 10.0)
    rate = wins.sum() / trials.sum()

    def chi2(w, n):
        return (np.square(w - rate * n) / (n * rate * (1 - rate))).sum()

    observed = chi2(wins.sum(0), trials.sum(0))
    values = []
    for flips in product([False, True], repeat=5):
        w = np.array([row[::-1] if flip else row for row, flip in zip(wins, flips)]).sum(0)
        values.append(chi2(w, trials.sum(0)))
    values = np.array(values)
    exact = (np.sum(values > observed + 1e-9) + 0.5 * np.sum(np.abs(values - observed) <= 1e-9)) / len(values)
    got = success_permutation_test(wins, trials, np.random.default_rng(2), permutations=40_000)
    assert got["chi2"] == pytest.approx(observed)
    assert got["p"] == pytest.approx(exact, abs=0.01)
    assert got["p"] < 0.1
    same = success_permutation_test(np.tile([[7.0, 7.0]], (5, 1)), trials, np.random.default_rng(2))
    assert same["p"] >= 0.5  # every relabelling ties: the mid-p is one half
    assert np.isnan(success_permutation_test(trials.copy(), trials, np.random.default_rng(2))["p"])
