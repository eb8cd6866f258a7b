"""The planned motor trajectory (the result of Step 2, or the excitation pattern), with a file form.

Arrays are sampled at ``time`` (uniform, the control period), one column per motor in the stack's
motor order. Saved as ``.npz`` (numpy's zip of arrays), loaded back identical.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import numpy as np

from biobiped_model.config import joint_names, motor_names
from biobiped_model.errors import ModelError

ARRAYS = ("time", "position", "velocity", "acceleration", "torque", "feedforward_voltage",
          "feedforward_current", "joint_position", "joint_torque")


class TrajectoryError(ModelError, ValueError):
    """A trajectory file or message is malformed."""


@dataclasses.dataclass(frozen=True)
class Violation:
    """A span of time in which a plan could not be met as computed."""

    kind: str            # "push", "voltage", "current" or "slide" (VIOLATION_WORDS)
    name: str            # joint, motor or foot
    start: float         # [s]
    end: float           # [s]
    worst: float         # most negative required tension [N], largest |u| [V] or |i| [A], distance slid [m]

    def __str__(self) -> str:
        what, unit, scale = VIOLATION_WORDS[self.kind]
        return (f"{self.name}: {what} from {self.start:.3f} s to {self.end:.3f} s "
                f"({'slid' if self.kind == 'slide' else 'worst'} {self.worst * scale:.3g} {unit})")


#: Per kind of violation: what it is, the unit of its ``worst`` and the factor to it.
VIOLATION_WORDS = {"push": ("u-SEA would have to push", "N", 1.0),
                   "voltage": ("voltage beyond the supply", "V", 1.0),
                   "current": ("current beyond the drive's limit", "A", 1.0),
                   "slide": ("the foot slides on the ground", "mm", 1e3)}


@dataclasses.dataclass(frozen=True)
class MotorTrajectory:
    """theta_d, its derivatives, tau_m,d and the feedforward, per motor, over time."""

    kind: str                          # "model_based" or "excitation"
    time: np.ndarray                   # (N,) [s]
    position: np.ndarray               # theta_d (N, 6) [rad]
    velocity: np.ndarray               # [rad/s]
    acceleration: np.ndarray           # [rad/s^2]
    torque: np.ndarray                 # tau_m,d, output side [N m]
    feedforward_voltage: np.ndarray    # u_ff [V]
    feedforward_current: np.ndarray    # i_d [A]
    joint_position: np.ndarray         # q_hat it came from (N, 6) [rad]
    joint_torque: np.ndarray           # tau_hat_e,J it came from (N, 6) [N m]
    violations: tuple[Violation, ...] = ()
    notes: tuple[str, ...] = ()        # what planning chose or changed on the way (the input filter, ...), in words
    motor_names: tuple[str, ...] = dataclasses.field(default_factory=motor_names)
    joint_names: tuple[str, ...] = dataclasses.field(default_factory=joint_names)

    def __post_init__(self) -> None:
        n = np.asarray(self.time).shape[0]
        for name in ARRAYS[1:]:
            shape = np.asarray(getattr(self, name)).shape
            if shape != (n, 6):
                raise TrajectoryError(f"trajectory {name}: shape {shape}, expected ({n}, 6)")
            if not np.all(np.isfinite(getattr(self, name))):
                raise TrajectoryError(f"trajectory {name}: contains a non-finite value")
        if n < 2 or np.any(np.diff(self.time) <= 0):
            raise TrajectoryError("trajectory time must be increasing with at least 2 samples")

    @property
    def sample_period(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def peak_current(self) -> tuple[str, float, float]:
        """The largest |feedforward current| the plan asks: (motor, |i| [A], time [s])."""
        current = np.abs(self.feedforward_current)
        k, j = np.unravel_index(int(np.argmax(current)), current.shape)
        return self.motor_names[j], float(current[k, j]), float(self.time[k])


    def save(self, path: str | pathlib.Path) -> pathlib.Path:
        path = pathlib.Path(path)
        meta = {"kind": self.kind, "motor_names": list(self.motor_names), "joint_names": list(self.joint_names),
                "violations": [dataclasses.asdict(v) for v in self.violations], "notes": list(self.notes),
                "format": 1}
        with path.open("wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **{a: getattr(self, a) for a in ARRAYS})
        return path

    @classmethod
    def load(cls, path: str | pathlib.Path) -> MotorTrajectory:
        path = pathlib.Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {a: data[a] for a in ARRAYS}
        except FileNotFoundError:
            raise TrajectoryError(f"{path}: no such trajectory file") from None
        except (KeyError, ValueError, OSError) as err:
            raise TrajectoryError(f"{path}: not a trajectory file ({err})") from None
        return cls(kind=meta["kind"], violations=tuple(Violation(**v) for v in meta["violations"]),
                   notes=tuple(meta.get("notes", ())),
                   motor_names=tuple(meta["motor_names"]), joint_names=tuple(meta["joint_names"]), **arrays)


#: A plan whose feedforward current anywhere exceeds this multiple of a current limit is refused by
#: the controller and flagged by the feasibility report. Basis: two orders of magnitude, beyond any
#: short demand a series-elastic drive can absorb by clipping (Step 2 on exact samples of the study's
#: hop asks at most some tens of times the limit, at impacts); what only noise carried through four
#: derivatives, or a wrong unit, asks.
DEMAND_MULTIPLE = 100.0


def demand_problem(trajectory: MotorTrajectory, limit: float, multiple: float = DEMAND_MULTIPLE) -> str | None:
    """Why ``trajectory`` asks more than ``multiple`` x the current ``limit`` [A], or None."""
    motor, peak, at = trajectory.peak_current()
    if limit <= 0.0 or peak <= multiple * limit:
        return None
    return (f"the plan asks {motor} for {peak:.4g} A at {at:.3f} s, {peak / limit:.0f}x the {limit:g} A limit "
            f"(refused above {multiple:g}x). Such a demand comes from noise differentiated four times (plan joint "
            "angles with Step 1's input filter, planning.filtering.angles: data, or a lower "
            "planning.filtering.input_cutoff), from Step 1's joint torques where its rigid model met the ground "
            "otherwise than the robot did (a torque spike at a touchdown: see the plan's tau_hat there), or from "
            "wrong units")
