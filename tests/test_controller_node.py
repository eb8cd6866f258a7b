"""controller_node in-process: lifecycle, timing in sim time, safety, and the closed loop with sim_node."""

from __future__ import annotations

import ctypes
import dataclasses
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import State
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_control.controller_node import ControllerNode
from biobiped_model import params
from biobiped_model.config import joint_names, load_plant_config, motor_names
from biobiped_model.motor import IMPEDANCE, VOLTAGE
from biobiped_model.trajectory import MotorTrajectory
from biobiped_msgs.msg import MotorCommands, MotorStates
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_planning.config import PlanningConfig
from biobiped_planning.reference import JointReference
from biobiped_planning.steps import plan
from biobiped_ros import qos
from biobiped_ros.messages import f64, msg_from_command, stamp, stamp_ns
from biobiped_ros.trajectory_msgs import to_msg
from biobiped_sim.plant import Plant

MS = 1_000_000



def hold_trajectory(config) -> MotorTrajectory:
    """Stand in q_flex: constant motor angles and the holding torque."""
    pose = Plant(config).standing["q_flex"]
    n = 1001
    t = np.arange(n) * 1e-3
    rep = lambda a: np.tile(a, (n, 1))  # noqa: E731
    z = np.zeros((n, 6))
    return MotorTrajectory("model_based", t, rep(pose.theta), z, z, rep(pose.motor_load), rep(pose.voltage),
                           z, rep(pose.q), rep(pose.joint_torque))


class Rig:
    """A scripted robot: publishes /clock, encoders and drive states; records the commands."""

    def __init__(self, ros, config):
        self.node = ros.node("scripted_rig")
        self.clock = self.node.create_publisher(Clock, "/clock", 10)
        self.joints = self.node.create_publisher(JointState, "/joint_states", qos.STATE_IN)
        self.motors = self.node.create_publisher(MotorStates, "/biobiped/motor_states", qos.STATE_IN)
        self.trajectory = self.node.create_publisher(MotorTrajectoryMsg, "/biobiped/trajectory", qos.TRAJECTORY)
        self.commands = []
        self.node.create_subscription(MotorCommands, "/biobiped/motor_commands", self.commands.append, qos.COMMAND_OUT)
        pose = Plant(config).standing["q_flex"]
        self.q, self.theta = pose.q.copy(), pose.theta.copy()

    def tick(self, ns: int, state: bool = True, q=None) -> None:
        self.clock.publish(Clock(clock=stamp(ns)))
        if not state:
            return
        j = JointState(name=list(joint_names()))
        j.header.stamp = stamp(ns)
        j.position, j.velocity, j.effort = f64(self.q if q is None else q), f64(np.zeros(6)), f64(np.zeros(6))
        m = MotorStates(name=list(motor_names()))
        m.header.stamp = stamp(ns)
        m.position, m.velocity = f64(self.theta), f64(np.zeros(6))
        m.current = m.voltage = m.torque = f64(np.zeros(6))
        self.motors.publish(m)     # the order must not matter: motor states first here
        self.joints.publish(j)

    def stamps(self):
        return [stamp_ns(c.header.stamp) for c in self.commands]


@pytest.fixture(params=["python", "compiled"])
def loop(request):
    """The controller's per-period path (controller.loop): the node's tests hold for both."""
    return request.param


def make_controller(ros, loop="python", **params):
    overrides = ([Parameter("use_sim_time", value=True), Parameter("controller.loop", value=loop)]
                 + [Parameter(k, value=v) for k, v in params.items()])
    return ros.add(ControllerNode(context=ros.context, parameter_overrides=overrides))


def connected(ros, rig, node):
    ros.spin_until(lambda: rig.joints.get_subscription_count() > 0 and rig.motors.get_subscription_count() > 0
                   and len(rig.node.get_publishers_info_by_topic("/biobiped/motor_commands")) > 0,
                   what="the controller's topics")


def activated(ros, rig, node, config):
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    rig.trajectory.publish(to_msg(hold_trajectory(config)))
    ros.spin_until(lambda: node.trajectory is not None, what="the trajectory")
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    connected(ros, rig, node)


def run_ticks(ros, rig, ticks, **kwargs):
    for ns in ticks:
        before = len(rig.commands)
        rig.tick(ns, **kwargs)
        if kwargs.get("state", True):
            ros.spin_until(lambda before=before: len(rig.commands) > before, what=f"a command for {ns / MS:g} ms")
        else:
            ros.spin_for(0.02)


