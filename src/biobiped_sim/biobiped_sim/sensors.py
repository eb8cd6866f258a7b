"""What the robot's sensors and driver deliver, from the plant's exact read-out.

Per control period, on the joint and motor states (the rest of the read-out — tendons, contacts,
the rig's odometry — is passed through exactly, as a test rig's force plates and guide would give):

- **positions**: the true angle plus white noise (``sensors.*_noise_deg``), rounded to the
  encoder's grid of 2 pi / counts (``sensors.*_counts``; 0: not quantized);
- **velocities**: exact with ideal sensors; otherwise, as a driver computes them, the backward
  difference of the measured positions over the control period;
- **joint effort**: a robot cannot measure tau_e,J; its driver estimates it from the measured q
  and theta with the nominal actuation model (:meth:`biobiped_model.actuation.Actuation.elastic_torques`,
  eqs. 1-3, 9-10, built from the *model's* config, not the robot's);
- **latency**: the joint and motor state published in period k is the one measured in period
  k - ``sensors.latency`` / control period (the first measurement until there are that many); the
  message carries the stamp of the period it is published in.

The drive's own quantities (voltage, current, torque, energy) are what the drive reports, delayed
like the rest. The exact state goes on the ground-truth topics.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig

JOINT_FIELDS = ("joint_position", "joint_velocity", "joint_effort")
MOTOR_FIELDS = ("motor_position", "motor_velocity", "motor_voltage", "motor_current", "motor_torque", "motor_energy")


def quantize(angle: np.ndarray, counts: int) -> np.ndarray:
    """``angle`` rounded to the grid of an encoder with ``counts`` per revolution (0: unchanged)."""
    if counts == 0:
        return angle
    step = 2.0 * math.pi / counts
    return np.round(angle / step) * step


class Sensors:
    """The robot's encoders and driver for one plant.

    Args:
        robot: The simulated robot's config (its ``sensors`` section, its control period).
        model: The nominal model the driver's torque estimate uses.
        layout: The plant's read-out layout (:meth:`biobiped_sim.plant.Plant.readout_layout`).
    """

    def __init__(self, robot: PlantConfig, model: PlantConfig, layout: dict[str, slice]):
        s = robot.sensors
        self.settings = s
        self.ideal = s.ideal
        self.period = robot.simulation.control_period
        self.latency = robot.latency_periods
        self.actuation = Actuation(model)
        self._q, self._qd, self._tau = (layout[f] for f in JOINT_FIELDS)
        self._th, self._thd = layout["motor_position"], layout["motor_velocity"]
        first = min(layout[f].start for f in JOINT_FIELDS + MOTOR_FIELDS)
        last = max(layout[f].stop for f in JOINT_FIELDS + MOTOR_FIELDS)
        self._delayed = slice(first, last)         # the joint and motor fields sit together
        assert all(first <= layout[f].start and layout[f].stop <= last for f in JOINT_FIELDS + MOTOR_FIELDS)
        self.reset()

    def reset(self) -> None:
        """A new run: the noise restarts from its seed, no previous measurement, no backlog."""
        self.rng = np.random.default_rng(self.settings.seed)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._queue: collections.deque[np.ndarray] = collections.deque(maxlen=self.latency + 1)

    def measure(self, truth: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The read-out as the sensors and the driver deliver it this period (``truth`` unchanged)."""
        if out is None:
            out = truth.copy()
        else:
            out[:] = truth
        if not self.ideal:
            s = self.settings
            q, theta = truth[self._q], truth[self._th]
            if s.joint_noise_deg:
                q = q + self.rng.normal(0.0, math.radians(s.joint_noise_deg), q.shape)
            if s.motor_noise_deg:
                theta = theta + self.rng.normal(0.0, math.radians(s.motor_noise_deg), theta.shape)
            q, theta = quantize(q, s.joint_counts), quantize(theta, s.motor_counts)
            if self._previous is None:
                q_dot, theta_dot = truth[self._qd], truth[self._thd]     # no previous measurement yet
            else:
                q_dot = (q - self._previous[0]) / self.period
                theta_dot = (theta - self._previous[1]) / self.period
            self._previous = (q, theta)
            out[self._q], out[self._qd], out[self._th], out[self._thd] = q, q_dot, theta, theta_dot
        self.actuation.elastic_torques_into(out[self._q], out[self._th], out[self._tau])
        if self.latency:
            self._queue.append(out[self._delayed].copy())
            out[self._delayed] = self._queue[0]
        return out
