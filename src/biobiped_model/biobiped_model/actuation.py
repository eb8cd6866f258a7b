"""BioBiped1's elastic actuation, forward and inverse (paper eqs. 1-11), as pure array functions.

The simulator applies these force laws while it steps; the planner inverts them. There is one
implementation of each law, here.

Structures per leg (docs/architecture.md, "The plant model"):
- hip b-SEA GL-ILIO: tau = k_e (theta_H - q_H), bidirectional;
- knee u-SEA VAS and ankle u-SEA SOL: a cable wound on the gearhead output (radius r_M) pulls,
  through a linear spring, on a fixation point of the distal segment:
  Delta_l = ||l(q)|| - L0 + r_M theta, F = k_e max(Delta_l, 0) l/||l||, tau = (p x F) . e_axis
  (eqs. 9-10); slack transmits nothing;
- passive PL, TA and biarticular RF, BF, GAS: the same cable law without the motor term.

Sign of the motor side. With Delta_l growing with theta (so that a larger motor angle gives a
larger extension torque, as theta_H does at the hip), the spring's reaction on the motor is the
load torque tau_e,M = +r_M ||F||, i.e. dV/dtheta of the spring energy V, and eq. 4 reads
tau_m = I theta_ddot + D theta_dot + tau_e,M. The paper's eq. 11 writes -r_M ||F|| because its
theta is counted the other way round; magnitudes are identical.

Arrays: a leg's joint angles are (..., 3) in (hip, knee, ankle); both legs are (..., 6) in the
order of :func:`biobiped_model.config.joint_names`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_model import laws
from biobiped_model.config import JOINT_TYPES, SIDES, PlantConfig
from biobiped_model.geometry import USEAS, CablePath, LegGeometry, cable_paths, path_vector

# A u-SEA asked for less tension than minus this [N] would have to push (reported by the inverse).
PUSH_TOLERANCE = 1e-6


def cable_tension(length: np.ndarray, rest_length: float, stiffness: float,
                  winding: np.ndarray | float = 0.0) -> np.ndarray:
    """Tension of a tension-only linear spring cable [N].

    Args:
        length: Geometric path length ||l(q)|| [m].
        rest_length: L0, the length at which the cable becomes taut with no winding [m].
        stiffness: k_e [N/m].
        winding: Cable wound up by a motor, r_M theta [m] (0 for a passive structure).

    The law itself is :func:`biobiped_model.laws.cable_tension`, the one the compiled physics step
    applies.
    """
    return laws.cable_tension(np.asarray(length, float), rest_length, stiffness, winding)


def cable_elongation(length: np.ndarray, rest_length: float, winding: np.ndarray | float = 0.0) -> np.ndarray:
    """Spring elongation Delta_l = ||l|| - L0 + r_M theta [m]; negative means slack by that much."""
    return np.asarray(length) - rest_length + winding


def planar_cross(r: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(r x f) . e_axis for x-z vectors and the joint axis e_axis = -y: r_x f_z - r_z f_x."""
    return r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]


