"""The rosbags internals the project relies on, in one place, checked against the pinned rosbags.

:class:`biobiped_data.bag_writer.BagWriter` closes rosbags' open MCAP chunk itself, so that a killed
recorder loses at most 50 ms (its chunk policy): rosbags' ``Writer.storage`` is its ``McapWriter``,
which keeps the open chunk in ``.chunk`` (a ``.bio`` buffer) and writes it with ``close_chunk()``
to ``.bio``. Not a public API. Importing this module checks the installed rosbags against
:data:`PINNED` (requirements.in) and warns on any other version with what to re-check.
"""

from __future__ import annotations

import importlib.metadata
import warnings

DISTRIBUTION = "rosbags"
PINNED = "0.11.9"
RECHECK = ("biobiped_data.bag_writer.BagWriter.write: Writer.storage (McapWriter) .chunk.bio.tell(), "
           ".close_chunk(), .bio.flush(); run tests/test_bags.py (the SIGKILL test bounds the loss)")


def open_chunk_bytes(storage) -> int:
    """Bytes in the MCAP storage's open chunk (0: none open)."""
    chunk = getattr(storage, "chunk", None)
    return 0 if chunk is None else chunk.bio.tell()


def close_chunk(storage) -> None:
    """Writes the open chunk and hands it to the operating system."""
    storage.close_chunk()
    storage.bio.flush()


def check() -> str | None:
    """None when the installed rosbags is the pinned one; else the warning's text."""
    version = importlib.metadata.version(DISTRIBUTION)
    return None if version == PINNED else f"rosbags {version} is not the pinned {PINNED}: re-check {RECHECK}"


if (_message := check()) is not None:
    warnings.warn(_message, RuntimeWarning, stacklevel=2)
