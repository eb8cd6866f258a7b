"""The paper's compliant ground contact (Table 1, its Ref. 14), per contact point.

The force law is reconstructed from the parameters' units (the paper only lists them), so it is
documented here as ours:

- normal, with penetration d = -z >= 0 and its rate d_dot = -z_dot:
  F_n = max(0, k_c d + lambda_c d d_dot)   (Hunt-Crossley-like: damping grows with depth, so the
  force is continuous at touch-down);
- tangential (x; the model is planar), stick-slip with a stick anchor x0:
  sticking: F_t = -k_fs (x - x0) - d_fs x_dot; it starts to slip when |F_t| > mu_fs F_n;
  slipping: F_t = -mu_fk F_n sign(x_dot); it sticks again (new anchor at x) when |x_dot| < v_stic,
  or when x_dot has changed sign since the last step (it passed through zero within the step: the
  paper's variable-step solver found that instant by zero-crossing detection; at a fixed step the
  sign change is how it shows, and without it the friction force chatters between +-mu_fk F_n);
  the anchor is set where the point touches down.

State (anchor, sticking) advances once per physics step, in :meth:`PaperContact.forces`.
"""

from __future__ import annotations

import numpy as np

from biobiped_sim.config import Contact


class PaperContact:
    """Contact forces for ``n`` points against the ground plane z = 0."""

    def __init__(self, params: Contact, n: int):
        self.params = params
        self.n = n
        self.reset()

    def reset(self) -> None:
        self.anchor = np.zeros(self.n)
        self.sticking = np.ones(self.n, dtype=bool)
        self.in_contact = np.zeros(self.n, dtype=bool)
        self.slip_velocity = np.zeros(self.n)

    def evaluate(self, position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, tuple]:
        """Ground reaction force on each point, shape (n, 3), world frame [N], and the contact
        state after this step (pass it to :meth:`commit` when the step is taken).

        Args:
            position: Contact point positions, (n, 3) [m].
            velocity: Their linear velocities, (n, 3) [m/s].
        """
        p = self.params
        depth = -position[:, 2]
        rate = -velocity[:, 2]
        touching = depth > 0.0
        normal = np.where(touching, np.maximum(0.0, p.stiffness * depth + p.damping * depth * rate), 0.0)

        x = position[:, 0]
        xdot = velocity[:, 0]
        touchdown = touching & ~self.in_contact
        anchor = np.where(touchdown, x, self.anchor)
        sticking = np.where(touchdown, True, self.sticking)
        # A slipping point that has (almost) stopped sticks again, anchored where it is.
        reversed_ = np.sign(xdot) * np.sign(self.slip_velocity) < 0
        restick = touching & ~sticking & ((np.abs(xdot) < p.stiction_velocity) | reversed_)
        anchor = np.where(restick, x, anchor)
        sticking = sticking | restick

        stick_force = -p.tangential_stiffness * (x - anchor) - p.tangential_damping * xdot
        sticking = sticking & ~(np.abs(stick_force) > p.mu_static * normal)
        direction = np.where(xdot != 0.0, np.sign(xdot), -np.sign(stick_force))
        slip_force = -p.mu_kinetic * normal * direction
        tangential = np.where(touching, np.where(sticking, stick_force, slip_force), 0.0)

        out = np.zeros((self.n, 3))
        out[:, 0] = tangential
        out[:, 2] = normal
        slip_velocity = np.where(touching & ~sticking, xdot, 0.0)
        return out, (anchor, sticking, touching, slip_velocity)

    def commit(self, state: tuple) -> None:
        """Takes the state :meth:`evaluate` returned as the current one."""
        self.anchor, self.sticking, self.in_contact, self.slip_velocity = state

    def forces(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """:meth:`evaluate` and :meth:`commit` in one: the forces of a step that is taken."""
        out, state = self.evaluate(position, velocity)
        self.commit(state)
        return out
