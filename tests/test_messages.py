"""State messages written straight into their serialization, and commands read straight from it
(biobiped_ros.messages): both must be exactly what rclpy's own serialization gives."""

from __future__ import annotations

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from biobiped_model.motor import MotorCommand
from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates
from biobiped_ros.messages import (
    STATE_TOPICS,
    CommandDecoder,
    MessageError,
    StateMessages,
    command_from_msg,
    msg_from_command,
)


def test_state_messages_carry_the_plant_read_outs(config, plant_factory):
    plant = plant_factory(config)
    plant.reset("q_flex")
    plant.set_state(base_height=plant.base_height() + 0.03)
    plant.set_command(plant.hold_command("q_flex"))
    messages = StateMessages(plant)
    for k in range(40):                       # a drop: contact, slack, every value changing
        plant.advance()
        ns = (k + 1) * 1_000_000 + 3_000_000_000 * (k % 2)
        data = messages.serialize(ns)
        assert list(data) == list(STATE_TOPICS)
        clock = deserialize_message(data["clock"], Clock)
        assert clock.clock.sec * 10**9 + clock.clock.nanosec == ns
        joints = deserialize_message(data["joint_states"], JointState)
        assert list(joints.name) == list(plant.index.joint_names)
        assert joints.header.stamp.sec * 10**9 + joints.header.stamp.nanosec == ns
        np.testing.assert_array_equal(joints.position, plant.joint_positions())
        np.testing.assert_array_equal(joints.velocity, plant.joint_velocities())
        np.testing.assert_array_equal(joints.effort, plant.elastic_joint_torques())
        motors = deserialize_message(data["motor_states"], MotorStates)
        np.testing.assert_array_equal(motors.position, plant.motor_positions())
        np.testing.assert_array_equal(motors.voltage, plant.motor_voltages())
        np.testing.assert_array_equal(motors.current, plant.motor_currents())
        np.testing.assert_array_equal(motors.torque, plant.motor_torques())
        np.testing.assert_array_equal(motors.energy, plant.motor_energy)
        tendons = deserialize_message(data["tendon_states"], TendonStates)
        state = plant.tendon_states()
        assert list(tendons.name) == list(state.name)
        np.testing.assert_array_equal(tendons.elongation, state.elongation)
        np.testing.assert_array_equal(tendons.force, state.force)
        assert list(tendons.slack) == state.slack.tolist()
        contacts = deserialize_message(data["contacts"], FootContacts)
        in_contact, force = plant.foot_forces()
        assert list(contacts.in_contact) == in_contact.tolist() and contacts.header.frame_id == "world"
        np.testing.assert_array_equal([[f.x, f.y, f.z] for f in contacts.force], force)
        odometry = deserialize_message(data["base_odometry"], Odometry)
        assert odometry.pose.pose.position.z == plant.base_height()
        assert odometry.twist.twist.linear.z == plant.base_velocity() and odometry.pose.pose.orientation.w == 1.0


def test_tendon_states_mark_slack_cables(config, plant_factory):
    plant = plant_factory(config)
    plant.reset("q_flex")
    theta = plant.motor_positions()
    theta[plant.index.usea_motor] -= 0.5                 # unwind every u-SEA: slack
    plant.set_state(theta=theta)
    state = plant.tendon_states()
    usea = [plant.index.structure_names.index(n) for n in plant.index.usea_names]
    assert state.slack[usea].all() and np.all(state.force[usea] == 0.0) and np.all(state.elongation[usea] < 0.0)


def commands(rng):
    names = ("left_hip_motor", "left_knee_motor", "left_ankle_motor", "right_hip_motor", "right_knee_motor",
             "right_ankle_motor")
    full = MotorCommand.impedance(names, rng.normal(size=6), rng.normal(size=6), rng.uniform(0, 200, 6),
                                  rng.uniform(0, 50, 6), rng.normal(size=6))
    yield full, 12_345_678
    yield full, -2_000_000_000 + 17                     # a negative sec (int32)
    yield MotorCommand.voltages(names[:2], [3.0, -4.5]), 5
    yield MotorCommand.voltages(("mötor",), [1.0]), 7   # non-ASCII name (the plant would refuse it)
    yield MotorCommand((), np.zeros(0, np.uint8), *[np.zeros(0)] * 6), 0
    uneven = MotorCommand(names, np.ones(6, np.uint8), np.zeros(4), *[np.ones(6)] * 5)   # lengths differ
    yield uneven, 9
    yield full, 3


def test_command_decoder_equals_rclpy_deserialization():
    rng = np.random.default_rng(5)
    decode = CommandDecoder()
    for command, ns in commands(rng):
        for _ in range(2):                             # the full decode, then the remembered layout
            data = serialize_message(msg_from_command(command, ns))
            got_ns, got = decode(data)
            msg = deserialize_message(data, MotorCommands)
            want = command_from_msg(msg)
            assert got_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == ns
            assert got.name == want.name
            for field in MotorCommand.ARRAYS:
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field))
            command = MotorCommand(command.name, command.mode, *[a + 1.0 for a in
                                                                 (getattr(command, f) for f in MotorCommand.ARRAYS[1:])])


@pytest.mark.parametrize("cut", [0, 3, 11, 20, 60, -1])
def test_command_decoder_refuses_bytes_that_are_not_a_command(cut):
    data = serialize_message(msg_from_command(MotorCommand.voltages(("left_hip_motor",), [1.0]), 0))
    with pytest.raises(MessageError, match="MotorCommands"):
        CommandDecoder()(data[:cut] if cut >= 0 else b"\x01\x00" + data[2:])
