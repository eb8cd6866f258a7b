"""The laws the plant applies beside MuJoCo, compiled (numba) and written once.

- :func:`cable_tension`, a ufunc: the tension-only linear spring cable (the planner's inverse uses
  it on arrays, the plant's compiled step on scalars);
- :func:`contact_point`: the paper's contact law at one point (documented in
  :mod:`biobiped_model.contact`), with its stick-slip state in and out;
- :func:`drive_voltage` and :func:`armature_current`, ufuncs: the drive law a motor command asks
  for, saturated at the supply, and the armature's quasi-static electrics
  (:mod:`biobiped_model.motor` documents both; the plant's read-outs and messages use them).

No MuJoCo or rclpy import: the planner and the controller use these on their own. Compiled
functions are cached next to this file (numba's ``cache=True``).
"""

from __future__ import annotations

import math

import numba

VOLTAGE = 0      # motor command modes (biobiped_msgs/MotorCommands)
IMPEDANCE = 1


@numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def cable_tension(length, rest_length, stiffness, winding):
    """Tension of a tension-only linear spring cable [N]: k_e max(||l|| - L0 + r_M theta, 0).

    A ufunc: arrays broadcast. Args: geometric path length ||l(q)|| [m]; L0, the length at which
    the cable becomes taut with no winding [m]; k_e [N/m]; cable wound up by a motor, r_M theta [m]
    (0 for a passive structure).
    """
    elongation = length - rest_length + winding
    return stiffness * (0.0 if elongation < 0.0 else elongation)   # NaN stays NaN, like np.maximum


@numba.njit(cache=True)
def contact_point(params, x, z, x_dot, z_dot, anchor, sticking, in_contact, slip_velocity):
    """The paper's contact law at one point against z = 0 (see :mod:`biobiped_model.contact`).

    Args:
        params: k_c, lambda_c, k_fs, d_fs, mu_fs, mu_fk, v_stic.
        x, z, x_dot, z_dot: The point's position [m] and velocity [m/s], world frame.
        anchor, sticking, in_contact, slip_velocity: Its state before the step.

    Returns:
        (tangential force, normal force [N], and the state after the step).
    """
    k_c, lam, k_fs, d_fs, mu_s, mu_k, v_stic = params[0], params[1], params[2], params[3], params[4], params[5], params[6]
    depth = -z
    if depth <= 0.0:
        return 0.0, 0.0, anchor, sticking, False, 0.0
    normal = k_c * depth + lam * depth * -z_dot
    if not normal > 0.0:
        normal = 0.0
    if not in_contact:
        # touch-down: stick, anchored here
        anchor, sticking = x, True
    elif not sticking and (abs(x_dot) < v_stic or x_dot * slip_velocity < 0.0):
        # a slipping point that (almost) stopped or reversed sticks again, anchored here
        anchor, sticking = x, True
    tangential = -k_fs * (x - anchor) - d_fs * x_dot
    if sticking and abs(tangential) > mu_s * normal:
        sticking = False
    if sticking:
        slip_velocity = 0.0
    else:
        if x_dot != 0.0:
            direction = math.copysign(1.0, x_dot)
        elif tangential != 0.0:
            direction = -math.copysign(1.0, tangential)
        else:
            direction = 0.0
        tangential = -mu_k * normal * direction
        slip_velocity = x_dot
    return tangential, normal, anchor, sticking, True, slip_velocity


_DRIVE_ARGS = ", float64" * 9
@numba.vectorize([f"float64(uint8{_DRIVE_ARGS})", f"float64(int64{_DRIVE_ARGS})"], cache=True)
def drive_voltage(mode, voltage, position, velocity, kp, kd, feedforward, theta, theta_dot, supply):
    """The voltage a drive applies for its command and the measured motor state, saturated at
    +-supply [V]: ``voltage`` in VOLTAGE mode, u_ff + kp (theta_d - theta) + kd (theta_dot_d -
    theta_dot) in IMPEDANCE mode. A ufunc (arrays broadcast); NaN stays NaN, like np.clip."""
    if mode == IMPEDANCE:
        u = feedforward + kp * (position - theta) + kd * (velocity - theta_dot)
    else:
        u = voltage
    if u < -supply:
        return -supply
    if u > supply:
        return supply
    return u


@numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def armature_current(voltage, velocity, back_emf_constant, resistance):
    """Armature current i = (u - k_v n_g theta_dot) / R_a [A] (no inductance). A ufunc."""
    return (voltage - back_emf_constant * velocity) / resistance
