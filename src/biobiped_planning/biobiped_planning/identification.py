"""Identifying the losses the paper's inverse neglects, from the robot's measured signals.

The experiment (``biobiped identify``): the robot hung by its trunk (``simulation.base: fixed``: a
stand, the feet in the air), its motors moved by PD between the standing postures, the joint and
motor encoders recorded. With no contact, every joint's torque is known from the rigid model (the
planner's bodies and masses: MuJoCo's inverse dynamics of q, q_dot, q_ddot, :func:`rigid_torques`),
and each row of it must equal what the structures apply:

- knee and ankle (a u-SEA, through its guide, plus the passive structures):
  tau_rb - tau_passive(q) = a(q) T_s exp(mu phi tanh(v / v_s)) - d q_dot,
  T_s = k_e (||l(q)|| - L0 + r_M theta) - k_e r_M b / 2 (the rotor leads the loaded output by half
  the play b), v the cable's sliding speed over its guide, a(q) its moment arm;
- hip (the b-SEA): tau_rb - tau_passive(q) = k_e (theta - q - (b/2) sign(tau)) + c (theta_dot - q_dot) - d q_dot.

Unknown: mu phi (the guides' friction times wrap), b (the gearheads' play), d (the joints' damping)
and c (the b-SEA's damping); fitted by least squares (SciPy, a soft-L1 loss) on the samples where
the model's law is unambiguous: a u-SEA taut (T_s above :data:`TAUT_N`) and sliding (|v| above
three v_s: tanh within 0.5 % of +-1), the b-SEA loaded beyond :data:`LOADED_NM`. Only measured
signals and the planner's model enter.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig
from biobiped_planning.filtering import derivative, lowpass

TAUT_N = 20.0        # a u-SEA sample is used above this spring tension [N] (its play offset then within 0.01 % of b/2)
LOADED_NM = 3.0      # a hip sample is used above this b-SEA torque [N m] (likewise for its play)
SLIDING = 3.0        # ... and a cable's sliding speed above this many v_s
CUTOFF_HZ = 20.0     # zero-phase low-pass of the joint angles before they are differentiated twice
EDGE_S = 0.25        # the samples this close to the recording's ends are left out (the filter's ends)


@dataclasses.dataclass(frozen=True)
class IdentifiedLosses:
    """What the fit found, with how many samples of each kind it used and its residual."""

    cable_wrap_friction: float      # mu phi [rad]
    gearbox_backlash_deg: float     # b [deg]
    joint_damping: float            # d [N m s/rad]
    bsea_damping: float             # c [N m s/rad]
    samples: dict                   # {"usea": n, "hip": n}
    residual_rms: float             # [N m]

    def section(self) -> dict:
        """The planner's model's section ``identified`` with these values (6 significant digits)."""
        return {"cable_wrap_friction": float(f"{self.cable_wrap_friction:.6g}"),
                "gearbox_backlash_deg": float(f"{self.gearbox_backlash_deg:.6g}")}

    def model_overrides(self) -> list[str]:
        """The ``--model-set`` overrides that give the planner's model these values (:meth:`section`)."""
        return [f"identified.{key}={value!r}" for key, value in self.section().items()]


