"""Learning from trials on the robot: open loop, a plan, then model-based trials that each update it.

:func:`learn` runs it over a :class:`biobiped_bringup.pipeline.Runner` (in process, each trial
recorded as a bag): run 1 the open-loop excitation; the plan from it by a route
(:func:`biobiped_bringup.pipeline.make_plan`); trial 1 that plan as planned; every later trial the
plan updated from the trial before it (:func:`biobiped_planning.learning.update`: the plan and the
trial's motor encoders only). Each trial is judged by the joint encoders against the open loop's
(sigma_q, :func:`biobiped_planning.learning.joint_deviation`) and by its energy; the trial with the
smallest sigma_q is the result. A trial whose sigma_q grew after trial 2 is said, never silently
kept. ``biobiped learn`` is the command.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import time
from collections.abc import Callable

import numpy as np

from biobiped_bringup.errors import BringupError
from biobiped_bringup.pipeline import JOINTS

IDENTIFICATION_CYCLES = 6      # of the hung excitation (biobiped identify's default): 3 s at 2 Hz, ~2000 usable samples of each kind


def say(text: str) -> None:
    """A progress line of a learning or identification run."""
    print(f"[learn] {text}", flush=True)


class LearningError(BringupError, RuntimeError):
    """A learning run failed; the message says which trial and why."""


@dataclasses.dataclass
class Trial:
    """One model-based trial: its run's name, plan and samples, and how it did."""

    name: str
    plan: object                # MotorTrajectory
    run: object                 # biobiped_data.runs.Run
    sigma_q_deg: dict           # by the joint encoders against the open loop's, left leg
    sigma_theta_deg: dict       # the motors against the plan's theta_d (what the learning law reduces)
    energy_ratio: float         # electrical energy against the open loop's


@dataclasses.dataclass
class Learned:
    open_loop: object
    trials: list[Trial]
    best: int                   # index into trials: the smallest sigma_q (sum over the joints)
    warnings: list[str]


def trial_name(k: int) -> str:
    """Trial k's run (1-based): model_based_trial<k>."""
    return f"model_based_trial{k}"


def judge(name: str, plan, run, open_loop, frequency: float) -> Trial:
    from biobiped_bringup.metrics import cycle_slices  # noqa: PLC0415
    from biobiped_planning.learning import joint_deviation  # noqa: PLC0415

    start = cycle_slices(open_loop, frequency)[0].start
    sigma_q = np.degrees(joint_deviation(open_loop.measured_q, run.measured_q, start))
    n = min(plan.time.size, run.measured_theta.shape[0])
    sigma_theta = np.degrees(np.std(run.measured_theta[start:n] - plan.position[start:n], axis=0))
    energy = float(run.energy[-1].sum() / open_loop.energy[-1].sum())
    return Trial(name, plan, run, dict(zip(JOINTS, map(float, sigma_q[:3]), strict=True)),
                 dict(zip(JOINTS, map(float, sigma_theta[:3]), strict=True)), energy)


