"""Geared DC motor with quasi-static electrics, on the gearbox output side (docs/architecture.md, "The plant model").

    u = R_a i + k_v n_g theta_dot            (armature, no inductance)
    tau_motor = n_g k_t i                     (output-side motor torque)
    n_g^2 (I_r + I_g) theta_ddot = tau_motor - n_g^2 d_vg theta_dot - tau_e,M

and the drive law a motor command asks for (docs/architecture.md, "Drives"), saturated at the supply:

    VOLTAGE:   u = voltage
    IMPEDANCE: u = u_ff + kp (theta_d - theta) + kd (theta_dot_d - theta_dot)

Pure functions of arrays: the simulator, the planner (feedforward) and the controller all use
these, and nothing else, for the motor's electrics. No MuJoCo or rclpy import.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from biobiped_model.config import Motor
from biobiped_model.laws import IMPEDANCE, VOLTAGE, armature_current, drive_voltage

__all__ = ["IMPEDANCE", "MODES", "VOLTAGE", "MotorCommand", "MotorModel", "drive_voltage"]
MODES = {"VOLTAGE": VOLTAGE, "IMPEDANCE": IMPEDANCE}


@dataclasses.dataclass(frozen=True)
class MotorModel:
    """The motor electrics and mechanics of :class:`~biobiped_model.config.Motor`, output side."""

    motor: Motor

    @property
    def back_emf_constant(self) -> float:
        """Volts per rad/s of output speed, k_v n_g [V s/rad]."""
        return self.motor.speed_constant * self.motor.gear_ratio

    @property
    def torque_per_amp(self) -> float:
        """Output torque per ampere, n_g k_t [N m/A]."""
        return self.motor.gear_ratio * self.motor.torque_constant

    def saturate(self, voltage: np.ndarray) -> np.ndarray:
        """Clips a voltage to the supply, [-U, U] [V]."""
        u = self.motor.supply_voltage
        return np.clip(voltage, -u, u)

    def current(self, voltage: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Armature current i = (u - k_v n_g theta_dot) / R_a [A] for an applied voltage."""
        return armature_current(voltage, velocity, self.back_emf_constant, self.motor.armature_resistance)

    def torque(self, voltage: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Output-side motor torque n_g k_t i [N m] for an applied voltage."""
        return self.torque_per_amp * self.current(voltage, velocity)

    def current_for_torque(self, torque: np.ndarray) -> np.ndarray:
        """Current that produces an output-side motor torque [A]."""
        return np.asarray(torque) / self.torque_per_amp

    def voltage_for_torque(self, torque: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Voltage that produces ``torque`` at ``velocity`` (feedforward), unsaturated [V]."""
        return self.motor.armature_resistance * self.current_for_torque(torque) + self.back_emf_constant * np.asarray(velocity)

    def required_torque(self, acceleration: np.ndarray, velocity: np.ndarray, load: np.ndarray) -> np.ndarray:
        """Paper eq. 4 on the output side: tau_m = n_g^2 I_m theta_ddot + n_g^2 d_vg theta_dot + tau_e,M."""
        return (self.motor.reflected_inertia * np.asarray(acceleration)
                + self.motor.reflected_damping * np.asarray(velocity) + np.asarray(load))

    @staticmethod
    def geared_torque(net: np.ndarray, velocity: np.ndarray, friction, load_friction: float,
                      slide_velocity: float) -> np.ndarray:
        """The motor torque (output side) that gives the rotor ``net`` = I theta_ddot + d theta_dot +
        tau_e,M [N m] through a gearhead whose Coulomb friction is ``friction`` + ``load_friction``
        |tau_m| (the simulated robot's law: biobiped_sim.kernel, the motor dof's friction loss).

        Sliding (speed v): tau_m = net + sign(v) (f0 + c |tau_m|), in closed form: driving,
        |tau_m| = (sign(v) net + f0) / (1 - c); braking (the load drives the rotor back),
        (-sign(v) net - f0) / (1 + c). At rest the friction holds what the motor does not: the least
        |tau_m| that keeps the rotor still, max(0, (|net| - f0) / (1 + c)). Between them a blend by
        tanh(|v| / ``slide_velocity``)."""
        net, velocity = np.asarray(net, float), np.asarray(velocity, float)
        f0, c = np.asarray(friction, float), float(load_friction)
        if not (np.any(f0 != 0.0) or c != 0.0):
            return net.copy()
        s = np.where(velocity >= 0.0, 1.0, -1.0)
        driving = s * net + f0 > 0.0
        size = np.where(driving, (s * net + f0) / (1.0 - c), (-s * net - f0) / (1.0 + c))
        sliding = np.where(driving, s, -s) * size
        rest = np.sign(net) * np.maximum(0.0, (np.abs(net) - f0) / (1.0 + c))
        w = np.tanh(np.abs(velocity) / slide_velocity)
        return w * sliding + (1.0 - w) * rest

    def no_load_speed(self, voltage: float) -> float:
        """Steady output speed with no load, viscous damping included [rad/s]."""
        g = self.torque_per_amp / self.motor.armature_resistance
        return g * voltage / (g * self.back_emf_constant + self.motor.reflected_damping)

    def stall_torque(self, voltage: float) -> float:
        """Output torque at standstill [N m]."""
        return self.torque_per_amp * voltage / self.motor.armature_resistance



@dataclasses.dataclass(frozen=True)
class MotorCommand:
    """Commands for some or all motors, arrays indexed like ``name`` (the MotorCommands message)."""

    name: tuple[str, ...]
    mode: np.ndarray
    voltage: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    feedforward_voltage: np.ndarray

    ARRAYS = ("mode", "voltage", "position", "velocity", "kp", "kd", "feedforward_voltage")

    @classmethod
    def voltages(cls, names: Sequence[str], voltage: Sequence[float]) -> MotorCommand:
        """A raw-voltage command."""
        n = len(names)
        z = np.zeros(n)
        return cls(tuple(names), np.full(n, VOLTAGE, dtype=np.uint8), np.asarray(voltage, float),
                   z, z, z, z, z)

    @classmethod
    def impedance(cls, names: Sequence[str], position, velocity, kp, kd, feedforward) -> MotorCommand:
        """An impedance command u = u_ff + kp (theta_d - theta) + kd (theta_dot_d - theta_dot)."""
        n = len(names)
        arr = [np.broadcast_to(np.asarray(a, float), (n,)).copy() for a in (position, velocity, kp, kd, feedforward)]
        return cls(tuple(names), np.full(n, IMPEDANCE, dtype=np.uint8), np.zeros(n), *arr)
