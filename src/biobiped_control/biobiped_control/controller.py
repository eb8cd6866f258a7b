"""The controller without ROS: from a state stamped t_k to the command for period k.

``controller_node`` wraps this; the in-process experiments call it directly, so both paths compute
the same commands from the same states.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biobiped_control.config import ControllerConfig
from biobiped_control.law import check_voltage_mode_stability, control, safe_command, sample
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_model.motor import MotorCommand, MotorModel
from biobiped_model.trajectory import MotorTrajectory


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
        self.q_low = np.radians([getattr(limits, j.split("_")[1]).low_deg for j in self.joints])
        self.q_high = np.radians([getattr(limits, j.split("_")[1]).high_deg for j in self.joints])
        # Times in whole nanoseconds, as stamps and messages carry them: the same plan gives the same
        # samples whether it came from a file, a message or memory.
        self.time = np.round((self.trajectory.time - self.trajectory.time[0]) * 1e9).astype(np.int64) * 1e-9
        if self.config.output == "voltage" and self.config.mode != "feedforward":
            scale = self.config.pd_gain_scale if self.config.mode == "pd" else 1.0
            check_voltage_mode_stability(self.names, self.motor, self.kp * scale, self.kd * scale, self.config.rate)

    def command(self, ns: int, q: np.ndarray, q_dot: np.ndarray, theta: np.ndarray,
                theta_dot: np.ndarray) -> tuple[MotorCommand, str]:
        """The command for the state stamped ``ns`` [ns], and the fault that made it the safe one ("")."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_dot)) and np.all(np.isfinite(theta))
                and np.all(np.isfinite(theta_dot))):
            return safe_command(self.names), "non-finite value in the joint or motor state"
        outside = (q < self.q_low) | (q > self.q_high)
        if np.any(outside):
            j = int(np.flatnonzero(outside)[0])
            return safe_command(self.names), (
                f"joint {self.joints[j]} at {math.degrees(q[j]):.1f} deg is outside "
                f"[{math.degrees(self.q_low[j]):.1f}, {math.degrees(self.q_high[j]):.1f}] deg")
        if self.t_start is None:
            self.t_start = ns
        t = (ns - self.t_start) * 1e-9
        tr = self.trajectory
        setpoint = sample(self.time, tr.position, tr.velocity, tr.torque, t)
        limits = self.config.limits
        return control(self.names, setpoint, theta, theta_dot, self.motor, self.kp, self.kd, self.config.mode,
                       self.config.output, self.config.pd_gain_scale, limits.voltage, limits.current), ""
