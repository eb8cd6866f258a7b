"""Recording, inspecting and replaying rosbag2-MCAP bags."""

from __future__ import annotations

import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from test_packages import ros2_run_path

from biobiped_bringup.recorder import Recorder
from biobiped_data.bag_writer import leading_stamp
from biobiped_data.bags import BagError, bag_info, play
from biobiped_data.topics import TOPICS, qos_for
from biobiped_ros.messages import msg_from_command, stamp_ns
from biobiped_sim.sim_node import SimNode


def record_some_lockstep(ros, path: pathlib.Path, periods: int = 20) -> Recorder:
    """sim_node stepped by hand for a few periods, recorded by the Recorder node in-process."""
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[Parameter("sim.lockstep_republish", value=0.05)]))
    recorder = ros.add(Recorder(path, context=ros.context))
    driver = ros.node("driver")
    from biobiped_msgs.msg import MotorCommands

    pub = driver.create_publisher(MotorCommands, "/biobiped/motor_commands", qos_for("/biobiped/motor_commands"))
    streams = ("/clock", "/joint_states", "/biobiped/motor_states", "/biobiped/tendon_states",
               "/biobiped/contacts", "/biobiped/base_odometry")
    ros.spin_until(lambda: pub.get_subscription_count() >= 2 and all(recorder.received[t] > 0 for t in streams),
                   what="sim, recorder and driver to connect")
    command = sim.plant.hold_command("q_flex")
    for k in range(periods):
        pub.publish(msg_from_command(command, k * 1_000_000))
        ros.spin_until(lambda k=k: sim.loop.period_index == k + 1, what=f"period {k + 1}")
    ros.spin_until(lambda: recorder.gaps.last.get("/biobiped/base_odometry") == periods * 1_000_000,
                   what="the last state (odometry goes out last)")
    return recorder


def test_recorded_bag_opens_without_a_type_store_and_lists_every_topic(ros, tmp_path):
    bag = tmp_path / "bag"
    recorder = record_some_lockstep(ros, bag)
    summary = recorder.close()
    assert "/joint_states:" in summary
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9 and metadata["storage_identifier"] == "mcap"
    listed = {t["topic_metadata"]["name"]: t for t in metadata["topics_with_message_count"]}
    assert set(listed) == set(TOPICS), "every topic, those that never published too (count 0)"
    assert listed["/biobiped/trajectory"]["message_count"] == 0
    assert listed["/joint_states"]["message_count"] == recorder.received["/joint_states"] >= 21
    qos = listed["/joint_states"]["topic_metadata"]["offered_qos_profiles"]
    # What the sim's publisher offers, as discovery reports it (history and depth do not travel in
    # DDS discovery, so rosbag2 records them as unknown / 0 too).
    assert qos and qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    # rosbags reads it with no type store given: the schemas (custom ones too) come from the file.
    with AnyReader([bag]) as reader:
        kinds = {c.topic: c.msgtype for c in reader.connections}
        assert kinds["/biobiped/motor_states"] == "biobiped_msgs/msg/MotorStates"
        motor = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                 if c.topic == "/biobiped/motor_states"]
    assert list(motor[-1].name)[0] == "left_hip_motor" and len(motor[-1].current) == 6
    with open(next(bag.glob("*.mcap")), "rb") as f:
        head = f.read(64)
    assert head.startswith(b"\x89MCAP0\r\n")
    assert b"ros2" in head


def test_bag_info_and_play_replay_the_recorded_bytes(ros, tmp_path):
    bag = tmp_path / "bag"
    record_some_lockstep(ros, bag, periods=10).close()
    info = bag_info(bag)
    counts = {t.topic: t.count for t in info.topics}
    assert counts["/biobiped/contacts"] >= 11 and info.duration == pytest.approx(0.010, abs=1e-9)
    sent = []
    n = play(bag, lambda topic, kind, data: sent.append((topic, kind, data)), rate=50.0, topics=["/joint_states"])
    assert n == counts["/joint_states"] == len(sent)
    stamps = [leading_stamp(d) for _, _, d in sent]
    assert stamps == sorted(stamps) and stamps[-1] == 10_000_000
    # The bytes are the recorded CDR: a subscriber gets the same JointState.
    from rclpy.serialization import deserialize_message

    msg = deserialize_message(sent[-1][2], JointState)
    assert stamp_ns(msg.header.stamp) == 10_000_000 and len(msg.position) == 6


def start_recorder(bag, logs):
    """The recorder executable as its own process, as `ros2 run` starts it (its output in ``logs``)."""
    from biobiped_ros.processes import Supervisor

    procs = Supervisor(logs)
    procs.start("recorder", [ros2_run_path("biobiped_bringup", "recorder"), "--out", bag])
    return procs


def joint_state_talker(ros):
    """A /joint_states publisher, once the recorder process subscribes to it."""
    pub = ros.node("talker").create_publisher(JointState, "/joint_states", qos_for("/joint_states"))
    ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=60, what="the recorder process")
    return pub


@pytest.mark.process
def test_a_recorder_stopped_with_sigint_mid_run_leaves_a_readable_bag(ros, tmp_path):
    bag = tmp_path / "killed"
    with start_recorder(bag, tmp_path / "logs") as procs:
        pub = joint_state_talker(ros)
        for k in range(200):
            msg = JointState(name=["a"], position=[float(k)])
            msg.header.stamp.nanosec = k * 1000
            pub.publish(msg)
            ros.spin_for(0.001)
        ros.spin_for(0.3)
        code, out = procs.finish("recorder", signal.SIGINT)        # mid-run: the publisher is still there
    assert code == 0, out
    info = bag_info(bag)
    assert {t.topic: t.count for t in info.topics}["/joint_states"] == 200
    assert "/joint_states: 200 messages\n" in out and "lost: 0 message(s)" in out


