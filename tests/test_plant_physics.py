"""Physics of the plant, checked against what can be worked out by hand."""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np
import pytest

from biobiped_model.actuation import cable_tension
from biobiped_model.contact import PaperContact
from biobiped_model.geometry import cable_paths
from biobiped_model.motor import MotorModel, drive_voltage
from biobiped_sim.plant import CommandError, MotorCommand, PlantDiverged


def settle(plant, seconds):
    plant.advance(int(round(seconds / plant.control_period)))


def whole_period_mean(signal, phase):
    """Mean of ``signal`` between the first and the last maximum of ``phase`` (whole periods)."""
    phase = np.asarray(phase)
    peaks = np.flatnonzero((phase[1:-1] > phase[:-2]) & (phase[1:-1] >= phase[2:])) + 1
    assert len(peaks) >= 3, "need at least two whole periods"
    return float(np.mean(np.asarray(signal)[peaks[0]:peaks[-1]]))


def test_standing_in_q_flex_grf_equals_weight_and_penetration_follows_the_law(config, plant_factory):
    """With the motors holding the static solution of q_flex, the robot stands: GRF = m g."""
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    settle(plant, 2.0)
    weight = plant.total_mass() * config.simulation.gravity
    _, foot = plant.foot_forces()
    assert foot[:, 2].sum() == pytest.approx(weight, rel=0.005)
    # It stands on its forefeet (config: sole pitch): toes in the ground, heels above it. At rest
    # the contact law is k_c * depth at each loaded point (the damping term vanishes).
    depth = -plant.data.site_xpos[plant.index.contact_site][:, 2]
    normal = plant.contact_forces()[:, 2]
    heels, toes = [0, 2], [1, 3]
    assert np.all(depth[toes] > 0) and np.all(depth[heels] < 0) and np.all(normal[heels] == 0.0)
    np.testing.assert_allclose(normal[toes], config.contact.stiffness * depth[toes], rtol=0.005)
    np.testing.assert_allclose(np.degrees(plant.joint_positions()), [26, -63, 13, 26, -63, 13], atol=0.5)
    assert abs(plant.base_velocity()) < 1e-4


def test_dropped_robot_bounces_on_its_tendons_with_mean_grf_equal_to_weight(config, plant_factory):
    """Dropped 1 cm, the robot without its unmodelled losses bounces on its series elasticity
    (lightly damped: only the contact and the motors' viscous drag damp; with the gearheads' and
    guides' friction the bounce dies within the second). Over whole seconds the mean GRF equals m g
    (momentum balance), and the contact law holds at every point at every instant: F_n = k_c d +
    lambda_c d d_dot."""
    config = config.ideal()
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    plant.set_state(base_height=plant.standing["q_flex"].hip_height + 0.01)
    settle(plant, 1.0)
    grf, height = [], []
    c = config.contact
    for _ in range(2000):
        plant.advance()
        _, foot = plant.foot_forces()
        grf.append(foot[:, 2].sum())
        height.append(plant.base_height())
        pos = plant.data.site_xpos[plant.index.contact_site]
        vel = plant.data.sensordata[plant.index.contact_velocity_adr[:, None] + np.arange(3)]
        depth, rate = -pos[:, 2], -vel[:, 2]
        expected = np.where(depth > 0, np.maximum(0, c.stiffness * depth + c.damping * depth * rate), 0)
        np.testing.assert_allclose(plant.contact_forces()[:, 2], expected, rtol=1e-12, atol=1e-9)
    weight = plant.total_mass() * config.simulation.gravity
    assert whole_period_mean(grf, height) == pytest.approx(weight, rel=0.005)
    assert np.ptp(height) > 1e-3          # it does bounce ...
    assert np.ptp(height[-500:]) < np.ptp(height[:500]) * 1.01   # ... and does not gain energy


@pytest.mark.parametrize("keyframe", ["q_flex", "q_ex"])
def test_keyframes_are_equilibria(config, plant_factory, keyframe):
    plant = plant_factory(config)
    plant.reset(keyframe)
    plant.set_command(plant.hold_command(keyframe))
    q0 = plant.joint_positions()
    settle(plant, 1.0)
    assert np.max(np.abs(plant.joint_positions() - q0)) < np.radians(0.05)


