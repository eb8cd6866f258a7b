"""Fuzzing (hypothesis): every input gets the right result or a clear error of
the kind the caller handles — never another exception, a hang or a wrong value.

- the command decoder against rclpy's own deserializer, on random valid messages and random bytes;
- config overrides with random keys and values;
- CSV references with random content;
- bags truncated or corrupted at random offsets.
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# Locally every run explores new inputs; under CI (CI set, as .ci/run's callers do) the examples are
# derandomized, so that main stays green or red for a reason in the code, not the draw.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
FAST = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

finite = st.floats(allow_nan=True, allow_infinity=True, width=64)
names = st.lists(st.text(min_size=0, max_size=12), min_size=0, max_size=8)


@st.composite
def motor_commands(draw):
    from biobiped_msgs.msg import MotorCommands

    n = draw(st.integers(0, 7))
    lengths = [draw(st.sampled_from([n, n, n, max(0, n - 1), n + 1])) for _ in range(7)]
    msg = MotorCommands()
    msg.header.stamp.sec = draw(st.integers(0, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 999_999_999))
    msg.header.frame_id = draw(st.text(max_size=5))
    msg.name = draw(st.lists(st.text(max_size=10), min_size=lengths[0], max_size=lengths[0]))
    msg.mode = draw(st.lists(st.integers(0, 255), min_size=lengths[1], max_size=lengths[1]))
    for field, size in zip(("voltage", "position", "velocity", "kp", "kd", "feedforward_voltage"), lengths[1:], strict=False):
        setattr(msg, field, draw(st.lists(finite, min_size=size, max_size=size)))
    return msg


def assert_names_the_offset(err: Exception, what: str, data: bytes) -> None:
    """A decoder's error names the message type and where in the bytes it stopped (a byte offset
    inside them), or the bad header: not merely any non-empty text."""
    import re

    text = str(err)
    assert text.startswith(f"{what}: "), text
    found = re.search(r"at byte (\d+)", text)
    if found is None:
        assert "header" in text, text
    else:
        assert 0 <= int(found.group(1)) <= len(data), (text, len(data))


def same(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


@FAST
@given(motor_commands())
def test_the_command_decoder_reads_what_rclpy_serialized(msg):
    from rclpy.serialization import deserialize_message, serialize_message

    from biobiped_msgs.msg import MotorCommands
    from biobiped_ros.messages import CommandDecoder

    data = serialize_message(msg)
    msg = deserialize_message(data, MotorCommands)     # rclpy's reading (a string ends at its first NUL, as there)
    for decoder in (CommandDecoder(), None):          # a fresh decoder, and one that has seen the layout
        decoder = decoder or warm
        ns, names_, mode, values = decoder.decode(data)
        assert ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert list(names_) == list(msg.name) and list(mode) == list(msg.mode)
        fields = ("voltage", "position", "velocity", "kp", "kd", "feedforward_voltage")
        for k, field in enumerate(fields):
            assert same(values[k], getattr(msg, field)), field


warm = None
warm_encoder = None


def setup_module(module):
    from biobiped_ros.messages import CommandDecoder, CommandEncoder, StateDecoder

    module.warm = CommandDecoder()
    module.warm_states.update({k: StateDecoder(k) for k in StateDecoder.ARRAYS})
    module.warm_encoder = CommandEncoder()


@FAST
@given(st.binary(max_size=300), st.integers(0, 299), st.binary(min_size=1, max_size=4))
def test_random_or_damaged_bytes_give_the_decoders_error_or_rclpys_answer(noise, at, patch):
    from rclpy.serialization import deserialize_message, serialize_message

    from biobiped_msgs.msg import MotorCommands
    from biobiped_ros.messages import CommandDecoder, MessageError

    valid = MotorCommands(name=["a", "b"], mode=[0, 1], voltage=[1.0, 2.0], position=[0.0, 0.1],
                          velocity=[0.0, 0.0], kp=[1.0, 1.0], kd=[0.1, 0.1], feedforward_voltage=[0.0, 0.5])
    good = serialize_message(valid)
    for data in (noise, good[:at], good[:at] + patch + good[at + len(patch):]):
        try:
            ns, names_, mode, values = CommandDecoder().decode(data)
        except MessageError as err:
            assert_names_the_offset(err, "MotorCommands", data)
            continue
        # what the decoder accepted, rclpy reads the same (or rclpy rejects what is not a message)
        try:
            reference = deserialize_message(data, MotorCommands)
        except Exception:  # noqa: BLE001
            continue
        assert list(names_) == list(reference.name) and list(mode) == list(reference.mode)
        assert same(values[0], reference.voltage) and same(values[5], reference.feedforward_voltage)


@st.composite
def state_messages(draw):
    from sensor_msgs.msg import JointState

    from biobiped_msgs.msg import MotorStates

    kind = draw(st.sampled_from([JointState, MotorStates]))
    n = draw(st.integers(0, 7))
    arrays = ("position", "velocity", "effort") if kind is JointState else (
        "position", "velocity", "current", "voltage", "torque", "energy")
    msg = kind()
    msg.header.stamp.sec = draw(st.integers(0, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 999_999_999))
    msg.header.frame_id = draw(st.text(max_size=5))
    msg.name = draw(st.lists(st.text(max_size=10), min_size=n, max_size=n))
    for field in arrays:
        size = draw(st.sampled_from([n, n, n, 0, n + 1]))
        setattr(msg, field, draw(st.lists(finite, min_size=size, max_size=size)))
    return msg


@FAST
@given(state_messages(), st.binary(max_size=200), st.integers(0, 199), st.binary(min_size=1, max_size=4))
def test_the_state_decoder_reads_what_rclpy_serialized_and_refuses_damage_clearly(msg, noise, at, patch):
    """The controller's decoder of /joint_states and /biobiped/motor_states: rclpy's values (an array
    not one per name reads as NaNs, which the controller refuses), or a clear MessageError."""
    from rclpy.serialization import deserialize_message, serialize_message

    from biobiped_ros.messages import MessageError, StateDecoder

    kind = type(msg).__name__
    data = serialize_message(msg)
    msg = deserialize_message(data, type(msg))
    for decoder in (StateDecoder(kind), warm_states[kind]):
        ns, names_, position, velocity = decoder.decode(data)
        assert ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert list(names_) == list(msg.name)
        for got, field in ((position, msg.position), (velocity, msg.velocity)):
            expected = field if len(field) == len(msg.name) else [math.nan] * len(msg.name)
            assert same(got, expected)
    for damaged in (noise, data[:at], data[:at] + patch + data[at + len(patch):]):
        try:
            ns, names_, position, velocity = StateDecoder(kind).decode(damaged)
        except MessageError as err:
            assert_names_the_offset(err, kind, damaged)
            continue
        try:
            reference = deserialize_message(damaged, type(msg))
        except Exception:  # noqa: BLE001
            continue
        assert list(names_) == list(reference.name)
        if len(reference.position) == len(reference.name):
            assert same(position, reference.position)


warm_states: dict = {}


@FAST
@given(motor_commands())
def test_the_command_encoder_writes_what_rclpy_serializes(msg):
    """The controller's command bytes are rclpy's serialization of the same command (up to CDR's
    padding bytes, which rclpy leaves uninitialized): rclpy reads them back to the same message."""
    from rclpy.serialization import deserialize_message, serialize_message

    from biobiped_msgs.msg import MotorCommands
    from biobiped_ros.messages import CommandEncoder, command_from_msg, msg_from_command

    command = command_from_msg(msg)
    ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    expected = deserialize_message(serialize_message(msg_from_command(command, ns)), MotorCommands)
    for encoder in (CommandEncoder(), warm_encoder):            # fresh, and one that encoded other layouts
        data = encoder.encode(command, ns)
        got = deserialize_message(data, MotorCommands)
        assert len(data) == len(serialize_message(expected))
        assert got.header.stamp == expected.header.stamp and list(got.name) == list(expected.name)
        assert list(got.mode) == list(expected.mode)
        for field in ("voltage", "position", "velocity", "kp", "kd", "feedforward_voltage"):
            assert same(getattr(got, field), getattr(expected, field)), field


keys = st.sampled_from(["motor.gear_ratio", "structures.vas.stiffness", "structures.vas.attachment",
                        "contact.model", "simulation.physics_step", "robot.trunk.mass", "postures.q_flex",
                        "motor", "motor.gear", "nope.nothing", "sensors.seed", "structures.rf.enabled", ""])
values = st.one_of(st.integers(-10**9, 10**9), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.booleans(), st.lists(st.floats(-100, 100), max_size=4), st.just("1e400"), st.just("[1, 2"))


@FAST
@given(keys, values)
def test_config_overrides_are_applied_or_refused_clearly(config, key, value):
    from biobiped_model import params

    text = f"{key}={value}"
    try:
        out = params.override(config, [text])
    except params.ConfigError as err:
        # it names the key it refused, or the first part of it that is no key, or the override's
        # whole text when that is malformed
        parts = [key[:i] for i in range(len(key), 0, -1) if i == len(key) or key[i] == "."]
        parts += [part for part in key.split(".") if part]
        assert any(part in str(err) for part in parts) or repr(text) in str(err), (text, str(err))
        return
    flat = params.flatten(out)
    assert key in flat                                   # an accepted override names a real leaf ...
    got = flat[key]
    if isinstance(got, float):
        assert math.isfinite(got)                        # ... and leaves a finite value there


@FAST
@given(st.lists(st.lists(st.sampled_from(["t", "left_hip", "left_knee_deg", "0.1", "1e3", "nan", "x", "", "-2",
                                          "right_ankle", "left_ankle", "right_hip", "right_knee"]),
                         min_size=1, max_size=8), min_size=1, max_size=6))
def test_csv_references_are_read_or_refused_clearly(tmp_path, rows):
    from biobiped_planning.reference import InvalidReferenceError, from_csv

    path = tmp_path / "ref.csv"
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    try:
        ref = from_csv(path)
    except InvalidReferenceError as err:
        assert str(path) in str(err)
        return
    assert ref.position.shape == (ref.time.size, 6) and np.all(np.isfinite(ref.position))
    assert np.all(np.diff(ref.time) > 0)


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory) -> pathlib.Path:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from biobiped_data.bag_writer import BagWriter

    bag = tmp_path_factory.mktemp("fuzz") / "bag"
    writer = BagWriter(bag, {"/joint_states": "sensor_msgs/msg/JointState"})
    for k in range(300):
        msg = JointState(name=["a", "b"], position=[float(k), -float(k)])
        msg.header.stamp.nanosec = k * 1_000_000
        writer.write("/joint_states", k * 1_000_000, serialize_message(msg))
    writer.close()
    return bag


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.0, 1.0), st.binary(min_size=1, max_size=16), st.booleans(), st.booleans())
def test_damaged_bags_are_read_right_or_refused_clearly(small_bag, tmp_path_factory, where, patch, truncate, keep_meta):
    import shutil

    from biobiped_data.bags import BagError, bag_info, read_messages

    bag = tmp_path_factory.mktemp("damaged") / "bag"
    shutil.copytree(small_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    at = int(where * (len(data) - 1))
    mcap.write_bytes(data[:at] if truncate else data[:at] + patch + data[at + len(patch):])
    if not keep_meta:
        (bag / "metadata.yaml").unlink()                 # as a killed recorder leaves it: repaired on reading
    try:
        info = bag_info(bag)
        positions = [m.position[0] for _, _, m in read_messages(bag)]
    except BagError as err:
        assert str(bag) in str(err), str(err)            # it names the bag (and what is wrong with it)
        return
    counts = {t.topic: t.count for t in info.topics}
    assert counts.get("/joint_states", 0) == len(positions) <= 300
    # every message read is one that was written (a damaged payload may still decode: CDR has no checksum)
    if truncate:
        assert positions == [float(k) for k in range(len(positions))]
