"""``ros2 run biobiped_sim sim_node``: the BioBiped1 plant on ROS 2, shaped like the robot on its rig.

Publishes (sim time stamps; all reliable, volatile):
- ``/clock`` (depth 100), ``/joint_states`` (encoders: q, q_dot, effort = tau_e,J),
  ``/biobiped/motor_states`` (drives), ``/biobiped/tendon_states``, ``/biobiped/contacts``
  (force sensing), ``/biobiped/base_odometry`` (the rig's vertical guide): depth 2000, so a
  recorder that falls behind for a moment loses nothing;
- ``/diagnostics`` (depth 10): drives (watchdog), commands (rejections), tendons (slack), loop
  (periods per wall second and real-time factor; in realtime WARN below 0.9x).
Each period in this order: motor states and joint states (what a controller steps on), then the
clock, tendons, contacts and odometry (while the controller computes).
Subscribes ``/biobiped/motor_commands`` (reliable, depth 100).
Services: ``~/reset`` (biobiped_msgs/ResetToKeyframe), ``~/set_paused`` (std_srvs/SetBool).

Modes (parameter ``sim.mode``):
- ``lockstep``: the state of control period k is published stamped t_k; the sim advances to k+1
  when the command stamped t_k arrives, and not otherwise. Deterministic. While it waits it
  republishes the state every ``sim.lockstep_republish`` s of wall time (a controller that started
  late still gets it; the copies carry the same stamp).
- ``realtime``: paced to the wall clock at the control rate, holding the last command like a
  drive; a command older than ``sim.watchdog_timeout`` trips the watchdog: every drive goes to
  0 V and ``/diagnostics`` goes ERROR, until a fresh valid command arrives.
- ``free``: as fast as possible, holding the last command.

Parameters: every plant key of ``config/biobiped1.yaml`` (section ``/**``) plus ``sim.*``.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
from biobiped_msgs.msg import MotorCommands
from biobiped_msgs.srv import ResetToKeyframe
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from std_srvs.srv import SetBool

from biobiped_model.config import PlantConfig
from biobiped_ros.messages import STATE_TOPICS, CommandDecoder, MessageError, StateMessages, stamp
from biobiped_model.params import ConfigError, param
from biobiped_sim.plant import CommandError, MotorCommand, Plant, PlantDiverged
from biobiped_ros import qos
from biobiped_ros.ros_params import declare_config, run_node

REALTIME_BEHIND = 0.9     # realtime: a real-time factor below this over a diagnostics period is WARN


@dataclasses.dataclass(frozen=True)
class SimSettings:
    """The node's own parameters (``sim.*``)."""

    mode: str = param("lockstep", choices=("lockstep", "realtime", "free"))
    watchdog_timeout: float = param(0.02, unit="s", low=1e-4, high=10.0,
                                    doc="realtime: a command older than this trips the watchdog")
    initial_keyframe: str = param("q_flex", choices=("q_flex", "q_ex"))
    diagnostics_period: float = param(0.1, unit="s", low=1e-3, high=60.0, doc="of sim time")
    lockstep_republish: float = param(0.2, unit="s", low=0.01, high=60.0,
                                      doc="lockstep: republish the waiting state after this wall time")
    start_paused: bool = param(False)


