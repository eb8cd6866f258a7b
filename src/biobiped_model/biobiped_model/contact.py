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

State (anchors, stick/slip, in contact, slip velocity) advances once per physics step:
:meth:`PaperContact.evaluate` computes the forces and the next state from the current one, and
:meth:`PaperContact.commit` takes it when the step is taken (so reading forces changes nothing).
"""

from __future__ import annotations

import numpy as np

from biobiped_model.config import Contact
from biobiped_model.laws import contact_point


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

        The law is :func:`biobiped_model.laws.contact_point`, the one the plant's compiled step
        applies.

        Args:
            position: Contact point positions, (n, 3) [m].
            velocity: Their linear velocities, (n, 3) [m/s].
        """
        p = self.params
        params = np.array([p.stiffness, p.damping, p.tangential_stiffness, p.tangential_damping,
                           p.mu_static, p.mu_kinetic, p.stiction_velocity])
        pos, vel = np.asarray(position, float), np.asarray(velocity, float)
        out = np.zeros((self.n, 3))
        anchor, sticking = self.anchor.astype(float), self.sticking.astype(bool)
        in_contact, slip_velocity = self.in_contact.astype(bool), self.slip_velocity.astype(float)
        for i in range(self.n):
            out[i, 0], out[i, 2], anchor[i], sticking[i], in_contact[i], slip_velocity[i] = contact_point(
                params, pos[i, 0], pos[i, 2], vel[i, 0], vel[i, 2], anchor[i], sticking[i], in_contact[i],
                slip_velocity[i])
        return out, (anchor, sticking, in_contact, slip_velocity)

    def commit(self, state: tuple) -> None:
        """Takes the state :meth:`evaluate` returned as the current one."""
        self.anchor, self.sticking, self.in_contact, self.slip_velocity = state

    def forces(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """:meth:`evaluate` and :meth:`commit` in one: the forces of a step that is taken."""
        out, state = self.evaluate(position, velocity)
        self.commit(state)
        return out
