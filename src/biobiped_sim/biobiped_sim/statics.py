"""Standing equilibria: the motor angles and voltages that hold the robot still in a posture.

For a posture q (both legs alike) standing on the paper's contact law, at rest:
1. the hip height h follows from the vertical balance sum_i k_c d_i(h) = m g over the contact
   points in contact (d_i = -z_i, piecewise linear in h; solved exactly by dropping points that
   would not touch);
2. the normal forces are F_i = k_c d_i; the horizontal force per foot F_x (carried by the stick
   springs, split equally between heel and toe) is zero when that posture can be held so, and
   otherwise the smallest |F_x| that keeps every u-SEA cable at least ``MIN_TENSION`` taut (it
   must lie inside the stiction cone mu_fs F_n); the stick anchors are placed to carry it;
3. the elastic joint torques that hold q still are tau_e,J = g(q) - J_c^T F (MuJoCo's gravity
   torques and contact Jacobians of the same model), linear in F_x;
4. the motor angles follow from the inverse actuation (paper eqs. 5-8) and the motor voltages from
   the motor model at standstill, u = R_a tau_e,M / (n_g k_t).
These are the paper's "motor positions required to compensate for the gravitational forces".
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig
from biobiped_model.geometry import LegGeometry
from biobiped_model.motor import MotorModel
from biobiped_sim.errors import SimError


class PostureError(SimError, ValueError):
    """A posture cannot be held (a u-SEA would have to push, or the feet do not reach the ground)."""


@dataclasses.dataclass(frozen=True)
class StandingPose:
    """A static equilibrium standing in a posture (arrays in joint / motor order)."""

    hip_height: float            # [m]
    q: np.ndarray                # joint angles (6,) [rad]
    theta: np.ndarray            # motor angles (6,) [rad]: the motors' own (with gearhead play, beyond the output's)
    joint_torque: np.ndarray     # tau_e,J (6,) [N m]
    motor_load: np.ndarray       # tau_e,M (6,) [N m]
    voltage: np.ndarray          # holding voltage (6,) [V]
    contact_force: np.ndarray    # force per contact point (4, 3), world frame [N]
    contact_anchor: np.ndarray   # stick anchors x0 per contact point (4,) [m]
    qpos: np.ndarray             # full MuJoCo qpos
    feasible: bool = True        # False: held only approximately (see message)
    message: str = ""


#: Smallest u-SEA tension [N] a standing pose keeps, so that a cable is never held just slack.
MIN_TENSION = 20.0


def standing_pose(model: mujoco.MjModel, index, config: PlantConfig,
                  posture: tuple[float, float, float], strict: bool = True) -> StandingPose:
    """The equilibrium standing in ``posture`` (hip, knee, ankle) [rad], both legs alike.

    Hung in the air (``simulation.base: fixed``, no contact) it is the equilibrium against gravity.

    Raises:
        PostureError: with ``strict``, when no horizontal foot force within the stiction cone
            keeps the u-SEAs taut; without, the pose is returned with ``feasible=False`` (u-SEAs
            that would have to push are left just taut).
    """
    q_leg = np.asarray(posture, float)
    q = np.concatenate([q_leg, q_leg])
    k_c = config.contact.stiffness
    data = mujoco.MjData(model)
    total_mass = float(np.sum(model.body_mass))
    weight = total_mass * config.simulation.gravity

    # 1. hip height from the vertical balance
    leg = LegGeometry.from_config(config)
    z_rel = np.tile(leg.contact_points(q_leg)[:, 1], 2)   # contact points below the hip [m]
    touching = np.ones(z_rel.size, dtype=bool)
    if config.simulation.base == "fixed":
        height = config.simulation.base_height
        depth = np.maximum(-(height + z_rel), 0.0)
    else:
        for _ in range(z_rel.size):
            height = -(weight / k_c + np.sum(z_rel[touching])) / np.count_nonzero(touching)
            depth = -(height + z_rel)
            if np.all(depth[touching] >= 0.0):
                break
            touching &= depth > 0.0
        depth = np.where(touching, np.maximum(depth, 0.0), 0.0)
    normal = k_c * depth

    # 2.-3. the joint torques that hold the posture against gravity and the contact forces
    data.qpos[:] = model.qpos0
    if index.base_qpos is not None:
        data.qpos[index.base_qpos] = height
    data.qpos[index.joint_qpos] = q
    mujoco.mj_forward(model, data)

    # F_x of a foot is shared equally by its points in contact (they move together horizontally).
    touching = (depth > 0).reshape(2, 2)
    share = np.where(touching, 1.0 / np.maximum(touching.sum(axis=1, keepdims=True), 1), 0.0).ravel()

    def generalized(fx: float, fz: np.ndarray) -> np.ndarray:
        out = np.zeros(model.nv)
        for i, site in enumerate(index.contact_site):
            force = np.array([fx * share[i], 0.0, fz[i]])
            mujoco.mj_applyFT(model, data, force, np.zeros(3), data.site_xpos[site].copy(),
                              int(index.contact_body[i]), out)
        return out[index.joint_dof]

    # qfrc_bias at rest is gravity; the elastic torques of the legs must supply the rest.
    actuation = Actuation(config.unidentified())      # the robot's own equilibria: what the model identified is not the robot's
    tau0 = data.qfrc_bias[index.joint_dof] - generalized(0.0, normal)
    dtau = -generalized(1.0, np.zeros_like(normal))   # per newton of F_x on each foot
    # The u-SEA tensions are affine in F_x: tension = (tau - passive) / arm.
    arms = np.zeros(6)
    for side in (0, 3):
        for joint, name in ((1, "vas"), (2, "sol")):
            arms[side + joint] = actuation.leg.unit_torques(name, q_leg)[joint]
    passive = np.concatenate([actuation.leg.passive_torques(q_leg)] * 2)
    usea = np.array([1, 2, 4, 5])
    t0 = (tau0 - passive)[usea] / arms[usea]
    dt = dtau[usea] / arms[usea]
    low, high = -np.inf, np.inf
    for a0, a1 in zip(t0, dt, strict=True):
        if abs(a1) < 1e-12:
            if a0 < MIN_TENSION:
                low, high = np.inf, -np.inf
        elif a1 > 0:
            low = max(low, (MIN_TENSION - a0) / a1)
        else:
            high = min(high, (MIN_TENSION - a0) / a1)
    cone = config.contact.mu_static * normal.sum() / 2.0
    fx = float(np.clip(0.0, low, high)) if low <= high else np.nan
    message = ""
    if not np.isfinite(fx) or abs(fx) > cone:
        message = (f"posture {np.degrees(q_leg).round(1).tolist()} deg cannot be held standing: no "
                   f"horizontal foot force within the stiction cone (|F_x| <= {cone:.1f} N) keeps the "
                   f"u-SEAs at least {MIN_TENSION:g} N taut (needs F_x in [{low:.1f}, {high:.1f}] N)")
        if strict:
            raise PostureError(message)
        fx = float(np.clip(0.0 if not np.isfinite(fx) else fx, -cone, cone))
    joint_torque = tau0 + dtau * fx
    fx_point = fx * share
    contact_force = np.stack([fx_point, np.zeros_like(normal), normal], -1)
    x_points = data.site_xpos[index.contact_site][:, 0]
    anchor = x_points + fx_point / max(config.contact.tangential_stiffness, 1e-9)

    # 4. motor angles (inverse actuation) and holding voltages
    inverse = actuation.inverse(q, joint_torque)
    if np.any(inverse.push):
        bad = [index.joint_names[j] for j in np.flatnonzero(inverse.push)]
        message = message or (f"posture {np.degrees(q_leg).round(1).tolist()} deg cannot be held: "
                              f"the u-SEA of {', '.join(bad)} would have to push")
        if strict:
            raise PostureError(message)
    motor = MotorModel(config.motor)
    voltage = motor.voltage_for_torque(inverse.motor_load, 0.0)
    qpos = data.qpos.copy()
    qpos[index.output_qpos] = inverse.theta
    # with gearhead play, each motor leans on the flank its torque (the load, at rest) pushes
    play = np.radians(config.unmodelled.gearbox_backlash_deg)
    theta = inverse.theta + (play / 2 * np.sign(inverse.motor_load) if index.output_qpos[0] != index.motor_qpos[0]
                             else 0.0)
    qpos[index.motor_qpos] = theta
    return StandingPose(float(height), q, theta, joint_torque, inverse.motor_load,
                        voltage, contact_force, anchor, qpos, not message, message)
