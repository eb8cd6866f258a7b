"""The robot is not the model: its unmodelled physics, drive, sensors, the driver's torque estimate,
and the two configurations (checked against closed forms worked out here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biobiped_bringup.configs import robot_and_model
from biobiped_bringup.study import StudyError, run_study
from biobiped_model.actuation import Actuation
from biobiped_model.config import ROBOT_SENSORS, load_plant_config
from biobiped_model.motor import MotorCommand
from biobiped_model.params import ConfigError
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors

LEGS_ONLY = {"simulation.base": "fixed", "structures.pl.enabled": False, "structures.ta.enabled": False,
             "simulation.gravity": 0.0}


def hung(config, **extra) -> Plant:
    """The robot hung in the air, no gravity, the passive cables off and the u-SEA cables paid out
    (slack): joints that move freely."""
    plant = Plant(config.ideal().replace(**{**LEGS_ONLY, **extra}))
    plant.reset("q_flex")
    theta = plant.motor_positions()
    theta[[1, 2, 4, 5]] = -20.0
    plant.set_state(theta=theta, theta_dot=np.zeros(6))
    return plant


def test_a_damped_joint_loses_its_energy_at_the_configured_rate(config):
    """A swinging, hung leg whose only dissipation is the joints' damping b: the mechanical energy
    lost equals the integral of b q_dot^2 over the joints (closed form of a viscous damper's power)."""
    b = 0.02
    plant = hung(config, **{"unmodelled.joint_damping": b, "motor.viscous_damping": 0.0,
                            "simulation.physics_step": 1e-5, "simulation.control_period": 1e-3,
                            "simulation.gravity": 9.81})
    # open circuit: the motors neither drive nor brake
    plant.model.actuator_biasprm[plant.index.emf_actuator, 2] = 0.0
    plant.model.actuator_gainprm[plant.index.drive_actuator, 0] = 0.0
    plant.set_state(q=np.radians([40, -30, 0, 10, -80, 20]))
    e0 = plant.mechanical_energy()
    power = [b * float(np.sum(plant.joint_velocities() ** 2))]
    for _ in range(500):
        plant.advance()
        power.append(b * float(np.sum(plant.joint_velocities() ** 2)))
    lost = e0 - plant.mechanical_energy()
    dissipated = float(np.trapezoid(power, dx=1e-3))
    assert dissipated > 0.05, "the leg must swing"
    assert lost == pytest.approx(dissipated, rel=0.03), (lost, dissipated)


@pytest.mark.parametrize("fraction, slides", [(0.7, False), (1.6, True)])
def test_hip_friction_holds_below_breakaway_and_slides_above(config, fraction, slides):
    """The hip motor (its b-SEA nearly slack of stiffness) at a constant voltage whose stall torque
    is ``fraction`` of the gearbox + hip Coulomb friction: below 1 it does not move; above, it runs
    at the speed where drive and friction balance the viscous and back-EMF damping,
    w = (tau - F_c) / (n_g^2 d_vg + n_g^2 k_t k_v / R_a) (time constant ~3 ms, so reached in 20 ms)."""
    friction = config.unmodelled.gearbox_friction + config.unmodelled.hip_friction
    plant = hung(config, **{"unmodelled.gearbox_friction": config.unmodelled.gearbox_friction,
                            "unmodelled.hip_friction": config.unmodelled.hip_friction,
                            "structures.gl_ilio.stiffness": 1.0})
    m = plant.config.motor
    torque = fraction * friction
    volts = np.zeros(6)
    volts[0] = torque / m.torque_per_volt
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, volts))
    plant.advance(20)
    speed = plant.motor_velocities()[0]
    if not slides:
        assert abs(speed) < 2e-3, f"held below breakaway: {speed} rad/s"
    else:
        damping = m.reflected_damping + m.gear_ratio**2 * m.torque_constant * m.speed_constant / m.armature_resistance
        assert speed == pytest.approx((torque - friction) / damping, rel=0.05)
    # without the friction the same voltage runs it at tau / damping
    free = hung(config, **{"structures.gl_ilio.stiffness": 1.0})
    free.set_command(MotorCommand.voltages(free.index.motor_names, volts))
    free.advance(20)
    assert free.motor_velocities()[0] > 1e-2


