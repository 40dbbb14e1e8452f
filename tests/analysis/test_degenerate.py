"""Data a statistic cannot test, said so in words: no variance, rounding noise, no success, a perfect or
an empty cell; and trials tables whose ids pandas would read as missing."""

from __future__ import annotations

import csv
import math

import numpy as np
import pandas as pd
import pytest

from armcli.analysis import stats
from armcli.analysis.analyse import Columns, analyse, prepare_table
from armcli.cli.app import invoke


def table(time, success=True, participants=6, conditions=("a", "b", "c")) -> pd.DataFrame:
    rows = [
        {
            "participant": f"P{p}",
            "interface": c,
            "task": t,
            "trial": k,
            "task_time_s": time(p, c, t, k),
            "success": success,
        }
        for p in range(participants)
        for c in conditions
        for t in (1, 2)
        for k in (1, 2, 3)
    ]
    return pd.DataFrame(rows)


COLS = Columns(timeout=None, collisions=None, order=None)


@pytest.mark.parametrize("n", range(1, 400))
def test_the_wilson_interval_brackets_the_rate_at_0_and_100_percent(n):
    for successes in (0, n):
        low, high = stats.wilson_ci(successes, n)
        assert 0.0 <= low <= successes / n <= high <= 1.0
    assert stats.wilson_ci(n, n)[1] == 1.0 and stats.wilson_ci(0, n)[0] == 0.0


def test_a_report_with_a_perfect_cell_draws_its_error_bars(tmp_path):
    path = tmp_path / "t.csv"
    table(lambda p, c, t, k: 2.0 + p + 0.3 * k + (c == "b")).to_csv(path, index=False)  # 100% success
    assert invoke(["report", str(path), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "success.png").exists()


def test_no_variance_gives_no_statistic():
    """Every time 5.0 s: an F of inf, p < .001 and eta squared -1 were printed before."""
    a = analyse(prepare_table(table(lambda *_: 5.0), COLS, "t"), COLS, "t")
    assert a.anova is None and a.mixed is None and not a.per_task
    assert any("no variance to test" in s for s in a.sentences)
    assert not any("F(" in s or "p <" in s for s in a.sentences)


def test_rounding_noise_is_not_an_effect():
    """Sums of squares of 1e-30 (float noise) were reported as an effect with p = 0.031."""
    noise = np.random.default_rng(0)
    frame = table(lambda *_: 5.0 * (1 + 1e-15 * noise.standard_normal()))
    cells = stats.cell_means(frame, dv="task_time_s", subject="participant", within=["interface", "task"])
    anova = stats.rm_anova(cells, dv="value", subject="participant", within=["interface", "task"])
    assert not anova["testable"].any() and anova["F"].isna().all()


def test_identical_conditions_have_no_direction():
    frame = table(lambda p, c, t, k: 2.0 + p + 0.1 * k)  # the conditions are the same for everyone
    a = analyse(prepare_table(frame, COLS, "t"), COLS, "t")
    said = [s for s in a.sentences if "Wilcoxon" in s]
    assert said and all("no difference in ranks" in s for s in said)
    assert not any("faster" in s for s in said)


def test_no_successful_trial_is_a_report_that_says_so(tmp_path):
    """Before: 'Data cannot be log-scaled' and a traceback."""
    path = tmp_path / "t.csv"
    table(lambda *_: 60.0, success=False).to_csv(path, index=False)
    assert invoke(["report", str(path), "--out", str(tmp_path / "r")]) == 0
    text = (tmp_path / "r" / "report.md").read_text()
    assert "No trial succeeded" in text and "no test of time was run" in text
    assert (tmp_path / "r" / "success.png").exists() and not (tmp_path / "r" / "task_times.png").exists()


def test_ids_that_pandas_reads_as_missing_stay_ids(tmp_path):
    path = tmp_path / "t.csv"
    frame = table(lambda p, c, t, k: 2.0 + p + 0.5 * (c == "b") + 0.1 * k, participants=3)
    frame["participant"] = frame["participant"].map({"P0": "NA", "P1": "None", "P2": "null"})
    frame.to_csv(path, index=False, quoting=csv.QUOTE_NONE)
    assert invoke(["report", str(path), "--out", str(tmp_path / "r")]) == 0
    assert "3 participants: NA, None, null." in (tmp_path / "r" / "report.md").read_text()


def test_friedman_with_every_participant_tied():
    frame = pd.DataFrame({"s": [1, 1, 2, 2, 3, 3], "c": list("abababab")[:6], "v": [1.0] * 6})
    result = stats.friedman(frame, dv="v", subject="s", within="c")
    assert math.isnan(result["chi2"]) and result["n"] == 3


def test_many_interfaces_and_few_participants_fit_no_slopes():
    """20 interfaces and 4 participants: 20 random effects cannot come from 4 people, and the search for
    them ran a minute (30 never ended); the model fits a random intercept and says why."""
    from armcli.analysis.mixed import mixed_model

    rng = np.random.default_rng(1)
    rows = [
        {"p": f"P{p}", "c": f"i{c:02d}", "t": 1, "n": n, "y": float(np.exp(rng.normal(1, 0.3))), "ok": True}
        for p in range(4)
        for c in range(20)
        for n in range(1, 4)
    ]
    fit = mixed_model(pd.DataFrame(rows), dv="y", subject="p", condition="c", task="t", trial="n", success="ok")
    assert fit["random"].startswith("a random intercept per participant (c slopes not attempted: 20 random effects")
    few = [r for r in rows if r["c"] in ("i00", "i01")] + [
        dict(r, p=f"Q{r['p']}") for r in rows if r["c"] in ("i00", "i01")
    ]
    assert (
        "not attempted"
        not in mixed_model(pd.DataFrame(few), dv="y", subject="p", condition="c", task="t", trial="n", success="ok")[
            "random"
        ]
    )
