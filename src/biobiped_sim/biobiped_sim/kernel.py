"""The plant's physics step, compiled (numba), and the named records it works on.

One physics step is ``mj_step1`` (kinematics and velocities at the current state), the forces of
the u-SEA cables and of the paper's contact law (:mod:`biobiped_model.laws`) evaluated on that state
and applied as generalized forces, then ``mj_step2`` (drives, acceleration, integration), and the
drives' energy counters. :class:`biobiped_sim.plant.Plant` keeps the arrays and calls
:func:`advance`.

The compiled functions take named records (``typing.NamedTuple``, which numba compiles as
tuples with named fields): :class:`MjViews` (MjData's buffers), :class:`Cables` (the u-SEA set-up),
:class:`ContactLaw` and :class:`ContactState`, :class:`JointPD`, :class:`Forces`, :class:`Drives`,
:class:`Counters`, :class:`Commands`, :class:`ReadoutIndex`. Each record's fields are typed and
documented below; a record built with another array dtype compiles a second specialization
instead of misreading memory. :func:`bind` resolves a function's compiled specialization for a
plant's argument types once, so that a per-period call skips numba's argument typing.

MuJoCo is called through its C library (the same ``libmujoco`` the ``mujoco`` module loaded), on
the addresses of the ``MjModel``/``MjData`` the plant owns and of their buffers, which MuJoCo does
not move. Compiled functions are cached next to this file (numba's ``cache=True``): the first
process to step a plant compiles them (a few seconds), the rest load them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from biobiped_model.laws import (
    IMPEDANCE,
    VOLTAGE,
    armature_current,
    cable_tension,
    contact_point,
    current_window,
    damped_cable_tension,
    drive_voltage,
    guide_tension,
)
from biobiped_sim.mujoco_c import mj_apply_ft, mj_step1, mj_step2


# ----------------------------------------------------------------------------- records
class MjViews(NamedTuple):
    """Views of the plant's MjData buffers (MuJoCo does not move them)."""

    qpos: np.ndarray            # (nq,)
    qvel: np.ndarray            # (nv,)
    ten_length: np.ndarray      # (ntendon,)
    ten_velocity: np.ndarray    # (ntendon,)
    ten_J: np.ndarray           # sparse tendon Jacobian entries, flat
    site_xpos: np.ndarray       # (nsite, 3)
    sensordata: np.ndarray      # (nsensordata,): the contact points' linear velocities
    qfrc_applied: np.ndarray    # (nv,): where the explicit forces go
    qfrc_passive: np.ndarray    # (nv,): MuJoCo's springs (b-SEA, passive tendons)
    xpos: np.ndarray            # (nbody, 3)
    actuator_force: np.ndarray  # (nu,)


class Cables(NamedTuple):
    """The cable structures, u-SEAs (VAS, SOL) and passive (PL, TA; RF, BF, GAS when attached),
    whose force the plant adds: F = cable_tension(||l(q)||, L0, k, r_M theta) on the spring (theta
    = 0 for a passive one), damped while taut; a u-SEA's joint side carries guide_tension of it."""

    tendon: np.ndarray          # int64 (n,): MuJoCo tendon of each cable path
    motor_qpos: np.ndarray      # int64 (n,): qpos address of its winding motor, -1 for a passive cable
    motor_dof: np.ndarray       # int64 (n,): dof of that motor, -1 for a passive cable
    rest_length: np.ndarray     # float64 (n,): L0 [m]
    stiffness: np.ndarray       # float64 (n,): k_e [N/m]
    spool_radius: float         # r_M [m]
    damping: float              # c along the cable while taut [N s/m] (the robot's; 0 in the model)
    wrap_friction: float        # mu phi of a u-SEA's guide (the robot's; 0 in the model)
    slide_velocity: float       # v_s of the guide friction [m/s]
    rigid: bool                 # the rigid model (Step 1): no cable force
    jac_entry: np.ndarray       # int64: where each cable's Jacobian entries sit in MjData.ten_J
    jac_col: np.ndarray         # int64: the dof of each entry
    jac_owner: np.ndarray       # int64: the cable each entry belongs to


