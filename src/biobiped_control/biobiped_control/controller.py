"""The controller without ROS: from a state stamped t_k to the command for period k.

``controller_node`` wraps this; the in-process experiments call it directly, so both paths compute
the same commands from the same states.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biobiped_control import kernel
from biobiped_control.config import ControllerConfig
from biobiped_control.law import as_command, check_voltage_mode_stability, law_params
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_model.motor import MotorCommand, MotorModel
from biobiped_model.trajectory import MotorTrajectory, demand_problem


class PlanRefused(ValueError):
    """The controller will not run this plan: it asks the drive for more than
    ``limits.plan_current_multiple`` x the current limit (:func:`biobiped_model.trajectory.demand_problem`)."""


@dataclasses.dataclass
class Controller:
    """Follows one trajectory; the first state it sees starts it."""

    config: ControllerConfig
    plant: PlantConfig
    trajectory: MotorTrajectory
    t_start: int | None = None      # stamp [ns] the trajectory started at

    def __post_init__(self) -> None:
        self.names = motor_names()
        self.joints = joint_names()
        self.motor = MotorModel(self.plant.motor)
        self.kp, self.kd = self.plant.gains.per_motor(self.names)
        limits = self.config.limits
        problem = demand_problem(self.trajectory, limits.current, limits.plan_current_multiple)
        if problem is not None:
            raise PlanRefused(f"plan refused: {problem}")
        self.q_low = np.radians([getattr(limits, j.split("_")[1]).low_deg for j in self.joints])
        self.q_high = np.radians([getattr(limits, j.split("_")[1]).high_deg for j in self.joints])
        # Times in whole nanoseconds, as stamps and messages carry them: the same plan gives the same
        # samples whether it came from a file, a message or memory.
        self.time = np.round((self.trajectory.time - self.trajectory.time[0]) * 1e9).astype(np.int64) * 1e-9
        if self.config.output == "voltage" and self.config.mode != "feedforward":
            scale = self.config.pd_gain_scale if self.config.mode == "pd" else 1.0
            check_voltage_mode_stability(self.names, self.motor, self.kp * scale, self.kd * scale, self.config.rate)
        # the compiled law's inputs (biobiped_control.kernel), built once
        self.params = law_params(self.motor, self.kp, self.kd, self.config.mode, self.config.output,
                                 self.config.pd_gain_scale, limits.voltage, limits.current, self.q_low, self.q_high)
        tr = self.trajectory
        self.plan = tuple(np.ascontiguousarray(a, float) for a in (self.time, tr.position, tr.velocity, tr.torque))
        self._state = np.empty(4 * len(self.names))
        self._out = np.empty((kernel.ROWS, len(self.names)))

    def command(self, ns: int, q: np.ndarray, q_dot: np.ndarray, theta: np.ndarray,
                theta_dot: np.ndarray) -> tuple[MotorCommand, str]:
        """The command for the state stamped ``ns`` [ns], and the fault that made it the safe one ("")
        (:func:`biobiped_control.kernel.command_into`)."""
        m = len(self.names)
        state = self._state
        state[:m], state[m:2 * m], state[2 * m:3 * m], state[3 * m:] = q, q_dot, theta, theta_dot
        # the trajectory starts at the first state that passes the guards
        t = 0.0 if self.t_start is None else (ns - self.t_start) * 1e-9
        status = kernel.command_into(*self.plan, t, state, self.params, self._out)
        if status == kernel.OK and self.t_start is None:
            self.t_start = ns
        return as_command(self.names, self._out), self.fault(status, q)

    def fault(self, status: int, q: np.ndarray) -> str:
        """What a status of the compiled law means ("" for OK)."""
        if status == kernel.OK:
            return ""
        if status == kernel.NOT_FINITE:
            return "non-finite value in the joint or motor state"
        j = status - kernel.OUTSIDE
        return (f"joint {self.joints[j]} at {math.degrees(q[j]):.1f} deg is outside "
                f"[{math.degrees(self.q_low[j]):.1f}, {math.degrees(self.q_high[j]):.1f}] deg")
