"""Writing rosbag2-MCAP bags: the writer with the chunk policy that a killed process survives, and
the in-process tap a node records its own traffic with.

Both ``biobiped_data.bags`` (the recorder, the in-process study, the player's reader side) and
``sim_node`` (``sim.record``: the sim writes the bytes it publishes and receives, as rosbag2's
composable recorder does, instead of a recorder process taking eight 1 kHz streams through DDS)
write with :class:`BagWriter`.
"""

from __future__ import annotations

import collections
import pathlib
import struct
import threading
import time

from biobiped_data import rosbags_compat
from biobiped_data.errors import DataError

#: The writer closes its open MCAP chunk (and hands it to the operating system) when it holds this
#: much wall time or this many bytes, so a killed recorder loses at most that (:func:`repair`), under
#: 100 ms; at the study's ~4 MB/s 256 KiB is ~60 ms of data. rosbags' own policy
#: closes a chunk at 1 MiB (~0.25 s at that rate).
CHUNK_SECONDS = 0.05
CHUNK_BYTES = 256 * 1024


class BagError(DataError, ValueError):
    """A bag is missing, corrupt, truncated or lacks what was asked of it."""


TYPES_GROUP = "biobiped_data.types"    # entry points: register(store) of message types no ROS package installs


def typestore():
    """rosbags' Jazzy type store with biobiped_msgs registered from the installed .msg files, and the
    types the packages above install through the :data:`TYPES_GROUP` entry points (biobiped_viz:
    foxglove_msgs, :mod:`biobiped_viz.foxglove_msgs`, for the robot's scene)."""
    from importlib.metadata import entry_points  # noqa: PLC0415

    from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_JAZZY)
    share = pathlib.Path(get_package_share_directory("biobiped_msgs")) / "msg"
    types = {}
    for path in sorted(share.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"biobiped_msgs/msg/{path.stem}"))
    store.register(types)
    for extra in sorted(entry_points(group=TYPES_GROUP), key=lambda e: e.name):
        extra.load()(store)
    return store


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
        self.closed = False
        self._chunk_opened: float | None = None
        for topic, type_name in topics.items():
            given = qos.get(topic) if qos else None
            self.add(topic, type_name, [] if given is None else list(given) if isinstance(given, list) else [given])

    def add(self, topic: str, type_name: str, offered_qos_profiles: list) -> None:
        """A topic's connection, with the QoS profiles its publishers offer (rosbags' Qos; Qos is a tuple)."""
        self.connections[topic] = self.writer.add_connection(topic, type_name, typestore=self.store,
                                                             offered_qos_profiles=offered_qos_profiles)
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[topic], int(timestamp_ns), bytes(data))
        self.counts[topic] += 1
        # The chunk policy (CHUNK_SECONDS, CHUNK_BYTES) on rosbags' MCAP storage (biobiped_data.rosbags_compat).
        storage = self.writer.storage
        size = rosbags_compat.open_chunk_bytes(storage)
        if size:
            now = time.monotonic()
            if self._chunk_opened is None:
                self._chunk_opened = now
            if size >= CHUNK_BYTES or now - self._chunk_opened >= CHUNK_SECONDS:
                rosbags_compat.close_chunk(storage)
                self._chunk_opened = None

    def close(self) -> None:
        if not self.closed:
            self.writer.close()
            self.closed = True


def leading_stamp(data: bytes) -> int | None:
    """The builtin_interfaces/Time a message starts with (after the 4-byte CDR header), in ns."""
    if len(data) < 12:
        return None
    little = data[1] == 1
    sec, nsec = struct.unpack("<iI" if little else ">iI", data[4:12])
    return sec * 1_000_000_000 + nsec


class Tap:
    """Records serialized messages from inside a node: :meth:`put` queues (topic, log time, bytes)
    and returns at once; a writer thread writes them with :class:`BagWriter` (so its chunk policy
    holds) a batch at a time, yielding the interpreter between batches of :data:`BATCH` messages so
    the node's own loop waits at most one batch. :meth:`close` writes what is queued and finishes the
    bag. Topics are added on their first message, with the QoS given for them."""

    BATCH = 16            # messages per hold of the interpreter lock (~4 us each)
    IDLE = 0.005          # s the thread sleeps when the queue is empty

    def __init__(self, path: str | pathlib.Path, topics: dict[str, str], qos: dict[str, object]):
        self.writer = BagWriter(path, {})
        self.topics = dict(topics)
        self.qos = dict(qos)
        self.queue: collections.deque = collections.deque()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bag-tap", daemon=True)
        self._thread.start()

    @property
    def path(self) -> pathlib.Path:
        return self.writer.path

    def put(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.queue.append((topic, log_time_ns, data))

    def _write_some(self) -> int:
        n = 0
        while self.queue and n < self.BATCH:
            topic, ns, data = self.queue.popleft()
            if topic not in self.writer.connections:
                given = self.qos.get(topic)
                self.writer.add(topic, self.topics[topic], [] if given is None else [given])
            self.writer.write(topic, ns, data)
            n += 1
        return n

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                if not self._write_some():
                    time.sleep(self.IDLE)
                else:
                    time.sleep(0)            # let the node's thread run between batches
        except BaseException as err:  # noqa: BLE001 -- kept, and raised by close()
            self.error = err

    def close(self) -> dict[str, int]:
        """Writes what is queued, lists topics never heard (count 0) and finishes the bag; returns the
        count per topic. Raises what the writer thread failed with."""
        self._stop.set()
        self._thread.join()
        if self.error is None:
            while self._write_some():
                pass
            for topic, type_name in self.topics.items():
                if topic not in self.writer.connections:
                    given = self.qos.get(topic)
                    self.writer.add(topic, type_name, [] if given is None else [given])
        self.writer.close()
        if self.error is not None:
            raise self.error
        return dict(self.writer.counts)
