"""The layout of the plant's one-array read-out (:meth:`biobiped_sim.plant.Plant.readout`) and the
index the compiled read-out (:func:`biobiped_sim.kernel.readout`) works from.

The array holds, in this order: joint_position, joint_velocity, joint_effort (q, q_dot, tau_e,J);
motor_position, motor_velocity, motor_voltage, motor_current, motor_torque, motor_energy;
tendon_elongation, tendon_force, tendon_slack (1.0 slack); foot_in_contact (1.0 in contact),
foot_force (left x, y, z, right x, y, z); base_height, base_velocity.
"""

from __future__ import annotations

import numpy as np

from biobiped_model.config import PlantConfig
from biobiped_model.geometry import CablePath
from biobiped_model.motor import MotorModel
from biobiped_sim import mjcf
from biobiped_sim.kernel import ReadoutIndex
from biobiped_sim.model import ModelIndex

#: (quantity, what it has one entry per)
QUANTITIES = (("joint_position", "joint"), ("joint_velocity", "joint"), ("joint_effort", "joint"),
              ("motor_position", "motor"), ("motor_velocity", "motor"), ("motor_voltage", "motor"),
              ("motor_current", "motor"), ("motor_torque", "motor"), ("motor_energy", "motor"),
              ("tendon_elongation", "structure"), ("tendon_force", "structure"), ("tendon_slack", "structure"),
              ("foot_in_contact", "foot"), ("foot_force", "foot3"), ("base_height", "one"),
              ("base_velocity", "one"))


def layout(index: ModelIndex) -> dict[str, slice]:
    """Where each quantity sits in the read-out array."""
    size = {"joint": len(index.joint_names), "motor": len(index.motor_names), "structure": len(index.structure_names),
            "foot": 2, "foot3": 6, "one": 1}
    out, at = {}, 0
    for name, kind in QUANTITIES:
        out[name] = slice(at, at + size[kind])
        at += size[kind]
    return out


def readout_index(index: ModelIndex, config: PlantConfig, paths: dict[str, CablePath],
                  motor: MotorModel) -> ReadoutIndex:
    """Per structure the b-SEAs (row, motor and joint qpos) and the cables (row, MuJoCo tendon,
    winding motor qpos or -1 for a passive one; rest length and stiffness); counts, bodies, dofs
    and the laws' constants."""
    usea_motor_qpos = {n: index.output_qpos[index.usea_motor[k]] for k, n in enumerate(index.usea_names)}
    hip, hip_motor, hip_joint, cable, tendon, winding, rest, stiffness = ([] for _ in range(8))
    for i, name in enumerate(index.structure_names):
        side, kind = name.split("_", 1)
        if kind == "gl_ilio":
            hip.append(i)
            hip_motor.append(index.output_qpos[index.motor_index(f"{side}_hip_motor")])
            hip_joint.append(index.joint_qpos[index.joint_names.index(f"{side}_hip")])
            continue
        cable.append(i)
        tendon.append(index.structure_tendon[i])
        winding.append(usea_motor_qpos.get(name, -1))
        rest.append(paths[kind].rest_length)
        stiffness.append(paths[kind].stiffness)

    def ints(a):
        return np.asarray(a, dtype=np.int64).reshape(-1)

    def floats(a):
        return np.asarray(a, dtype=np.float64).reshape(-1)

    return ReadoutIndex(
        joint_qpos=ints(index.joint_qpos), joint_dof=ints(index.joint_dof), motor_qpos=ints(index.motor_qpos),
        motor_dof=ints(index.motor_dof), hip_row=ints(hip), hip_motor_qpos=ints(hip_motor),
        hip_joint_qpos=ints(hip_joint), cable_row=ints(cable), cable_tendon=ints(tendon), cable_winding=ints(winding),
        cable_rest=floats(rest), cable_stiffness=floats(stiffness), trunk_body=int(index.trunk_body),
        base_dof=-1 if index.base_dof is None else int(index.base_dof),
        supply=float(config.motor.supply_voltage), back_emf=float(motor.back_emf_constant),
        resistance=float(config.motor.armature_resistance), torque_per_amp=float(motor.torque_per_amp),
        hip_stiffness=float(config.structures.gl_ilio.stiffness), spool_radius=float(config.motor.spool_radius),
        joint_damping=float(config.unmodelled.joint_damping), limit_current=bool(config.drive.limit_current),
        current_limit=float(config.drive.current_limit),
        decay=float(mjcf.winding(config)[0]))