def test_lifecycle_transitions(ros, config, loop):
    rig = Rig(ros, config)
    node = make_controller(ros, loop)
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.FAILURE, "no trajectory yet"
    rig.trajectory.publish(to_msg(hold_trajectory(config)))
    ros.spin_until(lambda: node.trajectory is not None, what="the trajectory")
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert node._state_machine.current_state[0] == State.PRIMARY_STATE_ACTIVE
    connected(ros, rig, node)
    run_ticks(ros, rig, [0, MS, 2 * MS])
    assert all(np.all(np.asarray(c.mode) == IMPEDANCE) for c in rig.commands)
    n = len(rig.commands)
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    ros.spin_until(lambda: len(rig.commands) > n, what="the safe command on deactivate")
    last = rig.commands[-1]
    assert np.all(np.asarray(last.mode) == VOLTAGE) and np.all(np.asarray(last.voltage) == 0.0)
    rig.tick(3 * MS)
    ros.spin_for(0.2)
    assert len(rig.commands) == n + 1, "inactive: no commands"
    topics = ("/biobiped/motor_commands", "/diagnostics", "/joint_states", "/biobiped/motor_states",
              "/biobiped/trajectory")

    def endpoints():
        return {t: (len(node.get_publishers_info_by_topic(t)), len(node.get_subscriptions_info_by_topic(t)))
                for t in topics}

    configured = endpoints()
    assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    # cleanup destroys what configure created: the node's own publishers and subscriptions are gone
    mine = node.get_name()
    ros.spin_until(lambda: not any(i.node_name == mine for t in topics for i in
                                   [*node.get_publishers_info_by_topic(t), *node.get_subscriptions_info_by_topic(t)]),
                   what="the controller's endpoints to go")
    assert node.command_pub is None and node.diagnostics_pub is None and not node._subs
    assert endpoints() != configured
    # and configuring again makes them anew
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    ros.spin_until(lambda: any(i.node_name == mine for i in node.get_publishers_info_by_topic(
        "/biobiped/motor_commands")), what="the command publisher again")


def test_one_command_per_state_stamped_like_it_whatever_the_topic_order(ros, config, loop):
    rig = Rig(ros, config)
    node = make_controller(ros, loop)
    activated(ros, rig, node, config)
    assert (node.compiled is not None) == (loop == "compiled")
    run_ticks(ros, rig, [k * MS for k in range(50)])
    assert rig.stamps() == [k * MS for k in range(50)]
    pose = Plant(config).standing["q_flex"]
    np.testing.assert_allclose(rig.commands[-1].position, pose.theta)
    np.testing.assert_allclose(rig.commands[-1].feedforward_voltage, pose.voltage, rtol=1e-9)


def test_a_republished_state_is_answered_once_more_with_the_same_command(ros, config, loop):
    """The lockstep sim republishes a state it waits on (its command was lost, or it is paused):
    the controller answers it again, once per republication, with the same command."""
    rig = Rig(ros, config)
    node = make_controller(ros, loop)
    activated(ros, rig, node, config)
    run_ticks(ros, rig, [0, MS])
    run_ticks(ros, rig, [MS, MS])        # the 1 ms state twice more
    ros.spin_for(0.1)
    assert rig.stamps() == [0, MS, MS, MS]
    for again in rig.commands[2:]:
        np.testing.assert_array_equal(again.position, rig.commands[1].position)
        np.testing.assert_array_equal(again.feedforward_voltage, rig.commands[1].feedforward_voltage)


def test_timer_trigger_commands_at_the_configured_rate_in_sim_time(ros, config):
    rig = Rig(ros, config)
    node = make_controller(ros, **{"controller.trigger": "timer", "controller.rate": 500.0})
    activated(ros, rig, node, config)
    for k in range(200):             # 200 ms of sim time, a state every ms, the controller at 500 Hz
        rig.tick(k * MS)
        ros.spin_for(0.003)
    ros.spin_for(0.2)
    assert 90 <= len(rig.commands) <= 101, f"{len(rig.commands)} commands in 200 ms of sim time at 500 Hz"


