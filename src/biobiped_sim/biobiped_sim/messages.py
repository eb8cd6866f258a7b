"""Plant read-outs to ROS messages and MotorCommands messages to plant commands.

The message layouts are DESIGN.md §5: per-item arrays indexed like ``name[]``. Numbers are SI,
angles in radians; stamps are sim time.
"""

from __future__ import annotations

import array

import numpy as np
from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from biobiped_sim.plant import MotorCommand, Plant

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
    """Builds the state messages of one control period from a plant (names filled once)."""

    def __init__(self, plant: Plant):
        idx = plant.index
        self.plant = plant
        self.joint_names = list(idx.joint_names)
        self.motor_names = list(idx.motor_names)
        self.structure_names = list(idx.structure_names)

    def clock(self, ns: int) -> Clock:
        return Clock(clock=stamp(ns))

    def joint_states(self, ns: int) -> JointState:
        p = self.plant
        msg = JointState()
        msg.header.stamp = stamp(ns)
        msg.name = self.joint_names
        msg.position = f64(p.joint_positions())
        msg.velocity = f64(p.joint_velocities())
        msg.effort = f64(p.elastic_joint_torques())
        return msg

    def motor_states(self, ns: int) -> MotorStates:
        p = self.plant
        msg = MotorStates()
        msg.header.stamp = stamp(ns)
        msg.name = self.motor_names
        voltage = p.motor_voltages()
        velocity = p.motor_velocities()
        current = p.motor.current(voltage, velocity)
        msg.position = f64(p.motor_positions())
        msg.velocity = f64(velocity)
        msg.current = f64(current)
        msg.voltage = f64(voltage)
        msg.torque = f64(p.motor.torque_per_amp * current)
        return msg

    def tendon_states(self, ns: int) -> TendonStates:
        state = self.plant.tendon_states()
        msg = TendonStates()
        msg.header.stamp = stamp(ns)
        msg.name = self.structure_names
        msg.elongation = f64(state.elongation)
        msg.force = f64(state.force)
        msg.slack = [bool(s) for s in state.slack]
        return msg

    def contacts(self, ns: int) -> FootContacts:
        in_contact, force = self.plant.foot_forces()
        msg = FootContacts()
        msg.header.stamp = stamp(ns)
        msg.header.frame_id = "world"
        msg.name = list(FOOT_NAMES)
        msg.in_contact = [bool(c) for c in in_contact]
        msg.force = [Vector3(x=float(f[0]), y=float(f[1]), z=float(f[2])) for f in force]
        return msg

    def base_odometry(self, ns: int) -> Odometry:
        msg = Odometry()
        msg.header.stamp = stamp(ns)
        msg.header.frame_id = "world"
        msg.child_frame_id = "trunk"
        msg.pose.pose.position.z = self.plant.base_height()
        msg.pose.pose.orientation.w = 1.0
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
