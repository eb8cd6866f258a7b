"""The study under its stated conditions (biobiped hop, in process, 10 cycles at 2 Hz as the paper):
the paper's conditions (the robot's unmodelled physics on, exact sensors), the robot's sensors,
and the ideal robot that is the model.

The default study runs the three plan routes side by side; where a test holds a model-based run to
the paper's Table 2 it is the ``replay`` route's, a baseline that gives back the open loop's
measured motor angles (tests/test_routes.py): it checks that the closed loop, the driver's estimate
and Step 2 agree, not the method, whose figures the study prints as measured."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow

PAPER_SIGMA_Q = {"hip": 0.8252, "knee": 1.7741, "ankle": 3.0559}
PAPER_DUTY, PAPER_HOP = 0.2557, 0.26
# The previous calibration (before the robot had its unmodelled physics), and the study's figures
# there with plant = model: README of that stop (duty 0.271, hop 0.256 m, 1367.2 / 1366.9 J,
# sigma_q 0.095 / 0.195 / 0.235 deg; the model-based energy 1365.77 J since the record's end is planned at rest).
PREVIOUS_POINT = ["robot.foot.sole_pitch_at_zero_deg=17.3", "robot.foot.length=0.143", "robot.foot.heel_distance=0.042",
                  "robot.trunk.mass=4.88", "structures.gl_ilio.stiffness=224.0", "planning.excitation.phase_deg=156.5",
                  "structures.vas.guide_point=[0.03, 0.15]", "robot.thigh.mass=2.01", "robot.shank.mass=0.275",
                  "robot.foot.mass=0.275", "structures.attachment_levers=[0.025, 0.0375, 0.05, 0.0625]",
                  "structures.vas.lever_angle_deg=20.0"]


def study(tmp_path_factory, **kwargs):
    from biobiped_bringup.study import run_study

    return run_study(cycles=10, frequency=2.0, out=str(tmp_path_factory.mktemp("hop")), in_process=True, **kwargs)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return study(tmp_path_factory)


@pytest.fixture(scope="module")
def robot_sensors(tmp_path_factory):
    return study(tmp_path_factory, sensors="robot", reference="replay")


def test_paper_conditions_hop_like_the_paper_and_every_route_is_run(paper):
    r = paper["runs"]
    assert paper["conditions"]["robot"] == "hardware" and paper["conditions"]["sensors"] == "ideal"
    assert paper["conditions"]["metrics_from"] == "ground_truth"
    assert r["open_loop"]["duty_factor"] == pytest.approx(PAPER_DUTY, abs=0.03)
    assert r["open_loop"]["hop_height_m"] == pytest.approx(PAPER_HOP, abs=0.03)
    routes = paper["routes"]
    assert list(routes) == ["paper", "positions", "replay"] and paper["plan_from"]["reference"] == "paper"
    assert routes["paper"]["table2"] == paper["table2"] and routes["paper"]["bag"] == r["model_based"]["bag"]
    replay = routes["replay"]     # the baseline: replayed motor angles give the hop back
    assert replay["duty_factor"] == pytest.approx(r["open_loop"]["duty_factor"], abs=0.02)
    assert replay["hop_height_m"] == pytest.approx(r["open_loop"]["hop_height_m"], abs=0.02)
    assert replay["electrical_energy_J"] <= 1.01 * r["open_loop"]["electrical_energy_J"]
    assert paper["robot_differs_from_model"] == {}, "the robot's own groups are in both; Step 1 ignores them"
    # every bag's u and i (the drive's period means) integrate to its energy counters within 1 %
    for run in (r["open_loop"], *routes.values()):
        assert run["samples_energy_J"] == pytest.approx(run["electrical_energy_J"], rel=0.01), run["bag"]
    # what only the robot has is listed, each loss at its configured value
    only = paper["robot_only"]
    assert only["unmodelled.gearbox_efficiency"] == 0.7 and only["drive.current_limit"] == 15.0
    assert {"drive.inductance", "unmodelled.gearbox_backlash_deg", "unmodelled.cable_guide_friction"} <= set(only)


def test_with_the_robots_sensors_the_replay_is_within_twice_the_papers_sigma_and_2_percent(robot_sensors):
    r = robot_sensors["runs"]
    assert robot_sensors["conditions"]["sensors"] == "robot" and robot_sensors["plan_from"]["reference"] == "replay"
    assert set(robot_sensors["robot_only"]) >= {"sensors.joint_counts", "sensors.latency"}
    assert robot_sensors["robot_differs_from_model"] == {}, "sensors are the robot's own, not a parameter error"
    for joint, limit in PAPER_SIGMA_Q.items():
        assert robot_sensors["table2"]["sigma_q_deg"][joint] <= 2 * limit, robot_sensors["table2"]["sigma_q_deg"]
    assert r["model_based"]["electrical_energy_J"] <= 1.02 * r["open_loop"]["electrical_energy_J"]


def test_the_ideal_robot_at_the_previous_calibration_reproduces_the_previous_figures(tmp_path_factory):
    result = study(tmp_path_factory, overrides=PREVIOUS_POINT, ideal=True, reference="replay")
    r = result["runs"]
    assert result["conditions"]["robot"] == "ideal"
    for run in ("open_loop", "model_based"):
        assert r[run]["duty_factor"] == pytest.approx(0.271, abs=5e-4)
        assert r[run]["hop_height_m"] == pytest.approx(0.256, abs=5e-4)
    # The bands against the run's sensitivity to its last bits: the trunk's mass changed by 2e-12 and
    # 2e-11 (relative) moves the model-based energy by 5.4 and 12.7 mJ, sigma_q by <= 1e-5 deg, the
    # duty factors and heights not at all in 5 digits (pipeline.hop in process at those masses)
    assert r["open_loop"]["electrical_energy_J"] == pytest.approx(1367.2, abs=0.05)
    # 1366.9 J until the plan's last slack span came to rest instead of chasing the swinging leg
    # (steps._come_to_rest, 2026-12-25): the motors no longer wind in the record's last 50 ms;
    # sigma_q the same to four digits
    assert r["model_based"]["electrical_energy_J"] == pytest.approx(1365.77, abs=0.05)
    for joint, value in {"hip": 0.095, "knee": 0.195, "ankle": 0.235}.items():
        assert result["table2"]["sigma_q_deg"][joint] == pytest.approx(value, abs=5e-4)


def test_the_report_names_its_conditions(robot_sensors):
    import pathlib

    report = pathlib.Path(robot_sensors["runs"]["open_loop"]["bag"]).parents[1] / "report.md"
    text = report.read_text()
    assert "**Conditions**: the hardware robot: joint damping" in text and "the robot's encoders" in text
    assert "| `sensors.joint_counts` | 16384 |" in text and "| `unmodelled.gearbox_efficiency` | 0.7 |" in text
    assert "are the same" not in text
