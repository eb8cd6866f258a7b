"""A design space for ``biobiped optimize``, read from a YAML file (config/design_space.yaml):
what may change, what is minimized, and what a feasible design must hold.

    objectives: [electrical_energy_J]          # one: CMA-ES; several: a Pareto front (NSGA-II)
    speed_limit_rpm: 9000                      # the motor's rotor speed limit (a catalogue motor's own when chosen)
    parameters:
      structures.vas.stiffness: {low: 8.0e3, high: 31.0e3, log: true}
      structures.vas.attachment: {low: 1, high: 4}          # an integer key: an integer range
      structures.gas.enabled: {choices: [false, true]}
      structures.gas.rest_angles_deg[0]: {low: -60.0, high: 0.0}   # one element of a list-valued key
      catalogue.motor: {choices: [paper, illustrative-larger]}     # a motor of config/motors.yaml
      catalogue.gearbox: {choices: [43.0, 66.0, 86.0]}             # a gearbox ratio of the catalogue

Every key is a config key (checked against the schema with each bound and choice) or one of the
catalogue's two: ``catalogue.motor`` sets the motor's k_t, k_v, R_a, I_r (and the speed limit),
``catalogue.gearbox`` the gear ratio, its inertia and damping. :meth:`DesignSpace.overrides`
turns a candidate's values into the config overrides :func:`biobiped_design.design.apply` takes.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import re

from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.params import ConfigError

#: what can be minimized: a key of :func:`biobiped_design.design.requirements`' row, or a ratio
#: made from it (:func:`objective_values`)
OBJECTIVES = {
    "electrical_energy_J": "net electrical energy of the six motors over the motion [J]",
    "copper_loss_J": "R_a i^2 of the six motors over the motion [J]",
    "peak_current_ratio": "the highest peak current over the drive's current limit (1 - the current margin)",
    "peak_voltage_ratio": "the highest peak voltage over the supply (1 - the voltage margin)",
}
CATALOGUE_KEYS = ("catalogue.motor", "catalogue.gearbox")
_ELEMENT = re.compile(r"^(?P<key>[\w.]+)\[(?P<index>\d+)\]$")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One dimension of the space: a float or integer range (``low``..``high``, ``log``) or
    ``choices``."""

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple | None = None

    @property
    def categorical(self) -> bool:
        return self.choices is not None


