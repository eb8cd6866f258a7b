"""A run's samples (:class:`biobiped_bringup.metrics.Run`) read from its bag."""

from __future__ import annotations

import pathlib

import numpy as np

from biobiped_bringup.bags import BagError, read_messages
from biobiped_bringup.metrics import Run
from biobiped_model.config import joint_names, motor_names


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def load_run(bag: str | pathlib.Path, duration: float | None = None) -> Run:
    """The aligned samples of a bag, up to ``duration`` [s] after the first (the run's planned
    length: a controller stopped a period late must not change the metrics). The robot's state
    comes from the ground-truth topics where the bag has them (a simulated run), else from what the
    sensors published (a robot's bag); ``Run.source`` says which. ``measured_q`` and
    ``measured_effort`` are always /joint_states. Raises BagError when streams are missing."""
    truth_topics = ("/biobiped/ground_truth/joint_states", "/biobiped/ground_truth/motor_states")
    streams = {"/joint_states": {}, "/biobiped/motor_states": {}, "/biobiped/contacts": {},
               "/biobiped/base_odometry": {}, "/biobiped/tendon_states": {}, "/biobiped/motor_commands": {},
               **{t: {} for t in truth_topics}}
    for topic, _, msg in read_messages(bag, list(streams)):
        streams[topic].setdefault(_stamp(msg), msg)
    ground_truth = all(streams[t] for t in truth_topics)
    joint_topic, motor_topic = truth_topics if ground_truth else ("/joint_states", "/biobiped/motor_states")
    common = set(streams["/joint_states"])
    for topic in ("/biobiped/motor_states", "/biobiped/contacts", "/biobiped/base_odometry", "/biobiped/tendon_states",
                  joint_topic, motor_topic):
        common &= set(streams[topic])
    if len(common) < 2:
        raise BagError(f"{bag}: fewer than 2 control periods have every state stream")
    stamps = np.array(sorted(common), dtype=np.int64)
    if duration is not None:
        stamps = stamps[stamps - stamps[0] <= int(round(duration * 1e9))]
    joints, motors = list(joint_names()), list(motor_names())

    def ordered(msg, names, field):
        index = {n: i for i, n in enumerate(msg.name)}
        values = np.asarray(getattr(msg, field), float)
        return values[[index[n] for n in names]]

    measured = [streams["/joint_states"][s] for s in stamps]
    js = [streams[joint_topic][s] for s in stamps]
    ms = [streams[motor_topic][s] for s in stamps]
    cs = [streams["/biobiped/contacts"][s] for s in stamps]
    od = [streams["/biobiped/base_odometry"][s] for s in stamps]
    ts = [streams["/biobiped/tendon_states"][s] for s in stamps]
    cmd = streams["/biobiped/motor_commands"]
    ff = np.zeros((stamps.size, 6))
    for k, s in enumerate(stamps):
        if s in cmd:
            c = cmd[s]
            impedance = np.asarray(c.mode) == 1
            ff[k] = np.where(impedance, ordered(c, motors, "feedforward_voltage"), 0.0)
    tendon_names = tuple(ts[0].name)
    return Run(
        stamps=stamps,
        q=np.array([ordered(m, joints, "position") for m in js]),
        q_dot=np.array([ordered(m, joints, "velocity") for m in js]),
        effort=np.array([ordered(m, joints, "effort") for m in js]),
        theta=np.array([ordered(m, motors, "position") for m in ms]),
        theta_dot=np.array([ordered(m, motors, "velocity") for m in ms]),
        voltage=np.array([ordered(m, motors, "voltage") for m in ms]),
        current=np.array([ordered(m, motors, "current") for m in ms]),
        energy=np.array([ordered(m, motors, "energy") for m in ms]),
        in_contact=np.array([list(m.in_contact) for m in cs], dtype=bool),
        grf=np.array([[f.z for f in m.force] for m in cs]),
        height=np.array([m.pose.pose.position.z for m in od]),
        tendon_names=tendon_names,
        tendon_force=np.array([np.asarray(m.force, float) for m in ts]),
        slack=np.array([np.asarray(m.slack, bool) for m in ts]),
        feedforward=ff,
        measured_q=np.array([ordered(m, joints, "position") for m in measured]),
        measured_effort=np.array([ordered(m, joints, "effort") for m in measured]),
        source="ground_truth" if ground_truth else "measured",
    )
