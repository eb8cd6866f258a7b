"""The recorder and player nodes behind ``biobiped record`` and ``biobiped play``.

The recorder subscribes raw (serialized CDR, nothing deserialized) and writes each message with
its log time: the stamp it carries (every stack message starts with one: header.stamp, or the clock
value), else the receive time on the node's clock. Each topic's connection is added when its first
message arrives, with the QoS its publisher offers; topics that never publish are still listed, with
count 0. It counts messages per topic and, on the periodic ones (:data:`biobiped_data.topics.PERIODIC`),
the gaps in their stamps: a recorder that falls behind a
publisher's queue loses the oldest messages (keep-last history: the publisher never waits for it);
it says so while it records (a warning at most once a second) and in its summary, as rosbag2
reports lost messages.
"""

from __future__ import annotations

import pathlib
import time

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from biobiped_data.bag_writer import BagWriter, leading_stamp, rosbags_qos
from biobiped_data.bags import GapCounter, message_class
from biobiped_data.topics import PERIODIC, TOPICS, qos_for
from biobiped_ros.peers import PeerWatch, sim_states


class Recorder(Node):
    def __init__(self, path: str | pathlib.Path, topics: dict[str, str] | None = None, **kwargs):
        super().__init__("biobiped_recorder", **kwargs)
        self.topics = dict(topics or TOPICS)
        self.path = pathlib.Path(path)
        self.writer = BagWriter(self.path, {})
        self.gaps = GapCounter()
        self.received = {t: 0 for t in self.topics}
        self._topic_subscriptions = [
            self.create_subscription(message_class(type_name), topic,
                                     lambda data, t=topic: self.on_message(t, data), qos_for(topic), raw=True)
            for topic, type_name in self.topics.items()]
        self.create_service(Trigger, "~/heard", self.on_heard)
        self.peers = PeerWatch(self, sim_states(list(self.topics)))     # says so when no sim publishes

    def hot_entities(self) -> tuple[list, list]:
        """What :func:`biobiped_ros.executor.spin_until` waits on alone (``HotWait``): the recorded
        topics' subscriptions, each wake taking a message from every one that has one; the service
        and the peer watch run every ``HOT_POLL_PERIOD``. Through rclpy's executor each message cost a
        rebuild of the node's whole wait set."""
        return self._topic_subscriptions, []

    def on_heard(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Success once every topic but /diagnostics has delivered a message: whoever starts a run
        (the study: the paused lockstep sim republishes its waiting state) knows the bag will have
        it from its first period on; the message lists the topics still silent."""
        silent = [t for t, n in self.received.items() if n == 0 and t != "/diagnostics"]
        response.success = not silent
        response.message = "heard every topic" if not silent else "silent: " + ", ".join(silent)
        return response

    def _connect(self, topic: str) -> None:
        publishers = self.get_publishers_info_by_topic(topic)
        offered = [rosbags_qos(p.qos_profile) for p in publishers[:1]]
        if not offered:
            offered = [rosbags_qos(qos_for(topic))]
        self.writer.add(topic, self.topics[topic], offered)

    def on_message(self, topic: str, data: bytes) -> None:
        if self.writer.closed:
            return
        if topic not in self.writer.connections:
            self._connect(topic)
        stamp = leading_stamp(data)
        log_time = stamp if stamp is not None else self.get_clock().now().nanoseconds
        self.writer.write(topic, log_time, data)
        self.received[topic] += 1
        if topic in PERIODIC and self.gaps.see(topic, stamp):
            self.get_logger().warning(
                f"behind: {sum(self.gaps.missing.values())} message(s) lost so far (latest on {topic}); the "
                "publishers' queues overflowed while this recorder was not taking them", throttle_duration_sec=1.0)

    def drain(self, quiet: float = 0.1, limit: float = 5.0) -> None:
        """Takes what the subscriptions still hold (delivered, not yet handled) until nothing has
        arrived for ``quiet`` seconds, at most ``limit`` seconds: called on SIGINT/SIGTERM before
        :meth:`close`, so that the last periods of a run stopped right after it end in the bag."""
        start = last_change = time.monotonic()
        seen = sum(self.received.values())
        while time.monotonic() - last_change < quiet and time.monotonic() - start < limit:
            rclpy.spin_once(self, timeout_sec=0.02)
            total = sum(self.received.values())
            if total != seen:
                seen, last_change = total, time.monotonic()

    def close(self) -> str:
        """Finishes the bag (topics never heard are listed with count 0); returns a summary."""
        if not self.writer.closed:
            for topic in self.topics:
                if topic not in self.writer.connections:
                    self._connect(topic)
            self.writer.close()
        lines = [f"bag {self.path}:"]
        for topic in self.topics:
            gaps, missing = self.gaps.gaps.get(topic, 0), self.gaps.missing.get(topic, 0)
            lines.append(f"  {topic}: {self.received[topic]} messages"
                         + (f", {gaps} gap(s) in the stamps ({missing} missing)" if gaps else ""))
        lost = sum(self.gaps.missing.values())
        lines.append(f"  lost: {lost} message(s)" + (" (gaps in the stamps: the recorder fell behind)" if lost else ""))
        return "\n".join(lines)


class Player(Node):
    """Publishes raw messages on topics of known types."""

    def __init__(self, **kwargs):
        super().__init__("biobiped_player", **kwargs)
        self.publishers_ = {}
        from rosgraph_msgs.msg import Clock  # noqa: PLC0415

        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._clock_cls = Clock

    def publish_raw(self, topic: str, type_name: str, data: bytes) -> None:
        if topic not in self.publishers_:
            self.publishers_[topic] = self.create_publisher(message_class(type_name), topic, qos_for(topic))
        self.publishers_[topic].publish(bytes(data))

    def publish_clock(self, ns: int) -> None:
        from builtin_interfaces.msg import Time  # noqa: PLC0415

        self.clock_pub.publish(self._clock_cls(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