def test_motor_reaches_no_load_speed_and_stall_torque(config, plant_factory):
    config = config.ideal()     # the motor's own electrics: no gearbox friction, no current limit
    """Knee motor with its cable paid out (slack, so unloaded): speed and torque of the electrics."""
    plant = plant_factory(config.replace(**{"simulation.base": "fixed"}))
    motor = MotorModel(config.motor)
    plant.reset("q_flex")
    theta = plant.motor_positions()
    theta[1] = -20.0   # left knee cable paid out by 0.3 m: slack throughout
    plant.set_state(theta=theta, theta_dot=np.zeros(6))
    names = plant.index.motor_names
    volts = np.zeros(6)
    volts[1] = -12.0
    plant.set_command(MotorCommand.voltages(names, volts))
    # Stall: at standstill the motor torque is n_g k_t U / R_a.
    assert plant.motor_torques()[1] == pytest.approx(motor.stall_torque(-12.0), rel=1e-12)
    settle(plant, 0.5)    # time constant I R / (n_g^2 k_t k_v) ~ 3 ms
    assert plant.motor_loads()[1] == 0.0
    assert plant.motor_velocities()[1] == pytest.approx(motor.no_load_speed(-12.0), rel=1e-6)
    # Closed form, by hand: G U / (G k_v n_g + n_g^2 d_vg), G = n_g k_t / R_a.
    g = 66 * 2.6e-2 / 0.611
    assert motor.no_load_speed(-12.0) == pytest.approx(g * -12.0 / (g * 2.6e-2 * 66 + 66**2 * 1.5e-4), rel=1e-12)
    # The drives' energy counters: at the no-load speed the knee draws U (U - k_v n_g w) / R_a, the
    # motors at 0 V draw nothing.
    before = plant.motor_energy.copy()
    settle(plant, 0.5)
    drawn = plant.motor_energy - before
    current = (-12.0 - 2.6e-2 * 66 * motor.no_load_speed(-12.0)) / 0.611
    assert drawn[1] == pytest.approx(-12.0 * current * 0.5, rel=1e-6)
    assert abs(current) > 0.01 and np.all(drawn[[0, 2, 3, 4, 5]] == 0.0)
    assert plant.electrical_energy == pytest.approx(np.sum(plant.motor_energy), rel=1e-15)


