"""sim_node in-process (private rclpy context) and as the installed executable."""

from __future__ import annotations

import math
import signal
import subprocess
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from biobiped_model.config import load_plant_config
from biobiped_model.params import ConfigError
from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates
from biobiped_msgs.srv import ResetToKeyframe
from biobiped_ros import qos
from biobiped_ros.messages import msg_from_command, stamp_ns
from biobiped_sim.plant import MotorCommand, Plant
from biobiped_sim.sensors import Sensors
from biobiped_sim.sim_node import SimNode

PERIOD_NS = 1_000_000



def make_sim(ros, **params):
    overrides = [Parameter(k, value=v) for k, v in {"sim.lockstep_republish": 0.05, **params}.items()]
    return ros.add(SimNode(context=ros.context, parameter_overrides=overrides))


class Recorder:
    """Subscribes to the sim's topics and keeps what arrives."""

    TOPICS = {"/clock": Clock, "/joint_states": JointState, "/biobiped/motor_states": MotorStates,
              "/biobiped/tendon_states": TendonStates, "/biobiped/contacts": FootContacts,
              "/biobiped/base_odometry": Odometry, "/diagnostics": DiagnosticArray}

    def __init__(self, ros, topics=None):
        """``topics``: a subset of :data:`TOPICS` to take (default: all). Each message taken costs
        this process a deserialization; a test on the wall clock takes what it reads only."""
        self.node = ros.node("recorder")
        self.msgs = {t: [] for t in self.TOPICS}
        self._newest = {t: -1 for t in self.TOPICS}
        for topic, kind in self.TOPICS.items():
            if topics is None or topic in topics:
                self.node.create_subscription(kind, topic, lambda m, t=topic: self._take(t, m), qos.STATE)
        self.commands = self.node.create_publisher(MotorCommands, "/biobiped/motor_commands", qos.COMMAND_IN)

    def ready(self, ros):
        """Waits until the sim's first state is here and the command link is matched."""
        ros.spin_until(lambda: self.msgs["/joint_states"] and self.commands.get_subscription_count() > 0,
                       what="the sim's state and a matched command subscription")

    def _take(self, topic, msg) -> None:
        self.msgs[topic].append(msg)
        header = getattr(msg, "header", None)          # /clock has none (its stamp is .clock): not waited on
        if header is not None:
            self._newest[topic] = max(self._newest[topic], stamp_ns(header.stamp))

    def newest(self, topic="/joint_states") -> int:
        """The newest stamp taken on ``topic`` [ns] (-1: none), kept as messages arrive: a wait's
        condition runs after every callback, and recomputing it over every message taken made a
        1 kHz wait quadratic (a realtime test then fell ever further behind its sim)."""
        return self._newest[topic]

    def last(self, topic):
        return self.msgs[topic][-1]

    def joint_stamps(self):
        return self.stamps("/joint_states")

    def stamps(self, topic):
        return [stamp_ns(m.header.stamp) for m in self.msgs[topic]]

    def status(self, name):
        for array in reversed(self.msgs["/diagnostics"]):
            for status in array.status:
                if status.name == name:
                    return status
        return None


def hold(plant: Plant) -> MotorCommand:
    return plant.hold_command("q_flex")


