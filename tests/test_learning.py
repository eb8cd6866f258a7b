"""Learning from trials (biobiped_planning.learning, biobiped_bringup.learning, ``biobiped learn``)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from biobiped_planning.learning import pd_effort, update

CYCLES = 2


@pytest.fixture(scope="module")
def planning():
    from biobiped_bringup.configs import planning_config

    return planning_config(None, [], 2.0, CYCLES)


@pytest.fixture(scope="module")
def trial(config, planning, tmp_path_factory):
    """An in-process open loop and one model-based trial of the paper route, both recorded as bags."""
    from biobiped_bringup.configs import controller_config
    from biobiped_bringup.pipeline import InProcess, make_plan

    bags = tmp_path_factory.mktemp("learning")
    controllers = {"open_loop": controller_config(None, "pd", []),
                   "model_based": controller_config(None, "feedforward_pd", [])}
    runner = InProcess(config, config.ideal(), planning, 2.0, CYCLES, bags=bags, controllers=controllers)
    runner.run("open_loop", None)
    plan = make_plan(runner.truth("open_loop"), config.ideal(), planning, "paper")
    runner.run("trial", plan)
    return runner, plan, bags


def test_a_motor_on_its_plan_leaves_the_plan_as_it_is(config, planning, trial):
    _, plan, _ = trial
    same = update(plan, plan.position, plan.velocity, config, planning.learning)
    assert np.array_equal(same.torque, plan.torque)
    assert np.array_equal(same.position, plan.position) and np.array_equal(same.velocity, plan.velocity)


def test_the_feedforward_takes_up_the_pds_effort(config, planning, trial):
    """A motor lagging its plan by a slow, known error d(t) (within Q's band): the next plan's u_ff is
    the old one plus gamma (kp d + kd d_dot), the PD's voltage (the motor model's inverse: tau_m,d
    grows by n_g k_t / R_a of it), wherever the supply does not clip it; theta_d is unchanged."""
    _, plan, _ = trial
    t = plan.time
    d = np.radians(0.5) * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(6)
    d_dot = np.radians(0.5) * 2 * np.pi * np.cos(2 * np.pi * 1.0 * t)[:, None] * np.ones(6)
    learning = dataclasses.replace(planning.learning, gain=0.5)
    learned = update(plan, plan.position - d, plan.velocity - d_dot, config, learning)
    kp, kd = config.gains.per_motor()
    expected = 0.5 * (kp * d + kd * d_dot)
    supply = config.motor.supply_voltage
    inside = (np.abs(plan.feedforward_voltage) < supply - 5) & (np.abs(learned.feedforward_voltage) < supply - 1e-9)
    middle = slice(200, t.size - 200)          # away from the zero-phase filter's ends
    step = (learned.feedforward_voltage - plan.feedforward_voltage)[middle]
    assert np.abs(step - expected[middle])[inside[middle]].max() < 0.01 * np.abs(expected).max()
    assert np.array_equal(learned.position, plan.position)
    assert np.allclose(pd_effort(plan, plan.position - d, plan.velocity - d_dot, config), expected / 0.5)


def strip_ground_truth(source, target):
    """A copy of a bag without the simulator's ground-truth topics (a robot's bag)."""
    from biobiped_data.bag_writer import BagWriter
    from biobiped_data.bags import bag_info, read_raw
    from biobiped_data.runs import TRUTH_TOPICS

    topics = {t.topic: t.type for t in bag_info(source).topics if t.topic not in TRUTH_TOPICS}
    writer = BagWriter(target, topics)
    try:
        for topic, _, stamp, data in read_raw(source, list(topics)):
            writer.write(topic, stamp, data)
    finally:
        writer.close()
    return target


def test_a_trial_without_the_ground_truth_gives_the_same_update_bit_for_bit(config, planning, trial, tmp_path):
    from biobiped_data.runs import load_run

    runner, plan, bags = trial
    duration = runner.duration
    with_truth = load_run(bags / "trial", duration)
    robot_bag = load_run(strip_ground_truth(bags / "trial", tmp_path / "trial_measured"), duration)
    assert with_truth.source == "ground_truth" and robot_bag.source == "measured"
    a = update(plan, with_truth.measured_theta, with_truth.measured_theta_dot, config, planning.learning)
    b = update(plan, robot_bag.measured_theta, robot_bag.measured_theta_dot, config, planning.learning)
    assert np.array_equal(a.torque, b.torque) and np.array_equal(a.feedforward_voltage, b.feedforward_voltage)
    assert not np.array_equal(a.torque, plan.torque)          # it learned something


def test_the_update_refuses_a_trial_with_non_finite_angles(config, planning, trial):
    _, plan, _ = trial
    theta = plan.position.copy()
    theta[100, 1] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        update(plan, theta, plan.velocity, config, planning.learning)


@pytest.mark.parametrize("frequency", [2.0, 1.3], ids=["the hop's 2 Hz", "another motion, 1.3 Hz"])
def test_learning_makes_the_motors_follow_a_hung_robots_plan(config, frequency):
    """The robot hung by its trunk (no contact: nothing chaotic), a plan of its own recorded motion
    (a replay, labelled so: it tests the law, not a route), the robot's losses unknown to the
    model: two learned trials bring the motors at least twice as close to theta_d — at the hop's
    frequency and at another (nothing tuned to 2 Hz)."""
    from biobiped_bringup.configs import controller_config, planning_config
    from biobiped_bringup.learning import learn
    from biobiped_bringup.pipeline import InProcess

    planning = planning_config(None, [], frequency, CYCLES)
    hung = config.replace(**{"simulation.base": "fixed"})
    controllers = {"open_loop": controller_config(None, "pd", []),
                   "model_based": controller_config(None, "feedforward_pd", [])}
    runner = InProcess(hung, hung.ideal(), planning, frequency, CYCLES, controllers=controllers)
    result = learn(runner, hung.ideal(), planning, frequency, "replay", trials=3)
    first, last = result.trials[0].sigma_theta_deg, result.trials[-1].sigma_theta_deg
    assert all(last[j] < 0.5 * first[j] for j in ("hip", "knee", "ankle")), (first, last)


def test_biobiped_learn_writes_its_figures_plot_and_a_bag_per_trial(tmp_path, capsys):
    from biobiped_bringup.cli import main

    out = tmp_path / "learn"
    assert main(["learn", "--cycles", "2", "--trials", "2", "--out", str(out)]) == 0
    figures = json.loads((out / "learning.json").read_text())
    assert [t["name"] for t in figures["trials"]] == ["model_based_trial1", "model_based_trial2"]
    assert figures["best_trial"] in (1, 2) and figures["reference"] == "paper"
    for name in ("open_loop", "model_based_trial1", "model_based_trial2"):
        assert (out / "bags" / name / "metadata.yaml").exists(), name
    assert (out / "learning.png").stat().st_size > 10_000
    assert "trial 2/2" in capsys.readouterr().out


def test_biobiped_learn_refuses_zero_trials(tmp_path, capsys):
    from biobiped_bringup.cli import main

    assert main(["learn", "--trials", "0", "--out", str(tmp_path / "x")]) == 2
    assert "trials must be at least 1" in capsys.readouterr().err


def test_biobiped_learn_identifies_first_and_plans_with_it(tmp_path, capsys):
    from biobiped_bringup.cli import main

    out = tmp_path / "learn"
    assert main(["learn", "--identify", "--cycles", "2", "--trials", "1", "--out", str(out)]) == 0
    figures = json.loads((out / "learning.json").read_text())
    found, truth = figures["identification"]["identified"], figures["identification"]["robot_truth"]
    assert found["cable_wrap_friction"] == pytest.approx(truth["cable_wrap_friction"], rel=0.10)
    assert (out / "bags" / "identification" / "metadata.yaml").exists()
    assert "identified: guide friction" in capsys.readouterr().out


@pytest.mark.process
@pytest.mark.slow
def test_learning_over_ros_gives_the_in_process_trials(tmp_path):
    """``biobiped learn --ros``: every run as sim, planner and controller processes (lockstep, a
    recorder's bag), the same learning on what they recorded — the same trials, figure for figure,
    as in process."""
    import subprocess
    import sys

    figures = {}
    for mode in ("ros", "in_process"):
        argv = [sys.executable, "-m", "biobiped_bringup.cli", "learn", "--cycles", "2", "--trials", "2",
                "--out", str(tmp_path / mode)] + (["--ros"] if mode == "ros" else [])
        done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        figures[mode] = json.loads((tmp_path / mode / "learning.json").read_text())
        for name in ("open_loop", "model_based_trial1", "model_based_trial2"):
            assert (tmp_path / mode / "bags" / name / "metadata.yaml").exists(), (mode, name)
    for ros, local in zip(figures["ros"]["trials"], figures["in_process"]["trials"], strict=True):
        for key in ("sigma_q_deg", "sigma_theta_deg", "energy_ratio", "duty_factor", "hop_height_m"):
            assert ros[key] == local[key], (ros["name"], key)
