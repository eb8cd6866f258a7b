"""Joint reference trajectories q_d(t): from a sinusoid spec, a CSV file, or a recorded bag.

A reference is sampled at increasing times with one column per joint, in the stack's joint order
(``left_hip ... right_ankle``). A bag reference also carries the recorded elastic joint torques
(``/joint_states`` efforts = tau_e,J): the paper's own route, Step 2 straight on the excitation
run, skipping Step 1.
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
from collections.abc import Mapping, Sequence

import numpy as np

from biobiped_model.config import joint_names
from biobiped_planning.errors import PlanningError


class InvalidReferenceError(PlanningError):
    """A reference is malformed; the message says what and where."""


@dataclasses.dataclass(frozen=True)
class JointReference:
    """q(t) for the six joints, optionally with the measured tau_e,J(t)."""

    time: np.ndarray                  # (N,) [s], strictly increasing
    position: np.ndarray              # (N, 6) [rad]
    torque: np.ndarray | None = None  # (N, 6) [N m], tau_e,J where known (bags)
    source: str = ""
    #: The reference's own smooth form where it has one (designed references): ``smooth(t, nu)``
    #: is the nu-th time derivative of q at times t, shape (len(t), 6). None: only the samples.
    smooth: object = dataclasses.field(default=None, compare=False, repr=False)
    #: What Step 1 learnt of the rigid model along the reference, per sample (``contact``,
    #: ``grf``, ``height``: :func:`biobiped_planning.steps.step1_prescribed`); empty otherwise.
    extra: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)
    #: The motion repeats with this period [s] (periodic designed references); None: it does not,
    #: or nobody said. Step 1 then starts the rigid model on its periodic orbit.
    period: float | None = None

    def __post_init__(self) -> None:
        validate(self.time, self.position, self.torque, self.source or "reference")

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    @property
    def sample_period(self) -> float:
        return float(np.median(np.diff(self.time)))

    def until(self, duration: float) -> JointReference:
        """The samples up to ``duration`` [s] after the first."""
        keep = self.time - self.time[0] <= duration + 1e-9
        return JointReference(self.time[keep], self.position[keep],
                              None if self.torque is None else self.torque[keep], self.source, self.smooth,
                              period=self.period)


def validate(time: np.ndarray, position: np.ndarray, torque: np.ndarray | None, where: str) -> None:
    """Checks shape, finiteness and monotonic time; raises :class:`InvalidReferenceError` naming the spot."""
    time = np.asarray(time)
    position = np.asarray(position)
    if time.ndim != 1 or position.shape != (time.size, 6):
        raise InvalidReferenceError(f"{where}: expected {time.size} samples of 6 joints, got positions of shape "
                             f"{position.shape}")
    if time.size < 2:
        raise InvalidReferenceError(f"{where}: needs at least 2 samples, got {time.size}")
    bad_t = ~np.isfinite(time)
    if bad_t.any():
        raise InvalidReferenceError(f"{where}: time is not finite at sample {int(np.flatnonzero(bad_t)[0])}")
    step = np.diff(time)
    if np.any(step <= 0):
        i = int(np.flatnonzero(step <= 0)[0])
        raise InvalidReferenceError(f"{where}: time is not increasing at sample {i + 1} "
                             f"(t = {float(time[i + 1])!r} s after {float(time[i])!r} s)")
    for name, values in (("position", position), ("torque", torque)):
        if values is None:
            continue
        bad = ~np.isfinite(np.asarray(values, float))
        if bad.any():
            k, j = (int(x[0]) for x in np.nonzero(bad))
            raise InvalidReferenceError(f"{where}: {name} of joint {joint_names()[j]} is {float(values[k, j])!r} "
                                 f"at sample {k} (t = {time[k]:.6f} s)")


def keyframes(times: Sequence[float], postures_deg: Sequence[Sequence[float]], period: float,
              periodic: bool = False, repeat: int = 1) -> JointReference:
    """A reference through postures at given times, smoothly interpolated (a cubic spline per joint:
    periodic, so position, velocity and acceleration join at the wrap, or with zero velocity at
    both ends), sampled every ``period`` [s]. Velocities and accelerations come from the spline
    (``JointReference.smooth``), not from the samples.

    Args:
        times: Increasing times [s] of the postures, from 0; periodic: the last is the period and
            its posture must equal the first.
        postures_deg: One posture per time: 3 angles (hip, knee, ankle; both legs alike) or 6 [deg].
        period: Sample period [s].
        periodic: The motion repeats with period ``times[-1]``.
        repeat: How many periods to sample (periodic only).
    """
    from scipy.interpolate import CubicSpline  # noqa: PLC0415

    t = np.asarray(times, float)
    try:
        q = np.radians(np.asarray(postures_deg, float))
    except ValueError:
        raise InvalidReferenceError("keyframes: expected one posture of 3 or 6 angles per time, the same for all") from None
    if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] not in (3, 6):
        raise InvalidReferenceError(f"keyframes: expected one posture of 3 or 6 angles per time ({t.size}), "
                             f"got shape {q.shape}")
    if q.shape[1] == 3:
        q = np.tile(q, (1, 2))
    if t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InvalidReferenceError(f"keyframes: times must start at 0 and increase, got {t.tolist()}")
    if periodic and not np.allclose(q[0], q[-1]):
        raise InvalidReferenceError("keyframes: a periodic reference must end in the posture it starts in")
    if repeat < 1 or (repeat > 1 and not periodic):
        raise InvalidReferenceError(f"keyframes: repeat {repeat} needs a periodic reference and must be >= 1")
    if periodic:
        q[-1] = q[0]
    spline = CubicSpline(t, q, bc_type="periodic" if periodic else "clamped", extrapolate="periodic" if periodic else False)
    total = t[-1] * repeat
    samples = np.arange(int(np.floor(total / period + 1e-9)) + 1) * period
    return from_spline(spline, samples, f"keyframes ({t.size}{', periodic' if periodic else ''})",
                        float(t[-1]) if periodic else None)


KEYFRAME_KEYS = ("times", "postures_deg", "periodic", "repeat")


def from_keyframes_file(path: str | pathlib.Path, period: float) -> JointReference:
    """A keyframe reference from a YAML file::

        keyframes:
          times: [0.0, 0.2, 0.5]            # s, from 0
          postures_deg: [[...], [...], [...]]   # hip, knee, ankle (both legs) or six angles, deg
          periodic: true                     # optional (false)
          repeat: 10                         # optional (1); periodic only
    """
    from biobiped_model.params import read_section  # noqa: PLC0415

    path = pathlib.Path(path)
    spec = read_section(path, "keyframes", KEYFRAME_KEYS, InvalidReferenceError)
    for key in ("times", "postures_deg"):
        if key not in spec:
            raise InvalidReferenceError(f"{path}: keyframes: missing {key!r}")
    try:
        times = np.asarray(spec["times"], float)
        periodic, repeat = bool(spec.get("periodic", False)), int(spec.get("repeat", 1))
    except (TypeError, ValueError) as err:
        raise InvalidReferenceError(f"{path}: keyframes: {err}") from None
    try:
        reference = keyframes(times, spec["postures_deg"], period, periodic, repeat)
    except InvalidReferenceError as err:
        raise InvalidReferenceError(f"{path}: {err}") from None
    return dataclasses.replace(reference, source=f"{path.name}: {reference.source}")


class SplineForm:
    """A reference's smooth form: ``form(t, nu)`` is the nu-th derivative of q at times t, from a
    scipy spline (picklable, so a reference can go to a worker process)."""

    def __init__(self, spline):
        self.spline = spline

    def __call__(self, at, nu=0):
        return self.spline(np.asarray(at, float), nu)


def from_spline(spline, samples: np.ndarray, source: str, period: float | None = None) -> JointReference:
    """The reference sampled from a spline of q(t), which it keeps as its smooth form."""
    smooth = SplineForm(spline)
    return JointReference(samples, smooth(samples), None, source, smooth, period=period)


def periodic_cycle(samples: np.ndarray, dt: float, cycles: int, source: str) -> JointReference:
    """A periodic reference from one cycle's samples every ``dt`` [s] (its last row the first
    again): a periodic cubic spline through them, sampled over ``cycles`` periods."""
    from scipy.interpolate import CubicSpline  # noqa: PLC0415

    per = samples.shape[0] - 1
    spline = CubicSpline(np.arange(per + 1) * dt, samples, bc_type="periodic", extrapolate="periodic")
    return from_spline(spline, np.arange(per * cycles + 1) * dt, source, round(per * dt, 9))


SETTLED_DEG = 2.0   # a cycle within this RMS of the last one (every joint) is the same motion: the
                    # scale of the paper's Table 2 (sigma_q 0.8-3.1 deg between two runs of one hop)


def settled_cycles(reference: JointReference, frequency: float, tolerance_deg: float = SETTLED_DEG) -> int:
    """How many leading whole cycles of a recording are transient: counting back from its last
    cycle, the first cycle whose joint trajectory differs from the last one's by more than
    ``tolerance_deg`` RMS (any joint) ends the settled run; the cycles before it are transient."""
    per = int(round(1.0 / frequency / reference.sample_period))
    whole = (reference.time.size - 1) // per
    if whole < 1:
        raise InvalidReferenceError(f"{reference.source}: holds no whole cycle at {frequency:g} Hz")
    last = reference.position[(whole - 1) * per:whole * per]
    first = whole - 1
    while first > 0:
        cycle = reference.position[(first - 1) * per:first * per]
        if np.degrees(np.sqrt(np.mean((cycle - last) ** 2, axis=0))).max() > tolerance_deg:
            break
        first -= 1
    return first


def mean_cycle(reference: JointReference, frequency: float, cycles: int, skip: int | None = None) -> JointReference:
    """A strictly periodic reference from a recording: its per-cycle joint trajectories averaged
    into one cycle, made periodic (the drift across the cycle taken out as a ramp, then a periodic
    cubic spline through the mean cycle's samples), repeated ``cycles`` times. Positions only (a recording's
    torques belong to its own cycles).

    ``skip``: leading cycles left out; None: the transient ones (:func:`settled_cycles`). Averaging
    a run's transient cycles with its settled ones smears its touch-downs: on the study's open loop
    (settled from its 6th cycle) the rigid model hopped 0.14 m on the mean of cycles 2-10 and the
    robot's 0.248 m on the mean of cycles 6-10 (docs/planning.md)."""
    dt = reference.sample_period
    per = int(round(1.0 / frequency / dt))
    whole = (reference.time.size - 1) // per
    if skip is None:
        skip = settled_cycles(reference, frequency) if whole >= 1 else 0
    if whole - skip < 1:
        raise InvalidReferenceError(f"mean_cycle: {reference.source} holds {whole} whole cycles at {frequency:g} Hz; "
                             f"needs more than the {skip} skipped")
    stack = np.stack([reference.position[c * per:(c + 1) * per] for c in range(skip, whole)])
    mean = stack.mean(axis=0)
    # A run still drifting a little from cycle to cycle ends each cycle where the next does not
    # start: the mean cycle's end, continued one sample, misses its start by the drift. Spread that
    # miss over the cycle as a ramp (an interpolating spline through the step would ring: in
    # flight, where the wrap falls in the study, tens of N m in Step 1's torques).
    miss = (2.0 * mean[-1] - mean[-2]) - mean[0]
    mean = mean - np.arange(per)[:, None] / per * miss
    return periodic_cycle(np.vstack([mean, mean[:1]]), dt, cycles,
                          f"mean of cycles {skip + 1}-{whole} of {reference.source or 'a recording'} ({per * dt:g} s)")


