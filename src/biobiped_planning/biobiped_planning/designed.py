"""Designed motions the robot can do: references consistent with its contacts.

The trunk runs on its vertical rail, so a foot's horizontal position follows from the joint angles
alone. A joint reference that moves a stance foot relative to the hip asks the foot to slide on the
ground — kinetic friction then switches sign at every reversal, and the plan asks for torques the
tendons cannot give. This module

- measures it: :func:`sliding`, from Step 1's contact state (the rigid model's own verdict: a point
  that slips, ``contact == 1``) and the contact points' kinematics, per foot, per span and per period;
- removes it: :func:`hold_feet`, the consistent version of a joint reference — per leg, the contact
  point that carries the foot (toe or heel) held where it starts, at the height and foot pitch the
  reference gives it (so the hip height in stance and the foot's posture are kept), the joint angles
  from the leg's inverse kinematics (:func:`solve_leg`);
- builds motions from what a designer names: :func:`stance_motion` (a hip-height profile with the
  feet held) and a hop from its height, frequency and duty factor (found on the planner's model:
  :mod:`biobiped_planning.hop_design`), read from a YAML file by :func:`from_designed_file`.

Every function works on the planner's model (its geometry, its masses through MuJoCo's model of the
rigid robot); none reads the simulated robot.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np

from biobiped_model.config import PlantConfig, joint_names
from biobiped_model.geometry import LegGeometry
from biobiped_planning.reference import InvalidReferenceError, JointReference, from_spline, periodic_cycle

POINTS = ("heel", "toe")
FEET = ("left_foot", "right_foot")


# --- the leg's kinematics -----------------------------------------------------------------------------------------

def point_positions(geometry: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Heel and toe of both feet from the hip, shape (N, 2 feet, 2 points, 2 (x, z)) [m]."""
    q = np.asarray(q, float)
    return np.stack([geometry.contact_points(q[:, 3 * leg:3 * leg + 3]) for leg in range(2)], 1)


