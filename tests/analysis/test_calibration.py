"""The calibration suite's pieces: the simulated studies hold the design and the spread they are given, the
scoring counts what the report prints, and the suite fails a test that is not calibrated."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from armcli.analysis import outcomes
from armcli.analysis.calibration import (
    Design,
    Effect,
    TimeModel,
    fit_time_model,
    merge,
    null_truth,
    run_studies,
    simulate_trials,
)
from armcli.study.calibrate import results_table

ORDERS = (
    ("depth", "joystick", "keyboard"),
    ("joystick", "keyboard", "depth"),
    ("keyboard", "depth", "joystick"),
)


def small_design(people=6, tasks=(1,), trials=8, limit=20.0) -> Design:
    return Design(tuple(ORDERS[i % 3] for i in range(people)), tasks, trials, limit)


def test_a_simulated_study_holds_the_design_and_censors_at_the_limit():
    design = small_design(people=6, tasks=(1, 2), trials=5, limit=9.0)
    model = TimeModel(mu=2.0, sd_person=0.2, sd_cell=0.1, sd_trial=0.4)
    trials = simulate_trials(design, model, Effect(), np.random.default_rng(1))
    assert len(trials) == 6 * 3 * 2 * 5
    assert trials.groupby(["participant", "interface", "task"]).size().eq(5).all()
    timed_out = ~trials["success"]
    assert timed_out.any() and (trials.loc[timed_out, "task_time_s"] == 9.0).all()
    assert (trials.loc[~timed_out, "task_time_s"] <= 9.0).all()
    first = trials[trials["participant"] == "P01"].groupby("interface")["order"].first()
    assert first.to_dict() == {"depth": 1, "joystick": 2, "keyboard": 3}


def test_the_effect_moves_the_times_it_names():
    design = small_design(people=30, trials=20, limit=1e6)
    model = TimeModel(mu=1.0, sd_person=0.1, sd_cell=0.05, sd_trial=0.2)
    effect = Effect(interface={"depth": 1.5}, position={3: 0.8})
    trials = simulate_trials(design, model, effect, np.random.default_rng(2))
    log = np.log(trials["task_time_s"])
    by_interface = log.groupby(trials["interface"]).mean()
    assert by_interface["depth"] - by_interface["joystick"] == pytest.approx(math.log(1.5), abs=0.05)
    by_position = log.groupby(trials["order"]).mean()
    # every interface is equally often at each position, so the position's own ratio shows
    assert by_position[3] - by_position[2] == pytest.approx(math.log(0.8), abs=0.05)


def test_the_spread_is_recovered_from_a_large_simulated_study():
    """fit_time_model by moments on a study drawn from known SDs: each within 15% (a check that fails when
    the components are mixed up: swapping any two of these SDs moves one by more than 2x)."""
    design = small_design(people=240, tasks=(1, 2), trials=15, limit=1e6)
    truth = TimeModel(mu=2.2, sd_person=0.30, sd_cell=0.15, sd_trial=0.40)
    fitted = fit_time_model(simulate_trials(design, truth, Effect(), np.random.default_rng(3)))
    assert fitted.sd_person == pytest.approx(0.30, rel=0.15)
    assert fitted.sd_cell == pytest.approx(0.15, rel=0.15)
    assert fitted.sd_trial == pytest.approx(0.40, rel=0.05)
    assert fitted.mu == pytest.approx(2.2, abs=0.05)


def test_too_few_trials_cannot_give_a_spread():
    frame = pd.DataFrame(
        {"participant": ["P1", "P2"], "interface": "a", "task": 1, "task_time_s": [1.0, 2.0], "success": True}
    )
    with pytest.raises(ValueError, match="too few"):
        fit_time_model(frame)


def test_the_null_truth_is_the_models_median_and_rate():
    design = small_design(limit=math.exp(2.0 + 0.5 * 1.2815515655446004))
    truth = null_truth(design, TimeModel(mu=2.0, sd_person=0.3, sd_cell=0.0, sd_trial=0.4))
    assert truth["km_median"] == pytest.approx(math.exp(2.0))
    assert truth["success_rate"] == pytest.approx(0.90, abs=1e-9)


def test_every_test_and_interval_the_report_prints_is_counted():
    design = small_design(people=6, tasks=(1, 2), trials=6, limit=12.0)
    model = TimeModel(mu=2.0, sd_person=0.1, sd_cell=0.05, sd_trial=0.35)
    tally = run_studies(design, model, Effect(), studies=3, rng=np.random.default_rng(4), bootstrap=100)
    names = set(tally.rejections) | set(tally.not_tested)
    for expected in (
        "RM-ANOVA interface",
        "RM-ANOVA interface * task",
        "Friedman, task 2",
        "Wilcoxon depth vs joystick, task 1",
        "Wilcoxon pairs with Holm (any), task 2",
        "success GEE, task 1",
        "Cox (stratified), task 2",
        "LMM interface=keyboard",
        "order (cell means, F)",
    ):
        assert expected in names, expected
    covered = set(tally.covered) | set(tally.not_tested)
    for expected in (
        "Kaplan-Meier median depth, task 1",
        "success rate keyboard, task 2",
        "time ratio depth / joystick, task 1",
        "rank-biserial r joystick vs keyboard, task 2",
        "Cox hazard ratio interface=joystick, task 1",
        "LMM time ratio interface=joystick",
    ):
        assert expected in covered, expected
    assert all(n + tally.not_tested.get(name, 0) == 3 for name, (_, n) in tally.rejections.items())
    both = merge([tally, tally])
    assert both.rejections["RM-ANOVA interface"][1] == 6


def test_the_suite_fails_a_test_that_is_not_calibrated():
    """With 6 participants whose trials are much alike, the plain sandwich GEE on the normal rejects far more
    than 5% of null studies: the suite's verdict is FAIL. The permutation test the report relies on, on the
    very same studies, stays within 6.5%. (A check that cannot fail is no check.)"""
    from armcli.analysis.calibration import Tally

    design = small_design(people=6, trials=10, limit=math.exp(2.0 + 0.4 * 1.2815515655446004))
    model = TimeModel(mu=2.0, sd_person=0.3, sd_cell=0.0, sd_trial=0.3)
    rng = np.random.default_rng(5)
    gee, permutation = Tally(), Tally()
    for _ in range(400):
        trials = simulate_trials(design, model, Effect(), rng)
        try:
            p = outcomes.success_gee(
                trials, success="success", condition="interface", subject="participant", reference="depth",
                covariance="robust",
            )["p"]  # fmt: skip
        except ValueError:
            p = math.nan
        gee.test("success", p, 0.05)
        wins, counts, _ = outcomes.success_tables(
            trials, success="success", condition="interface", subject="participant", reference="depth"
        )
        permutation.test("success", outcomes.success_permutation_test(wins, counts, rng, permutations=499)["p"], 0.05)

    def verdict(tally):
        table = results_table(tally, None, 0.05)
        return table[table["kind"] == "type I"].set_index("name").loc["success"]

    plain, permuted = verdict(gee), verdict(permutation)
    assert plain["rate"] > 0.09 and not plain["passed"]
    assert permuted["rate"] <= 0.065


@pytest.mark.slow
def test_armcli_calibrate_writes_its_table_and_refuses_bad_input(tmp_path, capsys):
    import shutil

    from helpers import ROOT

    from armcli.cli.app import invoke

    study = tmp_path / "pilot"
    shutil.copytree(ROOT / "studies" / "pilot", study, ignore=shutil.ignore_patterns("report", "power", "calibration"))
    args = ["calibrate", str(study), "--studies", "100", "--power-studies", "10", "--bootstrap", "100"]
    code = invoke(args)
    out = capsys.readouterr()
    assert code in (0, 1)  # 1: some line outside its target, as 100 studies allow by chance
    assert "Type I error at 5%" in out.out and "Coverage of 95% intervals" in out.out
    assert "10.0% of null trials time out" in out.err
    table = pd.read_csv(study / "calibration" / "calibration.csv")
    assert set(table["kind"]) >= {"type I", "coverage"}
    assert (table.loc[table["kind"] == "type I", "studies"] <= 100).all()
    assert code == (0 if table["passed"].all() else 1)
    text = (study / "calibration" / "calibration.md").read_text()
    assert "- null studies: 100" in text and "| type I | RM-ANOVA interface |" in text
    for bad, message in (
        (["--studies", "5"], "--studies must be from 100 to 1000000, got 5"),
        (["--effect", "0.5"], "--effect must be a time ratio above 1"),
        (["--timeouts", "0.7"], "--timeouts must be a share above 0 and below 0.5"),
        (["--workers", "0"], "--workers must be from 1 to 256"),
    ):
        assert invoke(["calibrate", str(study), *bad]) == 2
        assert message in capsys.readouterr().err
    assert invoke(["calibrate", str(tmp_path / "nowhere")]) == 2
    assert "Traceback" not in capsys.readouterr().err
    from armcli.study.template import init_study

    empty = tmp_path / "empty"
    init_study(empty, interfaces=["keyboard", "depth"], tasks=[1], trials=2, participants=2, simulated=True)
    assert invoke(["calibrate", str(empty)]) == 2
    assert "no trials yet; run the study first" in capsys.readouterr().err
    assert not (empty / "calibration").exists()
