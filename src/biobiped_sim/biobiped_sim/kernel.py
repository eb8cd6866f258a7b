"""The plant's physics step, compiled (numba).

One physics step is ``mj_step1`` (kinematics and velocities at the current state), the forces of
the u-SEA cables and of the paper's contact law (:mod:`biobiped_model.laws`) evaluated on that state
and applied as generalized forces, then ``mj_step2`` (drives, acceleration, integration), and the
drives' energy counters. :class:`biobiped_sim.plant.Plant` keeps the arrays and calls
:func:`advance`.

MuJoCo is called through its C library (the same ``libmujoco`` the ``mujoco`` module loaded), on
the addresses of the ``MjModel``/``MjData`` the plant owns and of their buffers, which MuJoCo does
not move. Compiled functions are cached next to this file (numba's ``cache=True``): the first
process to step a plant compiles them (a few seconds), the rest load them.
"""

from __future__ import annotations

import glob
import math
import os

import llvmlite.binding
import mujoco
import numba

from biobiped_model.laws import IMPEDANCE, VOLTAGE, armature_current, cable_tension, contact_point, drive_voltage

_LIBRARY = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
if not _LIBRARY:
    raise ImportError(f"no libmujoco.so* beside {mujoco.__file__}: the compiled plant step needs MuJoCo's C library")
# MuJoCo's C functions, bound by symbol name (so the compiled functions can be cached): the
# library the mujoco module loaded, made visible to numba's linker.
llvmlite.binding.load_library_permanently(_LIBRARY[0])
_POINTER = numba.types.uint64        # addresses are passed as integers (x86-64 / aarch64 ABI)
_mj_step1 = numba.types.ExternalFunction("mj_step1", numba.types.void(_POINTER, _POINTER))
_mj_step2 = numba.types.ExternalFunction("mj_step2", numba.types.void(_POINTER, _POINTER))
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target[nv])
_mj_apply_ft = numba.types.ExternalFunction(
    "mj_applyFT", numba.types.void(_POINTER, _POINTER, _POINTER, _POINTER, _POINTER, numba.types.int32, _POINTER))


@numba.njit(cache=True)
def prepare(m, d, mj, usea, contact, joint, out):
    """mj_step1 and the explicit forces on the state it computed (into ``qfrc_applied``).

    ``mj``: views of MjData (qpos, qvel, ten_length, ten_J, site_xpos, sensordata, qfrc_applied);
    ``usea``: tendon ids, motor qpos and dof, rest lengths, stiffnesses, spool radius, rigid flag,
    the tendon Jacobian's entries, columns and owning u-SEA; ``contact``: on flag, law parameters,
    sites, velocity addresses, bodies, a zero 3-vector, the state (anchor, sticking, in contact,
    slip velocity) and the pending state it writes; ``joint``: the rigid model's joint PD (on flag,
    rows q_d, q_dot_d, kp, kd, ff; qpos and dof indices); ``out``: u-SEA tensions, their
    generalized force, the contact's generalized force, the contact forces (n, 3), the joint PD's.
    """
    qpos, qvel, ten_length, ten_j, site_xpos, sensordata, qfrc_applied = mj
    tendon, motor_qpos, motor_dof, rest, stiffness, spool, rigid, entries, cols, owner = usea
    on, params, sites, vel_adr, bodies, zero3, state, pending = contact
    pd_on, pd, joint_qpos, joint_dof = joint
    tension, usea_qfrc, contact_qfrc, contact_force, joint_qfrc = out
    _mj_step1(m, d)
    # u-SEA cables: MuJoCo's path length and moment arms, the shared cable law; generalized
    # force -F dL/dq, and -r_M F on the motor
    for k in range(tendon.size):
        tension[k] = cable_tension(ten_length[tendon[k]], rest[k], stiffness[k], spool * qpos[motor_qpos[k]])
        if rigid:
            tension[k] = tension[k] * 0.0
    usea_qfrc[:] = 0.0
    for e in range(entries.size):
        usea_qfrc[cols[e]] += tension[owner[e]] * ten_j[entries[e]]
    for v in range(usea_qfrc.size):
        usea_qfrc[v] = -usea_qfrc[v]
    for k in range(tendon.size):
        usea_qfrc[motor_dof[k]] -= spool * tension[k]
    # the paper's contact law, per point
    contact_qfrc[:] = 0.0
    if on:
        anchor, sticking, in_contact, slip = state
        p_anchor, p_sticking, p_in_contact, p_slip = pending
        for i in range(sites.size):
            s, a = sites[i], vel_adr[i]
            ft, fn, p_anchor[i], p_sticking[i], p_in_contact[i], p_slip[i] = contact_point(
                params, site_xpos[s, 0], site_xpos[s, 2], sensordata[a], sensordata[a + 2],
                anchor[i], sticking[i], in_contact[i], slip[i])
            contact_force[i, 0], contact_force[i, 1], contact_force[i, 2] = ft, 0.0, fn
        row = contact_force.shape[1] * 8
        for i in range(sites.size):
            if contact_force[i, 2] != 0.0:
                _mj_apply_ft(m, d, contact_force.ctypes.data + i * row, zero3.ctypes.data,
                             site_xpos.ctypes.data + sites[i] * site_xpos.shape[1] * 8, bodies[i],
                             contact_qfrc.ctypes.data)
    if pd_on:
        for j in range(joint_dof.size):
            v = joint_dof[j]
            joint_qfrc[v] = pd[4, j] + pd[2, j] * (pd[0, j] - qpos[joint_qpos[j]]) + pd[3, j] * (pd[1, j] - qvel[v])
    for v in range(qfrc_applied.size):
        qfrc_applied[v] = usea_qfrc[v] + contact_qfrc[v] + joint_qfrc[v]


