"""Power by simulated cohorts: the type I error holds under no difference, a large difference is found,
power grows with N; the pool is simulated once and again only when what it depends on changes."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import ROOT

from armcli.analysis.power import cohort_effects, power_table, smallest_sizes
from armcli.cli.app import invoke


def pool(shift: float, people=60, seed=0):
    """Cell means of a pool: a participant effect, interface b slower by ``shift`` (log), noise."""
    rng = np.random.default_rng(seed)
    rows, groups = [], {}
    for p in range(people):
        level = rng.normal(0, 0.3)
        for c, extra in (("a", 0.0), ("b", shift), ("c", 0.0)):
            for task in (1, 2):
                rows.append(
                    {"participant": f"S{p}", "interface": c, "task": task, "value": level + extra + rng.normal(0, 0.2)}
                )
        groups[f"S{p}"] = ("abc", "bca", "cab")[p % 3]
    return pd.DataFrame(rows), groups


def test_type_one_error_holds_when_the_interfaces_are_the_same():
    cells, groups = pool(0.0)
    table = power_table(cells, groups, sizes=[12], replicates=400, rng=np.random.default_rng(1)).set_index("effect")
    rate = table.loc["interface (RM-ANOVA)"]
    assert rate["ci_low"] <= 0.05 <= rate["ci_high"] or rate["power"] <= 0.05  # within its Monte Carlo CI
    assert rate["power"] < 0.12


def test_a_large_difference_is_found_and_power_grows_with_n():
    cells, groups = pool(0.25)
    table = power_table(cells, groups, sizes=[6, 12, 24], replicates=150, rng=np.random.default_rng(2))
    main = table[table["effect"] == "interface (RM-ANOVA)"].sort_values("n")["power"].to_numpy()
    assert main[-1] > 0.95 and main[0] <= main[1] <= main[2] + 1e-9
    pair = table[table["effect"] == "a vs b, task 1 (Wilcoxon, Holm)"].set_index("n")["power"]
    assert pair[6] == 0.0  # at n = 6 the exact two-sided p is at least 1/32, times 3 by Holm: never < .05
    assert pair[24] > 0.9
    smallest = smallest_sizes(table).set_index("effect")
    assert smallest.loc["interface (RM-ANOVA)", "n_for_80"] in (6, 12)


def test_cohorts_must_be_multiples_of_the_orders():
    cells, groups = pool(0.1, people=9)
    with pytest.raises(ValueError, match="not a multiple of the 3 counterbalancing orders"):
        power_table(cells, groups, sizes=[4], replicates=10, rng=np.random.default_rng(0))


@pytest.mark.slow
def test_the_pool_is_reused_and_simulated_again_when_the_population_changes(tmp_path, capsys):
    from armcli.study.template import init_study

    study = tmp_path / "s"
    init_study(study, interfaces=["keyboard", "joystick", "depth"], tasks=[1], trials=2, participants=6, simulated=True)
    args = ["power", str(study), "--participants", "6", "--replicates", "10"]
    assert invoke(args) == 0
    first = capsys.readouterr()
    assert "pool: 24 simulated participants, 72 session(s) run now" in first.err
    assert "Power by simulated cohorts" in first.out and "simulated effect (95% CI)" in first.out
    # at N = 6 the exact Wilcoxon cannot reach .05 after Holm: every pairwise row says so
    assert "cannot reach" in first.out
    text = (study / "power" / "results" / "power.md").read_text()
    assert "What each effect is in the simulated population" in text and "time ratio" in text
    assert "an exact Wilcoxon test of 6 pairs cannot reach p < 0.05 after Holm over 3 pairs" in text
    results = study / "power" / "results"
    assert {p.name for p in results.iterdir()} == {
        "power.csv",
        "smallest_n.csv",
        "power.json",
        "power.md",
        "power.png",
        "power.svg",
    }
    assert invoke(args) == 0
    assert "0 session(s) run now" in capsys.readouterr().err
    text = (study / "study.toml").read_text()
    override = 'prefix = "P"\n\n[participants.population]\nreaction_s = 0.3'
    (study / "study.toml").write_text(text.replace('prefix = "P"', override))
    assert invoke(args) == 0
    again = capsys.readouterr().err
    assert "changed: simulating the pool again" in again and "72 session(s) run now" in again
    pool_sessions = list((study / "power" / "pool" / "sessions").glob("*/*"))
    assert len(pool_sessions) == 72 and {p.name for p in pool_sessions[0].iterdir()} == {"trials.csv", "session.json"}
    # a world file of the study's own: a change to it re-simulates the pool too
    world = (ROOT / "armcli" / "data" / "worlds" / "default.toml").read_text()
    (study / "world.toml").write_text(world)
    (study / "study.toml").write_text(
        (study / "study.toml").read_text().replace("name = ", 'world = "world.toml"\nname = ', 1)
    )
    assert invoke(args) == 0
    assert "72 session(s) run now" in capsys.readouterr().err  # the study file changed
    assert invoke(args) == 0
    assert "0 session(s) run now" in capsys.readouterr().err
    assert "height_m = 0.2\n" in world
    (study / "world.toml").write_text(world.replace("height_m = 0.2\n", "height_m = 0.3\n", 1))  # a taller obstacle
    assert invoke(args) == 0
    again = capsys.readouterr().err
    assert "changed: simulating the pool again" in again and "72 session(s) run now" in again
    assert invoke(["power", str(study), "--participants", "4"]) == 2
    assert "multiples of the 6 counterbalancing orders" in capsys.readouterr().err


def success_pool(rates: dict[str, float], people=24, trials=15, seed=0):
    """Successes and trials per participant, interface and task, each person's rate shifted on the logit."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(people):
        shift = rng.normal(0, 0.5)
        for interface, rate in rates.items():
            chance = 1 / (1 + np.exp(-(np.log(rate / (1 - rate)) + shift)))
            rows.append(
                {
                    "participant": f"S{p}",
                    "interface": interface,
                    "task": 1,
                    "wins": float(rng.binomial(trials, chance)),
                    "trials": float(trials),
                }
            )
    return pd.DataFrame(rows)