def test_reported_drive_voltage_and_current_are_what_mujoco_applies(config, plant_factory):
    """The drive law lives twice: as MuJoCo actuator ctrl + bias (so the stiff part is implicit)
    and as motor.drive_voltage for the read-outs. They must agree, unsaturated and per mode (without
    the winding's inductance, where the current follows the voltage at once; with it, the current
    is a state: tests/test_drive_losses.py)."""
    config = config.replace(**{"drive.inductance": 0.0})
    plant = plant_factory(config)
    plant.reset("q_flex")
    names = plant.index.motor_names
    kp, kd = plant.gains()
    rng = np.random.default_rng(5)
    plant.set_state(theta_dot=rng.uniform(-0.05, 0.05, 6))
    command = MotorCommand.impedance(names, plant.motor_positions() + rng.uniform(-0.02, 0.02, 6),
                                     rng.uniform(-0.05, 0.05, 6), kp, kd, rng.uniform(-2, 2, 6))
    command.mode[[2, 5]] = 0       # two motors on raw voltage
    command.voltage[[2, 5]] = [3.0, -4.0]
    plant.set_command(command)
    voltage, current = plant.motor_voltages(), plant.motor_currents()
    assert np.all(np.abs(voltage) < config.motor.supply_voltage)
    mujoco.mj_forward(plant.model, plant.data)
    g = config.motor.torque_per_volt
    force = plant.data.actuator_force
    np.testing.assert_allclose(force[plant.index.drive_actuator] / g, voltage, rtol=1e-12, atol=1e-12)
    motor_torque = force[plant.index.drive_actuator] + force[plant.index.emf_actuator]
    np.testing.assert_allclose(motor_torque, plant.motor_torques(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(plant.motor_torques(), MotorModel(config.motor).torque_per_amp * current, rtol=1e-12)


def test_drive_saturates_at_the_supply(config, plant_factory):
    config = config.ideal()     # the motor's own electrics: no gearbox friction, no current limit
    plant = plant_factory(config)
    plant.reset("q_flex")
    names = plant.index.motor_names
    plant.set_command(MotorCommand.voltages(names, np.full(6, 100.0)))
    assert np.all(plant.motor_voltages() == config.motor.supply_voltage)
    kp, kd = plant.gains()
    plant.set_command(MotorCommand.impedance(names, plant.motor_positions() + 1.0, 0.0, kp, kd, 0.0))
    assert np.all(plant.motor_voltages() == config.motor.supply_voltage)
    plant.step()
    g = config.motor.torque_per_volt
    np.testing.assert_allclose(plant.data.actuator_force[plant.index.drive_actuator], g * 24.0, rtol=1e-12)


def passive_swing_energy_drift(config, plant_factory, step):
    cfg = config.ideal().replace(**{"simulation.base": "fixed", "motor.viscous_damping": 0.0,
                            "simulation.physics_step": step, "simulation.control_period": 1e-3})
    plant = plant_factory(cfg)
    plant.reset("q_flex")
    # Open circuit: no current, so no back-EMF torque and no drive torque.
    plant.model.actuator_biasprm[plant.index.emf_actuator, 2] = 0.0
    plant.model.actuator_gainprm[plant.index.drive_actuator, 0] = 0.0
    plant.set_state(q=np.radians([40, -30, 0, 10, -80, 20]))
    e0 = plant.mechanical_energy()
    energies, kinetic = [], []
    for _ in range(1000):   # 1 s
        plant.advance()
        energies.append(plant.mechanical_energy())
        kinetic.append(0.5 * plant.data.qvel @ plant._mass_times(plant.data.qvel))
    return float(np.max(np.abs(np.array(energies) - e0))), max(kinetic)


def test_passive_swing_conserves_energy_without_damping_and_contact(config, plant_factory):
    """Hung in the air, undamped motors in open circuit, b-SEA and cables crossing slack: kinetic +
    gravitational + elastic energy stays within 0.1 % of the energy the swing exchanges. The
    integrator (semi-implicit Euler) has an energy error of first order, so the step is 5 us, and the
    error shrinks at least as fast as the step (2.5x from 20 to 10 us, 3.6x from 10 to 5 us at the
    shipped calibration): it is integration error; a force that is not conservative would leave a
    drift that does not shrink with the step."""
    drift, swing = passive_swing_energy_drift(config, plant_factory, 5e-6)
    drift_coarse, _ = passive_swing_energy_drift(config, plant_factory, 1e-5)
    assert swing > 0.5, "the swing must exchange real energy"
    assert drift <= 1e-3 * swing, f"energy drift {drift:.3e} J of a {swing:.3f} J swing"
    assert drift_coarse / drift >= 1.8


def test_halving_the_physics_step_changes_a_drop_by_little_and_converges(config, plant_factory):
    """A 5 cm drop onto the forefeet, 1 s: halving the physics step changes the joint and motor
    angles by < 2 mrad at the landing impact and < 0.5 mrad RMS over the second, and halving it
    again changes them by less (first-order convergence: discretization, not a modelling error)."""
    def drop(step):
        cfg = config.replace(**{"simulation.physics_step": step})
        plant = plant_factory(cfg)
        plant.reset("q_flex")
        plant.set_command(plant.hold_command("q_flex"))
        plant.set_state(base_height=plant.standing["q_flex"].hip_height + 0.05)
        out = []
        for _ in range(1000):
            plant.advance()
            out.append(np.concatenate([plant.joint_positions(), plant.motor_positions()]))
        return np.array(out)

    step = config.simulation.physics_step
    coarse, fine, finer = drop(step), drop(step / 2), drop(step / 4)
    change = np.abs(coarse - fine)
    assert change.max() < 2e-3 and np.sqrt(np.mean(change**2)) < 5e-4
    assert np.abs(fine - finer).max() < change.max() / 1.5


def test_two_identical_runs_are_bit_identical(config, plant_factory):
    def run():
        plant = plant_factory(config)
        plant.reset("q_flex")
        names = plant.index.motor_names
        kp, kd = plant.gains()
        pose = plant.standing["q_flex"]
        log = []
        for k in range(500):
            t = k * plant.control_period
            target = pose.theta + 0.2 * np.sin(2 * np.pi * 2 * t)
            plant.set_command(MotorCommand.impedance(names, target, 0.0, kp, kd, pose.voltage))
            plant.advance()
            log.append(np.concatenate([plant.data.qpos, plant.data.qvel, plant.contact_forces().ravel()]))
        return np.array(log)

    a, b = run(), run()
    assert np.array_equal(a, b)


def test_stepping_raises_no_mujoco_warning(config, plant_factory):
    plant = plant_factory(config)
    for keyframe in ("q_flex", "q_ex"):
        plant.reset(keyframe)
        plant.set_command(plant.hold_command(keyframe))
        plant.set_state(base_height=plant.standing[keyframe].hip_height + 0.05)
        settle(plant, 1.0)      # advance() raises PlantDiverged on any MuJoCo warning
        assert all(w.number == 0 for w in plant.data.warning)


def test_native_mujoco_contact_is_selectable(config, plant_factory):
    # the robot without its friction, which would stop the sway the whole-period mean reads
    plant = plant_factory(config.ideal().replace(**{"contact.model": "mujoco"}))
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    settle(plant, 1.0)
    grf, height = [], []
    for _ in range(2000):
        plant.advance()
        grf.append(plant.foot_forces()[1][:, 2].sum())
        height.append(plant.base_height())
    assert whole_period_mean(grf, height) == pytest.approx(plant.total_mass() * config.simulation.gravity, rel=0.01)


@pytest.mark.parametrize("mutate, pattern", [
    (lambda c: c.__class__(c.name, c.mode, c.voltage[:-1], *[getattr(c, f) for f in MotorCommand.ARRAYS[2:]]),
     r"field 'voltage' has 5 values for 6 motors"),
    (lambda c: c.__class__(c.name, c.mode, np.where(np.arange(6) == 2, np.nan, c.voltage),
                           *[getattr(c, f) for f in MotorCommand.ARRAYS[2:]]),
     r"motor 'left_ankle_motor': field 'voltage' is nan; every value must be finite"),
    (lambda c: c.__class__(("left_hip_motor", "left_elbow_motor") + c.name[2:], *[getattr(c, f) for f in MotorCommand.ARRAYS]),
     r"unknown motor 'left_elbow_motor'; valid: left_hip_motor, left_knee_motor"),
    (lambda c: c.__class__(c.name, np.array([0, 7, 0, 0, 0, 0], np.uint8), *[getattr(c, f) for f in MotorCommand.ARRAYS[1:]]),
     r"motor 'left_knee_motor': unknown mode 7; valid: VOLTAGE=0, IMPEDANCE=1"),
    (lambda c: c.__class__(("left_hip_motor",) * 6, *[getattr(c, f) for f in MotorCommand.ARRAYS]),
     r"names repeat a motor"),
])
def test_malformed_commands_are_rejected_and_change_nothing(config, plant_factory, mutate, pattern):
    plant = plant_factory(config)
    plant.reset("q_flex")
    good = MotorCommand.voltages(plant.index.motor_names, np.full(6, 1.5))
    plant.set_command(good)
    with pytest.raises(CommandError, match=pattern):
        plant.set_command(mutate(good))
    np.testing.assert_array_equal(plant.motor_voltages(), 1.5)


def test_partial_commands_keep_the_other_motors(config, plant_factory):
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, np.full(6, 1.0)))
    plant.set_command(MotorCommand.voltages(["right_knee_motor"], [2.0]))
    np.testing.assert_array_equal(plant.motor_voltages(), [1, 1, 1, 1, 2, 1])


