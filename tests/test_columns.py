"""A bag's streams read as columns (biobiped_data.columns) against rosbags' own deserializer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

PERIODS = 600


@pytest.fixture(scope="module")
def noisy_bag(tmp_path_factory):
    """An in-process run of the excitation with the robot's encoders (noise, grid: measured differs
    from the truth) and the model-based controller's command shape (impedance, feedforward)."""
    from biobiped_bringup.configs import controller_config, robot_and_model
    from biobiped_bringup.pipeline import run_in_process
    from biobiped_planning.excitation import excitation

    configs = robot_and_model(None, sensors="robot")
    bag = tmp_path_factory.mktemp("columns") / "bag"
    run_in_process(configs, excitation(configs.model, 2.0, 2), controller_config(None, "feedforward_pd", []),
                   PERIODS, bag, "columns")
    return bag


def raw_messages(bag, topic):
    from biobiped_data.bags import read_raw

    types: dict = {}
    messages = [data for _, _, _, data in read_raw(bag, [topic], types)]
    return messages, types


def test_a_run_read_as_columns_is_the_run_rosbags_deserializes(noisy_bag):
    from biobiped_data.runs import load_run, load_run_messages

    fast, slow = load_run(noisy_bag), load_run_messages(noisy_bag)
    assert fast.stamps.size == PERIODS + 1
    for field in dataclasses.fields(fast):
        a, b = getattr(fast, field.name), getattr(slow, field.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), field.name
        else:
            assert a == b, field.name
    assert not np.array_equal(fast.measured_q, fast.q)          # the encoders' noise: two different streams
    assert np.any(fast.feedforward != 0.0) and fast.in_contact.any() and fast.slack.any()
    # and a span: the same cut
    assert np.array_equal(load_run(noisy_bag, 0.25).q, load_run_messages(noisy_bag, 0.25).q)


def test_every_number_of_a_stream_comes_out_where_rosbags_puts_it(noisy_bag):
    from rosbags.typesys import Stores, get_typestore

    from biobiped_data.bags import read_messages
    from biobiped_data.columns import columns

    messages, types = raw_messages(noisy_bag, "/biobiped/contacts")
    table = columns(messages, "biobiped_msgs/msg/FootContacts", types)
    decoded = [m for _, _, m in read_messages(noisy_bag, ["/biobiped/contacts"])]
    assert table is not None and table.n == len(decoded) == len(messages)
    assert table.constants[("name",)] == tuple(decoded[0].name)
    assert table.constants[("header", "frame_id")] == decoded[0].header.frame_id
    np.testing.assert_array_equal(table.stamps(), [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in decoded])
    for i in range(len(decoded[0].force)):
        for axis in "xyz":
            np.testing.assert_array_equal(table.values[("force", i, axis)], [getattr(m.force[i], axis) for m in decoded])
    np.testing.assert_array_equal(table.values[("in_contact",)].astype(bool), [m.in_contact for m in decoded])
    # a type of fixed arrays and nested messages: the odometry's covariance and twist
    messages, types = raw_messages(noisy_bag, "/biobiped/base_odometry")
    odometry = columns(messages, "nav_msgs/msg/Odometry", types)
    decoded = [m for _, _, m in read_messages(noisy_bag, ["/biobiped/base_odometry"])]
    assert odometry.values[("pose", "covariance")].shape == (len(decoded), 36)
    np.testing.assert_array_equal(odometry.values[("twist", "twist", "linear", "z")], [m.twist.twist.linear.z for m in decoded])
    assert get_typestore(Stores.ROS2_JAZZY).fielddefs["nav_msgs/msg/Odometry"] == types["nav_msgs/msg/Odometry"]


def test_a_stream_whose_layout_changes_or_breaks_is_not_read_as_columns(noisy_bag, tmp_path):
    from biobiped_data.bag_writer import BagWriter
    from biobiped_data.columns import columns
    from biobiped_data.runs import load_run, load_run_messages

    messages, types = raw_messages(noisy_bag, "/joint_states")
    kind = "sensor_msgs/msg/JointState"
    assert columns(messages, kind, types) is not None
    # another joint's name in one message (same length): its layout bytes differ
    renamed = bytearray(messages[5])
    at = renamed.find(b"left_hip")
    renamed[at:at + 8] = b"left_hop"
    assert columns(messages[:5] + [bytes(renamed)] + messages[6:], kind, types) is None
    assert columns(messages[:3] + [messages[3][:-8]], kind, types) is None            # truncated
    assert columns([messages[0][:1] + b"\x00" + messages[0][2:]], kind, types) is None  # big endian
    assert columns([b"\x00\x01"], kind, types) is None
    assert columns([], kind, types) is None
    assert columns(messages, "sensor_msgs/msg/NoSuchType", types) is None
    # a bag where one message lists the joints in another order (another layout) is read message by
    # message, to the same run: every reader orders the joints by name
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from biobiped_data.bags import read_raw

    msg = deserialize_message(messages[5], JointState)
    for field in ("name", "position", "velocity", "effort"):
        setattr(msg, field, list(getattr(msg, field))[::-1])
    reordered = serialize_message(msg)
    assert columns(messages[:5] + [reordered] + messages[6:], kind, types) is None
    bag = tmp_path / "reordered"
    writer = BagWriter(bag, {})
    for topic, type_name, ns, data in read_raw(noisy_bag):
        if topic not in writer.connections:
            writer.add(topic, type_name, [])
        writer.write(topic, ns, reordered if topic == "/joint_states" and data == messages[5] else data)
    writer.close()
    fallback, original = load_run(bag), load_run(noisy_bag)
    np.testing.assert_array_equal(fallback.measured_q, original.measured_q)
    np.testing.assert_array_equal(fallback.measured_q, load_run_messages(bag).measured_q)
