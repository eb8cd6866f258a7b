"""The compiled MuJoCo model of BioBiped1 and the one place that resolves its element names.

:func:`compile_model` builds the MJCF from the config, computes the standing equilibria of the
paper's two postures (:mod:`biobiped_sim.statics`), and compiles the final model with them as the
keyframes ``q_flex`` and ``q_ex``.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from biobiped_model.actuation import structure_names
from biobiped_model.config import CONTACT_POINTS, SIDES, PlantConfig, joint_names, motor_names
from biobiped_model.geometry import USEAS, cable_paths
from biobiped_sim.errors import SimError
from biobiped_sim.mjcf import build_xml


class MjcfError(SimError, ValueError):
    """The model does not have an element that the stack expects."""


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise MjcfError(f"the model has no {kind.name[6:].lower()} named {name!r}")
    return i


@dataclasses.dataclass(frozen=True)
class ModelIndex:
    """Addresses of every named element the plant reads or writes (arrays in stack order)."""

    joint_names: tuple[str, ...]
    motor_names: tuple[str, ...]
    structure_names: tuple[str, ...]
    contact_names: tuple[str, ...]
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    motor_qpos: np.ndarray           # the motors' own angle (the rotor's, output side; what the encoder reads)
    motor_dof: np.ndarray
    output_qpos: np.ndarray          # the gearhead's output, where the SEAs attach: the motor's own without play
    output_dof: np.ndarray
    base_qpos: int | None
    base_dof: int | None
    trunk_body: int
    drive_actuator: np.ndarray
    emf_actuator: np.ndarray
    structure_tendon: np.ndarray
    usea_tendon: np.ndarray          # the u-SEA tendons, in the order of usea_names
    usea_names: tuple[str, ...]      # left_vas, left_sol, right_vas, right_sol
    usea_motor: np.ndarray           # index into motor arrays of each u-SEA's motor
    cable_names: tuple[str, ...]     # every cable structure (u-SEAs and passive), left then right
    cable_tendon: np.ndarray         # their tendons
    cable_motor: np.ndarray          # index into motor arrays of each one's winding motor, -1 for a passive one
    contact_site: np.ndarray         # left_heel, left_toe, right_heel, right_toe
    contact_body: np.ndarray         # the foot body of each contact point
    contact_velocity_adr: np.ndarray  # sensordata address of each point's linear velocity

    @classmethod
    def of(cls, model: mujoco.MjModel, config: PlantConfig) -> ModelIndex:
        J = mujoco.mjtObj
        joints = joint_names()
        motors = motor_names()
        paths = cable_paths(config)
        structures = structure_names(config)   # the TendonStates order
        contacts = tuple(f"{s}_{p}" for s in SIDES for p in CONTACT_POINTS)
        jid = [_id(model, J.mjOBJ_JOINT, n) for n in joints]
        mid = [_id(model, J.mjOBJ_JOINT, n) for n in motors]
        # with gearhead play, each motor drives an output of its own across the dead band
        oid = [i if mujoco.mj_name2id(model, J.mjOBJ_JOINT, n.removesuffix("_motor") + "_output") < 0
               else _id(model, J.mjOBJ_JOINT, n.removesuffix("_motor") + "_output") for n, i in zip(motors, mid, strict=True)]
        base = mujoco.mj_name2id(model, J.mjOBJ_JOINT, "base_z")
        usea_joint = {"vas": "knee", "sol": "ankle"}
        usea_pairs = [(s, n) for s in SIDES for n in USEAS if n in paths]
        usea_names = tuple(f"{s}_{n}" for s, n in usea_pairs)
        usea_motor = [motors.index(f"{s}_{usea_joint[n]}_motor") for s, n in usea_pairs]
        cable_names = tuple(f"{s}_{n}" for s in SIDES for n in paths)
        cable_motor = [usea_motor[usea_names.index(n)] if n in usea_names else -1 for n in cable_names]
        sensors = [_id(model, J.mjOBJ_SENSOR, f"{c}_velocity") for c in contacts]
        return cls(
            joint_names=joints, motor_names=motors, structure_names=structures, contact_names=contacts,
            joint_qpos=np.array([model.jnt_qposadr[i] for i in jid]),
            joint_dof=np.array([model.jnt_dofadr[i] for i in jid]),
            motor_qpos=np.array([model.jnt_qposadr[i] for i in mid]),
            motor_dof=np.array([model.jnt_dofadr[i] for i in mid]),
            output_qpos=np.array([model.jnt_qposadr[i] for i in oid]),
            output_dof=np.array([model.jnt_dofadr[i] for i in oid]),
            base_qpos=int(model.jnt_qposadr[base]) if base >= 0 else None,
            base_dof=int(model.jnt_dofadr[base]) if base >= 0 else None,
            trunk_body=_id(model, J.mjOBJ_BODY, "trunk"),
            drive_actuator=np.array([_id(model, J.mjOBJ_ACTUATOR, f"{m}_drive") for m in motors]),
            emf_actuator=np.array([_id(model, J.mjOBJ_ACTUATOR, f"{m}_emf") for m in motors]),
            structure_tendon=np.array([_id(model, J.mjOBJ_TENDON, n) for n in structures]),
            usea_tendon=np.array([_id(model, J.mjOBJ_TENDON, n) for n in usea_names], dtype=int),
            usea_names=usea_names,
            usea_motor=np.array(usea_motor, dtype=int),
            cable_names=cable_names,
            cable_tendon=np.array([_id(model, J.mjOBJ_TENDON, n) for n in cable_names], dtype=int),
            cable_motor=np.array(cable_motor, dtype=int),
            contact_site=np.array([_id(model, J.mjOBJ_SITE, c) for c in contacts]),
            contact_body=np.array([_id(model, J.mjOBJ_BODY, f"{c.split('_')[0]}_foot") for c in contacts]),
            contact_velocity_adr=np.array([model.sensor_adr[s] for s in sensors]),
        )

    def motor_index(self, name: str) -> int:
        """Position of a motor in the motor arrays; raises naming the valid motors."""
        try:
            return self.motor_names.index(name)
        except ValueError:
            raise KeyError(f"unknown motor {name!r}; valid: {', '.join(self.motor_names)}") from None


def compile_model(config: PlantConfig) -> tuple[mujoco.MjModel, ModelIndex, dict]:
    """Builds and compiles the model with the standing keyframes.

    Returns:
        The model, its index, and the standing equilibria by keyframe name
        (:class:`biobiped_sim.statics.StandingPose`).
    """
    from biobiped_sim import statics  # noqa: PLC0415  (statics needs a compiled model itself)

    bare = mujoco.MjModel.from_xml_string(build_xml(config))
    index = ModelIndex.of(bare, config)
    poses = {}
    for name in ("q_flex", "q_ex"):
        posture = getattr(config.postures, name)
        poses[name] = statics.standing_pose(bare, index, config, posture.radians, strict=False)
    keyframes = {name: pose.qpos for name, pose in poses.items()}
    model = mujoco.MjModel.from_xml_string(build_xml(config, keyframes))
    return model, ModelIndex.of(model, config), poses
