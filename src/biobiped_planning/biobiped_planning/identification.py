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
class GearheadFriction:
    """The gearheads' friction found from the motor currents (:func:`identify_gearheads`)."""

    gearbox_friction: float         # f0 [N m], no-load Coulomb, output side (knee and ankle)
    hip_friction: float             # [N m] the hip's on top of it
    gearbox_load_friction: float    # c: Coulomb per N m of motor torque, 1 - efficiency
    samples: int
    residual_rms: float             # [N m]

    def section(self) -> dict:
        return {"gearbox_friction": self.gearbox_friction, "hip_friction": self.hip_friction,
                "gearbox_load_friction": self.gearbox_load_friction}


@dataclasses.dataclass(frozen=True)
class IdentifiedLosses:
    """What the fit found, with how many samples of each kind it used and its residual."""

    cable_wrap_friction: float      # mu phi [rad]
    gearbox_backlash_deg: float     # b [deg]
    joint_damping: float            # d [N m s/rad]
    bsea_damping: float             # c [N m s/rad]
    samples: dict                   # {"usea": n, "hip": n}
    residual_rms: float             # [N m]

    gearheads: GearheadFriction | None = None   # from the motor currents, where they were given

    def section(self) -> dict:
        """The planner's model's section ``identified`` with these values (6 significant digits)."""
        values = {"cable_wrap_friction": self.cable_wrap_friction, "gearbox_backlash_deg": self.gearbox_backlash_deg,
                  "bsea_damping": self.bsea_damping}
        if self.gearheads is not None:
            values.update(self.gearheads.section())
        return {key: float(f"{value:.6g}") for key, value in values.items()}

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


MOVING = 0.15        # rad/s: a motor sample enters the gearheads' fit above this output speed (3 x the feedforward's
                     # gearbox_slide_velocity: the friction's direction is the speed's)


def identify_gearheads(time: np.ndarray, q: np.ndarray, theta: np.ndarray, current: np.ndarray, model: PlantConfig,
                       play_deg: float, bsea_damping: float) -> GearheadFriction:
    """The gearheads' friction from the motor side's balance on a hung recording (module doc):
    n_g k_t i - I theta_ddot - d theta_dot - tau_e,M = sign(theta_dot) (f0 + c |n_g k_t i|),
    linear in f0 (knee, ankle), f0 + f_hip (hip) and c (the hip transmission's viscous part is not
    fitted apart: at the hip's nearly steady speeds it is not told from its Coulomb part, which takes it);
    tau_e,M the structures' pull on the motor (the spring's, across half the identified play; the
    b-SEA's damping ``bsea_damping``), from the measured angles with the planner's ``model``;
    ``current`` (N, 6) what the drives report [A]. Fitted by least squares (soft-L1) on the samples
    moving faster than :data:`MOVING`, away from the recording's ends.

    Raises:
        ValueError: too few moving samples of a joint kind.
    """
    from biobiped_model.motor import MotorModel  # noqa: PLC0415

    period = float(np.median(np.diff(time)))
    smooth = lowpass(q, CUTOFF_HZ, period, 2, "joint angles")
    q_dot = derivative(smooth, period)
    th = lowpass(theta, CUTOFF_HZ, period, 2, "motor angles")
    th_dot = derivative(th, period)
    th_ddot = derivative(th_dot, period)
    amps = lowpass(np.asarray(current, float), CUTOFF_HZ, period, 2, "motor currents")
    keep = (time - time[0] >= EDGE_S) & (time[-1] - time >= EDGE_S)
    motor = MotorModel(model.motor)
    leg = Actuation(model.unidentified()).leg
    half = np.radians(play_deg) / 2
    torque = motor.torque_per_amp * amps
    load = np.zeros_like(torque)
    for side in (0, 3):
        ql, tl = smooth[:, side:side + 3], th[:, side:side + 3]
        spring = leg.hip_stiffness * (tl[:, 0] - ql[:, 0])
        load[:, side] = (spring - leg.hip_stiffness * half * np.sign(spring)
                         + bsea_damping * (th_dot[:, side] - q_dot[:, side]))
        for joint, name in ((1, "vas"), (2, "sol")):
            path = leg.paths[name]
            tension = path.stiffness * (leg.length(name, ql) - path.rest_length + leg.spool_radius * tl[:, joint])
            load[:, side + joint] = leg.spool_radius * np.maximum(tension - path.stiffness * leg.spool_radius * half, 0.0)
    target = (torque - motor.motor.reflected_inertia * th_ddot - motor.motor.reflected_damping * th_dot - load)
    moving = keep[:, None] & (np.abs(th_dot) > MOVING)
    hip = np.zeros(6, bool)
    hip[[0, 3]] = True
    rows, y = [], []
    for j in range(6):
        use = moving[:, j]
        sign = np.sign(th_dot[use, j])
        columns = np.zeros((int(use.sum()), 3))             # f0 (all), f_hip, c
        columns[:, 0] = sign
        columns[:, 1] = sign if hip[j] else 0.0
        columns[:, 2] = sign * np.abs(torque[use, j])
        rows.append(columns)
        y.append(target[use, j])
    a, b = np.concatenate(rows), np.concatenate(y)
    for kind, motors in (("hip", [0, 3]), ("knee or ankle", [1, 2, 4, 5])):
        if sum(int(moving[:, j].sum()) for j in motors) < 200:
            raise ValueError(f"too few moving samples of the {kind} motors for the gearheads' fit (200 needed)")
    fit = least_squares(lambda p: a @ p - b, np.array([0.1, 0.05, 0.1]), loss="soft_l1", f_scale=0.5,
                        bounds=([0.0, 0.0, 0.0], [100.0, 100.0, 0.95]))
    f0, f_hip, c = (float(v) for v in fit.x)
    return GearheadFriction(f0, f_hip, c, int(b.size), float(np.sqrt(np.mean((a @ fit.x - b) ** 2))))


def identify(time: np.ndarray, q: np.ndarray, theta: np.ndarray, model: PlantConfig,
             current: np.ndarray | None = None) -> IdentifiedLosses:
    """Fits mu phi, b, d and c (module doc) to a hung recording: its time [s], measured joint and
    motor angles (N, 6) [rad], with the planner's ``model`` (geometry, stiffnesses, masses); with
    the drives' ``current`` (N, 6) [A], also the gearheads' friction (:func:`identify_gearheads`).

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
    gearheads = None if current is None else identify_gearheads(time, q, theta, current, model,
                                                                float(np.degrees(play)), float(bsea))
    return IdentifiedLosses(float(mu_phi), float(np.degrees(play)), float(damping), float(bsea),
                            {"usea": usea_n, "hip": hip_n}, float(np.sqrt(np.mean(residual(fit.x) ** 2))), gearheads)
