"""The simulated robot's drive and transmission losses against their closed forms.

Each loss the planner's inverse does not know (config/biobiped1.yaml, sections ``unmodelled`` and
``drive``) is checked on the plant where the closed form holds exactly or nearly: the winding's
inductance by the current's step response, the period means the drive reports by the energy
counter.
"""

from __future__ import annotations

import numpy as np
import pytest

from biobiped_model.motor import MotorCommand


def heavy_rotors(config, **sets):
    """The robot with rotors so heavy (reflected 87 kg m^2) that a voltage step leaves them at
    standstill for milliseconds (back-EMF < 0.1 % of the step), hung in the air."""
    return config.replace(**{"motor.rotor_inertia": 2e-2, "simulation.base": "fixed", **sets})


@pytest.mark.parametrize("inductance", [1.2e-4, 4e-4])
def test_the_armature_current_rises_with_the_windings_time_constant(config, plant_factory, inductance):
    """A voltage step u on a motor at standstill: i(t) = u/R (1 - exp(-t R / L)) at the end of each
    physics step, and the time constant read back from the integral of the reported (mean) current,
    tau = t - (R / u) * integral of i dt once settled, is L / R."""
    config = heavy_rotors(config, **{"drive.inductance": inductance, "drive.limit_current": False})
    plant = plant_factory(config)
    plant.reset("q_flex")
    names = plant.index.motor_names
    u, r, h = 2.0, config.motor.armature_resistance, config.simulation.physics_step
    tau = inductance / r
    plant.set_command(MotorCommand.voltages(names, np.array([u, 0, 0, 0, 0, 0])))
    steps = int(round(20 * tau / h))
    ends, charge = [], 0.0
    for _ in range(steps):
        plant.start_period()
        plant.step()
        ends.append(plant.armature_current[0])
        charge += plant.motor_currents()[0] * h
    t = h * np.arange(1, steps + 1)
    np.testing.assert_allclose(ends, u / r * (1 - np.exp(-t / tau)), rtol=2e-3)
    assert t[-1] - r / u * charge == pytest.approx(tau, rel=5e-3)
    assert abs(plant.motor_velocities()[0]) * config.motor.speed_constant * config.motor.gear_ratio < 1e-3 * u


def test_without_inductance_the_current_follows_the_voltage_at_once(config, plant_factory):
    plant = plant_factory(heavy_rotors(config, **{"drive.inductance": 0.0, "drive.limit_current": False}))
    plant.reset("q_flex")
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, np.array([2.0, 0, 0, 0, 0, 0])))
    plant.start_period()
    plant.step()
    assert plant.motor_currents()[0] == pytest.approx(2.0 / config.motor.armature_resistance, rel=1e-3)


def test_the_current_loop_holds_the_limit_with_inductance(config, plant_factory):
    """A step far beyond the limit: the current rises to the limit and stays there, never above."""
    config = heavy_rotors(config, **{"drive.inductance": 1.2e-4, "drive.limit_current": True,
                                     "drive.current_limit": 15.0})
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, np.array([24.0, 0, 0, 0, 0, -24.0])))
    peak = []
    for _ in range(40):
        plant.start_period()
        plant.step()
        peak.append(plant.armature_current.copy())
    peak = np.array(peak)
    assert np.all(np.abs(peak) <= 15.0 * (1 + 1e-9))
    # at the limit to what the rotor's speed gained within the last step moved it (the window is set
    # at the step's start)
    assert peak[-1, 0] == pytest.approx(15.0, rel=1e-4) and peak[-1, 5] == pytest.approx(-15.0, rel=1e-4)


@pytest.mark.parametrize("efficiency", [1.0, 0.7, 0.5])
def test_the_gearhead_passes_on_its_efficiency_times_the_motor_torque(config, plant_factory, efficiency):
    """The left knee motor unwinding its slack VAS cable at a constant voltage (nothing but its own
    transmission loads it) runs up to the speed where the torque the gearhead passes on, eta tau_m,
    less the no-load friction c0, meets the viscous drag d omega: with g = n_g k_t / R_a,
    omega = (eta g u - c0) / (eta g k_v n_g + d). The output power (c0 + d omega) omega is then
    eta times the motor's mechanical power tau_m omega."""
    config = config.replace(**{"unmodelled.gearbox_efficiency": efficiency, "drive.inductance": 0.0,
                               "drive.limit_current": False, "simulation.base": "fixed"})
    plant = plant_factory(config)
    plant.reset("q_flex")
    u, knee = -6.0, plant.index.motor_index("left_knee_motor")
    voltages = np.zeros(6)
    voltages[knee] = u
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, voltages))
    plant.advance(200)                      # 0.2 s: ~50 mechanical time constants
    motor = config.motor
    g, k_e, d = motor.torque_per_volt, motor.speed_constant * motor.gear_ratio, motor.reflected_damping
    c0 = config.unmodelled.gearbox_friction
    omega = (efficiency * g * u + c0) / (efficiency * g * k_e + d)     # u < 0: friction opposes
    assert plant.tendon_states().slack[plant.index.structure_names.index("left_vas")]
    plant.advance(1)
    speed, torque = plant.motor_velocities()[knee], plant.motor_torques()[knee]
    assert speed == pytest.approx(omega, rel=2e-3)
    output = (-c0 + d * speed) * speed       # what the transmission's drag takes, N m * rad/s
    assert output == pytest.approx(efficiency * torque * speed, rel=5e-3)


