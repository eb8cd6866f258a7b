"""A planned motion executed on the robot and judged against what it was designed to be.

``biobiped execute REFERENCE``: Steps 1-2 on the planner's model (:mod:`biobiped_planning.remedies`,
with the feet's sliding; ``--hold-feet`` plans the contact-consistent version), then the plan on
the simulated robot in closed loop under the study's default conditions (feedforward + PD, the
robot's unmodelled physics, its sensors as chosen), each run a bag, then ``--trials`` - 1 more
trials, each on the plan updated from the trial before by its measured motor angles
(:func:`biobiped_planning.learning.update`, the controller's measured signals only). A designed
hop (:mod:`biobiped_planning.hop_design`) learns instead how to start from standing
(:func:`learn_start`: up to ``--trials`` runs, default :data:`HOP_TRIALS`, judged by the rig's
height sensor and the feet's contact switches), and its best start is run again and recorded.
Each trial is
judged (:func:`judge`) by the simulator's record of the robot, which the planner and controller
never read: the joints against the reference, how far each stance foot moves on the ground, the
hop's per-cycle duty factor and height, the energy and what the motors delivered; the plan's
motor requirements beside it (:func:`biobiped_design.design.requirements`).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import numpy as np

from biobiped_design.errors import DesignError

JOINTS = ("hip", "knee", "ankle")


class ExecutionError(DesignError, ValueError):
    """An execution could not be planned or run; the message says why."""


def say(text: str) -> None:
    print(f"[execute] {text}", flush=True)


def foot_motion(q: np.ndarray, in_contact: np.ndarray, geometry, per_cycle: int | None) -> list[dict]:
    """Per foot, how far its contact point moves on the ground while the foot is in contact: per
    stance phase the excursion (largest minus smallest horizontal position) [m] and the path (the
    sum of |dx|, which also counts the contact's elastic micro-motion) per cycle [m]. The point is
    the one lower down while in contact (the heel or the toe); positions from the joint angles
    (the hip does not move horizontally)."""
    from biobiped_planning.designed import FEET, point_positions  # noqa: PLC0415

    points = point_positions(geometry, q)                        # (N, feet, points, xz)
    out = []
    for f, foot in enumerate(FEET):
        on = np.asarray(in_contact[:, f], bool)
        if not on.any():
            out.append({"foot": foot, "stances": 0, "excursion_max_m": 0.0, "path_per_cycle_m": 0.0, "point": None})
            continue
        point = int(np.argmin(points[on, f, :, 1].mean(axis=0)))
        x = points[:, f, point, 0]
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        excursions = [float(np.ptp(x[a:b])) for a, b in zip(edges[::2], edges[1::2], strict=True)]
        both = on[1:] & on[:-1]
        path = float(np.abs(np.diff(x))[both].sum())
        cycles = q.shape[0] / per_cycle if per_cycle else 1.0
        out.append({"foot": foot, "point": ("heel", "toe")[point], "stances": len(excursions),
                    "excursion_max_m": max(excursions), "excursion_per_stance_m": excursions,
                    "path_per_cycle_m": path / cycles})
    return out


def judge(plan, run, model, period: float | None) -> dict:
    """One trial's figures (module doc). ``period``: the motion's [s] (None: not periodic; the
    whole run is then the window)."""
    from biobiped_model.config import motor_names  # noqa: PLC0415
    from biobiped_model.geometry import LegGeometry  # noqa: PLC0415

    n = min(plan.time.size, run.q.shape[0])
    dt = run.period
    per = int(round(period / dt)) if period else None
    start = per if per and n >= 2 * per else 0
    error = run.q[:n] - plan.joint_position[:n]
    rms = np.degrees(np.sqrt(np.mean(error[start:] ** 2, axis=0)))
    rms_all = np.degrees(np.sqrt(np.mean(error ** 2, axis=0)))
    measured = run.measured_q[:n] - plan.joint_position[:n]
    out = {"window_s": [float(start * dt), float((n - 1) * dt)],
           "joint_rms_deg": dict(zip(JOINTS, map(float, rms[:3]), strict=True)),
           "joint_rms_deg_whole_run": dict(zip(JOINTS, map(float, rms_all[:3]), strict=True)),
           "joint_rms_deg_by_the_encoders": dict(zip(JOINTS, map(float, np.degrees(np.sqrt(np.mean(
               measured[start:] ** 2, axis=0)))[:3]), strict=True)),
           "feet": foot_motion(run.q[start:n], run.in_contact[start:n], LegGeometry.from_config(model), per),
           "feet_whole_run": foot_motion(run.q[:n], run.in_contact[:n], LegGeometry.from_config(model), per),
           "electrical_energy_J": float(np.sum(run.energy[-1] - run.energy[0]))}
    motors = {}
    for j, name in enumerate(motor_names()[:3]):
        current = run.current[start:n, j]
        motors[name] = {"current_peak_A": float(np.abs(current).max()),
                        "current_rms_A": float(np.sqrt(np.mean(current ** 2))),
                        "voltage_peak_V": float(np.abs(run.voltage[start:n, j]).max()),
                        "motor_speed_peak_rpm": float(np.abs(run.theta_dot[start:n, j]).max()
                                                      * model.motor.gear_ratio * 60 / (2 * np.pi))}
    out["motors"] = motors
    if per:
        heights, duties = hop_cycles(run, 1.0 / period)
        out["duty_factor_per_cycle"], out["hop_height_per_cycle_m"] = duties.tolist(), heights.tolist()
    return out


def design_record(hop) -> dict:
    """What execution.json keeps of a designed hop's model run: the member, its launch and its start."""
    return {"text": hop.text(), "phase_deg": float(np.degrees(hop.phase)) % 360, "start_factors": list(hop.start),
            "scale": np.asarray(hop.scale).tolist(), "shift": np.asarray(hop.shift).tolist(),
            "launch": None if hop.launch is None else {"scale": list(hop.launch.scale), "shift": list(hop.launch.shift),
                                                       "lag_rad": list(hop.launch.lag)}}


def summary_line(k: int, figures: dict) -> str:
    rms = figures["joint_rms_deg"]
    feet = figures["feet"]
    text = (f"trial {k}: joints {rms['hip']:.2f} / {rms['knee']:.2f} / {rms['ankle']:.2f} deg RMS off the reference; "
            "feet move " + " / ".join(f"{1e3 * f['excursion_max_m']:.2f}" for f in feet) + " mm at most per stance")
    if "duty_factor_per_cycle" in figures:
        duty, height = figures["duty_factor_per_cycle"], figures["hop_height_per_cycle_m"]
        what = "hip travel" if min(duty) == 1.0 else "hop"
        text += (f"; duty {min(duty):.3f}-{max(duty):.3f}, {what} {min(height):.3f}-{max(height):.3f} m "
                 "over the cycles after the first")
    return text + f"; {figures['electrical_energy_J']:.1f} J"


HOP_TRIALS = 40           # runs a designed hop's start may take to learn
HOP_TOLERANCE = (0.02, 0.02)   # what a designed hop is held to on the robot: every cycle after the first within
                               # this of the designed height [m], the cycles' duty factors within this of each other
                               # and of the designed one


def hop_cycles(run, frequency: float) -> tuple[np.ndarray, np.ndarray]:
    """Per cycle after the first: the hip's highest minus lowest height (the rig's height sensor)
    and the left foot's share of the cycle on the ground (its contact switch)."""
    from biobiped_bringup.metrics import cycle_slices  # noqa: PLC0415

    cycles = cycle_slices(run, frequency)
    return (np.array([np.ptp(run.height[s]) for s in cycles]), np.array([run.in_contact[s, 0].mean() for s in cycles]))


def hop_miss(heights: np.ndarray, duties: np.ndarray, asked: tuple[float, float]) -> float:
    """How far a run's hop is from the designed one, in :data:`HOP_TOLERANCE` (<= 1: within it)."""
    return float(max(np.abs(heights - asked[0]).max() / HOP_TOLERANCE[0], np.ptp(duties) / HOP_TOLERANCE[1],
                     abs(duties.mean() - asked[1]) / HOP_TOLERANCE[1]))


#: learn_start's first steps (phase [deg], the first and second cycles' amplitude factors): wide
#: without a launch (the excitation from standing, its phase not yet known), local with one (the
#: model's launch is refined, not replaced)
START_STEPS = {False: (60.0, 0.3, 0.2), True: (20.0, 0.1, 0.1)}


def learn_start(reference, model, planning, runner, trials: int) -> tuple[object, list[dict]]:
    """A designed hop's start from standing, learnt from trials on the robot: the excitation's phase
    and factors on the first two cycles' amplitudes (the launch's, when the design has one, and
    the hop's) of the model's run (:func:`biobiped_planning.hop_design.model_hop`)
    searched by Nelder-Mead over the robot's runs of their plans (Step 2 on each model run), each
    judged by :func:`hop_miss`; stops within half the tolerance or after ``trials`` runs. Returns
    (the best reference, every trial's figures)."""
    from biobiped_planning.hop_design import budgeted_search, hop_reference, model_hop  # noqa: PLC0415
    from biobiped_planning.steps import step2  # noqa: PLC0415

    hop, asked = reference.extra["design"], reference.extra["asked"]
    cycles = int(round(reference.duration * hop.frequency))
    log: list[dict] = []
    best: list = [np.inf, reference]

    def evaluate(x) -> float:
        phase, start = np.radians(x[0]), (float(x[1]), float(x[2]))
        candidate = hop_reference(model_hop(model, hop.frequency, hop.scale, hop.shift, phase, cycles, start,
                                            hop.lag, hop.launch), reference.source)
        candidate.extra["asked"] = asked
        name = f"start{len(log) + 1}"
        runner.run(name, step2(candidate, model, planning))
        heights, duties = hop_cycles(runner.samples(name), hop.frequency)
        miss = hop_miss(heights, duties, asked)
        log.append({"phase_deg": float(x[0]) % 360, "start_scales": list(start), "miss": miss,
                    "hop_height_per_cycle_m": heights.tolist(), "duty_factor_per_cycle": duties.tolist()})
        say(f"  start {len(log)}: phase {float(x[0]) % 360:.1f} deg, first cycles x{start[0]:.3f} x{start[1]:.3f}: hop "
            f"{heights.min():.3f}-{heights.max():.3f} m, duty {duties.min():.3f}-{duties.max():.3f} ({miss:.2f} of "
            "the tolerance)")
        if miss < best[0]:
            best[:] = [miss, candidate]
        return miss

    x0 = np.array([np.degrees(hop.phase), 1.0, 1.0])
    budgeted_search(evaluate, x0, START_STEPS[hop.launch is not None], trials, 0.5)   # within half the tolerance
    return best[1], log


def execute(reference_path: str, out: pathlib.Path, config: str | None = None, overrides=(), plant_overrides=(),
            model_overrides=(), sensors: str = "ideal", trials: int | None = None, hold_feet: bool = False,
            identify: bool = False, source: str | None = None, robot: str | None = None) -> dict:
    """``biobiped execute`` (module doc): writes ``out``/execution.json, execution.png, the plan and
    the bags; returns the figures."""
    from biobiped_bringup.configs import controller_config, planning_config, robot_and_model, split_overrides  # noqa: PLC0415
    from biobiped_bringup.learning import identified_model  # noqa: PLC0415
    from biobiped_bringup.pipeline import InProcess  # noqa: PLC0415
    from biobiped_design.design import requirements  # noqa: PLC0415
    from biobiped_planning import remedies  # noqa: PLC0415
    from biobiped_planning.learning import update  # noqa: PLC0415
    from biobiped_planning.sources import joint_reference, yaml_source  # noqa: PLC0415

    if trials is not None and trials < 1:
        raise ExecutionError(f"--trials must be at least 1, got {trials}")
    path = pathlib.Path(reference_path)
    if not path.is_file():
        raise ExecutionError(f"{reference_path}: no such file")
    if source is None:
        source = yaml_source(path) if path.suffix.lower() in (".yaml", ".yml") else "csv"
    bags = out / "bags"
    if bags.exists() and any(bags.iterdir()):
        raise ExecutionError(f"{bags} holds bags already; choose another --out")
    bags.mkdir(parents=True, exist_ok=True)
    both, node_overrides = split_overrides(overrides)
    configs = robot_and_model(config, both, plant_overrides, model_overrides, False, sensors, robot)
    planning = planning_config(config, node_overrides, 2.0, 10)
    pd = controller_config(config, "pd", node_overrides)
    model = configs.model
    identified = None
    if identify:
        model, found = identified_model(configs.robot, model, planning, pd, 2.0, bags, say)
        identified = dataclasses.asdict(found)
    reference = joint_reference(source, str(path), model, planning, lambda text: say(f"  {text}"))
    if trials is None:
        trials = HOP_TRIALS if "design" in reference.extra else 1
    period = reference.period
    frequency, cycles = (1.0 / period, int(round(reference.duration / period))) if period else (1.0 / reference.duration, 1)
    controllers = {"model_based": controller_config(config, "feedforward_pd", node_overrides)}
    learnt = None
    if "design" in reference.extra:
        say(f"learning the hop's start from standing on the robot (at most {trials} runs)")
        reference, learnt = learn_start(reference, model, planning,
                                        InProcess(configs.robot, model, planning, frequency, cycles,
                                                  controllers=controllers), trials)
        trials = 1
    elif hold_feet:
        reference = remedies.held(reference, model, planning)
    say(f"planning {reference.source} ({reference.duration:.2f} s): Steps 1-2 on the planner's model")
    rigid, plan, report = remedies.plan_with_slides(reference, model, planning)
    say(report.text(6))
    plan.save(out / "plan.npz")
    planned = requirements(plan, model)
    runner = InProcess(configs.robot, model, planning, frequency, cycles, bags=bags, controllers=controllers,
                       label=lambda name: name.replace("_", " "))
    done, runs = [], []
    for k in range(1, trials + 1):
        name = f"trial{k}"
        if k > 1:
            plan = update(plan, runs[-1].measured_theta, runs[-1].measured_theta_dot, model, planning.learning)
        say(f"trial {k}/{trials} on the robot: feedforward + PD" + (", the plan as planned" if k == 1 else
                                                                    ", the plan learned from the trial before"))
        runner.run(name, plan)
        runs.append(runner.samples(name))                     # read from its bag once
        figures = judge(plan, runs[-1], model, period)
        if "asked" in reference.extra:
            heights, duties = hop_cycles(runs[-1], frequency)
            figures["designed"] = {"hop_height_m": reference.extra["asked"][0], "duty_factor": reference.extra["asked"][1]}
            figures["miss_of_tolerance"] = hop_miss(heights, duties, reference.extra["asked"])
        figures["bag"] = str(bags / name)
        done.append(figures)
        say("  " + summary_line(k, figures))
    best = int(np.argmin([sum(t["joint_rms_deg"].values()) for t in done]))
    result = {"reference": reference.source, "path": str(path), "robot": configs.physics, "sensors": sensors,
              "identified": identified,
              "design": design_record(reference.extra["design"]) if "design" in reference.extra else None,
              "start_learning": learnt,
              "feasibility": report.text(), "feasible": report.feasible, "period_s": period,
              "plan_requirements": planned, "trials": done, "best_trial": best + 1}
    if "height" in rigid.extra:
        last = -int(round((period or plan.duration) / plan.sample_period))       # the plan's last cycle
        result["planned_hop_height_m"] = float(np.ptp(rigid.extra["height"][last:]))
        result["planned_duty_factor"] = float(rigid.extra["contact"][last:, :2].any(axis=1).mean())
    (out / "execution.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    plot(plan, runs[best], rigid, out / "execution.png", f"trial {best + 1}")
    say(f"best: trial {best + 1}; execution.json, execution.png, plan.npz, bags/ in {out}")
    return result


def plot(plan, run, rigid, path: pathlib.Path, label: str) -> None:
    """The reference and the robot's joints, the hip height and the feet's contact (planned and run)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    n = min(plan.time.size, run.q.shape[0])
    t = plan.time[:n]
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex=True)
    for j, joint in enumerate(JOINTS):
        ax = axes.flat[j]
        ax.plot(t, np.degrees(plan.joint_position[:n, j]), lw=1.2, label="reference q_d")
        ax.plot(t, np.degrees(run.q[:n, j]), lw=0.8, ls="--", label=f"robot ({label})")
        ax.set(title=f"left {joint}", ylabel="angle [deg]")
    axes.flat[0].legend(fontsize=8)
    ax = axes.flat[3]
    if "height" in rigid.extra:
        ax.plot(t, rigid.extra["height"][:n], lw=1.2, label="hip height, planned (rigid model)")
    ax.plot(t, run.height[:n], lw=0.8, ls="--", label="hip height, robot")
    ax.fill_between(t, 0, 1, where=run.in_contact[:n, 0], transform=ax.get_xaxis_transform(), color="grey",
                    alpha=0.15, lw=0, label="left foot on the ground (robot)")
    ax.set(title="hip height", ylabel="[m]")
    ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
