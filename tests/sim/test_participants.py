"""The scripted participants' mechanisms: the population table (every parameter sourced, correlated
individual differences), the stop rule (grab when the gripper looks in contact), practice that carries across
sessions, and task times that grow with the distance to the target."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armcli.errors import FormatError
from armcli.events import KeyDown
from armcli.formats.population import DEFAULT_POPULATION_PATH, load_population, population_from_mapping
from armcli.formats.toml_files import load_arm, load_world, read_toml
from armcli.kinematics.forward import forward_tuple
from armcli.sim.control import ArmController
from armcli.sim.participants import Observation, draw_participant, make_participant, participant_rng
from armcli.sim.participants.population import PARAMETERS
from armcli.sim.session import SessionConfig, run_session
from armcli.sim.tasks import TaskRules, grab_point

ARM, LAYOUT, POPULATION = load_arm(), load_world(), load_population()


def participant(interface="keyboard", practice=(0, 0), **changes):
    params = dataclasses.replace(draw_participant("P01", participant_rng(1, "P01", 2), POPULATION), **changes)
    rng = np.random.default_rng(0)
    return make_participant(
        params, interface, ARM, LAYOUT, TaskRules(1, 15, 60.0), None, rng, 1 / 60, practice=practice
    )


def test_every_parameter_says_what_it_is_its_unit_and_its_source():
    assert set(POPULATION) == set(PARAMETERS)
    for name, spec in POPULATION.items():
        assert spec.what and spec.source and isinstance(spec.unit, str), name


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.pop("reaction_s"), r"no \[reaction_s\] table"),
        (lambda d: d.update(extra={"distribution": "fixed", "value": 1}), r"\[extra\]: not a parameter"),
        (lambda d: d["reaction_s"].update(distribution="gamma"), r"'reaction_s.distribution': must be one of"),
        (lambda d: d["reaction_s"].update(median=-1.0), r"'reaction_s.median': must be a finite number > 0"),
        (lambda d: d["reaction_s"].pop("source"), r"'reaction_s.source': must be given as text"),
        (lambda d: d["hand_move_s"].update(low=0.5), r"'hand_move_s.high': uniform needs low < high"),
        (
            lambda d: d["reaction_s"].update(speed_loading=1.5),
            r"'reaction_s.speed_loading': must be a finite number >= 0 and <= 1",
        ),
    ],
)
def test_a_bad_population_table_names_the_file_and_parameter(change, message):
    data = read_toml(DEFAULT_POPULATION_PATH)
    change(data)
    with pytest.raises(FormatError, match=message):
        population_from_mapping(data, "people.toml")


def test_people_fast_at_one_thing_tend_to_be_fast_at_others():
    """The speed loadings make the times correlated across people, as the table says (0.6 x 0.4 for
    reaction and look interval); an unloaded parameter is not."""
    people = [draw_participant(f"P{i}", participant_rng(5, f"P{i}", 7), POPULATION) for i in range(3000)]
    reaction = np.log([p.reaction_s for p in people])
    look = np.log([p.decision_interval_s for p in people])
    weber = np.log([p.position_weber for p in people])
    expected = POPULATION["reaction_s"].speed_loading * POPULATION["decision_interval_s"].speed_loading
    assert np.corrcoef(reaction, look)[0, 1] == pytest.approx(expected, abs=0.05)
    assert abs(np.corrcoef(reaction, weber)[0, 1]) < 0.05
    assert np.median([p.reaction_s for p in people]) == pytest.approx(POPULATION["reaction_s"].args[0], rel=0.05)


def looking(p, end_effector, t=1.0):
    """One look of participant ``p`` at an object at (0.3, 0, 0) with the end effector (and ball) there."""
    obs = Observation(t, end_effector, end_effector, (0.0, 0.5, -0.5, 0.0), (0.3, 0.0, 0.0), False, 1)
    return p.events_until(t + 5.0, obs)


def test_the_stop_rule_grabs_when_the_gripper_looks_in_contact():
    touching = grab_point(LAYOUT, ARM, 0.3, 0.0)  # the end-effector sphere resting on the object's top
    events = looking(participant(), touching)
    assert any(isinstance(e, KeyDown) and e.key == "e" for e in events)


def test_no_grab_while_the_gripper_is_well_off_the_object():
    x, y, z = grab_point(LAYOUT, ARM, 0.3, 0.0)
    events = looking(participant(), (x - 0.1, y + 0.05, z))
    assert not any(isinstance(e, KeyDown) and e.key == "e" for e in events)


def test_after_a_failed_grab_they_press_closer_before_trying_again():
    p = participant()
    x, y, z = grab_point(LAYOUT, ARM, 0.3, 0.0)
    near = (x, y + 0.7 * 2 * p.p.position_floor_m * p._factor(), z)  # a small gap: looks in contact at first
    first = looking(p, near, t=1.0)
    assert any(isinstance(e, KeyDown) and e.key == "e" for e in first)
    tries = sum(any(isinstance(e, KeyDown) and e.key == "e" for e in looking(p, near, t=2.0 + i)) for i in range(20))
    assert tries < 20  # the same gap no longer always looks close enough: they go closer


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(*[st.floats(-1.2, 1.2)] * 3),
    st.floats(-0.05, 0.05),
    st.floats(-0.05, 0.05),
)
def test_each_joystick_joint_step_brings_the_gripper_nearer_the_goal(pitches, d_radial, d_height):
    """The joystick operator's view of the arm: turning a joint by the step they see for it brings the
    gripper nearer a goal a few centimetres off (a step is never away from the goal), and the joint they
    would choose closes at least as much of the gap as any other."""
    p = participant("joystick")
    pose = (0.0, *pitches)
    end = np.array(forward_tuple(ARM, pose))
    goal = end + (d_radial, d_height, 0.0)
    obs = Observation(1.0, tuple(end), tuple(end), pose, (0.3, 0.0, 0.0), False, 1)
    steps = p._joint_steps(obs, goal)
    before = float(np.linalg.norm(goal - end))
    for joint, (step, closes) in steps.items():
        turned = list(pose)
        turned[joint] += step
        after = float(np.linalg.norm(goal - np.array(forward_tuple(ARM, turned))))
        assert after <= before + 1e-9
        assert 0.0 <= closes <= before + 1e-9
    best = max(steps, key=lambda j: steps[j][1])
    assert all(steps[best][1] >= closes for _, closes in steps.values())


def test_the_joystick_operator_turns_the_base_the_way_its_limit_allows():
    """Carrying toward the bin (bearing -1.2 rad) with the base turned to 3.0 rad, the shorter way round
    crosses the base's limit at +pi: they turn the other way (an operator pushing into the limit, as one did
    before, held the object until the trial timed out)."""
    from armcli.events import JoyAxis

    p = participant("joystick")
    pose = (3.0, 1.0, -1.8, -0.8)
    end = forward_tuple(ARM, pose)
    events = []
    for k in range(40):  # looks over 8 s, the arm held still: what they would do from here
        t = 1.0 + 0.2 * k
        events += p.events_until(t, Observation(t, end, end, pose, None, True, 1) if p.wants_observation(t) else None)
    turns = [e.value for e in events if isinstance(e, JoyAxis) and e.axis == "x"]
    assert turns and turns[0] < 0


def test_depth_is_judged_by_ratio_so_a_misjudgement_never_turns_the_gap_round():
    """Right above the object there is no depth to misjudge (the gap in height is seen as height), so even a
    large misjudgement lets the operator see it below them; off to the side it scales the depth gap by the
    ratio exp(spread * (n + bias)): its median is the gap times exp(spread * bias), and however poor the
    judgement the object is never seen on the wrong side (beyond the position noise)."""
    p = participant()
    p.depth_bias = -3.0  # a strong underestimate of depth, three SDs
    spread = p.p.position_weber * p.p.depth_noise_factor * p._factor()
    goal = np.array(grab_point(LAYOUT, ARM, 0.3, 0.0))
    above = [p._perceived_offset(goal, goal + (0.0, 0.06, 0.0))[0] for _ in range(4000)]
    assert abs(np.mean(above)) < 0.002  # noise only: about 0 on average
    beside = [p._perceived_offset(goal, goal + (-0.1, 0.06, 0.0))[0] for _ in range(4000)]
    assert np.median(beside) == pytest.approx(0.1 * math.exp(spread * p.depth_bias), abs=0.003)
    # A depth judgement far poorer than the table allows (a log-SD of the ratio near 0.65, the table's median
    # is about 0.15 before the novice's slowdown), with little noise across: the object half a metre ahead is
    # never seen behind.
    poor = participant(position_weber=1e-4, depth_noise_factor=5e3)
    poor.depth_bias = -1.0
    far = [poor._perceived_offset(goal, goal + (-0.5, 0.06, 0.0))[0] for _ in range(2000)]
    assert min(far) > 0.0


def test_seeing_the_target_passed_in_depth_brings_a_fresh_judgement():
    """The trial's depth misjudgement is kept while the judged depth gap keeps its sign, and drawn afresh when
    it changes sign (the ball seen to pass the object)."""
    p = participant()
    x, y, z = grab_point(LAYOUT, ARM, 0.5, 0.0)

    def obs(ball_x):  # the ball (and the end effector with it) at ball_x, level with the object's grab point
        return Observation(1.0, (ball_x, y, z), (ball_x, y, z), (0.0, 0.5, -0.5, 0.0), (0.5, 0.0, 0.0), False, 1)

    p._new_trial(obs(x - 0.2))
    kept = p.depth_bias
    for _ in range(5):
        p._perceived_error(obs(x - 0.2), (x - 0.2, y, z))  # well short of it: the gap stays positive
    assert p.depth_bias == kept
    p._perceived_error(obs(x + 0.2), (x + 0.2, y, z))  # well past it
    assert p.depth_bias != kept


def test_practice_carries_across_sessions_in_general_and_per_interface():
    fresh, third = participant(practice=(0, 0)), participant(practice=(30, 0))
    again = participant(practice=(30, 15))
    for p in (fresh, third, again):
        p.trial = 1
    assert fresh._factor() > third._factor() > again._factor() > 1.0
    # the general part is shared: a participant who did other interfaces first starts faster
    share = third.p.interface_share
    gain_general = fresh._factor() - third._factor()
    assert gain_general == pytest.approx(
        third.p.novice_slowdown * (1 - share) * (1 - 31**-third.p.practice_exponent), rel=1e-9
    )


def test_an_interface_run_third_is_faster_than_run_first():
    """Transfer in whole sessions: the same participant, seed and interface, after 30 trials of other
    interfaces, takes less time (the order effect the Latin square balances)."""

    def median_time(practice):
        config = SessionConfig("keyboard", TaskRules(1, 8, 60.0), "P03", 11, practice=practice)
        result = run_session(ARM, LAYOUT, config, population=POPULATION)
        return float(np.median([r.task_time_s for r in result.trials if r.success]))

    assert median_time((30, 0)) < median_time((0, 0))


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["keyboard", "joystick", "depth"])
def test_practice_makes_every_interface_faster(interface):
    """The same 12 participants and seeds, as novices and after 300 trials (all with this interface): every
    interface's task 1 times are shorter once practised. A novice also looks less often (the look interval
    is one of the times practice shortens); when it was not, a practised joystick operator, acting sooner on
    each look, switched joints more often and was no faster (9.31 s against 8.98 s)."""

    def geometric_mean_time(practice):
        logs = []
        for i in range(12):
            config = SessionConfig(interface, TaskRules(1, 6, 60.0), f"S{i:02d}", 7, practice=practice)
            result = run_session(ARM, LAYOUT, config, population=POPULATION)
            logs += [math.log(r.task_time_s) for r in result.trials if r.success]
        return math.exp(float(np.mean(logs)))

    assert geometric_mean_time((300, 300)) < 0.95 * geometric_mean_time((0, 0))


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["keyboard", "joystick"])
def test_task_time_grows_with_the_distance_to_the_object(interface):
    """Fitts-like growth: task 1 times regressed on the index of difficulty log2(D / W + 1) have a positive
    slope. D: the end effector's travel from its start to the object (keyboard), or, for the joystick, which
    moves joints, the joints' travel at full deflection from home to the pose that reaches the object (s);
    W: the object's diameter (for the joystick, D is used alone: a travel time has no width)."""
    from armcli.interfaces import SETTINGS
    from armcli.kinematics import solve

    controller = ArmController(ARM, "ik", 1 / 60)
    controller.reset()
    home, home_pose = controller.end_effector, controller.pose  # every trial starts from the home pose
    stick = SETTINGS["joystick"]()
    rates = (stick.yaw_rate_rad_s,) + (stick.joint_rate_rad_s,) * 3

    def difficulty(x, z):
        target = grab_point(LAYOUT, ARM, x, z)
        if interface == "keyboard":
            return math.log2(math.dist(home, target) / (2 * LAYOUT.obj.radius_m) + 1)
        pose = solve(ARM, target).angles_rad
        return math.log2(sum(abs(a - q) / r for a, q, r in zip(pose, home_pose, rates)) + 1)

    ids, times = [], []
    for seed in range(4):
        config = SessionConfig(interface, TaskRules(1, 15, 60.0), f"P{seed:02d}", seed, practice=(90, 45))
        result = run_session(ARM, LAYOUT, config, population=POPULATION)
        for r in result.trials:
            if r.success:
                ids.append(difficulty(r.object_x_m, r.object_z_m))
                times.append(r.task_time_s)
    slope = np.polyfit(ids, times, 1)[0]
    assert slope > 0
    if interface == "joystick":  # it turns the joint that closes most of the gap, so the travel sets the time
        assert np.corrcoef(ids, times)[0, 1] > 0.5  # 0.71; steering every joint toward an IK pose gave 0.11


