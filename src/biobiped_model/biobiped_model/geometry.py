"""Planar leg geometry of BioBiped1: segment frames, contact points, tendon attachment points.

One source of geometry for the whole stack: the MJCF builder places its bodies and sites from
these functions, and the analytic actuation model (:mod:`biobiped_model.actuation`) evaluates the
same points as functions of the joint angles. A test checks that MuJoCo's kinematics of the built
model and these functions agree.

Frames are sagittal (x forward, z up), per leg, with the origin at the hip. The trunk does not
rotate (it slides vertically on the rig). Joint axes are -y, so that (paper's signs) hip + is
flexion, knee 0 is straight and - is flexion, ankle + is dorsiflexion, and a positive joint angle
rotates the distal segment counter-clockwise in the x-z plane.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from biobiped_model.config import BI_STRUCTURES, MONO_STRUCTURES, PlantConfig

#: Leg segments from the trunk down; segment i+1 hangs from joint i (0 hip, 1 knee, 2 ankle).
SEGMENTS = ("trunk", "thigh", "shank", "foot")
#: The two segments each joint connects (proximal, distal).
JOINT_SEGMENTS = {0: (0, 1), 1: (1, 2), 2: (2, 3)}
#: Which joints each structure spans (leg-local indices) and its kind.
STRUCTURE_JOINTS = {"gl_ilio": (0,), "vas": (1,), "pl": (1,), "sol": (2,), "ta": (2,),
                    "rf": (0, 1), "bf": (0, 1), "gas": (1, 2)}
USEAS = ("vas", "sol")


def rotation(angle: np.ndarray | float) -> np.ndarray:
    """2-D rotation matrices for angles [rad] in the x-z plane, shape (..., 2, 2)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@dataclasses.dataclass(frozen=True)
class LegGeometry:
    """Segment lengths and the foot's contact points, from the config."""

    thigh_length: float
    shank_length: float
    heel: tuple[float, float]   # in the foot (distal ankle) frame [m]
    toe: tuple[float, float]

    @classmethod
    def from_config(cls, config: PlantConfig) -> LegGeometry:
        foot = config.robot.foot
        beta = foot.sole_pitch_at_zero
        forward = np.array([np.cos(beta), np.sin(beta)])
        down = np.array([np.sin(beta), -np.cos(beta)])
        heel = foot.ankle_height * down - foot.heel_distance * forward
        toe = foot.ankle_height * down + (foot.length - foot.heel_distance) * forward
        return cls(config.robot.thigh.length, config.robot.shank.length,
                   (float(heel[0]), float(heel[1])), (float(toe[0]), float(toe[1])))

    def joint_offset(self, joint: int) -> np.ndarray:
        """Position of joint ``joint`` in its proximal segment's frame [m]."""
        return np.array([(0.0, 0.0), (0.0, -self.thigh_length), (0.0, -self.shank_length)][joint])

    def frames(self, q_leg: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Origins (..., 2) and rotations (..., 2, 2) of trunk, thigh, shank, foot, hip at the origin.

        Args:
            q_leg: Joint angles (hip, knee, ankle) [rad], shape (..., 3).
        """
        q_leg = np.asarray(q_leg, dtype=float)
        # Step 2 asks for the frames of the same record many times (lengths, moment arms, passive
        # torques of each structure): the last answer is kept (read-only arrays)
        cached = self.__dict__.get("_frames")
        if cached is not None and cached[0].shape == q_leg.shape and np.array_equal(cached[0], q_leg):
            return cached[1]
        batch = q_leg.shape[:-1]
        origins = [np.zeros(batch + (2,))]
        rotations = [np.broadcast_to(np.eye(2), batch + (2, 2))]
        absolute = np.zeros(batch)
        for joint in range(3):
            origin = origins[-1] + np.einsum("...ij,j->...i", rotations[-1], self.joint_offset(joint))
            absolute = absolute + q_leg[..., joint]
            origins.append(origin)
            rotations.append(rotation(absolute))
        for a in origins + rotations:
            a.flags.writeable = False
        object.__setattr__(self, "_frames", (q_leg.copy(), (origins, rotations)))
        return origins, rotations

    def point(self, segment: int, local: Sequence[float], q_leg: np.ndarray) -> np.ndarray:
        """Position (..., 2) of a point given in a segment's frame, from the hip [m]."""
        origins, rotations = self.frames(q_leg)
        return origins[segment] + np.einsum("...ij,j->...i", rotations[segment], np.asarray(local, float))

    def contact_points(self, q_leg: np.ndarray) -> np.ndarray:
        """Heel and toe positions from the hip, shape (..., 2, 2) [m]."""
        return np.stack([self.point(3, self.heel, q_leg), self.point(3, self.toe, q_leg)], -2)


@dataclasses.dataclass(frozen=True)
class CablePath:
    """A straight tension-only cable between two points of the leg.

    ``guide`` is on segment ``guide_segment`` (the one above the first spanned joint), ``fixation``
    on ``fixation_segment`` (the one below the last spanned joint), both in their segment frames.
    """

    name: str
    joints: tuple[int, ...]
    guide_segment: int
    guide: tuple[float, float]
    fixation_segment: int
    fixation: tuple[float, float]
    stiffness: float
    rest_length: float


def cable_paths(config: PlantConfig, include_disabled: bool = False) -> dict[str, CablePath]:
    """The cable structures of one leg (u-SEAs and passive springs), by leg-less name.

    The rest length L0 is the cable length at the structure's rest angle(s); for a u-SEA it is
    taken with the motor at theta = 0 (docs/architecture.md, "The plant model").
    """
    leg = LegGeometry.from_config(config)
    paths = {}
    for name in MONO_STRUCTURES + BI_STRUCTURES:
        spec = config.structure(name)
        if not spec.enabled and not include_disabled:
            continue
        joints = STRUCTURE_JOINTS[name]
        proximal, _ = JOINT_SEGMENTS[joints[0]]
        _, distal = JOINT_SEGMENTS[joints[-1]]
        guide = leg.joint_offset(joints[0]) + np.asarray(spec.guide_point, float)
        lever = config.structures.lever(spec.attachment)
        fixation = lever * np.array([np.cos(spec.lever_angle), np.sin(spec.lever_angle)])
        rest = np.zeros(3)
        rest[list(joints)] = [spec.rest_angle] if name in MONO_STRUCTURES else list(spec.rest_angles)
        path = CablePath(name, joints, proximal, (float(guide[0]), float(guide[1])), distal,
                         (float(fixation[0]), float(fixation[1])), spec.stiffness, 0.0)
        rest_length = float(np.linalg.norm(path_vector(leg, path, rest)))
        paths[name] = dataclasses.replace(path, rest_length=rest_length)
    return paths


def path_vector(leg: LegGeometry, path: CablePath, q_leg: np.ndarray) -> np.ndarray:
    """The vector l(q) from the fixation point to the guide point, shape (..., 2) [m]."""
    return leg.point(path.guide_segment, path.guide, q_leg) - leg.point(path.fixation_segment, path.fixation, q_leg)
