"""rosbag2 bags with MCAP storage: record (raw CDR, no deserialization), inspect, play.

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9, ``topics_with_message_count``, the
offered QoS of each topic) and one ``.mcap`` file (profile ros2, ``ros2msg`` schemas with their
dependencies — biobiped_msgs included, read from the installed ``.msg`` files — and ``cdr``
messages). rosbags writes and reads exactly that; ``ros2 bag``, Foxglove and PlotJuggler open it.
"""

from __future__ import annotations

import dataclasses
import importlib
import pathlib
import sys
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np

#: The stack's topics (docs/architecture.md, "Topics") and their types: what ``biobiped record`` records by default.
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/biobiped/motor_states": "biobiped_msgs/msg/MotorStates",
    "/biobiped/motor_commands": "biobiped_msgs/msg/MotorCommands",
    "/biobiped/tendon_states": "biobiped_msgs/msg/TendonStates",
    "/biobiped/contacts": "biobiped_msgs/msg/FootContacts",
    "/biobiped/trajectory": "biobiped_msgs/msg/MotorTrajectory",
    "/biobiped/base_odometry": "nav_msgs/msg/Odometry",
    "/biobiped/ground_truth/joint_states": "sensor_msgs/msg/JointState",
    "/biobiped/ground_truth/motor_states": "biobiped_msgs/msg/MotorStates",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
TRANSIENT_LOCAL = {"/biobiped/trajectory"}
#: The writer closes its open MCAP chunk (and hands it to the operating system) when it holds this
#: much wall time or this many bytes, so a killed recorder loses at most that (bag_repair.py): the
#: issue's bound is 100 ms; at the study's ~4 MB/s 256 KiB is ~60 ms of data. rosbags' own policy
#: closes a chunk at 1 MiB (~0.25 s at that rate).
CHUNK_SECONDS = 0.05
CHUNK_BYTES = 256 * 1024


class BagError(ValueError):
    """A bag is missing, corrupt, truncated or lacks what was asked of it."""


def typestore():
    """rosbags' Jazzy type store with biobiped_msgs registered from the installed .msg files."""
    from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_JAZZY)
    share = pathlib.Path(get_package_share_directory("biobiped_msgs")) / "msg"
    types = {}
    for path in sorted(share.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"biobiped_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def rosbags_qos(qos) -> object:
    """An rclpy QoSProfile as rosbags' metadata Qos."""
    from rosbags.rosbag2.metadata import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime  # noqa: PLC0415

    def t(duration) -> QosTime:
        ns = duration.nanoseconds
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(QosHistory(int(qos.history)), int(qos.depth), QosReliability(int(qos.reliability)),
               QosDurability(int(qos.durability)), t(qos.deadline), t(qos.lifespan),
               QosLiveliness(int(qos.liveliness)), t(qos.liveliness_lease_duration),
               bool(qos.avoid_ros_namespace_conventions))


class BagWriter:
    """Writes serialized messages of known topics into a new rosbag2-MCAP bag."""

    def __init__(self, path: str | pathlib.Path, topics: dict[str, str], qos: dict[str, object] | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: PLC0415

        self.path = pathlib.Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.store = typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.counts = {}
        for topic, type_name in topics.items():
            given = qos.get(topic) if qos else None
            offered = [] if given is None else list(given) if isinstance(given, list | tuple) else [given]
            self.connections[topic] = self.writer.add_connection(topic, type_name, typestore=self.store,
                                                                 offered_qos_profiles=offered)
            self.counts[topic] = 0
        self.closed = False
        self._chunk_opened: float | None = None

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[topic], int(timestamp_ns), bytes(data))
        self.counts[topic] += 1
        # The chunk policy (CHUNK_SECONDS, CHUNK_BYTES) on rosbags' MCAP storage (rosbags 0.11.9:
        # its McapWriter keeps the open chunk in .chunk and writes it with close_chunk()).
        storage = self.writer.storage
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and chunk.bio.tell():
            now = time.monotonic()
            if self._chunk_opened is None:
                self._chunk_opened = now
            if chunk.bio.tell() >= CHUNK_BYTES or now - self._chunk_opened >= CHUNK_SECONDS:
                storage.close_chunk()
                storage.bio.flush()
                self._chunk_opened = None

    def close(self) -> None:
        if not self.closed:
            self.writer.close()
            self.closed = True


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    topic: str
    type: str
    count: int


@dataclasses.dataclass(frozen=True)
class BagInfo:
    path: pathlib.Path
    topics: tuple[TopicInfo, ...]
    start_ns: int
    end_ns: int

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def __str__(self) -> str:
        lines = [f"bag:      {self.path}", f"duration: {self.duration:.3f} s",
                 f"messages: {sum(t.count for t in self.topics)}", "topics:"]
        width = max((len(t.topic) for t in self.topics), default=0)
        lines += [f"  {t.topic:<{width}}  {t.type:<36} {t.count:>8}" for t in self.topics]
        return "\n".join(lines)


def _reader(path: pathlib.Path):
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    from biobiped_bringup.bag_repair import needs_repair, repair  # noqa: PLC0415

    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if needs_repair(path):
        # a killed recorder's bag: repaired where it is, the original kept beside it
        print(repair(path), file=sys.stderr, flush=True)
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml and no .mcap file)")
    try:
        return AnyReader([path])
    except Exception as err:  # noqa: BLE001
        raise BagError(f"{path}: cannot open the bag: {err}") from None