@numba.njit(cache=True)
def advance(steps, finish, flags, m, d, mj, usea, contact, joint, out, drives, counters):
    """``steps`` physics steps; with ``finish``, the state after the last one prepared.

    ``flags``: [prepared, contact state pending] (updated); ``drives``: actuator_force, drive and
    back-EMF actuator ids, volts per N m (torque per volt), N m per A, R_a, physics step;
    ``counters``: torque sum, energy, copper loss, current of the last step, per motor (updated).
    The other arguments are :func:`prepare`'s.
    """
    actuator_force, drive_ids, emf_ids, per_volt, per_amp, resistance, dt = drives
    torque_sum, energy, copper, current = counters
    state, pending = contact[6], contact[7]
    for _ in range(steps):
        if not flags[0]:
            prepare(m, d, mj, usea, contact, joint, out)
            flags[0], flags[1] = True, contact[0]
        if flags[1]:
            state[0][:] = pending[0]
            state[1][:] = pending[1]
            state[2][:] = pending[2]
            state[3][:] = pending[3]
            flags[1] = False
        _mj_step2(m, d)
        flags[0] = False
        # electrical energy of the step, from the drive torques MuJoCo applied over it
        for j in range(drive_ids.size):
            drive = actuator_force[drive_ids[j]]
            voltage = drive / per_volt
            torque = drive + actuator_force[emf_ids[j]]
            torque_sum[j] += torque
            current[j] = torque / per_amp
            energy[j] += voltage * current[j] * dt
            copper[j] += resistance * current[j] * current[j] * dt
    if finish and not flags[0]:
        prepare(m, d, mj, usea, contact, joint, out)
        flags[0], flags[1] = True, contact[0]