def test_the_docs_document_every_parameter():
    from helpers import ROOT

    readme = (ROOT / "docs" / "simulate.md").read_text()
    for name, spec in POPULATION.items():
        assert f"| `{name}` |" in readme, name
        source = readme.split(f"| `{name}` |")[1].splitlines()[0].split(" | ")[-1]
        marked = {"assumption": "**assumption**", "unverified": "**unverified**", "secondary": "secondary:"}
        marked["derived"] = "derived:"
        assert source.startswith(marked.get(spec.confidence, "")), (name, spec.confidence, source)
        assert spec.confidence != "primary" or not source.startswith(tuple(marked.values())), name


def test_the_table_writes_and_reads_back_the_same(tmp_path):
    from armcli.formats.population import population_to_toml

    path = tmp_path / "people.toml"
    path.write_text(population_to_toml(POPULATION))
    assert load_population(path) == POPULATION


def test_a_study_can_name_its_own_population_table(tmp_path):
    """study.toml ``population = "file"``: its participants are drawn from that table (checked on load)."""
    from armcli.formats.population import population_to_toml
    from armcli.study.spec import load_study, participant_params

    slow = {**POPULATION, "reaction_s": dataclasses.replace(POPULATION["reaction_s"], args=(2.0, 0.0))}
    (tmp_path / "people.toml").write_text(population_to_toml(slow))
    study = 'format_version = 1\nname = "s"\npopulation = "people.toml"\ninterfaces = ["keyboard"]\ntasks = [1]\n'
    (tmp_path / "study.toml").write_text(study + "trials = 2\n\n[participants]\ncount = 1\n")
    assert participant_params(load_study(tmp_path), "P01").reaction_s == 2.0
    (tmp_path / "people.toml").write_text("format_version = 1\n")
    with pytest.raises(FormatError, match="people.toml: no \\[reaction_s\\] table"):
        load_study(tmp_path)


