"""The rigid model with its joints prescribed, compiled (numba): Step 1's hybrid dynamics.

:func:`run` takes the joints' q, q_dot, q_ddot at every physics step and integrates what they do
not prescribe — the trunk's vertical slide — from the rigid robot's equations of motion, with the
paper's contact law (:func:`biobiped_model.laws.contact_point`, the one the plant's step applies)
at the feet. Per physics step, with M the mass matrix, c MuJoCo's bias forces (gravity, Coriolis)
and f the contact forces' generalized force, partitioned into the slide u and the joints p:

    M_uu z_ddot = f_u - c_u - M_up q_ddot_p          (the slide)
    tau_hat_p   = M_p. q_ddot + c_p - f_p             (the joints: tau_hat_e,J)

The slide is integrated as the plant integrates (semi-implicit Euler at the physics step). The
model's motors stay still (the rigid model has no elastic structure to move them).

Re-sticking at the reference's resolution. The law re-sticks a slipping point when its speed is
below v_stic (1 mm/s) or its velocity changes sign within a step. On the robot, a slipping foot
decelerates under kinetic friction at tens of m/s^2 and its speed reaches zero with a kink (the
friction force ends). A reference sampled every T (1 ms) cannot carry that kink: the interpolant
rounds it, and the dip bottoms out at a few mm/s instead of zero (measured on a recording of the
ideal robot: 0.04-6.1 mm/s at the 11 re-sticks of a foot in 2.5 s), so the law as written would keep the
point slipping and the friction force would keep its sign where the robot's foot is stuck — the
joint torques are then wrong by tens of N m for the rest of that stance. So a slipping point also
re-sticks at a local minimum of its speed that lies within the interpolant's velocity resolution
of zero: speed_min < v_stic + kappa T^2 / 2, with kappa the speed's curvature at the minimum (its
second difference over the physics step). kappa T^2 / 2 is how far a parabola of that curvature
rises over one sample interval, i.e. how deep a V the interpolant can have rounded off when it
smooths a kink over one sample on either side; it is set from that basis, not fitted. The
curvature tells a rounded kink from a genuine slow-down: on that recording the minimum is at most
0.23 of the bound at the re-sticks, and 8-52 times it at the slip's other local minima. The next step's speed is
the joints' next velocities (prescribed) through the point's x-Jacobian extrapolated to the next
posture; at the minimum the point re-sticks with its velocity taken as zero (the kink's), its
anchor where it is. A reference that is a designed motion
(smooth by construction) has no rounded kinks: its speed's curvature is small and the rule is the
law's own v_stic.
"""

from __future__ import annotations

import numba
import numpy as np

from biobiped_model.laws import contact_point
from biobiped_sim.mujoco_c import mj_apply_ft, mj_jac_site, mj_mul_m, mj_step1


