"""The workspace as users meet it: packages in the ament index, executables where `ros2 run` looks."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory, get_packages_with_prefixes

PACKAGES = ("biobiped_msgs", "biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim", "biobiped_planning",
            "biobiped_control", "biobiped_viz", "biobiped_bringup", "biobiped_design")


def ros2_run_path(package: str, executable: str) -> pathlib.Path:
    """Resolves an executable the way `ros2 run` does: <prefix of package>/lib/<package>/<executable>."""
    path = pathlib.Path(get_package_prefix(package)) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f"No executable found: {path}")
    return path


def test_every_package_is_in_the_ament_index():
    index = get_packages_with_prefixes()
    for package in PACKAGES:
        assert package in index, f"{package} missing from the ament index"
        share = pathlib.Path(get_package_share_directory(package))
        assert (share / "package.xml").is_file()


@pytest.mark.process
def test_model_info_runs_as_ros2_run_would_start_it(tmp_path):
    exe = ros2_run_path("biobiped_sim", "model_info")
    out = subprocess.run([str(exe), "--mjcf", str(tmp_path / "biobiped1.xml")], capture_output=True,
                         text=True, timeout=120, check=True)
    assert "standing q_flex: hip height" in out.stdout
    assert "<key name=\"q_flex\"" in (tmp_path / "biobiped1.xml").read_text()


@pytest.mark.process
def test_model_info_reports_a_bad_override_clearly():
    exe = ros2_run_path("biobiped_sim", "model_info")
    out = subprocess.run([str(exe), "--set", "structures.vas.stiffness=-1"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2
    assert "structures.vas.stiffness: -1.0 is out of range" in out.stderr


def test_installed_config_is_the_repository_config():
    from biobiped_model.config import default_config_path

    repo = pathlib.Path(__file__).resolve().parents[1] / "config" / "biobiped1.yaml"
    assert default_config_path().read_text() == repo.read_text()


def test_custom_messages_build_and_carry_the_design_fields():
    from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates

    assert {"name", "position", "velocity", "current", "voltage", "torque"} <= set(MotorStates.get_fields_and_field_types())
    assert {"name", "mode", "voltage", "position", "velocity", "kp", "kd", "feedforward_voltage"} <= \
        set(MotorCommands.get_fields_and_field_types())
    assert (MotorCommands.VOLTAGE, MotorCommands.IMPEDANCE) == (0, 1)
    assert {"name", "elongation", "force", "slack"} <= set(TendonStates.get_fields_and_field_types())
    assert FootContacts.get_fields_and_field_types()["force"] == "sequence<geometry_msgs/Vector3>"


def test_mode_constants_agree_with_the_plant():
    from biobiped_model import motor
    from biobiped_msgs.msg import MotorCommands

    assert (motor.VOLTAGE, motor.IMPEDANCE) == (MotorCommands.VOLTAGE, MotorCommands.IMPEDANCE)


REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.process
@pytest.mark.parametrize("given", ["", "SUBNET", "SYSTEM_DEFAULT"])
def test_the_projects_scripts_keep_dds_on_loopback_whatever_the_caller_set(given):
    """scripts/run.sh (which make, the CLI and CI go through) sets loopback discovery and a domain
    of its own, even when the caller's environment asks for more."""
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"}
    if given:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = given
    code = "import os; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], os.environ['ROS_DOMAIN_ID'])"
    out = subprocess.run(["bash", str(REPO / "scripts" / "run.sh"), "python", "-c", code], env=env,
                         capture_output=True, text=True, timeout=60, check=True)
    discovery, domain = out.stdout.split()
    assert discovery == "LOCALHOST" and 0 <= int(domain) <= 232


def test_ci_sets_loopback_before_the_tests():
    text = (REPO / ".ci" / "run").read_text()
    assert "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in text
    assert text.index("ROS_AUTOMATIC_DISCOVERY_RANGE") < text.index("make test")


def test_pure_modules_import_without_mujoco():
    code = ("import sys; import biobiped_model.actuation, biobiped_model.motor, biobiped_model.config; "
            "assert 'mujoco' not in sys.modules and 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


@pytest.mark.process
def test_biobiped_run_resolves_like_ros2_run():
    cli = [sys.executable, "-m", "biobiped_bringup.cli", "run"]
    out = subprocess.run(cli + ["biobiped_sim", "model_info"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "standing q_ex" in out.stdout
    out = subprocess.run(cli + ["biobiped_sim", "sim_nod"], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "no executable 'sim_nod' in package 'biobiped_sim'; found: model_info, sim_node" in out.stderr
    out = subprocess.run(cli + ["biobiped_simm", "sim_node"], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "package 'biobiped_simm' not found" in out.stderr


@pytest.mark.process
def test_every_shell_of_the_workspace_joins_one_domain_unless_one_is_exported():
    """scripts/env.sh: with no ROS_DOMAIN_ID, each shell (each scripts/run.sh) gets the workspace's
    domain, the same every time, in 1-50 (biobiped_ros.domains.WORKSPACE); an exported one is kept."""
    base = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"}
    code = "import os; print(os.environ['ROS_DOMAIN_ID'])"

    def domain(env: dict) -> int:
        out = subprocess.run(["bash", str(REPO / "scripts" / "run.sh"), "python", "-c", code], env=env,
                             capture_output=True, text=True, timeout=60, check=True)
        return int(out.stdout.split()[-1])

    first, second = domain(base), domain(base)
    assert first == second and 1 <= first <= 50, (first, second)
    assert domain({**base, "ROS_DOMAIN_ID": "77"}) == 77
