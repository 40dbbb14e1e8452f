"""The order test's error rate where it matters: null studies whose participant x interface cells share an
effect of their own (the structure that made the trial-level test find order effects in a quarter of null
studies), and its power and direction when later positions are faster."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from armcli.analysis.mixed import order_effect
from armcli.analysis.stats import NOT_ESTIMABLE

INTERFACES = ("keyboard", "joystick", "depth")


def study(rng, people: int = 12, speedup: float = 0.0, cell_sd: float = 0.15, noise: float = 0.3) -> pd.DataFrame:
    """Trials of a rotated-Latin-square study: log time = person + interface + task + a participant x
    interface effect (``cell_sd``) + trial noise, and each later position ``speedup`` faster."""
    p, position, trial, task = np.meshgrid(np.arange(people), np.arange(3), np.arange(10), np.arange(2), indexing="ij")
    p, position, trial, task = (a.ravel() for a in (p, position, trial, task))
    interface = (p + position) % 3
    person = rng.normal(0, 0.2, people)[p]
    cell = rng.normal(0, cell_sd, (people, 3))[p, interface]
    log_time = 1.5 + person + 0.3 * interface + 0.4 * task + cell + position * np.log1p(-speedup)
    log_time += rng.normal(0, noise, len(p))
    return pd.DataFrame(
        {
            "participant": [f"P{i:02d}" for i in p],
            "interface": np.array(INTERFACES)[interface],
            "task": task + 1,
            "order": position + 1,
            "time": np.exp(log_time),
            "ok": True,
        }
    )


def order_test(frame: pd.DataFrame) -> dict:
    return order_effect(frame, dv="time", subject="participant", condition="interface", task="task", order="order",
                        success="ok")  # fmt: skip


def wilson(k: int, n: int) -> tuple[float, float]:
    z, p = 1.959964, k / n
    centre, half = (
        (p + z * z / (2 * n)) / (1 + z * z / n),
        z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n),
    )
    return centre - half, centre + half


@pytest.mark.slow
def test_the_order_test_holds_its_error_rate_on_null_studies():
    rng = np.random.default_rng(2026)
    runs = 600
    hits = sum(order_test(study(rng))["p"] < 0.05 for _ in range(runs))
    low, high = wilson(hits, runs)
    assert 0.035 <= hits / runs <= 0.065, f"{hits}/{runs} = {hits / runs:.3f} [{low:.3f}, {high:.3f}]"


def test_it_finds_later_positions_faster_and_says_by_how_much():
    found = order_test(study(np.random.default_rng(5), people=18, speedup=0.08))
    assert found["p"] < 0.05 and found["df"] == 2 and found["df_resid"] == 18 * 3 - 18 - 2 - 2
    assert found["ratios"][3] == pytest.approx(0.92**2, abs=0.06) and found["ratios"][3] < found["ratios"][2] < 1


def test_a_design_where_position_is_the_interface_is_refused():
    frame = study(np.random.default_rng(1))
    frame["order"] = frame["interface"].map({name: i + 1 for i, name in enumerate(INTERFACES)})  # never rotated
    with pytest.raises(NOT_ESTIMABLE, match="cannot be told apart"):
        order_test(frame)


def test_a_task_missing_from_one_cell_does_not_move_it():
    """Each task's study-wide mean is taken out before a cell's tasks are averaged: a cell whose slower task
    had no success is not made faster by it. Uncentred (one task label), that one cell moves by half the
    task effect and drags the position ratios 1.7% off 1; centred, they stay within 0.1%."""
    frame = study(np.random.default_rng(3), cell_sd=0.0, noise=0.001)
    gone = (frame["participant"] == "P00") & (frame["interface"] == "keyboard") & (frame["task"] == 2)
    frame.loc[gone, "ok"] = False
    centred = order_test(frame)["ratios"]
    uncentred = order_test(frame[frame["ok"]].assign(task=1))["ratios"]
    assert all(abs(r - 1) < 0.001 for r in centred.values())
    assert all(abs(r - 1) > 0.01 for r in uncentred.values())


def test_one_interface_only_is_a_reason_not_a_crash():
    frame = study(np.random.default_rng(4))
    frame = frame[frame["interface"] == "keyboard"]  # each participant's keyboard at one position: no contrast
    with pytest.raises(NOT_ESTIMABLE, match="told apart|degree of freedom"):
        order_test(frame)
