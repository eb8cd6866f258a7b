"""The workspace's ``ros2`` (biobiped_bringup/ros2.py): each verb against a running realtime sim,
planner and controller, in ros2cli's output layout; handing over to a real ros2cli; Ctrl-C."""

from __future__ import annotations

import contextlib
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest

from biobiped_ros.processes import Supervisor

REPO = pathlib.Path(__file__).resolve().parents[1]


class Verbs:
    """Runs ``ros2 ...`` (this workspace's) as supervised children, one at a time."""

    def __init__(self, procs: Supervisor) -> None:
        self.procs, self.n = procs, 0

    def start(self, *argv: str) -> str:
        self.n += 1
        name = f"ros2-{self.n}"
        self.procs.start(name, [sys.executable, "-m", "biobiped_bringup.ros2", *argv])
        return name

    def __call__(self, *argv: str, code: int | None = 0, timeout: float = 60.0) -> str:
        """Its output; its exit code must be ``code`` (None: any)."""
        name = self.start(*argv)
        got, output = self.procs.finish(name, None, timeout)
        assert code is None or got == code, f"ros2 {' '.join(argv)} exited {got}:\n{output}"
        return output


@contextlib.contextmanager
def running_stack(tmp: pathlib.Path):
    """A realtime sim, the planner (excitation) and the controller as processes, in the test's
    domain; yields :class:`Verbs` once the controller is active."""
    from biobiped_bringup.configs import params_file
    from biobiped_model.config import load_plant_config

    file = params_file(tmp / "params.yaml", load_plant_config(), {
        "sim_node": {"sim": {"mode": "realtime", "watchdog_timeout": 0.05}, "use_sim_time": False},
        "planning_node": {"reference": {"source": "excitation"}, "planning": {"excitation": {"cycles": 200}}},
        "controller_node": {"use_sim_time": False},
    })
    with Supervisor(tmp / "logs") as procs:
        for package, name in (("biobiped_sim", "sim_node"), ("biobiped_planning", "planning_node"),
                              ("biobiped_control", "controller_node")):
            procs.start_node(package, name, "--ros-args", "--params-file", str(file))
        verbs = Verbs(procs)
        deadline = time.monotonic() + 90
        while "active [3]" not in verbs("lifecycle", "get", "/controller_node", code=None):
            assert time.monotonic() < deadline, "the controller did not become active"
            time.sleep(0.5)
        yield verbs


def _node_and_topic_verbs(stack):
    nodes = stack("node", "list").split()
    assert {"/sim_node", "/controller_node", "/planning_node"} <= set(nodes)
    assert not any(n.startswith("/_ros2_") for n in nodes)                    # its own node is not listed
    info = stack("node", "info", "/sim_node")
    assert "  Subscribers:\n    /biobiped/motor_commands: biobiped_msgs/msg/MotorCommands" in info
    assert "    /joint_states: sensor_msgs/msg/JointState" in info.split("  Publishers:")[1]
    assert "/joint_states [sensor_msgs/msg/JointState]" in stack("topic", "list", "-t").splitlines()
    info = stack("topic", "info", "/biobiped/motor_commands")
    assert info.startswith("Type: biobiped_msgs/msg/MotorCommands\n")
    assert "Publisher count: 1" in info and "Subscription count: 1" in info


def _echo_prints_ros2clis_yaml(stack):
    out = stack("topic", "echo", "--once", "/joint_states")
    assert out.rstrip().endswith("---")
    import yaml

    msg = yaml.safe_load(out.rstrip().removesuffix("---"))
    assert list(msg) == ["header", "name", "position", "velocity", "effort"]
    assert set(msg["header"]) == {"stamp", "frame_id"} and set(msg["header"]["stamp"]) == {"sec", "nanosec"}
    assert len(msg["position"]) == 6 and all(isinstance(v, float) for v in msg["position"])
    assert re.search(r"^position:\n(- -?\d+\.\d+(e-?\d+)?\n){6}", out, re.M)        # block style, one per line


