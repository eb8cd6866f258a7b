"""Motor-gearbox dimensioning: which catalogue motors and gear ratios can run a plan.

The plan fixes what the actuation must do on the output side: the motor angles theta_d(t) (the
spool's) and, through the elastic structures, the load torque tau_e,M(t) (eq. 11). For a motor m
with a gearbox of ratio n, eq. 4 with its parameters gives the output torque the drive must make,

    tau = n^2 (I_r + I_g) theta_ddot + n^2 d_vg theta_dot + tau_e,M,

and the motor model its current i = tau / (n k_t), voltage u = R_a i + k_v n theta_dot and rotor
speed n theta_dot. A combination is accepted when, with the margin m (default 20 %), every limit
holds with that reserve: peak |u| <= supply / (1 + m), peak rotor speed <= max_speed / (1 + m),
RMS current (thermal) <= continuous_current / (1 + m), peak |i| <= the drive's current limit /
(1 + m) (the peak torque). Accepted combinations are ranked by the electrical energy of the
plan (net, the integral of u i over the six motors), the rest by how far they miss. No gearbox
efficiency: the paper's motor model has none.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig
from biobiped_model.motor import MotorModel
from biobiped_model.params import ConfigError, read_yaml
from biobiped_model.trajectory import MotorTrajectory

MOTOR_FIELDS = ("name", "source", "k_t", "k_v", "R_a", "I_r", "nominal_voltage", "continuous_current", "max_speed")
GEAR_FIELDS = ("ratio", "inertia", "damping", "source")
JOINTS = ("hip", "knee", "ankle")


@dataclasses.dataclass(frozen=True)
class Motor:
    name: str
    source: str
    k_t: float
    k_v: float
    R_a: float
    I_r: float
    nominal_voltage: float
    continuous_current: float
    max_speed: float            # rpm


@dataclasses.dataclass(frozen=True)
class Gearbox:
    ratio: float
    inertia: float
    damping: float
    source: str


def load_catalogue(path: str | pathlib.Path) -> tuple[list[Motor], list[Gearbox]]:
    """The catalogue file, every entry checked (missing or unknown field, non-positive number).

    Raises:
        ConfigError: naming the file, the entry and the field.
    """
    path = pathlib.Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("motors"), list) or not isinstance(data.get("gearboxes"), list):
        raise ConfigError(f"{path}: expected lists 'motors:' and 'gearboxes:'")

    def entries(kind, fields, cls, items):
        out = []
        for k, item in enumerate(items):
            where = f"{path}: {kind}[{k}]" + (f" ({item.get('name')})" if isinstance(item, dict) and "name" in item else "")
            if not isinstance(item, dict):
                raise ConfigError(f"{where}: expected a mapping")
            missing = [f for f in fields if f not in item]
            if missing:
                raise ConfigError(f"{where}: missing field {missing[0]!r} (fields: {', '.join(fields)})")
            unknown = sorted(set(item) - set(fields))
            if unknown:
                raise ConfigError(f"{where}: unknown field {unknown[0]!r} (fields: {', '.join(fields)})")
            values = {}
            for f in fields:
                if f in ("name", "source"):
                    if not isinstance(item[f], str) or not item[f].strip():
                        raise ConfigError(f"{where}: {f} must be a non-empty text")
                    values[f] = item[f]
                    continue
                try:
                    values[f] = float(item[f])
                except (TypeError, ValueError):
                    raise ConfigError(f"{where}: {f} = {item[f]!r} is not a number") from None
                if not np.isfinite(values[f]) or values[f] < 0 or (values[f] == 0 and f not in ("inertia", "damping")):
                    raise ConfigError(f"{where}: {f} = {item[f]!r} must be positive")
            out.append(cls(**values))
        return out

    motors = entries("motors", MOTOR_FIELDS, Motor, data["motors"])
    gears = entries("gearboxes", GEAR_FIELDS, Gearbox, data["gearboxes"])
    if not motors or not gears:
        raise ConfigError(f"{path}: needs at least one motor and one gearbox")
    names = [m.name for m in motors]
    if len(set(names)) != len(names):
        raise ConfigError(f"{path}: motor names must be unique")
    return motors, gears


def evaluate(plan: MotorTrajectory, plant_config: PlantConfig, motor: Motor, gear: Gearbox,
             margin: float = 0.2) -> dict:
    """One combination's figures on the plan and its verdict (which limits it exceeds, with numbers)."""
    load = Actuation(plant_config).motor_load_torques(plan.joint_position, plan.position)
    n = gear.ratio
    model = MotorModel(dataclasses.replace(plant_config.motor, torque_constant=motor.k_t, speed_constant=motor.k_v,
                                           armature_resistance=motor.R_a, rotor_inertia=motor.I_r, gear_ratio=n,
                                           gearbox_inertia=gear.inertia, viscous_damping=gear.damping))
    torque = model.required_torque(plan.acceleration, plan.velocity, load)      # eq. 4, this motor and gearbox
    current = model.current_for_torque(torque)
    voltage = model.voltage_for_torque(torque, plan.velocity)
    speed_rpm = np.abs(plan.velocity) * n * 60.0 / (2.0 * np.pi)
    dt = plan.sample_period
    power = voltage * current
    energy = float(np.sum((power[1:] + power[:-1]) * 0.5) * dt)
    supply = plant_config.motor.supply_voltage
    drive_limit = plant_config.drive.current_limit
    reserve = 1.0 + margin
    row = {"motor": motor.name, "ratio": n, "electrical_energy_J": energy, "source": motor.source,
           "gear_source": gear.source}
    exceeded = []
    checks = (("voltage_peak_V", np.abs(voltage).max(axis=0), min(supply, motor.nominal_voltage) / reserve,
               f"peak voltage beyond the supply ({min(supply, motor.nominal_voltage):g} V)"),
              ("speed_peak_rpm", speed_rpm.max(axis=0), motor.max_speed / reserve, f"rotor speed beyond {motor.max_speed:g} rpm"),
              ("current_rms_A", np.sqrt(np.mean(current**2, axis=0)), motor.continuous_current / reserve,
               f"RMS current beyond the continuous {motor.continuous_current:g} A (thermal)"),
              ("current_peak_A", np.abs(current).max(axis=0), drive_limit / reserve,
               f"peak current beyond the drive's {drive_limit:g} A (peak torque)"))
    worst_ratio = 0.0
    for name, values, limit, what in checks:
        for j, joint in enumerate(JOINTS):
            row[f"{joint}_{name}"] = float(values[j])
            ratio = float(values[j]) / limit
            worst_ratio = max(worst_ratio, ratio)
            if ratio > 1.0:
                exceeded.append((ratio, f"{joint}: {what}: {values[j]:.3g} > {limit:.3g}"))
    row["accepted"] = not exceeded
    row["worst_use"] = worst_ratio             # the largest value / limit: < 1 accepted
    row["exceeds"] = "; ".join(m for _, m in sorted(exceeded, reverse=True))   # the worst first
    return row