def test_unknown_keyframe(config, plant_factory):
    plant = plant_factory(config)
    with pytest.raises(KeyError, match="unknown keyframe 'sitting'; valid: q_flex, q_ex"):
        plant.reset("sitting")


def test_divergence_is_reported(config, plant_factory):
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.data.qvel[:] = np.inf
    with pytest.raises(PlantDiverged, match="t = "):
        plant.advance()


def test_compiled_step_agrees_with_single_steps_and_the_python_contact_law(config, plant_factory):
    """The compiled physics step (biobiped_sim.kernel): one advance() of a control period is the
    same as its physics steps one by one, and the contact forces it applied are the paper's law
    (PaperContact, the same compiled law called from Python) on the state it read."""
    a, b = plant_factory(config), plant_factory(config)
    for plant in (a, b):
        plant.reset("q_flex")
        plant.set_state(base_height=plant.base_height() + 0.02)     # a drop: touch-down and stick-slip
        plant.set_command(plant.hold_command("q_flex"))
    for _ in range(120):
        state = (a.contact.anchor.copy(), a.contact.sticking.copy(), a.contact.in_contact.copy(),
                 a.contact.slip_velocity.copy())
        position = a.data.site_xpos[a.index.contact_site].copy()
        velocity = a.data.sensordata[a.index.contact_velocity_adr[:, None] + np.arange(3)].copy()
        reference = PaperContact(config.contact, 4)
        reference.anchor, reference.sticking, reference.in_contact, reference.slip_velocity = state
        forces, _ = reference.evaluate(position, velocity)
        np.testing.assert_array_equal(a.contact_forces(), forces)
        a.advance()
        for _ in range(b.substeps):
            b.step()
        b._prepare()
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
        np.testing.assert_array_equal(a.motor_energy, b.motor_energy)
    assert np.any(a.contact_forces()[:, 2] > 0.0) and a.copper_loss.sum() > 0.0