def resample(reference: JointReference, period: float) -> JointReference:
    """The reference at a uniform ``period`` [s] (linear interpolation), from its first sample."""
    t = reference.time[0] + np.arange(int(np.floor(reference.duration / period + 1e-9)) + 1) * period
    pos = np.stack([np.interp(t, reference.time, reference.position[:, j]) for j in range(6)], -1)
    tau = None if reference.torque is None else \
        np.stack([np.interp(t, reference.time, reference.torque[:, j]) for j in range(6)], -1)
    return JointReference(t - t[0], pos, tau, reference.source)


def sinusoid(flex: Sequence[float], ex: Sequence[float], frequency: float, duration: float,
             period: float, start_flexed: bool = True) -> JointReference:
    """q(t) = A sin(w t + phi) + B per joint between two postures (both legs alike) [rad].

    A = (q_ex - q_flex)/2, B = (q_ex + q_flex)/2, w = 2 pi f; phi = -pi/2 starts in q_flex.
    """
    flex, ex = np.asarray(flex, float), np.asarray(ex, float)
    if flex.shape == (3,):
        flex, ex = np.tile(flex, 2), np.tile(ex, 2)
    t = np.arange(int(round(duration / period)) + 1) * period
    phase = -np.pi / 2 if start_flexed else np.pi / 2
    q = (ex - flex) / 2 * np.sin(2 * np.pi * frequency * t + phase)[:, None] + (ex + flex) / 2
    return JointReference(t, q, None, f"sinusoid {frequency:g} Hz")


