"""``ros2 run biobiped_sim model_info``: what the plant is built of, and its standing equilibria.

    model_info [--config FILE] [--set KEY=VALUE ...] [--mjcf OUT.xml]

Prints masses, DOFs, structures with their rest lengths, and for each standing keyframe the hip
height, motor angles and holding voltages; ``--mjcf`` writes the generated MJCF (with keyframes)
for viewing in MuJoCo's viewer.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from biobiped_model.config import load_plant_config
from biobiped_model.geometry import cable_paths
from biobiped_model.params import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="model_info", description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="dotted override")
    parser.add_argument("--mjcf", help="write the generated MJCF here")
    args = parser.parse_args(argv)
    try:
        config = load_plant_config(args.config, args.set)
    except ConfigError as err:
        print(f"model_info: {err}", file=sys.stderr)
        return 2
    from biobiped_sim.mjcf import build_xml  # noqa: PLC0415
    from biobiped_sim.plant import Plant  # noqa: PLC0415

    plant = Plant(config)
    m = plant.model
    print(f"BioBiped1 plant: {m.nq} qpos, {m.nv} dof, {m.nu} actuators, {m.ntendon} tendons, "
          f"total mass {plant.total_mass():.3f} kg")
    print(f"physics step {config.simulation.physics_step} s x {plant.substeps} = control period "
          f"{config.simulation.control_period} s; integrator {config.simulation.integrator}; "
          f"contact model {config.contact.model}")
    print("structures (per leg): gl_ilio b-SEA k_e = "
          f"{config.structures.gl_ilio.stiffness:g} N m/rad")
    for name, path in cable_paths(config).items():
        print(f"  {name:4s} k = {path.stiffness:8.1f} N/m  L0 = {path.rest_length * 1e3:7.2f} mm  "
              f"spans {['hip', 'knee', 'ankle'][path.joints[0]]}"
              + (f"+{['hip', 'knee', 'ankle'][path.joints[-1]]}" if len(path.joints) > 1 else ""))
    for key, pose in plant.standing.items():
        print(f"standing {key}: hip height {pose.hip_height:.4f} m")
        for i, motor in enumerate(plant.index.motor_names[:3]):
            print(f"  {motor.replace('left_', ''):12s} theta = {np.degrees(pose.theta[i]):8.2f} deg  "
                  f"tau_e,J = {pose.joint_torque[i]:7.3f} N m  u = {pose.voltage[i]:6.3f} V")
    if args.mjcf:
        keyframes = {k: p.qpos for k, p in plant.standing.items()}
        pathlib.Path(args.mjcf).write_text(build_xml(config, keyframes))
        print(f"wrote {args.mjcf}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