def knee_torque(config, plant_factory, knee_deg: float, knee_rate: float):
    """tau_e,J at the left knee (ground truth) and the rate of the left VAS's and PL's path lengths
    with the leg hung in the air at a knee angle and speed."""
    plant = plant_factory(config.replace(**{"simulation.base": "fixed"}))
    plant.reset("q_flex")
    q = plant.joint_positions()
    q[1] = np.radians(knee_deg)
    q_dot = np.zeros(6)
    q_dot[1] = knee_rate
    plant.set_state(q=q, q_dot=q_dot)
    rates = {n: plant.data.ten_velocity[plant.index.cable_tendon[plant.index.cable_names.index(f"left_{n}")]]
             for n in ("vas", "pl") if f"left_{n}" in plant.index.cable_names}
    return plant.elastic_joint_torques()[1], rates, plant


@pytest.mark.parametrize("knee_rate", [-10.0, 10.0, 0.001])
def test_a_usea_cable_over_its_guide_follows_the_capstan_equation(config, plant_factory, knee_rate):
    """The VAS alone on the knee (PL slack there, no cable damping), taut: the tension on the joint's
    side of the guide is the spring's times exp(mu phi tanh(v / v_s)), v the rate the knee pulls the
    cable out — exp(+-mu phi) sliding fast, hardly any friction at a creep."""
    base = {"unmodelled.cable_damping": 0.0}
    mu, wrap, v_s = 0.12, 75.0, 0.02
    rough = config.replace(**base, **{"unmodelled.cable_guide_friction": mu, "unmodelled.cable_wrap_deg": wrap,
                                      "unmodelled.cable_slide_velocity": v_s})
    smooth = config.replace(**base, **{"unmodelled.cable_guide_friction": 0.0})
    with_friction, rates, plant = knee_torque(rough, plant_factory, -100.0, knee_rate)
    without, _, _ = knee_torque(smooth, plant_factory, -100.0, knee_rate)
    slack = dict(zip(plant.index.structure_names, plant.tendon_states().slack, strict=True))
    assert not slack["left_vas"] and slack["left_pl"] and abs(without) > 1.0
    factor = np.exp(mu * np.radians(wrap) * np.tanh(rates["vas"] / v_s))
    assert with_friction / without == pytest.approx(factor, rel=1e-9)
    if abs(knee_rate) > 1:
        assert abs(rates["vas"]) > 5 * v_s     # sliding: the full capstan ratio, 1.17 one way, 0.85 the other
        assert factor == pytest.approx(np.exp(np.sign(rates["vas"]) * mu * np.radians(wrap)), rel=1e-3)


def test_cables_are_damped_only_while_taut(config, plant_factory):
    """At a knee angle where one of VAS and PL is slack and the other taut, the knee moving: the
    damped robot's knee torque is the undamped one's times (T + c e_dot) / T of the taut cable
    alone — the slack one adds nothing (MuJoCo's own tendon damping would: it acts while slack)."""
    c = 20.0
    base = {"unmodelled.cable_guide_friction": 0.0}
    damped = config.replace(**base, **{"unmodelled.cable_damping": c})
    undamped = config.replace(**base, **{"unmodelled.cable_damping": 0.0})
    for knee_deg, taut, slack in ((-20.0, "pl", "vas"), (-100.0, "vas", "pl")):
        torque, rates, plant = knee_torque(damped, plant_factory, knee_deg, 4.0)
        reference, _, _ = knee_torque(undamped, plant_factory, knee_deg, 4.0)
        state = plant.tendon_states()
        rows = {n: plant.index.structure_names.index(f"left_{n}") for n in (taut, slack)}
        assert state.slack[rows[slack]] and not state.slack[rows[taut]] and abs(rates[slack]) > 0.01
        tension = state.force[rows[taut]]
        assert torque == pytest.approx(reference * (tension + c * rates[taut]) / tension, rel=1e-9)