@dataclasses.dataclass(frozen=True)
class DesignSpace:
    parameters: tuple[Parameter, ...]
    objectives: tuple[str, ...]
    speed_limit_rpm: float
    catalogue: pathlib.Path | None = None
    motors: dict = dataclasses.field(default_factory=dict)      # name -> dimensioning.Motor
    gearboxes: dict = dataclasses.field(default_factory=dict)   # ratio -> dimensioning.Gearbox
    base: dict = dataclasses.field(default_factory=dict)        # the base design, flattened (:meth:`bind`)

    def overrides(self, values: dict) -> dict:
        """A candidate's values (parameter name -> value) as config overrides (key -> value)."""
        out: dict = {}
        base_lists: dict[str, list] = {}
        for name, value in values.items():
            if name == "catalogue.motor":
                m = self.motors[value]
                out.update({"motor.torque_constant": m.k_t, "motor.speed_constant": m.k_v,
                            "motor.armature_resistance": m.R_a, "motor.rotor_inertia": m.I_r})
                continue
            if name == "catalogue.gearbox":
                g = self.gearboxes[float(value)]
                out.update({"motor.gear_ratio": g.ratio, "motor.gearbox_inertia": g.inertia,
                            "motor.viscous_damping": g.damping})
                continue
            element = _ELEMENT.match(name)
            if element:
                key, index = element["key"], int(element["index"])
                if key not in base_lists:
                    base_lists[key] = list(out.get(key) or self._base_list(key))
                base_lists[key][index] = value
                out[key] = base_lists[key]
                continue
            out[name] = value
        return out

    def speed_limit(self, values: dict) -> float:
        """The rotor speed limit [rpm] of a candidate: its catalogue motor's, else the space's."""
        motor = values.get("catalogue.motor")
        return float(self.motors[motor].max_speed) if motor is not None else self.speed_limit_rpm

    def _base_list(self, key: str) -> list:
        if not self.base:
            raise ConfigError(f"design space: {key}: a list element needs the base design (DesignSpace.bind)")
        return list(self.base[key])

    def bind(self, base: PlantConfig) -> DesignSpace:
        """This space on the base design (whose lists an element parameter changes), checked."""
        flat = params.flatten(base)
        for p in self.parameters:
            element = _ELEMENT.match(p.name)
            if element and int(element["index"]) >= len(flat[element["key"]]):
                raise ConfigError(f"design space: {p.name}: {element['key']} has {len(flat[element['key']])} elements")
        return dataclasses.replace(self, base=flat)

    def nominal(self, base: PlantConfig) -> dict:
        """The base design's value of each parameter (clipped into its range; a catalogue choice:
        the entry that matches the base, else the first)."""
        flat = params.flatten(base)
        out = {}
        for p in self.parameters:
            if p.name == "catalogue.motor":
                match = [n for n, m in self.motors.items() if math.isclose(m.k_t, flat["motor.torque_constant"])
                         and math.isclose(m.R_a, flat["motor.armature_resistance"])]
                out[p.name] = next((c for c in p.choices if c in match), p.choices[0])
                continue
            if p.name == "catalogue.gearbox":
                out[p.name] = next((c for c in p.choices if math.isclose(float(c), flat["motor.gear_ratio"])),
                                   p.choices[0])
                continue
            element = _ELEMENT.match(p.name)
            value = flat[element["key"]][int(element["index"])] if element else flat[p.name]
            if p.categorical:
                out[p.name] = value if value in p.choices else p.choices[0]
            else:
                value = min(max(value, p.low), p.high)
                out[p.name] = int(round(value)) if p.integer else float(value)
        return out


def _parameter(name: str, spec, where: str, catalogue: tuple[dict, dict]) -> Parameter:
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: {name}: expected {{low: .., high: ..}} or {{choices: [..]}}, got {spec!r}")
    unknown = set(spec) - {"low", "high", "log", "choices"}
    if unknown:
        raise ConfigError(f"{where}: {name}: unknown field(s) {', '.join(sorted(unknown))}; valid: low, high, log, choices")
    if name in CATALOGUE_KEYS:
        motors, gearboxes = catalogue
        known = motors if name == "catalogue.motor" else gearboxes
        choices = spec.get("choices")
        if not choices:
            raise ConfigError(f"{where}: {name}: give choices, e.g. {list(known)[:3]}")
        for c in choices:
            if (c if name == "catalogue.motor" else float(c)) not in known:
                raise ConfigError(f"{where}: {name}: {c!r} is not in the catalogue; valid: {', '.join(map(str, known))}")
        return Parameter(name, choices=tuple(c if name == "catalogue.motor" else float(c) for c in choices))
    element = _ELEMENT.match(name)
    key = element["key"] if element else name
    hint, _ = params.leaf(PlantConfig, key)             # unknown key -> ConfigError naming it
    if "choices" in spec:
        if {"low", "high", "log"} & set(spec):
            raise ConfigError(f"{where}: {name}: give choices or a range (low, high), not both")
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{where}: {name}: choices must be a non-empty list")
        if not element:
            choices = [params.check_leaf(PlantConfig, key, c, f"{where}: {name}") for c in choices]
        return Parameter(name, choices=tuple(dict.fromkeys(choices)))
    try:
        low, high = float(spec["low"]), float(spec["high"])
    except KeyError as err:
        raise ConfigError(f"{where}: {name}: a range needs {err.args[0]}") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {name}: low and high must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ConfigError(f"{where}: {name}: need finite low < high, got {low:g}, {high:g}")
    log = bool(spec.get("log", False))
    if log and low <= 0:
        raise ConfigError(f"{where}: {name}: a log range needs low > 0")
    integer = hint is int
    if integer and (low != int(low) or high != int(high)):
        raise ConfigError(f"{where}: {name}: an integer key takes integer bounds")
    if not element:
        for bound in (low, high):
            params.check_leaf(PlantConfig, key, int(bound) if integer else bound, f"{where}: {name}")
    return Parameter(name, low, high, log, integer)


