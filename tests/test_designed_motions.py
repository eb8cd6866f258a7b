"""Designed motions the robot can do (biobiped_planning.designed, .remedies; biobiped_design.execute):
the leg's inverse kinematics, how far a reference makes the feet slide, its contact-consistent
version, what would make an infeasible plan feasible, and a designed squat on the robot."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from biobiped_bringup.cli import main
from biobiped_model.geometry import LegGeometry
from biobiped_planning import designed, remedies
from biobiped_planning.config import PlanningConfig
from biobiped_planning.reference import InvalidReferenceError, keyframes

FLEX, MID = [26.0, -63.0, 13.0], [18.0, -40.0, -2.0]


@pytest.fixture(scope="module")
def geometry(config):
    return LegGeometry.from_config(config)


@pytest.fixture(scope="module")
def squat(config):
    """The README's squat (config/references/squat.yaml), one 2 s period, and its Step 1."""
    reference = keyframes([0.0, 1.0, 2.0], [FLEX, MID, FLEX], config.simulation.control_period, periodic=True)
    rigid, plan, report = remedies.plan_with_slides(reference, config, PlanningConfig())
    return reference, rigid, plan, report


def test_the_legs_inverse_kinematics_puts_the_point_where_asked(geometry):
    rng = np.random.default_rng(3)
    q = np.radians(np.column_stack([rng.uniform(0, 40, 50), rng.uniform(-100, -10, 50), rng.uniform(-30, 30, 50)]))
    points = geometry.contact_points(q)
    for k, name in enumerate(designed.POINTS):
        back = designed.solve_leg(geometry, name, points[:, k, 0], points[:, k, 1], q.sum(axis=1))
        np.testing.assert_allclose(back, q, atol=1e-12)
    with pytest.raises(InvalidReferenceError, match=r"at t = 0\.000 s is out of the leg.s reach"):
        designed.solve_leg(geometry, "toe", np.array([0.0]), np.array([-0.9]), np.array([-0.4]), "test", np.zeros(1))


def test_the_squat_slides_its_feet_as_far_as_its_kinematics_move_them(squat, geometry):
    reference, rigid, _, report = squat
    slides = designed.sliding(rigid, geometry, reference.period)
    toe = designed.point_positions(geometry, reference.position)[:, 0, 1, 0]
    there_and_back = 2 * np.ptp(toe)                 # the toe's horizontal travel per squat, from the angles alone
    assert there_and_back > 0.04
    for slide in slides:
        # slipping nearly all the way: it sticks only around the turnarounds, where the foot stops
        assert 0.85 * there_and_back < slide.per_period <= there_and_back + 1e-9
    assert {v.name for v in report.spans if v.kind == "slide"} == {"left_foot", "right_foot"}
    text = report.text()
    assert "left_foot: " in text and f"({1e3 * slides[0].per_period:.1f} mm per period)" in text
    assert "the foot slides on the ground" in text


def test_holding_the_feet_keeps_height_and_pitch_and_makes_the_squat_feasible(squat, geometry, config):
    reference, rigid, _, _ = squat
    assert designed.stance_points(rigid) == ["toe", "toe"]          # the robot stands on its forefeet
    held = designed.hold_feet(reference, rigid, geometry)
    before = designed.point_positions(geometry, reference.position)
    after = designed.point_positions(geometry, held.position)
    start = np.broadcast_to(before[0, :, 1, 0], (after.shape[0], 2))
    np.testing.assert_allclose(after[:, :, 1, 0], start, atol=1e-9)                  # the toes stay put ...
    np.testing.assert_allclose(after[:, :, 1, 1], before[:, :, 1, 1], atol=1e-9)     # ... at the reference's height
    np.testing.assert_allclose(held.position[:, :3].sum(axis=1), reference.position[:, :3].sum(axis=1), atol=1e-9)
    assert held.period == reference.period and held.smooth is not None
    rigid2, plan, report = remedies.plan_with_slides(held, config, PlanningConfig())
    assert not (rigid2.extra["contact"] == 1).any()                 # nothing slips
    assert report.feasible, report.text()
    assert np.abs(plan.feedforward_current).max() < config.drive.current_limit


def test_the_remedy_for_sliding_is_the_consistent_version_planned_again(squat, config):
    reference, rigid, _, report = squat
    assert not report.feasible
    found = remedies.remedies(reference, report, config, PlanningConfig(), rigid)
    assert found[0].cause == "slide" and found[0].feasible and "hold the stance feet" in found[0].change
    assert found[0].report.feasible and found[0].plan.time.size == reference.time.size


