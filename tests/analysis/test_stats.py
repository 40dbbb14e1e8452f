"""Statistics against published values for public datasets, and against independent computations.

References (each test names its own):
- Hollander & Wolfe (1973), p. 140ff, "rounding first base" times, as in R's ``?friedman.test`` example;
  R prints ``Friedman chi-squared = 11.143, df = 2, p-value = 0.003805``.
- Hollander & Wolfe (1973), p. 29, depression scale (Hamilton) before/after, as in R's ``?wilcox.test``
  example; R prints ``V = 40, p-value = 0.01953`` for the one-sided test (two-sided: 0.0390625 exactly).
- Newcombe (1998), Statistics in Medicine 17:857-872, Table I: Wilson score intervals.
- Winer (1971) / NCSS Chapter 214 four-drug reaction-time data (5 subjects x 4 drugs), for the
  repeated-measures ANOVA, against statsmodels' AnovaRM and the Greenhouse-Geisser (1959) epsilon formula.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armcli.analysis import mixed, stats

ROUNDING = np.array(
    [
        [5.40, 5.50, 5.55],
        [5.85, 5.70, 5.75],
        [5.20, 5.60, 5.50],
        [5.55, 5.50, 5.40],
        [5.90, 5.85, 5.70],
        [5.45, 5.55, 5.60],
        [5.40, 5.40, 5.35],
        [5.45, 5.50, 5.35],
        [5.25, 5.15, 5.00],
        [5.85, 5.80, 5.70],
        [5.25, 5.20, 5.10],
        [5.65, 5.55, 5.45],
        [5.60, 5.35, 5.45],
        [5.05, 5.00, 4.95],
        [5.50, 5.50, 5.40],
        [5.45, 5.55, 5.50],
        [5.55, 5.55, 5.35],
        [5.45, 5.50, 5.55],
        [5.50, 5.45, 5.25],
        [5.65, 5.60, 5.40],
        [5.70, 5.65, 5.55],
        [6.30, 6.30, 6.25],
    ]
)
DEPRESSION_X = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30]
DEPRESSION_Y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29]
DRUGS = np.array([[30, 28, 16, 34], [14, 18, 10, 22], [24, 20, 18, 30], [38, 34, 20, 44], [26, 28, 14, 30]], float)


def long(matrix, names):
    return pd.DataFrame(
        [{"s": i, "c": names[j], "y": matrix[i, j]} for i in range(len(matrix)) for j in range(matrix.shape[1])]
    )


def test_friedman_rounding_first_base():
    result = stats.friedman(long(ROUNDING, ["round", "narrow", "wide"]), dv="y", subject="s", within="c")
    assert result["chi2"] == pytest.approx(11.143, abs=5e-4)  # R: 11.143 (3 decimals printed)
    # R's friedman.test gives the chi-square p, 0.003805; below 30 participants armcli's p is exact
    from scipy import special

    assert special.chdtrc(2, result["chi2"]) == pytest.approx(0.003805, abs=5e-7)
    assert result["p_method"] == "exact" and result["p"] == pytest.approx(0.003805, rel=0.5)
    assert result["df"] == 2 and result["n"] == 22
    assert result["kendall_w"] == pytest.approx(result["chi2"] / (22 * 2), rel=1e-12)


def test_wilcoxon_depression_scale():
    frame = pd.DataFrame({"s": list(range(9)) * 2, "c": ["x"] * 9 + ["y"] * 9, "y": DEPRESSION_X + DEPRESSION_Y})
    result = stats.wilcoxon_pairwise(frame, dv="y", subject="s", within="c").iloc[0]
    assert result["V"] == 40  # R: V = 40
    assert result["p"] == pytest.approx(2 * 0.01953125, abs=1e-12)  # R (greater): 0.01953 = 10/512
    # Rank-biserial: (T+ - T-) / (T+ + T-) with T- = 45 - 40.
    assert result["rank_biserial"] == pytest.approx((40 - 5) / 45, abs=1e-12)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0000, 0.1611),
        (1, 29, 0.0061, 0.1718),
        (29, 29, 0.8830, 1.0000),
        (0, 10, 0.0000, 0.2775),
    ],
)
def test_wilson_interval_newcombe_table_1(k, n, low, high):
    lo, hi = stats.wilson_ci(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_holm_matches_r_p_adjust():
    # R: p.adjust(c(0.01, 0.02, 0.03, 0.04, 0.05), "holm") -> 0.05 0.08 0.09 0.09 0.09
    assert stats.holm([0.01, 0.02, 0.03, 0.04, 0.05]) == pytest.approx([0.05, 0.08, 0.09, 0.09, 0.09])


def gg_epsilon_formula(matrix):
    """Greenhouse & Geisser (1959) epsilon from the raw k x k covariance (double-centred form)."""
    s = np.cov(matrix, rowvar=False)
    k = s.shape[0]
    mean_diag, mean_all = np.trace(s) / k, s.mean()
    row_means = s.mean(axis=1)
    num = k * k * (mean_diag - mean_all) ** 2
    den = (k - 1) * ((s**2).sum() - 2 * k * (row_means**2).sum() + k * k * mean_all**2)
    return num / den


def test_one_way_rm_anova_four_drugs():
    from statsmodels.stats.anova import AnovaRM

    frame = long(DRUGS, ["d1", "d2", "d3", "d4"])
    row = stats.rm_anova(frame, dv="y", subject="s", within=["c"]).iloc[0]
    ref = AnovaRM(frame, "y", "s", within=["c"]).fit().anova_table.iloc[0]
    assert row["F"] == pytest.approx(ref["F Value"], rel=1e-9)
    assert row["p"] == pytest.approx(ref["Pr > F"], rel=1e-9)
    assert (row["df1"], row["df2"]) == (3, 12)
    # Winer (1971) and NCSS print F(3, 12) = 24.76 for these data: SS drugs 698.2, SS error 112.8.
    assert row["SS"] == pytest.approx(698.2, abs=1e-9)
    assert row["F"] == pytest.approx(698.2 / 3 / (112.8 / 12), rel=1e-12)
    assert row["F"] == pytest.approx(24.76, abs=5e-3)
    assert row["eps_gg"] == pytest.approx(gg_epsilon_formula(DRUGS), rel=1e-9)
    assert 1 / 3 <= row["eps_gg"] <= row["eps_hf"] <= 1.0
    assert row["p_gg"] >= row["p"]
    assert 0.0 < row["W"] <= 1.0 and 0.0 <= row["p_spher"] <= 1.0


def test_two_way_rm_anova_against_statsmodels():
    from statsmodels.stats.anova import AnovaRM

    rng = np.random.default_rng(3)
    rows = []
    for s in range(10):
        base = rng.normal(0, 1)
        for i, a in enumerate("xyz"):
            for j, b in enumerate("pq"):
                rows.append({"s": s, "a": a, "b": b, "y": base + 0.5 * i + 0.3 * j + 0.2 * i * j + rng.normal(0, 0.5)})
    frame = pd.DataFrame(rows)
    ours = stats.rm_anova(frame, dv="y", subject="s", within=["a", "b"]).set_index("effect")
    ref = AnovaRM(frame, "y", "s", within=["a", "b"]).fit().anova_table
    for effect, ref_effect in (("a", "a"), ("b", "b"), ("a * b", "a:b")):
        assert ours.loc[effect, "F"] == pytest.approx(ref.loc[ref_effect, "F Value"], rel=1e-9)
        assert ours.loc[effect, "p"] == pytest.approx(ref.loc[ref_effect, "Pr > F"], rel=1e-9)
    assert ours.loc["b", "eps_gg"] == 1.0  # two levels: sphericity holds trivially
    # Generalized eta squared <= partial eta squared in an all-within design.
    assert (ours["ng2"] <= ours["np2"] + 1e-15).all()


def test_summaries_do_not_modify_input_and_count_right():
    frame = pd.DataFrame(
        {
            "p": ["a", "a", "b", "b"],
            "c": ["k"] * 4,
            "t": [1] * 4,
            "time": [2.0, 8.0, 4.0, 60.0],
            "ok": [True, True, True, False],
        }
    )
    before = frame.copy()
    out = stats.summarise_cells(frame, dv="time", subject="p", condition="c", task="t", success="ok").iloc[0]
    pd.testing.assert_frame_equal(frame, before)
    assert (out["trials"], out["successes"], out["timeouts"]) == (4, 3, 1)
    assert out["median"] == 4.0
    # Geometric mean over participants' cell means of log time: a -> log 4, b -> log 4.
    assert out["geo_mean"] == pytest.approx(4.0)


def test_learning_power_law_recovers_exponent():
    trials = np.arange(1, 16)
    frame = pd.DataFrame(
        {
            "c": "k",
            "trial": np.tile(trials, 3),
            "p": np.repeat([1, 2, 3], 15),
            "time": np.tile(12.0 * trials**-0.4, 3),
            "ok": True,
        }
    )
    curve, fits = stats.learning_curves(frame, dv="time", subject="p", condition="c", trial="trial", success="ok")
    assert fits.iloc[0]["b"] == pytest.approx(0.4, abs=1e-12) and fits.iloc[0]["a"] == pytest.approx(12.0)
    assert len(curve) == 15


def test_mixed_model_recovers_ratios():
    rng = np.random.default_rng(1)
    rows = []
    for s in range(30):
        u = rng.normal(0, 0.3)
        for c, effect in (("a", 0.0), ("b", math.log(1.5)), ("c", math.log(2.0))):
            for task, te in ((1, 0.0), (2, math.log(1.3))):
                for trial in range(1, 11):
                    rows.append(
                        {
                            "p": s,
                            "c": c,
                            "task": task,
                            "trial": trial,
                            "ok": True,
                            "time": math.exp(2 + u + effect + te - 0.01 * trial + rng.normal(0, 0.2)),
                        }
                    )
    result = mixed.mixed_model(
        pd.DataFrame(rows), dv="time", subject="p", condition="c", task="task", trial="trial", success="ok"
    )
    terms = result["terms"].set_index("term")
    assert terms.loc["c=b", "ratio"] == pytest.approx(1.5, rel=0.05)
    assert terms.loc["c=c", "ratio"] == pytest.approx(2.0, rel=0.05)
    assert terms.loc["task=2", "ratio"] == pytest.approx(1.3, rel=0.05)
    assert result["n_groups"] == 30 and result["converged"]


def test_random_intercept_reml_against_statsmodels():
    """armcli's closed-form REML against statsmodels' mixedlm (REML) on an unbalanced design."""
    import warnings

    import statsmodels.formula.api as smf

    from armcli.analysis.design import Factor, treatment_design
    from armcli.analysis.mixed import random_intercept_reml

    rng = np.random.default_rng(8)
    rows = []
    for p in range(15):
        u = rng.normal(0, 0.3)
        for c in "abc":
            for k in range(int(rng.integers(3, 9))):  # unequal numbers of trials per participant
                rows.append(
                    {"g": f"P{p}", "c": c, "k": k, "y": 1 + u + 0.2 * (c == "b") + 0.05 * k + rng.normal(0, 0.4)}
                )
    frame = pd.DataFrame(rows)
    ours = random_intercept_reml(treatment_design(frame, "y", [(Factor("c"),), ("k",)]), frame["g"].to_numpy())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = smf.mixedlm("y ~ C(c) + k", frame, groups=frame["g"]).fit(reml=True, method=["bfgs", "powell"])
    assert ours.fe_params.to_numpy() == pytest.approx(theirs.fe_params.to_numpy(), abs=1e-5)
    # statsmodels stops its optimiser on a looser tolerance: its errors agree to a few parts in a thousand
    assert ours.bse_fe.to_numpy() == pytest.approx(theirs.bse_fe.to_numpy(), rel=5e-3)
    assert ours.cov_re.iloc[0, 0] == pytest.approx(float(theirs.cov_re.iloc[0, 0]), rel=1e-2)
    assert ours.scale == pytest.approx(theirs.scale, rel=1e-4)


def slopes_frame(participants=30, trials=8, seed=11):
    """Log times with a participant intercept (SD 0.3) and participant slopes for two of three conditions
    (SD 0.2 and 0.15, correlated with the intercept), unequal trials per participant."""
    rng = np.random.default_rng(seed)
    cov = np.array([[0.09, 0.02, -0.01], [0.02, 0.04, 0.0], [-0.01, 0.0, 0.0225]])
    rows = []
    for p in range(participants):
        u = rng.multivariate_normal(np.zeros(3), cov)
        for c, shift in (("a", 0.0), ("b", 0.3), ("c", 0.5)):
            for k in range(int(rng.integers(trials // 2, trials + 1))):
                slope = {"a": 0.0, "b": u[1], "c": u[2]}[c]
                rows.append(
                    {
                        "g": f"P{p:03d}",
                        "c": c,
                        "k": float(k),
                        "y": 1 + u[0] + shift + slope - 0.02 * k + rng.normal(0, 0.25),
                    }
                )
    return pd.DataFrame(rows)


def test_random_slopes_reml_against_statsmodels():
    """armcli's random-slopes REML (per-group sufficient statistics) against statsmodels' mixedlm with
    re_formula, REML: the same estimates to statsmodels' tolerance, and a restricted likelihood at least as
    high."""
    import warnings

    import statsmodels.formula.api as smf

    from armcli.analysis.design import Factor, treatment_design
    from armcli.analysis.mixed import random_slopes_reml

    frame = slopes_frame()
    design = treatment_design(frame, "y", [(Factor("c"),), ("k",)])
    ours = random_slopes_reml(design, frame["g"].to_numpy(), [0, 1, 2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = smf.mixedlm("y ~ C(c) + k", frame, groups=frame["g"], re_formula="~C(c)")
        theirs = model.fit(reml=True, method=["bfgs", "powell"])
    assert ours.converged and theirs.converged
    assert list(ours.fe_params.index) == list(theirs.fe_params.index)
    assert ours.fe_params.to_numpy() == pytest.approx(theirs.fe_params.to_numpy(), abs=1e-5)
    assert ours.bse_fe.to_numpy() == pytest.approx(theirs.bse_fe.to_numpy(), rel=5e-3)
    assert ours.cov_re.to_numpy() == pytest.approx(np.asarray(theirs.cov_re), rel=2e-2, abs=1e-4)
    assert ours.scale == pytest.approx(theirs.scale, rel=1e-4)
    # statsmodels' own REML log-likelihood is no lower at our estimates than at its own (to 1e-6)
    from statsmodels.regression.mixed_linear_model import MixedLMParams

    ours_params = MixedLMParams.from_components(ours.fe_params.to_numpy(), np.asarray(ours.cov_re) / ours.scale)
    assert model.loglike(ours_params, profile_fe=False) >= theirs.llf - 1e-6


def test_random_slopes_are_fitted_for_a_large_study():
    """Slopes are fitted whatever the study's size (no cap on participants), and found when they are there."""
    frame = slopes_frame(participants=400, trials=4, seed=3)
    frame = frame.assign(task=1, ok=True)
    result = mixed.mixed_model(
        frame.assign(t=np.exp(frame["y"])), dv="t", subject="g", condition="c", task="task", trial="k", success="ok"
    )
    assert result["random"] == "a random intercept and random c slopes per participant", result["random"]
    assert result["n_groups"] == 400 and result["converged"]