def test_the_joystick_pace_is_the_crossover_rule_of_the_persons_own_delay(tmp_path):
    """stick_time_s is derived: (reaction + half a look interval) / (pi/2 - 45 degrees) for every drawn
    participant, so it follows their speed; a study's override of the reaction moves it too, an override of
    stick_time_s itself stands. The table refuses the rule for another parameter, or a margin outside 0-90."""
    from armcli.sim.participants.population import crossover_time_s
    from armcli.study.spec import load_study, participant_params

    for i in range(50):
        p = draw_participant(f"P{i:02d}", participant_rng(3, f"P{i:02d}", 7), POPULATION)
        assert p.stick_time_s == pytest.approx((p.reaction_s + p.decision_interval_s / 2) / (math.pi / 4))
    assert crossover_time_s(0.28, 0.17, 45.0) == pytest.approx(0.4647, abs=1e-4)
    study = 'format_version = 1\nname = "s"\ninterfaces = ["joystick"]\ntasks = [1]\ntrials = 2\n\n'
    (tmp_path / "study.toml").write_text(
        study + "[participants]\ncount = 1\n\n[participants.population]\nreaction_s = 0.5\n"
    )
    moved = participant_params(load_study(tmp_path), "P01")
    assert moved.stick_time_s == pytest.approx(crossover_time_s(0.5, moved.decision_interval_s, 45.0))
    (tmp_path / "study.toml").write_text(
        study + "[participants]\ncount = 1\n\n[participants.population]\nreaction_s = 0.5\nstick_time_s = 0.9\n"
    )
    assert participant_params(load_study(tmp_path), "P01").stick_time_s == 0.9
    table = read_toml(DEFAULT_POPULATION_PATH)
    wrong = {**table, "keystroke_s": {**table["keystroke_s"], "distribution": "crossover", "phase_margin_deg": 45}}
    wrong["keystroke_s"].pop("median"), wrong["keystroke_s"].pop("sigma")
    with pytest.raises(FormatError, match="crossover derives stick_time_s only"):
        population_from_mapping(wrong, "people.toml")
    flat = {**table, "stick_time_s": {**table["stick_time_s"], "phase_margin_deg": 90}}
    with pytest.raises(FormatError, match="phase_margin_deg"):
        population_from_mapping(flat, "people.toml")


