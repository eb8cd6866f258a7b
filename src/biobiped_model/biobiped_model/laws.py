"""The laws the plant applies beside MuJoCo, compiled (numba) and written once.

- :func:`cable_tension`, a ufunc: the tension-only linear spring cable (the planner's inverse uses
  it on arrays, the plant's compiled step on scalars);
- :func:`leg_elastic_torques`: eqs. 1-3 with 9-10 for a batch of leg states, compiled: the
  torques of the b-SEA and of every cable structure, from the leg's chain kinematics
  (:class:`biobiped_model.actuation.Actuation.elastic_torques` calls it for every caller, so the
  robot's driver can estimate tau_e,J from measured angles every control period);
- :func:`contact_point`: the paper's contact law at one point (documented in
  :mod:`biobiped_model.contact`), with its stick-slip state in and out;
- :func:`damped_cable_tension`: the same cable with viscous damping along it while taut, and
  :func:`guide_tension`, the friction of a cable over its guide (the simulated robot's; the
  planner's inverse neglects both, as the paper's does damping);
- :func:`drive_voltage` and :func:`armature_current`, ufuncs: the drive law a motor command asks
  for, saturated at the supply, and the armature's quasi-static electrics; :func:`current_weights`,
  the armature's current over a step with its inductance; :func:`current_window`, the voltages a
  drive whose current loop clamps |i| can apply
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
def damped_cable_tension(length, rest_length, stiffness, winding, rate, damping):
    """Tension of the cable spring with viscous damping along it [N]: k_e e + c e_dot while taut
    (e = ||l|| - L0 + r_M theta > 0), never negative; 0 while slack. ``rate``: e_dot [m/s],
    ``damping``: c [N s/m]. Equal to :func:`cable_tension` when c = 0."""
    tension = cable_tension(length, rest_length, stiffness, winding)
    if damping != 0.0 and length - rest_length + winding > 0.0:
        tension = tension + damping * rate
        if tension < 0.0:
            tension = 0.0
    return tension


@numba.njit(cache=True)
def guide_tension(tension, sliding, wrap_friction, slide_velocity):
    """The tension on the joint's side of a cable guide [N] when the spring's side carries
    ``tension`` (the capstan equation): T exp(mu phi tanh(v / v_s)). ``sliding``: v, the rate at
    which the joint's side pulls the cable out over the guide [m/s] (v > 0: the joint pulls against
    the spring, so its side carries more); ``wrap_friction``: mu phi, the friction coefficient times
    the angle of wrap [rad]; ``slide_velocity``: v_s, the speed over which the friction turns from
    one direction to the other [m/s]. Sliding fast, the ratio is exp(+-mu phi)."""
    if wrap_friction == 0.0 or tension == 0.0:
        return tension
    return tension * math.exp(wrap_friction * math.tanh(sliding / slide_velocity))


@numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def spring_tension(joint_tension, sliding, wrap_friction, slide_velocity):
    """The inverse of :func:`guide_tension`: the tension on the spring's side of a cable guide [N]
    when the joint's side must carry ``joint_tension`` while the cable slides at ``sliding`` (same
    sign convention): T_J exp(-mu phi tanh(v / v_s)). A ufunc (Step 2's inverse, on arrays)."""
    if wrap_friction == 0.0 or joint_tension == 0.0:
        return joint_tension
    return joint_tension * math.exp(-wrap_friction * math.tanh(sliding / slide_velocity))


@numba.njit(cache=True)
def current_window(theta_dot, back_emf_constant, resistance, current_limit, supply, current=0.0, decay=0.0):
    """The voltages [lo, hi] a drive applies over one step when its current loop keeps |i| <=
    current_limit and the supply bounds |u|. The current after the step is decay i0 + (1 - decay)
    (u - k_v n_g theta_dot) / R_a (:func:`current_step`; ``current``: i0, ``decay``: exp(-h L^-1 R_a),
    0 without inductance, where i = (u - k_v n_g theta_dot) / R_a). Where the back-EMF alone is
    beyond the supply plus the allowed drop, the window is the supply's edge on that side."""
    emf = back_emf_constant * theta_dot
    centre = emf - resistance * decay * current / (1.0 - decay)
    drop = resistance * current_limit / (1.0 - decay)
    lo = centre - drop if centre - drop > -supply else -supply
    hi = centre + drop if centre + drop < supply else supply
    if lo > hi:                      # emf - R I > supply (or the mirror): as near as the supply gets
        lo = hi = supply if centre > 0.0 else -supply
    return lo, hi


@numba.njit(cache=True)
def current_weights(inductance, resistance, step):
    """The armature's electrics over a step h of constant voltage u and speed (L di/dt = u - R_a i
    - k_v n_g theta_dot, solved exactly): with i_inf = (u - k_v n_g theta_dot) / R_a,

        i(h) = e i0 + (1 - e) i_inf,          e = exp(-h R_a / L)
        mean of i over the step = g i0 + (1 - g) i_inf,     g = (L / (R_a h)) (1 - e)
        mean of i^2 = i_inf^2 + 2 i_inf (i0 - i_inf) g + (i0 - i_inf)^2 g2,   g2 = (L / (2 R_a h)) (1 - e^2)

    Returns (e, g, g2); all 0 without inductance (the current follows the voltage at once)."""
    if inductance <= 0.0:
        return 0.0, 0.0, 0.0
    tau = inductance / resistance
    e = math.exp(-step / tau)
    return e, tau / step * (1.0 - e), tau / (2.0 * step) * (1.0 - e * e)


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


@numba.njit(cache=True)
def _segment_point(q, seg, px, pz, thigh, shank):
    """Position (x, z) from the hip of a point (px, pz) in segment ``seg``'s frame (0 trunk,
    1 thigh, 2 shank, 3 foot), the leg at joint angles ``q`` (hip, knee, ankle)."""
    x, z, a = 0.0, 0.0, 0.0
    offsets = (0.0, -thigh, -shank)
    for j in range(seg):
        c, s = math.cos(a), math.sin(a)
        x, z = x - s * offsets[j], z + c * offsets[j]    # the joint's position: R(a) (0, offset)
        a += q[j]
    c, s = math.cos(a), math.sin(a)
    return x + c * px - s * pz, z + s * px + c * pz


@numba.njit(cache=True)
def leg_elastic_torques(q, theta, thigh, shank, hip_stiffness, spool, cables, out):
    """tau_e,J of one leg per sample (eqs. 1-3, 9-10) into ``out`` (n, 3).

    ``q``, ``theta``: (n, 3) joint and motor angles [rad]. ``cables``: one row per cable structure:
    guide segment, guide x, z, fixation segment, fixation x, z, stiffness, rest length, winding
    motor (-1 passive, else the leg-local motor index), and the spanned joints as three 0/1 flags.
    """
    for i in range(q.shape[0]):
        qi = q[i]
        out[i, 0] = hip_stiffness * (theta[i, 0] - qi[0])
        out[i, 1] = 0.0
        out[i, 2] = 0.0
        for c in range(cables.shape[0]):
            row = cables[c]
            gx, gz = _segment_point(qi, int(row[0]), row[1], row[2], thigh, shank)
            fx, fz = _segment_point(qi, int(row[3]), row[4], row[5], thigh, shank)
            vx, vz = gx - fx, gz - fz
            length = math.sqrt(vx * vx + vz * vz)
            motor = int(row[8])
            winding = spool * theta[i, motor] if motor >= 0 else 0.0
            tension = cable_tension(length, row[7], row[6], winding)
            if tension == 0.0:
                continue
            dx, dz = vx / length, vz / length
            for j in range(3):
                if row[9 + j] != 0.0:
                    ox, oz = _segment_point(qi, j, 0.0, (0.0, -thigh, -shank)[j], thigh, shank)
                    out[i, j] += tension * ((fx - ox) * dz - (fz - oz) * dx)
