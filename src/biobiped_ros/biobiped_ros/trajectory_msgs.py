"""MotorTrajectory (the result object) to and from the biobiped_msgs/MotorTrajectory message."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration

from biobiped_model.trajectory import ARRAYS, MotorTrajectory, TrajectoryError
from biobiped_msgs.msg import MotorTrajectory as MotorTrajectoryMsg
from biobiped_ros.messages import f64


def to_msg(trajectory: MotorTrajectory) -> MotorTrajectoryMsg:
    msg = MotorTrajectoryMsg()
    msg.kind = trajectory.kind
    msg.motor_names = list(trajectory.motor_names)
    msg.joint_names = list(trajectory.joint_names)
    ns = np.round(trajectory.time * 1e9).astype(np.int64)
    msg.time_from_start = [Duration(sec=int(n // 1_000_000_000), nanosec=int(n % 1_000_000_000)) for n in ns]
    for name in ARRAYS[1:]:
        setattr(msg, name, f64(np.asarray(getattr(trajectory, name)).ravel()))
    msg.violations = [str(v) for v in trajectory.violations]
    return msg


def from_msg(msg: MotorTrajectoryMsg) -> MotorTrajectory:
    """Raises TrajectoryError when the arrays do not fit the names and times."""
    n = len(msg.time_from_start)
    time = np.array([d.sec + d.nanosec * 1e-9 for d in msg.time_from_start])
    arrays = {}
    for name in ARRAYS[1:]:
        values = np.asarray(getattr(msg, name), dtype=float)
        if values.size != n * 6:
            raise TrajectoryError(f"trajectory message field {name!r} has {values.size} values, "
                                  f"expected {n} samples x 6")
        arrays[name] = values.reshape(n, 6)
    return MotorTrajectory(kind=msg.kind, time=time, motor_names=tuple(msg.motor_names),
                           joint_names=tuple(msg.joint_names), **arrays)