def success_of(wins: pd.DataFrame, seed=0):
    """The success-rate effect alone: a cohort whose times carry no difference."""
    cells = wins.drop(columns=["wins", "trials"]).assign(value=np.random.default_rng(seed).normal(size=len(wins)))
    effects = cohort_effects(cells, primary="rm_anova", alpha=0.05, success=wins)
    return effects["success rate, task 1 (permutation)"]


def test_success_rate_effects_use_the_reports_permutation_test():
    from armcli.analysis.outcomes import success_permutation_test, success_tables

    different = success_pool({"a": 0.95, "b": 0.6})
    assert success_of(different)
    # the same test as the report's, on the trials these tables count
    trials = pd.DataFrame(
        [
            {"participant": r.participant, "interface": r.interface, "ok": k < r.wins}
            for r in different.itertuples()
            for k in range(int(r.trials))
        ]
    )
    wins, counts, _ = success_tables(trials, success="ok", condition="interface", subject="participant", reference="a")
    assert success_permutation_test(wins, counts, np.random.default_rng(1))["p"] < 0.05
    every = success_pool({"a": 0.5, "b": 0.5}).assign(wins=lambda f: f["trials"])
    assert not success_of(every)  # 100% on both: nothing to compare, so no difference found


@pytest.mark.slow
def test_the_success_rate_test_holds_its_type_one_error():
    hits = [success_of(success_pool({"a": 0.8, "b": 0.8}, seed=s), seed=s) for s in range(300)]
    low, high = (0.05 - 0.035, 0.05 + 0.035)  # about three Monte Carlo standard errors at 300 draws
    assert low <= np.mean(hits) <= high


