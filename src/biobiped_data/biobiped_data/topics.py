"""The stack's topic table, once: each topic's name, type, and the QoS a recorder or player uses
on it (docs/architecture.md, "Topics"; the nodes' own profiles are :mod:`biobiped_ros.qos`).
:data:`TOPICS` is what ``biobiped record`` records by default and what the study's bags hold."""

from __future__ import annotations

from rclpy.qos import QoSProfile

from biobiped_ros import qos

#: The stack's topics (docs/architecture.md, "Topics") and their types: what ``biobiped record`` records by default.
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/biobiped/motor_states": "biobiped_msgs/msg/MotorStates",
    "/biobiped/motor_commands": "biobiped_msgs/msg/MotorCommands",
    "/biobiped/tendon_states": "biobiped_msgs/msg/TendonStates",
    "/biobiped/contacts": "biobiped_msgs/msg/FootContacts",
    "/biobiped/trajectory": "biobiped_msgs/msg/MotorTrajectory",
    "/biobiped/base_odometry": "nav_msgs/msg/Odometry",
    "/biobiped/ground_truth/joint_states": "sensor_msgs/msg/JointState",
    "/biobiped/ground_truth/motor_states": "biobiped_msgs/msg/MotorStates",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
#: The robot's 3-D scene (biobiped_viz.scene): written into the bags the sim and the in-process study
#: write, served by the live view; not a ROS topic (no ROS package for its type is installed).
SCENE_TOPIC = "/biobiped/scene"
SCENE_TOPICS = {SCENE_TOPIC: "foxglove_msgs/msg/SceneUpdate"}
TRANSIENT_LOCAL = {"/biobiped/trajectory"}
#: The topics the sim publishes once every control period, stamped with the period's time: a
#: recorder counts the messages missing in their stamps' gaps. Not the commands (a state the
#: controller did not answer is no gap of the recorder's), /diagnostics (several nodes, each on its
#: own clock) nor the plan.
PERIODIC = frozenset(TOPICS) - {"/biobiped/motor_commands", "/diagnostics", "/biobiped/trajectory"}


def qos_for(topic: str) -> QoSProfile:
    """The subscription/publication QoS a recorder or player uses on a stack topic: reliable and
    deep; transient local for the plan."""
    return qos.TRAJECTORY if topic in TRANSIENT_LOCAL else qos.RECORDING
