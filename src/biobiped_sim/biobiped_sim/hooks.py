"""What the simulator takes from the packages above it, found by entry point, so that it imports
none of them.

``biobiped_sim.scene`` (entry point group): a class built from the plant's ``MjModel`` whose
``from_readout(data, truth, layout, structures, stamp_ns)`` gives the robot as one serialized scene
message for the sim's bag (``/biobiped/scene``). ``biobiped_viz`` installs ``foxglove``
(:class:`biobiped_viz.scene.RobotScene`, Foxglove's SceneUpdate); without it the sim records no
scenes and says so.
"""

from __future__ import annotations

from importlib.metadata import entry_points

SCENE_GROUP = "biobiped_sim.scene"
SCENE_RATE = 30.0                  # Hz of sim time: the scenes a bag carries (a video's frame rate)


def scene_periods(rate: float, control_period: float) -> int:
    """Control periods between two scenes at ``rate`` [Hz of sim time] (at least 1)."""
    return max(1, int(round(1.0 / (rate * control_period))))


def scene_source(model, name: str = "foxglove"):
    """The installed scene class ``name`` built on ``model``, or None when none is installed."""
    found = entry_points(group=SCENE_GROUP, name=name)
    if not found:
        return None
    return next(iter(found)).load()(model)
