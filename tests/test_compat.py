"""The compat modules that fence rclpy's and rosbags' internals: quiet on the pinned versions,
and on any other version a warning that names what to re-check."""

from __future__ import annotations

import importlib
import pathlib

import pytest


@pytest.mark.parametrize("module", ["biobiped_ros.rclpy_compat", "biobiped_data.rosbags_compat"])
def test_the_pinned_version_is_installed_and_another_says_what_to_recheck(module, monkeypatch):
    compat = importlib.import_module(module)
    requirements = (pathlib.Path(__file__).resolve().parents[1] / "requirements.in").read_text().splitlines()
    pinned = [line for line in requirements if line.startswith((compat.DISTRIBUTION + "==", compat.DISTRIBUTION + "["))]
    assert pinned and compat.PINNED in pinned[0], "PINNED is requirements.in's pin"
    assert compat.check() is None
    monkeypatch.setattr(compat.importlib.metadata, "version", lambda name: "99.0.0")
    message = compat.check()
    assert message is not None and "99.0.0" in message and compat.PINNED in message and "re-check" in message
    with pytest.warns(RuntimeWarning, match="re-check"):
        importlib.reload(compat)


def test_the_chunk_helpers_read_and_close_rosbags_open_chunk(tmp_path):
    from biobiped_data import rosbags_compat
    from biobiped_data.bag_writer import BagWriter

    writer = BagWriter(tmp_path / "bag", {"/clock": "rosgraph_msgs/msg/Clock"})
    writer.write("/clock", 1, bytes(12))
    storage = writer.writer.storage
    if rosbags_compat.open_chunk_bytes(storage) == 0:       # the writer's own policy may have closed it
        writer.write("/clock", 2, bytes(12))
    assert rosbags_compat.open_chunk_bytes(storage) > 0
    rosbags_compat.close_chunk(storage)
    assert rosbags_compat.open_chunk_bytes(storage) == 0
    writer.close()
