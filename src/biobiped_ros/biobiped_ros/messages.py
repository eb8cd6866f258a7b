"""The stack's message codecs: state read-outs to serialized ROS messages (the CDR fast path),
MotorCommands to and from commands, stamps.

No MuJoCo import: the controller (which runs on the robot) uses the command conversions too, and
:class:`StateMessages` works on anything that offers the plant's read-out (:class:`ReadoutSource`).

The message layouts are in ``docs/architecture.md`` ("Topics"): per-item arrays indexed like
``name[]``. Numbers are SI, angles in radians; stamps are sim time (or the robot's clock).
"""

from __future__ import annotations

import array
from typing import Protocol

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from biobiped_model.motor import MotorCommand
from biobiped_msgs.msg import FootContacts, MotorCommands, MotorStates, TendonStates
from biobiped_ros.errors import RosError


class _Names(Protocol):
    joint_names: tuple[str, ...]
    motor_names: tuple[str, ...]
    structure_names: tuple[str, ...]


class ReadoutSource(Protocol):
    """What :class:`StateMessages` reads: names, and one array of every read-out with its layout
    (``biobiped_sim.plant.Plant`` is one; a hardware driver would be another)."""

    index: _Names

    def readout_layout(self) -> dict[str, slice]: ...

    def readout(self, out: np.ndarray | None = None) -> np.ndarray: ...

FOOT_NAMES = ("left_foot", "right_foot")
# The state messages (docs/architecture.md, "Topics"), in publishing order: what a controller acts on first.
STATE_TOPICS = {"motor_states": ("/biobiped/motor_states", MotorStates),
                "joint_states": ("/joint_states", JointState),
                "clock": ("/clock", Clock),
                "tendon_states": ("/biobiped/tendon_states", TendonStates),
                "contacts": ("/biobiped/contacts", FootContacts),
                "base_odometry": ("/biobiped/base_odometry", Odometry),
                # the exact state (simulation only): what the metrics use; controllers never subscribe
                "ground_truth_motor_states": ("/biobiped/ground_truth/motor_states", MotorStates),
                "ground_truth_joint_states": ("/biobiped/ground_truth/joint_states", JointState)}
#: The state messages that carry what the sensors deliver (the rest carry the exact read-out).
MEASURED = ("motor_states", "joint_states")


def f64(values: np.ndarray) -> array.array:
    """float64 array for a message field (the fast path of the generated setters)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def stamp(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


class CdrTemplate:
    """A message of fixed layout (names, frame ids, array lengths) serialized once, with where each
    field's numbers sit in the bytes (:attr:`fields`): writing numbers there gives what rclpy would
    serialize for the same values, at a fraction of the cost of filling and converting a message.

    The byte offsets are found, not assumed: each field is set to probe values in the message and
    located in its serialization (``rclpy.serialization``), which must then equal the template
    patched the same way.

    Args:
        msg: The message with its fixed parts set.
        fields: name -> (count, dtype, setter): ``setter(msg, values)`` puts ``count`` values of
            ``dtype`` ('<f8', '<i4', '<u4' or '?' for bool) into ``msg``.
    """

    def __init__(self, msg, fields: dict):
        from rclpy.serialization import deserialize_message, serialize_message  # noqa: PLC0415

        for count, dtype, setter in fields.values():
            setter(msg, np.zeros(count, dtype))
        self._buffer = bytearray(serialize_message(msg))
        self.fields: dict[str, tuple[int, int, np.dtype]] = {}   # name -> (byte offset, count, dtype)
        for k, (name, (count, dtype, setter)) in enumerate(fields.items()):
            if dtype == "?":
                probe = np.ones(count, bool)
            elif dtype == "<f8":
                probe = np.arange(count) + 0.123456789 * (k + 1) + 1e-3
            else:
                probe = np.arange(count) + 0x1234567 + 0x100 * k
            pattern = probe.astype(dtype).tobytes()
            setter(msg, probe.astype(dtype))
            probed = serialize_message(msg)
            # The field is where its probe bytes sit and patching them there into the template
            # gives the probed message (padding bytes are not compared: they are not initialized)
            offset = probed.find(pattern)
            while offset >= 0:
                patched = bytes(self._buffer[:offset]) + pattern + bytes(self._buffer[offset + len(pattern):])
                if len(probed) == len(self._buffer) and deserialize_message(patched, type(msg)) == msg:
                    break
                offset = probed.find(pattern, offset + 1)
            setter(msg, np.zeros(count, dtype))
            if offset < 0:
                raise ValueError(f"{type(msg).__name__}.{name}: not a fixed-layout field of its serialization")
            self.fields[name] = (offset, count, np.dtype(dtype))

    @property
    def template(self) -> bytes:
        """The serialized message, every field's numbers zero."""
        return bytes(self._buffer)


