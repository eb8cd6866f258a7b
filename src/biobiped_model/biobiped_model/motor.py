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