def test_random_intercept_reml_in_blocks_is_the_same_fit(monkeypatch):
    """A large study's design is multiplied a block of rows at a time: the same fit (to the optimiser's
    tolerance on the variance ratio)."""
    from armcli.analysis.design import Factor, treatment_design
    from armcli.analysis.mixed import random_intercept_reml

    rng = np.random.default_rng(9)
    frame = pd.DataFrame({"g": rng.integers(0, 20, 400), "c": rng.choice(list("abc"), 400), "k": rng.normal(size=400)})
    frame["y"] = (
        0.3 * (frame["c"] == "b") + 0.1 * frame["k"] + rng.normal(0, 0.5, 20)[frame["g"]] + rng.normal(size=400)
    )
    design = treatment_design(frame, "y", [(Factor("c"),), ("k",)])
    whole = random_intercept_reml(design, frame["g"].to_numpy())
    monkeypatch.setattr(mixed, "DESIGN_BLOCK_ROWS", 37)
    blocks = random_intercept_reml(design, frame["g"].to_numpy())
    assert blocks.fe_params.to_numpy() == pytest.approx(whole.fe_params.to_numpy(), rel=1e-7)
    assert blocks.bse_fe.to_numpy() == pytest.approx(whole.bse_fe.to_numpy(), rel=1e-7)
    assert blocks.scale == pytest.approx(whole.scale, rel=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_average_ranks_and_tie_terms_against_scipy(seed):
    from scipy import stats as sps

    from armcli.analysis.stats import average_ranks

    rng = np.random.default_rng(seed)
    values = rng.integers(0, 4 + seed, size=(7, 5)).astype(float)  # many ties, more with small seeds
    ranks, ties = average_ranks(values)
    assert np.array_equal(ranks, sps.rankdata(values, axis=1))
    for row, term in zip(values, ties):
        counts = np.unique(row, return_counts=True)[1]
        assert term == float((counts**3 - counts).sum())


@pytest.mark.parametrize(
    "d",
    [
        [0.3, -1.2, 2.5, 0.7, -0.1, 1.9, 0.45],  # exact: no ties, no zeros
        list(np.random.default_rng(1).normal(0.2, 1, 40)),  # exact at 40
        list(np.random.default_rng(2).normal(0.3, 1, 60)),  # normal approximation past 50
        list(np.round(np.random.default_rng(3).normal(0.3, 1, 80), 1)),  # ties and zeros past 50
        [1.0, -1.0, 2.0, 2.0, 0.0, 3.0, -0.5, 4.0],  # ties and a zero at n = 8: scipy's permutation test
        [0.5, 0.5, -0.2, 0.5, 1.1, -0.2, 0.9, 0.9, 1.3, -0.4, 0.7, 0.5],  # a drawn cohort's copies, n = 12
        [2.0, -2.0, 2.0, 0.0, 0.0, -1.0, 3.0, 3.0, -3.0, 1.0, 2.0, 4.0, 1.0],  # n = 13, zeros and ties
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],  # the most extreme sum
        list(np.round(np.random.default_rng(4).normal(0.3, 1, 14), 1)),  # ties at 14: the normal approximation
        list(np.round(np.random.default_rng(5).normal(0.0, 1, 30), 0)),  # many zeros and ties at 30
        list(np.repeat(np.random.default_rng(6).normal(0.4, 1, 24), 2)),  # a cohort drawn twice over, n = 48
    ],
)
def test_signed_rank_p_against_scipy(d):
    from scipy import stats as sps

    pair = pd.DataFrame({"s": range(len(d)), "a": d, "b": 0.0}).melt(id_vars="s", var_name="c", value_name="v")
    ours = stats.wilcoxon_pairwise(pair, dv="v", subject="s", within="c").iloc[0]
    assert ours["p"] == pytest.approx(sps.wilcoxon(np.array(d)).pvalue, rel=1e-12)


