"""The study under its stated conditions (biobiped hop, in process, 10 cycles at 2 Hz as the paper):
the paper's conditions (the robot's unmodelled physics on, exact sensors), the robot's sensors,
and the ideal robot that is the model."""

from __future__ import annotations

import pytest

PAPER_SIGMA_Q = {"hip": 0.8252, "knee": 1.7741, "ankle": 3.0559}
PAPER_DUTY, PAPER_HOP = 0.2557, 0.26
# The previous calibration (before the robot had its unmodelled physics), and the study's figures
# there with plant = model: README of that stop (duty 0.271, hop 0.256 m, 1367.2 / 1366.9 J,
# sigma_q 0.095 / 0.195 / 0.235 deg).
PREVIOUS_POINT = ["robot.foot.sole_pitch_at_zero_deg=17.3", "robot.foot.length=0.143", "robot.foot.heel_distance=0.042",
                  "robot.trunk.mass=4.88", "structures.gl_ilio.stiffness=224.0", "planning.excitation.phase_deg=156.5",
                  "structures.vas.guide_point=[0.03, 0.15]", "robot.thigh.mass=2.01", "robot.shank.mass=0.275",
                  "robot.foot.mass=0.275", "structures.attachment_levers=[0.025, 0.0375, 0.05, 0.0625]"]


def study(tmp_path_factory, **kwargs):
    from biobiped_bringup.study import run_study

    return run_study(cycles=10, frequency=2.0, out=str(tmp_path_factory.mktemp("hop")), in_process=True, **kwargs)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return study(tmp_path_factory)


@pytest.fixture(scope="module")
def robot_sensors(tmp_path_factory):
    return study(tmp_path_factory, sensors="robot")


def test_paper_conditions_hop_like_the_paper_and_the_model_based_run_is_no_worse(paper):
    r = paper["runs"]
    assert paper["conditions"]["physics"] == "paper" and paper["conditions"]["sensors"] == "ideal"
    assert paper["conditions"]["metrics_from"] == "ground_truth"
    assert r["open_loop"]["duty_factor"] == pytest.approx(PAPER_DUTY, abs=0.03)
    assert r["open_loop"]["hop_height_m"] == pytest.approx(PAPER_HOP, abs=0.04)
    for joint, limit in PAPER_SIGMA_Q.items():
        assert paper["table2"]["sigma_q_deg"][joint] <= limit, paper["table2"]["sigma_q_deg"]
    assert r["model_based"]["electrical_energy_J"] <= r["open_loop"]["electrical_energy_J"]
    assert paper["robot_differs_from_model"] == {}, "the robot's own groups are in both; Step 1 ignores them"


def test_with_the_robots_sensors_sigma_q_within_twice_the_papers_and_energy_within_2_percent(robot_sensors):
    r = robot_sensors["runs"]
    assert robot_sensors["conditions"]["sensors"] == "robot"
    assert set(robot_sensors["robot_differs_from_model"]) >= {"sensors.joint_counts", "sensors.latency"}
    for joint, limit in PAPER_SIGMA_Q.items():
        assert robot_sensors["table2"]["sigma_q_deg"][joint] <= 2 * limit, robot_sensors["table2"]["sigma_q_deg"]
    assert r["model_based"]["electrical_energy_J"] <= 1.02 * r["open_loop"]["electrical_energy_J"]


def test_the_ideal_robot_at_the_previous_calibration_reproduces_the_previous_figures(tmp_path_factory):
    result = study(tmp_path_factory, overrides=PREVIOUS_POINT, ideal=True)
    r = result["runs"]
    assert result["conditions"]["physics"] == "ideal"
    for run in ("open_loop", "model_based"):
        assert r[run]["duty_factor"] == pytest.approx(0.271, abs=5e-4)
        assert r[run]["hop_height_m"] == pytest.approx(0.256, abs=5e-4)
    assert r["open_loop"]["electrical_energy_J"] == pytest.approx(1367.2, abs=0.05)
    assert r["model_based"]["electrical_energy_J"] == pytest.approx(1366.9, abs=0.05)
    for joint, value in {"hip": 0.095, "knee": 0.195, "ankle": 0.235}.items():
        assert result["table2"]["sigma_q_deg"][joint] == pytest.approx(value, abs=5e-4)


def test_the_report_names_its_conditions(robot_sensors):
    import pathlib

    report = pathlib.Path(robot_sensors["runs"]["open_loop"]["bag"]).parents[1] / "report.md"
    text = report.read_text()
    assert "**Conditions**: the robot's unmodelled physics on" in text and "the robot's encoders" in text
    assert "| `sensors.joint_counts` | 16384 | 0 |" in text