class ContactLaw(NamedTuple):
    """The paper's contact law at the contact points (heel, toe per foot)."""

    on: bool                    # contact.model == "paper"
    params: np.ndarray          # float64 (7,): k_c, lambda_c, k_fs, d_fs, mu_fs, mu_fk, v_stic
    site: np.ndarray            # int64 (n,): the points' sites
    velocity_adr: np.ndarray    # int64 (n,): sensordata address of each point's linear velocity
    body: np.ndarray            # int32 (n,): the body each point is on
    zero3: np.ndarray           # float64 (3,): zeros (no contact torque)


class ContactState(NamedTuple):
    """Per contact point: stick anchor [m], sticking, in contact, slip velocity [m/s]."""

    anchor: np.ndarray          # float64 (n,)
    sticking: np.ndarray        # bool (n,)
    in_contact: np.ndarray      # bool (n,)
    slip_velocity: np.ndarray   # float64 (n,)


class JointPD(NamedTuple):
    """The rigid model's joint drive (Step 1): tau = ff + kp (q_d - q) + kd (q_dot_d - q_dot)."""

    on: bool
    setpoint: np.ndarray        # float64 (5, joints): rows q_d, q_dot_d, kp, kd, ff
    qpos: np.ndarray            # int64 (joints,)
    dof: np.ndarray             # int64 (joints,)


class Forces(NamedTuple):
    """The explicit forces of the current state (written by :func:`prepare`)."""

    tension: np.ndarray         # (cables,): on the spring's (the motor's) side [N]
    joint_tension: np.ndarray   # (cables,): on the joint's side of the guide [N]
    cable_qfrc: np.ndarray      # (nv,): the cables' generalized force
    contact_qfrc: np.ndarray    # (nv,): the contact law's generalized force
    contact_force: np.ndarray   # (points, 3): the ground reaction force at each point, world [N]
    joint_qfrc: np.ndarray      # (nv,): the joint PD's (rigid model)


class Drives(NamedTuple):
    """The motors' MuJoCo actuators, the drives' current loop, and the constants of their energy counters.

    The armature current is a state (the winding's inductance L, :func:`biobiped_model.laws.current_weights`):
    over a step, its mean is lag i0 + (1 - lag) i_inf with i_inf = (u - k_v n_g theta_dot) / R_a. The
    actuators carry the (1 - lag) part (gain and back-EMF times ``share`` = 1 - lag, so that MuJoCo
    still integrates the velocity feedback implicitly), :func:`prepare` adds lag n_g k_t i0 on the
    motor explicitly. Without inductance lag = decay = 0: the current follows the voltage at once."""

    drive_id: np.ndarray        # int64 (motors,): the drive actuator (u_ff + PD, as a torque)
    emf_id: np.ndarray          # int64 (motors,): the back-EMF actuator
    torque_per_volt: float      # n_g k_t / R_a [N m/V] (the actuators' gain is share times it)
    torque_per_amp: float       # n_g k_t [N m/A]
    resistance: float           # R_a [Ohm]
    dt: float                   # physics step [s]
    limit_current: bool         # the current loop clamps |i| (the drive actuator's force range, set every step)
    current_limit: float        # [A]
    back_emf: float             # k_v n_g [V s/rad]
    supply: float               # [V]
    motor_dof: np.ndarray       # int64 (motors,)
    forcerange: np.ndarray      # MjModel.actuator_forcerange (nu, 2), updated in place
    share: float                # 1 - lag: the part of the step's mean current that follows this step's voltage
    lag: float                  # g of current_weights
    lag2: float                 # g2 of current_weights (the mean of i^2)
    decay: float                # e of current_weights
    current: np.ndarray         # float64 (motors,): the armature current now (the state) [A]
    biasprm: np.ndarray         # MjModel.actuator_biasprm (nu, 10): the actuators' velocity gains (column 2)
    start_velocity: np.ndarray  # float64 (motors,): scratch, the motors' speed before the step
    friction: np.ndarray        # float64 (motors,): the transmission's Coulomb friction at no load [N m]
    load_friction: float        # 1 - the gearhead's efficiency: its Coulomb friction per N m of motor torque
    frictionloss: np.ndarray    # MjModel.dof_frictionloss (nv,), updated in place


