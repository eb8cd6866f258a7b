"""A run's samples (:class:`Run`) and how they are read from its bag (:func:`load_run`)."""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from biobiped_data.bags import BagError, read_messages, read_raw
from biobiped_data.columns import columns
from biobiped_model.config import joint_names, motor_names


@dataclasses.dataclass(frozen=True)
class Run:
    """One run's samples, aligned on the stamps every stream has."""

    stamps: np.ndarray          # (N,) [ns]
    q: np.ndarray               # (N, 6) [rad]
    q_dot: np.ndarray           # (N, 6) [rad/s]
    effort: np.ndarray          # (N, 6) tau_e,J: what the elastic structures apply to the joints [N m]
    theta: np.ndarray           # (N, 6) [rad]
    theta_dot: np.ndarray       # (N, 6) [rad/s]
    voltage: np.ndarray         # (N, 6) [V]
    current: np.ndarray         # (N, 6) [A]
    energy: np.ndarray          # (N, 6) electrical energy counters [J]
    in_contact: np.ndarray      # (N, 2) bool: left, right foot
    grf: np.ndarray             # (N, 2) vertical force per foot [N]
    height: np.ndarray          # (N,) hip height [m]
    tendon_names: tuple[str, ...]
    tendon_force: np.ndarray    # (N, S) [N] (b-SEA: N m)
    slack: np.ndarray           # (N, S) bool
    feedforward: np.ndarray     # (N, 6) commanded u_ff [V] (0 where no impedance command)
    measured_q: np.ndarray      # (N, 6) what the joint encoders delivered (/joint_states) [rad]
    measured_effort: np.ndarray  # (N, 6) the driver's tau_e,J estimate from measured angles (/joint_states) [N m]
    measured_theta: np.ndarray  # (N, 6) what the motor encoders delivered (/biobiped/motor_states) [rad]
    measured_theta_dot: np.ndarray  # (N, 6) its speed (/biobiped/motor_states) [rad/s]
    measured_current: np.ndarray  # (N, 6) the current the drives reported (/biobiped/motor_states) [A]
    source: str = "ground_truth"  # where q, theta, voltage, current, energy came from: "ground_truth" or "measured"

    @property
    def time(self) -> np.ndarray:
        return (self.stamps - self.stamps[0]) * 1e-9

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.time)))


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


TRUTH_TOPICS = ("/biobiped/ground_truth/joint_states", "/biobiped/ground_truth/motor_states")
OPTIONAL = (*TRUTH_TOPICS, "/biobiped/motor_commands")   # a robot's bag has no ground truth; a bag may have no commands
STREAMS = ("/joint_states", "/biobiped/motor_states", "/biobiped/contacts", "/biobiped/base_odometry",
           "/biobiped/tendon_states", "/biobiped/motor_commands", *TRUTH_TOPICS)


def load_run(bag: str | pathlib.Path, duration: float | None = None) -> Run:
    """The aligned samples of a bag, as :func:`load_run_messages`: read as columns
    (:mod:`biobiped_data.columns`) where every stream has one layout, else message by message."""
    types: dict = {}
    raw: dict[str, list[bytes]] = {t: [] for t in STREAMS}
    kinds: dict[str, str] = {}
    for topic, kind, _, data in read_raw(bag, list(STREAMS), types, optional=OPTIONAL):
        raw[topic].append(data)
        kinds[topic] = kind
    tables = {t: columns(raw[t], kinds[t], types) if raw[t] else None for t in STREAMS}
    # a stream with messages that do not share one layout, or a state stream without messages (the
    # message-by-message reader says what is missing): message by message
    states = [t for t in STREAMS if t not in TRUTH_TOPICS and t != "/biobiped/motor_commands"]
    if any(raw[t] and tables[t] is None for t in STREAMS) or not all(raw[t] for t in states):
        return load_run_messages(bag, duration)
    return _from_columns(bag, tables, all(tables[t] is not None for t in TRUTH_TOPICS), duration)


