"""Design studies: vary the leg actuation design, recompute what the motors must deliver.

The paper's conclusion: "vary the spring stiffness or the attachment points for a defined leg
actuation design and recompute the changed actuation requirements demanded of the motors". A
motion's joint torques tau_e,J are a property of the motion and of the rigid robot, not of its
springs, so for a design that changes only the actuation (stiffnesses, attachments, levers, the
spool radius, the gear ratio, the supply) Step 2 alone — the inverse of that design's actuation —
gives its motor trajectories in milliseconds. A design that changes the rigid robot (segment
masses or lengths, ``robot.*``; the contact, ``contact.*``) changes the torques too: its joint
torques come from Step 1 (the prescribed method) on the motion's joint angles.

:func:`parse_axis` reads ``KEY=SPEC`` (values ``a,b,c``; a range ``start:stop:n`` or
``start:stop:n:log``), :func:`grid` makes the designs (every combination), :func:`requirements`
turns a plan into the motor requirements a designer compares, :func:`evaluate` is one design's
task (a pure function of its arguments, so that a process pool and a Dask cluster give the same
rows).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json

import numpy as np

from biobiped_bringup import pipeline
from biobiped_bringup.pipeline import JOINTS
from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.motor import MotorModel
from biobiped_model.params import ConfigError
from biobiped_model.trajectory import MotorTrajectory

RIGID_KEYS = ("robot.", "contact.")   # keys that change the rigid robot's dynamics: Step 1 per design


@dataclasses.dataclass(frozen=True)
class Axis:
    key: str
    values: tuple


def parse_axis(text: str) -> Axis:
    """``KEY=a,b,c`` or ``KEY=start:stop:n`` (n values, linear) or ``KEY=start:stop:n:log``;
    every value checked against the config schema (its type and range).

    Raises:
        ConfigError: naming the key or the value.
    """
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key:
        raise ConfigError(f"--vary {text!r}: expected KEY=VALUES, e.g. structures.vas.stiffness=10e3:20e3:8")
    params.leaf(PlantConfig, key)             # unknown key -> ConfigError
    if not spec:
        raise ConfigError(f"--vary {key}: no values")
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
            raise ConfigError(f"--vary {key}={spec}: a range is start:stop:n or start:stop:n:log")
        try:
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ConfigError(f"--vary {key}={spec}: start and stop must be numbers, n an integer") from None
        if n < 1:
            raise ConfigError(f"--vary {key}={spec}: the range is empty (n = {n})")
        if len(parts) == 4:
            if start <= 0 or stop <= 0:
                raise ConfigError(f"--vary {key}={spec}: a log range needs positive ends")
            raw = np.geomspace(start, stop, n)
        else:
            raw = np.linspace(start, stop, n)
        hint, _ = params.leaf(PlantConfig, key)
        values = [int(round(v)) if hint is int else float(v) for v in raw]
    else:
        values = [params.parse_override(f"{key}={v}")[1] for v in spec.split(",") if v.strip()]
        if not values:
            raise ConfigError(f"--vary {key}: no values")
    checked = tuple(params.check_leaf(PlantConfig, key, v, f"--vary {key}") for v in values)
    return Axis(key, tuple(dict.fromkeys(checked)))


def grid(axes: list[Axis]) -> list[dict]:
    """Every combination of the axes' values, as ``{key: value}``; the first axis varies slowest."""
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--vary: a key is given twice ({', '.join(keys)})")
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(a.values for a in axes))]