class Counters(NamedTuple):
    """Per motor, updated every physics step; the sums since the period started (the plant zeroes
    them at the start of each :meth:`~biobiped_sim.plant.Plant.advance`): what the drive reports
    for the period is their mean, as a real drive's sampled, averaged u and i."""

    torque_sum: np.ndarray      # sum of the steps' mean output torques [N m]
    energy: np.ndarray          # electrical energy, the integral of u i [J]
    copper_loss: np.ndarray     # the integral of R_a i^2 [J]
    current: np.ndarray         # the last step's mean armature current [A]
    voltage_sum: np.ndarray     # sum of the steps' applied voltages [V]
    current_sum: np.ndarray     # sum of the steps' mean currents [A]
    steps: np.ndarray           # int64 (1,): steps summed
    state_current: np.ndarray   # Drives.current (the same array): the armature current now [A]


class Commands(NamedTuple):
    """The commands in force, per motor."""

    mode: np.ndarray            # uint8 (motors,): VOLTAGE or IMPEDANCE
    values: np.ndarray          # float64 (6, motors): rows voltage, position, velocity, kp, kd, feedforward voltage


class ReadoutIndex(NamedTuple):
    """Where :func:`readout` finds each quantity, and the constants of its laws."""

    joint_qpos: np.ndarray      # int64 (joints,)
    joint_dof: np.ndarray       # int64 (joints,)
    motor_qpos: np.ndarray      # int64 (motors,)
    motor_dof: np.ndarray       # int64 (motors,)
    hip_row: np.ndarray         # int64: the b-SEAs' rows among the structures
    hip_motor_qpos: np.ndarray  # int64: their motors' qpos
    hip_joint_qpos: np.ndarray  # int64: their joints' qpos
    cable_row: np.ndarray       # int64: the cable structures' rows (u-SEAs and passive springs)
    cable_tendon: np.ndarray    # int64: their MuJoCo tendons
    cable_winding: np.ndarray   # int64: qpos of the winding motor, -1 for a passive spring
    cable_rest: np.ndarray      # float64: L0 [m]
    cable_stiffness: np.ndarray  # float64: k [N/m]
    trunk_body: int
    base_dof: int               # -1: no vertical slide
    supply: float               # [V]
    back_emf: float             # k_v n_g [V s/rad]
    resistance: float           # R_a [Ohm]
    torque_per_amp: float       # n_g k_t [N m/A]
    hip_stiffness: float        # the b-SEA's [N m/rad]
    spool_radius: float         # r_M [m]
    joint_damping: float        # the joints' own viscous damping, not a structure's: left out of tau_e,J [N m s/rad]
    limit_current: bool         # the drives clamp |i| at current_limit
    current_limit: float        # [A]
    decay: float                # Drives.decay (0: no inductance)


def bind(function, *args):
    """The compiled entry point of ``function`` (a numba dispatcher) for the types of ``args``,
    loaded from the cache or compiled now. Calling it skips the dispatcher's argument typing
    (microseconds per call); the caller must pass arguments of exactly these types, which a
    :class:`~biobiped_sim.plant.Plant` does: it owns the arrays and never changes their dtypes."""
    signature = tuple(numba.typeof(a) for a in args)
    function.compile(signature)
    return function.overloads[signature].entry_point


