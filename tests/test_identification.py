"""Identified losses: the inverse with the guide friction and the gearhead play (biobiped_model.actuation,
``identified``), and their identification from the hung robot's encoders (biobiped_planning.identification)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from biobiped_model import laws
from biobiped_model.actuation import Actuation


@pytest.mark.parametrize("sliding", [-0.3, -0.01, 0.0, 0.004, 0.2])
def test_the_spring_side_tension_inverts_the_capstan_law(sliding):
    spring = laws.spring_tension(np.array([0.0, 35.0, 120.0]), sliding, 0.157, 0.02)
    back = [laws.guide_tension(t, sliding, 0.157, 0.02) for t in spring]
    assert np.allclose(back, [0.0, 35.0, 120.0], rtol=1e-14, atol=0.0)


def test_without_identified_losses_the_inverse_is_the_papers(config):
    actuation = Actuation(config)
    q = np.radians([[20.0, -60.0, 10.0, 25.0, -70.0, 5.0]])
    tau = np.array([[5.0, -8.0, -6.0, 4.0, -9.0, -5.0]])
    a, b = actuation.inverse(q, tau), actuation.inverse(q, tau, np.full((1, 6), 3.0))
    assert np.array_equal(a.theta, b.theta)


def test_the_inverse_with_identified_losses_gives_the_robots_joint_torques(config):
    """theta from the inverse with mu phi and the play, fed through the robot's own laws — the output
    lagging the rotor by half the play, the joint side of the guide by the capstan equation at the
    cable's sliding speed — gives back the asked joint torques (u-SEA joints) and the b-SEA's."""
    model = config.replace(**{"identified.cable_wrap_friction": 0.157, "identified.gearbox_backlash_deg": 1.0})
    leg = Actuation(model).leg
    q = np.radians(np.array([[20.0, -60.0, 10.0], [5.0, -90.0, -15.0], [30.0, -40.0, 20.0]]))
    q_dot = np.array([[1.0, -3.0, 2.0], [-0.5, 4.0, -2.5], [0.2, 1.5, 3.0]])
    tau = np.array([[6.0, 9.0, -7.0], [-4.0, 12.0, -9.0], [8.0, 5.0, -11.0]])
    inverse = leg.inverse(q, tau, q_dot)
    play = np.radians(1.0)
    passive = leg.passive_torques(q)
    hip_output = inverse.theta[:, 0] - 0.5 * play * np.tanh((tau[:, 0] - passive[:, 0]) / (leg.hip_stiffness * play / 2))
    assert np.allclose(leg.hip_stiffness * (hip_output - q[:, 0]) + passive[:, 0], tau[:, 0], atol=1e-9)
    for joint, name in ((1, "vas"), (2, "sol")):
        path = leg.paths[name]
        arm = leg.unit_torques(name, q)[:, joint]
        # the output's angle: the rotor's less the lead of the spring's own tension (solved by fixed point)
        output = inverse.theta[:, joint].copy()
        for _ in range(50):
            spring = np.maximum(path.stiffness * (leg.length(name, q) - path.rest_length + leg.spool_radius * output), 0)
            output = inverse.theta[:, joint] - leg.play_offset(spring, path.stiffness * leg.spool_radius)
        sliding = leg.sliding(name, q, q_dot)
        joint_side = np.array([laws.guide_tension(t, v, 0.157, 0.02) for t, v in zip(spring, sliding, strict=True)])
        assert np.allclose(arm * joint_side + passive[:, joint], tau[:, joint], atol=1e-6), name


def test_the_sliding_speed_is_the_rate_of_the_cables_length(config):
    leg = Actuation(config).leg
    q = np.radians(np.array([10.0, -50.0, 5.0]))
    q_dot = np.array([0.7, -2.0, 1.3])
    h = 1e-5
    rate = (leg.length("vas", q + h * q_dot) - leg.length("vas", q - h * q_dot)) / (2 * h)
    assert leg.sliding("vas", q, q_dot) == pytest.approx(rate, rel=1e-6)


SETTINGS = {"as configured": [],
            "half": ["unmodelled.cable_guide_friction=0.06", "unmodelled.gearbox_backlash_deg=0.5",
                     "unmodelled.gearbox_efficiency=0.85", "unmodelled.gearbox_friction=0.1"],
            "double play, more friction": ["unmodelled.cable_guide_friction=0.2", "unmodelled.gearbox_backlash_deg=2.0",
                                           "unmodelled.bsea_damping=0.4", "unmodelled.gearbox_efficiency=0.55",
                                           "unmodelled.hip_friction=0.2"]}


@pytest.mark.parametrize("setting", list(SETTINGS))
def test_the_identification_finds_the_robots_losses_within_ten_percent(config, setting):
    from biobiped_bringup.configs import controller_config, planning_config
    from biobiped_bringup.learning import robot_truth, run_identification
    from biobiped_model import params

    robot = params.override(config, SETTINGS[setting], "test:")
    planning = planning_config(None, [], 2.0, 6)
    found, run = run_identification(robot, config, planning, controller_config(None, "pd", []), 6, 2.0, None)
    truth = robot_truth(robot)
    print(setting, found, truth)
    for key in ("cable_wrap_friction", "gearbox_backlash_deg", "bsea_damping"):
        assert getattr(found, key) == pytest.approx(truth[key], rel=0.10), key
    assert_gearheads(found.gearheads, truth, run)


def assert_gearheads(found, truth, run):
    """The gearheads' friction from the motor currents: the load-dependent part (1 - efficiency, 30 %
    of the torque under load: what the feedforward lacked) within 10 %, the no-load Coulomb parts
    (0.2-0.4 N m, a few per cent of the loaded torques) within 25 % — the hip's with its viscous
    part at the hip motors' mean speed while moving, which its Coulomb fit takes in."""
    from biobiped_planning.identification import MOVING

    speed = np.abs(run.theta_dot[:, [0, 3]])
    hip_total = truth["gearbox_friction"] + truth["hip_friction"] + truth["hip_damping"] * speed[speed > MOVING].mean()
    assert found.gearbox_load_friction == pytest.approx(truth["gearbox_load_friction"], rel=0.10)
    assert found.gearbox_friction == pytest.approx(truth["gearbox_friction"], rel=0.25)
    assert found.gearbox_friction + found.hip_friction == pytest.approx(hip_total, rel=0.25)