def test_each_source_says_how_its_number_is_known():
    """The table's sources are read as primary, secondary, derived, an assumption or unverified; the two
    assumptions the sources note names are marked so, and nothing is verified that is an assumption."""
    confidence = {name: spec.confidence for name, spec in POPULATION.items()}
    assert confidence["max_keys"] == confidence["interface_share"] == "assumption"
    assert confidence["stick_time_s"] == confidence["position_floor_m"] == "derived"
    assert confidence["practice_exponent"] == confidence["novice_slowdown"] == "secondary"
    assert confidence["reaction_s"] == "primary"
    assert all(spec.verified == (spec.confidence not in ("assumption", "unverified")) for spec in POPULATION.values())
    assert dataclasses.replace(POPULATION["reaction_s"], source="ASSUMPTION: a guess").confidence == "assumption"


def _study_with(tmp_path, overrides: str, count: int = 1):
    from armcli.study.spec import load_study

    study = 'format_version = 1\nname = "s"\ninterfaces = ["keyboard", "depth"]\ntasks = [1]\ntrials = 2\n\n'
    text = (
        study
        + f"[participants]\ncount = {count}\n"
        + (f"\n[participants.population]\n{overrides}\n" if overrides else "")
    )
    (tmp_path / "study.toml").write_text(text)
    return load_study(tmp_path)


