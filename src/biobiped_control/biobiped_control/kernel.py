"""The control law compiled (numba): the one implementation the Python controller and a compiled
loop both run.

:func:`command_into` is one control period of :class:`biobiped_control.controller.Controller`
after its trajectory has started: the state's guards (non-finite values, the joints' limits), the
trajectory's setpoint at ``t`` (:func:`sample_into`: cubic Hermite in position and velocity, linear
in torque, held at the ends) and the law (:func:`control_into`: the modes and outputs of
:mod:`biobiped_control.law`, the voltage and current limits). :data:`command_c` is the same function
with a C signature, for a loop written in C to call through its address
(``command_c.address``; layouts below), so that a compiled loop computes its commands with this
code, not a copy of it.

Layouts (float64, C order; m motors, n trajectory samples):

- ``params``: :data:`SCALARS` scalars (see the ``P_*`` indices), then kp (m), kd (m), the joints'
  low limits (m) and high limits (m) [rad];
- ``state``: q (m), q_dot (m), theta (m), theta_dot (m);
- ``out``: :data:`ROWS` rows of m: the MotorCommands message's arrays (``OUT_*``: mode as a float,
  voltage, position, velocity, kp, kd, feedforward voltage).

The status returned: :data:`OK`, :data:`NOT_FINITE` (a state value is NaN or infinite), or
``OUTSIDE + j`` (joint j beyond its limits); ``out`` then holds the safe command (every drive at
0 V, VOLTAGE mode).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from biobiped_model.laws import IMPEDANCE, VOLTAGE

# modes and outputs as the kernel takes them
FEEDFORWARD_PD, PD, FEEDFORWARD = 0, 1, 2
MODES = {"feedforward_pd": FEEDFORWARD_PD, "pd": PD, "feedforward": FEEDFORWARD}
OUTPUTS = {"impedance": IMPEDANCE, "voltage": VOLTAGE}

# params: the scalars
P_RESISTANCE, P_EMF, P_TORQUE_PER_AMP, P_VOLTAGE_LIMIT, P_CURRENT_LIMIT, P_MODE, P_OUTPUT, P_SCALE = range(8)
SCALARS = 8
# out: the rows
OUT_MODE, OUT_VOLTAGE, OUT_POSITION, OUT_VELOCITY, OUT_KP, OUT_KD, OUT_FEEDFORWARD = range(7)
ROWS = 7
# status
OK, NOT_FINITE, OUTSIDE = 0, -1, 1


def pack_params(resistance: float, back_emf_constant: float, torque_per_amp: float, voltage_limit: float,
                current_limit: float, mode: str, output: str, pd_gain_scale: float, kp, kd, q_low, q_high) -> np.ndarray:
    """The ``params`` array of the layout above (mode and output by their config names)."""
    if mode not in MODES:
        raise ValueError(f"unknown control mode {mode!r}; valid: {', '.join(MODES)}")
    if output not in OUTPUTS:
        raise ValueError(f"unknown output {output!r}; valid: {', '.join(OUTPUTS)}")
    scalars = [resistance, back_emf_constant, torque_per_amp, voltage_limit, current_limit, MODES[mode],
               OUTPUTS[output], pd_gain_scale]
    return np.ascontiguousarray(np.concatenate([np.asarray(scalars, float), *(np.asarray(a, float).ravel()
                                                                             for a in (kp, kd, q_low, q_high))]))


@numba.njit(cache=True)
def sample_into(time, position, velocity, torque, t, pos, vel, tau):
    """The trajectory at ``t`` [s] into pos, vel, tau: cubic Hermite in position/velocity (the
    sampled velocity is the interpolant's derivative), linear in torque; held at the ends (velocity
    0 outside the samples)."""
    n, m = position.shape
    if t <= time[0] or t >= time[n - 1]:
        k = 0 if t <= time[0] else n - 1
        outside = t < time[0] or t > time[n - 1]
        for j in range(m):
            pos[j] = position[k, j]
            vel[j] = 0.0 if outside else velocity[k, j]
            tau[j] = torque[k, j]
        return
    k = np.searchsorted(time, t, side="right") - 1
    h = time[k + 1] - time[k]
    s = (t - time[k]) / h
    if s == 0.0:
        for j in range(m):
            pos[j], vel[j], tau[j] = position[k, j], velocity[k, j], torque[k, j]
        return
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    for j in range(m):
        p0, p1, v0, v1 = position[k, j], position[k + 1, j], velocity[k, j] * h, velocity[k + 1, j] * h
        pos[j] = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
        vel[j] = (d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1) / h
        tau[j] = (1 - s) * torque[k, j] + s * torque[k + 1, j]


@numba.njit(cache=True)
def control_into(pos, vel, tau, theta, theta_dot, params, out):
    """One step of the law for the setpoint (pos, vel, tau) and the measured motor state into
    ``out``. The voltage that will be applied (VOLTAGE output) or that the drive will apply at the
    measured state (IMPEDANCE) is limited to |u| <= the voltage limit and to the current limit at
    the measured speed, |u - k_v n_g theta_dot| <= R_a i_max; in impedance mode by trimming u_ff."""
    m = pos.shape[0]
    resistance, emf_k, per_amp = params[P_RESISTANCE], params[P_EMF], params[P_TORQUE_PER_AMP]
    v_limit, i_limit = params[P_VOLTAGE_LIMIT], params[P_CURRENT_LIMIT]
    mode, output, scale = int(params[P_MODE]), int(params[P_OUTPUT]), params[P_SCALE]
    kp0, kd0 = SCALARS, SCALARS + m
    span = resistance * i_limit
    for j in range(m):
        if mode == PD:
            ff = 0.0
            gp, gd = params[kp0 + j] * scale, params[kd0 + j] * scale
        else:
            ff = resistance * (tau[j] / per_amp) + emf_k * vel[j]
            if mode == FEEDFORWARD:
                gp, gd = 0.0, 0.0
            else:
                gp, gd = params[kp0 + j], params[kd0 + j]
        u = ff + (gp * (pos[j] - theta[j]) + gd * (vel[j] - theta_dot[j]))
        emf = emf_k * theta_dot[j]
        low = max(-v_limit, emf - span)
        high = max(low, min(v_limit, emf + span))
        limited = min(max(u, low), high)
        if output == VOLTAGE:
            out[OUT_MODE, j], out[OUT_VOLTAGE, j] = VOLTAGE, limited
            out[OUT_POSITION, j] = out[OUT_VELOCITY, j] = out[OUT_KP, j] = out[OUT_KD, j] = 0.0
            out[OUT_FEEDFORWARD, j] = 0.0
        else:
            out[OUT_MODE, j], out[OUT_VOLTAGE, j] = IMPEDANCE, 0.0
            out[OUT_POSITION, j], out[OUT_VELOCITY, j] = pos[j], vel[j]
            out[OUT_KP, j], out[OUT_KD, j] = gp, gd
            out[OUT_FEEDFORWARD, j] = ff + (limited - u)


@numba.njit(cache=True)
def safe_into(out):
    """The safe command into ``out``: every drive at 0 V (short-circuit braking)."""
    out[:, :] = 0.0
    out[OUT_MODE, :] = VOLTAGE


@numba.njit(cache=True)
def command_into(time, position, velocity, torque, t, state, params, out):
    """One control period at trajectory time ``t`` [s] for ``state`` (q, q_dot, theta, theta_dot)
    into ``out``; returns the status (module doc)."""
    m = position.shape[1]
    for i in range(4 * m):
        if not np.isfinite(state[i]):
            safe_into(out)
            return NOT_FINITE
    low0, high0 = SCALARS + 2 * m, SCALARS + 3 * m
    for j in range(m):
        if state[j] < params[low0 + j] or state[j] > params[high0 + j]:
            safe_into(out)
            return OUTSIDE + j
    pos, vel, tau = np.empty(m), np.empty(m), np.empty(m)
    sample_into(time, position, velocity, torque, t, pos, vel, tau)
    control_into(pos, vel, tau, state[2 * m:3 * m], state[3 * m:4 * m], params, out)
    return OK


#: int32 command_c(const double *time, int64 n, const double *position, const double *velocity,
#:                 const double *torque, double t, const double *state, const double *params,
#:                 int64 m, double *out): :func:`command_into` on raw buffers (position, velocity,
#:                 torque: n x m; state 4m; params SCALARS + 4m; out ROWS x m).
COMMAND_C_SIGNATURE = types.int32(types.CPointer(types.float64), types.int64, types.CPointer(types.float64),
                                  types.CPointer(types.float64), types.CPointer(types.float64), types.float64,
                                  types.CPointer(types.float64), types.CPointer(types.float64), types.int64,
                                  types.CPointer(types.float64))


@numba.cfunc(COMMAND_C_SIGNATURE, cache=True, nopython=True)
def command_c(time, n, position, velocity, torque, t, state, params, m, out):
    return command_into(numba.carray(time, (n,)), numba.carray(position, (n, m)), numba.carray(velocity, (n, m)),
                        numba.carray(torque, (n, m)), t, numba.carray(state, (4 * m,)),
                        numba.carray(params, (SCALARS + 4 * m,)), numba.carray(out, (ROWS, m)))