def test_the_gearhead_play_is_a_dead_band_of_its_width(config, plant_factory):
    """The left knee motor reversing on a slack VAS (nothing loads its output but the output's own
    inertia): the motor's angle minus the output's swings across exactly the play, never beyond
    its flanks, and inside it no torque passes: the output coasts at a constant speed."""
    play = 1.0
    config = config.replace(**{"unmodelled.gearbox_backlash_deg": play, "unmodelled.cable_damping": 0.0,
                               "drive.inductance": 0.0, "simulation.base": "fixed"})
    plant = plant_factory(config)
    plant.reset("q_flex")
    knee = plant.index.motor_index("left_knee_motor")
    motor, output = plant.index.motor_qpos[knee], plant.index.output_qpos[knee]
    out_dof = plant.index.output_dof[knee]
    offsets, coasting = [], []
    for k in range(12):                      # a square wave of +-4 V about the unwinding direction
        voltages = np.zeros(6)
        voltages[knee] = -2.0 + (4.0 if k % 2 else -4.0)
        plant.set_command(MotorCommand.voltages(plant.index.motor_names, voltages))
        for _ in range(20 * plant.substeps):
            before = plant.data.qvel[out_dof]
            plant.step()
            offset = plant.data.qpos[motor] - plant.data.qpos[output]
            offsets.append(offset)
            if abs(offset) < 0.4 * np.radians(play):
                coasting.append((before, plant.data.qvel[out_dof]))
    assert plant.tendon_states().slack[plant.index.structure_names.index("left_vas")]
    offsets = np.degrees(offsets)
    # the flanks are MuJoCo's soft limit (time constant two physics steps): a reversal's impact
    # presses into them by a few hundredths of a degree
    assert np.ptp(offsets) == pytest.approx(play, rel=0.05)
    assert np.max(np.abs(offsets)) <= play / 2 * 1.05
    assert len(coasting) > 5
    for before, after in coasting:            # only the output's own bearing drag is left: none here
        assert after == pytest.approx(before, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("trip", [0.355, 0.615, 0.848])
def test_a_drive_commanded_zero_volts_delivers_no_energy_to_its_motor(config, plant_factory, trip):
    """Mid-hop (the excitation tracked by PD) every drive is commanded 0 V, as the sim's watchdog does:
    from the second period on no drive's energy counter rises — it applies 0 V, or where its current
    loop limits the braking current, a voltage against a current of the other sign (energy back to the
    supply). The property tests/test_faults.py asserts of a tripped sim, checked here on the law."""
    from biobiped_planning.excitation import excitation

    plant = plant_factory(config)
    plant.reset("q_flex")
    names = plant.index.motor_names
    kp, kd = plant.gains()
    motion = excitation(config, 2.0, 2)
    for k in range(int(round(trip / plant.control_period))):
        plant.set_command(MotorCommand.impedance(names, motion.position[k], motion.velocity[k], kp, kd, 0.0))
        plant.advance(1)
    plant.set_command(MotorCommand.voltages(names, np.zeros(len(names))))
    energy, braked = [], 0
    for _ in range(200):
        plant.advance(1)
        energy.append(plant.readout()[plant.readout_layout()["motor_energy"]].copy())
        braked += int(np.any(plant.motor_voltages() != 0.0))
    rises = np.diff(np.array(energy), axis=0)[1:]
    assert rises.max() <= 1e-9, f"a drive delivered {rises.max():.3g} J in a period after the trip"
    assert braked > 0, "no current loop braked: the case the check is for did not happen"


def test_the_geared_feedforward_inverts_the_gearheads_friction():
    """MotorModel.geared_torque against the law it inverts, tau_m - sign(v) (f0 + c |tau_m|) = net
    while sliding, and |tau_m - net| <= f0 + c |tau_m| (the friction holds) at rest, with the
    least |tau_m| that does."""
    from biobiped_model.motor import MotorModel

    f0, c, vs = 0.3, 0.3, 0.05
    net = np.linspace(-30.0, 30.0, 121)
    for v in (2.0, -2.0):                         # sliding fast: tanh(v / vs) = 1 to 1e-17
        tau = MotorModel.geared_torque(net, np.full_like(net, v), f0, c, vs)
        np.testing.assert_allclose(tau - np.sign(v) * (f0 + c * np.abs(tau)), net, atol=1e-9)
    # driving needs (|net| + f0) / (1 - c): 30 N m through a 70 % gearhead asks 43.3 N m
    assert MotorModel.geared_torque(np.array([30.0]), np.array([2.0]), f0, c, vs)[0] == pytest.approx(30.3 / 0.7)
    # braking (the load drives the rotor back) needs less: (|net| - f0) / (1 + c)
    assert MotorModel.geared_torque(np.array([-30.0]), np.array([2.0]), f0, c, vs)[0] == pytest.approx(-29.7 / 1.3)
    rest = MotorModel.geared_torque(net, np.zeros_like(net), f0, c, vs)
    assert np.all(np.abs(rest - net) <= f0 + c * np.abs(rest) + 1e-12)      # the friction holds the rest
    assert np.all(rest[np.abs(net) <= f0] == 0.0)
    # any smaller |tau| would not hold: 1e-6 less slips
    smaller = rest - 1e-6 * np.sign(rest)
    moving = np.abs(net) > f0
    assert np.all(np.abs(smaller - net)[moving] > (f0 + c * np.abs(smaller))[moving])
    # none: the paper's motor, net unchanged
    np.testing.assert_array_equal(MotorModel.geared_torque(net, np.ones_like(net), 0.0, 0.0, vs), net)
