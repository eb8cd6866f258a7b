"""Where a plan comes from: one function for the planning node, its replan service and ``biobiped plan``.

Sources:
- ``excitation``: the paper's open-loop sinusoidal motor excitation (PD only, no feedforward);
- ``sinusoid``: joint sinusoids between q_flex and q_ex at ``planning.excitation.frequency`` for
  ``planning.excitation.cycles``, through Steps 1 and 2;
- ``csv``: a joint reference file (``t`` plus one column per joint), Steps 1 and 2;
- ``keyframes``: postures with times in a YAML file (:func:`biobiped_planning.reference.from_keyframes_file`),
  Steps 1 and 2;
- ``designed``: a motion named by what a designer cares about, made consistent with the contacts
  (a YAML file's ``designed`` section, :func:`biobiped_planning.designed.from_designed_file`: a
  hip-height profile with the feet held, or a hop from its height, frequency and duty), Steps 1 and 2;
- ``bag``: a recorded run's ``/joint_states`` (positions and efforts = tau_e,J), Step 2 only — the
  paper's own route;
- ``positions``: a recorded run's joint angles alone, Steps 1 and 2;
- ``mean_cycle``: the mean cycle of a recorded run's joint angles at ``planning.excitation.frequency``
  (its first cycle left out), repeated ``planning.excitation.cycles`` times, Steps 1 and 2;
- ``file``: a saved trajectory (``.npz``), as it is.
Step 1 is ``planning.step1.method`` (``prescribed`` or ``pd``).
"""

from __future__ import annotations

import dataclasses

from biobiped_model.config import PlantConfig
from biobiped_model.params import ConfigError
from biobiped_model.trajectory import MotorTrajectory
from biobiped_planning.config import PlanningConfig
from biobiped_planning.reference import JointReference, from_bag, from_csv, from_keyframes_file, mean_cycle, sinusoid

SOURCES = ("excitation", "sinusoid", "csv", "keyframes", "designed", "bag", "positions", "mean_cycle", "file")
NEEDS_PATH = ("csv", "keyframes", "designed", "bag", "positions", "mean_cycle", "file")


def joint_reference(source: str, path: str, plant_config: PlantConfig, planning: PlanningConfig,
                    progress=lambda text: None) -> JointReference:
    """The joint reference of a source that has one (every source but ``excitation`` and ``file``);
    ``progress`` hears of long work (a designed hop's search)."""
    if source not in SOURCES:
        raise ConfigError(f"unknown reference source {source!r}; valid: {', '.join(SOURCES)}")
    if source in NEEDS_PATH and not path:
        raise ConfigError(f"reference.source {source!r} needs reference.path")
    period = plant_config.simulation.control_period
    excitation = planning.excitation
    if source == "sinusoid":
        postures = plant_config.postures
        return sinusoid(postures.q_flex.radians, postures.q_ex.radians, excitation.frequency,
                        excitation.cycles / excitation.frequency, period)
    if source == "csv":
        return from_csv(path)
    if source == "keyframes":
        return from_keyframes_file(path, period)
    if source == "designed":
        from biobiped_planning.designed import from_designed_file  # noqa: PLC0415

        return from_designed_file(path, plant_config, excitation.phase, progress)
    if source in ("bag", "positions", "mean_cycle"):
        recorded = from_bag(path)
        if source == "bag":
            return recorded
        positions = dataclasses.replace(recorded, torque=None, source=f"{recorded.source} (positions only)")
        if source == "positions":
            return positions
        return mean_cycle(positions, excitation.frequency, excitation.cycles)
    raise ConfigError(f"reference source {source!r} has no joint reference (it is a motor trajectory)")


def yaml_source(path) -> str:
    """``designed`` for a YAML file with a ``designed`` section, else ``keyframes``."""
    from biobiped_model.params import read_yaml  # noqa: PLC0415

    doc = read_yaml(path, ConfigError, "no such reference file")
    return "designed" if isinstance(doc, dict) and "designed" in doc else "keyframes"


def make_plan(source: str, path: str, plant_config: PlantConfig, planning: PlanningConfig) -> MotorTrajectory:
    """The plan of a source. Raises ValueError subclasses naming the problem."""
    from biobiped_planning.excitation import excitation  # noqa: PLC0415
    from biobiped_planning.steps import plan  # noqa: PLC0415

    if source == "excitation":
        return excitation(plant_config, planning.excitation.frequency, planning.excitation.cycles,
                          planning.excitation.phase)
    if source == "file":
        if not path:
            raise ConfigError("reference.source 'file' needs reference.path")
        return MotorTrajectory.load(path)
    return plan(joint_reference(source, path, plant_config, planning), plant_config, planning)
