"""The control law (paper §3 Step 3) as pure functions of arrays.

Per motor, at time t of the trajectory:
    theta_d, theta_dot_d  cubic Hermite interpolation of the samples (theta and its derivative),
                          so the sampled velocity is the derivative of the interpolated position;
    tau_m,d               linear interpolation;
    u_ff = R_a tau_m,d / (n_g k_t) + k_v n_g theta_dot_d   (the motor model's feedforward)
and the modes
    feedforward_pd:  u = u_ff + kp (theta_d - theta) + kd (theta_dot_d - theta_dot)
    pd:              u =        s kp (theta_d - theta) + s kd (theta_dot_d - theta_dot)   (s: gain scale)
    feedforward:     u = u_ff
sent either as IMPEDANCE commands (the drive evaluates the PD at its own rate) or as raw VOLTAGE
computed here. In VOLTAGE mode the discrete closed loop of the motor with its gains, sampled and
held at the controller's rate, must be stable (:func:`check_voltage_mode_stability`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from scipy.linalg import expm

from biobiped_model.motor import IMPEDANCE, VOLTAGE, MotorCommand, MotorModel


@dataclasses.dataclass(frozen=True)
class Setpoint:
    position: np.ndarray     # theta_d (6,) [rad]
    velocity: np.ndarray     # theta_dot_d [rad/s]
    torque: np.ndarray       # tau_m,d [N m]


def sample(time: np.ndarray, position: np.ndarray, velocity: np.ndarray, torque: np.ndarray, t: float) -> Setpoint:
    """The trajectory at ``t`` [s]: cubic Hermite in position/velocity, linear in torque; held at the ends."""
    if t <= time[0]:
        return Setpoint(position[0].copy(), np.zeros_like(velocity[0]) if t < time[0] else velocity[0].copy(),
                        torque[0].copy())
    if t >= time[-1]:
        return Setpoint(position[-1].copy(), np.zeros_like(velocity[-1]) if t > time[-1] else velocity[-1].copy(),
                        torque[-1].copy())
    k = int(np.searchsorted(time, t, side="right") - 1)
    h = time[k + 1] - time[k]
    s = (t - time[k]) / h
    if s == 0.0:
        return Setpoint(position[k].copy(), velocity[k].copy(), torque[k].copy())
    p0, p1, v0, v1 = position[k], position[k + 1], velocity[k] * h, velocity[k + 1] * h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    pos = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
    vel = (d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1) / h
    tau = (1 - s) * torque[k] + s * torque[k + 1]
    return Setpoint(pos, vel, tau)


def control(names: Sequence[str], setpoint: Setpoint, theta: np.ndarray, theta_dot: np.ndarray,
            motor: MotorModel, kp: np.ndarray, kd: np.ndarray, mode: str, output: str,
            pd_gain_scale: float = 1.0, voltage_limit: float = np.inf, current_limit: float = np.inf) -> MotorCommand:
    """One control step: the command for every motor.

    The voltage that will be applied (``output: voltage``) or that the drive will apply at the
    measured state (``impedance``) is limited to |u| <= voltage_limit and to the current limit at
    the measured speed, |u - k_v n_g theta_dot| <= R_a i_max; in impedance mode by trimming u_ff.
    """
    if mode == "feedforward_pd":
        ff = motor.voltage_for_torque(setpoint.torque, setpoint.velocity)
        gp, gd = kp, kd
    elif mode == "pd":
        ff = np.zeros_like(theta)
        gp, gd = kp * pd_gain_scale, kd * pd_gain_scale
    elif mode == "feedforward":
        ff = motor.voltage_for_torque(setpoint.torque, setpoint.velocity)
        gp, gd = np.zeros_like(kp), np.zeros_like(kd)
    else:
        raise ValueError(f"unknown control mode {mode!r}; valid: feedforward_pd, pd, feedforward")
    feedback = gp * (setpoint.position - theta) + gd * (setpoint.velocity - theta_dot)
    u = ff + feedback
    emf = motor.back_emf_constant * np.asarray(theta_dot)
    span = motor.motor.armature_resistance * current_limit
    low = np.maximum(-voltage_limit, emf - span)
    high = np.minimum(voltage_limit, emf + span)
    u_limited = np.clip(u, low, np.maximum(low, high))
    n = theta.shape[0]
    if output == "voltage":
        return MotorCommand(tuple(names), np.full(n, VOLTAGE, np.uint8), u_limited, np.zeros(n), np.zeros(n),
                            np.zeros(n), np.zeros(n), np.zeros(n))
    if output != "impedance":
        raise ValueError(f"unknown output {output!r}; valid: impedance, voltage")
    return MotorCommand(tuple(names), np.full(n, IMPEDANCE, np.uint8), np.zeros(n), setpoint.position.copy(),
                        setpoint.velocity.copy(), np.asarray(gp, float).copy(), np.asarray(gd, float).copy(),
                        ff + (u_limited - u))


def safe_command(names: Sequence[str]) -> MotorCommand:
    """Every drive at 0 V (short-circuit braking through the back-EMF)."""
    return MotorCommand.voltages(names, np.zeros(len(names)))


def voltage_mode_poles(motor: MotorModel, kp: float, kd: float, rate: float) -> np.ndarray:
    """Poles (z-plane) of one motor under PD computed at ``rate`` [Hz] and held (zero-order hold).

    Motor (output side): J theta_ddot = G (u - k_v n_g theta_dot) - D theta_dot, G = n_g k_t / R_a,
    J = n_g^2 (I_r + I_g), D = n_g^2 d_vg; u_k = -kp theta_k - kd theta_dot_k. The load spring is
    left out: it only adds stiffness, and the derivative gain is what limits the rate.
    """
    m = motor.motor
    g = m.torque_per_volt
    inertia = m.reflected_inertia
    damping = (g * motor.back_emf_constant + m.reflected_damping) / inertia
    a = np.array([[0.0, 1.0], [0.0, -damping]])
    b = np.array([[0.0], [g / inertia]])
    period = 1.0 / rate
    big = np.zeros((3, 3))
    big[:2, :2], big[:2, 2:] = a * period, b * period
    e = expm(big)
    phi, gamma = e[:2, :2], e[:2, 2:]
    closed = phi - gamma @ np.array([[kp, kd]])
    return np.linalg.eigvals(closed)


def check_voltage_mode_stability(names, motor: MotorModel, kp: np.ndarray, kd: np.ndarray, rate: float) -> None:
    """Raises ValueError naming each motor whose PD is unstable at ``rate`` in VOLTAGE mode."""
    problems = []
    for name, p, d in zip(names, kp, kd, strict=True):
        radius = float(np.max(np.abs(voltage_mode_poles(motor, p, d, rate))))
        if radius >= 1.0:
            needed = rate
            while needed < 1e7 and np.max(np.abs(voltage_mode_poles(motor, p, d, needed))) >= 1.0:
                needed *= 1.25
            problems.append(f"{name}: kp = {p:g} V/rad, kd = {d:g} V s/rad sampled at {rate:g} Hz gives a "
                            f"closed-loop pole at |z| = {radius:.2f} >= 1 (unstable); it needs about "
                            f"{needed / 1e3:.1f} kHz, or IMPEDANCE output (the drive closes the loop)")
    if problems:
        raise ValueError("VOLTAGE output refused:\n  " + "\n  ".join(problems))
