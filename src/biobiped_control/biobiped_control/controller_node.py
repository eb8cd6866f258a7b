"""``ros2 run biobiped_control controller_node``: feedforward + PD on the robot's drive topics.

A lifecycle node; it reads only what a hardware driver publishes, so it runs unchanged against
``sim_node`` and against the robot:
- in: ``/joint_states``, ``/biobiped/motor_states`` (reliable), ``/biobiped/trajectory``
  (biobiped_msgs/MotorTrajectory, transient local);
- out: ``/biobiped/motor_commands`` (reliable), ``/diagnostics``.

Transitions: **configure** validates the parameters (``controller.*``, and the motor model and
gains of the shared plant section) and, in VOLTAGE output, refuses gains whose discrete loop is
unstable at the rate; it takes the trajectory from ``controller.trajectory_file`` or from the topic.
**activate** needs a trajectory and starts it at the stamp of the first state that follows.
**deactivate** sends the safe command (every drive at 0 V) and stops; so does shutdown
(SIGINT/SIGTERM).

Each command is computed from the state stamped t_k and carries that stamp. With
``controller.trigger: state`` (default) a command goes out when the joint and motor states of a
new stamp are both in — one per control period in lockstep, whatever order the topics arrive in;
with ``timer`` it goes out at ``controller.rate`` on the ROS clock from the latest state. Safety:
no fresh state for ``controller.stale_periods`` periods, a non-finite state, or a joint outside its
limits sends the safe command and ERROR diagnostics until the condition clears.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from biobiped_msgs.msg import MotorCommands, MotorStates
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from biobiped_ros.trajectory_msgs import from_msg
from biobiped_model.trajectory import MotorTrajectory
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_ros.messages import msg_from_command, stamp, stamp_ns
from biobiped_model.motor import MotorCommand
from biobiped_ros import qos
from biobiped_ros.ros_params import declare_config, spin_until, stop_on_signals

from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_control.law import safe_command



def _hold_still() -> MotorTrajectory:
    z = np.zeros((2, 6))
    return MotorTrajectory("hold", np.array([0.0, 1.0]), z, z, z, z, z, z, z, z)


class ControllerNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__("controller_node", **kwargs)
        self.names = motor_names()
        self.joints = joint_names()
        self.cfg: ControllerConfig | None = None
        self.controller: Controller | None = None
        self.trajectory: MotorTrajectory | None = None
        self.next_trajectory: MotorTrajectory | None = None
        self.active = False
        self._subs, self._timers = [], []
        self.command_pub = None
        self.diagnostics_pub = None
        self.reset_state()

    def reset_state(self) -> None:
        self.joint_msg = None          # (stamp_ns, q, q_dot)
        self.motor_msg = None          # (stamp_ns, theta, theta_dot)
        self.last_commanded = None     # stamp of the last state a command was computed from
        self.answer_again = False      # that state came again (republished): command it once more
        self.last_state_ros = None     # ROS time [ns] when the last complete state arrived
        self.fault = ""                # why the last command was the safe one ("" = none)
        self.commands_sent = 0
        self.safe_sent = 0
        self.overruns = 0
        self.compute_ms = []
        self.command_periods_ms = []

    # ----------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.cfg = declare_config(self, ControllerConfig, prefix="controller.")
            self.plant_config = declare_config(self, PlantConfig)
            if self.cfg.trajectory_file:
                self.trajectory = MotorTrajectory.load(self.cfg.trajectory_file)
            # Validates gains (VOLTAGE output: discrete stability at the rate) on a stand-in trajectory.
            Controller(self.cfg, self.plant_config, self.trajectory or _hold_still())
        except ValueError as err:
            self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        self.command_pub = self.create_publisher(MotorCommands, "/biobiped/motor_commands", qos.COMMAND_OUT)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        self._subs = [
            self.create_subscription(JointState, "/joint_states", self.on_joints, qos.STATE_IN),
            self.create_subscription(MotorStates, "/biobiped/motor_states", self.on_motors, qos.STATE_IN),
            self.create_subscription(MotorTrajectoryMsg, "/biobiped/trajectory", self.on_trajectory, qos.TRAJECTORY),
        ]
        self.get_logger().info(f"configured: {self.cfg.mode}, {self.cfg.output} output, {self.cfg.rate:g} Hz, "
                               f"trigger {self.cfg.trigger}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.trajectory is None:
            self.get_logger().error("activate refused: no trajectory yet (none on /biobiped/trajectory, "
                                    "no controller.trajectory_file)")
            return TransitionCallbackReturn.FAILURE
        if self.next_trajectory is not None:
            self.trajectory, self.next_trajectory = self.next_trajectory, None
        self.reset_state()
        self.controller = Controller(self.cfg, self.plant_config, self.trajectory)
        self.active = True
        self.activated_ros = self.get_clock().now().nanoseconds
        period = 1.0 / self.cfg.rate
        self._timers = [self.create_timer(period, self.on_timer)]
        self._timers.append(self.create_timer(0.1, self.publish_diagnostics))
        self.get_logger().info(f"active: following a {self.trajectory.kind} trajectory of {self.trajectory.duration:.3f} s")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop("deactivated")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self.trajectory = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop("shutting down")
        return TransitionCallbackReturn.SUCCESS

    def stop(self, why: str) -> None:
        """Stops commanding, with a last safe command."""
        was_active = self.active
        self.active = False
        for timer in self._timers:
            self.destroy_timer(timer)
        self._timers = []
        if self.command_pub is not None and was_active:
            stamp_of = self.joint_msg[0] if self.joint_msg else 0
            self.command_pub.publish(msg_from_command(safe_command(self.names), stamp_of))
            # Before a process exits, make sure the drives got it (reliable QoS: wait for the acks).
            acked = self.command_pub.wait_for_all_acked(Duration(seconds=1.0))
            self.get_logger().info(f"{why}: safe command sent (all drives at 0 V)"
                                   + ("" if acked else "; not acknowledged by every subscriber within 1 s"))

    # ----------------------------------------------------------------- inputs
    def on_trajectory(self, msg: MotorTrajectoryMsg) -> None:
        try:
            trajectory = from_msg(msg)
        except ValueError as err:
            self.get_logger().error(f"ignored a malformed trajectory: {err}")
            return
        if tuple(trajectory.motor_names) != tuple(self.names):
            self.get_logger().error(f"ignored a trajectory for motors {list(trajectory.motor_names)}; "
                                    f"this controller drives {list(self.names)}")
            return
        if self.active:
            self.get_logger().warning("a new trajectory arrived while active: it is used from the next activation")
            self.next_trajectory = trajectory
            return
        self.trajectory = trajectory
        self.get_logger().info(f"trajectory received: {trajectory.kind}, {trajectory.duration:.3f} s")

    @staticmethod
    def _arrays(msg, names, fields):
        index = {n: i for i, n in enumerate(msg.name)}
        try:
            order = [index[n] for n in names]
        except KeyError as err:
            raise ValueError(f"message lacks {err.args[0]!r}") from None
        return tuple(np.asarray(getattr(msg, f), float)[order] if len(getattr(msg, f)) == len(msg.name)
                     else np.full(len(names), np.nan) for f in fields)

    def on_joints(self, msg: JointState) -> None:
        if stamp_ns(msg.header.stamp) == self.last_commanded:
            # The lockstep sim republishes a state it has waited on (its command was lost, or it is
            # paused): answer it again, the same command for the same state.
            self.answer_again = True
        self._on_state(msg, "/joint_states", self.joints, "joint_msg")

    def on_motors(self, msg: MotorStates) -> None:
        self._on_state(msg, "/biobiped/motor_states", self.names, "motor_msg")

    def _on_state(self, msg, topic: str, names, slot: str) -> None:
        """Keeps (stamp, position, velocity) of a state message in ``slot``, then maybe steps."""
        try:
            position, velocity = self._arrays(msg, names, ("position", "velocity"))
        except ValueError as err:
            self.get_logger().error(f"{topic}: {err}", throttle_duration_sec=1.0)
            return
        setattr(self, slot, (stamp_ns(msg.header.stamp), position, velocity))
        self.maybe_step()

    def maybe_step(self) -> None:
        if not (self.active and self.joint_msg and self.motor_msg):
            return
        ns = self.joint_msg[0]
        if ns != self.motor_msg[0] or (ns == self.last_commanded and not self.answer_again):
            return
        self.answer_again = False
        self.last_state_ros = self.get_clock().now().nanoseconds
        if self.cfg.trigger == "state":
            self.step(ns)

    def on_timer(self) -> None:
        if not self.active:
            return
        now = self.get_clock().now().nanoseconds
        stale_after = self.cfg.stale_periods / self.cfg.rate * 1e9
        fresh_since = self.last_state_ros if self.last_state_ros is not None else self.activated_ros
        if now - fresh_since > stale_after:
            self.send_safe(f"stale state: no new joint and motor state for {self.cfg.stale_periods} periods")
            return
        if self.cfg.trigger == "timer" and self.joint_msg and self.motor_msg and \
                self.joint_msg[0] == self.motor_msg[0]:
            self.step(self.joint_msg[0])

    # ----------------------------------------------------------------- the step
    def step(self, ns: int) -> None:
        start = time.perf_counter()
        _, q, q_dot = self.joint_msg
        _, theta, theta_dot = self.motor_msg
        command, fault = self.controller.command(ns, q, q_dot, theta, theta_dot)
        if fault:
            self.send_safe(fault, ns)
            return
        if self.fault:
            self.get_logger().info(f"recovered from: {self.fault}")
            self.fault = ""
            self.publish_diagnostics()
        self.publish(command, ns)
        elapsed = time.perf_counter() - start
        self.compute_ms.append(elapsed * 1e3)
        if elapsed > 1.0 / self.cfg.rate:
            self.overruns += 1

    def send_safe(self, why: str, ns: int | None = None) -> None:
        if why != self.fault:
            self.get_logger().error(f"safe command: {why}")
            self.fault = why
            self.publish_diagnostics()
        self.safe_sent += 1
        self.publish(safe_command(self.names), self.joint_msg[0] if ns is None and self.joint_msg else (ns or 0))

    def publish(self, command: MotorCommand, ns: int) -> None:
        if self.last_commanded is not None and ns != self.last_commanded:
            self.command_periods_ms.append((ns - self.last_commanded) * 1e-6)
        self.last_commanded = ns
        self.commands_sent += 1
        self.command_pub.publish(msg_from_command(command, ns))

    # ----------------------------------------------------------------- diagnostics
    def publish_diagnostics(self) -> None:
        if self.diagnostics_pub is None:
            return
        status = DiagnosticStatus(name="biobiped_control: controller", hardware_id="biobiped1")
        status.level = DiagnosticStatus.ERROR if self.fault else DiagnosticStatus.OK
        status.message = f"safe command: {self.fault}" if self.fault else (
            f"{self.cfg.mode} active" if self.active else "inactive")
        periods = np.array(self.command_periods_ms[-1000:]) if self.command_periods_ms else np.zeros(1)
        compute = np.array(self.compute_ms[-1000:]) if self.compute_ms else np.zeros(1)
        t_start = self.controller.t_start if self.active else None
        progress = 0.0 if t_start is None or self.last_commanded is None else (self.last_commanded - t_start) * 1e-9
        status.values = [KeyValue(key=k, value=v) for k, v in (
            ("commands", str(self.commands_sent)), ("safe_commands", str(self.safe_sent)),
            ("overruns", str(self.overruns)), ("trajectory_time", f"{progress:.3f}"),
            ("command_period_mean_ms", f"{periods.mean():.4f}"), ("command_period_max_ms", f"{periods.max():.4f}"),
            ("compute_mean_ms", f"{compute.mean():.4f}"), ("compute_max_ms", f"{compute.max():.4f}"))]
        array = DiagnosticArray(status=[status])
        array.header.stamp = stamp(self.get_clock().now().nanoseconds)
        self.diagnostics_pub.publish(array)


def main(args=None) -> int:
    """Runs the node and drives it to active (configure, activate), as a launch file would.

    SIGINT and SIGTERM stop it with a last safe command. rclpy's own handlers are off (so the
    context is still valid when that command goes out), and ours only set a flag that the spin
    loop checks: an exception raised from a signal inside rclpy's C++ would come out garbled."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = ControllerNode()
    try:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return 2
        spin_until(node, lambda: stop.is_set() or node.trajectory is not None)   # the plan is transient local
        if stop.is_set():
            return 0
        if node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            return 2
        spin_until(node, stop.is_set)
    finally:
        node.stop("shutting down")
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