def reference_effects(cells: pd.DataFrame, success: pd.DataFrame, primary: str, alpha=0.05) -> dict[str, bool]:
    """The effects of one cohort by the report's table functions (rm_anova, friedman, wilcoxon_pairwise,
    the permutation test on trial rows), one by one: what the array path must reproduce."""
    from armcli.analysis import stats
    from armcli.analysis.outcomes import success_permutation_test, success_tables

    draws = np.random.default_rng(0)  # the array path's generator when it is given none

    out = {}
    tasks = sorted(cells["task"].unique())
    anova = stats.rm_anova(cells, dv="value", subject="participant", within=["interface", "task"]).set_index("effect")
    if primary != "friedman":
        out["interface (RM-ANOVA)"] = bool(anova.loc["interface", "p_gg"] < alpha)
    out["interface x task (RM-ANOVA)"] = bool(anova.loc["interface * task", "p_gg"] < alpha)
    for task in tasks:
        part = cells[cells["task"] == task]
        if primary == "friedman":
            f = stats.friedman(part, dv="value", subject="participant", within="interface")
            out[f"interface, task {task} (Friedman)"] = bool(f["p"] < alpha)
        for _, w in stats.wilcoxon_pairwise(part, dv="value", subject="participant", within="interface").iterrows():
            out[f"{w['a']} vs {w['b']}, task {task} (Wilcoxon, Holm)"] = bool(w["p_holm"] < alpha)
    for task in tasks:
        rows = success[success["task"] == task]
        trials = pd.DataFrame(
            [
                {"participant": r.participant, "interface": r.interface, "ok": k < r.wins}
                for r in rows.itertuples()
                for k in range(int(r.trials))
            ]
        )
        wins, counts, _ = success_tables(
            trials, success="ok", condition="interface", subject="participant", reference="a"
        )
        p = success_permutation_test(wins, counts, draws)["p"]
        out[f"success rate, task {task} (permutation)"] = bool(p < alpha)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("primary", ["rm_anova", "friedman"])
def test_the_array_path_gives_the_reports_answers(primary):
    from armcli.analysis.power import array_effects, cohort_arrays

    cells, groups = pool(0.12, people=30, seed=3)
    rng = np.random.default_rng(4)
    success = cells.drop(columns="value").assign(trials=15.0, wins=lambda f: rng.binomial(15, 0.85, len(f)) * 1.0)
    arrays = cohort_arrays(cells, success)
    agree = 0
    for _ in range(40):
        drawn = rng.integers(0, 30, size=12)
        cohort = [(f"c{j}", arrays.people[i]) for j, i in enumerate(drawn)]
        picked = [
            pd.concat([frame[frame["participant"] == person].assign(participant=name) for name, person in cohort])
            for frame in (cells, success)
        ]
        expected = reference_effects(*picked, primary)
        assert array_effects(arrays, drawn, primary=primary, alpha=0.05) == expected
        agree += sum(expected.values())
    assert agree > 20  # the cases include significant effects, not only misses


@pytest.mark.slow
def test_fresh_mode_simulates_every_cohort_and_the_engines_agree(tmp_path, capsys):
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    from armcli.study.template import init_study

    study = tmp_path / "s"
    init_study(study, interfaces=["keyboard", "depth"], tasks=[1], trials=2, participants=2, simulated=True)
    args = ["power", str(study), "--participants", "2,4", "--replicates", "10", "--mode", "fresh"]
    assert invoke([*args, "--workers", "1"]) == 0
    assert "fresh: 120 sessions to simulate" in capsys.readouterr().err  # 10 x (2 + 4) x 2 conditions
    results = study / "power" / "results"
    local = (results / "power.csv").read_bytes()
    assert "- sessions simulated: 120" in (results / "power.md").read_text()
    assert not (study / "power" / "fresh").exists() and not (study / "power" / "pool").exists()
    assert invoke([*args, "--engine", "dask", "--workers", "2"]) == 0
    assert (results / "power.csv").read_bytes() == local
    effects = set(pd.read_csv(results / "power.csv")["effect"])
    assert effects == {
        "interface (RM-ANOVA)",
        "depth vs keyboard, task 1 (Wilcoxon, Holm)",
        "success rate, task 1 (permutation)",
    }