# --- the distribution functions: scipy.special's, equal to scipy.stats' bit for bit ----------------------

FINITE = st.floats(min_value=-50.0, max_value=1e4, allow_nan=False)
DF = st.floats(min_value=0.5, max_value=1e5, allow_nan=False)
PROBABILITY = st.floats(min_value=1e-12, max_value=1 - 1e-12)
#: The first example imports scipy.stats (0.5-0.7 s when a test runs alone), over hypothesis's deadline.
FIRST_IMPORTS = settings(deadline=None)


@FIRST_IMPORTS
@given(FINITE, DF, DF)
def test_tails_are_scipy_stats_tails_bit_for_bit(x, df1, df2):
    from scipy import stats as sps

    assert stats.chi2_sf(x, df1) == sps.chi2.sf(x, df1)  # below the support too: the tail is 1
    assert stats.f_sf(x, df1, df2) == sps.f.sf(x, df1, df2)
    assert stats.norm_sf(x) == sps.norm.sf(x)


@FIRST_IMPORTS
@given(PROBABILITY, DF)
def test_quantiles_are_scipy_stats_quantiles_bit_for_bit(q, df):
    from scipy import stats as sps

    assert stats.norm_ppf(q) == sps.norm.ppf(q)
    assert stats.t_ppf(q, df) == sps.t.ppf(q, df)
    assert stats.chi2_ppf(q, df) == sps.chi2.ppf(q, df)