class SimNode(Node):
    """The plant as the robot's drives, encoders and force sensors."""

    def __init__(self, **kwargs):
        super().__init__("sim_node", **kwargs)
        self.settings: SimSettings = declare_config(self, SimSettings, prefix="sim.")
        self.plant_config: PlantConfig = declare_config(self, PlantConfig)
        self.plant = Plant(self.plant_config)
        self.messages = StateMessages(self.plant)
        self.period_ns = int(round(self.plant_config.simulation.control_period * 1e9))
        self.motor_names = self.plant.index.motor_names

        # Without rclpy's default QoS event handlers (a warning when a subscriber's QoS is
        # incompatible; the subscriber warns on its side too): rclpy's executor polls every handler
        # of every publisher on each wait, and the six state streams' handlers cost more per
        # lockstep period than their publishing (bench/lockstep.py, 3 runs each: ratio medians
        # 0.58-0.72 with them, 0.72-0.76 without).
        self.state_publishers = tuple(
            (name, self.create_publisher(kind, topic, qos.CLOCK if name == "clock" else qos.STATE,
                                         event_callbacks=PublisherEventCallbacks(use_default_callbacks=False)))
            for name, (topic, kind) in STATE_TOPICS.items())
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        # raw: the serialized bytes, decoded straight into a plant command
        self.decode_command = CommandDecoder()
        self.create_subscription(MotorCommands, "/biobiped/motor_commands", self.on_command, qos.COMMAND_IN,
                                 raw=True)
        self.create_service(ResetToKeyframe, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/set_paused", self.on_set_paused)

        self.paused = self.settings.start_paused
        self.rejected = 0
        self.last_rejection = ""
        self.stale = 0
        self.tripped = False
        self.trip_count = 0
        self.last_command_wall = None
        self.last_command_ns = None   # sim time of the period the last valid command was applied in
        self.trip_ns = None
        self.pending = None           # lockstep: a command for t_k received while paused (bytes)
        self.diverged = ""
        self.diagnostics_every = max(1, int(round(self.settings.diagnostics_period * 1e9 / self.period_ns)))
        self.loop_rate = self.real_time_factor = None      # measured over each diagnostics period
        self.rate_mark = (time.monotonic(), 0)
        self._reset(self.settings.initial_keyframe)

        mode = self.settings.mode
        if mode == "lockstep":
            self.timer = self.create_timer(self.settings.lockstep_republish / 4, self.on_lockstep_idle)
        elif mode == "realtime":
            self.timer = self.create_timer(self.plant_config.simulation.control_period, self.on_tick)
        else:
            self.timer = self.create_timer(0.0, self.on_tick)
        self.get_logger().info(
            f"sim_node: {mode}, control period {self.period_ns / 1e6:g} ms = {self.plant.substeps} physics "
            f"steps, keyframe {self.settings.initial_keyframe}, contact {self.plant_config.contact.model}")

    # ----------------------------------------------------------------- time and state
    @property
    def now_ns(self) -> int:
        return self.period_index * self.period_ns

    def _reset(self, keyframe: str) -> None:
        self.plant.reset(keyframe)
        self.period_index = 0
        self.rate_mark = (time.monotonic(), 0)
        self.last_idle_publish = time.monotonic()
        self.pending = None
        self.publish_state()
        self.publish_diagnostics()

    def publish_state(self) -> None:
        # In STATE_TOPICS order: what a controller acts on (a lockstep controller steps once it has
        # motor and joint states), then /clock and what only recorders read, while it computes.
        m = self.messages.serialize(self.now_ns)
        for name, publisher in self.state_publishers:
            publisher.publish(m[name])
        self.last_idle_publish = time.monotonic()

    def advance(self) -> bool:
        """One control period; False (and ERROR diagnostics) if the plant diverged."""
        if self.diverged:
            return False
        try:
            self.plant.advance()
        except PlantDiverged as err:
            self.diverged = str(err)
            self.get_logger().error(f"plant diverged: {err}; stopped stepping (reset to recover)")
            self.publish_diagnostics()
            return False
        self.period_index += 1
        self.publish_state()
        if self.period_index % self.diagnostics_every == 0:
            self._measure_rate()
            self.publish_diagnostics()
        return True

    def _measure_rate(self) -> None:
        """Real-time factor and periods per wall second since the last measurement."""
        now = time.monotonic()
        wall, index = self.rate_mark
        if now > wall and self.period_index > index:
            periods = self.period_index - index
            self.loop_rate = periods / (now - wall)
            self.real_time_factor = periods * self.period_ns * 1e-9 / (now - wall)
        self.rate_mark = (now, self.period_index)

    # ----------------------------------------------------------------- commands
    def _reject(self, err: Exception) -> None:
        self.rejected += 1
        self.last_rejection = str(err)
        self.get_logger().warning(f"rejected motor command ({self.rejected} so far): {err}; "
                                  "the last valid command stays in force", throttle_duration_sec=1.0)
        self.publish_diagnostics()

    def _apply(self, command: tuple) -> bool:
        try:
            self.plant.set_command_values(*command)
        except CommandError as err:
            self._reject(err)
            return False
        return True

    def on_command(self, data: bytes) -> None:
        """A serialized MotorCommands (the subscription is raw)."""
        try:
            ns, *command = self.decode_command.decode(data)
        except MessageError as err:
            self._reject(err)
            return
        if self.settings.mode == "lockstep":
            if ns != self.now_ns:
                self.stale += 1
                self.get_logger().warning(
                    f"lockstep: command stamped {ns / 1e9:.6f} s but the sim waits at {self.now_ns / 1e9:.6f} s; "
                    "ignored", throttle_duration_sec=1.0)
                return
            if self.paused:
                self.pending = data
                return
            if self._apply(command):
                self.last_command_ns = self.now_ns
                self.advance()
            return
        if self._apply(command):
            self.last_command_wall = time.monotonic()
            if self.tripped:
                self.tripped = False
                self.get_logger().info("watchdog: fresh commands, drives re-enabled")
                self.publish_diagnostics()

    def on_lockstep_idle(self) -> None:
        """Republishes the waiting state so that a late subscriber can start the loop."""
        if time.monotonic() - self.last_idle_publish >= self.settings.lockstep_republish:
            self.publish_state()
            self.publish_diagnostics()

    def on_tick(self) -> None:
        if self.paused:
            return
        if self.settings.mode == "realtime":
            self.check_watchdog()
        if self.advance() and not self.tripped:
            self.last_command_ns = self.now_ns

    def check_watchdog(self) -> None:
        age = None if self.last_command_wall is None else time.monotonic() - self.last_command_wall
        if not self.tripped and (age is None or age > self.settings.watchdog_timeout):
            self.tripped = True
            self.trip_count += 1
            self.trip_ns = self.now_ns
            self.plant.set_command(MotorCommand.voltages(self.motor_names, np.zeros(len(self.motor_names))))
            what = "no command yet" if age is None else f"last command {age * 1e3:.1f} ms ago"
            self.get_logger().warning(f"watchdog: {what} (timeout {self.settings.watchdog_timeout * 1e3:g} ms): "
                                      "all drives at 0 V", throttle_duration_sec=1.0)
            self.publish_diagnostics()

    # ----------------------------------------------------------------- services
    def on_reset(self, request: ResetToKeyframe.Request, response: ResetToKeyframe.Response):
        try:
            self.diverged = ""
            self._reset(request.keyframe)
            response.success = True
            response.message = f"reset to {request.keyframe!r} at t = 0"
        except KeyError as err:
            response.success = False
            response.message = str(err.args[0])
        return response

    def on_set_paused(self, request: SetBool.Request, response: SetBool.Response):
        self.paused = bool(request.data)
        if not self.paused:
            self.rate_mark = (time.monotonic(), self.period_index)    # the pause is not the loop's
            if self.settings.mode == "lockstep" and self.pending is None:
                self.publish_state()      # the waiting state, for whoever joined while paused
            self.last_command_wall = time.monotonic() if self.last_command_wall is not None else None
            if self.pending is not None:
                msg, self.pending = self.pending, None
                self.on_command(msg)
        response.success = True
        response.message = "paused" if self.paused else "running"
        return response

    # ----------------------------------------------------------------- diagnostics
    def publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = stamp(self.now_ns)
        drives = DiagnosticStatus(name="biobiped_sim: drives", hardware_id="biobiped1_sim")
        if self.diverged:
            drives.level, drives.message = DiagnosticStatus.ERROR, f"plant diverged: {self.diverged}"
        elif self.tripped:
            drives.level, drives.message = DiagnosticStatus.ERROR, "watchdog tripped: drives at 0 V"
        else:
            drives.level, drives.message = DiagnosticStatus.OK, "drives enabled"
        drives.values = [KeyValue(key="mode", value=self.settings.mode),
                         KeyValue(key="watchdog_trips", value=str(self.trip_count)),
                         KeyValue(key="paused", value=str(self.paused)),
                         KeyValue(key="sim_time", value=f"{self.now_ns / 1e9:.6f}")]
        if self.trip_ns is not None:
            drives.values.append(KeyValue(key="last_trip_sim_time", value=f"{self.trip_ns / 1e9:.6f}"))
        if self.last_command_ns is not None:
            drives.values.append(KeyValue(key="last_command_sim_time", value=f"{self.last_command_ns / 1e9:.6f}"))
        commands = DiagnosticStatus(name="biobiped_sim: commands", hardware_id="biobiped1_sim")
        commands.level = DiagnosticStatus.WARN if self.rejected else DiagnosticStatus.OK
        commands.message = f"{self.rejected} rejected" + (f"; last: {self.last_rejection}" if self.rejected else "")
        commands.values = [KeyValue(key="rejected", value=str(self.rejected)),
                           KeyValue(key="stale_lockstep", value=str(self.stale))]
        tendons = self.plant.tendon_states()
        slack = [n for n, s in zip(tendons.name, tendons.slack) if s]
        tendon_status = DiagnosticStatus(name="biobiped_sim: tendons", hardware_id="biobiped1_sim",
                                         level=DiagnosticStatus.OK,
                                         message="slack: " + (", ".join(slack) if slack else "none"))
        array.status = [drives, commands, tendon_status, self._loop_status()]
        self.pub_diagnostics.publish(array)


    def _loop_status(self) -> DiagnosticStatus:
        """How fast the loop runs against the wall clock; in realtime, WARN when it falls behind."""
        status = DiagnosticStatus(name="biobiped_sim: loop", hardware_id="biobiped1_sim", level=DiagnosticStatus.OK)
        factor = self.real_time_factor
        if self.paused:
            status.message = "paused"
        elif factor is None:
            status.message = "not measured yet"
        elif self.settings.mode == "realtime" and factor < REALTIME_BEHIND:
            status.level = DiagnosticStatus.WARN
            status.message = (f"behind the wall clock: {factor:.2f}x real time (a period's work takes longer "
                              f"than the {self.period_ns / 1e6:g} ms period)")
        else:
            status.message = f"{factor:.2f}x real time"
        status.values = [KeyValue(key="periods_per_second", value="" if factor is None else f"{self.loop_rate:.1f}"),
                         KeyValue(key="real_time_factor", value="" if factor is None else f"{factor:.3f}")]
        return status


def main(args=None) -> int:
    return run_node(SimNode, "sim_node", args)


if __name__ == "__main__":
    sys.exit(main())