def test_the_gap_counter_counts_the_messages_missing_in_each_gap():
    from biobiped_data.bags import GapCounter

    gaps = GapCounter()
    stamps = [k * 1_000_000 for k in range(50)] + [k * 1_000_000 for k in range(55, 80)] + [120_000_000]
    missing = [gaps.see("/a", ns) for ns in stamps]
    assert missing[50] == 5 and missing[-1] == 40 and sum(missing) == 45
    assert gaps.gaps == {"/a": 2} and gaps.missing == {"/a": 45}
    assert gaps.see("/a", 120_000_000) == 0 and gaps.see("/a", None) == 0     # the same stamp again; none


@pytest.mark.process
def test_a_recorder_that_misses_messages_says_how_many_and_runs_below_the_loops_priority(ros, tmp_path):
    """Stamps with a hole of 10 periods (what a recorder that fell behind a publisher's keep-last
    queue sees): a warning while it records, the count in its summary; it runs at niceness 10."""
    bag = tmp_path / "holes"
    with start_recorder(bag, tmp_path / "logs") as procs:
        pub = joint_state_talker(ros)
        for k in [*range(100), *range(110, 200)]:
            msg = JointState(name=["a"], position=[float(k)])
            msg.header.stamp.nanosec = k * 1_000_000
            pub.publish(msg)
            ros.spin_for(0.001)
        ros.spin_for(0.3)
        code, out = procs.finish("recorder", signal.SIGINT)
    assert code == 0, out
    assert "at niceness 10" in out
    assert "/joint_states: 190 messages, 1 gap(s) in the stamps (10 missing)" in out
    assert "lost: 10 message(s)" in out and "behind: 10 message(s) lost so far (latest on /joint_states)" in out


@pytest.mark.process
def test_a_recorder_killed_with_sigkill_leaves_a_bag_that_is_repaired_losing_at_most_100_ms(ros, tmp_path):
    """SIGKILL (as the OOM killer or a power cut leaves it: no metadata.yaml, no MCAP summary):
    bag-info repairs it, every message up to 100 ms before the kill is in it, the QoS metadata of
    its channels too, and the damaged original is kept."""
    import time

    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "sigkilled"
    with start_recorder(bag, tmp_path / "logs") as procs:
        pub = joint_state_talker(ros)
        start = time.monotonic()
        sent = 0
        while time.monotonic() - start < 1.5:        # ~1.5 s of a 1 kHz stream stamped with the wall clock
            msg = JointState(name=[f"j{i}" for i in range(6)], position=[float(sent)] * 6)
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = now // 1_000_000_000, now % 1_000_000_000
            pub.publish(msg)
            sent += 1
            time.sleep(max(0.0, start + sent * 1e-3 - time.monotonic()))
        killed_at = time.time_ns()
        procs.kill("recorder")
    assert not (bag / "metadata.yaml").exists(), "a killed recorder wrote no metadata"
    done = subprocess.run([sys.executable, "-m", "biobiped_bringup.cli", "bag-info", str(bag)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "repaired" in done.stderr and "the original is kept in" in done.stderr
    assert (tmp_path / "sigkilled.damaged").is_dir() and (bag / "metadata.yaml").exists()
    with AnyReader([bag]) as reader:
        stamps = [reader.deserialize(raw, c.msgtype).header.stamp for c, _, raw in reader.messages()
                  if c.topic == "/joint_states"]
    last = stamps[-1].sec * 1_000_000_000 + stamps[-1].nanosec
    print(f"recovered {len(stamps)} of {sent} messages; the last {(killed_at - last) * 1e-6:.1f} ms before the kill lost")
    assert killed_at - last <= 100_000_000, f"lost {(killed_at - last) * 1e-6:.0f} ms before the kill"
    assert len(stamps) >= 0.9 * sent * (1 - 0.1 / 1.5), (len(stamps), sent)
    with next(bag.glob("*.mcap")).open("rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c in summary.channels.values() if c.topic == "/joint_states")
    assert "reliability: reliable" in channel.metadata["offered_qos_profiles"]
    assert bag_info(bag).topics        # and again, now a plain bag


@pytest.mark.process
def test_corrupt_truncated_and_missing_bags_get_a_clear_error(ros, tmp_path):
    bag = tmp_path / "bag"
    record_some_lockstep(ros, bag, periods=5).close()
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    truncated = tmp_path / "truncated"
    truncated.mkdir()
    (truncated / "metadata.yaml").write_text((bag / "metadata.yaml").read_text())
    (truncated / mcap.name).write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=r"truncated: the bag is corrupt or truncated|cannot open"):
        bag_info(truncated)
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "metadata.yaml").write_text((bag / "metadata.yaml").read_text())
    (garbage / mcap.name).write_bytes(b"\x00" * 4096)
    with pytest.raises(BagError, match="garbage"):
        bag_info(garbage)
    nometa = tmp_path / "nometa"
    nometa.mkdir()
    with pytest.raises(BagError, match="no metadata.yaml and no .mcap"):
        bag_info(nometa)
    with pytest.raises(BagError, match="no such bag"):
        bag_info(tmp_path / "nothing")
    for command in (["bag-info", str(truncated)], ["play", str(garbage)]):
        out = subprocess.run([sys.executable, "-m", "biobiped_bringup.cli", *command], capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 2 and "biobiped" in out.stderr and "corrupt or truncated" in out.stderr


def test_leading_stamp_reads_the_header_of_cdr_bytes():
    from rclpy.serialization import serialize_message

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 250
    assert leading_stamp(serialize_message(msg)) == 3_000_000_250
    assert leading_stamp(b"\x00\x01") is None
    assert np.isfinite(float(leading_stamp(serialize_message(JointState()))))