def test_every_topic_publishes_with_the_design_names_fields_and_units(ros):
    sim = make_sim(ros)
    rec = Recorder(ros)
    ros.spin_until(lambda: all(rec.msgs[t] for t in Recorder.TOPICS), what="a message on every topic")
    plant = sim.plant
    joints = rec.last("/joint_states")
    assert list(joints.name) == ["left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle"]
    np.testing.assert_allclose(joints.position, np.radians([26, -63, 13, 26, -63, 13]), atol=1e-12)   # rad
    motors = rec.last("/biobiped/motor_states")
    assert list(motors.name) == [f"{n}_motor" for n in joints.name]
    for field in ("position", "velocity", "current", "voltage", "torque"):
        assert len(getattr(motors, field)) == 6
    np.testing.assert_allclose(motors.position, plant.standing["q_flex"].theta, atol=1e-12)
    # effort [N m]: the driver's estimate from the encoders with the model; it reads the motors'
    # side of the gearheads' play, so at the hip it is the truth plus k (theta_motor - theta_output)
    from biobiped_model.actuation import Actuation

    estimate = Actuation(sim.model_config).elastic_torques(np.array(joints.position), np.array(motors.position))
    np.testing.assert_allclose(joints.effort, estimate, rtol=1e-9, atol=1e-9)
    idx, truth = plant.index, plant.standing["q_flex"].joint_torque
    offset = plant.data.qpos[idx.motor_qpos] - plant.data.qpos[idx.output_qpos]
    np.testing.assert_allclose(np.array(joints.effort)[[0, 3]] - truth[[0, 3]],
                               sim.model_config.structures.gl_ilio.stiffness * offset[[0, 3]], rtol=1e-6, atol=1e-9)
    tendons = rec.last("/biobiped/tendon_states")
    assert list(tendons.name) == ["left_gl_ilio", "left_vas", "left_pl", "left_sol", "left_ta",
                                  "right_gl_ilio", "right_vas", "right_pl", "right_sol", "right_ta"]
    assert len(tendons.force) == len(tendons.elongation) == len(tendons.slack) == 10
    contacts = rec.last("/biobiped/contacts")
    assert list(contacts.name) == ["left_foot", "right_foot"] and all(contacts.in_contact)
    weight = plant.total_mass() * 9.81
    assert sum(f.z for f in contacts.force) == pytest.approx(weight, rel=1e-6)     # N
    odom = rec.last("/biobiped/base_odometry")
    assert odom.pose.pose.position.z == pytest.approx(plant.standing["q_flex"].hip_height)   # m
    assert {s.name for s in rec.last("/diagnostics").status} == {
        "biobiped_sim: drives", "biobiped_sim: commands", "biobiped_sim: tendons", "biobiped_sim: loop"}
    assert stamp_ns(rec.last("/clock").clock) == 0


def test_lockstep_advances_one_period_per_command_and_never_without(ros):
    sim = make_sim(ros)
    rec = Recorder(ros)
    rec.ready(ros)
    ros.spin_for(0.3)
    assert set(rec.joint_stamps()) == {0}, "no command, no progress"
    command = hold(sim.plant)
    for k in range(5):
        rec.commands.publish(msg_from_command(command, k * PERIOD_NS))
        ros.spin_until(lambda k=k: max(rec.joint_stamps()) == (k + 1) * PERIOD_NS, what=f"state {k + 1}")
    ros.spin_for(0.3)
    assert max(rec.joint_stamps()) == 5 * PERIOD_NS
    assert stamp_ns(rec.last("/clock").clock) == 5 * PERIOD_NS
    # A command for a period that is over is ignored.
    rec.commands.publish(msg_from_command(command, 2 * PERIOD_NS))
    ros.spin_for(0.2)
    assert max(rec.joint_stamps()) == 5 * PERIOD_NS
    assert sim.loop.stale == 1


@pytest.mark.parametrize("breakage", ["nan", "length", "name", "mode", "corrupt"])
def test_malformed_commands_are_rejected_and_the_node_lives_on(ros, breakage):
    sim = make_sim(ros)
    rec = Recorder(ros)
    rec.ready(ros)
    good = msg_from_command(hold(sim.plant), 0)
    bad = msg_from_command(hold(sim.plant), 0)
    if breakage == "nan":
        bad.kp[1] = math.nan
    elif breakage == "length":
        bad.voltage = bad.voltage[:4]
    elif breakage == "name":
        bad.name[0] = "left_elbow_motor"
    elif breakage == "mode":
        bad.mode = bytes([1, 1, 9, 1, 1, 1])
    else:                                  # bytes that are not a MotorCommands (cut short)
        from rclpy.serialization import serialize_message
        bad = serialize_message(bad)[:30]
    rec.commands.publish(bad)
    ros.spin_until(lambda: (s := rec.status("biobiped_sim: commands")) is not None and s.level == DiagnosticStatus.WARN,
                   what="a WARN diagnostics entry for the rejected command")
    assert sim.loop.rejected == 1
    assert max(rec.joint_stamps()) == 0, "a rejected command must not advance the sim"
    rec.commands.publish(good)
    ros.spin_until(lambda: max(rec.joint_stamps()) == PERIOD_NS, what="the valid command to be executed")