# ----------------------------------------------------------------------------- the step
@numba.njit(cache=True)
def prepare(m, d, mj, cables, law, state, pending, pd, forces, drives):
    """mj_step1 and the explicit forces on the state it computed (into ``mj.qfrc_applied``); the
    contact law writes the state after this step into ``pending``; with a current limit, the drives'
    force range for this step (the voltages that keep |i| within it at this state's velocity)."""
    qpos, qvel, ten_length, ten_j, site_xpos, sensordata = (mj.qpos, mj.qvel, mj.ten_length, mj.ten_J, mj.site_xpos,
                                                            mj.sensordata)
    tension, joint_tension, cable_qfrc, contact_qfrc = (forces.tension, forces.joint_tension, forces.cable_qfrc,
                                                        forces.contact_qfrc)
    contact_force, joint_qfrc = forces.contact_force, forces.joint_qfrc
    tendon, motor_qpos, motor_dof = cables.tendon, cables.motor_qpos, cables.motor_dof
    rest, stiffness, spool, cable_damping = cables.rest_length, cables.stiffness, cables.spool_radius, cables.damping
    entry, col, owner = cables.jac_entry, cables.jac_col, cables.jac_owner
    mj_step1(m, d)
    # cables: MuJoCo's path length and moment arms, the shared cable laws; generalized force
    # -F_joint dL/dq on the joints, and -r_M F on a u-SEA's motor
    for k in range(tendon.size):
        wound = motor_qpos[k] >= 0
        winding = spool * qpos[motor_qpos[k]] if wound else 0.0
        if cable_damping == 0.0:
            tension[k] = cable_tension(ten_length[tendon[k]], rest[k], stiffness[k], winding)
        else:
            rate = mj.ten_velocity[tendon[k]] + (spool * qvel[motor_dof[k]] if wound else 0.0)
            tension[k] = damped_cable_tension(ten_length[tendon[k]], rest[k], stiffness[k], winding, rate,
                                              cable_damping)
        if cables.rigid:
            tension[k] = tension[k] * 0.0
        joint_tension[k] = (guide_tension(tension[k], mj.ten_velocity[tendon[k]], cables.wrap_friction,
                                          cables.slide_velocity) if wound else tension[k])
    cable_qfrc[:] = 0.0
    for e in range(entry.size):
        cable_qfrc[col[e]] += joint_tension[owner[e]] * ten_j[entry[e]]
    for v in range(cable_qfrc.size):
        cable_qfrc[v] = -cable_qfrc[v]
    for k in range(tendon.size):
        if motor_qpos[k] >= 0:
            cable_qfrc[motor_dof[k]] -= spool * tension[k]
    # the paper's contact law, per point
    contact_qfrc[:] = 0.0
    if law.on:
        sites, vel_adr, params = law.site, law.velocity_adr, law.params
        anchor, sticking, in_contact, slip = state.anchor, state.sticking, state.in_contact, state.slip_velocity
        p_anchor, p_sticking, p_in_contact, p_slip = (pending.anchor, pending.sticking, pending.in_contact,
                                                      pending.slip_velocity)
        for i in range(sites.size):
            s, a = sites[i], vel_adr[i]
            ft, fn, p_anchor[i], p_sticking[i], p_in_contact[i], p_slip[i] = contact_point(
                params, site_xpos[s, 0], site_xpos[s, 2], sensordata[a], sensordata[a + 2],
                anchor[i], sticking[i], in_contact[i], slip[i])
            contact_force[i, 0], contact_force[i, 1], contact_force[i, 2] = ft, 0.0, fn
        row = contact_force.shape[1] * 8
        for i in range(sites.size):
            if contact_force[i, 2] != 0.0:
                mj_apply_ft(m, d, contact_force.ctypes.data + i * row, law.zero3.ctypes.data,
                             site_xpos.ctypes.data + sites[i] * site_xpos.shape[1] * 8, law.body[i],
                             contact_qfrc.ctypes.data)
    if pd.on:
        sp, joint_qpos, joint_dof = pd.setpoint, pd.qpos, pd.dof
        for j in range(joint_dof.size):
            v = joint_dof[j]
            joint_qfrc[v] = sp[4, j] + sp[2, j] * (sp[0, j] - qpos[joint_qpos[j]]) + sp[3, j] * (sp[1, j] - qvel[v])
    qfrc_applied = mj.qfrc_applied
    for v in range(qfrc_applied.size):
        qfrc_applied[v] = cable_qfrc[v] + contact_qfrc[v] + joint_qfrc[v]
    if drives.lag != 0.0:           # the part of the step's current the winding carries over
        for j in range(drives.drive_id.size):
            qfrc_applied[drives.motor_dof[j]] += drives.lag * drives.torque_per_amp * drives.current[j]
    if drives.limit_current:
        gain = drives.share * drives.torque_per_volt
        for j in range(drives.drive_id.size):
            lo, hi = current_window(qvel[drives.motor_dof[j]], drives.back_emf, drives.resistance,
                                    drives.current_limit, drives.supply, drives.current[j], drives.decay)
            drives.forcerange[drives.drive_id[j], 0] = gain * lo
            drives.forcerange[drives.drive_id[j], 1] = gain * hi