@pytest.mark.parametrize("case", ["the robot's encoders", "another motion (1.3 Hz)"])
def test_the_identification_holds_with_the_robots_encoders_and_on_another_motion(config, case):
    """The same values within 10 % from the robot's encoders (grid, noise, latency), and from the
    excitation at 1.3 Hz instead of 2 Hz (nothing tuned to the hop's frequency)."""
    from biobiped_bringup.configs import controller_config, planning_config
    from biobiped_bringup.learning import robot_truth, run_identification
    from biobiped_model.config import ROBOT_SENSORS

    robot, frequency, cycles = (config.replace(**ROBOT_SENSORS), 2.0, 6) if "encoders" in case else (config, 1.3, 4)
    found, run = run_identification(robot, config, planning_config(None, [], frequency, cycles),
                                    controller_config(None, "pd", []), cycles, frequency, None)
    truth = robot_truth(robot)
    for key in ("cable_wrap_friction", "gearbox_backlash_deg", "bsea_damping"):
        assert getattr(found, key) == pytest.approx(truth[key], rel=0.10), key
    assert_gearheads(found.gearheads, truth, run)


def test_too_short_a_recording_is_refused(config):
    from biobiped_planning.identification import identify

    t = np.arange(600) * 1e-3
    q = np.tile(np.radians([10.0, -40.0, 0.0, 10.0, -40.0, 0.0]), (600, 1))
    with pytest.raises(ValueError, match="too few usable samples"):
        identify(t, q, q.copy(), config)


def test_biobiped_identify_writes_the_values_for_the_model(tmp_path, capsys):
    import yaml

    from biobiped_bringup.cli import main
    from biobiped_model import params
    from biobiped_model.config import load_plant_config

    assert main(["identify", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "robot (truth)" in printed and "--model-set identified.cable_wrap_friction=" in printed
    result = json.loads((tmp_path / "identification.json").read_text())
    assert (tmp_path / "identification" / "metadata.yaml").exists()
    section = yaml.safe_load((tmp_path / "identified.yaml").read_text())["identified"]
    assert section["cable_wrap_friction"] == pytest.approx(result["identified"]["cable_wrap_friction"], rel=1e-5)
    model = params.override(load_plant_config(), result["model_overrides"], "test:")
    assert Actuation(model).leg.wrap_friction == pytest.approx(section["cable_wrap_friction"], rel=1e-5)
    assert main(["identify", "--out", str(tmp_path)]) == 2          # never over an earlier experiment
    assert "exists already" in capsys.readouterr().err