def learn(runner, model, planning, frequency: float, reference: str = "paper", trials: int | None = None,
          say: Callable[[str], None] = lambda text: None, after=None) -> Learned:
    """Run 1, the plan by ``reference``, then ``trials`` model-based trials (default
    ``planning.learning.trials``), each after the first on the plan updated from the one before.
    ``after``: a :class:`biobiped_bringup.pipeline.Hop` the same runner has run with ``reference``
    among its routes — its open loop is run 1 and its model-based run on that route trial 1."""
    from biobiped_bringup.pipeline import REFERENCES, make_plan, plan_source, run_name  # noqa: PLC0415
    from biobiped_data.bags import BagError  # noqa: PLC0415
    from biobiped_planning.learning import update  # noqa: PLC0415

    if reference not in REFERENCES:
        raise LearningError(f"reference {reference!r}: valid are {', '.join(REFERENCES)}")
    trials = planning.learning.trials if trials is None else trials
    if trials < 1:
        raise LearningError(f"trials must be at least 1, got {trials}")
    done: list[Trial] = []
    warnings: list[str] = []
    if after is not None:
        open_loop = after.open_loop
        plan, run = after.routes[reference]
        done.append(judge(run_name(reference, reference == next(iter(after.routes))), plan, run, open_loop, frequency))
    else:
        say("run 1: open-loop excitation")
        runner.run("open_loop", None)
        open_loop = runner.samples("open_loop")
        try:
            plan = make_plan(getattr(runner, plan_source(reference))("open_loop"), model, planning, reference)
        except (ValueError, BagError) as err:
            raise LearningError(f"planning on {runner.where('open_loop')}: {err}") from None
    for k in range(len(done) + 1, trials + 1):
        name = trial_name(k)
        if k > 1:
            previous = done[-1].run
            try:
                plan = update(done[-1].plan, previous.measured_theta, previous.measured_theta_dot, model,
                              planning.learning)
            except ValueError as err:
                raise LearningError(f"trial {k}: updating from {runner.where(done[-1].name)}: {err}") from None
        say(f"trial {k}/{trials}: model-based feedforward + PD ({reference} route"
            + (", as planned)" if k == 1 else ", the plan learned from the trial before)"))
        started = time.monotonic()
        runner.run(name, plan)
        trial = judge(name, plan, runner.samples(name), open_loop, frequency)
        done.append(trial)
        q, th = trial.sigma_q_deg, trial.sigma_theta_deg
        say(f"  trial {k}: sigma_q {q['hip']:.3f} / {q['knee']:.3f} / {q['ankle']:.3f} deg, motors off theta_d "
            f"{th['hip']:.3f} / {th['knee']:.3f} / {th['ankle']:.3f} deg, energy {trial.energy_ratio:.3f}x "
            f"({time.monotonic() - started:.1f} s)")
        if k > 2 and sum(q.values()) > sum(done[-2].sigma_q_deg.values()):
            text = (f"trial {k}: sigma_q grew ({sum(done[-2].sigma_q_deg.values()):.3f} -> {sum(q.values()):.3f} deg "
                    "summed over the joints): the learning does not converge on this robot and motion")
            warnings.append(text)
            say(f"  WARNING {text}")
    best = int(np.argmin([sum(t.sigma_q_deg.values()) for t in done]))
    say(f"best: trial {best + 1} (sigma_q summed {sum(done[best].sigma_q_deg.values()):.3f} deg; "
        f"trial 1 {sum(done[0].sigma_q_deg.values()):.3f})")
    return Learned(open_loop, done, best, warnings)


def summary(result: Learned, frequency: float, cycles: int) -> dict:
    """What ``learning.json`` holds: per trial its figures (and Table 2's sigma_q from the run's own
    samples: the simulator's truth where the bag has it), the best trial, the warnings."""
    from biobiped_bringup import metrics as m  # noqa: PLC0415

    def row(trial: Trial) -> dict:
        figures = m.run_metrics(trial.run, frequency, cycles)
        table = m.table2(result.open_loop, trial.run, frequency)
        per_cycle = [np.degrees(np.std(trial.run.measured_q[c, :3] - result.open_loop.measured_q[c, :3], axis=0))
                     for c in m.cycle_slices(result.open_loop, frequency)]
        return {"name": trial.name, "sigma_q_deg": trial.sigma_q_deg, "sigma_theta_deg": trial.sigma_theta_deg,
                "sigma_q_per_cycle_deg": [[round(float(v), 4) for v in c] for c in per_cycle],
                "energy_ratio": trial.energy_ratio, "table2_sigma_q_deg": table["sigma_q_deg"],
                "duty_factor": figures["duty_factor"], "hop_height_m": figures["hop_height_m"]}

    open_figures = m.run_metrics(result.open_loop, frequency, cycles)
    # a diagnostic of the first plan, never an input: how far its theta_d is from the motor angles
    # the open loop's encoders measured over the evaluated cycles
    first, ol = result.trials[0].plan, result.open_loop
    start, n = m.cycle_slices(ol, frequency)[0].start, min(first.time.size, ol.measured_theta.shape[0])
    apart = np.degrees(np.std(first.position[start:n] - ol.measured_theta[start:n], axis=0))[:3]
    return {"plan_theta_vs_open_loop_deg": dict(zip(JOINTS, map(float, apart), strict=True)),
            "open_loop": {"duty_factor": open_figures["duty_factor"], "hop_height_m": open_figures["hop_height_m"],
                          "electrical_energy_J": open_figures["electrical_energy_J"]},
            "trials": [row(t) for t in result.trials], "best_trial": result.best + 1, "warnings": result.warnings,
            "paper_sigma_q_deg": m.PAPER_TABLE2["sigma_q_deg"]}