def from_spec(spec: Mapping, period: float) -> JointReference:
    """A sinusoid from a YAML mapping: ``{flex_deg: [h, k, a], ex_deg: [h, k, a], frequency: Hz,
    duration: s}``."""
    known = {"flex_deg", "ex_deg", "frequency", "duration"}
    unknown = set(spec) - known
    if unknown:
        raise InvalidReferenceError(f"sinusoid spec: unknown key {sorted(unknown)[0]!r}; valid: {', '.join(sorted(known))}")
    missing = known - set(spec)
    if missing:
        raise InvalidReferenceError(f"sinusoid spec: missing key {sorted(missing)[0]!r}")
    try:
        flex = np.radians(np.asarray(spec["flex_deg"], float))
        ex = np.radians(np.asarray(spec["ex_deg"], float))
        frequency, duration = float(spec["frequency"]), float(spec["duration"])
    except (TypeError, ValueError) as err:
        raise InvalidReferenceError(f"sinusoid spec: {err}") from None
    if flex.shape != (3,) or ex.shape != (3,):
        raise InvalidReferenceError("sinusoid spec: flex_deg and ex_deg need 3 angles (hip, knee, ankle)")
    if not (frequency > 0 and duration > 0):
        raise InvalidReferenceError(f"sinusoid spec: frequency and duration must be positive, got {frequency}, {duration}")
    return sinusoid(flex, ex, frequency, duration, period)