def _hz_reports_the_clock_at_about_1_khz(stack):
    out = stack("topic", "hz", "/clock", "--window", "1000", "--count", "3")
    reports = re.findall(r"average rate: ([\d.]+)\n\tmin: ([\d.]+)s max: ([\d.]+)s std dev: ([\d.]+)s window: (\d+)", out)
    assert len(reports) == 3, out
    rate = float(reports[-1][0])
    assert 800.0 < rate < 1200.0, out                 # realtime at 1 kHz (a busy machine lags, then catches up 3 at a time)
    assert int(reports[-1][4]) == 1001


def _param_verbs(stack):
    described = stack("param", "describe", "/sim_node", "sim.watchdog_timeout")
    assert described.startswith("Parameter name: sim.watchdog_timeout\n  Type: double\n")
    assert "    Min value: 0.0001\n    Max value: 10.0" in described
    assert stack("param", "get", "/sim_node", "sim.mode").strip() == "String value is: realtime"
    assert "  sim.watchdog_timeout" in stack("param", "list", "/sim_node").splitlines()
    refused = stack("param", "set", "/sim_node", "sim.mode", "free", code=1)
    assert refused.strip() == "Setting parameter failed: Trying to set a read-only parameter: sim.mode."
    assert stack("param", "set", "/sim_node", "sim.watchdog_timeout", "0.06").strip() == "Set parameter successful"
    assert stack("param", "get", "/sim_node", "sim.watchdog_timeout").strip() == "Double value is: 0.06"
    out_of_range = stack("param", "set", "/sim_node", "sim.watchdog_timeout", "100.0", code=1)
    assert out_of_range.startswith("Setting parameter failed")
    assert "Node not found: /nobody" in stack("param", "list", "/nobody", code=1)


def _service_and_lifecycle_verbs(stack):
    services = stack("service", "list", "-t").splitlines()
    assert "/sim_node/reset_statistics [std_srvs/srv/Trigger]" in services
    called = stack("service", "call", "/sim_node/reset_statistics", "std_srvs/srv/Trigger")
    assert called.startswith("requester: making request: std_srvs.srv.Trigger_Request(")
    assert "response:\nstd_srvs.srv.Trigger_Response(success=True" in called
    assert "/controller_node" in stack("lifecycle", "nodes").split()
    assert stack("lifecycle", "set", "/controller_node", "deactivate").strip() == "Transitioning successful"
    assert stack("lifecycle", "get", "/controller_node").strip() == "inactive [2]"
    assert stack("lifecycle", "set", "/controller_node", "activate").strip() == "Transitioning successful"
    assert stack("lifecycle", "get", "/controller_node").strip() == "active [3]"
    wrong = stack("lifecycle", "set", "/controller_node", "fly", code=1)
    assert "Unknown transition requested, available ones are: deactivate" in wrong


def _pub_once_is_heard(stack):
    name = stack.start("topic", "echo", "--once", "/ros2cli_test", "std_msgs/msg/String")
    time.sleep(3.0)                                     # its subscription discovered
    out = stack("topic", "pub", "--once", "/ros2cli_test", "std_msgs/msg/String", "{data: hello}")
    assert "publishing #1: std_msgs.msg.String(data='hello')" in out
    code, echoed = stack.procs.finish(name, None, 30)
    assert code == 0 and "data: hello\n---" in echoed


def _ctrl_c_ends_every_long_verb_cleanly(stack):
    for argv in (("topic", "echo", "/joint_states"), ("topic", "hz", "/clock")):
        name = stack.start(*argv)
        time.sleep(3.0)
        assert stack.procs.child(name).running()
        code, output = stack.procs.finish(name, signal.SIGINT, 10)
        assert code == 0 and "Traceback" not in output, output