def design_id(overrides: dict) -> str:
    """A stable name for a design: a hash of its overrides (the same whatever the order)."""
    text = json.dumps(sorted(overrides.items()), default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def apply(base: PlantConfig, overrides: dict) -> PlantConfig:
    """``base`` with the design's values (validated as the config file's)."""
    return params.override(base, [f"{k}={json.dumps(v)}" for k, v in overrides.items()], "design:")


def _spans_time(violations, kind: str, period: float) -> float:
    return float(sum(v.end - v.start + period for v in violations if v.kind == kind))


def requirements(plan: MotorTrajectory, plant_config: PlantConfig) -> dict:
    """What a plan asks of the motors, per motor of the left leg (the legs move alike) and in
    total: peak and RMS output torque tau_m,d [N m], peak output and motor speed [rad/s, rpm],
    peak and RMS current [A], peak voltage (before the supply clamps it) [V]; for all six motors,
    the electrical energy (net, the integral of u i) and the copper loss R_a i^2 [J]; and the
    feasibility: time in u-SEA push spans, beyond the supply, beyond the drive's current limit."""
    from biobiped_planning.feasibility import current_spans  # noqa: PLC0415

    motor = MotorModel(plant_config.motor)
    dt = plan.sample_period
    torque = plan.torque
    current = motor.current_for_torque(torque)
    voltage = motor.voltage_for_torque(torque, plan.velocity)      # unclamped: what the motion asks
    n_g = plant_config.motor.gear_ratio
    row = {}
    for j, name in enumerate(JOINTS):
        row[f"{name}_torque_peak_Nm"] = float(np.abs(torque[:, j]).max())
        row[f"{name}_torque_rms_Nm"] = float(np.sqrt(np.mean(torque[:, j] ** 2)))
        row[f"{name}_speed_peak_rad_s"] = float(np.abs(plan.velocity[:, j]).max())
        row[f"{name}_motor_speed_peak_rpm"] = float(np.abs(plan.velocity[:, j]).max() * n_g * 60 / (2 * np.pi))
        row[f"{name}_current_peak_A"] = float(np.abs(current[:, j]).max())
        row[f"{name}_current_rms_A"] = float(np.sqrt(np.mean(current[:, j] ** 2)))
        row[f"{name}_voltage_peak_V"] = float(np.abs(voltage[:, j]).max())
    power = voltage * current
    row["electrical_energy_J"] = float(np.sum((power[1:] + power[:-1]) * 0.5) * dt)
    loss = plant_config.motor.armature_resistance * current**2
    row["copper_loss_J"] = float(np.sum((loss[1:] + loss[:-1]) * 0.5) * dt)
    spans = list(plan.violations) + current_spans(plan, plant_config)
    row["push_s"] = _spans_time(spans, "push", dt)
    row["voltage_s"] = _spans_time(spans, "voltage", dt)
    row["current_s"] = _spans_time(spans, "current", dt)
    row["feasible"] = not spans
    # what made it infeasible: each kind with where (a u-SEA's joint, a motor) and its time
    causes: dict[str, float] = {}
    for v in spans:
        causes[f"{v.kind}: {v.name}"] = causes.get(f"{v.kind}: {v.name}", 0.0) + v.end - v.start + dt
    row["infeasible_because"] = "; ".join(f"{k} {t:.3f} s" for k, t in sorted(causes.items(), key=lambda kv: -kv[1]))
    row["supply_V"] = plant_config.motor.supply_voltage
    row["current_limit_A"] = plant_config.drive.current_limit if plant_config.drive.limit_current else float("inf")
    return row


def structure_contributions(plan: MotorTrajectory, plant_config: PlantConfig) -> dict:
    """Per structure and joint of the left leg, the RMS of its torque over the plan [N m]
    (eqs. 1-3, 9-10 split by structure)."""
    from biobiped_planning.feasibility import structure_shares  # noqa: PLC0415

    out = {}
    for name, torque in structure_shares(plan, plant_config).items():
        for j, joint in enumerate(JOINTS):
            if np.any(torque[:, j]):
                out[f"share_{name}_{joint}_rms_Nm"] = float(np.sqrt(np.mean(torque[:, j] ** 2)))
    return out


def dimension_summary(plan: MotorTrajectory, plant_config: PlantConfig, motors, gears, margin: float) -> dict:
    """The catalogue's motor-gearbox combinations against a design's plan
    (:func:`biobiped_design.dimensioning.dimension`): how many are accepted, the best one (least
    energy) and its energy, or for none the closest (least worst use) and what it exceeds."""
    from biobiped_design import dimensioning  # noqa: PLC0415

    ranked = dimensioning.dimension(plan, plant_config, motors, gears, margin)
    best = ranked[0]
    return {"dimension_accepted": sum(r["accepted"] for r in ranked), "dimension_combinations": len(ranked),
            "dimension_best": f"{best['motor']} x {best['ratio']:g}",
            "dimension_best_energy_J": best["electrical_energy_J"],
            "dimension_best_exceeds": best["exceeds"]}


def needs_step1(reference, overrides: dict) -> bool:
    """A design is planned through Step 1 when it changes the rigid robot (:data:`RIGID_KEYS`) or
    the reference has no torques."""
    return reference.torque is None or any(k.startswith(RIGID_KEYS) for k in overrides)


def plan_design(reference, design: PlantConfig, planning, overrides: dict) -> MotorTrajectory:
    """The design's plan: Step 2 on the reference's torques, or Steps 1-2 when the design changes
    the rigid robot (:data:`RIGID_KEYS`) or the reference has no torques."""
    from biobiped_planning.reference import JointReference  # noqa: PLC0415
    from biobiped_planning.steps import run_step1, step2  # noqa: PLC0415

    if needs_step1(reference, overrides):
        positions = JointReference(reference.time, reference.position, None, reference.source, reference.smooth,
                                   period=reference.period)
        return step2(run_step1(positions, design, planning), design, planning)
    return step2(reference, design, planning)


def evaluate(task: dict) -> dict:
    """One design: its plan and requirements, and with ``task['step3']`` the closed loop on the
    simulated robot of that design (the study's workflow in process: open loop, Step 2 on its
    recording, model based) for duty factor, hop height, energy and sigma_q.

    ``task``: ``overrides``, ``base`` (the nominal PlantConfig), ``planning``, ``reference`` (a
    JointReference), ``step3`` (bool), ``frequency``, ``cycles``; ``dimension``: None, or the
    catalogue's (motors, gearboxes, margin) to rank against the design's plan
    (:func:`dimension_summary`). Returns the row (the design's
    values, its requirements, its structures' shares).
    """
    overrides = task["overrides"]
    row = {"design": design_id(overrides), **overrides}
    design = apply(task["base"], overrides)
    plan = plan_design(task["reference"], design, task["planning"], overrides)
    row.update(requirements(plan, design))
    row.update(structure_contributions(plan, design))
    row["planned_from"] = "steps 1-2" if needs_step1(task["reference"], overrides) else "step 2"
    if task.get("dimension"):
        row.update(dimension_summary(plan, design, *task["dimension"]))
    if task.get("step3"):
        row.update(pipeline.closed_loop_figures(design, design, task["planning"], task["frequency"], task["cycles"]))
    return row


def nominal_of(axes: list[Axis], base: PlantConfig) -> dict:
    """The base config's values of the swept keys."""
    flat = params.flatten(base)
    return {a.key: flat[a.key] for a in axes}