@pytest.mark.slow
def test_realtime_watchdog_zeroes_the_drives_within_the_timeout_and_recovers(ros):
    timeout = 0.02
    sim = make_sim(ros, **{"sim.mode": "realtime", "sim.watchdog_timeout": timeout})
    # The realtime sim, this recorder and the commander share one process and executor: taking all
    # seven 1 kHz streams, a busy process per core beside it left the recorder ~2 s of sim time behind
    # (its queue's depth), longer than the waits below. It takes the three it reads.
    rec = Recorder(ros, ("/joint_states", "/biobiped/motor_states", "/diagnostics"))
    commander = ros.node("commander")
    sending = {"on": True}
    command = hold(sim.plant)

    def send():     # stamped with the newest state, as the controller answers it
        if sending["on"]:
            states = rec.msgs["/joint_states"]
            rec.commands.publish(msg_from_command(command, stamp_ns(states[-1].header.stamp) if states else 0))

    commander.create_timer(0.004, send)
    ros.spin_until(lambda: not sim.loop.watchdog.tripped and len(rec.msgs["/joint_states"]) > 200, what="commanded running")
    # by stamp, as below: the last state this process took may be of a stretch before the drives
    # were enabled (a fresh clone's CI: the start-up's trip, re-enabled just before the check)
    running_ns, trips = sim.loop.now_ns, sim.loop.watchdog.trips
    ros.spin_until(lambda: rec.newest("/biobiped/motor_states") > running_ns + PERIOD_NS, what="driven states")
    until = sim.loop.watchdog.trip_ns if sim.loop.watchdog.trips > trips else None
    driven = [m for m in rec.msgs["/biobiped/motor_states"] if running_ns < stamp_ns(m.header.stamp)
              and (until is None or stamp_ns(m.header.stamp) <= until)]
    assert driven and all(np.all(np.abs(m.voltage) > 0.01) for m in driven)
    sending["on"] = False
    ros.spin_until(lambda: sim.loop.watchdog.tripped, timeout=5, what="the watchdog to trip")
    ros.spin_until(lambda: (s := rec.status("biobiped_sim: drives")) is not None and s.level == DiagnosticStatus.ERROR,
                   what="diagnostics ERROR")
    values = {kv.key: kv.value for kv in rec.status("biobiped_sim: drives").values}
    periods = (float(values["last_trip_sim_time"]) - float(values["last_command_sim_time"])) / 1e-3
    assert periods <= timeout / 1e-3 + 2, "tripped later than one period after the timeout"
    trip_ns = sim.loop.watchdog.trip_ns
    ros.spin_until(lambda: rec.newest() > trip_ns, what="a state after the trip")
    after = [m for m in rec.msgs["/biobiped/motor_states"] if stamp_ns(m.header.stamp) > trip_ns]
    assert all(np.all(np.asarray(m.voltage) == 0.0) for m in after)
    sending["on"] = True
    ros.spin_until(lambda: not sim.loop.watchdog.tripped, what="recovery")
    recovered_ns, trips = sim.loop.now_ns, sim.loop.watchdog.trips
    ros.spin_until(lambda: rec.status("biobiped_sim: drives").level == DiagnosticStatus.OK, what="diagnostics OK again")
    # by stamp: the recorder here shares the sim's executor and may still be taking states of the
    # tripped stretch (the realtime sim runs on while they queue); and up to a later trip, if this
    # loaded process let a 20 ms gap open between two of its own 4 ms commands
    ros.spin_until(lambda: rec.newest() > recovered_ns + 5 * PERIOD_NS, what="states after recovery")
    until = sim.loop.watchdog.trip_ns if sim.loop.watchdog.trips > trips else None
    after = [m for m in rec.msgs["/biobiped/motor_states"] if recovered_ns + PERIOD_NS < stamp_ns(m.header.stamp)
             and (until is None or stamp_ns(m.header.stamp) <= until)]
    assert after and all(np.any(np.abs(m.voltage) > 0.01) for m in after), "the drives apply the command again"


def test_reset_and_pause_services(ros):
    sim = make_sim(ros)
    rec = Recorder(ros)
    client = rec.node.create_client(ResetToKeyframe, "/sim_node/reset")
    pause = rec.node.create_client(SetBool, "/sim_node/set_paused")
    ros.spin_until(lambda: client.service_is_ready() and pause.service_is_ready(), what="services")
    rec.ready(ros)
    command = hold(sim.plant)
    rec.commands.publish(msg_from_command(command, 0))
    ros.spin_until(lambda: max(rec.joint_stamps()) == PERIOD_NS, what="one step")
    future = pause.call_async(SetBool.Request(data=True))
    ros.spin_until(future.done, what="pause")
    rec.commands.publish(msg_from_command(command, PERIOD_NS))
    ros.spin_for(0.2)
    assert max(rec.joint_stamps()) == PERIOD_NS, "paused: no progress"
    future = pause.call_async(SetBool.Request(data=False))
    ros.spin_until(future.done, what="resume")
    ros.spin_until(lambda: max(rec.joint_stamps()) == 2 * PERIOD_NS, what="the held command to run on resume")
    future = client.call_async(ResetToKeyframe.Request(keyframe="q_ex"))
    ros.spin_until(future.done, what="reset")
    assert future.result().success
    ros.spin_until(lambda: rec.joint_stamps()[-1] == 0, what="state at t = 0")
    np.testing.assert_allclose(rec.last("/joint_states").position, np.radians([13, -26, -13] * 2), atol=1e-12)
    future = client.call_async(ResetToKeyframe.Request(keyframe="sitting"))
    ros.spin_until(future.done, what="reset reply")
    assert not future.result().success and "valid: q_flex, q_ex" in future.result().message