@numba.njit(cache=True)
def advance(steps, finish, flags, m, d, mj, cables, law, state, pending, pd, forces, drives, counters):
    """``steps`` physics steps; with ``finish``, the state after the last one prepared.

    ``flags``: bool [prepared, contact state pending] (updated). The other arguments are
    :func:`prepare`'s, and the drives and their counters (updated).
    """
    actuator_force, drive_id, emf_id = mj.actuator_force, drives.drive_id, drives.emf_id
    per_volt, per_amp, resistance, dt = drives.torque_per_volt, drives.torque_per_amp, drives.resistance, drives.dt
    share, lag, lag2, decay, state_current = drives.share, drives.lag, drives.lag2, drives.decay, drives.current
    torque_sum, energy, copper, current = counters.torque_sum, counters.energy, counters.copper_loss, counters.current
    voltage_sum, current_sum = counters.voltage_sum, counters.current_sum
    for _ in range(steps):
        if not flags[0]:
            prepare(m, d, mj, cables, law, state, pending, pd, forces, drives)
            flags[0], flags[1] = True, law.on
        if flags[1]:
            state.anchor[:] = pending.anchor
            state.sticking[:] = pending.sticking
            state.in_contact[:] = pending.in_contact
            state.slip_velocity[:] = pending.slip_velocity
            flags[1] = False
        if lag != 0.0:
            for j in range(drive_id.size):
                drives.start_velocity[j] = mj.qvel[drives.motor_dof[j]]
        mj_step2(m, d)
        flags[0] = False
        # the step's electrics, from the drive torques MuJoCo applied over it (Drives)
        for j in range(drive_id.size):
            drive = actuator_force[drive_id[j]]
            emf = actuator_force[emf_id[j]]
            if lag != 0.0:
                # MuJoCo's implicit step applied the velocity feedback at the step's end speed (its
                # force at the start plus its velocity gain times the change): so does the current
                # the winding carries on, else its lag would feed back the start's (a numerical chatter)
                # (a drive at its window's edge holds its current there: the current loop, or the supply)
                change = mj.qvel[drives.motor_dof[j]] - drives.start_velocity[j]
                low, high = drives.forcerange[drive_id[j], 0], drives.forcerange[drive_id[j], 1]
                if low < drive < high:
                    drive = drive + drives.biasprm[drive_id[j], 2] * change
                    emf = emf + drives.biasprm[emf_id[j], 2] * change
            voltage = drive / (share * per_volt)
            settled = (drive + emf) / (share * per_amp)    # i_inf
            start = state_current[j]
            mean = lag * start + share * settled
            current[j] = mean
            torque_sum[j] += per_amp * mean
            voltage_sum[j] += voltage
            current_sum[j] += mean
            energy[j] += voltage * mean * dt
            gap = start - settled
            copper[j] += resistance * dt * (settled * settled + 2.0 * settled * gap * lag + gap * gap * lag2)
            state_current[j] = decay * start + (1.0 - decay) * settled
            # the gearhead's load-dependent friction, for the next step (MuJoCo's friction loss on
            # the motor's dof: a Coulomb friction that sticks and slips)
            drives.frictionloss[drives.motor_dof[j]] = drives.friction[j] + drives.load_friction * abs(per_amp * mean)
        counters.steps[0] += 1
    if finish and not flags[0]:
        prepare(m, d, mj, cables, law, state, pending, pd, forces, drives)
        flags[0], flags[1] = True, law.on


