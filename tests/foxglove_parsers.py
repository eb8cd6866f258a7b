"""Runs tests/foxglove/check_bag.mjs: a bag read with Foxglove's own parsers (@mcap/core,
@foxglove/rosmsg, @foxglove/rosmsg2-serialization; pinned in tests/foxglove/package-lock.json and
installed by scripts/bootstrap.sh with the machine's Node.js)."""

from __future__ import annotations

import json
import pathlib
import shutil
import subprocess

import numpy as np

HERE = pathlib.Path(__file__).parent / "foxglove"


def _node(*args: str) -> str:
    node = shutil.which("node")
    assert node is not None, "no node on PATH: Foxglove's parsers need Node.js >= 18 (scripts/bootstrap.sh installs the rest)"
    assert (HERE / "node_modules" / "@mcap" / "core").is_dir(), "tests/foxglove/node_modules missing: run scripts/bootstrap.sh"
    done = subprocess.run([node, str(HERE / "check_bag.mjs"), *args], cwd=HERE, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def read_with_foxglove(bag: pathlib.Path) -> dict:
    """The channels and scene check_bag.mjs reports for a bag folder's .mcap (or an .mcap file)."""
    files = [bag] if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))
    assert len(files) == 1, files
    return json.loads(_node(str(files[0])))


def foxglove_scene_schema() -> str:
    """Foxglove's own ROS 2 schema of foxglove_msgs/msg/SceneUpdate (@foxglove/schemas)."""
    return _node("--schema")


def check_scene_bag(bag, periods: int) -> dict:
    """What every bag with a scene must show in Foxglove's parsers; returns their report."""
    from biobiped_data.bags import read_messages

    report = read_with_foxglove(bag)
    channels = report["channels"]
    for topic, c in channels.items():
        assert c["error"] is None, (topic, c["error"])
        assert c["schemaEncoding"] == "ros2msg" and c["messageEncoding"] == "cdr", (topic, c)
        assert c["decoded"] == c["count"], (topic, c)
    scene = channels["/biobiped/scene"]
    assert scene["schemaName"] == "foxglove_msgs/msg/SceneUpdate" and scene["sceneSchemaMatches"] is True
    frames = report["scene"]
    assert abs(len(frames) - periods / 33) <= 2, len(frames)         # 30 Hz of sim time (every 33 periods)
    assert all(f["frameId"] == "world" and f["cubes"] == 1 and f["lines"] == 10 for f in frames)
    assert all(f["stamp"] == f["logTime"] for f in frames)
    # the trunk drawn where the run's odometry had the hip at that instant
    heights = {ns: m.pose.pose.position.z for _, ns, m in read_messages(bag, ["/biobiped/base_odometry"])}
    z = np.array([f["trunkZ"] for f in frames])
    np.testing.assert_allclose(z, [heights[f["stamp"]] for f in frames], atol=1e-9)
    return report
