"""A topic's messages as columns: every number of every message at once, without a message object.

A state stream carries the same names, array lengths and frame ids in every message, so its
messages have one byte layout: the numbers sit at the same offsets in each. :func:`columns` walks
the first message once by the type's definition in the bag's typestore (the same definitions
rosbags deserializes with), checks that every message has that message's size and the same bytes
wherever the layout is (sequence lengths, strings), and then reads each numeric field of all
messages as one NumPy view. A stream whose messages differ in layout (or a type the walk does not
cover) gives None, and the caller deserializes message by message as before — the columns are a
faster reading of the same bytes, never a different one (tests/test_columns.py compares both on
study bags).

``scripts/run.sh python bench/bags.py`` times both readings of a study-sized bag.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_data.errors import DataError

#: CDR primitive types: NumPy dtype (little endian; the walk refuses big-endian data)
PRIMITIVES = {"bool": "u1", "byte": "u1", "char": "u1", "uint8": "u1", "int8": "i1", "uint16": "<u2", "int16": "<i2",
              "uint32": "<u4", "int32": "<i4", "uint64": "<u8", "int64": "<i8", "float32": "<f4", "float64": "<f8"}


class LayoutError(DataError, ValueError):
    """The message is not one the walk reads (big endian, truncated, an unsupported field)."""


@dataclasses.dataclass
class Columns:
    """``values[path]``: (n,) for a scalar field, (n, k) for an array or sequence of k numbers;
    ``constants[path]``: what is the same in every message (strings, string sequences). A path is
    a tuple of field names and element indices, e.g. ``("force", 1, "z")``."""

    n: int
    values: dict[tuple, np.ndarray]
    constants: dict[tuple, object]

    def stamps(self) -> np.ndarray:
        """header.stamp of every message [ns], int64."""
        sec = self.values[("header", "stamp", "sec")].astype(np.int64)
        return sec * 1_000_000_000 + self.values[("header", "stamp", "nanosec")].astype(np.int64)


class _Walk:
    """One message walked by its definition: where each number is, and the layout's bytes."""

    def __init__(self, data: bytes, fielddefs: dict):
        if len(data) < 4 or data[1] != 1:
            raise LayoutError("not little-endian CDR")
        self.data, self.defs = data, fielddefs
        self.at = 4
        self.leaves: dict[tuple, tuple[int, int, str, bool]] = {}    # path -> (offset, count, dtype, sequence)
        self.layout: list[tuple[int, int]] = []
        self.constants: dict[tuple, object] = {}

    def _align(self, n: int) -> None:
        self.at += -(self.at - 4) % n

    def _u32(self) -> int:
        self._align(4)
        if self.at + 4 > len(self.data):
            raise LayoutError("truncated")
        value = int.from_bytes(self.data[self.at:self.at + 4], "little")
        self.layout.append((self.at, self.at + 4))
        self.at += 4
        return value

    def _string(self) -> str:
        n = self._u32()
        if self.at + n > len(self.data) or n == 0:
            raise LayoutError("bad string")
        raw = self.data[self.at:self.at + n]
        self.layout.append((self.at, self.at + n))
        self.at += n
        return bytes(raw[:-1]).split(b"\x00", 1)[0].decode("utf-8", "replace")

    def _numbers(self, path: tuple, kind: str, count: int, sequence: bool) -> None:
        dtype = np.dtype(PRIMITIVES[kind])
        if count:
            self._align(dtype.itemsize)
        if self.at + dtype.itemsize * count > len(self.data):
            raise LayoutError("truncated")
        self.leaves[path] = (self.at, count, dtype.str, sequence)
        self.at += dtype.itemsize * count

    def message(self, type_name: str, path: tuple = ()) -> None:
        if type_name not in self.defs:
            raise LayoutError(f"no definition of {type_name}")
        for name, (node, desc) in self.defs[type_name][1]:
            self.field(path + (name,), node, desc)

    def field(self, path: tuple, node, desc) -> None:
        kind = int(node)
        if kind == 1:                                   # BASE: (type, string bound)
            base = desc[0]
            if base == "string":
                self.constants[path] = self._string()
            elif base in PRIMITIVES:
                self._numbers(path, base, 1, False)
            else:
                raise LayoutError(f"{base} at {path}")
        elif kind == 2:                                 # NAME: a nested message
            self.message(desc, path)
        elif kind in (3, 4):                            # ARRAY (fixed length), SEQUENCE
            (sub_node, sub_desc), length = desc
            count = length if kind == 3 else self._u32()
            if int(sub_node) == 1 and sub_desc[0] in PRIMITIVES:
                self._numbers(path, sub_desc[0], count, True)
            elif int(sub_node) == 1 and sub_desc[0] == "string":
                self.constants[path] = tuple(self._string() for _ in range(count))
            else:
                for i in range(count):
                    self.field(path + (i,), sub_node, sub_desc)
        else:
            raise LayoutError(f"field kind {node} at {path}")


def columns(messages: list[bytes], type_name: str, fielddefs: dict) -> Columns | None:
    """The columns of ``messages`` (serialized CDR of ``type_name``; ``fielddefs``: a rosbags
    typestore's), or None where they do not share one layout (or the walk does not read them)."""
    if not messages:
        return None
    first = messages[0]
    try:
        walk = _Walk(first, fielddefs)
        walk.message(type_name)
    except (LayoutError, UnicodeDecodeError):
        return None
    size = len(first)
    if walk.at != size or any(len(m) != size for m in messages):
        return None
    table = np.frombuffer(b"".join(messages), dtype=np.uint8).reshape(len(messages), size)
    if walk.layout:
        where = np.concatenate([np.arange(a, b) for a, b in walk.layout])
        if not (table[:, where] == table[0, where]).all():
            return None
    values = {}
    for path, (at, count, dtype, sequence) in walk.leaves.items():
        width = np.dtype(dtype).itemsize
        block = np.ascontiguousarray(table[:, at:at + width * count]).view(dtype)
        values[path] = block if sequence else block[:, 0]
    return Columns(len(messages), values, walk.constants)