def _set(field: str, convert=f64):
    def setter(msg, values):
        setattr(msg, field, convert(values))
    return setter


def _set_sec(msg, values):
    target = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    target.sec = int(values[0])


def _set_nanosec(msg, values):
    target = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    target.nanosec = int(values[0])


STAMP_FIELDS = {"sec": (1, "<i4", _set_sec), "nanosec": (1, "<u4", _set_nanosec)}


class StateMessages:
    """The state messages of one control period from a plant, serialized (CDR bytes, as publishers
    with ``publish(bytes)`` and bag writers take them).

    Each message is a :class:`CdrTemplate`; all sit in one buffer, and :meth:`serialize` fills
    their numbers from one :meth:`Plant.readout` (and, for the joint and motor states, from what
    the sensors made of it) with a few array operations."""

    def __init__(self, plant: ReadoutSource):
        idx = plant.index
        self.plant = plant
        n_joint, n_motor, n_tendon = len(idx.joint_names), len(idx.motor_names), len(idx.structure_names)
        f8 = "<f8"
        contacts = FootContacts(name=list(FOOT_NAMES))
        contacts.header.frame_id = "world"
        odometry = Odometry(child_frame_id="trunk")
        odometry.header.frame_id = "world"
        odometry.pose.pose.orientation.w = 1.0

        def set_z(msg, values):
            msg.pose.pose.position.z = float(values[0])

        def set_vz(msg, values):
            msg.twist.twist.linear.z = float(values[0])

        def bools(values):
            return [bool(x) for x in values]

        def vectors(v):
            return [Vector3(x=float(v[i]), y=float(v[i + 1]), z=float(v[i + 2])) for i in range(0, len(v), 3)]

        # message -> (template, {field: the plant read-out it carries})
        def motor_states():
            return (CdrTemplate(MotorStates(name=list(idx.motor_names)), {
                **STAMP_FIELDS, **{f: (n_motor, f8, _set(f)) for f in ("position", "velocity", "current", "voltage",
                                                                       "torque", "energy")}}),
                {f: f"motor_{f}" for f in ("position", "velocity", "current", "voltage", "torque", "energy")})

        def joint_states():
            return (CdrTemplate(JointState(name=list(idx.joint_names)), {
                **STAMP_FIELDS, **{f: (n_joint, f8, _set(f)) for f in ("position", "velocity", "effort")}}),
                {f: f"joint_{f}" for f in ("position", "velocity", "effort")})

        templates = {
            "motor_states": motor_states(),
            "joint_states": joint_states(),
            "clock": (CdrTemplate(Clock(), dict(STAMP_FIELDS)), {}),
            "tendon_states": (CdrTemplate(TendonStates(name=list(idx.structure_names)), {
                **STAMP_FIELDS, "elongation": (n_tendon, f8, _set("elongation")), "force": (n_tendon, f8, _set("force")),
                "slack": (n_tendon, "?", _set("slack", bools))}),
                {"elongation": "tendon_elongation", "force": "tendon_force", "slack": "tendon_slack"}),
            "contacts": (CdrTemplate(contacts, {
                **STAMP_FIELDS, "in_contact": (len(FOOT_NAMES), "?", _set("in_contact", bools)),
                "force": (3 * len(FOOT_NAMES), f8, _set("force", vectors))}),
                {"in_contact": "foot_in_contact", "force": "foot_force"}),
            "base_odometry": (CdrTemplate(odometry, {**STAMP_FIELDS, "z": (1, f8, set_z), "vz": (1, f8, set_vz)}),
                              {"z": "base_height", "vz": "base_velocity"}),
            "ground_truth_motor_states": motor_states(),
            "ground_truth_joint_states": joint_states(),
        }
        assert tuple(templates) == tuple(STATE_TOPICS)
        # One buffer, each message starting 4 bytes past a multiple of 8: then every float64 of
        # every message (8-aligned after the 4-byte CDR header) is an element of one float64 view.
        layout = plant.readout_layout()
        size = layout["base_velocity"].stop
        # The numbers come from one array: [what the sensors deliver | the exact read-out].
        self._source = np.zeros(2 * size)
        self._measured, self._truth = self._source[:size], self._source[size:]
        buffer, spans = bytearray(), []
        where = {"f8": ([], []), "bool": ([], []), "sec": ([], []), "nanosec": ([], [])}
        for name, (template, carries) in templates.items():
            buffer += bytes(-(len(buffer) - 4) % 8)
            start = len(buffer)
            buffer += template.template
            spans.append((name, start, len(buffer)))
            for field, (offset, count, dtype) in template.fields.items():
                at = start + offset
                if field in ("sec", "nanosec"):
                    where[field][0].append(at // 4)
                    continue
                source = layout[carries[field]]
                if name not in MEASURED:
                    source = slice(source.start + size, source.stop + size)
                assert source.stop - source.start == count, (name, field)
                kind = "f8" if dtype == np.float64 else "bool"
                if kind == "f8" and at % 8:
                    raise ValueError(f"{name}.{field}: a float64 sequence not 8-aligned in its serialization")
                where[kind][0].extend(range(at // 8, at // 8 + count) if kind == "f8" else range(at, at + count))
                where[kind][1].extend(range(source.start, source.stop))
        buffer += bytes(-len(buffer) % 8)
        self._buffer = np.frombuffer(buffer, np.uint8).copy()          # owns 8-aligned memory
        self._view = memoryview(self._buffer)
        self._f8, self._i4, self._u4 = (self._buffer.view(t) for t in ("<f8", "<i4", "<u4"))
        self._spans = tuple(spans)
        self._f8_to, self._f8_from = (np.array(a, dtype=np.int64) for a in where["f8"])
        self._bool_to, self._bool_from = (np.array(a, dtype=np.int64) for a in where["bool"])
        self._sec_to, self._nanosec_to = (np.array(where[k][0], dtype=np.int64) for k in ("sec", "nanosec"))

    def serialize(self, ns: int, measured: np.ndarray | None = None, truth: np.ndarray | None = None) -> dict[str, bytes]:
        """Every state message of the plant's current state, stamped ``ns`` [ns of sim time]:
        name (as in :data:`STATE_TOPICS`, publishing order) -> serialized bytes.

        Args:
            ns: The stamp.
            measured: The read-out as the sensors deliver it (:class:`biobiped_sim.sensors.Sensors`),
                for the joint and motor states; None: they carry the exact read-out too.
            truth: The plant's exact read-out of this state, where the caller read it already;
                None: read here.
        """
        if truth is None:
            truth = self.plant.readout(self._truth)
        else:
            self._truth[:] = truth
        self._measured[:] = truth if measured is None else measured
        r = self._source
        self._f8[self._f8_to] = r[self._f8_from]
        self._buffer[self._bool_to] = r[self._bool_from] != 0.0
        self._i4[self._sec_to] = ns // 1_000_000_000
        self._u4[self._nanosec_to] = ns % 1_000_000_000
        view = self._view
        return {name: bytes(view[a:b]) for name, a, b in self._spans}


class MessageError(RosError, ValueError):
    """Serialized message bytes that cannot be decoded (truncated, corrupt, another type)."""


class _CdrReader:
    """Reads CDR (little endian, as ROS 2 serializes on this machine) from serialized message
    bytes; alignment is relative to the payload after the 4-byte encapsulation header."""

    def __init__(self, data: bytes, what: str):
        self.data, self.what, self.at = data, what, 4
        self.layout: list[tuple[int, int]] = []      # byte ranges read as counts, strings, bytes
        self.floats: list[tuple[int, int]] = []      # (offset, count) of each float64 sequence
        if len(data) < 4 or data[:2] != b"\x00\x01":
            raise MessageError(f"{what}: not little-endian CDR (header {bytes(data[:4]).hex() or 'missing'})")

    def _need(self, n: int) -> None:
        if self.at + n > len(self.data):
            raise MessageError(f"{self.what}: truncated at byte {len(self.data)} (a field at byte {self.at} "
                               f"needs {n} bytes)")

    def align(self, n: int) -> None:
        self.at += -(self.at - 4) % n

    def u32(self) -> int:
        self.align(4)
        self._need(4)
        value = int.from_bytes(self.data[self.at:self.at + 4], "little")
        self.layout.append((self.at, self.at + 4))
        self.at += 4
        return value

    def count(self, size: int) -> int:
        n = self.u32()
        if n * size > len(self.data) - self.at:
            raise MessageError(f"{self.what}: a sequence of {n} at byte {self.at - 4} runs past the end "
                               f"({len(self.data)} bytes)")
        return n

    def string(self) -> str:
        n = self.count(1)
        raw = self.data[self.at:self.at + n]
        self.layout.append((self.at, self.at + n))
        self.at += n
        if n == 0 or raw[-1:] != b"\x00":
            raise MessageError(f"{self.what}: a string at byte {self.at - n} is not terminated")
        try:
            return bytes(raw[:-1]).split(b"\x00", 1)[0].decode("utf-8")     # ends at its first NUL, as in rclpy
        except UnicodeDecodeError as err:
            raise MessageError(f"{self.what}: a string at byte {self.at - n} is not UTF-8 ({err.reason})") from None

    def u8s(self) -> np.ndarray:
        n = self.count(1)
        out = np.frombuffer(self.data, dtype=np.uint8, count=n, offset=self.at).copy()
        self.layout.append((self.at, self.at + n))
        self.at += n
        return out

    def f64s(self) -> np.ndarray:
        n = self.count(8)
        if n == 0:
            self.floats.append((self.at, 0))
            return np.zeros(0)
        self.align(8)
        self.floats.append((self.at, n))
        self._need(8 * n)
        out = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.at).astype(float)
        self.at += 8 * n
        return out


class _Layout:
    """The layout of the last fully decoded message: its size and the bytes of everything but the
    stamp and the float64 arrays (frame id, names, counts, modes). A message whose size and those
    bytes are the same has its numbers where the last one had them."""

    def __init__(self) -> None:
        self.size = -1
        self._where = np.zeros(0, int)
        self._expect = b""

    def matches(self, data: bytes) -> bool:
        return (len(data) == self.size and data[:2] == b"\x00\x01"
                and np.frombuffer(data, dtype=np.uint8).take(self._where).tobytes() == self._expect)

    def remember(self, data: bytes, reader: _CdrReader) -> None:
        layout = reader.layout[2:]                           # all but the stamp
        self._where = np.concatenate([np.arange(a, b) for a, b in layout]) if layout else np.zeros(0, int)
        self._expect = np.frombuffer(data, dtype=np.uint8).take(self._where).tobytes()
        self.size = len(data)


class CommandDecoder:
    """Stamp [ns] and plant command of serialized MotorCommands (what a raw subscription takes),
    without building the message object; the plant validates names, lengths, modes and values as
    for :func:`command_from_msg`.

    A controller sends the same names and modes every period: after a full decode the decoder
    remembers the message's layout (sizes, names, modes and where each array sits) and, while a
    message has the same layout bytes, reads only its stamp and numbers.
    """

    def __init__(self):
        self._layout = _Layout()
        self._names: tuple[str, ...] = ()
        self._mode = np.zeros(0, np.uint8)
        self._floats: list[tuple[int, int]] = []
        self._gather: np.ndarray | None = None

    def __call__(self, data: bytes) -> tuple[int, MotorCommand]:
        """Raises:
            MessageError: the bytes are not a MotorCommands message."""
        ns, names, mode, values = self.decode(data)
        return ns, MotorCommand(names, mode.copy(), *values)

    def decode(self, data: bytes) -> tuple[int, tuple[str, ...], np.ndarray, np.ndarray | list[np.ndarray]]:
        """Stamp [ns], names, modes and the value arrays (voltage, position, velocity, kp, kd,
        feedforward voltage: a (6, n) array when each has one value per name, else a list), as
        :meth:`Plant.set_command_values` takes them; the modes array is the decoder's own.

        Raises:
            MessageError: the bytes are not a MotorCommands message."""
        if self._layout.matches(data):
            if self._gather is not None:             # every array one per name: one gather
                values = np.frombuffer(data, "<f8", count=(len(data) - 4) // 8, offset=4)[self._gather]
                values = values.reshape(len(self._floats), -1)
            else:
                values = [np.frombuffer(data, "<f8", count=n, offset=at).astype(float) for at, n in self._floats]
            return self._stamp(data), self._names, self._mode, values
        r = _CdrReader(data, "MotorCommands")
        r.u32()
        r.u32()                                              # header.stamp: sec, nanosec
        r.string()                                           # header.frame_id
        names = tuple(r.string() for _ in range(r.count(5)))  # each string takes at least 5 bytes
        mode = r.u8s()
        arrays = [r.f64s() for _ in MotorCommand.ARRAYS[1:]]
        self._layout.remember(data, r)
        self._names, self._mode, self._floats = names, mode, r.floats
        # float64 sequences sit 8-aligned after the 4-byte header: elements of one float64 view
        uniform = len(r.floats) > 0 and all(n == len(names) > 0 for _, n in r.floats)
        self._gather = np.concatenate([np.arange(n) + (at - 4) // 8 for at, n in r.floats]) if uniform else None
        return self._stamp(data), names, mode, arrays

    @staticmethod
    def _stamp(data: bytes) -> int:
        sec = int.from_bytes(data[4:8], "little", signed=True)
        return sec * 1_000_000_000 + int.from_bytes(data[8:12], "little")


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


class StateDecoder:
    """Stamp [ns], names, positions and velocities of serialized JointState or MotorStates (the
    fields a controller steps on), without building the message object; as :class:`CommandDecoder`,
    the layout of the last full decode is remembered and, while a message has the same layout bytes,
    only its stamp and the two arrays are read.

    A position or velocity array whose length is not the names' comes back as NaNs (the controller
    then sends its safe command: a non-finite state).

    Args:
        kind: ``"JointState"`` (position, velocity, effort) or ``"MotorStates"`` (six arrays)."""

    ARRAYS = {"JointState": 3, "MotorStates": 6}

    def __init__(self, kind: str):
        if kind not in self.ARRAYS:
            raise ValueError(f"StateDecoder: {kind!r}; valid: {', '.join(self.ARRAYS)}")
        self.kind = kind
        self._layout = _Layout()
        self._names: tuple[str, ...] = ()
        self._floats: list[tuple[int, int]] = []

    def decode(self, data: bytes) -> tuple[int, tuple[str, ...], np.ndarray, np.ndarray]:
        """Raises:
            MessageError: the bytes are not a message of this kind."""
        if self._layout.matches(data):
            return CommandDecoder._stamp(data), self._names, *(self._read(data, at, n) for at, n in self._floats)
        r = _CdrReader(data, self.kind)
        r.u32()
        r.u32()                                              # header.stamp: sec, nanosec
        r.string()                                           # header.frame_id
        names = tuple(r.string() for _ in range(r.count(5)))
        for _ in range(self.ARRAYS[self.kind]):
            r.f64s()
        floats = [(at, n) if n == len(names) else (-1, len(names)) for at, n in r.floats[:2]]
        self._layout.remember(data, r)     # the array counts are in it: other lengths take the full decode
        self._names, self._floats = names, floats
        return (CommandDecoder._stamp(data), names, *(self._read(data, at, n) for at, n in floats))

    @staticmethod
    def _read(data: bytes, at: int, n: int) -> np.ndarray:
        if at < 0:
            return np.full(n, np.nan)
        return np.frombuffer(data, "<f8", count=n, offset=at).astype(float)


class CommandEncoder:
    """Serialized MotorCommands of a plant command, stamped ``ns``: what :func:`msg_from_command`
    and rclpy's serializer give, from a :class:`CdrTemplate` per set of names and modes (a
    controller sends the same ones every period), with the stamp and six arrays written in place.
    A layout the template cannot be made for (a name with a NUL, which rclpy's reader cuts there)
    is serialized by rclpy."""

    def __init__(self):
        self._key = None
        self._template: CdrTemplate | None = None

    def encode(self, command: MotorCommand, ns: int) -> bytes:
        mode = np.asarray(command.mode, dtype=np.uint8)
        lengths = tuple(len(getattr(command, f)) for f in MotorCommand.ARRAYS[1:])
        key = (tuple(command.name), mode.tobytes(), lengths)
        if key != self._key:
            msg = msg_from_command(command, 0)
            fields = {**STAMP_FIELDS, **{f: (k, "<f8", _set(f)) for f, k in zip(MotorCommand.ARRAYS[1:], lengths,
                                                                                strict=True) if k}}
            self._key = key
            try:
                self._template = CdrTemplate(msg, fields)
            except ValueError:
                self._template = None
            else:
                self._buffer = bytearray(self._template.template)
                self._f8 = [(f, at, k) for f, (at, k, dt) in self._template.fields.items() if dt == np.dtype("<f8")]
                self._sec = self._template.fields["sec"][0]
                self._nanosec = self._template.fields["nanosec"][0]
        if self._template is None:
            from rclpy.serialization import serialize_message  # noqa: PLC0415
            return serialize_message(msg_from_command(command, ns))
        buffer = self._buffer
        buffer[self._sec:self._sec + 4] = (ns // 1_000_000_000).to_bytes(4, "little", signed=True)
        buffer[self._nanosec:self._nanosec + 4] = (ns % 1_000_000_000).to_bytes(4, "little")
        for field, at, k in self._f8:
            buffer[at:at + 8 * k] = np.ascontiguousarray(getattr(command, field), dtype="<f8").tobytes()
        return bytes(buffer)
