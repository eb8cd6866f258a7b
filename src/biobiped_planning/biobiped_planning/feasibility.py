"""What a plan asks that the actuation cannot give, per joint and time span, with the reason.

Step 2 (:func:`biobiped_planning.steps.step2`) records the spans where a u-SEA would have to push
(a cable only pulls) and where the feedforward voltage exceeds the supply; :func:`report` adds the
spans where the current the plan draws exceeds the drive's current limit (when the drive limits
it) and, given Step 1's sliding (:func:`biobiped_planning.designed.sliding`), the spans where a
stance foot slides, sums each joint's infeasible time, and says it in words a designer can act on,
before the plan is run (:mod:`biobiped_planning.remedies` says what would make it
feasible). :func:`structure_shares` splits each joint's torque into what each elastic structure
contributes along the plan (eqs. 1-3, 9-10), the picture of who carries the motion.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_model.actuation import LegActuation
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_model.geometry import USEAS
from biobiped_model.trajectory import MotorTrajectory, Violation, demand_problem

REASONS = {
    "push": "the u-SEA would have to push (a cable only pulls): the motion asks the joint for a torque the "
            "cable's side cannot give",
    "voltage": "the feedforward voltage exceeds the supply: the motor cannot reach the speed and torque asked",
    "current": "the current exceeds the drive's limit: the motor cannot give the torque asked",
    "slide": "the foot slides on the ground: the motion moves the stance foot relative to the hip, which the "
             "trunk's rail holds, and kinetic friction flips at every reversal",
}


@dataclasses.dataclass(frozen=True)
class Feasibility:
    spans: tuple[Violation, ...]
    duration: float                      # of the plan [s]
    infeasible_time: dict[str, float]    # per joint / motor / foot name [s]
    slides: tuple = ()                   # FootSlide per foot (biobiped_planning.designed), where known
    demand: str | None = None            # why the plan's peak current is beyond what a controller runs, or None

    @property
    def feasible(self) -> bool:
        return not self.spans and self.demand is None

    def text(self, limit: int = 40) -> str:
        if self.feasible:
            return f"feasible: over its {self.duration:.3f} s the plan asks nothing the actuation cannot give"
        lines = [f"NOT feasible as computed: {len(self.spans)} span(s) over {self.duration:.3f} s"]
        if self.demand is not None:
            lines.append(f"  beyond what a controller runs (it refuses such a plan): {self.demand}")
        for name, seconds in sorted(self.infeasible_time.items(), key=lambda kv: -kv[1]):
            kinds = sorted({v.kind for v in self.spans if v.name == name})
            slid = next((f for f in self.slides if f.foot == name), None)
            distance = "" if slid is None else (
                f", {1e3 * slid.distance:.1f} mm slid" + (f" ({1e3 * slid.per_period:.1f} mm per period)"
                                                          if slid.per_period is not None else ""))
            lines.append(f"  {name}: {seconds * 1e3:.0f} ms ({100 * seconds / self.duration:.1f} % of the plan{distance})"
                         " — " + "; ".join(REASONS[k] for k in kinds))
        lines.append("spans (joint or motor: reason, from - to, worst):")
        for v in self.spans[:limit]:
            lines.append(f"  {v}")
        if len(self.spans) > limit:
            lines.append(f"  ... and {len(self.spans) - limit} more")
        return "\n".join(lines)


def current_spans(trajectory: MotorTrajectory, plant_config: PlantConfig) -> list[Violation]:
    """Spans where |i| of the plan exceeds the drive's current limit (none when the drive does not limit)."""
    if not plant_config.drive.limit_current:
        return []
    from biobiped_planning.steps import violation_spans  # noqa: PLC0415

    current = trajectory.feedforward_current
    return violation_spans(np.abs(current) > float(plant_config.drive.current_limit), trajectory.time, current,
                           "current", motor_names(), lambda v: v[np.argmax(np.abs(v))])


def slide_spans(slides) -> list[Violation]:
    """Spans where a stance foot slides (Step 1's), each with the distance slid."""
    return [Violation("slide", s.foot, start, end, distance) for s in slides for start, end, distance in s.spans]


def report(trajectory: MotorTrajectory, plant_config: PlantConfig, slides=()) -> Feasibility:
    """The plan's infeasible spans (Step 2's, the current limit's and, given Step 1's ``slides``,
    the feet's), sorted by start time."""
    spans = sorted([*trajectory.violations, *current_spans(trajectory, plant_config), *slide_spans(slides)],
                   key=lambda v: (v.start, v.name))
    period = trajectory.sample_period
    time: dict[str, float] = {}
    for v in spans:
        time[v.name] = time.get(v.name, 0.0) + (v.end - v.start) + period
    limit = float(plant_config.drive.current_limit)
    return Feasibility(tuple(spans), trajectory.duration, time, tuple(slides), demand_problem(trajectory, limit))


def structure_shares(trajectory: MotorTrajectory, plant_config: PlantConfig) -> dict[str, np.ndarray]:
    """Per structure of the left leg, the joint torques (N, 3) it exerts along the plan (its q and
    theta_d) [N m]; their sum is the plan's tau_e,J of the left leg."""
    leg = LegActuation.from_config(plant_config)
    q, theta = trajectory.joint_position[:, :3], trajectory.position[:, :3]
    out = {"gl_ilio": leg.structure_torques("gl_ilio", q, theta[:, 0])}
    motor_of = {"vas": 1, "sol": 2}
    for name in leg.paths:
        out[name] = leg.structure_torques(name, q, theta[:, motor_of[name]] if name in USEAS else 0.0)
    return out


def plot(trajectory: MotorTrajectory, plant_config: PlantConfig, reference_q: np.ndarray | None, path) -> None:
    """q_d against q_hat and each structure's torque share, per joint of the left leg, with the
    infeasible spans shaded; a PNG."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    t = trajectory.time
    shares = structure_shares(trajectory, plant_config)
    feasibility = report(trajectory, plant_config)
    fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True)
    for j, joint in enumerate(joint_names()[:3]):
        ax = axes[0, j]
        if reference_q is not None:
            ax.plot(t, np.degrees(reference_q[:, j]), lw=1.0, label="q_d (reference)")
        ax.plot(t, np.degrees(trajectory.joint_position[:, j]), lw=0.8, ls="--", label="q_hat (Step 1)")
        ax.set_title(joint)
        ax.set_ylabel("angle [deg]")
        ax = axes[1, j]
        positive, negative = np.zeros(t.size), np.zeros(t.size)
        for name, torque in shares.items():
            share = torque[:, j]
            if not np.any(share):
                continue
            base = np.where(share >= 0, positive, negative)
            ax.fill_between(t, base, base + share, alpha=0.6, lw=0, label=name)
            positive, negative = positive + np.maximum(share, 0), negative + np.minimum(share, 0)
        ax.plot(t, trajectory.joint_torque[:, j], color="k", lw=0.7, label="tau_hat_e,J (Step 1)")
        ax.set_ylabel("torque [N m]")
        ax.set_xlabel("t [s]")
        for v in feasibility.spans:
            if v.name in (joint, motor_names()[j]):
                for a in axes[:, j]:
                    a.axvspan(v.start, v.end + trajectory.sample_period, color="red", alpha=0.15, lw=0)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7, ncol=2)
    fig.suptitle("plan: q_d and q_hat; each structure's share of tau_e,J (stacked); red: infeasible spans")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