def test_a_stiffer_antagonist_or_a_slower_motion_is_tried_and_judged(config):
    # a fast squat with its feet held: what remains is the actuation's (push, supply, current limit)
    reference = keyframes([0.0, 0.15, 0.3], [FLEX, MID, FLEX], config.simulation.control_period, periodic=True)
    rigid, _, _ = remedies.plan_with_slides(reference, config, PlanningConfig())
    held = designed.hold_feet(reference, rigid, LegGeometry.from_config(config))
    _, _, report = remedies.plan_with_slides(held, config, PlanningConfig())
    kinds = {v.kind for v in report.spans}
    assert kinds and "slide" not in kinds
    found = remedies.remedies(held, report, config, PlanningConfig())
    changes = [r.change for r in found]
    if kinds & {"voltage", "current"}:
        slower = next(r for r in found if "slower" in r.change)
        assert slower.reference.period == pytest.approx(0.3 * remedies.SLOWER)
    if "push" in kinds:
        assert any("PL" in c or "BF" in c or "GAS" in c or "TA" in c for c in changes), changes
    for r in found:                                  # every verdict is a plan made with the change
        assert r.feasible == r.report.feasible and r.plan is not None


def test_a_designed_stance_motion_holds_the_feet_and_rises_as_asked(config, geometry):
    ref = designed.stance_motion(config, [0.0, 1.0, 2.0], [0.0, 0.05, 0.0], "q_flex", periodic=True, repeat=1)
    points = designed.point_positions(geometry, ref.position)
    start = designed.point_positions(geometry, np.tile(np.radians(FLEX), 2)[None])[0]
    where = np.broadcast_to(start[:, 1, 0], (points.shape[0], 2))
    np.testing.assert_allclose(points[:, :, 1, 0], where, atol=1e-9)                 # toes where they stand
    rise = start[0, 1, 1] - points[:, 0, 1, 1]                                        # the toe below the hip: less
    np.testing.assert_allclose(rise.max(), 0.05, atol=1e-6)
    assert rise[0] == pytest.approx(0.0, abs=1e-9) and rise[1000] == pytest.approx(0.05, abs=1e-9)
    np.testing.assert_allclose(ref.position[0], np.radians(FLEX * 2), atol=1e-9)    # it starts in q_flex
    with pytest.raises(InvalidReferenceError, match="out of the leg's reach"):
        designed.stance_motion(config, [0.0, 1.0, 2.0], [0.0, 0.3, 0.0])


@pytest.mark.parametrize("text, pattern", [
    ("designed:\n  stance: {times: [0, 1, 2]}\n", "missing 'rise_m'"),
    ("designed:\n  stance: {times: [0, 1, 2], rise_m: [0, 0.05, 0], speed: 3}\n", "unknown key 'speed'"),
    ("designed:\n  walk: {}\n", "one of stance, hop"),
    ("designed:\n  hop: {height_m: 0.1, frequency_hz: 2}\n", "missing .duty."),
    ("designed:\n  stance: {times: [0, 1, 2], rise_m: [0, 0.05, 0.01]}\n", "must end as it starts"),
])
def test_a_bad_designed_motion_is_named(tmp_path, config, text, pattern):
    path = tmp_path / "motion.yaml"
    path.write_text(text)
    with pytest.raises(InvalidReferenceError, match=pattern):
        designed.from_designed_file(path, config, 0.0)


@pytest.mark.slow
def test_biobiped_plan_says_what_to_change_and_writes_the_consistent_plan(tmp_path, capsys):
    reference = tmp_path / "squat.yaml"
    reference.write_text("keyframes:\n  periodic: true\n  times: [0.0, 1.0, 2.0]\n"
                         "  postures_deg: [[26, -63, 13], [18, -40, -2], [26, -63, 13]]\n")
    assert main(["plan", str(reference), "--out", str(tmp_path / "plan")]) == 0
    text = capsys.readouterr().out
    assert "mm per period" in text and "the foot slides on the ground" in text
    assert "hold the stance feet" in text and "FEASIBLE" in text
    assert (tmp_path / "plan" / "consistent" / "plan.npz").stat().st_size > 0
    assert main(["plan", str(reference), "--hold-feet", "--out", str(tmp_path / "held")]) == 0
    assert "feasible: over its" in capsys.readouterr().out


