"""``ros2 run biobiped_planning planning_node``: plans offline and publishes the motor trajectory.

At start-up it makes the plan of ``reference.source`` and publishes it on ``/biobiped/trajectory``
(biobiped_msgs/MotorTrajectory, reliable, transient local, depth 1: a controller that starts later
still gets it). ``~/replan`` (biobiped_msgs/Replan) plans again from another source and/or with
``KEY=VALUE`` overrides and republishes; a failed replan keeps the last plan and says why.

Sources (``reference.source``): :mod:`biobiped_planning.sources` (recorded runs, designed
references, the excitation, a saved plan); Step 1 by ``planning.step1.method``.
``reference.output`` (optional) saves the plan there.
"""

from __future__ import annotations

import dataclasses
import sys
import time
import typing

from rclpy.node import Node

from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.params import param
from biobiped_model.trajectory import MotorTrajectory
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_msgs.srv import Replan
from biobiped_planning.config import PlanningConfig
from biobiped_planning.sources import SOURCES, make_plan
from biobiped_ros import qos
from biobiped_ros.executor import end_process, run_node
from biobiped_ros.ros_params import declare_config
from biobiped_ros.trajectory_msgs import to_msg


@dataclasses.dataclass(frozen=True)
class ReferenceSettings:
    source: str = param("excitation", choices=SOURCES)
    path: str = param("", doc="file for the csv, keyframes, bag, positions, mean_cycle and file sources")
    output: str = param("", doc="save the plan here (.npz); empty: do not save")


class PlanningNode(Node):
    def __init__(self, **kwargs):
        super().__init__("planning_node", **kwargs)
        self.reference: ReferenceSettings = declare_config(self, ReferenceSettings, prefix="reference.")
        self.planning: PlanningConfig = declare_config(self, PlanningConfig, prefix="planning.")
        self.plant_config: PlantConfig = declare_config(self, PlantConfig)
        self.publisher = self.create_publisher(MotorTrajectoryMsg, "/biobiped/trajectory", qos.TRAJECTORY)
        self.create_service(Replan, "~/replan", self.on_replan)
        self.trajectory: MotorTrajectory | None = None
        self.replan(self.reference.source, self.reference.path, self.plant_config, self.planning)

    def replan(self, source: str, path: str, plant_config: PlantConfig, planning: PlanningConfig) -> str:
        start = time.perf_counter()
        trajectory = make_plan(source, path, plant_config, planning)
        elapsed = time.perf_counter() - start
        self.trajectory = trajectory
        if self.reference.output:
            trajectory.save(self.reference.output)
        self.publisher.publish(to_msg(trajectory))
        summary = (f"planned {trajectory.kind} from {source}{' ' + path if path else ''}: {trajectory.time.size} "
                   f"samples, {trajectory.duration:.3f} s, in {elapsed:.2f} s; {len(trajectory.violations)} violation span(s)")
        self.get_logger().info(summary)
        for violation in trajectory.violations[:20]:
            self.get_logger().warning(f"clamped: {violation}")
        return summary

    def on_replan(self, request: Replan.Request, response: Replan.Response):
        source = request.source or self.reference.source
        path = request.path or (self.reference.path if not request.source else "")
        try:
            plant_overrides = [s for s in request.set if not s.startswith("planning.")]
            planning_overrides = [s[len("planning."):] for s in request.set if s.startswith("planning.")]
            plant_config = params.override(self.plant_config, plant_overrides, "replan:")
            planning = params.override(self.planning, planning_overrides, "replan planning:")
            response.message = self.replan(source, path, plant_config, planning)
            response.success = True
            response.samples = self.trajectory.time.size
        except ValueError as err:   # ConfigError, InvalidReferenceError, PlanningError, TrajectoryError, ...
            response.success = False
            response.message = f"replan failed, the last plan stays published: {err}"
            self.get_logger().error(response.message)
        return response


def main(args=None) -> typing.NoReturn:
    """The executable: runs the node, then ends the process (biobiped_ros.executor.end_process)."""
    end_process(run_node(PlanningNode, "planning_node", args))


if __name__ == "__main__":
    sys.exit(main())