def rigid_torques(model: PlantConfig, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
    """The joint torques (N, 6) that move the planner's rigid model, hung by its trunk, along q, q_dot,
    q_ddot (MuJoCo's inverse dynamics; no contact, no structures)."""
    import mujoco  # noqa: PLC0415

    from biobiped_sim.plant import Plant  # noqa: PLC0415

    plant = Plant(model.ideal().unidentified().replace(**{"simulation.base": "fixed"}), rigid=True)
    m, d = plant.model, plant.data
    qpos, dof = plant.index.joint_qpos, plant.index.joint_dof
    out = np.empty(q.shape)
    for k in range(q.shape[0]):
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        d.qpos[qpos] = q[k]
        d.qvel[dof] = q_dot[k]
        d.qacc[dof] = q_ddot[k]
        mujoco.mj_inverse(m, d)
        out[k] = d.qfrc_inverse[dof]
    return out


def identify(time: np.ndarray, q: np.ndarray, theta: np.ndarray, model: PlantConfig) -> IdentifiedLosses:
    """Fits mu phi, b, d and c (module doc) to a hung recording: its time [s], measured joint and
    motor angles (N, 6) [rad], with the planner's ``model`` (geometry, stiffnesses, masses).

    Raises:
        ValueError: too few usable samples (the motion did not load and slide the cables).
    """
    period = float(np.median(np.diff(time)))
    smooth = lowpass(q, CUTOFF_HZ, period, 2, "joint angles")
    q_dot = derivative(smooth, period)
    q_ddot = derivative(q_dot, period)
    theta_dot = derivative(lowpass(theta, CUTOFF_HZ, period, 2, "motor angles"), period)
    keep = (time - time[0] >= EDGE_S) & (time[-1] - time >= EDGE_S)
    need = rigid_torques(model, smooth, q_dot, q_ddot)
    leg = Actuation(model.unidentified()).leg
    v_s = model.identified.cable_slide_velocity
    rows = []            # per row kind: arrays for the residual
    usea_n = hip_n = 0
    for side in (slice(0, 3), slice(3, 6)):
        ql, tl, dl, thd = smooth[:, side], theta[:, side], q_dot[:, side], theta_dot[:, side]
        passive = leg.passive_torques(ql)
        load = need[:, side] - passive
        for joint, name in ((1, "vas"), (2, "sol")):
            path = leg.paths[name]
            arm = leg.unit_torques(name, ql)[:, joint]
            measured = path.stiffness * (leg.length(name, ql) - path.rest_length + leg.spool_radius * tl[:, joint])
            sliding = leg.sliding(name, ql, dl)
            use = keep & (measured > TAUT_N) & (np.abs(sliding) > SLIDING * v_s)
            usea_n += int(use.sum())
            rows.append(("usea", load[use, joint], arm[use], measured[use], np.tanh(sliding[use] / v_s), dl[use, joint],
                         path.stiffness * leg.spool_radius))
        spring = leg.hip_stiffness * (tl[:, 0] - ql[:, 0])
        use = keep & (np.abs(spring) > LOADED_NM)
        hip_n += int(use.sum())
        rows.append(("hip", load[use, 0], spring[use], np.sign(spring[use]), thd[use, 0] - dl[use, 0], dl[use, 0],
                     leg.hip_stiffness))
    if usea_n < 200 or hip_n < 200:
        raise ValueError(f"too few usable samples ({usea_n} of taut, sliding u-SEAs, {hip_n} of a loaded hip; "
                         "200 of each needed): move the legs faster or further")

    def residual(p: np.ndarray) -> np.ndarray:
        mu_phi, play, damping, bsea = p
        parts = []
        for row in rows:
            if row[0] == "usea":
                _, target, arm, measured, direction, speed, per_rad = row
                spring = measured - per_rad * play / 2
                parts.append(arm * spring * np.exp(mu_phi * direction) - damping * speed - target)
            else:
                _, target, spring, sign, relative, speed, stiffness = row
                parts.append(spring - stiffness * play / 2 * sign + bsea * relative - damping * speed - target)
        return np.concatenate(parts)

    # from inside the bounds (a start on a bound stalls the trust region there), each parameter on
    # its own scale: a tenth of mu phi's range, 1 deg, 0.1 N m s/rad
    fit = least_squares(residual, np.array([0.1, np.radians(0.5), 0.01, 0.1]), loss="soft_l1", f_scale=0.5,
                        x_scale=np.array([0.1, np.radians(1.0), 0.1, 0.1]),
                        bounds=([0.0, 0.0, 0.0, 0.0], [2.0, np.radians(10.0), 10.0, 100.0]))
    mu_phi, play, damping, bsea = fit.x
    return IdentifiedLosses(float(mu_phi), float(np.degrees(play)), float(damping), float(bsea),
                            {"usea": usea_n, "hip": hip_n}, float(np.sqrt(np.mean(residual(fit.x) ** 2))))
