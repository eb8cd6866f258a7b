"""The control law against closed forms, the interpolation, and the VOLTAGE-mode stability check."""

from __future__ import annotations

import numpy as np
import pytest

from biobiped_control.law import Setpoint, check_voltage_mode_stability, control, sample, voltage_mode_poles
from biobiped_model.config import motor_names
from biobiped_model.motor import IMPEDANCE, VOLTAGE, MotorModel, drive_voltage

NAMES = motor_names()
KP = np.array([200.0, 30, 30, 200, 30, 30])
KD = np.array([50.0, 8, 4, 50, 8, 4])


@pytest.fixture
def motor(config):
    return MotorModel(config.motor)


def setpoint():
    return Setpoint(np.linspace(0.1, 0.6, 6), np.linspace(-0.2, 0.3, 6), np.linspace(-1.0, 2.0, 6))


def by_hand_feedforward(sp):
    # u_ff = R_a tau / (n_g k_t) + k_v n_g theta_dot, paper Table 1 numbers
    return 0.611 * sp.torque / (66 * 2.6e-2) + 2.6e-2 * 66 * sp.velocity


@pytest.mark.parametrize("mode", ["feedforward_pd", "pd", "feedforward"])
def test_each_mode_matches_its_closed_form_in_both_outputs(motor, mode):
    sp = setpoint()
    theta, theta_dot = sp.position - 0.01, sp.velocity + 0.02
    ff = by_hand_feedforward(sp) if mode != "pd" else np.zeros(6)
    scale = 3.0
    gp = {"feedforward_pd": KP, "pd": scale * KP, "feedforward": 0 * KP}[mode]
    gd = {"feedforward_pd": KD, "pd": scale * KD, "feedforward": 0 * KD}[mode]
    expected = ff + gp * 0.01 + gd * -0.02
    volt = control(NAMES, sp, theta, theta_dot, motor, KP, KD, mode, "voltage", scale)
    assert np.all(volt.mode == VOLTAGE)
    np.testing.assert_allclose(volt.voltage, expected, rtol=1e-12)
    imp = control(NAMES, sp, theta, theta_dot, motor, KP, KD, mode, "impedance", scale)
    assert np.all(imp.mode == IMPEDANCE)
    np.testing.assert_allclose(imp.feedforward_voltage, ff, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(imp.kp, gp)
    np.testing.assert_allclose(imp.kd, gd)
    # What the drive will apply from the impedance command is the voltage-output value.
    applied = drive_voltage(imp.mode, imp.voltage, imp.position, imp.velocity, imp.kp, imp.kd,
                            imp.feedforward_voltage, theta, theta_dot, 1e9)
    np.testing.assert_allclose(applied, expected, rtol=1e-12)


def test_voltage_and_current_limits_hold_on_every_command(motor):
    sp = setpoint()
    theta = sp.position - 1.0                           # far behind: the PD asks for a lot
    theta_dot = np.array([0.0, 0.0, 0.0, 5.0, 5.0, -5.0])
    for output in ("voltage", "impedance"):
        cmd = control(NAMES, sp, theta, theta_dot, motor, KP, KD, "feedforward_pd", output,
                      voltage_limit=12.0, current_limit=4.0)
        u = drive_voltage(cmd.mode, cmd.voltage, cmd.position, cmd.velocity, cmd.kp, cmd.kd,
                          cmd.feedforward_voltage, theta, theta_dot, 1e9)
        assert np.all(np.abs(u) <= 12.0 + 1e-12)
        i = motor.current(u, theta_dot)
        assert np.all(np.abs(i) <= 4.0 + 1e-9)
        assert np.any(np.isclose(np.abs(i), 4.0)), "the current limit must bind in this case"


def test_interpolation_is_exact_at_the_samples_and_consistent_with_the_derivatives():
    t = np.linspace(0.0, 1.0, 11)
    # A cubic per motor: Hermite interpolation reproduces it exactly, velocity included.
    c = np.linspace(1.0, 2.0, 6)
    pos = c * (t[:, None] ** 3 - t[:, None])
    vel = c * (3 * t[:, None] ** 2 - 1)
    tau = np.outer(t, np.arange(6.0))
    for tk in (0.0, 0.3, 1.0):
        sp = sample(t, pos, vel, tau, tk)
        np.testing.assert_allclose(sp.position, c * (tk**3 - tk), atol=1e-12)
    for tq in (0.05, 0.333, 0.97):
        sp = sample(t, pos, vel, tau, tq)
        np.testing.assert_allclose(sp.position, c * (tq**3 - tq), atol=1e-12)
        np.testing.assert_allclose(sp.velocity, c * (3 * tq**2 - 1), atol=1e-12)
        np.testing.assert_allclose(sp.torque, tq * np.arange(6.0), atol=1e-12)
        h = 1e-6
        numeric = (sample(t, pos, vel, tau, tq + h).position - sample(t, pos, vel, tau, tq - h).position) / (2 * h)
        np.testing.assert_allclose(sp.velocity, numeric, atol=1e-6)
    end = sample(t, pos, vel, tau, 2.0)
    np.testing.assert_allclose(end.position, pos[-1])
    assert np.all(end.velocity == 0.0), "after the end: hold still"


def test_paper_hip_gains_are_refused_in_voltage_mode_at_1khz(motor):
    with pytest.raises(ValueError, match=r"left_hip_motor: kp = 200 V/rad, kd = 50 V s/rad sampled at 1000 Hz "
                                         r"gives a closed-loop pole at \|z\| = \d+\.\d+ >= 1 \(unstable\)"):
        check_voltage_mode_stability(NAMES, motor, KP, KD, 1000.0)
    # Knee and ankle gains are stable at 1 kHz; the hip's needs a faster loop.
    check_voltage_mode_stability(NAMES[1:3], motor, KP[1:3], KD[1:3], 1000.0)
    assert np.max(np.abs(voltage_mode_poles(motor, 200.0, 50.0, 1000.0))) > 1.0
    assert np.max(np.abs(voltage_mode_poles(motor, 200.0, 50.0, 20000.0))) < 1.0
    check_voltage_mode_stability(NAMES, motor, KP, KD, 20000.0)


def test_voltage_mode_poles_match_the_continuous_pole_at_high_rates(motor):
    """At a high rate z -> exp(s T), s from the continuous loop J s^2 + (b + G kd) s + G kp; the
    zero-order hold shifts s by O(s T), so the discrete poles converge as the rate grows."""
    g = motor.motor.torque_per_volt
    j = motor.motor.reflected_inertia
    b = g * motor.back_emf_constant + motor.motor.reflected_damping
    s = np.roots([j, b + g * 8.0, g * 30.0])
    errors = []
    for rate in (1e5, 1e6):
        s_discrete = np.sort_complex(np.log(voltage_mode_poles(motor, 30.0, 8.0, rate).astype(complex)) * rate)
        errors.append(np.max(np.abs(s_discrete - np.sort_complex(s)) / np.abs(np.sort_complex(s))))
    assert errors[1] < 1e-3 and errors[1] < errors[0] / 5


def test_drive_law_closed_form_saturation_and_nan():
    rng = np.random.default_rng(3)
    v, pos, vel, kp, kd, ff, th, thd = (rng.normal(scale=8, size=6) for _ in range(8))
    for mode in (np.array([0, 1, 0, 1, 1, 0], np.uint8), np.array([0, 1, 0, 1, 1, 0], np.int64)):
        u = drive_voltage(mode, v, pos, vel, kp, kd, ff, th, thd, 10.0)
        by_hand = np.where(mode == IMPEDANCE, ff + kp * (pos - th) + kd * (vel - thd), v)
        np.testing.assert_array_equal(u, np.clip(by_hand, -10.0, 10.0))
        assert np.any(np.abs(by_hand) > 10.0), "saturation must bind in this case"
    assert np.isnan(drive_voltage(IMPEDANCE, 0.0, np.nan, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 10.0))
    assert drive_voltage(VOLTAGE, -30.0, 0, 0, 0, 0, 0, 0, 0, 24.0) == -24.0