def test_an_override_is_a_change_of_the_table_and_keeps_the_speed_correlation(tmp_path):
    """Overriding a parameter with the table's own distribution changes no one; a wider distribution keeps its
    correlation with the person's general speed (0.30 before, 0.02 when overrides were drawn apart); every
    parameter can be overridden, the choices with one of their values."""
    from armcli.study.spec import participant_params

    def people(overrides: str) -> list:
        spec = _study_with(tmp_path, overrides, count=300)
        return [participant_params(spec, p) for p in spec.participants]

    plain = people("")
    assert people("reaction_s = { lognormal = [0.28, 0.23] }") == plain
    wide = people("reaction_s = { lognormal = [0.28, 0.4] }")
    keystroke = np.log([p.keystroke_s for p in wide])

    def correlation(group) -> float:
        return float(np.corrcoef(np.log([p.reaction_s for p in group]), keystroke)[0, 1])

    assert correlation(wide) == pytest.approx(correlation(plain), abs=0.02) and correlation(wide) > 0.2
    # The check can fail: a reaction time with no loading on the general speed is not correlated.
    loose = {**POPULATION, "reaction_s": dataclasses.replace(POPULATION["reaction_s"], speed_loading=0.0)}
    unloaded = [draw_participant(p.participant, participant_rng(0, p.participant, 7), loose) for p in plain]
    assert abs(correlation(unloaded)) < 0.15
    fixed = people('max_keys = 2\ngrip_mode = "gesture"\nhand_jitter_m = 0.002')
    assert {(p.max_keys, p.grip_mode, p.hand_jitter_m) for p in fixed} == {(2, "gesture", 0.002)}
    assert [p.reaction_s for p in fixed] == [p.reaction_s for p in plain]  # the others as they were


@pytest.mark.parametrize(
    "override, message",
    [
        ("max_keys = 3", "max_keys': must be one of 1, 2"),
        ("max_keys = 1.5", "max_keys': must be one of 1, 2"),
        ('grip_mode = "shout"', "grip_mode': must be one of speech, gesture"),
        ("grip_mode = 1", "grip_mode': must be one of speech, gesture"),
    ],
)
def test_a_choice_override_must_be_one_of_its_values(tmp_path, override, message):
    from armcli.errors import ArmcliError

    with pytest.raises(ArmcliError, match=message):
        _study_with(tmp_path, override)