def _from_columns(bag, tables: dict, ground_truth: bool, duration: float | None) -> Run:
    joint_topic, motor_topic = TRUTH_TOPICS if ground_truth else ("/joint_states", "/biobiped/motor_states")
    first = {}                       # topic -> (sorted unique stamps, the first message of each)
    for topic, table in tables.items():
        if table is not None:
            first[topic] = np.unique(table.stamps(), return_index=True)
    common = first["/joint_states"][0]
    for topic in ("/biobiped/motor_states", "/biobiped/contacts", "/biobiped/base_odometry", "/biobiped/tendon_states",
                  joint_topic, motor_topic):
        common = np.intersect1d(common, first[topic][0], assume_unique=True)
    if common.size < 2:
        raise BagError(f"{bag}: fewer than 2 control periods have every state stream")
    stamps = common.astype(np.int64)
    if duration is not None:
        stamps = stamps[stamps - stamps[0] <= int(round(duration * 1e9))]
    joints, motors = list(joint_names()), list(motor_names())

    def rows(topic):                 # each stamp's first message
        unique, index = first[topic]
        return index[np.searchsorted(unique, stamps)]

    def ordered(topic, field, names):
        table = tables[topic]
        index = {n: i for i, n in enumerate(table.constants[("name",)])}
        return table.values[(field,)][rows(topic)][:, [index[n] for n in names]].astype(float)

    ff = np.zeros((stamps.size, 6))
    commands = tables["/biobiped/motor_commands"]
    if commands is not None:
        unique, index = first["/biobiped/motor_commands"]
        at = np.searchsorted(unique, stamps)
        has = (at < unique.size) & (unique[np.minimum(at, unique.size - 1)] == stamps)
        order = {n: i for i, n in enumerate(commands.constants[("name",)])}
        columns_ = [order[n] for n in motors]
        picked = index[at[has]]
        mode = commands.values[("mode",)][picked][:, columns_]
        ff[has] = np.where(mode == 1, commands.values[("feedforward_voltage",)][picked][:, columns_], 0.0)
    contacts, tendons = tables["/biobiped/contacts"], tables["/biobiped/tendon_states"]
    n_feet = contacts.values[("in_contact",)].shape[1]
    return Run(
        stamps=stamps,
        q=ordered(joint_topic, "position", joints),
        q_dot=ordered(joint_topic, "velocity", joints),
        effort=ordered(joint_topic, "effort", joints),
        theta=ordered(motor_topic, "position", motors),
        theta_dot=ordered(motor_topic, "velocity", motors),
        voltage=ordered(motor_topic, "voltage", motors),
        current=ordered(motor_topic, "current", motors),
        energy=ordered(motor_topic, "energy", motors),
        in_contact=contacts.values[("in_contact",)][rows("/biobiped/contacts")].astype(bool),
        grf=np.stack([contacts.values[("force", i, "z")] for i in range(n_feet)], axis=1)[rows("/biobiped/contacts")]
        if n_feet else np.zeros((stamps.size, 0)),
        height=tables["/biobiped/base_odometry"].values[("pose", "pose", "position", "z")][
            rows("/biobiped/base_odometry")].astype(float),
        tendon_names=tuple(tendons.constants[("name",)]),
        tendon_force=tendons.values[("force",)][rows("/biobiped/tendon_states")].astype(float),
        slack=tendons.values[("slack",)][rows("/biobiped/tendon_states")].astype(bool),
        feedforward=ff,
        measured_q=ordered("/joint_states", "position", joints),
        measured_effort=ordered("/joint_states", "effort", joints),
        measured_theta=ordered("/biobiped/motor_states", "position", motors),
        measured_theta_dot=ordered("/biobiped/motor_states", "velocity", motors),
        measured_current=ordered("/biobiped/motor_states", "current", motors),
        source="ground_truth" if ground_truth else "measured",
    )


def load_run_messages(bag: str | pathlib.Path, duration: float | None = None) -> Run:
    """The aligned samples of a bag, up to ``duration`` [s] after the first (the run's planned
    length: a controller stopped a period late must not change the metrics). The robot's state
    comes from the ground-truth topics where the bag has them (a simulated run), else from what the
    sensors published (a robot's bag); ``Run.source`` says which. ``measured_q`` and
    ``measured_effort`` are always /joint_states, ``measured_theta`` and ``measured_theta_dot``
    /biobiped/motor_states. Raises BagError when streams are missing."""
    streams: dict[str, dict] = {t: {} for t in STREAMS}
    for topic, _, msg in read_messages(bag, list(STREAMS), optional=OPTIONAL):
        streams[topic].setdefault(_stamp(msg), msg)
    ground_truth = all(streams[t] for t in TRUTH_TOPICS)
    joint_topic, motor_topic = TRUTH_TOPICS if ground_truth else ("/joint_states", "/biobiped/motor_states")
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
    measured_motors = [streams["/biobiped/motor_states"][s] for s in stamps]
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
        measured_theta=np.array([ordered(m, motors, "position") for m in measured_motors]),
        measured_theta_dot=np.array([ordered(m, motors, "velocity") for m in measured_motors]),
        measured_current=np.array([ordered(m, motors, "current") for m in measured_motors]),
        source="ground_truth" if ground_truth else "measured",
    )
