"""The control law (paper §3 Step 3) as pure functions of arrays, over its compiled form
(:mod:`biobiped_control.kernel`: written there once, for Python and for a loop in C).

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

from biobiped_control import kernel
from biobiped_model.motor import MotorCommand, MotorModel


@dataclasses.dataclass(frozen=True)
class Setpoint:
    position: np.ndarray     # theta_d (6,) [rad]
    velocity: np.ndarray     # theta_dot_d [rad/s]
    torque: np.ndarray       # tau_m,d [N m]


def sample(time: np.ndarray, position: np.ndarray, velocity: np.ndarray, torque: np.ndarray, t: float) -> Setpoint:
    """The trajectory at ``t`` [s]: cubic Hermite in position/velocity, linear in torque; held at the ends
    (:func:`biobiped_control.kernel.sample_into`)."""
    m = position.shape[1]
    pos, vel, tau = np.empty(m), np.empty(m), np.empty(m)
    kernel.sample_into(np.ascontiguousarray(time, float), np.ascontiguousarray(position, float),
                       np.ascontiguousarray(velocity, float), np.ascontiguousarray(torque, float), float(t), pos, vel, tau)
    return Setpoint(pos, vel, tau)


def law_params(motor: MotorModel, kp: np.ndarray, kd: np.ndarray, mode: str, output: str, pd_gain_scale: float = 1.0,
               voltage_limit: float = np.inf, current_limit: float = np.inf, q_low=None, q_high=None) -> np.ndarray:
    """The compiled law's ``params`` (:func:`biobiped_control.kernel.pack_params`) for ``motor``, the gains
    and the limits (joint limits open when not given)."""
    m = np.asarray(kp).size
    q_low = np.full(m, -np.inf) if q_low is None else q_low
    q_high = np.full(m, np.inf) if q_high is None else q_high
    return kernel.pack_params(motor.motor.armature_resistance, motor.back_emf_constant, motor.torque_per_amp,
                              voltage_limit, current_limit, mode, output, pd_gain_scale, kp, kd, q_low, q_high)


def as_command(names: Sequence[str], out: np.ndarray) -> MotorCommand:
    """The MotorCommand of a compiled law's ``out`` rows."""
    k = kernel
    return MotorCommand(tuple(names), out[k.OUT_MODE].astype(np.uint8), out[k.OUT_VOLTAGE].copy(),
                        out[k.OUT_POSITION].copy(), out[k.OUT_VELOCITY].copy(), out[k.OUT_KP].copy(),
                        out[k.OUT_KD].copy(), out[k.OUT_FEEDFORWARD].copy())


def control(names: Sequence[str], setpoint: Setpoint, theta: np.ndarray, theta_dot: np.ndarray,
            motor: MotorModel, kp: np.ndarray, kd: np.ndarray, mode: str, output: str,
            pd_gain_scale: float = 1.0, voltage_limit: float = np.inf, current_limit: float = np.inf) -> MotorCommand:
    """One control step: the command for every motor (:func:`biobiped_control.kernel.control_into`).

    The voltage that will be applied (``output: voltage``) or that the drive will apply at the
    measured state (``impedance``) is limited to |u| <= voltage_limit and to the current limit at
    the measured speed, |u - k_v n_g theta_dot| <= R_a i_max; in impedance mode by trimming u_ff.
    """
    params = law_params(motor, kp, kd, mode, output, pd_gain_scale, voltage_limit, current_limit)
    out = np.empty((kernel.ROWS, len(names)))
    f = np.ascontiguousarray
    kernel.control_into(f(setpoint.position, float), f(setpoint.velocity, float), f(setpoint.torque, float),
                        f(theta, float), f(theta_dot, float), params, out)
    return as_command(names, out)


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