def test_stale_state_nan_and_joint_limits_give_the_safe_command_within_a_period_and_recover(ros, config, loop):
    rig = Rig(ros, config)
    stale_periods = 5
    node = make_controller(ros, loop, **{"controller.stale_periods": stale_periods})
    activated(ros, rig, node, config)

    def is_safe(c):
        return np.all(np.asarray(c.mode) == VOLTAGE) and np.all(np.asarray(c.voltage) == 0.0)

    run_ticks(ros, rig, [k * MS for k in range(10)])
    assert not any(is_safe(c) for c in rig.commands)
    # Stale: the clock runs on, the states stop.
    n = len(rig.commands)
    for k in range(10, 10 + stale_periods + 2):
        rig.tick(k * MS, state=False)
        ros.spin_for(0.02)
    assert any(is_safe(c) for c in rig.commands[n:]), "no safe command after the state went stale"
    first_safe_clock = node.get_clock().now().nanoseconds
    assert first_safe_clock <= (9 + stale_periods + 2) * MS
    # The state again: commanded. (The clock may reach 20 ms before the state does: one more safe
    # command for the old state then comes first, rightly — no state for 11 ms.)
    n = len(rig.commands)
    rig.tick(20 * MS)
    ros.spin_until(lambda: any(stamp_ns(c.header.stamp) == 20 * MS for c in rig.commands[n:]),
                   what="the command for the state at 20 ms")
    assert not is_safe(rig.commands[-1]) and stamp_ns(rig.commands[-1].header.stamp) == 20 * MS
    assert all(stamp_ns(c.header.stamp) == 9 * MS for c in rig.commands[n:-1])
    # NaN in the state: the safe command for that very state, then back.
    bad = rig.q.copy()
    bad[2] = math.nan
    run_ticks(ros, rig, [21 * MS], q=bad)
    assert is_safe(rig.commands[-1]) and stamp_ns(rig.commands[-1].header.stamp) == 21 * MS
    run_ticks(ros, rig, [22 * MS])
    assert not is_safe(rig.commands[-1])
    # A joint outside its limits.
    bad = rig.q.copy()
    bad[1] = math.radians(20.0)       # knee hyperextended past +5 deg
    run_ticks(ros, rig, [23 * MS], q=bad)
    assert is_safe(rig.commands[-1])
    run_ticks(ros, rig, [24 * MS])
    assert not is_safe(rig.commands[-1])


def test_a_state_lacking_a_joint_is_refused_one_with_short_arrays_gets_the_safe_command(ros, config, loop):
    """As the state decoder reads them: a missing name, no command (logged); an array shorter than
    the names, NaN, so the safe command for that state. The next good state is commanded."""
    rig = Rig(ros, config)
    node = make_controller(ros, loop)
    activated(ros, rig, node, config)
    run_ticks(ros, rig, [0, MS])
    for k, spoil in enumerate(("name", "arrays")):
        j = JointState(name=list(joint_names())[:5] if spoil == "name" else list(joint_names()))
        j.header.stamp = stamp((2 + k) * MS)
        j.position = f64(rig.q[:5] if spoil == "name" else rig.q[:4])
        j.velocity = f64(np.zeros(5 if spoil == "name" else 6))
        m = MotorStates(name=list(motor_names()))
        m.header.stamp = stamp((2 + k) * MS)
        m.position, m.velocity = f64(rig.theta), f64(np.zeros(6))
        m.current = m.voltage = m.torque = f64(np.zeros(6))
        rig.motors.publish(m)
        rig.joints.publish(j)
        ros.spin_for(0.1)
    assert rig.stamps() == [0, MS, 3 * MS], "no command for the state lacking a joint"
    last = rig.commands[-1]
    assert np.all(np.asarray(last.mode) == VOLTAGE) and np.all(np.asarray(last.voltage) == 0.0), "short arrays: safe"
    run_ticks(ros, rig, [4 * MS])
    assert rig.stamps() == [0, MS, 3 * MS, 4 * MS]
    assert np.all(np.asarray(rig.commands[-1].mode) == IMPEDANCE)
    if loop == "compiled":
        assert node.compiled.loop.malformed == 1


def test_the_compiled_loop_with_the_timer_trigger_is_refused_at_configure(ros):
    node = make_controller(ros, "compiled", **{"controller.trigger": "timer"})
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE


def test_a_compiled_loop_that_fails_says_so_and_sends_the_safe_command(ros, config):
    """The loop's thread ending by itself (here: its subscriptions taken down under it, so that
    its run fails at once) leaves nothing commanding the drives: the node's diagnostics say so
    (ERROR, why) and it sends the safe command once."""
    rig = Rig(ros, config)
    diagnostics = []
    rig.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, qos.DIAGNOSTICS)
    node = make_controller(ros, "compiled")
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    compiled = node._compiled_loop
    compiled._lib.bb_controller_loop_fini(ctypes.byref(compiled.loop))
    rig.trajectory.publish(to_msg(hold_trajectory(config)))
    ros.spin_until(lambda: node.trajectory is not None, what="the trajectory")
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    ros.spin_until(lambda: compiled.failed() != "", what="the loop's failure")

    def reported():
        return [s for a in diagnostics for s in a.status
                if s.level == DiagnosticStatus.ERROR and "compiled controller loop stopped" in s.message]

    for k in range(1, 500):     # the diagnostics timer runs on the (sim) clock
        rig.tick(k * 10 * MS, state=False)
        ros.spin_for(0.01)
        if reported():
            break
    assert reported(), [s.message for a in diagnostics for s in a.status]
    assert "before bb_controller_loop_init" in reported()[0].message
    safe = [c for c in rig.commands if np.all(np.asarray(c.mode) == VOLTAGE) and np.all(np.asarray(c.voltage) == 0)]
    assert len(safe) == len(rig.commands) == 1
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS


def test_voltage_output_with_the_paper_hip_gains_at_1khz_is_refused(ros, config):
    node = make_controller(ros, **{"controller.output": "voltage"})
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    with pytest.raises(ValueError, match="left_hip_motor: kp = 200 V/rad, kd = 50 V s/rad sampled at 1000 Hz"):
        Controller(dataclasses.replace(ControllerConfig(), output="voltage"), config, hold_trajectory(config))
    Controller(ControllerConfig(), config, hold_trajectory(config))      # IMPEDANCE accepts them


def test_a_malformed_trajectory_is_ignored(ros, config):
    rig = Rig(ros, config)
    node = make_controller(ros)
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    msg = to_msg(hold_trajectory(config))
    msg.position = msg.position[:-3]
    rig.trajectory.publish(msg)
    ros.spin_for(0.5)
    assert node.trajectory is None
    assert node.trigger_activate() == TransitionCallbackReturn.FAILURE


# ------------------------------------------------------------------ closed loop with sim_node
def standing_to_q_ex_plan(config) -> MotorTrajectory:
    """Planned (Steps 1-2) motion: q_flex to q_ex with a cosine ramp over 1 s, then hold 0.5 s.

    Step 1 is the paper's PD here: this is a test of the controller node, written on that plan. With
    the prescribed Step 1 (the default) the robot ended this motion 2.5 deg from q_ex at the hip
    and knee (10.5 / -28.4 deg against 13 / -26): the rigid model's feet end it with a friction
    state (stretched stick anchors) the robot's need not share (docs/planning.md)."""
    t = np.arange(1501) * 1e-3
    s = np.clip(t / 1.0, 0, 1)
    blend = (1 - np.cos(np.pi * s)) / 2
    flex, ex = np.tile(config.postures.q_flex.radians, 2), np.tile(config.postures.q_ex.radians, 2)
    reference = JointReference(t, flex + blend[:, None] * (ex - flex), None, "standing to q_ex")
    return plan(reference, config, params.override(PlanningConfig(), ["step1.method=pd"]))


def closed_loop_over_ros(ros, trajectory, periods, loop="python"):
    from biobiped_sim.sim_node import SimNode

    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[Parameter("sim.lockstep_republish", value=0.05)]))
    node = make_controller(ros, loop)
    watcher = ros.node("watcher")
    commands, joints = [], []
    watcher.create_subscription(MotorCommands, "/biobiped/motor_commands", commands.append, qos.COMMAND_OUT)
    watcher.create_subscription(JointState, "/joint_states", joints.append, qos.STATE_IN)
    traj_pub = watcher.create_publisher(MotorTrajectoryMsg, "/biobiped/trajectory", qos.TRAJECTORY)
    traj_pub.publish(to_msg(trajectory))
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    ros.spin_until(lambda: node.trajectory is not None, what="the plan")
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    last = (periods - 1) * MS
    ros.spin_until(lambda: sim.loop.period_index >= periods and commands and stamp_ns(commands[-1].header.stamp) >= last
                   and joints and stamp_ns(joints[-1].header.stamp) >= last, timeout=120,
                   what=f"{periods} lockstep periods")
    node.trigger_deactivate()
    unique = {}
    for c in commands:
        unique.setdefault(stamp_ns(c.header.stamp), c)     # the deactivation's safe command repeats a stamp
    cmds = [unique[k * MS] for k in range(periods)]
    states = {stamp_ns(j.header.stamp): np.asarray(j.position) for j in joints}
    return cmds, states