@pytest.mark.slow
def test_the_readmes_squat_made_consistent_runs_on_the_robot_on_its_reference(tmp_path):
    # the README's worked example: config/references/squat.yaml (3 squats), the feet held, under the default conditions
    from biobiped_design.execute import execute

    squat = pathlib.Path(__file__).resolve().parents[1] / "config" / "references" / "squat.yaml"
    result = execute(str(squat), tmp_path / "out", hold_feet=True)
    assert result["feasible"], result["feasibility"]
    assert max(result["plan_requirements"][f"{j}_current_peak_A"] for j in ("hip", "knee", "ankle")) < 15.0
    trial = result["trials"][0]
    assert max(trial["joint_rms_deg"].values()) < 1.0, trial["joint_rms_deg"]
    for foot in trial["feet"] + trial["feet_whole_run"]:    # after the first squat, and from the start
        assert foot["point"] == "toe" and foot["stances"] == 1 and foot["excursion_max_m"] < 1e-3, foot


@pytest.mark.slow
def test_the_designed_squat_runs_on_the_robot_on_its_reference(tmp_path, capsys):
    reference = tmp_path / "squat.yaml"
    reference.write_text("designed:\n  stance: {posture: q_flex, times: [0.0, 1.0, 2.0], rise_m: [0.0, 0.06, 0.0],"
                         " repeat: 2}\n")
    from biobiped_design.execute import execute

    result = execute(str(reference), tmp_path / "out", trials=1)
    trial = result["trials"][0]
    assert result["feasible"]
    assert max(trial["joint_rms_deg"].values()) < 1.0, trial["joint_rms_deg"]
    for foot in trial["feet"]:
        assert foot["point"] == "toe" and foot["excursion_max_m"] < 1e-3, foot
    assert trial["motors"]["left_knee_motor"]["current_peak_A"] < 15.0
    assert (tmp_path / "out" / "execution.png").stat().st_size > 0
    assert (tmp_path / "out" / "bags" / "trial1").is_dir()


# --- designed hops (biobiped_planning.hop_design) ---------------------------------------------------------------

def test_the_hop_is_designed_on_the_model_with_what_it_identified(config):
    from biobiped_planning.hop_design import design_model

    plain = design_model(config)
    assert plain.drive.limit_current == config.drive.limit_current and plain.unmodelled.gearbox_efficiency == 1.0
    assert plain.unmodelled.cable_guide_friction == 0.0 and plain.unmodelled.gearbox_backlash_deg == 0.0
    known = design_model(config.replace(**{"identified.cable_wrap_friction": 0.15, "identified.gearbox_backlash_deg": 1.0}))
    u = known.unmodelled
    assert u.cable_guide_friction * np.radians(u.cable_wrap_deg) == pytest.approx(0.15)   # the capstan's mu phi
    assert u.gearbox_backlash_deg == 1.0 and u.hip_friction == 0.0


def test_a_model_hop_is_its_runs_cycles_and_its_start_changes_only_the_start(config):
    from biobiped_planning.hop_design import hop_reference, model_hop

    hop = model_hop(config, 2.5, 1.0, 0.0, np.radians(145.9), cycles=6)
    assert hop.q.shape == (2401, 6) and hop.heights.size == 5 and hop.points.shape == (2401, 4)
    per = 400
    np.testing.assert_allclose(hop.heights, [np.ptp(hop.height[c * per:(c + 1) * per]) for c in range(1, 6)])
    assert 0.05 < hop.height_m < 0.4 and 0.1 < hop.duty < 0.6
    started = model_hop(config, 2.5, 1.0, 0.0, np.radians(145.9), cycles=6, start=(0.8,))
    np.testing.assert_array_equal(started.q[0], hop.q[0])            # both from standing ...
    assert not np.allclose(started.q[per], hop.q[per])               # ... a different first cycle
    reference = hop_reference(hop, "test hop")
    assert reference.torque is not None and reference.period == pytest.approx(0.4)
    np.testing.assert_array_equal(reference.extra["contact"], hop.points)