def load_space(path: str | pathlib.Path, catalogue: str | pathlib.Path) -> DesignSpace:
    """The design space of a YAML file (see the module doc).

    Raises:
        ConfigError: naming the file, the key and what is wrong.
    """
    from biobiped_design import dimensioning  # noqa: PLC0415

    where = str(path)
    doc = params.read_yaml(path, what="design space")
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a mapping with parameters and objectives")
    unknown = set(doc) - {"parameters", "objectives", "speed_limit_rpm"}
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; valid: parameters, objectives, speed_limit_rpm")
    objectives = doc.get("objectives", ["electrical_energy_J"])
    if isinstance(objectives, str):
        objectives = [objectives]
    if not isinstance(objectives, list) or not objectives:
        raise ConfigError(f"{where}: objectives: a list of one or more of {', '.join(OBJECTIVES)}")
    for o in objectives:
        if o not in OBJECTIVES:
            raise ConfigError(f"{where}: objective {o!r}; valid: {', '.join(OBJECTIVES)}")
    if len(set(objectives)) != len(objectives):
        raise ConfigError(f"{where}: objectives repeat one: {objectives}")
    motors, gears = dimensioning.load_catalogue(catalogue)
    catalogue_entries = ({m.name: m for m in motors}, {float(g.ratio): g for g in gears})
    parameters = doc.get("parameters")
    if not isinstance(parameters, dict) or not parameters:
        raise ConfigError(f"{where}: parameters: a mapping of config keys to ranges or choices")
    space = tuple(_parameter(str(k), v, where, catalogue_entries) for k, v in parameters.items())
    keys = [p.name for p in space]
    if "catalogue.gearbox" in keys and "motor.gear_ratio" in keys:
        raise ConfigError(f"{where}: catalogue.gearbox and motor.gear_ratio both set the gear ratio; give one")
    try:
        speed = float(doc.get("speed_limit_rpm", motors[0].max_speed if motors else math.inf))
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: speed_limit_rpm must be a number") from None
    if not speed > 0:
        raise ConfigError(f"{where}: speed_limit_rpm must be positive")
    return DesignSpace(space, tuple(objectives), speed, pathlib.Path(catalogue), *catalogue_entries)


def objective_values(row: dict, space: DesignSpace) -> list[float]:
    """The candidate's objectives (minimized) from its requirements row."""
    from biobiped_bringup.pipeline import JOINTS  # noqa: PLC0415

    out = []
    for o in space.objectives:
        if o == "peak_current_ratio":
            out.append(max(row[f"{j}_current_peak_A"] for j in JOINTS) / row["current_limit_A"])
        elif o == "peak_voltage_ratio":
            out.append(max(row[f"{j}_voltage_peak_V"] for j in JOINTS) / row["supply_V"])
        else:
            out.append(float(row[o]))
    return out


def violations(row: dict, speed_limit_rpm: float) -> dict[str, float]:
    """What makes a candidate infeasible, each > 0 when violated: seconds of u-SEA push, beyond the
    supply, beyond the current limit; the peak rotor speed's excess over the limit (a fraction)."""
    from biobiped_bringup.pipeline import JOINTS  # noqa: PLC0415

    speed = max(row[f"{j}_motor_speed_peak_rpm"] for j in JOINTS)
    return {"push_s": row["push_s"], "voltage_s": row["voltage_s"], "current_s": row["current_s"],
            "speed_excess": max(0.0, speed / speed_limit_rpm - 1.0)}