@FIRST_IMPORTS
@given(PROBABILITY, DF, DF)
def test_f_quantiles_are_scipy_stats_quantiles_bit_for_bit(q, df1, df2):
    from scipy import stats as sps

    assert stats.f_ppf(q, df1, df2) == sps.f.ppf(q, df1, df2)


def test_tails_at_infinity_and_nan():
    assert stats.chi2_sf(math.inf, 3) == 0.0 and stats.f_sf(math.inf, 2, 10) == 0.0
    assert math.isnan(stats.chi2_sf(math.nan, 3)) and math.isnan(stats.f_sf(math.nan, 2, 10))


def test_learning_fit_is_linregress_bit_for_bit():
    from scipy import stats as sps

    rng = np.random.default_rng(4)
    rows = pd.DataFrame(
        {
            "p": np.repeat(["a", "b", "c"], 15),
            "c": "k",
            "trial": np.tile(np.arange(1, 16), 3),
            "t": np.exp(rng.normal(2, 0.4, 45)) * np.tile(np.arange(1, 16), 3) ** -0.3,
            "ok": True,
        }
    )
    _, fits = stats.learning_curves(rows, dv="t", subject="p", condition="c", trial="trial", success="ok")
    fit = sps.linregress(np.log(rows["trial"].to_numpy(float)), np.log(rows["t"].to_numpy()))
    assert fits["b"].iloc[0] == -fit.slope and fits["a"].iloc[0] == math.exp(fit.intercept)