@numba.njit(cache=True)
def readout(qpos, qvel, qfrc_passive, ten_length, xpos, usea_qfrc, joint_qfrc, contact_force, mode, command,
            energy, ints, floats, out):
    """Everything the state messages carry, into ``out`` (layout: :meth:`Plant.readout_layout`):
    q, q_dot, tau_e,J; theta, theta_dot, u, i, tau_m, energy; per structure elongation, force,
    slack (1.0 / 0.0); per foot in contact (1.0 / 0.0) and force (x, y, z); trunk height and
    vertical velocity. The quantities of the plant's read-out methods, by the same laws.

    ``ints``: counts (joints, motors, b-SEAs, cables), trunk body, base dof (-1: none), then joint
    qpos, joint dof; motor qpos, motor dof; b-SEA rows, motor qpos, joint qpos; cable rows, MuJoCo
    tendons, winding motor qpos (-1: passive). ``floats``: supply, k_v n_g, R_a, n_g k_t, the
    b-SEA stiffness, spool radius, then the cables' rest lengths and stiffnesses. ``command``:
    rows voltage, position, velocity, kp, kd, feedforward voltage; ``contact_force``: (heel, toe)
    per foot, (n, 3).
    """
    n_j, n_m, n_h, n_c, trunk, base_dof = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    supply, back_emf, resistance, per_amp, k_hip, spool = (floats[0], floats[1], floats[2], floats[3],
                                                           floats[4], floats[5])
    at, o = 6, 0
    for j in range(n_j):
        q, v = ints[at + j], ints[at + n_j + j]
        out[o + j] = qpos[q]
        out[o + n_j + j] = qvel[v]
        out[o + 2 * n_j + j] = qfrc_passive[v] + usea_qfrc[v] + joint_qfrc[v]
    at, o = at + 2 * n_j, o + 3 * n_j
    for k in range(n_m):
        theta, theta_dot = qpos[ints[at + k]], qvel[ints[at + n_m + k]]
        u = drive_voltage(mode[k], command[0, k], command[1, k], command[2, k], command[3, k], command[4, k],
                          command[5, k], theta, theta_dot, supply)
        i = armature_current(u, theta_dot, back_emf, resistance)
        out[o + k] = theta
        out[o + n_m + k] = theta_dot
        out[o + 2 * n_m + k] = u
        out[o + 3 * n_m + k] = i
        out[o + 4 * n_m + k] = per_amp * i
        out[o + 5 * n_m + k] = energy[k]
    at, o = at + 2 * n_m, o + 6 * n_m
    n_t = n_h + n_c
    for h in range(n_h):
        row = ints[at + h]
        elongation = qpos[ints[at + n_h + h]] - qpos[ints[at + 2 * n_h + h]]
        out[o + row] = elongation
        out[o + n_t + row] = k_hip * elongation
        out[o + 2 * n_t + row] = 0.0
    at += 3 * n_h
    for c in range(n_c):
        row, tendon, winding_qpos = ints[at + c], ints[at + n_c + c], ints[at + 2 * n_c + c]
        rest, stiffness = floats[6 + c], floats[6 + n_c + c]
        winding = spool * qpos[winding_qpos] if winding_qpos >= 0 else 0.0
        elongation = ten_length[tendon] - rest + winding
        out[o + row] = elongation
        out[o + n_t + row] = cable_tension(ten_length[tendon], rest, stiffness, winding)
        out[o + 2 * n_t + row] = 1.0 if elongation <= 0.0 else 0.0
    o += 3 * n_t
    n_f = contact_force.shape[0] // 2
    for f in range(n_f):
        touching = False
        for p in range(2 * f, 2 * f + 2):
            if abs(contact_force[p, 0]) + abs(contact_force[p, 1]) + abs(contact_force[p, 2]) > 0.0:
                touching = True
        out[o + f] = 1.0 if touching else 0.0
        for a in range(3):
            out[o + n_f + 3 * f + a] = contact_force[2 * f, a] + contact_force[2 * f + 1, a]
    o += 4 * n_f
    out[o] = xpos[trunk, 2]
    out[o + 1] = qvel[base_dof] if base_dof >= 0 else 0.0


@numba.njit(cache=True)
def load_drives(mode, command, drive_ids, torque_per_volt, ctrl, biasprm):
    """The drives' MuJoCo actuators for the commands in force (see :mod:`biobiped_sim.plant`):
    control u_ff + kp theta_d + kd theta_dot_d (IMPEDANCE) or the voltage (VOLTAGE), bias
    -kp theta - kd theta_dot, all times the actuator's gain. ``command``: rows voltage, position,
    velocity, kp, kd, feedforward voltage."""
    for k in range(drive_ids.size):
        a = drive_ids[k]
        if mode[k] == IMPEDANCE:
            ctrl[a] = command[5, k] + command[3, k] * command[1, k] + command[4, k] * command[2, k]
            biasprm[a, 1] = -torque_per_volt * command[3, k]
            biasprm[a, 2] = -torque_per_volt * command[4, k]
        else:
            ctrl[a] = command[0, k]
            biasprm[a, 1] = 0.0
            biasprm[a, 2] = 0.0


@numba.njit(cache=True)
def healthy(qpos, qvel, warnings):
    """Finite state and no MuJoCo warning counted (``warnings``: MjData's warning counts)."""
    for x in qpos:
        if not math.isfinite(x):
            return False
    for x in qvel:
        if not math.isfinite(x):
            return False
    for n in warnings:
        if n != 0:
            return False
    return True


@numba.njit(cache=True)
def apply_command(rows, mode, values, cmd_mode, cmd_values):
    """Validates commands for the motors ``rows`` (``values``: rows voltage, position, velocity,
    kp, kd, feedforward voltage) and, if all are valid, puts them into the commands in force.

    Returns (0, 0, 0) when applied, else nothing is applied and it returns (1, 0, motor) for an
    unknown mode or (2, value row, motor) for a non-finite value (the first found)."""
    for k in range(rows.size):
        if mode[k] != VOLTAGE and mode[k] != IMPEDANCE:
            return 1, 0, k
    for f in range(values.shape[0]):
        for k in range(rows.size):
            if not math.isfinite(values[f, k]):
                return 2, f, k
    for k in range(rows.size):
        cmd_mode[rows[k]] = mode[k]
        for f in range(values.shape[0]):
            cmd_values[f, rows[k]] = values[f, k]
    return 0, 0, 0