def current_window(config, theta_dot, current=0.0, decay=0.0):
    """The voltages a drive with a current loop can apply over a step, worked out here: the current
    after it, decay i0 + (1 - decay) (u - k_v n_g theta_dot) / R_a, within +-I_max; u within the supply."""
    supply = config.motor.supply_voltage
    if not config.drive.limit_current:
        return np.full_like(theta_dot, -supply), np.full_like(theta_dot, supply)
    r = config.motor.armature_resistance
    emf = config.motor.speed_constant * config.motor.gear_ratio * theta_dot
    centre = emf - r * decay * current / (1.0 - decay)
    drop = r * config.drive.current_limit / (1.0 - decay)
    lo, hi = np.maximum(centre - drop, -supply), np.minimum(centre + drop, supply)
    edge = np.where(centre > 0, supply, -supply)
    empty = lo > hi
    return np.where(empty, edge, lo), np.where(empty, edge, hi)


class PlainDrive:
    """The drives' u and i worked out here step by step, from the state before each step: u the
    drive law clipped to the current loop's window, the armature current over the step solved in
    closed form (L di/dt = u - R_a i - k_v n_g theta_dot). Their means since :meth:`start`."""

    def __init__(self, config):
        self.config, motor = config, config.motor
        self.r, self.k_e = motor.armature_resistance, motor.speed_constant * motor.gear_ratio
        inductance, h = config.drive.inductance, config.simulation.physics_step
        tau = inductance / self.r
        self.e = np.exp(-h / tau) if inductance > 0 else 0.0
        self.g = tau / h * (1 - self.e) if inductance > 0 else 0.0
        self.i = np.zeros(6)
        self.clipped = False       # the supply or the current loop clipped a drive's u
        self.start()

    def start(self):
        self.u_sum, self.i_sum, self.n = np.zeros(6), np.zeros(6), 0

    def before_step(self, plant):
        d, idx = plant.data, plant.index
        theta, theta_dot = d.qpos[idx.motor_qpos], d.qvel[idx.motor_dof].copy()
        u = drive_voltage(plant._commands.mode, *plant._commands.values, theta, theta_dot,
                          self.config.motor.supply_voltage)
        lo, hi = current_window(self.config, theta_dot, self.i, self.e)
        asked, u = u, np.clip(u, lo, hi)
        self.clipped |= bool(np.any(u != asked))
        self._step = (u, (asked <= lo) | (asked >= hi), theta_dot)      # at an edge: the supply's or the loop's

    def after_step(self, plant):
        """With inductance the step's voltage is the drive law at the step's end speed, as MuJoCo's
        implicit step applies its velocity feedback (unless the drive is saturated)."""
        u, saturated, start = self._step
        end = plant.data.qvel[plant.index.motor_dof]
        if self.g != 0.0:       # a saturated drive holds its current at the window's edge
            kd = np.where(plant._commands.mode == 1, plant._commands.values[4], 0.0)
            u = np.where(saturated, u, u - kd * (end - start))
            end = np.where(saturated, start, end)
        else:
            end = start
        settled = (u - self.k_e * end) / self.r
        self.u_sum += u
        self.i_sum += self.g * self.i + (1 - self.g) * settled
        self.n += 1
        self.i = self.e * self.i + (1 - self.e) * settled

    def means(self):
        return self.u_sum / self.n, self.i_sum / self.n