@numba.njit(cache=True)
def readout(mj, forces, commands, counters, index, out):
    """Everything the state messages carry, into ``out`` (layout: :mod:`biobiped_sim.readout`):
    q, q_dot, tau_e,J; theta, theta_dot, u, i, tau_m, energy; per structure elongation, force,
    slack (1.0 / 0.0); per foot in contact (1.0 / 0.0) and force (x, y, z); trunk height and
    vertical velocity. The quantities of the plant's read-out methods, by the same laws; u and i
    (and tau_m = n_g k_t i) are the means over the steps since the period started, what the drive
    applied now when none has run.
    ``forces.contact_force``: (heel, toe) per foot, (n, 3)."""
    qpos, qvel = mj.qpos, mj.qvel
    n_j, n_m = index.joint_qpos.size, index.motor_qpos.size
    o = 0
    for j in range(n_j):
        v = index.joint_dof[j]
        out[o + j] = qpos[index.joint_qpos[j]]
        out[o + n_j + j] = qvel[v]
        out[o + 2 * n_j + j] = (mj.qfrc_passive[v] + index.joint_damping * qvel[v]) + forces.cable_qfrc[v] \
            + forces.joint_qfrc[v]
    o += 3 * n_j
    command, steps = commands.values, counters.steps[0]
    for k in range(n_m):
        theta, theta_dot = qpos[index.motor_qpos[k]], qvel[index.motor_dof[k]]
        if steps > 0:       # the means over the steps since the period started, as a drive reports them
            u, i = counters.voltage_sum[k] / steps, counters.current_sum[k] / steps
        else:               # none yet: what the drive applies now
            u = drive_voltage(commands.mode[k], command[0, k], command[1, k], command[2, k], command[3, k],
                              command[4, k], command[5, k], theta, theta_dot, index.supply)
            start = counters.state_current[k]
            if index.limit_current:
                lo, hi = current_window(theta_dot, index.back_emf, index.resistance, index.current_limit,
                                        index.supply, start, index.decay)
                u = lo if u < lo else (hi if u > hi else u)
            i = armature_current(u, theta_dot, index.back_emf, index.resistance) if index.decay == 0.0 else start
        out[o + k] = theta
        out[o + n_m + k] = theta_dot
        out[o + 2 * n_m + k] = u
        out[o + 3 * n_m + k] = i
        out[o + 4 * n_m + k] = index.torque_per_amp * i
        out[o + 5 * n_m + k] = counters.energy[k]
    o += 6 * n_m
    n_h, n_c = index.hip_row.size, index.cable_row.size
    n_t = n_h + n_c
    for h in range(n_h):
        row = index.hip_row[h]
        elongation = qpos[index.hip_motor_qpos[h]] - qpos[index.hip_joint_qpos[h]]
        out[o + row] = elongation
        out[o + n_t + row] = index.hip_stiffness * elongation
        out[o + 2 * n_t + row] = 0.0
    for c in range(n_c):
        row, tendon, winding_qpos = index.cable_row[c], index.cable_tendon[c], index.cable_winding[c]
        rest, stiffness = index.cable_rest[c], index.cable_stiffness[c]
        winding = index.spool_radius * qpos[winding_qpos] if winding_qpos >= 0 else 0.0
        elongation = mj.ten_length[tendon] - rest + winding
        out[o + row] = elongation
        out[o + n_t + row] = cable_tension(mj.ten_length[tendon], rest, stiffness, winding)
        out[o + 2 * n_t + row] = 1.0 if elongation <= 0.0 else 0.0
    o += 3 * n_t
    contact_force = forces.contact_force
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
    out[o] = mj.xpos[index.trunk_body, 2]
    out[o + 1] = qvel[index.base_dof] if index.base_dof >= 0 else 0.0


@numba.njit(cache=True)
def load_drives(commands, drives, ctrl, biasprm):
    """The drives' MuJoCo actuators for the commands in force (see :mod:`biobiped_sim.plant`):
    control u_ff + kp theta_d + kd theta_dot_d (IMPEDANCE) or the voltage (VOLTAGE), bias
    -kp theta - kd theta_dot, all times the actuator's gain (share n_g k_t / R_a)."""
    mode, command, torque_per_volt = commands.mode, commands.values, drives.share * drives.torque_per_volt
    for k in range(drives.drive_id.size):
        a = drives.drive_id[k]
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
    for n in warnings:  # noqa: SIM110  (numba compiles the loop; all() of a generator it does not)
        if n != 0:
            return False
    return True


@numba.njit(cache=True)
def apply_command(rows, mode, values, commands):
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
        commands.mode[rows[k]] = mode[k]
        for f in range(values.shape[0]):
            commands.values[f, rows[k]] = values[f, k]
    return 0, 0, 0
