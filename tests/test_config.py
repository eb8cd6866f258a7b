"""Configuration: the YAML file, validation errors, overrides."""

from __future__ import annotations

import re

import pytest

from biobiped_model import params
from biobiped_model.config import PlantConfig, default_config_path, load_plant_config
from biobiped_model.params import ConfigError


def test_file_matches_the_defaults_and_table1(config):
    assert config == PlantConfig()
    # Paper Table 1 values, as facts
    assert config.motor.torque_constant == 2.6e-2
    assert config.motor.gear_ratio == 66.0
    assert config.structures.vas.stiffness == 15.5e3 and config.structures.vas.attachment == 4
    assert config.structures.sol.rest_angle_deg == 15.0
    assert config.contact.stiffness == 8e3 and config.contact.damping == 1e4
    assert (config.gains.hip.kp, config.gains.hip.kd) == (200.0, 50.0)
    # The paper's study ran without the biarticular structures.
    assert not (config.structures.rf.enabled or config.structures.bf.enabled or config.structures.gas.enabled)


def test_every_value_line_says_fact_or_estimate():
    """Each parameter with a number in config/biobiped1.yaml is marked as a fact or an estimate."""
    text = default_config_path().read_text()
    section = None
    for line in text.splitlines():
        if re.match(r"^ {4}[a-z]", line):
            section = line.strip().rstrip(":")
        if section not in ("robot", "motor", "structures", "contact", "gains", "unmodelled", "drive"):
            continue
        m = re.match(r"^\s+([a-z_]+):\s*([-\d.\[{][^#]*)(#.*)?$", line)
        if m:
            comment = m.group(3) or ""
            assert "fact" in comment or "estimate" in comment, f"unmarked parameter line: {line!r}"


@pytest.mark.parametrize("override, pattern", [
    ("structures.vas.stifness=3", r"structures\.vas: unknown key 'stifness'; valid keys here: attachment, "),
    ("motor.gear_ratio=abc", r"motor\.gear_ratio: expected a float, got 'abc'.*in \[1\.0, 1000\.0\]"),
    ("structures.vas.stiffness=-3", r"structures\.vas\.stiffness: -3\.0 is out of range; valid: in \[1\.0, 10000000\.0\] N/m"),
    ("contact.model=rigid", r"contact\.model: 'rigid' is not valid; valid: one of 'paper', 'mujoco'"),
    ("structures.vas.enabled=1", r"structures\.vas\.enabled: expected true or false"),
    ("structures.vas.guide_point=[1]", r"guide_point: expected 2 elements, got 1"),
    ("simulation.physics_step=0.0003", r"control_period .* integer multiple .*physics_step"),
    ("motor.gear_ratio=.nan", r"motor\.gear_ratio: nan is not finite"),
])
def test_bad_values_name_file_key_and_valid_range(override, pattern):
    with pytest.raises(ConfigError, match=pattern) as err:
        load_plant_config(None, [override])
    assert "biobiped1.yaml" in str(err.value)


def test_unknown_top_level_key_in_a_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    motr: {gear_ratio: 10}\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: unknown key 'motr'; valid keys here: contact, drive, gains, identified, motor"):
        load_plant_config(bad)


def test_malformed_files(tmp_path):
    not_yaml = tmp_path / "a.yaml"
    not_yaml.write_text("/**: [unclosed\n")
    with pytest.raises(ConfigError, match="a.yaml: not valid YAML"):
        load_plant_config(not_yaml)
    not_params = tmp_path / "b.yaml"
    not_params.write_text("/**:\n  motor: {}\n")
    with pytest.raises(ConfigError, match="'ros__parameters'"):
        load_plant_config(not_params)
    with pytest.raises(ConfigError, match="no such config file"):
        load_plant_config(tmp_path / "missing.yaml")


def test_overrides_apply_on_top_of_the_file():
    cfg = load_plant_config(None, ["structures.vas.stiffness=12.0e3", "robot.thigh.mass=2", "contact.model=mujoco"])
    assert cfg.structures.vas.stiffness == 12e3
    assert cfg.robot.thigh.mass == 2.0 and cfg.robot.thigh.length == 0.32   # rest of the group kept
    assert cfg.contact.model == "mujoco"
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        load_plant_config(None, ["novalue"])


def test_flatten_and_rebuild_round_trip(config):
    flat = params.flatten(config)
    assert flat["structures.vas.stiffness"] == 15.5e3
    assert params.build(PlantConfig, params.unflatten(flat)) == config
    assert config.replace(**{"motor.supply_voltage": 36.0}).motor.supply_voltage == 36.0
    assert params.field_meta(PlantConfig, "structures.vas.stiffness")["unit"] == "N/m"