def bag_info(path: str | pathlib.Path) -> BagInfo:
    """Topics, types, counts and duration; every message is read, so truncation shows."""
    path = pathlib.Path(path)
    reader = _reader(path)
    try:
        with reader:
            counts = {c.topic: 0 for c in reader.connections}
            start, end = None, None
            for connection, timestamp, _ in reader.messages():
                counts[connection.topic] += 1
                start = timestamp if start is None else min(start, timestamp)
                end = timestamp if end is None else max(end, timestamp)
            types = {c.topic: c.msgtype for c in reader.connections}
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001  (rosbags raises many kinds for damaged files)
        raise BagError(f"{path}: the bag is corrupt or truncated: {err}") from None
    topics = tuple(TopicInfo(t, types[t], counts[t]) for t in sorted(counts))
    return BagInfo(path, topics, start or 0, end or 0)


def _iterate(path: pathlib.Path, topics: Iterable[str] | None, deserialize: bool):
    reader = _reader(path)
    try:
        with reader:
            wanted = set(topics) if topics is not None else None
            connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if wanted is not None:
                missing = wanted - {c.topic for c in connections}
                if missing:
                    raise BagError(f"{path}: no topic {sorted(missing)[0]!r}; it has "
                                   f"{', '.join(sorted({c.topic for c in reader.connections}))}")
            for connection, timestamp, raw in reader.messages(connections=connections):
                message = reader.deserialize(raw, connection.msgtype) if deserialize else raw
                yield connection.topic, connection.msgtype, timestamp, message
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001  (rosbags raises many kinds for damaged files)
        raise BagError(f"{path}: the bag is corrupt or truncated: {err}") from None


def read_messages(path: str | pathlib.Path, topics: Iterable[str] | None = None):
    """Yields (topic, log time [ns], deserialized message) in log-time order (rosbags' types)."""
    for topic, _, timestamp, message in _iterate(pathlib.Path(path), topics, True):
        yield topic, timestamp, message


def read_raw(path: str | pathlib.Path, topics: Iterable[str] | None = None):
    """Yields (topic, type, log time [ns], CDR bytes) in log-time order."""
    yield from _iterate(pathlib.Path(path), topics, False)


class GapCounter:
    """Counts messages per topic and gaps in their header stamps (a jump of more than 1.5 periods)."""

    def __init__(self):
        self.last: dict[str, int] = {}
        self.steps: dict[str, list[int]] = {}
        self.gaps: dict[str, int] = {}

    def see(self, topic: str, stamp_ns: int | None) -> None:
        if stamp_ns is None:
            return
        last = self.last.get(topic)
        self.last[topic] = stamp_ns
        if last is None or stamp_ns == last:
            return
        steps = self.steps.setdefault(topic, [])
        step = stamp_ns - last
        if len(steps) >= 20:
            period = float(np.median(steps[-200:]))
            if step > 1.5 * period:
                self.gaps[topic] = self.gaps.get(topic, 0) + 1
        steps.append(step)
        if len(steps) > 400:
            del steps[:200]


def play(path: str | pathlib.Path, publish: Callable[[str, str, bytes], None], rate: float = 1.0,
         loop: bool = False, topics: Sequence[str] | None = None, clock: Callable[[int], None] | None = None,
         should_stop: Callable[[], bool] = lambda: False, clock_period_ns: int = 10_000_000) -> int:
    """Replays a bag's raw messages with their recorded timing (scaled by ``rate``).

    ``publish(topic, type, cdr_bytes)`` sends one message; ``clock(ns)`` (optional) publishes the
    bag's log time as /clock at ``clock_period_ns``. Returns the number of messages sent.
    """
    if rate <= 0:
        raise BagError(f"rate must be positive, got {rate}")
    info = bag_info(path)
    if topics:
        unknown = set(topics) - {t.topic for t in info.topics}
        if unknown:
            raise BagError(f"{path}: no topic {sorted(unknown)[0]!r}; it has {', '.join(t.topic for t in info.topics)}")
    sent = 0
    while True:
        wall0 = time.monotonic()
        bag0 = info.start_ns
        next_clock = bag0
        for topic, type_name, ns, raw in read_raw(path, topics):
            if should_stop():
                return sent
            due = wall0 + (ns - bag0) * 1e-9 / rate
            while True:
                now = time.monotonic()
                if clock is not None and next_clock <= bag0 + (now - wall0) * rate * 1e9 and next_clock <= ns:
                    clock(next_clock)
                    next_clock += clock_period_ns
                    continue
                if now >= due:
                    break
                time.sleep(min(due - now, 0.005))
            publish(topic, type_name, raw)
            sent += 1
        if not loop or should_stop():
            return sent