def test_a_boundary_fit_is_singular_as_lme4_judges_it():
    from armcli.analysis.mixed import MixedFit, singular_fit

    def fit(cov):
        names = ["Intercept", "b"]
        frame = pd.DataFrame(cov, index=names, columns=names)
        return MixedFit(pd.Series([0.0, 0.0]), pd.Series([1.0, 1.0]), 10, True, frame, 0.5, frame)

    assert not singular_fit(fit([[0.2, 0.05], [0.05, 0.1]]))
    assert singular_fit(fit([[0.2, 0.0], [0.0, 0.0]]))  # a zero variance
    assert singular_fit(fit([[0.2, 0.1], [0.1, 0.05]]))  # a correlation of +1
    assert singular_fit(fit([[0.2, 0.3], [0.3, 0.1]]))  # past the boundary: not a covariance


def test_slopes_with_no_spread_fall_back_to_the_intercept_as_singular():
    rng = np.random.default_rng(6)
    noise = rng.normal(0, 0.2, (25, 7))  # shared by a participant's two interfaces at each trial
    rows = [
        {
            "p": f"P{p}",
            "c": c,
            "t": 1,
            "k": k,
            "ok": True,
            "y": float(np.exp(1 + u + 0.3 * (c == "b") + noise[p, k])),
        }
        for p, u in enumerate(rng.normal(0, 0.3, 25))
        for c in "ab"
        for k in range(1, 7)
    ]  # a participant intercept, and the interface effect exactly the same for everyone: no slope to vary
    model = mixed.mixed_model(pd.DataFrame(rows), dv="y", subject="p", condition="c", task="t", trial="k", success="ok")
    assert model["random"] == (
        "a random intercept per participant (c slopes not estimable: their covariance is singular "
        "(too few participants or too little spread))"
    )