@numba.njit(cache=True)
def run(m, d, mj, law, state, qfrc_bias, joint_qpos, joint_dof, base_qpos, base_dof, motor_dof,
        q, q_dot, q_ddot, substeps, sample_period, dt, slide, tau_out, z_out, contact_out, grf_out):
    """Integrates the slide along the prescribed joints; writes, at every ``substeps``-th step
    (the samples), tau_hat_e,J into ``tau_out`` (N, joints), the hip slide's position into ``z_out``
    (N,), each point's contact state into ``contact_out`` (N, points: 0 off the ground, 1 slipping,
    2 sticking) and each point's vertical force into ``grf_out`` (N, points).

    ``mj``: :class:`biobiped_sim.kernel.MjViews` of ``d``; ``state``: the contact state, advanced
    in place; ``q``, ``q_dot``, ``q_ddot``: (steps, joints) at every physics step;
    ``sample_period``: the reference's T for the re-stick rule (0: the law's v_stic alone);
    ``slide``: float64 (2,), the slide's position and velocity at the start, overwritten with those
    after the last step (so that a run can be continued).
    """
    qpos, qvel, site_xpos, sensordata = mj.qpos, mj.qvel, mj.site_xpos, mj.sensordata
    params, sites, vel_adr = law.params, law.site, law.velocity_adr
    v_stic = params[6]
    anchor, sticking, in_contact, slip = state.anchor, state.sticking, state.in_contact, state.slip_velocity
    n_point, nv = sites.size, qvel.size
    p_anchor, p_sticking = np.zeros(n_point), np.zeros(n_point, np.bool_)
    p_in_contact, p_slip = np.zeros(n_point, np.bool_), np.zeros(n_point)
    force = np.zeros((n_point, 3))
    speed_before = np.full(n_point, np.inf)         # |x_dot| one step back
    jacp, jac_now, jac_before = np.zeros((3, nv)), np.zeros((n_point, nv)), np.zeros((n_point, nv))
    f_qfrc, acc, full, column, unit = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv)
    unit[base_dof] = 1.0
    row = 3 * 8
    resolution = sample_period * sample_period / (2.0 * dt * dt)
    z, z_dot = slide[0], slide[1]
    for i in range(q.shape[0]):
        for j in range(joint_qpos.size):
            qpos[joint_qpos[j]] = q[i, j]
            qvel[joint_dof[j]] = q_dot[i, j]
        qpos[base_qpos], qvel[base_dof] = z, z_dot
        for k in range(motor_dof.size):
            qvel[motor_dof[k]] = 0.0
        mj_step1(m, d)
        f_qfrc[:] = 0.0
        last = i + 1 == q.shape[0]
        for p in range(n_point):
            s, a = sites[p], vel_adr[p]
            x_dot = sensordata[a]
            speed = abs(x_dot)
            # the point's speed one step ahead: the joints' next velocities through its x-Jacobian,
            # extrapolated linearly to the next posture (the slide does not move a point in x)
            mj_jac_site(m, d, jacp.ctypes.data, 0, s)
            ahead = 0.0
            for v in range(nv):
                jac_before[p, v], jac_now[p, v] = jac_now[p, v], jacp[0, v]
            if not last:
                for j in range(joint_dof.size):
                    v = joint_dof[j]
                    ahead += (2.0 * jac_now[p, v] - (jac_before[p, v] if i > 0 else jac_now[p, v])) * q_dot[i + 1, j]
                ahead = abs(ahead)
                if (resolution > 0.0 and in_contact[p] and not sticking[p] and speed < speed_before[p] and speed <= ahead
                        and speed < v_stic + (ahead - 2.0 * speed + speed_before[p]) * resolution):
                    x_dot = 0.0                    # a rounded kink: the slip ends here
            speed_before[p] = speed
            ft, fn, p_anchor[p], p_sticking[p], p_in_contact[p], p_slip[p] = contact_point(
                params, site_xpos[s, 0], site_xpos[s, 2], x_dot, sensordata[a + 2],
                anchor[p], sticking[p], in_contact[p], slip[p])
            force[p, 0], force[p, 1], force[p, 2] = ft, 0.0, fn
            if fn != 0.0:
                mj_apply_ft(m, d, force.ctypes.data + p * row, law.zero3.ctypes.data,
                             site_xpos.ctypes.data + s * site_xpos.shape[1] * 8, law.body[p], f_qfrc.ctypes.data)
        acc[:] = 0.0
        for j in range(joint_dof.size):
            acc[joint_dof[j]] = q_ddot[i, j]
        mj_mul_m(m, d, full.ctypes.data, acc.ctypes.data)
        mj_mul_m(m, d, column.ctypes.data, unit.ctypes.data)          # column u of M: M_uu at [base_dof]
        z_ddot = (f_qfrc[base_dof] - qfrc_bias[base_dof] - full[base_dof]) / column[base_dof]
        if i % substeps == 0:
            k = i // substeps
            for v in range(nv):                                          # M q_ddot with the slide's z_ddot
                full[v] += column[v] * z_ddot
            for j in range(joint_dof.size):
                v = joint_dof[j]
                tau_out[k, j] = full[v] + qfrc_bias[v] - f_qfrc[v]
            z_out[k] = z
            for p in range(n_point):
                contact_out[k, p] = (1 + p_sticking[p]) if p_in_contact[p] else 0
                grf_out[k, p] = force[p, 2]
        z_dot += z_ddot * dt
        z += z_dot * dt
        anchor[:] = p_anchor
        sticking[:] = p_sticking
        in_contact[:] = p_in_contact
        slip[:] = p_slip
    slide[0], slide[1] = z, z_dot

