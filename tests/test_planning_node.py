"""planning_node in-process: transient-local publication, replanning, errors."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

from biobiped_model.params import ConfigError
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_msgs.srv import Replan
from biobiped_planning.config import PlanningConfig
from biobiped_planning.excitation import excitation
from biobiped_planning.planning_node import PlanningNode
from biobiped_ros import qos
from biobiped_ros.trajectory_msgs import from_msg


def test_publishes_the_plan_for_late_subscribers_and_replans(ros, config, tmp_path):
    output = tmp_path / "plan.npz"
    node = ros.add(PlanningNode(context=ros.context, parameter_overrides=[
        Parameter("planning.excitation.cycles", value=1), Parameter("reference.output", value=str(output))]))
    listener = ros.node("late_listener")        # created after the plan was published
    got = []
    listener.create_subscription(MotorTrajectoryMsg, "/biobiped/trajectory", got.append, qos.TRAJECTORY)
    ros.spin_until(lambda: got, what="the transient-local trajectory")
    received = from_msg(got[0])
    # the node's default phase (PlanningConfig, the file's planning_node section says the same)
    expected = excitation(config, 2.0, 1, PlanningConfig().excitation.phase)
    assert received.kind == "excitation"
    np.testing.assert_array_equal(received.position, expected.position)
    np.testing.assert_allclose(received.time, expected.time, atol=1e-9)
    assert output.is_file()

    client = listener.create_client(Replan, "/planning_node/replan")
    ros.spin_until(client.service_is_ready, what="the replan service")
    future = client.call_async(Replan.Request(source="sinusoid", set=["planning.excitation.cycles=1"]))
    ros.spin_until(future.done, timeout=60, what="the replan")
    assert future.result().success, future.result().message
    ros.spin_until(lambda: len(got) == 2, what="the new plan")
    replanned = from_msg(got[1])
    assert replanned.kind == "model_based" and replanned.time.size == 501
    assert np.any(replanned.feedforward_voltage != 0.0)

    # a designed reference through Step 1 of either method
    keyframes = tmp_path / "keyframes.yaml"
    keyframes.write_text("keyframes:\n  times: [0.0, 0.15, 0.3]\n"
                         "  postures_deg: [[26, -63, 13], [20, -45, 0], [26, -63, 13]]\n")
    for method, count in (("prescribed", 3), ("pd", 4)):
        future = client.call_async(Replan.Request(source="keyframes", path=str(keyframes),
                                                  set=[f"planning.step1.method={method}"]))
        ros.spin_until(future.done, timeout=60, what=f"the keyframe replan ({method})")
        assert future.result().success, future.result().message
        ros.spin_until(lambda c=count: len(got) == c, what="the keyframe plan")
        assert from_msg(got[-1]).time.size == 301

    future = client.call_async(Replan.Request(source="csv", path=str(tmp_path / "missing.csv")))
    ros.spin_until(future.done, what="the failing replan")
    assert not future.result().success
    assert "missing.csv" in future.result().message and "the last plan stays published" in future.result().message
    assert node.trajectory.kind == "model_based"

    future = client.call_async(Replan.Request(set=["planning.filtering.order=99"]))
    ros.spin_until(future.done, what="the refused override")
    assert not future.result().success and "filtering.order: 99 is out of range" in future.result().message


@pytest.mark.parametrize("name, value, pattern", [
    ("reference.source", "video", r"reference\.source: 'video' is not valid"),
    ("planning.filtering.input_cutoff", -1.0, r"input_cutoff: -1\.0 is out of range"),
    ("reference.source", "csv", r"needs reference\.path"),
])
def test_bad_parameters_fail_start_up(ros, name, value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        PlanningNode(context=ros.context, parameter_overrides=[Parameter(name, value=value)])
