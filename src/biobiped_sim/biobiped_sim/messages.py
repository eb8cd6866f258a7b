"""Plant read-outs to ROS messages and MotorCommands messages to and from commands.

No MuJoCo import: the controller (which runs on the robot) uses the command conversions too.

The message layouts are DESIGN.md §5: per-item arrays indexed like ``name[]``. Numbers are SI,
angles in radians; stamps are sim time.
"""

from __future__ import annotations

import array
from typing import TYPE_CHECKING

import numpy as np
from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from biobiped_sim.motor import MotorCommand

if TYPE_CHECKING:
    from biobiped_sim.plant import Plant

FOOT_NAMES = ("left_foot", "right_foot")


def f64(values: np.ndarray) -> array.array:
    """float64 array for a message field (the fast path of the generated setters)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def stamp(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


class StateMessages:
    """Builds the state messages of one control period from a plant.

    The message objects are made once and refilled each period (publishing serializes them at
    once, so reuse is safe), which halves the cost of a period's messages."""

    def __init__(self, plant: Plant):
        idx = plant.index
        self.plant = plant
        self._clock = Clock()
        self._joints = JointState(name=list(idx.joint_names))
        self._motors = MotorStates(name=list(idx.motor_names))
        self._tendons = TendonStates(name=list(idx.structure_names))
        self._contacts = FootContacts(name=list(FOOT_NAMES))
        self._contacts.header.frame_id = "world"
        self._odometry = Odometry(child_frame_id="trunk")
        self._odometry.header.frame_id = "world"
        self._odometry.pose.pose.orientation.w = 1.0

    def clock(self, ns: int) -> Clock:
        self._clock.clock = stamp(ns)
        return self._clock

    def joint_states(self, ns: int) -> JointState:
        p, msg = self.plant, self._joints
        msg.header.stamp = stamp(ns)
        msg.position = f64(p.joint_positions())
        msg.velocity = f64(p.joint_velocities())
        msg.effort = f64(p.elastic_joint_torques())
        return msg

    def motor_states(self, ns: int) -> MotorStates:
        p, msg = self.plant, self._motors
        msg.header.stamp = stamp(ns)
        voltage = p.motor_voltages()
        velocity = p.motor_velocities()
        current = p.motor.current(voltage, velocity)
        msg.position = f64(p.motor_positions())
        msg.velocity = f64(velocity)
        msg.current = f64(current)
        msg.voltage = f64(voltage)
        msg.torque = f64(p.motor.torque_per_amp * current)
        msg.energy = f64(p.motor_energy)
        return msg

    def tendon_states(self, ns: int) -> TendonStates:
        state, msg = self.plant.tendon_states(), self._tendons
        msg.header.stamp = stamp(ns)
        msg.elongation = f64(state.elongation)
        msg.force = f64(state.force)
        msg.slack = state.slack.tolist()
        return msg

    def contacts(self, ns: int) -> FootContacts:
        in_contact, force = self.plant.foot_forces()
        msg = self._contacts
        msg.header.stamp = stamp(ns)
        msg.in_contact = in_contact.tolist()
        msg.force = [Vector3(x=f[0], y=f[1], z=f[2]) for f in force.tolist()]
        return msg

    def base_odometry(self, ns: int) -> Odometry:
        msg = self._odometry
        msg.header.stamp = stamp(ns)
        msg.pose.pose.position.z = self.plant.base_height()
        msg.twist.twist.linear.z = self.plant.base_velocity()
        return msg


def command_from_msg(msg: MotorCommands) -> MotorCommand:
    """A plant command from a message; the plant validates names, lengths, modes and values."""
    return MotorCommand(
        name=tuple(msg.name),
        mode=np.asarray(msg.mode, dtype=np.uint8) if len(msg.mode) else np.zeros(0, np.uint8),
        voltage=np.asarray(msg.voltage, dtype=float),
        position=np.asarray(msg.position, dtype=float),
        velocity=np.asarray(msg.velocity, dtype=float),
        kp=np.asarray(msg.kp, dtype=float),
        kd=np.asarray(msg.kd, dtype=float),
        feedforward_voltage=np.asarray(msg.feedforward_voltage, dtype=float),
    )


def msg_from_command(command: MotorCommand, ns: int) -> MotorCommands:
    """A MotorCommands message from a plant command, stamped ``ns`` [ns of sim time]."""
    msg = MotorCommands()
    msg.header.stamp = stamp(ns)
    msg.name = list(command.name)
    msg.mode = bytes(np.asarray(command.mode, dtype=np.uint8).tolist())
    for field in MotorCommand.ARRAYS[1:]:
        setattr(msg, field, f64(getattr(command, field)))
    return msg