def test_fresh_replicates_are_new_participants():
    from armcli.study.power import fresh_seed

    seeds = {fresh_seed(1, n, r) for n in (6, 12) for r in range(500)}
    assert len(seeds) == 1000


def test_each_row_says_what_it_tests_and_why_it_cannot_succeed():
    from armcli.analysis.power import cohort_arrays, explain, simulated_effects, smallest_p

    cells, groups = pool(np.log(1.5), people=60, seed=4)
    arrays = cohort_arrays(cells)
    sizes = simulated_effects(arrays)
    ratio = sizes["a vs b, task 1 (Wilcoxon, Holm)"]
    low, high = (float(v) for v in ratio.split("[")[1].rstrip("]").split(", "))
    assert ratio.startswith("a / b time ratio 0.") and low < 1 / 1.5 < high  # b is 1.5x slower
    assert sizes["interface (RM-ANOVA)"].startswith("b / ")
    # the floors: 3 pairs at N = 6 cannot reach .05 (3 x 2 / 64 = 0.094); at N = 8 they can (0.023)
    assert "cannot reach" in smallest_p("a vs b, task 1 (Wilcoxon, Holm)", 6, 3, 0.05)
    assert smallest_p("a vs b, task 1 (Wilcoxon, Holm)", 8, 3, 0.05) == ""
    assert smallest_p("interface (RM-ANOVA)", 3, 3, 0.05) == ""
    table = power_table(cells, groups, sizes=[6, 12], replicates=20, rng=np.random.default_rng(2))
    explained = explain(table, arrays, 3, 0.05).set_index(["effect", "n"])
    assert "cannot reach" in explained.loc[("a vs c, task 1 (Wilcoxon, Holm)", 6), "why"]
    assert explained.loc[("interface (RM-ANOVA)", 12), "why"] == ""  # power is high: nothing to explain


def test_the_power_figure_has_a_panel_per_family_and_ticks_only_at_the_sizes_run():
    """Ticks at 6, 12, 24 only (not 10, 15, 20: sizes that cannot be run with 3 orders); within a panel each
    effect has its own marker."""
    import matplotlib.pyplot as plt

    from armcli.analysis.figures import power_axes

    cells, groups = pool(0.2, people=30, seed=5)
    table = power_table(cells, groups, sizes=[6, 12, 24], replicates=10, rng=np.random.default_rng(3))
    fig = power_axes(table)
    try:
        titles = [ax.get_title() for ax in fig.axes]
        assert titles == ["interfaces", "pairs, task 1", "pairs, task 2"]
        for ax in fig.axes:
            assert list(ax.get_xticks()) == [6, 12, 24]
            markers = [line.get_marker() for line in ax.get_lines() if line.get_marker() not in ("None", None, "")]
            assert len(markers) == len(set(markers)) >= 2
    finally:
        plt.close(fig)


def test_power_refuses_what_it_cannot_run(tmp_path, capsys):
    """A time limit no trial can meet (it raised ZeroDivisionError), a cohort past the limit (MemoryError)
    and a negative seed (a traceback): each a one-line error, exit 2."""
    from armcli.study.template import init_study

    study = tmp_path / "s"
    init_study(study, interfaces=["keyboard", "depth"], tasks=[1], trials=2, participants=2, simulated=True)
    toml = (study / "study.toml").read_text()
    (study / "study.toml").write_text(
        "\n".join("time_limit_s = 0.5" if line.startswith("time_limit_s") else line for line in toml.splitlines())
    )
    assert invoke(["power", str(study), "--participants", "2", "--replicates", "10", "-w", "1"]) == 2
    err = capsys.readouterr().err
    assert "0 of the pool's 8 simulated participants succeeded at least once in every interface" in err
    assert "Traceback" not in err
    assert invoke(["power", str(study), "--participants", "2,99999998"]) == 2
    assert "a cohort is at most 10,000 participants" in capsys.readouterr().err
    assert invoke(["power", str(study), "--participants", "2", "--seed", "-1"]) == 2
    assert "--seed must be 0 or more, got -1" in capsys.readouterr().err