@pytest.mark.parametrize("name, value, pattern", [
    ("structures.vas.stiffness", -1.0, r"parameter: structures\.vas\.stiffness: -1\.0 is out of range"),
    ("sim.mode", "fast", r"parameter sim\.mode: 'fast' is not valid; valid: one of 'lockstep', 'realtime', 'free'"),
    ("simulation.physics_step", 3e-4, r"integer multiple"),
    ("structures.vas.attachment", "four", r"structures\.vas\.attachment: expected a int"),
])
def test_a_bad_parameter_fails_start_up_with_a_clear_message(ros, name, value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        SimNode(context=ros.context, parameter_overrides=[Parameter(name, value=value)])


def run_lockstep(ros, periods: int):
    """Closes the loop through sim_node with a scripted commander; returns joint_states and commands."""
    sim = make_sim(ros)
    node = ros.node("scripted")
    log, sent = [], []
    pub = node.create_publisher(MotorCommands, "/biobiped/motor_commands", qos.COMMAND_IN)
    plant_cfg = load_plant_config()
    pose = Plant(plant_cfg).standing["q_flex"]
    kp = np.array([200.0, 30, 30, 200, 30, 30])
    kd = np.array([50.0, 8, 4, 50, 8, 4])
    names = sim.plant.index.motor_names

    def on_state(msg):
        ns = stamp_ns(msg.header.stamp)
        if log and ns == stamp_ns(log[-1].header.stamp):
            return          # a republished copy
        log.append(msg)
        k = ns // PERIOD_NS
        if k >= periods:
            return
        target = pose.theta + 0.3 * np.sin(2 * np.pi * 2.0 * k * 1e-3) * np.array([1, 1, 1, -1, -1, -1])
        command = MotorCommand.impedance(names, target, 0.0, kp, kd, pose.voltage)
        sent.append(command)
        pub.publish(msg_from_command(command, ns))

    node.create_subscription(JointState, "/joint_states", on_state, qos.STATE)
    ros.spin_until(lambda: pub.get_subscription_count() > 0, what="the command link")
    ros.spin_until(lambda: len(log) > periods, timeout=60, what=f"{periods} lockstep periods")
    return np.array([np.concatenate([m.position, m.velocity, m.effort]) for m in log]), sent


def test_lockstep_is_deterministic_and_equals_the_plant_in_process(ros):
    periods = 300
    first, sent = run_lockstep(ros, periods)
    ros.restart()          # the second run meets none of the first's nodes
    second, _ = run_lockstep(ros, periods)
    assert np.array_equal(first, second), "two lockstep runs differ"
    config = load_plant_config()
    plant = Plant(config)
    plant.reset("q_flex")
    sensors = Sensors(config, config, plant.readout_layout())       # /joint_states: what the sensors deliver
    layout = plant.readout_layout()

    def sample():
        r = sensors.measure(plant.readout())
        return np.concatenate([r[layout["joint_position"]], r[layout["joint_velocity"]], r[layout["joint_effort"]]])

    direct = [sample()]
    for command in sent:
        plant.set_command(command)
        plant.advance()
        direct.append(sample())
    assert np.array_equal(first, np.array(direct)), "the ROS path differs from the in-process plant"
    # ideal sensors: the driver's effort estimate is the structures' torque up to what the model
    # does not know (the cables' damping), within a few N m
    truth = plant.elastic_joint_torques()
    assert np.max(np.abs(first[-1, 12:] - truth)) < 5.0
    assert np.ptp(first[:, 1]) > 0.01, "the knee must actually move"


@pytest.mark.process
def test_the_installed_executable_runs_as_ros2_run_would_start_it(ros, tmp_path):
    from test_packages import ros2_run_path

    params = tmp_path / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    sim:\n      mode: free\n")
    from biobiped_ros.processes import Supervisor

    with Supervisor(tmp_path / "logs") as procs:
        procs.start("sim_node", [ros2_run_path("biobiped_sim", "sim_node"), "--ros-args", "--params-file", params])
        rec = Recorder(ros)
        ros.spin_until(lambda: len(rec.msgs["/joint_states"]) > 50 and rec.msgs["/biobiped/contacts"],
                       timeout=60, what="topics from the sim_node process")
        stamps = rec.joint_stamps()
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0], "free mode: sim time runs"
        _, out = procs.finish("sim_node", signal.SIGTERM, timeout=20)
    assert "sim_node: free" in out