def command_array(c):
    return np.concatenate([np.asarray(getattr(c, f), float) for f in
                           ("mode", "voltage", "position", "velocity", "kp", "kd", "feedforward_voltage")])


def test_closed_loop_with_sim_node_tracks_a_planned_motion_deterministically(ros):
    config = load_plant_config()
    trajectory = standing_to_q_ex_plan(config)
    periods = 1500
    cmds_a, states_a = closed_loop_over_ros(ros, trajectory, periods)
    ros.restart()          # the second run meets none of the first's nodes: with the compiled loop
    cmds_b, _ = closed_loop_over_ros(ros, trajectory, periods, "compiled")
    a = np.array([command_array(c) for c in cmds_a])
    b = np.array([command_array(c) for c in cmds_b])
    assert np.array_equal(a, b), "the Python and the compiled loop gave different commands"
    # Tracking of the plan's joint motion q_hat (what Step 1 made of the reference): the elastic legs
    # ring at their ~3 Hz tendon mode, which the motor PD damps only through the SEAs (measured
    # RMS 1-2 deg, peaks below 6 deg at the knee), and settle at the plan's end posture.
    q = np.array([states_a[k * MS] for k in range(periods)])
    error = np.degrees(q - trajectory.joint_position[:periods])
    rms = np.sqrt(np.mean(error**2, axis=0))
    assert np.all(rms < 3.0) and np.all(np.abs(error).max(axis=0) < 8.0), f"RMS {rms.round(2)} deg"
    np.testing.assert_allclose(np.degrees(q[-1]), np.degrees(trajectory.joint_position[periods - 1]), atol=1.5)
    assert np.degrees(q[-1][1]) > -35.0, "the knee extended from -63 deg towards q_ex's -26 deg"
    # The same experiment in-process (plant + controller core, no ROS) gives the same commands.
    plant = Plant(config)
    plant.reset("q_flex")
    direct, faults = [], []

    def on_command(ns, command, fault):
        direct.append(command_array(msg_from_command(command, ns)))
        faults.append(fault)

    run_closed_loop(plant, Controller(ControllerConfig(), config, trajectory), periods, on_command=on_command)
    assert not any(faults), faults[:3]
    direct = np.array(direct)
    differ = np.flatnonzero(np.any(a != direct, axis=1))
    assert differ.size == 0, (f"ROS and in-process commands differ from period {differ[0]} on "
                              f"(max {np.max(np.abs(a - direct)):.3g}); columns {np.flatnonzero(a[differ[0]] != direct[differ[0]])}")


@pytest.mark.process
def test_the_executable_stops_on_sigterm_with_a_last_safe_command(ros, config, tmp_path):
    import signal

    from test_packages import ros2_run_path

    plan_file = hold_trajectory(config).save(tmp_path / "hold.npz")
    params = tmp_path / "params.yaml"
    params.write_text(f"controller_node:\n  ros__parameters:\n    controller:\n      trajectory_file: {plan_file}\n"
                      "      stale_periods: 1000\n")   # wall clock here, states every ~10 ms
    rig = Rig(ros, config)
    from biobiped_ros.processes import Supervisor

    with Supervisor(tmp_path / "logs") as procs:
        procs.start("controller_node", [ros2_run_path("biobiped_control", "controller_node"), "--ros-args",
                                        "--params-file", params])
        ros.spin_until(lambda: rig.joints.get_subscription_count() > 0 and rig.motors.get_subscription_count() > 0,
                       timeout=60, what="the controller process")
        # Until it follows the plan: it activates on its own, and if discovery takes longer than
        # stale_periods it sends safe commands first (and recovers on fresh states).
        k = 0
        while len(rig.commands) < 20 or not np.all(np.asarray(rig.commands[-1].mode) == IMPEDANCE):
            rig.tick(k * MS)
            k += 1
            ros.spin_for(0.01)
            assert k < 3000, "no impedance commands from the controller process"
        code, out = procs.finish("controller_node", signal.SIGTERM)
        ros.spin_until(lambda: np.all(np.asarray(rig.commands[-1].mode) == VOLTAGE), what="the last safe command")
        assert np.all(np.asarray(rig.commands[-1].voltage) == 0.0)
        assert code == 0, out
        assert "safe command sent" in out
