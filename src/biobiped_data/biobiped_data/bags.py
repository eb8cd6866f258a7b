"""rosbag2 bags with MCAP storage: record (raw CDR, no deserialization), inspect, play.

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9, ``topics_with_message_count``, the
offered QoS of each topic) and one ``.mcap`` file (profile ros2, ``ros2msg`` schemas with their
dependencies — biobiped_msgs included, read from the installed ``.msg`` files — and ``cdr``
messages). rosbags writes and reads exactly that; ``ros2 bag``, Foxglove and PlotJuggler open it.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import pathlib
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from biobiped_data.bag_writer import BagError, BagWriter


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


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


def _iterate(path: pathlib.Path, topics: Iterable[str] | None, deserialize: bool, types: dict | None = None,
             optional: Iterable[str] = ()):
    reader = _reader(path)
    try:
        with reader:
            if types is not None:       # the definitions this bag's messages are read with
                types.update(reader.typestore.fielddefs)
            wanted = set(topics) if topics is not None else None
            connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if wanted is not None:
                missing = wanted - {c.topic for c in connections} - set(optional)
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


def read_messages(path: str | pathlib.Path, topics: Iterable[str] | None = None, optional: Iterable[str] = ()):
    """Yields (topic, log time [ns], deserialized message) in log-time order (rosbags' types).
    Raises BagError when one of ``topics`` is not in the bag, unless it is one of ``optional``."""
    for topic, _, timestamp, message in _iterate(pathlib.Path(path), topics, True, optional=optional):
        yield topic, timestamp, message


def read_raw(path: str | pathlib.Path, topics: Iterable[str] | None = None, types: dict | None = None,
             optional: Iterable[str] = ()):
    """Yields (topic, type, log time [ns], CDR bytes) in log-time order; ``types``, if given, is
    filled with the bag's message definitions (a rosbags typestore's ``fielddefs``); ``optional``
    as :func:`read_messages`."""
    yield from _iterate(pathlib.Path(path), topics, False, types, optional)


class GapCounter:
    """Counts gaps in each topic's header stamps (a jump of more than 1.5 periods, the period the
    median of the recent steps) and the messages missing in them (a jump of n periods: n - 1)."""

    def __init__(self):
        self.last: dict[str, int] = {}
        self.steps: dict[str, list[int]] = {}
        self.gaps: dict[str, int] = {}
        self.missing: dict[str, int] = {}

    def see(self, topic: str, stamp_ns: int | None) -> int:
        """The messages missing before this one (0 when none or not known yet)."""
        if stamp_ns is None:
            return 0
        last = self.last.get(topic)
        self.last[topic] = stamp_ns
        if last is None or stamp_ns == last:
            return 0
        steps = self.steps.setdefault(topic, [])
        step = stamp_ns - last
        missing = 0
        if len(steps) >= 20:
            period = float(np.median(steps[-200:]))
            if step > 1.5 * period:
                missing = max(1, round(step / period) - 1)
                self.gaps[topic] = self.gaps.get(topic, 0) + 1
                self.missing[topic] = self.missing.get(topic, 0) + missing
        steps.append(step)
        if len(steps) > 400:
            del steps[:200]
        return missing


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

# ----------------------------------------------------------------------------- repair
# Repairing a bag whose recorder was killed (SIGKILL, power cut, OOM killer).
#
# Such a bag has no ``metadata.yaml`` and its ``.mcap`` ends without the summary and footer, often in
# the middle of a record. Everything before that is intact, because the writer closes a chunk at
# least every :data:`biobiped_data.bags.CHUNK_SECONDS` (50 ms) of wall time or
# :data:`biobiped_data.bags.CHUNK_BYTES` and hands it to the operating system at once: a killed
# process loses only the open chunk and what its subscriptions had not delivered.
#
# :func:`repair` reads the file record by record (MCAP's stream reader; the records inside each
# complete chunk too) until it ends or breaks, then writes what it recovered — every schema,
# channel (with its ``offered_qos_profiles``) and message — into a new bag of the same name,
# ``metadata.yaml`` and the MCAP summary rebuilt, and keeps the damaged original beside it as
# ``<name>.damaged/``. It says what it recovered: messages per topic, the time span, where and why the
# file stopped.


@dataclasses.dataclass(frozen=True)
class RepairReport:
    path: pathlib.Path
    damaged: pathlib.Path            # where the original now is
    counts: dict[str, int]           # messages recovered per topic
    start_ns: int
    end_ns: int
    stopped: str                     # why reading stopped
    bytes_read: int
    bytes_total: int

    def __str__(self) -> str:
        lines = [f"repaired {self.path}: {sum(self.counts.values())} messages on {len(self.counts)} topics, "
                 f"{(self.end_ns - self.start_ns) * 1e-9:.3f} s of log time; the file stopped after "
                 f"{self.bytes_read} of {self.bytes_total} bytes ({self.stopped}); the original is kept in {self.damaged}"]
        lines += [f"  {topic}: {count}" for topic, count in sorted(self.counts.items())]
        return "\n".join(lines)


def needs_repair(path: pathlib.Path) -> bool:
    """A bag directory with an ``.mcap`` but no ``metadata.yaml``: what a killed recorder leaves."""
    return path.is_dir() and not (path / "metadata.yaml").exists() and any(path.glob("*.mcap"))


def repair(path: str | pathlib.Path) -> RepairReport:
    """Rebuilds a killed recorder's bag in place (see the module doc).

    Raises:
        biobiped_data.bags.BagError: nothing to repair, or not an MCAP file at all.
    """
    from mcap.records import Channel, Message, Schema  # noqa: PLC0415
    from mcap.stream_reader import StreamReader  # noqa: PLC0415
    from rosbags.rosbag2.metadata import parse_qos  # noqa: PLC0415

    path = pathlib.Path(path)
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    if len(files) != 1:
        raise BagError(f"{path}: expected one .mcap file to repair, found {len(files)}")
    source = files[0]
    total = source.stat().st_size
    schemas, channels, messages = {}, {}, []
    stopped = "its end"
    with source.open("rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, bytes(record.data)))
        except Exception as err:  # noqa: BLE001  (a cut-off record raises one of many kinds)
            stopped = f"a cut-off or damaged record: {type(err).__name__}: {err}" if str(err) else \
                f"a cut-off or damaged record ({type(err).__name__})"
        read = f.tell()
    if not channels and not messages:
        raise BagError(f"{source}: nothing recoverable ({stopped})")
    topics, qos = {}, {}
    for channel in channels.values():
        if channel.schema_id not in schemas:
            continue
        topics[channel.topic] = schemas[channel.schema_id].name
        offered = channel.metadata.get("offered_qos_profiles")
        if offered:
            qos[channel.topic] = parse_qos(offered)
    staging = path.parent / f".{path.name}.repair-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    writer = BagWriter(staging / path.name, topics, qos)
    counts = dict.fromkeys(topics, 0)
    start, end = None, None
    for channel_id, log_time, data in messages:
        channel = channels.get(channel_id)
        if channel is None or channel.topic not in topics:
            continue
        writer.write(channel.topic, log_time, data)
        counts[channel.topic] += 1
        start = log_time if start is None else min(start, log_time)
        end = log_time if end is None else max(end, log_time)
    writer.close()
    damaged = path.parent / f"{path.name}.damaged"
    k = 1
    while damaged.exists():
        k += 1
        damaged = path.parent / f"{path.name}.damaged-{k}"
    path.rename(damaged)
    (staging / path.name).rename(path)
    staging.rmdir()
    return RepairReport(path, damaged, counts, start or 0, end or 0, stopped, read, total)