def from_csv(path: str | pathlib.Path) -> JointReference:
    """CSV with a header ``t`` plus one column per joint (any order, names as ``joint_names()``),
    angles in rad; ``*_deg`` column names are read as degrees."""
    path = pathlib.Path(path)
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise InvalidReferenceError(f"{path}: {err.strerror}") from None
    if len(rows) < 2:
        raise InvalidReferenceError(f"{path}: needs a header and at least one row")
    header = [h.strip() for h in rows[0]]
    if not header:
        raise InvalidReferenceError(f"{path}: line 1 is empty; expected the header (t, then one column per joint)")
    if header[0] != "t":
        raise InvalidReferenceError(f"{path}: the first column must be 't' (time in s), got {header[0]!r}")
    columns = {}
    for k, name in enumerate(header[1:], start=1):
        base, deg = (name[:-4], True) if name.endswith("_deg") else (name, False)
        if base not in joint_names():
            raise InvalidReferenceError(f"{path}: unknown joint column {name!r}; valid: {', '.join(joint_names())}")
        columns[base] = (k, deg)
    missing = [j for j in joint_names() if j not in columns]
    if missing:
        raise InvalidReferenceError(f"{path}: missing joint column(s) {', '.join(missing)}")
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InvalidReferenceError(f"{path}: line {r + 2} has {len(row)} values, the header {len(header)}")
        for c, value in enumerate(row):
            try:
                data[r, c] = float(value)
            except ValueError:
                raise InvalidReferenceError(f"{path}: line {r + 2}, column {header[c]!r}: {value!r} is not a number") from None
    q = np.stack([data[:, columns[j][0]] * (np.pi / 180 if columns[j][1] else 1.0) for j in joint_names()], -1)
    return JointReference(data[:, 0], q, None, str(path))


def from_bag(path: str | pathlib.Path, topic: str = "/joint_states") -> JointReference:
    """q and tau_e,J from a bag's ``/joint_states`` (positions and efforts), by joint name, read by
    the data layer's reader (:func:`biobiped_data.bags.read_messages`: a killed recorder's bag is
    repaired on reading)."""
    from biobiped_data.bags import BagError, read_messages  # noqa: PLC0415

    path = pathlib.Path(path)
    times, positions, efforts = [], [], []
    try:
        for _, _, msg in read_messages(path, [topic]):
            names = list(msg.name)
            try:
                order = [names.index(j) for j in joint_names()]
            except ValueError:
                raise InvalidReferenceError(f"{path}: {topic} lacks joint(s) "
                                            f"{', '.join(j for j in joint_names() if j not in names)}") from None
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if times and stamp == times[-1]:
                continue    # a republished state
            times.append(stamp)
            positions.append(np.asarray(msg.position)[order])
            efforts.append(np.asarray(msg.effort)[order] if len(msg.effort) == len(names) else np.full(6, np.nan))
    except BagError as err:
        raise InvalidReferenceError(str(err)) from None
    if not times:
        raise InvalidReferenceError(f"{path}: {topic} has no messages")
    return JointReference(np.asarray(times), np.asarray(positions), np.asarray(efforts), str(path))