def solve_leg(geometry: LegGeometry, point: str, x: np.ndarray, z: np.ndarray, pitch: np.ndarray,
              where: str = "designed motion", time: np.ndarray | None = None) -> np.ndarray:
    """The leg's joint angles (N, 3) [rad] that put its ``point`` (heel or toe) at (x, z) from the
    hip with the foot's absolute angle q_H + q_K + q_A = ``pitch`` [rad], the knee flexed (q_K < 0,
    the robot's). Raises :class:`InvalidReferenceError` where the point is out of the leg's reach."""
    x, z, pitch = (np.asarray(a, float) for a in (x, z, pitch))
    local = np.asarray(getattr(geometry, point), float)
    c, s = np.cos(pitch), np.sin(pitch)
    ankle_x = x - (c * local[0] - s * local[1])
    ankle_z = z - (s * local[0] + c * local[1])
    l1, l2 = geometry.thigh_length, geometry.shank_length
    reach2 = ankle_x ** 2 + ankle_z ** 2
    cos_knee = (reach2 - l1 ** 2 - l2 ** 2) / (2 * l1 * l2)
    bad = ~(cos_knee < 1.0) | ~(cos_knee >= -1.0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        at = f" at t = {time[k]:.3f} s" if time is not None else ""
        raise InvalidReferenceError(
            f"{where}: the {point} at ({x[k]:.3f}, {z[k]:.3f}) m from the hip{at} is out of the leg's reach "
            f"(ankle {math.sqrt(reach2[k]):.3f} m from the hip; thigh + shank {l1 + l2:.3f} m)")
    knee = -np.arccos(cos_knee)
    # ankle = l1 (sin a, -cos a) + l2 (sin(a + k), -cos(a + k)), a the hip angle from the downward vertical
    hip = np.arctan2(ankle_x, -ankle_z) - np.arctan2(l2 * np.sin(knee), l1 + l2 * np.cos(knee))
    return np.stack([hip, knee, pitch - hip - knee], -1)


# --- sliding ------------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FootSlide:
    """How a foot slides along a plan (the rigid model's Step 1)."""

    foot: str
    distance: float                               # [m] slid in all (|dx| summed over its slipping samples)
    per_period: float | None                      # [m] per period of a periodic motion
    spans: tuple[tuple[float, float, float], ...]  # (start, end [s], distance [m]) of each slipping span; it
                                                  # covers the samples' steps from start to end + one period


def sliding(rigid: JointReference, geometry: LegGeometry, period: float | None = None) -> list[FootSlide]:
    """Per foot, where and how far it slides along Step 1's rigid motion (``rigid.extra['contact']``:
    per sample and point 0 off the ground, 1 slipping, 2 sticking). A point slides over a sample
    while it slips at either end of it; the distance is its horizontal travel there, from the joint
    angles (the hip does not move horizontally)."""
    contact = np.asarray(rigid.extra["contact"])
    x = point_positions(geometry, rigid.position)[..., 0]          # (N, feet, points)
    t = rigid.time
    out = []
    for f, foot in enumerate(FEET):
        slip = (contact[:, 2 * f:2 * f + 2] == 1)                  # (N, points)
        step = np.abs(np.diff(x[:, f], axis=0))                    # (N-1, points)
        moving = slip[:-1] | slip[1:]
        travel = np.where(moving, step, 0.0).max(axis=1)           # the foot's: the point that slides most
        active = moving.any(axis=1)
        spans = []
        k = 0
        while k < active.size:
            if not active[k]:
                k += 1
                continue
            j = k
            while j < active.size and active[j]:
                j += 1
            spans.append((float(t[k]), float(t[j - 1]), float(travel[k:j].sum())))   # steps k..j-1: t[k] to t[j]
            k = j
        total = float(travel.sum())
        periods = rigid.duration / period if period else None
        out.append(FootSlide(foot, total, total / periods if periods else None, tuple(spans)))
    return out


def slide_text(slides: list[FootSlide]) -> str:
    lines = []
    for s in slides:
        if not s.spans:
            continue
        per = f", {1e3 * s.per_period:.1f} mm per period" if s.per_period is not None else ""
        lines.append(f"  {s.foot}: slides {1e3 * s.distance:.1f} mm in {len(s.spans)} span(s){per} — the motion moves "
                     "the stance foot relative to the hip, and the trunk's rail keeps the hip from following")
    return "\n".join(lines)


# --- the consistent version of a joint reference --------------------------------------------------------------

def stance_points(rigid: JointReference) -> list[str | None]:
    """Per leg, the contact point that is on the ground longest along Step 1 (None: never)."""
    contact = np.asarray(rigid.extra["contact"]) > 0
    out = []
    for f in range(2):
        counts = contact[:, 2 * f:2 * f + 2].sum(axis=0)
        out.append(None if counts.max() == 0 else POINTS[int(np.argmax(counts))])
    return out


def hold_feet(reference: JointReference, rigid: JointReference, geometry: LegGeometry) -> JointReference:
    """The contact-consistent version of ``reference``: per leg, the point that carries the foot
    along Step 1 (:func:`stance_points`) held at its horizontal position at the reference's start,
    at the height below the hip and the foot pitch the reference gives it at every instant — so the
    hip height in stance and the foot's posture are the reference's, and the foot cannot slide. A
    smooth form (a cubic spline through the 1 kHz samples; periodic for a periodic reference) goes
    with it, as for keyframes."""
    from scipy.interpolate import CubicSpline  # noqa: PLC0415

    q = np.array(reference.position, float)
    points = stance_points(rigid)
    where = f"the consistent version of {reference.source}"
    for leg, point in enumerate(points):
        if point is None:
            continue
        cols = slice(3 * leg, 3 * leg + 3)
        p = point_positions(geometry, q)[:, leg, POINTS.index(point)]
        pitch = q[:, cols].sum(axis=1)
        q[:, cols] = solve_leg(geometry, point, np.full(p.shape[0], p[0, 0]), p[:, 1], pitch, where, reference.time)
    t = reference.time
    if reference.period is not None:             # one cycle's samples, periodic (the motion repeats it)
        per = int(round(reference.period / reference.sample_period))
        cycle = q[:per + 1].copy()
        cycle[-1] = cycle[0]
        spline = CubicSpline(t[:per + 1], cycle, bc_type="periodic", extrapolate="periodic")
    else:
        spline = CubicSpline(t, q, bc_type="not-a-knot")
    held = ", ".join(f"{side} {p}" for side, p in zip(("left", "right"), points, strict=True) if p)
    return from_spline(spline, t.copy(), f"{reference.source}, the feet held ({held})", reference.period)


def joint_deviation_deg(a: JointReference, b: JointReference) -> np.ndarray:
    """RMS difference per joint [deg] of two references on the same samples."""
    return np.degrees(np.sqrt(np.mean((a.position - b.position) ** 2, axis=0)))


def deviation_text(a: JointReference, b: JointReference) -> str:
    rms = joint_deviation_deg(a, b)
    return ", ".join(f"{name} {v:.2f}" for name, v in zip(joint_names()[:3], rms[:3], strict=True)) + " deg RMS"


# --- motions named by what a designer cares about ------------------------------------------------------------

def _posture(plant_config: PlantConfig, name: str) -> np.ndarray:
    postures = plant_config.postures
    if name not in ("q_flex", "q_ex"):
        raise InvalidReferenceError(f"designed motion: posture {name!r}: valid are q_flex, q_ex (the params file's)")
    return np.tile(np.asarray(getattr(postures, name).radians, float), 2)


def stance_motion(plant_config: PlantConfig, times, rise, posture: str = "q_flex", pitch_deg=None,
                  periodic: bool = True, repeat: int = 1, source: str = "designed stance") -> JointReference:
    """Both feet on the ground all along, each held where it stands in ``posture`` (on the point
    that carries it there: the toe, or the heel), the hip ``rise`` [m] above that posture's at the
    given ``times`` [s] (a cubic spline through them: periodic, or at rest at both ends), the feet's
    pitch (q_H + q_K + q_A) ``pitch_deg`` at those times or the posture's throughout. The joint
    angles follow from the leg's inverse kinematics (:func:`solve_leg`)."""
    from scipy.interpolate import CubicSpline  # noqa: PLC0415

    t = np.asarray(times, float)
    rise = np.asarray(rise, float)
    if t.ndim != 1 or t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InvalidReferenceError(f"{source}: times must start at 0 and increase, got {t.tolist()}")
    if rise.shape != t.shape:
        raise InvalidReferenceError(f"{source}: one rise per time ({t.size}), got {rise.size}")
    start = _posture(plant_config, posture)
    geometry = LegGeometry.from_config(plant_config)
    points = point_positions(geometry, start[None])[0, 0]               # left foot: (heel, toe) x (x, z)
    point = POINTS[int(np.argmin(points[:, 1]))]                        # the one lower down carries it
    x0, z0 = points[POINTS.index(point)]
    pitch0 = float(start[:3].sum())
    pitch = np.full(t.size, pitch0) if pitch_deg is None else np.radians(np.asarray(pitch_deg, float))
    if pitch.shape != t.shape:
        raise InvalidReferenceError(f"{source}: one pitch per time ({t.size}), got {pitch.size}")
    if periodic and not (np.isclose(rise[0], rise[-1]) and np.isclose(pitch[0], pitch[-1])):
        raise InvalidReferenceError(f"{source}: a periodic motion must end as it starts (rise and pitch)")
    bc = "periodic" if periodic else "clamped"
    period = float(t[-1])
    dt = plant_config.simulation.control_period
    fine = np.arange(int(round(period / dt)) + 1) * dt
    r = CubicSpline(t, rise, bc_type=bc)(fine)
    p = CubicSpline(t, pitch, bc_type=bc)(fine)
    leg = solve_leg(geometry, point, np.full(fine.size, x0), z0 - r, p, source, fine)
    q = np.tile(leg, (1, 2))
    label = f"{source} ({point}s held, rise {rise.min():.3f}-{rise.max():.3f} m from {posture})"
    if periodic:
        q[-1] = q[0]
        return periodic_cycle(q, dt, repeat, label)
    if repeat != 1:
        raise InvalidReferenceError(f"{source}: repeat {repeat} needs a periodic motion")
    return from_spline(CubicSpline(fine, q, bc_type="clamped"), fine, label)


STANCE_KEYS = ("posture", "times", "rise_m", "pitch_deg", "periodic", "repeat")
DESIGNED_KINDS = ("stance", "hop")


def from_designed_file(path: str | pathlib.Path, plant_config: PlantConfig, phase: float,
                       progress=lambda text: None) -> JointReference:
    """A designed motion from a YAML file's ``designed`` section, one kind of motion in it::

        designed:
          stance:                      # both feet on the ground, each held where it stands
            posture: q_flex            # where the feet stand and their pitch (the params file's postures)
            times: [0.0, 1.0, 2.0]     # s, from 0
            rise_m: [0.0, 0.06, 0.0]   # the hip above its height in the posture, at those times
            pitch_deg: [...]           # optional: the feet's pitch q_H + q_K + q_A at those times
            periodic: true             # optional (true)
            repeat: 3                  # optional (1)
          hop:                         # a hop found on the planner's model (biobiped_planning.hop_design)
            height_m: 0.15             # the hip's highest minus lowest per cycle
            frequency_hz: 2.5
            duty: 0.31                 # the feet's share of the cycle on the ground
            cycles: 10                 # optional (10)

    ``phase``: the excitation's (``planning.excitation.phase``), from which the hop's model starts.
    """
    from biobiped_model.params import read_yaml  # noqa: PLC0415
    from biobiped_planning.hop_design import HOP_KEYS, hop_motion  # noqa: PLC0415

    path = pathlib.Path(path)
    doc = read_yaml(path, InvalidReferenceError, "no such reference file")
    spec = doc.get("designed") if isinstance(doc, dict) else None
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DESIGNED_KINDS:
        raise InvalidReferenceError(f"{path}: expected 'designed:' with one of {', '.join(DESIGNED_KINDS)}")
    kind, values = next(iter(spec.items()))
    keys = STANCE_KEYS if kind == "stance" else HOP_KEYS
    if not isinstance(values, dict):
        raise InvalidReferenceError(f"{path}: designed: {kind}: expected a mapping with {', '.join(keys)}")
    unknown = sorted(set(values) - set(keys))
    if unknown:
        raise InvalidReferenceError(f"{path}: designed: {kind}: unknown key {unknown[0]!r}; valid: {', '.join(keys)}")
    where = f"{path.name}: designed {kind}"
    try:
        required = ("times", "rise_m") if kind == "stance" else ("height_m", "frequency_hz", "duty")
        for key in required:
            if key not in values:
                raise InvalidReferenceError(f"{path}: designed: {kind}: missing {key!r}")
        if kind == "hop":
            return hop_motion(plant_config, phase, where=where, progress=progress, **values)
        return stance_motion(plant_config, values["times"], values["rise_m"], str(values.get("posture", "q_flex")),
                             values.get("pitch_deg"), bool(values.get("periodic", True)),
                             int(values.get("repeat", 1)), where)
    except (TypeError, ValueError) as err:
        if isinstance(err, InvalidReferenceError):
            raise
        raise InvalidReferenceError(f"{path}: designed: {kind}: {err}") from None
