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
Services: ``~/reset`` (biobiped_msgs/ResetToKeyframe), ``~/set_paused`` (std_srvs/SetBool),
``~/reset_statistics`` (std_srvs/Trigger: the loop's timing statistics start afresh).

Modes (parameter ``sim.mode``):
- ``lockstep``: the state of control period k is published stamped t_k; the sim advances to k+1
  when the command stamped t_k arrives, and not otherwise. Deterministic. While it waits it
  republishes the state every ``sim.lockstep_republish`` s of wall time (a controller that started
  late still gets it; the copies carry the same stamp).
- ``realtime``: paced to the wall clock at the control rate, holding the last command like a
  drive; a command older than ``sim.watchdog_timeout`` trips the watchdog: every drive goes to
  0 V and ``/diagnostics`` goes ERROR, until a fresh valid command arrives (one stamped with a
  state of the trip's period or later).
- ``free``: as fast as possible, holding the last command.

Publishes what the robot's sensors deliver on ``/joint_states`` and ``/biobiped/motor_states``
(:mod:`biobiped_sim.sensors`: encoder grid, noise, latency; the joint effort is the driver's
estimate of tau_e,J from the measured angles with the nominal model) and the exact state on
``/biobiped/ground_truth/joint_states`` and ``/biobiped/ground_truth/motor_states`` (what the
metrics use; a controller never subscribes to them).

With ``sim.record``, the sim writes a bag of its own traffic (:class:`biobiped_data.bag_writer.Tap`)
and ``sim.scene_rate`` times per second of sim time the robot as a 3-D scene on
``/biobiped/scene`` (through :mod:`biobiped_sim.hooks`: :mod:`biobiped_viz.scene`'s foxglove_msgs/SceneUpdate, for Foxglove), drawn
from the simulated robot's own bodies — a camera on the rig, not something a controller reads.

Parameters: every plant key of ``config/biobiped1.yaml`` (section ``/**``: the nominal model)
plus ``robot.*``, the simulated robot (defaults: the model; the node's section sets what differs:
unmodelled physics, drive, sensors, parameter errors), plus ``sim.*``, each
with its range in the descriptor. All are read-only (the plant is compiled from them at start-up)
except ``sim.watchdog_timeout`` and ``sim.diagnostics_period``, which ``ros2 param set`` changes
while the node runs (validated like the file's values).
"""

from __future__ import annotations

import dataclasses
import sys
import time
import typing

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_srvs.srv import SetBool, Trigger

from biobiped_data.bag_writer import BagError, Tap, leading_stamp, rosbags_qos
from biobiped_data.topics import SCENE_TOPIC, SCENE_TOPICS, TOPICS
from biobiped_model.config import PlantConfig
from biobiped_model.params import param
from biobiped_msgs.msg import MotorCommands
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_msgs.srv import ResetToKeyframe
from biobiped_ros import qos
from biobiped_ros.executor import end_process, run_node
from biobiped_ros.messages import MEASURED, STATE_TOPICS, CommandDecoder, MessageError, StateMessages, stamp
from biobiped_ros.ros_params import declare_config, on_change
from biobiped_sim.hooks import SCENE_RATE, scene_periods, scene_source
from biobiped_sim.plant import CommandError, MotorCommand, Plant, PlantDiverged
from biobiped_sim.sensors import Sensors
from biobiped_sim.sim_core import HOLD, STALE, SimLoop

#: The sim's parameters that ``ros2 param set`` changes while it runs; every other one is read-only.
DYNAMIC = ("watchdog_timeout", "diagnostics_period")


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
    record: str = param("", doc="a new bag's path: the sim records into it what it publishes, the commands it "
                                "receives, /diagnostics and /biobiped/trajectory (an in-process tap, as "
                                "rosbag2's composable recorder); empty: nothing recorded")
    scene_rate: float = param(SCENE_RATE, unit="Hz", low=0.0, high=1000.0,
                              doc="with record: scenes of the robot per second of sim time into the bag "
                                  "(/biobiped/scene, foxglove_msgs/SceneUpdate, for Foxglove's 3-D panel); 0: none")


class SimNode(Node):
    """The plant as the robot's drives, encoders and force sensors: the ROS wiring of
    :class:`~biobiped_sim.plant.Plant` and :class:`~biobiped_sim.sim_core.SimLoop`."""

    def __init__(self, **kwargs):
        super().__init__("sim_node", **kwargs)
        self.settings: SimSettings = declare_config(self, SimSettings, prefix="sim.", dynamic=DYNAMIC)
        # The nominal model (section /**, what the planner and controller use too) is what the
        # robot's driver estimates tau_e,J with; the simulated robot itself is robot.* (defaults:
        # the model; the node's own section overrides what differs). No other node reads robot.*.
        self.model_config: PlantConfig = declare_config(self, PlantConfig)
        self.plant_config: PlantConfig = declare_config(self, PlantConfig, defaults=self.model_config, prefix="robot.")
        self.plant = Plant(self.plant_config)
        self.messages = StateMessages(self.plant)
        self.sensors = Sensors(self.plant_config, self.model_config, self.plant.readout_layout())
        self._truth = self.plant.readout()
        self._layout = self.plant.readout_layout()
        self._measured = self._truth.copy()
        self._measured_at = -1          # the period the measurement is of (republishing does not measure again)
        period_ns = int(round(self.plant_config.simulation.control_period * 1e9))
        self.motor_names = self.plant.index.motor_names
        self.loop = SimLoop(self.settings.mode, period_ns, self.settings.watchdog_timeout,
                            int(round(self.settings.diagnostics_period * 1e9 / period_ns)), self.settings.start_paused)

        on_change(self, SimSettings, "sim.", {"watchdog_timeout": self._set_watchdog_timeout,
                                              "diagnostics_period": self._set_diagnostics_period})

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
        self.command_sub = self.create_subscription(MotorCommands, "/biobiped/motor_commands", self.on_command,
                                                    qos.COMMAND_IN, raw=True)
        self.create_service(ResetToKeyframe, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/set_paused", self.on_set_paused)
        self.create_service(Trigger, "~/reset_statistics", self.on_reset_statistics)
        self.pending = None           # lockstep: a command for t_k received while paused (bytes)
        self.tap = self._open_tap(self.settings.record) if self.settings.record else None
        self._reset(self.settings.initial_keyframe)

        mode = self.settings.mode
        if mode == "lockstep":
            self.timer = self.create_timer(self.settings.lockstep_republish / 4, self.on_lockstep_idle)
        elif mode == "realtime":
            self.timer = self.create_timer(self.plant_config.simulation.control_period, self.on_tick)
        else:
            self.timer = self.create_timer(0.0, self.on_tick)
        self._hot = ([self.command_sub], [] if mode == "lockstep" else [self.timer])
        self.get_logger().info(
            f"sim_node: {mode}, control period {period_ns / 1e6:g} ms = {self.plant.substeps} physics "
            f"steps, keyframe {self.settings.initial_keyframe}, contact {self.plant_config.contact.model}")

    def hot_entities(self) -> tuple[list, list]:
        """What the loop waits on (biobiped_ros.executor.spin_until): the commands, and in realtime
        and free mode the period timer; services, the lockstep idle timer and the tap's
        subscriptions are polled."""
        return self._hot

    def _open_tap(self, path: str) -> Tap:
        """The in-process recording: its own streams with their publishers' QoS; commands,
        diagnostics and the plan as their publishers offer them (docs/architecture.md, "Topics")."""
        offered: dict[str, QoSProfile] = {STATE_TOPICS[name][0]: pub.qos_profile for name, pub in self.state_publishers}
        offered.update({"/biobiped/motor_commands": qos.COMMAND_OUT, "/diagnostics": qos.DIAGNOSTICS,
                        "/biobiped/trajectory": qos.TRAJECTORY, SCENE_TOPIC: qos.STATE})
        try:
            tap = Tap(path, {**TOPICS, **SCENE_TOPICS}, {t: rosbags_qos(q) for t, q in offered.items()})
        except (BagError, OSError) as err:
            raise ValueError(f"sim.record: {err}") from None
        self._tap_topics = {name: topic for name, (topic, _) in STATE_TOPICS.items()}
        self._scene, self._scene_at = None, -1
        if self.settings.scene_rate > 0:
            self._scene = scene_source(self.plant.model)
            self._scene_every = scene_periods(self.settings.scene_rate, self.plant_config.simulation.control_period)
            if self._scene is None:
                self.get_logger().warning("sim.scene_rate: no scene source is installed (biobiped_viz); "
                                          "the bag gets no /biobiped/scene")
        for topic, kind, profile in (("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS),
                                     ("/biobiped/trajectory", MotorTrajectoryMsg, qos.TRAJECTORY)):
            self.create_subscription(kind, topic, lambda data, t=topic: self._tap_in(t, data), profile, raw=True)
        self.get_logger().info(f"recording into {tap.path} (in-process tap)")
        return tap

    def _tap_in(self, topic: str, data: bytes) -> None:
        stamp_ns = leading_stamp(data)
        self.tap.put(topic, stamp_ns if stamp_ns is not None else self.now_ns, data)

    def destroy_node(self) -> None:
        if self.tap is not None:
            tap, self.tap = self.tap, None
            try:
                counts = tap.close()
                self.get_logger().info(f"bag {tap.path}: " + ", ".join(f"{t} {n}" for t, n in counts.items()))
            except Exception as err:  # noqa: BLE001 -- reported; the repair recovers the bag
                self.get_logger().error(f"bag {tap.path}: the writer failed: {err!r} (biobiped bag-repair recovers it)")
        super().destroy_node()

    def _set_watchdog_timeout(self, seconds: float) -> None:
        self.settings = dataclasses.replace(self.settings, watchdog_timeout=seconds)
        self.loop.watchdog.timeout = seconds
        self.get_logger().info(f"watchdog timeout now {seconds * 1e3:g} ms")

    def _set_diagnostics_period(self, seconds: float) -> None:
        self.settings = dataclasses.replace(self.settings, diagnostics_period=seconds)
        self.loop.diagnostics_every = max(1, int(round(seconds * 1e9 / self.loop.period_ns)))
        self.get_logger().info(f"diagnostics every {self.loop.diagnostics_every} periods")

    # ----------------------------------------------------------------- time and state
    @property
    def now_ns(self) -> int:
        return self.loop.now_ns

    def _reset(self, keyframe: str) -> None:
        self.plant.reset(keyframe)
        self.loop.reset()
        self.sensors.reset()
        self._measured_at = -1
        self.pending = None
        self.publish_state()
        self.publish_diagnostics()

    def publish_state(self) -> None:
        # In STATE_TOPICS order: what a controller acts on (a lockstep controller steps once it has
        # motor and joint states), then /clock and what only recorders read, while it computes.
        if self._measured_at != self.loop.period_index:
            self.sensors.measure(self.plant.readout(self._truth), self._measured)
            self._measured_at = self.loop.period_index
        m = self.messages.serialize(self.now_ns, self._measured, self._truth)
        for name, publisher in self.state_publishers:
            publisher.publish(m[name])
        self.loop.published()
        if self.tap is not None:
            ns, put, topics = self.now_ns, self.tap.put, self._tap_topics
            for name, data in m.items():
                put(topics[name], ns, data)
            k = self.loop.period_index
            if self._scene is not None and k % self._scene_every == 0 and self._scene_at != k:
                self._scene_at = k
                put(SCENE_TOPIC, ns, self._scene.from_readout(self.plant.data, self._truth, self._layout,
                                                              self.plant.index.structure_names, ns))
        self.last_idle_publish = time.monotonic()

    def advance(self) -> bool:
        """One control period; False (and ERROR diagnostics) if the plant diverged."""
        if self.loop.diverged:
            return False
        try:
            self.plant.advance()
        except PlantDiverged as err:
            self.loop.diverged = str(err)
            self.get_logger().error(f"plant diverged: {err}; stopped stepping (reset to recover)")
            self.publish_diagnostics()
            return False
        due = self.loop.advanced()
        self.publish_state()
        if due:
            self.publish_diagnostics()
        return True

    # ----------------------------------------------------------------- commands
    def _reject(self, err: Exception) -> None:
        self.loop.reject(str(err))
        self.get_logger().warning(f"rejected motor command ({self.loop.rejected} so far): {err}; "
                                  "the last valid command stays in force", throttle_duration_sec=1.0)
        self.publish_diagnostics()

    def on_command(self, data: bytes) -> None:
        """A serialized MotorCommands (the subscription is raw)."""
        if self.tap is not None:
            self._tap_in("/biobiped/motor_commands", data)
        try:
            ns, *command = self.decode_command.decode(data)
        except MessageError as err:
            self._reject(err)
            return
        gate = self.loop.gate(ns)
        if gate == STALE:
            if self.loop.mode == "lockstep":
                why = f"lockstep: command stamped {ns / 1e9:.6f} s but the sim waits at {self.now_ns / 1e9:.6f} s"
            else:
                why = (f"watchdog: command stamped {ns / 1e9:.6f} s, before the trip; the drives stay at 0 V "
                       "until a command answers a newer state")
            self.get_logger().warning(f"{why}; ignored", throttle_duration_sec=1.0)
            return
        if gate == HOLD:
            self.pending = data
            return
        try:
            self.plant.set_command_values(*command)
        except CommandError as err:
            self._reject(err)
            return
        self.loop.answered(ns)
        if self.loop.applied():
            self.get_logger().info("watchdog: fresh commands, drives re-enabled")
            self.publish_diagnostics()
        if self.loop.mode == "lockstep":
            self.advance()

    def on_lockstep_idle(self) -> None:
        """Republishes the waiting state so that a late subscriber can start the loop."""
        if time.monotonic() - self.last_idle_publish >= self.settings.lockstep_republish:
            if not self.loop.paused:
                self.loop.republished += 1    # a running loop waited: its command was lost or is late
            self.publish_state()
            self.publish_diagnostics()

    def on_tick(self) -> None:
        run, tripped = self.loop.tick()
        if tripped:
            self.plant.set_command(MotorCommand.voltages(self.motor_names, np.zeros(len(self.motor_names))))
            self.get_logger().warning(f"watchdog: {tripped}: all drives at 0 V", throttle_duration_sec=1.0)
            self.publish_diagnostics()
        for _ in range(self.loop.due() if run else 0):     # realtime: as many as the wall clock asks
            if not self.advance():
                break

    # ----------------------------------------------------------------- services
    def on_reset(self, request: ResetToKeyframe.Request, response: ResetToKeyframe.Response):
        try:
            self._reset(request.keyframe)
            response.success = True
            response.message = f"reset to {request.keyframe!r} at t = 0"
        except KeyError as err:
            response.success = False
            response.message = str(err.args[0])
        return response

    def on_reset_statistics(self, request: Trigger.Request, response: Trigger.Response):
        """The loop's timing statistics (period, latency, missed, late, behind) start afresh."""
        self.loop.timing.clear()
        self.loop.behind = 0
        response.success = True
        response.message = f"timing statistics reset at {self.now_ns / 1e9:.3f} s of sim time"
        return response

    def on_set_paused(self, request: SetBool.Request, response: SetBool.Response):
        self.loop.set_paused(bool(request.data))
        if not self.loop.paused:
            if self.loop.mode == "lockstep" and self.pending is None:
                self.publish_state()      # the waiting state, for whoever joined while paused
            if self.pending is not None:
                msg, self.pending = self.pending, None
                self.on_command(msg)
        response.success = True
        response.message = "paused" if self.loop.paused else "running"
        return response

    # ----------------------------------------------------------------- diagnostics
    def _links(self) -> tuple[tuple[str, str], ...]:
        """Matched DDS endpoints (not the graph's list: a listed writer may not be matched yet, and
        what it writes before the match is lost): command writers matched to the sim's reader, and
        the fewest readers matched to its motor and joint state writers."""
        states = [pub.get_subscription_count() for name, pub in self.state_publishers if name in MEASURED]
        return (("command_writers_matched", str(self.command_sub.get_publisher_count())),
                ("state_readers_matched", str(min(states) if states else 0)))

    def publish_diagnostics(self) -> None:
        tendons = self.plant.tendon_states()
        slack = [n for n, s in zip(tendons.name, tendons.slack, strict=True) if s]
        array = DiagnosticArray()
        array.header.stamp = stamp(self.now_ns)
        array.status = [DiagnosticStatus(level=bytes([s.level]), name=s.name, message=s.message,
                                         hardware_id="biobiped1_sim",
                                         values=[KeyValue(key=k, value=v) for k, v in s.values])
                        for s in self.loop.statuses(slack, links=self._links())]
        self.pub_diagnostics.publish(array)


def main(args=None) -> typing.NoReturn:
    """The executable: runs the node, then ends the process (biobiped_ros.executor.end_process)."""
    end_process(run_node(SimNode, "sim_node", args))


if __name__ == "__main__":
    sys.exit(main())