def test_a_minimum_is_told_from_a_saddle_and_from_a_slope():
    """lme4's convergence test: a minimum passes; a saddle (Hessian not positive definite) and a point on a
    slope (a scaled gradient of about 0.2 against the tolerance of 2e-3) do not."""
    from armcli.analysis.mixed import at_a_minimum

    def bowl(v):
        return float(2 * (v[0] - 0.5) ** 2 + (v[0] - 0.5) * (v[1] - 1) + (v[1] - 1) ** 2)

    def saddle(v):
        return float(v[0] ** 2 - v[1] ** 2)

    assert at_a_minimum(bowl, np.array([0.5, 1.0]))
    assert not at_a_minimum(bowl, np.array([0.6, 1.0]))
    assert not at_a_minimum(saddle, np.array([0.0, 0.0]))


def test_uncorrelated_random_slopes_against_statsmodels():
    """The slopes without their correlations against statsmodels' mixedlm with a diagonal ``free`` pattern
    (REML): the same fixed effects, errors and variances, and no correlation."""
    import warnings

    import statsmodels.formula.api as smf
    from statsmodels.regression.mixed_linear_model import MixedLMParams

    from armcli.analysis.design import Factor, treatment_design
    from armcli.analysis.mixed import random_slopes_reml

    frame = slopes_frame(seed=5)
    design = treatment_design(frame, "y", [(Factor("c"),), ("k",)])
    ours = random_slopes_reml(design, frame["g"].to_numpy(), [0, 1, 2], uncorrelated=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = smf.mixedlm("y ~ C(c) + k", frame, groups=frame["g"], re_formula="~C(c)")
        free = MixedLMParams.from_components(np.ones(4), np.eye(3))
        theirs = model.fit(reml=True, free=free, method=["bfgs", "powell"])
    cov = ours.cov_re.to_numpy()
    assert ours.converged and np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    assert ours.fe_params.to_numpy() == pytest.approx(theirs.fe_params.to_numpy(), abs=1e-5)
    assert ours.bse_fe.to_numpy() == pytest.approx(theirs.bse_fe.to_numpy(), rel=5e-3)
    assert np.diag(cov) == pytest.approx(np.diag(np.asarray(theirs.cov_re)), rel=2e-2, abs=1e-4)


def test_a_correlation_at_one_keeps_the_slopes_without_it():
    """Each participant's interface slope is exactly half their intercept: the correlated fit puts the
    correlation at +1 (singular), so the model keeps the slopes without their correlation instead of
    dropping them, and says so; the interface's error is then larger than the intercept-only model's."""
    rng = np.random.default_rng(8)
    rows = []
    for p, u in enumerate(rng.normal(0, 0.4, 12)):
        for c in "ab":
            for k in range(1, 9):
                y = 1 + u + (0.3 + 0.5 * u) * (c == "b") + rng.normal(0, 0.1)
                rows.append({"p": f"P{p}", "c": c, "t": 1, "k": k, "ok": True, "y": float(np.exp(y))})
    frame = pd.DataFrame(rows)
    model = mixed.mixed_model(frame, dv="y", subject="p", condition="c", task="t", trial="k", success="ok")
    assert model["random"].startswith("a random intercept and random c slopes per participant, uncorrelated")
    flat = mixed.mixed_model(frame, dv="y", subject="p", condition="c", task="t", trial="k", success="ok", slopes=False)
    se = {m: next(t["se"] for t in fit["terms"].to_dict("records") if t["term"] == "c=b") for m, fit in
          (("slopes", model), ("flat", flat))}  # fmt: skip
    assert se["slopes"] > 1.5 * se["flat"]