def test_the_drive_never_lets_the_current_exceed_its_limit_at_the_physics_rate(config):
    limit = 5.0
    plant = Plant(config.replace(**{"drive.current_limit": limit}))
    plant.reset("q_flex")
    volts = np.array([24.0, -24.0, 24.0, -24.0, 24.0, -24.0])
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, volts))
    peak = 0.0
    for _ in range(400 * plant.substeps):        # 0.4 s, physics step by physics step
        plant.step()
        peak = max(peak, float(np.max(np.abs(plant.step_current))))
    assert peak <= limit * (1 + 1e-9), peak
    assert peak > 0.99 * limit, "the limit is what bounds it"
    plant._prepare()
    assert np.all(np.abs(plant.motor_currents()) <= limit * (1 + 1e-9))       # the read-out agrees
    # without the limit (and without the winding's inductance, which takes ~1 ms to let it rise)
    unlimited = Plant(config.replace(**{"drive.limit_current": False, "drive.inductance": 0.0}))
    unlimited.reset("q_flex")
    unlimited.set_command(MotorCommand.voltages(unlimited.index.motor_names, volts))
    unlimited.step()
    assert np.max(np.abs(unlimited.step_current)) > 30.0           # 24 V / 0.611 Ohm at standstill


def sensors_for(config, **settings):
    robot = config.replace(**settings)
    plant = Plant(robot)
    plant.reset("q_flex")
    return plant, Sensors(robot, config, plant.readout_layout())


def test_published_encoder_values_lie_on_the_configured_grid(config):
    plant, sensors = sensors_for(config, **{"sensors.joint_counts": 4096, "sensors.motor_counts": 10000,
                                            "sensors.joint_noise_deg": 0.05})
    L = plant.readout_layout()
    plant.set_command(plant.hold_command("q_flex"))
    for _ in range(20):
        plant.advance()
        m = sensors.measure(plant.readout())
        steps_q = m[L["joint_position"]] / (2 * math.pi / 4096)
        steps_t = m[L["motor_position"]] / (2 * math.pi / 10000)
        np.testing.assert_allclose(steps_q, np.round(steps_q), atol=1e-9)
        np.testing.assert_allclose(steps_t, np.round(steps_t), atol=1e-9)
    # velocities: the backward difference of the measured positions
    previous = m[L["joint_position"]].copy()
    plant.advance()
    m = sensors.measure(plant.readout())
    np.testing.assert_allclose(m[L["joint_velocity"]], (m[L["joint_position"]] - previous) / 1e-3, rtol=1e-12)


def test_the_latency_is_exact_in_periods(config):
    plant, sensors = sensors_for(config, **{"sensors.latency": 3e-3})
    assert plant.config.latency_periods == 3
    L = plant.readout_layout()
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, np.full(6, 3.0)))
    truths, published = [], []
    for _ in range(12):
        truth = plant.readout()
        truths.append(truth.copy())
        published.append(sensors.measure(truth).copy())
        plant.advance()
    for k in range(12):
        source = truths[max(k - 3, 0)]
        np.testing.assert_array_equal(published[k][L["motor_position"]], source[L["motor_position"]])
        np.testing.assert_array_equal(published[k][L["motor_current"]], source[L["motor_current"]])
    np.testing.assert_array_equal(published[5][L["base_height"]], truths[5][L["base_height"]])   # not delayed


