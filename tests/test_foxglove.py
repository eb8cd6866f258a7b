"""The bags in Foxglove: read by Foxglove's own MCAP and ROS 2 parsers (tests/foxglove_parsers.py),
every channel decodes and the robot's scene (/biobiped/scene, foxglove_msgs/msg/SceneUpdate) is
there at 30 Hz of sim time, in Foxglove's own schema, drawing the robot where the run had it."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove_parsers import check_scene_bag, foxglove_scene_schema

PERIODS = 500


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    from biobiped_bringup.configs import controller_config
    from biobiped_bringup.pipeline import run_in_process
    from biobiped_model.config import load_plant_config
    from biobiped_planning.excitation import excitation

    config = load_plant_config()
    bag = tmp_path_factory.mktemp("foxglove") / "bag"
    run_in_process(config, excitation(config, 2.0, 1), controller_config(None, "pd", []), PERIODS, bag, "scene")
    return bag


def test_the_scene_schema_is_foxglove_s_own_generated_text():
    from biobiped_viz.foxglove_msgs import DEFINITION

    assert foxglove_scene_schema() == DEFINITION


def test_an_in_process_bag_opens_in_foxglove_s_parsers_with_the_scene(short_bag):
    report = check_scene_bag(short_bag, PERIODS)
    frames = report["scene"]
    z = np.array([f["trunkZ"] for f in frames])
    assert np.ptp(z) > 0.02, "the robot moves in the scene"
    colors = {tuple(c) for f in frames for c in f["lineColors"][:2]}
    assert (1.0, 0.15, 0.15) in colors, "a foot in contact is drawn red"


@pytest.mark.process
def test_play_replays_a_bag_with_a_scene_and_says_what_it_cannot_publish(short_bag):
    """The scene's type has no ROS package here: ``biobiped play`` replays the rest and names it;
    asked for it alone, it refuses clearly."""
    import subprocess
    import sys

    def play(*extra: str):
        return subprocess.run([sys.executable, "-m", "biobiped_bringup.cli", "play", str(short_bag), "--rate", "20", *extra],
                              capture_output=True, text=True, timeout=120)

    out = play()
    assert out.returncode == 0, out.stderr
    assert "not played (no ROS message package installed for the type): /biobiped/scene (foxglove_msgs/msg/SceneUpdate)" \
        in out.stdout
    played = int(out.stdout.split("played ")[-1].split()[0])
    from biobiped_data.bags import bag_info

    info = bag_info(short_bag)
    assert played == sum(t.count for t in info.topics if t.topic != "/biobiped/scene")
    out = play("--topics", "/biobiped/scene")
    assert out.returncode == 2 and "no ROS message package installed for /biobiped/scene" in out.stderr


def test_the_foxglove_layout_shows_fields_the_bags_carry(short_bag):
    """config/foxglove/biobiped_layout.json: every panel placed once; each plotted message path
    resolves to a number in a real bag's message, its index to the joint or motor its label names;
    the 3-D panel shows the scene, the diagnostics panel /diagnostics."""
    import json
    import pathlib
    import re

    from biobiped_data.bags import read_messages
    from biobiped_data.topics import SCENE_TOPIC, TOPICS

    doc = json.loads((pathlib.Path(__file__).parents[1] / "config" / "foxglove" / "biobiped_layout.json").read_text())

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    placed = leaves(doc["layout"])
    assert sorted(placed) == sorted(doc["configById"]) and len(set(placed)) == len(placed)
    first = {}
    for panel, cfg in doc["configById"].items():
        kind = panel.split("!")[0]
        if kind == "3D":
            assert cfg["topics"] == {SCENE_TOPIC: {"visible": True}} and cfg["followTf"] == "world"
        elif kind == "DiagnosticSummary":
            assert cfg["topicToRender"] == "/diagnostics" and "/diagnostics" in TOPICS
        else:
            assert kind == "Plot" and cfg["paths"], panel
            for path in cfg["paths"]:
                topic = max((t for t in TOPICS if path["value"].startswith(t + ".")), key=len)
                if topic not in first:
                    first[topic] = next(m for _, _, m in read_messages(short_bag, [topic]))
                value, names = first[topic], None
                for part in re.findall(r"\.(\w+)(?:\[(\d+)\])?", path["value"][len(topic):]):
                    field, index = part
                    names = getattr(value, "name", names)
                    value = getattr(value, field)
                    if index:
                        value = value[int(index)]
                        label = path["label"].split()[0]
                        assert names[int(index)].startswith(label), (path, list(names))
                assert isinstance(value, float), (path, value)
                assert path["timestampMethod"] == "headerStamp"      # sim time, live and from a bag