def plain_readout(plant, config, drive: PlainDrive) -> dict:
    """The read-out computed the plain way, from MuJoCo's state, the commands in force, the drive's
    steps (``drive``) and the laws (what the compiled read-out must equal)."""
    d, idx = plant.data, plant.index
    theta, theta_dot = d.qpos[idx.motor_qpos], d.qvel[idx.motor_dof]
    u, i = drive.means()
    elongation, force = np.zeros(len(idx.structure_names)), np.zeros(len(idx.structure_names))
    slack = np.zeros(len(idx.structure_names), bool)
    paths = cable_paths(config)
    for row, name in enumerate(idx.structure_names):
        side, kind = name.split("_", 1)
        if kind == "gl_ilio":
            elongation[row] = (d.qpos[idx.output_qpos[idx.motor_index(f"{side}_hip_motor")]]
                               - d.qpos[idx.joint_qpos[idx.joint_names.index(f"{side}_hip")]])
            force[row] = config.structures.gl_ilio.stiffness * elongation[row]
            continue
        length, path = d.ten_length[idx.structure_tendon[row]], paths[kind]
        winding = 0.0
        if name in idx.usea_names:
            winding = config.motor.spool_radius * d.qpos[idx.output_qpos[idx.usea_motor[idx.usea_names.index(name)]]]
        elongation[row] = length - path.rest_length + winding
        force[row] = cable_tension(length, path.rest_length, path.stiffness, winding)
        slack[row] = elongation[row] <= 0.0
    points = plant.contact_forces().reshape(2, 2, 3)
    dof = idx.joint_dof
    return {
        "joint_position": d.qpos[idx.joint_qpos], "joint_velocity": d.qvel[dof],
        "joint_effort": (d.qfrc_passive[dof] + config.unmodelled.joint_damping * d.qvel[dof]) + plant._forces.cable_qfrc[dof]
        + plant._forces.joint_qfrc[dof],
        "motor_position": theta, "motor_velocity": theta_dot, "motor_voltage": u, "motor_current": i,
        "motor_torque": MotorModel(config.motor).torque_per_amp * i, "motor_energy": plant.motor_energy,
        "tendon_elongation": elongation, "tendon_force": force, "tendon_slack": slack,
        "foot_in_contact": np.any(np.abs(points).sum(axis=2) > 0.0, axis=1), "foot_force": points.sum(axis=1).ravel(),
        "base_height": [d.xpos[idx.trunk_body][2]], "base_velocity": [d.qvel[idx.base_dof]]}


#: The drive's u and i come from MuJoCo's actuator forces divided by their gain: equal to the law
#: to rounding, not to the bit
DRIVE_FIELDS = ("motor_voltage", "motor_current", "motor_torque")