@dataclasses.dataclass(frozen=True)
class LegActuation:
    """The analytic actuation of one leg, built once from the config."""

    geometry: LegGeometry
    paths: dict[str, CablePath]
    hip_stiffness: float
    spool_radius: float
    wrap_friction: float = 0.0      # identified mu phi of the u-SEAs' guides (0: neglected, the paper's)
    slide_velocity: float = 0.02    # its v_s [m/s]
    play: float = 0.0               # identified gearhead play [rad] (0: neglected)

    @classmethod
    def from_config(cls, config: PlantConfig) -> LegActuation:
        known = config.identified
        return cls(LegGeometry.from_config(config), cable_paths(config),
                   config.structures.gl_ilio.stiffness, config.motor.spool_radius,
                   known.cable_wrap_friction, known.cable_slide_velocity, np.radians(known.gearbox_backlash_deg))

    # ----------------------------------------------------------------- cable structures
    def length(self, name: str, q_leg: np.ndarray) -> np.ndarray:
        """||l(q)|| of a cable structure [m], shape (...)."""
        return np.linalg.norm(path_vector(self.geometry, self.paths[name], q_leg), axis=-1)

    def sliding(self, name: str, q_leg: np.ndarray, q_dot_leg: np.ndarray) -> np.ndarray:
        """d||l(q)||/dt [m/s]: how fast the joint's side pulls the cable out over its guide (the
        sliding speed of :func:`biobiped_model.laws.guide_tension`, which the simulated robot takes
        from MuJoCo's tendon velocity). By virtual work the unit torques of eq. 10 are -d||l||/dq, so
        it is -(unit torques) . q_dot."""
        return -np.sum(self.unit_torques(name, q_leg) * np.asarray(q_dot_leg, float), axis=-1)

    def play_offset(self, load: np.ndarray, per_radian: float) -> np.ndarray:
        """How far the rotor leads the output by the gearhead's play [rad]: half the play in the
        direction of the load, (b/2) tanh(load / (per_radian b/2)). ``per_radian``: the load the
        spring makes per radian of its motor (the b-SEA: k_e [N m/rad] for a torque; a u-SEA: k_e r_M
        [N/rad] for a tension): across a reversal the output floats over the gap while the load is
        within what the spring makes over half the play."""
        if self.play == 0.0:
            return np.zeros_like(np.asarray(load, float))
        return 0.5 * self.play * np.tanh(np.asarray(load, float) / (per_radian * 0.5 * self.play))

    def unit_torques(self, name: str, q_leg: np.ndarray) -> np.ndarray:
        """Joint torques per newton of cable tension, (p - o_j) x l/||l|| (eq. 10), shape (..., 3) [m].

        Only the joints the structure spans get a non-zero entry.
        """
        path = self.paths[name]
        q_leg = np.asarray(q_leg, float)
        vec = path_vector(self.geometry, path, q_leg)
        direction = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
        fixation = self.geometry.point(path.fixation_segment, path.fixation, q_leg)
        origins, _ = self.geometry.frames(q_leg)
        out = np.zeros(q_leg.shape)
        for joint in path.joints:
            out[..., joint] = planar_cross(fixation - origins[joint + 1], direction)
        return out

    def tension(self, name: str, q_leg: np.ndarray, theta: np.ndarray | float = 0.0) -> np.ndarray:
        """Cable tension [N]; ``theta`` (motor angle) matters only for the u-SEAs."""
        path = self.paths[name]
        winding = self.spool_radius * np.asarray(theta) if name in USEAS else 0.0
        return cable_tension(self.length(name, q_leg), path.rest_length, path.stiffness, winding)

    def structure_torques(self, name: str, q_leg: np.ndarray, theta: np.ndarray | float = 0.0) -> np.ndarray:
        """Joint torques (..., 3) a structure exerts (eqs. 9-10; b-SEA: k_e (theta - q))."""
        q_leg = np.asarray(q_leg, float)
        if name == "gl_ilio":
            out = np.zeros(q_leg.shape)
            out[..., 0] = self.hip_stiffness * (np.asarray(theta) - q_leg[..., 0])
            return out
        return self.tension(name, q_leg, theta)[..., None] * self.unit_torques(name, q_leg)

    # ----------------------------------------------------------------- whole leg
    def passive_torques(self, q_leg: np.ndarray) -> np.ndarray:
        """Sum of the torques of all passive (motor-less) structures, shape (..., 3)."""
        q_leg = np.asarray(q_leg, float)
        out = np.zeros(q_leg.shape)
        for name in self.paths:
            if name not in USEAS:
                out = out + self.structure_torques(name, q_leg)
        return out

    def motor_load_torques(self, q_leg: np.ndarray, theta_leg: np.ndarray) -> np.ndarray:
        """Transmission torques on the motors tau_e,M (eq. 11, sign as in the module doc), (..., 3)."""
        q_leg = np.asarray(q_leg, float)
        theta_leg = np.asarray(theta_leg, float)
        out = np.zeros(np.broadcast_shapes(q_leg.shape, theta_leg.shape))
        out[..., 0] = self.hip_stiffness * (theta_leg[..., 0] - q_leg[..., 0])
        for joint, name in ((1, "vas"), (2, "sol")):
            if name in self.paths:
                out[..., joint] = self.spool_radius * self.tension(name, q_leg, theta_leg[..., joint])
        return out

    def rotor_load_torques(self, q_leg: np.ndarray, rotor_leg: np.ndarray) -> np.ndarray:
        """tau_e,M on the motors (..., 3) from their rotors' angles, across the identified play b:
        the output is the rotor less b/2 towards the load (the b-SEA: k dead(theta - q), zero while
        the output floats in the gap; a u-SEA, which only pulls: its tension at theta - b/2).
        Without play, :meth:`motor_load_torques`."""
        if self.play == 0.0:
            return self.motor_load_torques(q_leg, rotor_leg)
        q_leg = np.asarray(q_leg, float)
        rotor_leg = np.asarray(rotor_leg, float)
        half = 0.5 * self.play
        out = np.zeros(np.broadcast_shapes(q_leg.shape, rotor_leg.shape))
        relative = rotor_leg[..., 0] - q_leg[..., 0]
        out[..., 0] = self.hip_stiffness * np.sign(relative) * np.maximum(np.abs(relative) - half, 0.0)
        for joint, name in ((1, "vas"), (2, "sol")):
            if name in self.paths:
                out[..., joint] = self.spool_radius * self.tension(name, q_leg, rotor_leg[..., joint] - half)
        return out

    def energy(self, q_leg: np.ndarray, theta_leg: np.ndarray) -> np.ndarray:
        """Elastic energy stored in the leg's structures [J]."""
        q_leg = np.asarray(q_leg, float)
        theta_leg = np.asarray(theta_leg, float)
        total = 0.5 * self.hip_stiffness * (theta_leg[..., 0] - q_leg[..., 0]) ** 2
        for name, path in self.paths.items():
            theta = theta_leg[..., {"vas": 1, "sol": 2}[name]] if name in USEAS else 0.0
            winding = self.spool_radius * theta if name in USEAS else 0.0
            stretch = np.maximum(cable_elongation(self.length(name, q_leg), path.rest_length, winding), 0.0)
            total = total + 0.5 * path.stiffness * stretch**2
        return total

    # ----------------------------------------------------------------- inverse (paper Step 2)
    def inverse(self, q_leg: np.ndarray, tau_leg: np.ndarray, q_dot_leg: np.ndarray | None = None) -> InverseResult:
        """Motor angles that produce joint torques ``tau_leg`` at ``q_leg`` (eqs. 5-8, 11).

        The passive structures' torques are known from q; what is left is asked of the actuated
        structure of each joint. The b-SEA has the closed form of eq. 8. A u-SEA's torque is its
        tension times the unit torque of eq. 10, which depends on q only, and its elongation is
        linear in theta: theta = (F / k_e - ||l(q)|| + L0) / r_M. Where the required tension is
        negative (the cable would have to push) theta is the one that leaves the cable just taut
        (zero tension); it is reported in ``push`` when it is below -:data:`PUSH_TOLERANCE` (a
        just-taut cable in unfiltered simulator data asks for +-1e-13 N of rounding).

        With identified losses (``identified``, :class:`biobiped_model.config.Identified`): a u-SEA's
        spring carries the joint side's tension through its guide by the capstan equation
        (:func:`biobiped_model.laws.spring_tension`, the inverse of the robot's law, at the sliding
        speed of ``q_dot_leg``; None: at rest, where the guide passes the tension on unchanged), and
        the rotor leads the loaded output by half the gearhead's play (:meth:`play_offset`): theta
        is the rotor's angle, what the motor encoder reads and the drive holds; ``motor_load`` is
        the output's.

        Args:
            q_leg: Joint angles [rad], (..., 3).
            tau_leg: Required total elastic joint torques tau_e,J [N m], (..., 3).
            q_dot_leg: Joint speeds [rad/s], (..., 3), for the guide friction (None: at rest).
        """
        q_leg = np.asarray(q_leg, float)
        tau_leg = np.asarray(tau_leg, float)
        active = tau_leg - self.passive_torques(q_leg)
        theta = np.zeros(np.broadcast_shapes(q_leg.shape, tau_leg.shape))
        tension = np.zeros_like(theta)
        push = np.zeros(theta.shape, dtype=bool)
        theta[..., 0] = q_leg[..., 0] + active[..., 0] / self.hip_stiffness
        tension[..., 0] = np.nan  # a b-SEA has no cable
        lead = np.zeros_like(theta)
        lead[..., 0] = self.play_offset(active[..., 0], self.hip_stiffness)
        for joint, name in ((1, "vas"), (2, "sol")):
            if name not in self.paths:
                raise ValueError(f"structure {name!r} is disabled: joint {JOINT_TYPES[joint]} has no actuator")
            path = self.paths[name]
            arm = self.unit_torques(name, q_leg)[..., joint]
            required = active[..., joint] / arm
            push[..., joint] = required < -PUSH_TOLERANCE
            force = np.maximum(required, 0.0)
            if self.wrap_friction != 0.0:
                moving = np.zeros(q_leg.shape[:-1]) if q_dot_leg is None else self.sliding(name, q_leg, q_dot_leg)
                force = laws.spring_tension(force, moving, self.wrap_friction, self.slide_velocity)
            theta[..., joint] = (force / path.stiffness - self.length(name, q_leg) + path.rest_length) / self.spool_radius
            tension[..., joint] = required
            lead[..., joint] = self.play_offset(force, path.stiffness * self.spool_radius)
        return InverseResult(theta + lead, self.motor_load_torques(q_leg, theta), tension, push)


