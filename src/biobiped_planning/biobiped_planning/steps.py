"""The paper's Steps 1 and 2 (§3).

Step 1 — rigid forward dynamics. The same MuJoCo model (bodies, masses, contact) with every
elastic structure removed; each joint is driven by a low-gain PD towards q_d(t), evaluated every
physics step. Its states and torques are q_hat(t) and tau_hat_e,J(t): what the elastic actuation
has to produce for the motion, ground contact included.

Step 2 — analytic inverse of the elastic actuation. q_hat and tau_hat are filtered (zero phase);
the motor angles follow from eqs. 5-8 (:meth:`biobiped_sim.actuation.Actuation.inverse`, the code
the simulator's forces come from); theta_d is filtered again and differentiated; the transmission
torques tau_e,M (eq. 11) and eq. 4 give tau_m,d, and the motor model the feedforward voltage and
current. Spans where a u-SEA would have to push, or the voltage would exceed the supply, are
reported (clamped, or an error, by ``planning.on_violation``).
"""

from __future__ import annotations

import numpy as np

from biobiped_sim.actuation import Actuation
from biobiped_sim.config import PlantConfig, joint_names, motor_names
from biobiped_sim.motor import MotorModel
from biobiped_sim.plant import Plant

from biobiped_planning.config import PlanningConfig
from biobiped_planning.filtering import derivative, lowpass
from biobiped_planning.reference import JointReference, ReferenceError, resample
from biobiped_planning.trajectory import MotorTrajectory, Violation


class PlanningError(ValueError):
    """A plan cannot be made as asked (violations with ``on_violation: fail``, bad input)."""


def _uniform(reference: JointReference, period: float) -> JointReference:
    step = np.diff(reference.time)
    if np.allclose(step, period, rtol=1e-6, atol=1e-12):
        return reference
    return resample(reference, period)


def step1(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> JointReference:
    """Rigid forward dynamics with low-gain joint PD: q_hat(t) and tau_hat_e,J(t) at the control rate."""
    plant = Plant(plant_config, rigid=True)
    reference = _uniform(reference, plant.control_period)
    plant.reset(planning.step1.keyframe)
    plant.set_state(q=reference.position[0], q_dot=np.zeros(6))
    gains = [getattr(planning.step1, j.split("_")[1]) for j in joint_names()]
    kp = np.array([g.kp for g in gains])
    kd = np.array([g.kd for g in gains])
    q_dot_d = derivative(reference.position, plant.control_period)
    n = reference.time.size
    q_hat, tau_hat = np.zeros((n, 6)), np.zeros((n, 6))
    for k in range(n):
        plant.set_joint_pd(reference.position[k], q_dot_d[k], kp, kd)
        q_hat[k] = plant.joint_positions()
        tau_hat[k] = plant.elastic_joint_torques()
        if k < n - 1:
            plant.advance()
    return JointReference(reference.time.copy(), q_hat, tau_hat, f"step 1 of {reference.source}")


def _spans(mask: np.ndarray, time: np.ndarray, values: np.ndarray, kind: str, names, worst) -> list[Violation]:
    out = []
    for j in range(mask.shape[1]):
        edges = np.diff(np.concatenate([[0], mask[:, j].astype(int), [0]]))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            out.append(Violation(kind, names[j], float(time[start]), float(time[stop - 1]),
                                 float(worst(values[start:stop, j]))))
    return out


def step2(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> MotorTrajectory:
    """theta_d, tau_m,d and the feedforward from q_hat and tau_hat_e,J (eqs. 4-11)."""
    if reference.torque is None:
        raise PlanningError(f"{reference.source}: Step 2 needs the joint torques tau_e,J (run Step 1 first)")
    period = plant_config.simulation.control_period
    reference = _uniform(reference, period)
    f = planning.filtering
    try:
        q = lowpass(reference.position, f.input_cutoff, period, f.order, f"{reference.source}: joint positions")
        tau = lowpass(reference.torque, f.input_cutoff, period, f.order, f"{reference.source}: joint torques")
    except ValueError as err:
        raise ReferenceError(str(err)) from None
    actuation = Actuation(plant_config)
    inverse = actuation.inverse(q, tau)
    theta = lowpass(inverse.theta, f.output_cutoff, period, f.order, "motor angles")
    theta_dot = derivative(theta, period)
    theta_ddot = derivative(theta_dot, period)
    load = actuation.motor_load_torques(q, theta)
    motor = MotorModel(plant_config.motor)
    torque = motor.required_torque(theta_ddot, theta_dot, load)
    voltage = motor.voltage_for_torque(torque, theta_dot)
    supply = plant_config.motor.supply_voltage

    time = reference.time
    violations = _spans(inverse.push, time, np.nan_to_num(inverse.tension), "push", joint_names(), np.min)
    violations += _spans(np.abs(voltage) > supply, time, voltage, "voltage", motor_names(),
                         lambda v: v[np.argmax(np.abs(v))])
    if violations and planning.on_violation == "fail":
        raise PlanningError("the plan cannot be executed as computed:\n  " + "\n  ".join(map(str, violations)))
    voltage = np.clip(voltage, -supply, supply)
    current = motor.current(voltage, theta_dot)
    return MotorTrajectory("model_based", time.copy(), theta, theta_dot, theta_ddot, torque, voltage,
                           current, q, tau, tuple(violations))


def plan(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> MotorTrajectory:
    """Steps 1 and 2; a reference that carries tau_e,J (a recorded bag) skips Step 1."""
    if reference.torque is None:
        reference = step1(reference, plant_config, planning)
    return step2(reference, plant_config, planning)
