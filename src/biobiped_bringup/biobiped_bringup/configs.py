"""The configurations a study, a design study or a bench builds, from the params file in one place.

- the robot (truth) and the planner's model (:class:`Configs`, :func:`robot_and_model`: ``--set`` on
  both, ``--plant-set`` on the robot, ``--model-set`` on the model), and a line naming the conditions;
- the planning and controller nodes' configs as the nodes themselves read them (:func:`node_config`:
  the params file's ``planning_node`` / ``controller_node`` sections, ``--set planning.x=...`` on top);
- a params file for node processes (:func:`params_file`).
"""

from __future__ import annotations

import dataclasses
import pathlib

import yaml

from biobiped_model import params
from biobiped_model.config import (
    DEFAULT_ROBOT,
    ROBOT_ONLY,
    ROBOT_SENSORS,
    PlantConfig,
    default_config_path,
    load_plant_config,
    named_robot,
)


def split_overrides(overrides) -> tuple[list[str], list[str]]:
    plant = [o for o in overrides if not o.startswith(("planning.", "controller."))]
    rest = [o for o in overrides if o.startswith(("planning.", "controller."))]
    return plant, rest


@dataclasses.dataclass(frozen=True)
class Configs:
    """The simulated robot (truth) and the model the planner and controller use: one schema."""

    robot: PlantConfig
    model: PlantConfig
    physics: str          # the named robot (config/robots.yaml: hardware, paper, ideal, ...)
    sensors: str          # "ideal": exact; "robot": the robot's encoders (ROBOT_SENSORS)

    def robot_only(self) -> dict[str, object]:
        """What the simulated robot has and the model does not know (sections unmodelled, drive,
        sensors): every such key whose value is not the ideal robot's, {key: value}."""
        robot, ideal = params.flatten(self.robot), params.flatten(self.robot.ideal())
        inert = {"unmodelled.cable_wrap_deg"} if robot["unmodelled.cable_guide_friction"] == 0.0 else set()
        return {k: v for k, v in robot.items() if k.split(".")[0] in ROBOT_ONLY and k not in inert
                and (v != ideal[k] or (k == "drive.current_limit" and robot["drive.limit_current"]))}

    def differences(self) -> dict[str, dict]:
        """Every dotted key of a parameter both have where the robot differs from the model:
        {key: {robot, model}}. The sections only the robot has (unmodelled, drive, sensors: the
        model's copies are never read) are :meth:`robot_only`'s, not here."""
        robot, model = params.flatten(self.robot), params.flatten(self.model)
        return {k: {"robot": robot[k], "model": model[k]} for k in robot
                if robot[k] != model[k] and k.split(".")[0] not in ROBOT_ONLY}


def robot_and_model(config: str | None, both=(), robot_only=(), model_only=(), ideal: bool = False,
                    sensors: str = "ideal", robot: str | None = None) -> Configs:
    """The robot and the model from the params file (section ``/**``), ``--set`` on both,
    ``--plant-set`` on the robot only and ``--model-set`` on the model only; ``robot``: the named
    robot (config/robots.yaml: ``hardware``, the default, ``paper`` or ``ideal``; ``ideal=True`` is
    ``robot="ideal"``); ``sensors`` ``robot``: the robot's encoders.

    Raises:
        ConfigError: a bad key or value, an unknown robot, or a robot-only key (unmodelled, drive,
        sensors) given to the model.
    """
    if ideal and robot not in (None, "ideal"):
        raise params.ConfigError(f"--ideal and --robot {robot}: say one")
    name = "ideal" if ideal else (robot or DEFAULT_ROBOT)
    if sensors not in ("ideal", "robot"):
        raise params.ConfigError(f"--sensors {sensors!r}; valid: ideal, robot")
    for text in model_only:
        key = params.parse_override(text)[0]
        if key.split(".")[0] in ROBOT_ONLY:
            raise params.ConfigError(f"--model-set {text}: {key} is the simulated robot's only (the model has no "
                                     f"{key.split('.')[0]}); use --plant-set")
    base = load_plant_config(config, both)
    model = params.override(base, model_only, "--model-set:")
    simulated = base.ideal() if name == "ideal" else named_robot(base, name)
    if sensors == "robot":
        simulated = simulated.replace(**ROBOT_SENSORS)
    simulated = params.override(simulated, robot_only, "--plant-set:")
    return Configs(simulated, model, name, sensors)


#: What each loss of the simulated robot is called in the conditions' line.
LOSS_WORDS = {"joint_damping": "joint damping", "cable_damping": "cable damping",
              "cable_guide_friction": "the cables' guide friction", "bsea_damping": "the b-SEA's damping",
              "gearbox_friction": "the gearheads' friction", "gearbox_backlash_deg": "the gearheads' play",
              "gearbox_efficiency": "the gearheads' efficiency", "hip_friction": "the hip transmission's friction",
              "hip_damping": "the hip transmission's damping", "inductance": "the winding's inductance",
              "current_limit": "the drive's current limit"}


def conditions_text(configs: Configs) -> str:
    """One line naming the conditions a study ran under: the named robot and what of the robot's own
    physics is on (from the robot itself, :meth:`Configs.robot_only`), its sensors, parameter errors."""
    on = [LOSS_WORDS[k.split(".")[1]] for k in configs.robot_only() if k.split(".")[1] in LOSS_WORDS]
    physics = (f"the {configs.physics} robot: " + (", ".join(on) + " on, which the planner's inverse neglects"
                                                   " unless identified" if on else "the model itself, no unmodelled physics"))
    sensors = {"ideal": "exact sensors", "robot": "the robot's encoders (grid, noise, latency)"}.get(
        configs.sensors, configs.sensors)
    other = list(configs.differences())
    errors = f"; parameter errors in {', '.join(other)}" if other else ""
    return f"{physics}; {sensors}{errors}"


def node_config(cls, config: str | None, node: str, key: str, overrides):
    """``cls`` from the ``node`` section's ``key`` subtree of the params file (the values the node
    itself would read), with the ``--set key.x=...`` overrides on top."""
    path = default_config_path() if config is None else config
    section = params.read_params_file(path, node).get(key, {})
    if not isinstance(section, dict):
        raise params.ConfigError(f"{path}: {node}.ros__parameters.{key} must be a mapping")
    own = [o[len(key) + 1:] for o in overrides if o.startswith(key + ".")]
    try:
        return params.load(cls, None, own, values=section)
    except params.ConfigError as err:
        raise params.ConfigError(f"{path} ({node}) / --set {key}: {str(err).removeprefix('config: ')}") from None


def planning_config(config: str | None, overrides, frequency: float, cycles: int):
    from biobiped_planning.config import PlanningConfig  # noqa: PLC0415

    cfg = node_config(PlanningConfig, config, "planning_node", "planning", overrides)
    return dataclasses.replace(cfg, excitation=dataclasses.replace(cfg.excitation, frequency=frequency, cycles=cycles))


def controller_config(config: str | None, mode: str, overrides):
    from biobiped_control.config import ControllerConfig  # noqa: PLC0415

    cfg = node_config(ControllerConfig, config, "controller_node", "controller", overrides)
    return dataclasses.replace(cfg, mode=mode)


def params_file(path: pathlib.Path, model: PlantConfig, sections: dict) -> pathlib.Path:
    """A ROS params file with the model in ``/**`` (every key, resolved) and node sections."""
    doc = {"/**": {"ros__parameters": params.unflatten(params.flatten(model))}}
    for node, values in sections.items():
        doc[node] = {"ros__parameters": values}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