def test_a_launch_is_the_first_cycles_own_member(config):
    from biobiped_design.execute import design_record
    from biobiped_planning.hop_design import Launch, design_launch, launch_miss, model_hop

    phase, per = np.radians(145.9), 400
    hop = model_hop(config, 2.5, 1.0, 0.0, phase, cycles=5)
    same = model_hop(config, 2.5, 1.0, 0.0, phase, cycles=5, launch=Launch((1.0,) * 3, (0.0,) * 3, (0.0,) * 3))
    np.testing.assert_array_equal(same.q, hop.q)                       # the hop's own member as its launch
    other = model_hop(config, 2.5, 1.0, 0.0, phase, cycles=5, launch=Launch((1.2, 1.0, 0.9), (0.1, 0.0, -0.1),
                                                                           (0.0, 0.2, -0.2)))
    np.testing.assert_array_equal(other.q[0], hop.q[0])
    assert not np.allclose(other.q[per // 2], hop.q[per // 2])          # a different first cycle
    assert "launch scale (+1.200, +1.000, +0.900)" in other.text()
    record = json.loads(json.dumps(design_record(other)))                 # what execution.json keeps of it
    assert record["launch"]["lag_rad"] == [0.0, 0.2, -0.2] and record["phase_deg"] == pytest.approx(145.9)
    assert design_record(hop)["launch"] is None
    asked = (hop.height_m, hop.duty)
    kept = design_launch(config, hop, *asked, evaluations=3)           # three runs: the best of them and the hop
    assert launch_miss(kept, *asked) <= launch_miss(hop, *asked)
    assert (kept.launch is None) == (kept is hop)


def test_a_hop_beyond_the_model_is_refused_with_the_closest_and_the_bound(config):
    from biobiped_planning.hop_design import HopDesignError, design_hop

    with pytest.raises(HopDesignError, match=r"the closest: scale .* g / \(8 f\^2\) = 0\.196 m.*\(9 mm\).*needs more than any "
                       r"spring gives; the ground alone under the two toes is 16 kN/m.*on rigid legs the trunk would "
                       r"travel 0\.1\d\d m.*acts as \d+\.\d kN/m"):
        design_hop(config, 0.30, 2.5, 0.3, np.radians(145.9), starts=((1.0, 0.0),), evaluations=4)


def test_the_spring_hop_is_a_mass_bouncing_on_a_spring():
    from scipy.integrate import solve_ivp

    from biobiped_planning.hop_design import spring_for, spring_hop

    mass, k, f, g = 10.0, 16e3, 2.5, 9.81
    travel, duty = spring_hop(k, mass, f, g)
    flight = (1 - duty) / f
    top = g * flight**2 / 8                                      # the apex above touchdown (spring at rest: z = 0)

    def motion(t, y):
        return [y[1], -g + (k / mass) * max(0.0, -y[0])]

    run = solve_ivp(motion, (0.0, 1 / f), [top, 0.0], t_eval=np.linspace(0.0, 1 / f, 40001), max_step=1e-4,
                    rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(run.y[:, -1], [top, 0.0], atol=2e-4)          # period one: back at the apex
    assert np.ptp(run.y[0]) == pytest.approx(travel, rel=1e-3)
    assert np.mean(run.y[0] < 0.0) == pytest.approx(duty, abs=1e-3)
    assert spring_for(mass, f, g, travel=travel) == pytest.approx(k, rel=1e-6)
    assert spring_for(mass, f, g, duty=duty) == pytest.approx(k, rel=1e-6)
    assert spring_hop(1e9, mass, f, g)[0] == pytest.approx(g / (8 * f**2), rel=2e-3)   # rigid: all flight
    assert spring_hop(0.9 * mass * (2 * np.pi * f) ** 2, mass, f, g) is None             # too soft to hop at f
    assert spring_for(mass, f, g, travel=g / (8 * f**2)) == np.inf


def test_a_run_is_held_to_the_designed_hop_cycle_by_cycle():
    from biobiped_design.execute import hop_miss

    heights, duties = np.array([0.16, 0.15, 0.14]), np.array([0.30, 0.31, 0.32])
    assert hop_miss(heights, duties, (0.15, 0.31)) == pytest.approx(1.0)      # duty range 0.02, heights +-0.01
    assert hop_miss(heights + 0.03, duties, (0.15, 0.31)) == pytest.approx(2.0)
    assert hop_miss(heights, duties, (0.15, 0.35)) == pytest.approx(2.0)


@pytest.mark.slow
def test_the_design_finds_a_hop_the_model_can_do(config):
    from biobiped_planning.hop_design import DESIGN_SPREAD, DESIGN_TOLERANCE, design_hop, model_hop

    phase = np.radians(145.9)
    config = config.replace(**{"identified.cable_wrap_friction": 0.1528, "identified.gearbox_backlash_deg": 1.016})
    target = model_hop(config, 2.5, 0.7, 0.0, phase)           # a hop of the model, asked for from elsewhere
    assert target.spread[0] <= DESIGN_SPREAD[0] and target.spread[1] <= DESIGN_SPREAD[1]
    found = design_hop(config, target.height_m, 2.5, target.duty, phase)
    assert abs(found.height_m - target.height_m) <= DESIGN_TOLERANCE[0]
    assert abs(found.duty - target.duty) <= DESIGN_TOLERANCE[1]


@pytest.mark.slow
def test_the_launch_puts_the_models_hop_on_its_orbit_from_the_first_cycle_on(config):
    from biobiped_design.execute import HOP_TOLERANCE
    from biobiped_planning.hop_design import design_launch, launch_miss, model_hop

    config = config.replace(**{"identified.cable_wrap_friction": 0.1528, "identified.gearbox_backlash_deg": 1.016})
    hop = model_hop(config, 2.5, 1.0, 0.0, np.radians(145.9))    # period one once settled, not from standing
    asked = (hop.height_m, hop.duty)
    unlaunched = launch_miss(hop, *asked)
    assert unlaunched > 2.0
    launched = design_launch(config, hop, *asked, evaluations=45)   # here within 0.93 of its tolerance after 45
    assert launched.launch is not None and launch_miss(launched, *asked) < unlaunched / 2
    assert np.abs(launched.heights - asked[0]).max() <= HOP_TOLERANCE[0]        # within what the robot is held to
    assert np.abs(launched.duties - asked[1]).max() <= HOP_TOLERANCE[1]


@pytest.mark.slow
def test_a_designed_hop_hops_periodically_on_the_robot(tmp_path):
    # the README's 0.15 m hop at 2.5 Hz (config/references/), end to end as a user runs it: identified on the hung
    # robot, designed with its launch on the model, its start refined on the robot, judged by the rig's sensors
    from biobiped_design.execute import HOP_TOLERANCE, execute

    reference = pathlib.Path(__file__).resolve().parents[1] / "config" / "references" / "hop_0.15m_2.5Hz.yaml"
    result = execute(str(reference), tmp_path / "out", identify=True)
    assert result["design"]["launch"] is not None and 1 <= len(result["start_learning"]) <= 40
    trial = result["trials"][0]
    heights, duties = np.array(trial["hop_height_per_cycle_m"]), np.array(trial["duty_factor_per_cycle"])
    assert heights.size == 9                                                 # every cycle after the first
    assert np.abs(heights - 0.15).max() <= HOP_TOLERANCE[0], heights
    assert np.ptp(duties) <= HOP_TOLERANCE[1] and abs(duties.mean() - 0.32) <= HOP_TOLERANCE[1], duties
    assert trial["miss_of_tolerance"] <= 1.0
    planned = result["plan_requirements"]                                    # energy and what the motors must deliver
    assert planned["electrical_energy_J"] > 0 and trial["electrical_energy_J"] > 0
    assert all(planned[f"{joint}_{what}"] > 0 for joint in ("hip", "knee", "ankle")
               for what in ("torque_peak_Nm", "current_peak_A", "motor_speed_peak_rpm"))
    assert all(m["current_peak_A"] > 0 for m in trial["motors"].values()) and len(trial["motors"]) == 3


def test_the_hops_start_is_learnt_from_runs_of_the_robot_and_the_best_kept(config):
    from biobiped_bringup.configs import controller_config
    from biobiped_bringup.pipeline import InProcess
    from biobiped_design.execute import hop_cycles, hop_miss, learn_start
    from biobiped_planning.hop_design import hop_reference, model_hop

    hop = model_hop(config, 2.5, 1.0, 0.0, np.radians(145.9), cycles=4)
    reference = hop_reference(hop, "test hop")
    reference.extra["asked"] = (hop.height_m, hop.duty)
    runner = InProcess(config, config, PlanningConfig(), 2.5, 4,
                       controllers={"model_based": controller_config(None, "feedforward_pd", [])})
    best, log = learn_start(reference, config, PlanningConfig(), runner, trials=3)
    assert len(log) == 3 and best.extra["asked"] == reference.extra["asked"]
    assert log[1]["phase_deg"] == pytest.approx((np.degrees(hop.phase) + 60.0) % 360)   # the simplex's first step
    misses = [entry["miss"] for entry in log]
    heights, duties = np.array(log[0]["hop_height_per_cycle_m"]), np.array(log[0]["duty_factor_per_cycle"])
    assert heights.size == 3 and misses[0] == pytest.approx(hop_miss(heights, duties, reference.extra["asked"]))
    chosen = misses.index(min(misses))
    run_again = runner.samples(f"start{chosen + 1}")
    np.testing.assert_allclose(hop_cycles(run_again, 2.5)[0], log[chosen]["hop_height_per_cycle_m"])
