"""The paper's open-loop excitation (§4): sinusoidal motor positions between two postures.

1. The gravity-compensating motor positions of q_flex and q_ex are the standing equilibria of
   the plant (:mod:`biobiped_sim.statics`: hip height from the contact law's vertical balance, joint
   torques from MuJoCo's gravity and contact Jacobians, motor angles from the inverse actuation,
   eqs. 5-8). They are the plant's keyframes.
2. Per motor y = A sin(w t + phi) + B with A = (theta_ex - theta_flex) / 2,
   B = (theta_ex + theta_flex) / 2, w = 2 pi f0. The phase phi is a parameter
   (``planning.excitation.phase_deg``): -90 deg starts the pattern in q_flex's motor positions, at
   rest; any other phase starts it elsewhere on the sinusoid, so the robot, standing in q_flex at
   t = 0, first receives a step in the commanded positions (the launch of the calibrated study,
   config/biobiped1.yaml).
The controller tracks it with PD only (no model feedforward): that is the baseline.
"""

from __future__ import annotations

import numpy as np

from biobiped_model.config import PlantConfig
from biobiped_model.trajectory import MotorTrajectory
from biobiped_sim.plant import Plant


def pattern(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """A and B of the excitation per motor (module doc), from a plant's standing poses."""
    flex, ex = plant.standing["q_flex"], plant.standing["q_ex"]
    return (ex.theta - flex.theta) / 2, (ex.theta + flex.theta) / 2


def excitation(model: PlantConfig, frequency: float, cycles: int, phase: float = -np.pi / 2) -> MotorTrajectory:
    """The excitation motor trajectory for ``cycles`` periods at ``frequency`` [Hz] with phase
    ``phase`` [rad], sampled at the control period, from the standing poses of the planner's
    ``model`` — without any of the robot's own physics (``model.ideal()``: its gearhead play, for
    one, would shift the standing motor angles) and without what the model identified of it (the
    paper's excitation, the same whatever the planner knows)."""
    plant = Plant(model.ideal().unidentified())
    flex, ex = plant.standing["q_flex"], plant.standing["q_ex"]
    period = plant.control_period
    t = np.arange(int(round(cycles / frequency / period)) + 1) * period
    amplitude, offset = pattern(plant)
    w = 2 * np.pi * frequency
    angle = w * t[:, None] + phase
    position = amplitude * np.sin(angle) + offset
    velocity = amplitude * w * np.cos(angle)
    acceleration = -amplitude * w**2 * np.sin(angle)
    q_amp, q_off = (ex.q - flex.q) / 2, (ex.q + flex.q) / 2
    joint = q_amp * np.sin(angle) + q_off
    zero = np.zeros_like(position)
    return MotorTrajectory("excitation", t, position, velocity, acceleration, zero, zero, zero, joint, zero)