@pytest.mark.parametrize(("contact_model", "inductance"), [("paper", 0.0), ("mujoco", 0.0), ("paper", 1.2e-4)])
def test_readout_equals_the_laws_on_the_mujoco_state(config, plant_factory, contact_model, inductance):
    """The compiled read-out (the state messages and the read-out methods come from it) is the
    laws on MuJoCo's state, to the bit (the drive's period means to rounding), through a drop and a
    hop: flight, touch-down, slack and taut cables, saturated drives; with and without inductance."""
    config = dataclasses.replace(config, contact=dataclasses.replace(config.contact, model=contact_model),
                                 drive=dataclasses.replace(config.drive, inductance=inductance))
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_state(base_height=plant.base_height() + 0.03)
    names = plant.index.motor_names
    kp, kd = plant.gains()
    pose = plant.standing["q_flex"]
    layout = plant.readout_layout()
    out = np.full(layout["base_velocity"].stop, np.nan)
    drive = PlainDrive(config)
    seen = {"slack": False, "taut": False, "flight": False, "stance": False, "saturated": False}
    for k in range(600):
        if k % 150 == 0:     # a push, beyond the supply for two motors; then the hold command
            plant.set_command(MotorCommand.voltages(names, 1.5 * config.motor.supply_voltage
                                                    * np.array([0, 1, 0, 0, -1, 0]) + pose.voltage))
        elif k % 150 == 20:
            plant.set_command(MotorCommand.impedance(names, pose.theta, 0.0, kp, kd, pose.voltage))
        plant.start_period()        # one control period, step by step (Plant.advance)
        drive.start()
        for _ in range(plant.substeps):
            drive.before_step(plant)
            plant.step()
            drive.after_step(plant)
        assert plant.readout(out) is out
        expected = plain_readout(plant, config, drive)
        assert set(expected) == set(layout)
        for name, value in expected.items():
            check = (functools.partial(np.testing.assert_allclose, rtol=1e-12, atol=1e-12) if name in DRIVE_FIELDS
                     else np.testing.assert_array_equal)
            check(out[layout[name]], np.asarray(value, float), err_msg=f"{name}, period {k}")
        state = plant.tendon_states()
        in_contact, force = plant.foot_forces()
        np.testing.assert_array_equal(state.force, expected["tendon_force"])       # the methods read it too
        np.testing.assert_array_equal(force.ravel(), expected["foot_force"])
        np.testing.assert_allclose(plant.motor_voltages(), expected["motor_voltage"], rtol=1e-12, atol=1e-12)
        seen["slack"] |= bool(state.slack.any())
        seen["taut"] |= bool((~state.slack).any())
        seen["flight"] |= not in_contact.any()
        seen["stance"] |= bool(in_contact.all())
        seen["saturated"] |= drive.clipped
    assert all(seen.values()), seen


def test_command_values_block_is_validated_like_a_command(config, plant_factory):
    plant = plant_factory(config)
    plant.reset("q_flex")
    names = plant.index.motor_names
    good = np.vstack([np.full(6, 1.5), np.zeros((5, 6))])
    plant.set_command_values(names, np.zeros(6, np.uint8), good)
    bad = good.copy()
    bad[4, 3] = -np.inf
    with pytest.raises(CommandError, match=r"motor 'right_hip_motor': field 'kd' is -inf; every value must be finite"):
        plant.set_command_values(names, np.zeros(6, np.uint8), bad)
    with pytest.raises(CommandError, match=r"has 5 value arrays; it needs one each of voltage, position"):
        plant.set_command_values(names, np.zeros(6, np.uint8), good[:5])
    with pytest.raises(CommandError, match=r"field 'mode' has 5 values for 6 motors"):
        plant.set_command_values(names, np.zeros(5, np.uint8), good)
    with pytest.raises(CommandError, match=r"field 'mode' holds float64 values, not integers"):
        plant.set_command_values(names, np.zeros(6), good)
    with pytest.raises(CommandError, match=r"field 'position' holds values that are not numbers"):
        plant.set_command_values(names, np.zeros(6, np.uint8), [good[0], ["a"] * 6, *good[2:]])
    with pytest.raises(CommandError, match=r"motor 'left_hip_motor': unknown mode 2"):
        plant.set_command_values(names, np.full(6, 2, np.int64), good)
    np.testing.assert_array_equal(plant.motor_voltages(), 1.5)          # nothing applied
    plant.set_command_values(names[::-1], np.ones(6, np.int64), np.vstack([np.zeros(6), plant.motor_positions()[::-1],
                                                                             np.zeros((4, 6))]))
    np.testing.assert_array_equal(plant.motor_voltages(), 0.0)          # reversed names, int modes: applied
