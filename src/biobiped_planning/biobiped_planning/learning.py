"""Learning from trials: the model-based plan's feedforward updated from the drive's measured effort.

The law (feedback-error learning; the learning operator is the motor model's own inverse). In trial
k on plan P_k (theta_d, theta_dot_d, tau_m,d) the drive's PD applied, from the motor encoders,

    e_k(t) = kp (theta_d - theta_k) + kd (theta_dot_d - theta_dot_k)        [V]

— the voltage the feedforward lacked. The controller turns tau_m,d into u_ff = R_a tau_m,d /
(n_g k_t) + k_v n_g theta_dot_d (:mod:`biobiped_control.law`), so a voltage e at the plan's speed is
n_g k_t / R_a e of output torque, and

    tau_m,d(k+1) = tau_m,d(k) + gamma (n_g k_t / R_a) Q[e_k]

with Q a zero-phase low-pass (``planning.learning.cutoff``) and gamma the gain; theta_d stays. For
a load that repeats from trial to trial (gamma = 1, in Q's band) the fixed point is e = 0: the
feedforward carries the whole voltage the motor needs, losses the inverse neglects included (the
gearheads' efficiency and friction, the cables' damping), and the motor follows theta_d.

Only the plan and the trial's motor encoders enter (``Run.measured_theta`` / ``measured_theta_dot``,
/biobiped/motor_states): a trial's bag with or without the simulator's ground truth gives the same
update, bit for bit (tests/test_learning.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_model.config import PlantConfig
from biobiped_model.motor import MotorModel
from biobiped_model.trajectory import MotorTrajectory
from biobiped_planning.config import Learning
from biobiped_planning.filtering import lowpass


def pd_effort(plan: MotorTrajectory, theta: np.ndarray, theta_dot: np.ndarray, model: PlantConfig) -> np.ndarray:
    """e_k: the PD's voltage at each of the trial's samples (the plan's samples, one per control
    period from its start), from the measured motor angles and speeds; (n, 6) for the n samples
    both have."""
    kp, kd = model.gains.per_motor()
    n = min(plan.time.size, theta.shape[0])
    return kp * (plan.position[:n] - theta[:n]) + kd * (plan.velocity[:n] - theta_dot[:n])


def update(plan: MotorTrajectory, theta: np.ndarray, theta_dot: np.ndarray, model: PlantConfig,
           learning: Learning) -> MotorTrajectory:
    """The plan of the next trial: tau_m,d plus gamma (n_g k_t / R_a) Q[e_k] (module doc), its
    feedforward voltage (limited to the supply) and current recomputed; theta_d unchanged.

    Args:
        plan: The plan the trial ran.
        theta, theta_dot: The trial's measured motor angles and speeds, one row per control period
            from the plan's start ((N, 6); rows past the plan's end are ignored).
        model: The planner's model (motor, supply, gains).
        learning: ``planning.learning``.
    """
    period = float(np.median(np.diff(plan.time)))
    effort = pd_effort(plan, theta, theta_dot, model)
    if not np.all(np.isfinite(effort)):
        raise ValueError("the trial's motor angles or speeds are not finite: nothing to learn from")
    n = effort.shape[0]
    motor = MotorModel(model.motor)
    step = np.zeros_like(plan.torque)
    step[:n] = lowpass(effort, learning.cutoff, period, 2, "the PD's effort") * (learning.gain * motor.torque_per_amp
                                                                              / model.motor.armature_resistance)
    torque = plan.torque + step
    supply = model.motor.supply_voltage
    voltage = np.clip(motor.voltage_for_torque(torque, plan.velocity), -supply, supply)
    return dataclasses.replace(plan, torque=torque, feedforward_voltage=voltage,
                               feedforward_current=motor.current(voltage, plan.velocity))


def joint_deviation(reference_q: np.ndarray, q: np.ndarray, start: int) -> np.ndarray:
    """sigma of q - q_ref per joint from sample ``start`` on [rad] (the Table 2 figure, on whatever
    angles are given: the learning judges its trials by the joint encoders)."""
    n = min(reference_q.shape[0], q.shape[0])
    return np.std(q[start:n] - reference_q[start:n], axis=0)
