"""What ``armcli population check`` does: run a fresh simulated study (its own seed, not the pilot's) in a
scratch folder and check its trials against what people do (:mod:`armcli.analysis.population`).

Light to import (the CLI reads :data:`CHECK_PARTICIPANTS` at start-up); each function loads what it needs."""

from __future__ import annotations

import math
from pathlib import Path

from armcli.errors import ArmcliError

#: The population check's default cohort: the smallest multiple of 6 at which people who do not differ at all
#: reach the reliability range (the upper end of a cell's interval at 0.61) less than 5% of the time: 3.8% at
#: 36, 8.4% at 30, 57% at 12 (tests/analysis/test_population_checks.py). The check takes about 26 s on 2 cores.
CHECK_PARTICIPANTS = 36

STUDY_TOML = """# armcli study file, format version 1: written by `armcli population`.
format_version = 1
name = "population-check"
interfaces = ["keyboard", "joystick", "depth"]
tasks = {tasks}
trials = 15
time_limit_s = 60.0
counterbalance = "latin"

[participants]
count = {participants}
seed = {seed}
prefix = "S"
"""


#: The fewest participants the check and the tornado run: two per order of the Latin square, so that every cell
#: has people to compare (with one, its reliability and CV have no degrees of freedom).
FEWEST_PARTICIPANTS = 6


def _enough_participants(participants: int, what: str) -> None:
    if participants < FEWEST_PARTICIPANTS:
        raise ArmcliError(
            f"--participants {participants}: {what} needs at least {FEWEST_PARTICIPANTS} participants, two per "
            "order of the Latin square"
        )


def run_population_check(seed: int, participants: int, workers: int, keep: Path | None):
    """Run the check study (in ``keep``, or a scratch folder removed after) and return its checks."""
    _enough_participants(participants, "the check")
    from armcli.analysis.population import population_checks
    from armcli.formats.toml_files import load_arm, load_world
    from armcli.interfaces import SETTINGS
    from armcli.kinematics import solve
    from armcli.sim.control import ArmController
    from armcli.sim.tasks import grab_point

    trials = simulated_trials(seed, participants, workers, keep)
    arm, layout = load_arm(), load_world()
    controller = ArmController(arm, "ik", 1 / 60)
    controller.reset()  # every trial starts from the home pose
    home, home_pose = controller.end_effector, controller.pose
    stick = SETTINGS["joystick"]()
    rates = (stick.yaw_rate_rad_s,) + (stick.joint_rate_rad_s,) * (len(home_pose) - 1)

    def movement(interface: str, x: float, z: float) -> float:
        target = grab_point(layout, arm, x, z)
        if interface != "joystick":  # the ball (and the end effector after it) travels the distance
            return math.dist(home, target)
        angles = solve(arm, target).angles_rad  # a joystick moves joints: their travel at full deflection
        return sum(abs(a - q) / rate for a, q, rate in zip(angles, home_pose, rates))

    return population_checks(
        trials,
        movement=movement,
        object_width_m=2 * layout.obj.radius_m,
        start_m=home,
        target=lambda x, z: grab_point(layout, arm, x, z),
    )


def simulated_trials(
    seed: int, participants: int, workers: int, keep: Path | None = None, tasks=(1, 2), population: dict | None = None
):
    """The trials of a fresh simulated study (in ``keep``, or a scratch folder removed after);
    ``population``, a population table (name -> ParameterSpec), replaces the shipped one."""
    import shutil
    import tempfile

    from armcli.formats.population import population_to_toml
    from armcli.study import load_study, run_study
    from armcli.study.table import load_study_trials

    if keep is not None and keep.exists() and any(keep.iterdir()):
        raise ArmcliError(f"{keep}: exists and is not empty; name a new folder to keep the check's study in")
    folder = keep or Path(tempfile.mkdtemp(prefix="armcli-population-"))
    text = STUDY_TOML.format(tasks=list(tasks), participants=participants, seed=seed)
    if population is not None:
        text = 'population = "population.toml"\n' + text
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if population is not None:
            (folder / "population.toml").write_text(population_to_toml(population), encoding="utf-8")
        (folder / "study.toml").write_text(text, encoding="utf-8")
        spec = load_study(folder)
        run_study(spec, workers=workers)
        return load_study_trials(spec).trials
    finally:
        if keep is None:
            shutil.rmtree(folder, ignore_errors=True)


def run_sensitivity(seed: int, participants: int, workers: int) -> tuple[dict, list[dict]]:
    """Each continuous parameter's effect on the interface time ratios (task 1): the whole population
    shifted down and up by one SD of that parameter across people (a lognormal's median times exp(-+sigma),
    a uniform's range moved by its SD; each participant's own draw moves with it), everything else and every
    seed the same. Returns (the ratios as the
    table has them, one row per parameter with the ratios at -1 SD and +1 SD), largest swing first, after a
    first row of the same population on the next seed (the chance variation to compare the swings with)."""
    _enough_participants(participants, "the tornado")
    import dataclasses

    from armcli.analysis.population import interface_ratios
    from armcli.formats.population import load_population

    def ratios(population=None) -> dict:
        return interface_ratios(simulated_trials(seed, participants, workers, tasks=(1,), population=population))

    base = ratios()
    # The same population with the next seed: how much the ratios move by chance alone at this size.
    again = interface_ratios(simulated_trials(seed + 1, participants, workers, tasks=(1,)))
    rows: list[dict] = [{"parameter": "(none: the next seed)", "confidence": None, "down": base, "up": again}]
    rows[0]["swing"] = math.inf
    table = load_population()
    for name, spec in table.items():
        if spec.distribution not in ("lognormal", "uniform"):
            continue
        shifted = {}
        for sign in (-1, 1):
            if spec.distribution == "lognormal":
                median, sigma = spec.args
                args = (median * math.exp(sign * sigma), sigma)
            else:
                low, high = spec.args
                step = sign * (high - low) / math.sqrt(12.0)
                args = (max(low + step, low / 2), high + step)  # stays above 0
            # Everyone's own draw, shifted: the same random numbers, so only the shift differs.
            shifted[sign] = ratios({**table, name: dataclasses.replace(spec, args=args)})
        swing = max(abs(shifted[1][k] - shifted[-1][k]) for k in base)
        rows.append(
            {"parameter": name, "confidence": spec.confidence, "down": shifted[-1], "up": shifted[1], "swing": swing}
        )
    rows.sort(key=lambda row: -row["swing"])
    return base, rows