def plot(summary_: dict, path: pathlib.Path) -> None:
    """sigma_q per joint and energy per trial, the paper's sigma_q as dashed lines."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    rows = summary_["trials"]
    k = np.arange(1, len(rows) + 1)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for joint, colour in zip(JOINTS, ("C0", "C1", "C2"), strict=True):
        left.plot(k, [r["sigma_q_deg"][joint] for r in rows], "o-", color=colour, label=joint)
        left.axhline(summary_["paper_sigma_q_deg"][joint], color=colour, ls="--", lw=1)
    left.set(xlabel="trial", ylabel="sigma_q vs open loop [deg]", title="joint deviation (dashed: the paper's)")
    left.set_xticks(k)
    left.legend()
    right.plot(k, [r["energy_ratio"] for r in rows], "s-", color="C3")
    right.axhline(1.0, color="grey", ls="--", lw=1)
    right.set(xlabel="trial", ylabel="electrical energy / open loop's", title="energy")
    right.set_xticks(k)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _setup(config, overrides, plant_overrides, model_overrides, ideal: bool, sensors: str, frequency: float,
           cycles: int, out, root, kind: str, robot: str | None = None):
    """The configs of a learning or identification run ((robot, model), planning, the open loop's and
    the model-based runs' controllers) and its output folder (default runs/<kind>-<UTC>/)."""
    from biobiped_bringup.configs import controller_config, planning_config, robot_and_model, split_overrides  # noqa: PLC0415

    if cycles < 2:
        raise LearningError("--cycles must be at least 2 (the first cycle is a transient and is not evaluated)")
    both, node_overrides = split_overrides(overrides)
    try:
        configs = robot_and_model(config, both, plant_overrides, model_overrides, ideal, sensors, robot)
        planning = planning_config(config, node_overrides, frequency, cycles)
        controllers = {"open_loop": controller_config(config, "pd", node_overrides),
                       "model_based": controller_config(config, "feedforward_pd", node_overrides)}
    except ValueError as err:
        raise LearningError(str(err)) from None
    root = pathlib.Path(root or pathlib.Path.cwd())
    out = pathlib.Path(out) if out else root / "runs" / f"{kind}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    return configs, planning, controllers, out


def run_learning(cycles: int = 10, frequency: float = 2.0, config: str | None = None, overrides=(),
                 plant_overrides=(), model_overrides=(), ideal: bool = False, sensors: str = "ideal",
                 reference: str = "paper", trials: int | None = None, out: pathlib.Path | None = None,
                 root: pathlib.Path | None = None, identify: bool = False, ros: bool = False,
                 robot: str | None = None) -> dict:
    """``biobiped learn``: in process, every run a bag under ``out``/bags; ``learning.json`` and
    ``learning.png`` in ``out`` (default runs/learn-<UTC>/). ``identify``: first the identification
    experiment (:func:`run_identification`), its values then the planner's model's (section
    ``identified``: Step 2's inverse includes the guide friction and the play). ``ros``: every run
    over ROS 2 (sim, planning and controller nodes as processes, lockstep, a recorder's bag; the
    study's :class:`biobiped_bringup.study.OverRos`), the identification still in process."""
    from biobiped_bringup.pipeline import InProcess  # noqa: PLC0415

    configs, planning, controllers, out = _setup(config, overrides, plant_overrides, model_overrides, ideal, sensors,
                                                 frequency, cycles, out, root, "learn", robot)
    bags = out / "bags"
    if bags.exists() and any(bags.iterdir()):
        raise LearningError(f"{bags} holds bags already; choose another --out")
    bags.mkdir(parents=True, exist_ok=True)
    from biobiped_bringup.configs import conditions_text  # noqa: PLC0415

    say(f"conditions: {conditions_text(configs)}")
    model, identified = configs.model, None
    if identify:
        model, found = identified_model(configs.robot, configs.model, planning, controllers["open_loop"], frequency,
                                        bags, say)
        identified = {"identified": dataclasses.asdict(found), "robot_truth": robot_truth(configs.robot)}
    count = planning.learning.trials if trials is None else trials
    if ros:
        from biobiped_bringup.configs import Configs  # noqa: PLC0415
        from biobiped_bringup.study import OverRos  # noqa: PLC0415
        periods = int(round(cycles / frequency / model.simulation.control_period))
        runner = OverRos(Configs(configs.robot, model, configs.physics, configs.sensors), planning, controllers,
                         periods, bags, out, out / "model_based_plan.npz",
                         tuple(trial_name(k) for k in range(1, max(count, 1) + 1)))
    else:
        runner = InProcess(configs.robot, model, planning, frequency, cycles, bags=bags, controllers=controllers,
                           label=lambda name: name.replace("_", " "))
    try:
        result = learn(runner, model, planning, frequency, reference, trials, say=say)
    finally:
        if ros:
            runner.stop()
    figures = summary(result, frequency, cycles)
    figures["identification"] = identified
    figures.update(reference=reference, cycles=cycles, frequency_Hz=frequency, bags=str(bags),
                   learning=dataclasses.asdict(planning.learning), robot=configs.physics,
                   conditions=conditions_text(configs))
    apart = figures["plan_theta_vs_open_loop_deg"]
    say(f"the first plan's theta_d vs the open loop's measured motor angles (a diagnostic, not an input): "
        f"{apart['hip']:.3f} / {apart['knee']:.3f} / {apart['ankle']:.3f} deg RMS")
    (out / "learning.json").write_text(json.dumps(figures, indent=2) + "\n")
    plot(figures, out / "learning.png")
    say(f"learning.json, learning.png in {out}")
    return figures


def run_identification(robot, model, planning, pd, cycles: int, frequency: float, bags: pathlib.Path | None,
                       say: Callable[[str], None] = lambda text: None):
    """The identification experiment (biobiped_planning.identification): ``robot`` hung by its trunk,
    the paper's excitation by PD (``pd``: the open loop's controller config) for ``cycles`` at
    ``frequency``, recorded (as ``bags``/identification when given), and the fit on what its
    encoders measured. Returns (IdentifiedLosses, the run)."""
    from biobiped_bringup.pipeline import InProcess  # noqa: PLC0415
    from biobiped_planning.identification import identify  # noqa: PLC0415

    hung = {"simulation.base": "fixed"}
    runner = InProcess(robot.replace(**hung), model.replace(**hung), planning, frequency, cycles, bags=bags,
                       controllers={"identification": pd, "model_based": pd}, label=lambda name: "identification (hung)")
    say(f"identification: the robot hung by its trunk, the excitation by PD ({cycles} cycles at {frequency:g} Hz)")
    runner.run("identification", None)
    run = runner.samples("identification")
    try:
        found = identify(run.time, run.measured_q, run.measured_theta, model, run.measured_current)
    except ValueError as err:
        raise LearningError(f"identification on {runner.where('identification')}: {err}") from None
    say(f"  identified: guide friction mu phi {found.cable_wrap_friction:.4f} rad, gearhead play "
        f"{found.gearbox_backlash_deg:.3f} deg, joint damping {found.joint_damping:.4f} N m s/rad, b-SEA damping "
        f"{found.bsea_damping:.4f} N m s/rad ({found.samples['usea']} u-SEA and {found.samples['hip']} hip samples, "
        f"residual {found.residual_rms:.3f} N m RMS)")
    g = found.gearheads
    say(f"  from the motor currents: the gearheads' friction {g.gearbox_friction:.3f} N m + "
        f"{g.gearbox_load_friction:.3f} |tau_m| (efficiency {1 - g.gearbox_load_friction:.3f}), the hip's "
        f"{g.hip_friction:.3f} N m more ({g.samples} samples, residual "
        f"{g.residual_rms:.3f} N m RMS)")
    return found, run


def identified_model(robot, model, planning, pd, frequency: float, bags: pathlib.Path | None,
                     say: Callable[[str], None] = lambda text: None):
    """The planner's model with what the identification experiment (:func:`run_identification`,
    :data:`IDENTIFICATION_CYCLES` at ``frequency``) measured on ``robot``: (the model, IdentifiedLosses)."""
    from biobiped_model import params  # noqa: PLC0415

    found, _ = run_identification(robot, model, planning, pd, IDENTIFICATION_CYCLES, frequency, bags, say)
    return params.override(model, found.model_overrides(), "identified:"), found


def robot_truth(robot) -> dict:
    """The simulated robot's own values of what the identification fits (for comparison only: nothing
    the planner or controller reads)."""
    u = robot.unmodelled
    return {"cable_wrap_friction": float(u.cable_guide_friction * np.radians(u.cable_wrap_deg)),
            "gearbox_backlash_deg": float(u.gearbox_backlash_deg), "joint_damping": float(u.joint_damping),
            "bsea_damping": float(u.bsea_damping), "gearbox_friction": float(u.gearbox_friction),
            "hip_friction": float(u.hip_friction), "gearbox_load_friction": float(1.0 - u.gearbox_efficiency),
            "hip_damping": float(u.hip_damping)}


def run_identify_command(cycles: int = IDENTIFICATION_CYCLES, frequency: float = 2.0, config: str | None = None, overrides=(),
                         plant_overrides=(), model_overrides=(), sensors: str = "ideal",
                         out: pathlib.Path | None = None, root: pathlib.Path | None = None,
                         robot: str | None = None) -> dict:
    """``biobiped identify``: the identification experiment alone; ``identification.json`` (the
    values, the samples and residual, and the simulated robot's own values beside them),
    ``identified.yaml`` (the model's section ``identified``) and the experiment's bag in ``out``."""
    import yaml  # noqa: PLC0415

    configs, planning, controllers, out = _setup(config, overrides, plant_overrides, model_overrides, False, sensors,
                                                 frequency, cycles, out, root, "identify", robot)
    pd = controllers["open_loop"]
    if (out / "identification").exists():
        raise LearningError(f"{out / 'identification'} exists already; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    found, _ = run_identification(configs.robot, configs.model, planning, pd, cycles, frequency, out, say)
    truth = robot_truth(configs.robot)
    result = {"identified": dataclasses.asdict(found), "robot_truth": truth,
              "model_overrides": found.model_overrides(), "bag": str(out / "identification")}
    (out / "identification.json").write_text(json.dumps(result, indent=2) + "\n")
    section = {"identified": found.section()}
    (out / "identified.yaml").write_text("# biobiped identify: the planner's model's section identified (config/biobiped1.yaml);\n"
                                         "# give it to a study as --model-set " + " --model-set ".join(found.model_overrides())
                                         + "\n" + yaml.safe_dump(section, sort_keys=False))
    width = max(map(len, truth))
    lines = ["", f"{'':{width}s}  {'identified':>12s}  {'robot (truth)':>14s}"]
    values = {**dataclasses.asdict(found), **(found.gearheads.section() if found.gearheads else {})}
    lines += [f"{k:{width}s}  {values[k]:12.4f}  {v:14.4f}" for k, v in truth.items() if k in values]
    lines += ["", "for a study: " + " ".join(f"--model-set {o}" for o in found.model_overrides()),
              f"written: {out / 'identification.json'}, {out / 'identified.yaml'}"]
    print("\n".join(lines), flush=True)
    return result