def dimension(plan: MotorTrajectory, plant_config: PlantConfig, motors: list[Motor], gears: list[Gearbox],
              margin: float = 0.2) -> list[dict]:
    """Every combination, ranked: accepted ones by electrical energy, then the rest by worst use."""
    if margin < 0:
        raise ConfigError(f"margin {margin}: must be >= 0")
    rows = [evaluate(plan, plant_config, m, g, margin) for m in motors for g in gears]
    rows.sort(key=lambda r: (not r["accepted"], r["electrical_energy_J"] if r["accepted"] else r["worst_use"]))
    for rank, row in enumerate(rows, start=1):
        row["rank"] = rank
    return rows


def text(rows: list[dict], margin: float) -> str:
    lines = [f"{'rank':>4}  {'motor':<22} {'n_g':>6}  {'energy [J]':>10}  {'worst use':>9}  verdict"]
    for r in rows:
        parts = r["exceeds"].split("; ")
        verdict = "accepted" if r["accepted"] else (
            "exceeds: " + "; ".join(parts[:2]) + (f" (+{len(parts) - 2} more)" if len(parts) > 2 else ""))
        lines.append(f"{r['rank']:>4}  {r['motor']:<22} {r['ratio']:>6g}  {r['electrical_energy_J']:>10.1f}  "
                     f"{r['worst_use']:>9.2f}  {verdict}")
    accepted = sum(r["accepted"] for r in rows)
    lines.append(f"{accepted} of {len(rows)} combinations accepted with a {100 * margin:g} % margin on every limit "
                 "(limits shown with the margin taken off; worst use: the largest value / limit over the checks and "
                 "joints; every exceeded limit in the table written with --out)")
    return "\n".join(lines)