@pytest.mark.process
def test_the_executable_refuses_a_bad_parameter(tmp_path):
    from test_packages import ros2_run_path

    params = tmp_path / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    motor:\n      gear_ratio: -3.0\n")
    out = subprocess.run([str(ros2_run_path("biobiped_sim", "sim_node")), "--ros-args", "--params-file", str(params)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "motor.gear_ratio: -3.0 is out of range; valid: in [1.0, 1000.0]" in out.stderr


def test_the_loop_reports_its_rate(ros):
    sim = make_sim(ros)                                              # lockstep: a rate, never WARN
    rec = Recorder(ros)
    rec.ready(ros)
    command = hold(sim.plant)
    rec.node.create_subscription(JointState, "/joint_states", lambda m: rec.commands.publish(
        msg_from_command(command, stamp_ns(m.header.stamp))), qos.STATE)
    ros.spin_until(lambda: (s := rec.status("biobiped_sim: loop")) is not None and s.message.endswith("x real time"),
                   what="a measured loop rate")
    loop = rec.status("biobiped_sim: loop")
    values = {kv.key: float(kv.value) for kv in loop.values}
    assert loop.level == DiagnosticStatus.OK and values["periods_per_second"] > 0
    # both printed rounded (3 decimals, 1 decimal): equal to within that rounding
    assert values["real_time_factor"] == pytest.approx(values["periods_per_second"] * 1e-3, abs=6e-4)


def test_realtime_warns_when_the_loop_falls_behind_the_wall_clock(ros):
    # a plant that takes 3 ms for a 1 ms period: at most a third of real time
    slow = make_sim(ros, **{"sim.mode": "realtime"})
    rec = Recorder(ros)
    advance = slow.plant.advance

    def slow_advance(*args):
        time.sleep(0.003)
        advance(*args)

    slow.plant.advance = slow_advance
    ros.spin_until(lambda: any(s.name == "biobiped_sim: loop" and s.level == DiagnosticStatus.WARN
                               for a in rec.msgs["/diagnostics"] for s in a.status), timeout=20,
                   what="a WARN loop status")
    warn = next(s for a in rec.msgs["/diagnostics"] for s in a.status
                if s.name == "biobiped_sim: loop" and s.level == DiagnosticStatus.WARN)
    assert "behind the wall clock" in warn.message
    assert float({kv.key: kv.value for kv in warn.values}["real_time_factor"]) < 0.4


def test_parameters_carry_their_ranges_and_only_the_live_ones_change(ros):
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter

    sim = make_sim(ros, **{"sim.mode": "realtime"})
    gear = sim.describe_parameter("motor.gear_ratio")
    assert gear.read_only and gear.floating_point_range[0].from_value == 1.0
    assert gear.floating_point_range[0].to_value == 1000.0
    attachment = sim.describe_parameter("structures.vas.attachment")
    assert attachment.integer_range[0].from_value == 1 and attachment.integer_range[0].to_value == 4
    mode = sim.describe_parameter("sim.mode")
    assert mode.read_only and "one of 'lockstep', 'realtime', 'free'" in mode.additional_constraints
    assert sim.get_parameter("motor.gear_ratio").type_ == Parameter.Type.DOUBLE
    # a compiled-in parameter: refused, with the reason, and nothing changes
    result = sim.set_parameters([Parameter("motor.gear_ratio", value=50.0)])[0]
    assert not result.successful and "read-only" in result.reason
    assert sim.plant_config.motor.gear_ratio != 50.0
    # a live one: applied to the running loop
    assert sim.set_parameters([Parameter("sim.watchdog_timeout", value=0.05)])[0].successful
    assert sim.loop.watchdog.timeout == 0.05 and sim.settings.watchdog_timeout == 0.05
    assert sim.set_parameters([Parameter("sim.diagnostics_period", value=0.5)])[0].successful
    assert sim.loop.diagnostics_every == 500
    # ... but only to a valid value
    bad = sim.set_parameters([Parameter("sim.watchdog_timeout", value=-1.0)])[0]
    assert not bad.successful and "out of range" in bad.reason
    assert sim.loop.watchdog.timeout == 0.05
    assert sim.describe_parameter("sim.watchdog_timeout").type == ParameterType.PARAMETER_DOUBLE
