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


def test_the_named_robots_are_what_their_names_say(config):
    """config/robots.yaml: hardware is the params file's robot; ideal is PlantConfig.ideal() but for
    the sensors (--sensors sets those); paper keeps exactly the dampings and the hip transmission's
    friction the paper's forward model has, and nothing of what it does not name."""
    from biobiped_bringup.configs import robot_and_model
    from biobiped_model import params
    from biobiped_model.config import IDEAL_ROBOT, named_robot, named_robots

    robots = named_robots()
    assert set(robots) >= {"hardware", "paper", "ideal"}
    assert named_robot(config, "hardware") == config
    assert robots["ideal"] == {k: v for k, v in IDEAL_ROBOT.items() if not k.startswith("sensors.")}
    assert named_robot(config, "ideal") == config.ideal()
    paper = params.flatten(named_robot(config, "paper"))
    base = params.flatten(config)
    for kept in ("joint_damping", "cable_damping", "bsea_damping", "hip_friction", "hip_damping"):
        assert paper[f"unmodelled.{kept}"] == base[f"unmodelled.{kept}"] > 0.0, kept
    assert paper["unmodelled.gearbox_efficiency"] == 1.0 and paper["unmodelled.gearbox_backlash_deg"] == 0.0
    assert paper["unmodelled.cable_guide_friction"] == 0.0 and paper["unmodelled.gearbox_friction"] == 0.0
    assert paper["drive.limit_current"] is False and paper["drive.inductance"] == 0.0
    # what a study says of its robot: only what it has
    configs = robot_and_model(None, robot="paper")
    assert configs.physics == "paper" and configs.differences() == {}
    assert "unmodelled.gearbox_efficiency" not in configs.robot_only()
    assert "unmodelled.cable_wrap_deg" not in configs.robot_only(), "a wrap without friction is no loss"
    with pytest.raises(params.ConfigError, match="--robot 'nope': valid are hardware, paper, ideal"):
        robot_and_model(None, robot="nope")
    with pytest.raises(params.ConfigError, match="say one"):
        robot_and_model(None, robot="paper", ideal=True)
    # a plant-set run says what the robot has, not the model's copy of the section
    off = robot_and_model(None, robot_only=["unmodelled.gearbox_efficiency=1.0"])
    assert off.differences() == {} and "unmodelled.gearbox_efficiency" not in off.robot_only()


def test_a_malformed_robots_file_is_refused_with_its_place(tmp_path):
    from biobiped_model import params
    from biobiped_model.config import named_robots

    bad = tmp_path / "robots.yaml"
    bad.write_text("robots:\n  mine:\n    motor.gear_ratio: 50\n")
    with pytest.raises(params.ConfigError, match="robot 'mine': motor.gear_ratio is not the simulated robot's own"):
        named_robots(bad)
    bad.write_text("robots: [1, 2]\n")
    with pytest.raises(params.ConfigError, match="expected a mapping"):
        named_robots(bad)
    with pytest.raises(params.ConfigError, match="cannot read"):
        named_robots(tmp_path / "missing.yaml")