@dataclasses.dataclass(frozen=True)
class InverseResult:
    """Result of :meth:`LegActuation.inverse` (shapes (..., 3))."""

    theta: np.ndarray          # motor angles [rad]
    motor_load: np.ndarray     # tau_e,M [N m]
    tension: np.ndarray        # u-SEA cable tension asked for [N]: negative = a push (NaN for the b-SEA)
    push: np.ndarray           # True where a u-SEA would have to push


class Actuation:
    """Both legs: (..., 6) arrays in :func:`joint_names` order."""

    def __init__(self, config: PlantConfig):
        self.leg = LegActuation.from_config(config)
        leg = self.leg
        rows = []
        for name, path in leg.paths.items():
            spans = [1.0 if j in path.joints else 0.0 for j in range(3)]
            motor = {"vas": 1, "sol": 2}.get(name, -1)
            rows.append([path.guide_segment, *path.guide, path.fixation_segment, *path.fixation, path.stiffness,
                         path.rest_length, motor, *spans])
        self._cables = np.array(rows, dtype=np.float64).reshape(-1, 12)
        self._constants = (float(leg.geometry.thigh_length), float(leg.geometry.shank_length),
                           float(leg.hip_stiffness), float(leg.spool_radius))
        self._one = tuple(np.empty((1, 3)) for _ in range(3))     # elastic_torques_into's buffers

    @staticmethod
    def split(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, float)
        if x.shape[-1] != 6:
            raise ValueError(f"expected 6 values per sample (left hip..right ankle), got shape {x.shape}")
        return x[..., :3], x[..., 3:]

    def _both(self, fn, *arrays: np.ndarray) -> np.ndarray:
        lefts, rights = zip(*(self.split(a) for a in arrays), strict=True)
        return np.concatenate([fn(*lefts), fn(*rights)], axis=-1)

    def elastic_torques(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """tau_e,J of all six joints (eqs. 1-3, 9-10), compiled (:func:`biobiped_model.laws.leg_elastic_torques`):
        a few microseconds per sample, so a robot's driver can estimate it from measured angles
        every control period. tests/test_actuation.py holds it equal to MuJoCo's forces of the same
        structures to 1e-9."""
        q, theta = np.broadcast_arrays(np.asarray(q, float), np.asarray(theta, float))
        if q.shape[-1] != 6:
            raise ValueError(f"expected 6 values per sample (left hip..right ankle), got shape {q.shape}")
        batch = q.shape[:-1]
        flat_q = np.ascontiguousarray(q.reshape(-1, 6))
        flat_t = np.ascontiguousarray(theta.reshape(-1, 6))
        out = np.empty(flat_q.shape)
        for side in (slice(0, 3), slice(3, 6)):
            part = np.empty((flat_q.shape[0], 3))
            laws.leg_elastic_torques(np.ascontiguousarray(flat_q[:, side]), np.ascontiguousarray(flat_t[:, side]),
                                     *self._constants, self._cables, part)
            out[:, side] = part
        return out.reshape(batch + (6,))

    def elastic_torques_into(self, q: np.ndarray, theta: np.ndarray, out: np.ndarray) -> None:
        """:meth:`elastic_torques` of one sample (six q, six theta) into ``out`` (six values; a view
        is fine): the same compiled law on the same values, without the batch handling's array
        work (a robot's driver, the simulated sensors, calls it every control period)."""
        q1, t1, part = self._one
        for side in (slice(0, 3), slice(3, 6)):
            q1[0], t1[0] = q[side], theta[side]
            laws.leg_elastic_torques(q1, t1, *self._constants, self._cables, part)
            out[side] = part[0]

    def motor_load_torques(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """tau_e,M of all six motors (eq. 11)."""
        return self._both(self.leg.motor_load_torques, q, theta)

    def rotor_load_torques(self, q: np.ndarray, rotor: np.ndarray) -> np.ndarray:
        """tau_e,M of all six motors from their rotors' angles, across the play
        (:meth:`LegActuation.rotor_load_torques`)."""
        return self._both(self.leg.rotor_load_torques, q, rotor)

    def energy(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        ql, qr = self.split(q)
        tl, tr = self.split(theta)
        return self.leg.energy(ql, tl) + self.leg.energy(qr, tr)

    def inverse(self, q: np.ndarray, tau: np.ndarray, q_dot: np.ndarray | None = None) -> InverseResult:
        """Eqs. 5-8 for both legs (:meth:`LegActuation.inverse`; ``q_dot`` for the guide friction)."""
        ql, qr = self.split(q)
        tl, tr = self.split(tau)
        dl, dr = self.split(q_dot) if q_dot is not None else (None, None)
        a, b = self.leg.inverse(ql, tl, dl), self.leg.inverse(qr, tr, dr)
        return InverseResult(*(np.concatenate([getattr(a, f.name), getattr(b, f.name)], -1)
                               for f in dataclasses.fields(InverseResult)))


def structure_names(config: PlantConfig) -> tuple[str, ...]:
    """Names of all enabled structures of both legs, ``left_gl_ilio``, ... (the TendonStates order)."""
    enabled = ("gl_ilio",) + tuple(cable_paths(config))
    return tuple(f"{side}_{name}" for side in SIDES for name in enabled)
