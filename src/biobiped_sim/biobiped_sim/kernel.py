"""The plant's physics step, compiled (numba).

One physics step is ``mj_step1`` (kinematics and velocities at the current state), the forces of
the u-SEA cables and of the paper's contact law (:mod:`biobiped_sim.laws`) evaluated on that state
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
import os

import llvmlite.binding
import mujoco
import numba

from biobiped_sim.laws import cable_tension, contact_point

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