def _bag_record_and_play(stack, tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    bag = tmp_path / "recorded"
    name = stack.start("bag", "record", "-o", str(bag), "/clock", "/joint_states")
    stack.procs.wait_for_output(name, r"recording", timeout=60)
    time.sleep(2.0)
    code, output = stack.procs.finish(name, signal.SIGINT, 30)
    assert code == 0, output
    from biobiped_data.bags import bag_info

    info = str(bag_info(bag))
    assert "/clock" in info and "/joint_states" in info
    # played back at 4x: /clock only (nothing of the running stack reads it: no node is on sim time)
    played = stack("bag", "play", str(bag), "-r", "4.0", "--topics", "/clock", timeout=120)
    assert "Traceback" not in played


def _bag_info_matches_biobiped_bag_info(tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    from biobiped_data.bag_writer import BagWriter
    from biobiped_data.topics import TOPICS

    bag = tmp_path / "bag"
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    writer = BagWriter(bag, {"/clock": TOPICS["/clock"]})
    for k in range(5):
        msg = Clock()
        msg.clock.nanosec = k * 1_000_000
        writer.write("/clock", k * 1_000_000, serialize_message(msg))
    writer.close()
    with Supervisor(tmp_path / "logs") as procs:
        verbs = Verbs(procs)
        ours = verbs("bag", "info", str(bag))
        procs.start("biobiped", [sys.executable, "-m", "biobiped_bringup.cli", "bag-info", str(bag)])
        code, theirs = procs.finish("biobiped", None, 60)
    assert code == 0 and ours == theirs and "/clock" in ours


def _run_launch_and_unknown_verbs(tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    with Supervisor(tmp_path / "logs") as procs:
        verbs = Verbs(procs)
        out = verbs("run", "biobiped_sim", "model_info", code=0)
        procs.start("biobiped-run", [sys.executable, "-m", "biobiped_bringup.cli", "run", "biobiped_sim", "model_info"])
        assert procs.finish("biobiped-run", None, 60) == (0, out)                 # the same executable
        launch = verbs("launch", "biobiped_bringup", "stack.launch.py", code=2)
        assert "ros2 launch: not available" in launch and "biobiped hop" in launch
        assert "not implemented on this workspace" in verbs("doctor", code=2)
        assert "Unknown interface" in verbs("interface", "show", "biobiped_msgs/msg/Nothing", code=1)
        shown = verbs("interface", "show", "biobiped_msgs/msg/MotorCommands")
        assert "float64[] feedforward_voltage" in shown


def _a_real_ros2cli_is_handed_over_to(tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    fake = tmp_path / "fake" / "ros2cli"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "cli.py").write_text("import sys\n\ndef main():\n    print('the real ros2cli:', sys.argv[1:])\n    return 0\n")
    env = dict(os.environ, PYTHONPATH=f"{fake.parent}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    with Supervisor(tmp_path / "logs", env=env) as procs:
        procs.start("ros2", [sys.executable, "-m", "biobiped_bringup.ros2", "topic", "list"])
        code, out = procs.finish("ros2", None, 60)
    assert code == 0 and "the real ros2cli: ['topic', 'list']" in out


def _the_environment_puts_ros2_on_the_path_unless_one_is_there(tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    def which(path: str) -> str:
        script = f"export PATH={path}; source {REPO / 'scripts' / 'env.sh'} --no-install; command -v ros2"
        return subprocess.run(["bash", "-c", script], capture_output=True, text=True, check=False).stdout.strip()

    assert which("/usr/bin:/bin") == str(REPO / "scripts" / "bin" / "ros2")
    native = tmp_path / "opt" / "bin"
    native.mkdir(parents=True)
    (native / "ros2").write_text("#!/bin/sh\necho native\n")
    (native / "ros2").chmod(0o755)
    assert which(f"{native}:/usr/bin:/bin") == str(native / "ros2")          # a native install keeps its ros2


# Two tests, not one per verb: each test that starts processes takes three private ROS domains of the
# session's 178 (tests/conftest.py), and the suite needs nearly all of them.
@pytest.mark.process
def test_every_verb_against_a_running_stack(tmp_path):
    with running_stack(tmp_path) as stack:
        _node_and_topic_verbs(stack)
        _echo_prints_ros2clis_yaml(stack)
        _hz_reports_the_clock_at_about_1_khz(stack)
        _param_verbs(stack)
        _service_and_lifecycle_verbs(stack)
        _pub_once_is_heard(stack)
        _ctrl_c_ends_every_long_verb_cleanly(stack)
        _bag_record_and_play(stack, tmp_path / 'bag')


@pytest.mark.process
def test_the_verbs_without_a_stack_and_the_hand_over(tmp_path):
    _bag_info_matches_biobiped_bag_info(tmp_path / 'bag_info')
    _run_launch_and_unknown_verbs(tmp_path / 'run')
    _a_real_ros2cli_is_handed_over_to(tmp_path / 'hand_over')
    _the_environment_puts_ros2_on_the_path_unless_one_is_there(tmp_path / 'path')
