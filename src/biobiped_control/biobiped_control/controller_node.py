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
import typing

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from biobiped_control.compiled_loop import STALE, CompiledLoop, CompiledLoopError, library
from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_control.core import ControllerStats, Staleness, StatePairing, StateSample
from biobiped_control.law import safe_command
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_model.motor import MotorCommand
from biobiped_model.trajectory import MotorTrajectory
from biobiped_msgs.msg import MotorCommands, MotorStates
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_ros import qos
from biobiped_ros.executor import bounded_teardown, end_process, spin_until, stop_on_signals
from biobiped_ros.messages import CommandEncoder, MessageError, StateDecoder, stamp
from biobiped_ros.peers import PeerWatch
from biobiped_ros.ros_params import declare_config
from biobiped_ros.trajectory_msgs import from_msg


def _hold_still() -> MotorTrajectory:
    z = np.zeros((2, 6))
    return MotorTrajectory("hold", np.array([0.0, 1.0]), z, z, z, z, z, z, z, z)


class ControllerNode(LifecycleNode):
    """The ROS wiring of :class:`Controller` (the law) and :mod:`biobiped_control.core` (pairing,
    staleness, statistics)."""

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
        self._hot: tuple[list, list] = ([], [])    # what hot_entities() returns while active
        self.command_pub = None
        self.diagnostics_pub = None
        self._compiled_loop: CompiledLoop | None = None   # controller.loop compiled, while configured
        self.compiled: CompiledLoop | None = None         # the same, while active
        # The state and command messages as raw CDR, decoded and encoded without message objects
        # (biobiped_ros.messages): rclpy's conversions cost more than the law (bench/realtime.py).
        self.decoders = {"/joint_states": StateDecoder("JointState"), "/biobiped/motor_states": StateDecoder("MotorStates")}
        self.encoder = CommandEncoder()
        self._orders: dict[tuple[str, ...], tuple[str | None, list[int] | None]] = {}
        self.reset_state()

    def reset_state(self) -> None:
        self.pairing = StatePairing()
        self.staleness: Staleness | None = None
        self.fault = ""                # why the last command was the safe one ("" = none)
        self.stats = ControllerStats()

    # ----------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.cfg = declare_config(self, ControllerConfig, prefix="controller.")
            self.plant_config = declare_config(self, PlantConfig)
            if self.cfg.trajectory_file:
                self.trajectory = MotorTrajectory.load(self.cfg.trajectory_file)
            # Validates gains (VOLTAGE output: discrete stability at the rate) on a stand-in trajectory.
            Controller(self.cfg, self.plant_config, self.trajectory or _hold_still())
            if self.cfg.loop == "compiled":
                if self.cfg.trigger != "state":
                    raise ValueError("controller.loop compiled commands each new state (controller.trigger state); "
                                     f"trigger {self.cfg.trigger!r} needs controller.loop python")
                library()
        except (ValueError, CompiledLoopError) as err:
            self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        # Lifecycle publishers: they carry messages only while the node is active.
        self.command_pub = self.create_lifecycle_publisher(MotorCommands, "/biobiped/motor_commands", qos.COMMAND_OUT)
        self.diagnostics_pub = self.create_lifecycle_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        # the state subscriptions: here (rclpy), or the compiled loop's own (made in C, now, so that
        # they are matched with their publishers by the time the node is activated)
        if self.cfg.loop == "compiled":
            try:
                self._compiled_loop = CompiledLoop(self, self.command_pub, self.joints, self.names, self.cfg.rate,
                                                   self.cfg.stale_periods, qos.STATE_IN.depth, qos.CLOCK.depth)
            except CompiledLoopError as err:
                self.get_logger().error(f"configure failed: {err}")
                self._destroy_entities()
                return TransitionCallbackReturn.FAILURE
        self._subs = [] if self.cfg.loop == "compiled" else [
            self.create_subscription(JointState, "/joint_states", self.on_joints, qos.STATE_IN, raw=True),
            self.create_subscription(MotorStates, "/biobiped/motor_states", self.on_motors, qos.STATE_IN, raw=True)]
        self._subs.append(
            self.create_subscription(MotorTrajectoryMsg, "/biobiped/trajectory", self.on_trajectory, qos.TRAJECTORY))
        self.get_logger().info(f"configured: {self.cfg.mode}, {self.cfg.output} output, {self.cfg.rate:g} Hz, "
                               f"trigger {self.cfg.trigger}, {self.cfg.loop} loop")
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.trajectory is None:
            self.get_logger().error("activate refused: no trajectory yet (none on /biobiped/trajectory, "
                                    "no controller.trajectory_file)")
            return TransitionCallbackReturn.FAILURE
        if self.next_trajectory is not None:
            self.trajectory, self.next_trajectory = self.next_trajectory, None
        self.reset_state()
        try:
            self.controller = Controller(self.cfg, self.plant_config, self.trajectory)
        except ValueError as err:
            self.get_logger().error(f"activate refused: {err}")
            return TransitionCallbackReturn.FAILURE
        self.staleness = Staleness(self.cfg.stale_periods / self.cfg.rate * 1e9, self.get_clock().now().nanoseconds)
        result = super().on_activate(state)          # enables the lifecycle publishers
        self.active = True
        if self.cfg.loop == "compiled":
            self.compiled = self._compiled_loop
            self.compiled.start(self.controller)
            self._timers = [self.create_timer(0.1, self.publish_diagnostics)]
            self._hot = ([], [])                     # nothing of the 1 kHz path in Python
        else:
            self._timers = [self.create_timer(1.0 / self.cfg.rate, self.on_timer),
                            self.create_timer(0.1, self.publish_diagnostics)]
            self._hot = (self._subs[:2] + [s for s in self.subscriptions if s.topic_name == "/clock"], self._timers[:1])
        self.get_logger().info(f"active: following a {self.trajectory.kind} trajectory of {self.trajectory.duration:.3f} s")
        self.publish_diagnostics()     # now, not at the first tick: on sim time a paused sim gives none
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop("deactivated")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.trajectory = self.next_trajectory = None
        self.cfg = None
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop("shutting down")
        result = super().on_shutdown(state)
        self._destroy_entities()
        return result

    def hot_entities(self) -> tuple[list, list]:
        """What the 1 kHz loop waits on while active (biobiped_ros.executor.spin_until): the two
        state subscriptions, /clock when on sim time, the rate timer; the rest is polled."""
        return self._hot if self.active else ([], [])

    def _destroy_entities(self) -> None:
        """Destroys what configure created: subscriptions and publishers (and any timers)."""
        for timer in self._timers:
            self.destroy_timer(timer)
        for sub in self._subs:
            self.destroy_subscription(sub)
        if self._compiled_loop is not None:
            self._compiled_loop.close()
            self._compiled_loop = None
        for pub in (self.command_pub, self.diagnostics_pub):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self._timers, self._subs = [], []
        self._hot = ([], [])
        self.command_pub = self.diagnostics_pub = None

    def stop(self, why: str) -> None:
        """Stops commanding, with a last safe command."""
        was_active = self.active
        self.active = False
        for timer in self._timers:
            self.destroy_timer(timer)
        self._timers = []
        self._hot = ([], [])
        last = self.pairing.joints.ns if self.pairing.joints else 0
        if self.compiled is not None:
            try:
                self.compiled.stop()
            except CompiledLoopError as err:
                self.get_logger().error(str(err))
            self.sync_compiled()
            last = max(int(self.compiled.loop.last_commanded), 0)
            self.compiled = None
        if self.command_pub is not None and was_active:
            self.command_pub.publish(self.encoder.encode(safe_command(self.names), last))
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

    def _sample(self, data: bytes, topic: str, names) -> StateSample:
        """The state in ``names`` order from a serialized message (MessageError: not decodable;
        ValueError: a name missing)."""
        ns, got, position, velocity = self.decoders[topic].decode(data)
        if got not in self._orders:                  # the message's name order -> ours (None: the same)
            index = {n: i for i, n in enumerate(got)}
            missing = next((n for n in names if n not in index), None)
            self._orders[got] = (missing, None if missing or got == tuple(names) else [index[n] for n in names])
        missing, order = self._orders[got]
        if missing is not None:
            raise ValueError(f"message lacks {missing!r}")
        if order is None:
            return StateSample(ns, position, velocity)
        return StateSample(ns, position[order], velocity[order])

    def on_joints(self, data: bytes) -> None:
        self._on_state(data, "/joint_states", self.joints, self.pairing.offer_joints)

    def on_motors(self, data: bytes) -> None:
        self._on_state(data, "/biobiped/motor_states", self.names, self.pairing.offer_motors)

    def _on_state(self, data: bytes, topic: str, names, offer) -> None:
        try:
            sample = self._sample(data, topic, names)
        except (MessageError, ValueError) as err:
            self.get_logger().error(f"{topic}: {err}", throttle_duration_sec=1.0)
            return
        offer(sample)
        if not self.active:
            return
        ns = self.pairing.ready()
        if ns is None:
            return
        self.staleness.fresh(self.get_clock().now().nanoseconds)
        if self.cfg.trigger == "state":
            self.step(ns)

    def on_timer(self) -> None:
        if not self.active:
            return
        if self.staleness.stale(self.get_clock().now().nanoseconds):
            self.send_safe(self.stale_reason())
            return
        ns = self.pairing.latest()
        if self.cfg.trigger == "timer" and ns is not None:
            self.step(ns)

    def stale_reason(self) -> str:
        return f"stale state: no new joint and motor state for {self.cfg.stale_periods} periods"

    # ----------------------------------------------------------------- the step
    def step(self, ns: int) -> None:
        start = time.perf_counter()
        joints, motors = self.pairing.joints, self.pairing.motors
        command, fault = self.controller.command(ns, joints.position, joints.velocity, motors.position,
                                                 motors.velocity)
        if fault:
            self.send_safe(fault, ns)
            return
        if self.fault:
            self.get_logger().info(f"recovered from: {self.fault}")
            self.fault = ""
            self.publish_diagnostics()
        self.publish(command, ns)
        elapsed = time.perf_counter() - start
        self.stats.compute_ms.add(elapsed * 1e3)
        if elapsed > 1.0 / self.cfg.rate:
            self.stats.overruns += 1

    def send_safe(self, why: str, ns: int | None = None) -> None:
        if why != self.fault:
            self.get_logger().error(f"safe command: {why}")
            self.fault = why
            self.publish_diagnostics()
        self.stats.safe_commands += 1
        joints = self.pairing.joints
        self.publish(safe_command(self.names), joints.ns if ns is None and joints else (ns or 0))

    def publish(self, command: MotorCommand, ns: int) -> None:
        step = self.pairing.commanded(ns)
        if step is not None:
            self.stats.command_period_ms.add(step * 1e-6)
        self.stats.commands += 1
        self.command_pub.publish(self.encoder.encode(command, ns))

    # ----------------------------------------------------------------- diagnostics
    def sync_compiled(self) -> None:
        """The compiled loop's counters and fault into the node's statistics and log (what the
        Python path records as it goes): at each diagnostics tick and at stop."""
        lp = self.compiled.loop
        step, compute = self.compiled.take_stats()      # over the last diagnostics period
        self.stats.commands, self.stats.safe_commands, self.stats.overruns = lp.commands, lp.safe_commands, lp.overruns
        self.stats.command_period_ms = step or self.stats.command_period_ms
        self.stats.compute_ms = compute or self.stats.compute_ms
        if lp.last_commanded >= 0:
            self.pairing.last_commanded = int(lp.last_commanded)
        code = int(lp.fault)
        if code == 0:
            why = ""
        elif code == STALE:
            why = self.stale_reason()
        else:
            why = self.controller.fault(code, self.compiled.fault_state()[:len(self.joints)])
        failed = self.compiled.failed()
        if failed:      # nothing commands the drives any more: the safe command, once, from here
            why = f"the compiled controller loop stopped: {failed}"
            if why != self.fault:
                self.command_pub.publish(self.encoder.encode(safe_command(self.names), max(int(lp.last_commanded), 0)))
        if why and why != self.fault:
            self.get_logger().error(f"safe command: {why}")
        elif not why and self.fault:
            self.get_logger().info(f"recovered from: {self.fault}")
        self.fault = why

    def publish_diagnostics(self) -> None:
        if self.diagnostics_pub is None:
            return
        if self.compiled is not None:
            self.sync_compiled()
        status = DiagnosticStatus(name="biobiped_control: controller", hardware_id="biobiped1")
        status.level = DiagnosticStatus.ERROR if self.fault else DiagnosticStatus.OK
        status.message = f"safe command: {self.fault}" if self.fault else (
            f"{self.cfg.mode} active" if self.active else "inactive")
        t_start = self.controller.t_start if self.active else None
        if self.compiled is not None and self.compiled.loop.t_start >= 0:
            t_start = int(self.compiled.loop.t_start)
        last = self.pairing.last_commanded
        progress = 0.0 if t_start is None or last is None else (last - t_start) * 1e-9
        status.values = [KeyValue(key=k, value=v) for k, v in self.stats.values(progress)]
        array = DiagnosticArray(status=[status])
        array.header.stamp = stamp(self.get_clock().now().nanoseconds)
        self.diagnostics_pub.publish(array)


def main(args=None) -> typing.NoReturn:
    """The executable: :func:`run`, then the process ends (biobiped_ros.executor.end_process)."""
    end_process(run(args))


def run(args=None) -> int:
    """Runs the node and drives it to active (configure, activate), as a launch file would.

    SIGINT and SIGTERM stop it with a last safe command. rclpy's own handlers are off (so the
    context is still valid when that command goes out), and ours only set a flag that the spin
    loop checks: an exception raised from a signal inside rclpy's C++ would come out garbled.
    SIGUSR1 prints every thread's stack, from before rclpy.init on (biobiped_ros.processes.STACKS_SIGNAL)."""
    stop = stop_on_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = ControllerNode()
    try:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return 2
        # says so when no sim (or robot) publishes states, or no planner the plan
        PeerWatch(node, ["/joint_states", "/biobiped/motor_states", "/biobiped/trajectory"])
        spin_until(node, lambda: stop.is_set() or node.trajectory is not None)   # the plan is transient local
        if stop.is_set():
            return 0
        if node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            return 2
        spin_until(node, stop.is_set)
    finally:
        node.stop("shutting down")
        with bounded_teardown():
            node.destroy_node()
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
