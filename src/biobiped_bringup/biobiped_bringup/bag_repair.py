"""Repairing a bag whose recorder was killed (SIGKILL, power cut, OOM killer).

Such a bag has no ``metadata.yaml`` and its ``.mcap`` ends without the summary and footer, often in
the middle of a record. Everything before that is intact, because the writer closes a chunk at
least every :data:`biobiped_bringup.bags.CHUNK_SECONDS` (50 ms) of wall time or
:data:`biobiped_bringup.bags.CHUNK_BYTES` and hands it to the operating system at once: a killed
process loses only the open chunk and what its subscriptions had not delivered.

:func:`repair` reads the file record by record (MCAP's stream reader; the records inside each
complete chunk too) until it ends or breaks, then writes what it recovered — every schema,
channel (with its ``offered_qos_profiles``) and message — into a new bag of the same name,
``metadata.yaml`` and the MCAP summary rebuilt, and keeps the damaged original beside it as
``<name>.damaged/``. It says what it recovered: messages per topic, the time span, where and why the
file stopped.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import shutil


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
        biobiped_bringup.bags.BagError: nothing to repair, or not an MCAP file at all.
    """
    from mcap.records import Channel, Message, Schema  # noqa: PLC0415
    from mcap.stream_reader import StreamReader  # noqa: PLC0415
    from rosbags.rosbag2.metadata import parse_qos  # noqa: PLC0415

    from biobiped_bringup.bags import BagError, BagWriter  # noqa: PLC0415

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
