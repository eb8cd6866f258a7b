"""The QoS profiles of the stack's topics, in one place (the table is in docs/architecture.md).

All reliable and volatile except the plan (transient local, so a controller that starts after the
planner still gets it). The state streams and the command stream are deep: reliable KEEP_LAST
drops what a slow reader has not acknowledged once the depth is used up, and a recorder writing a
bag can fall a few hundred periods behind for a moment.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: What the sim (or the robot's driver) publishes every period: joint, motor, tendon states, contacts, odometry.
STATE = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
#: /clock: deep for recorders.
CLOCK = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: What the sim's drives subscribe to on /biobiped/motor_commands.
COMMAND_IN = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: What the controller publishes on /biobiped/motor_commands: deep like the state streams (a reliable
#: writer resends only what its history still holds, and a recorder that falls 100 commands behind
#: would lose some).
COMMAND_OUT = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
#: What the controller subscribes to on the state topics.
STATE_IN = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: /biobiped/trajectory (the plan): the last one kept for late joiners.
TRAJECTORY = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /diagnostics.
DIAGNOSTICS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: What a recorder or player uses on every topic but the plan.
RECORDING = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)