def test_the_torque_estimate_is_the_true_torque_with_ideal_sensors_and_bounded_with_quantized_ones(config):
    ideal = config.ideal()
    plant, sensors = sensors_for(ideal)
    L = plant.readout_layout()
    plant.set_state(base_height=plant.base_height() + 0.03)
    plant.set_command(plant.hold_command("q_flex"))
    _, quantized = sensors_for(ideal, **{"sensors.joint_counts": ROBOT_SENSORS["sensors.joint_counts"],
                                         "sensors.motor_counts": ROBOT_SENSORS["sensors.motor_counts"]})
    worst = 0.0
    for _ in range(300):                                    # a drop: stance, slack and taut cables
        plant.advance()
        truth = plant.readout()
        estimate = sensors.measure(truth)[L["joint_effort"]]
        np.testing.assert_allclose(estimate, truth[L["joint_effort"]], rtol=0, atol=1e-9)
        worst = max(worst, float(np.max(np.abs(quantized.measure(truth)[L["joint_effort"]] - truth[L["joint_effort"]]))))
    # 14-bit joints, 132000-count motors: k arm^2 dq + tension d(arm) + k_hip (dq + dtheta) < 0.1 N m
    assert worst < 0.1, worst
    assert worst > 0.0


def test_the_estimate_uses_the_model_not_the_robot(config):
    """A robot with a stiffer VAS than the model: the driver, knowing only the model, estimates
    the model's torque for the measured angles."""
    robot = config.ideal().replace(**{"structures.vas.stiffness": 2.0 * config.structures.vas.stiffness})
    model = config.ideal()
    plant = Plant(robot)
    plant.reset("q_flex")
    sensors = Sensors(robot, model, plant.readout_layout())
    L = plant.readout_layout()
    truth = plant.readout()
    q, theta = truth[L["joint_position"]], truth[L["motor_position"]]
    np.testing.assert_allclose(sensors.measure(truth)[L["joint_effort"]], Actuation(model).elastic_torques(q, theta),
                               rtol=0, atol=1e-12)
    assert abs(truth[L["joint_effort"]][1] - Actuation(model).elastic_torques(q, theta)[1]) > 0.5


def test_plant_set_changes_only_the_robot_and_model_set_only_the_model():
    c = robot_and_model(None, both=["structures.vas.stiffness=16000"], robot_only=["robot.trunk.mass=5.5"],
                        model_only=["motor.armature_resistance=0.7"])
    assert c.robot.structures.vas.stiffness == c.model.structures.vas.stiffness == 16000
    assert c.robot.robot.trunk.mass == 5.5 and c.model.robot.trunk.mass != 5.5
    assert c.model.motor.armature_resistance == 0.7 and c.robot.motor.armature_resistance != 0.7
    assert set(c.differences()) == {"robot.trunk.mass", "motor.armature_resistance"}
    ideal = robot_and_model(None, ideal=True, sensors="robot")
    assert ideal.robot.unmodelled.cable_damping == 0.0 and not ideal.robot.drive.limit_current
    assert ideal.robot.sensors.joint_counts == ROBOT_SENSORS["sensors.joint_counts"]
    assert ideal.model == load_plant_config()


@pytest.mark.parametrize("kwargs, pattern", [
    ({"robot_only": ["sensors.joint_counts=-5"]}, r"sensors\.joint_counts: -5 is out of range"),
    ({"robot_only": ["sensors.joint_noise_deg=-0.1"]}, r"sensors\.joint_noise_deg: -0\.1 is out of range"),
    ({"robot_only": ["sensors.latency=0.0015"]}, r"sensors\.latency \(0\.0015 s\) must be a whole number of control periods"),
    ({"model_only": ["sensors.joint_counts=100"]}, r"--model-set sensors\.joint_counts=100: .*robot's only.*--plant-set"),
    ({"model_only": ["unmodelled.joint_damping=0"]}, r"unmodelled\.joint_damping is the simulated robot's only"),
    ({"robot_only": ["unmodeled.joint_damping=0"]}, r"unknown key 'unmodeled'"),
    ({"sensors": "perfect"}, r"--sensors 'perfect'; valid: ideal, robot"),
])
def test_bad_robot_and_model_settings_are_named(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        robot_and_model(None, **kwargs)


def test_the_study_refuses_node_keys_on_the_robot_or_model_alone(tmp_path):
    with pytest.raises(StudyError, match=r"--plant-set planning\.excitation\.phase_deg=1: planning\.\* and controller"):
        run_study(cycles=2, out=str(tmp_path / "x"), in_process=True, plant_overrides=["planning.excitation.phase_deg=1"])
