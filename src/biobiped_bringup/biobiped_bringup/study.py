"""The paper's study (paper §4, Table 2): hopping in place, open-loop excitation vs model-based control.

1. Run 1, open loop: the excitation pattern (sinusoidal motor positions between the
   gravity-compensating ones of q_flex and q_ex, at f0) tracked by the controller in PD-only mode.
2. Step 2 on run 1's bag (its /joint_states positions and efforts), as the paper does.
3. Run 2, model based: the controller in feedforward + PD mode on that plan.
4. Metrics from the two bags, report.md, plots.

Over ROS (default) sim_node (lockstep), planning_node, controller_node and the recorder run as
separate processes, resolved through the ament index as ``ros2 run`` would; ``in_process`` runs the
same plant, planner and controller code in this process without DDS and writes the same bags.
"""

from __future__ import annotations

import importlib
import json
import os
import pathlib
import signal
import threading
import time
from collections.abc import Callable

from biobiped_bringup import pipeline
from biobiped_bringup.configs import (
    Configs,
    conditions_text,
    controller_config,
    params_file,
    planning_config,
    robot_and_model,
    split_overrides,
)
from biobiped_bringup.errors import BringupError
from biobiped_data.bags import BagError
from biobiped_model import params
from biobiped_ros.domains import private_domain
from biobiped_ros.executables import ExecutableNotFound
from biobiped_ros.processes import ProcessError, Supervisor

RUNS, REFERENCES = pipeline.RUNS, pipeline.REFERENCES


class StudyError(BringupError, RuntimeError):
    """The study could not run; the message says where it stopped."""


say = pipeline.say


# ----------------------------------------------------------------------------- runs over ROS
class RosRun:
    """One run of the study over ROS 2: sim_node (lockstep, recording its bag), planning_node and
    controller_node as child processes in a ROS domain of their own, and this process watching the
    sim's diagnostics. :meth:`start` starts nodes (all, or some ahead of time: the next run's sim and
    controller start while this one stops, in their own domain so that nothing crosses); :meth:`run`
    starts what is not running yet, waits for the nodes to link, runs the loop to its end, stops the
    nodes and prints the loop's speed and its CPU per control period."""

    NODES = (("planning_node", "biobiped_planning"), ("controller_node", "biobiped_control"),
             ("sim_node", "biobiped_sim"))
    LINK_TIMEOUT = 90.0     # s for the nodes to start, find each other and the controller to go active

    def __init__(self, configs: Configs, planning_cfg, controller_cfg, periods: int, bag: pathlib.Path, label: str,
                 work: pathlib.Path, source: str, source_path: str = "", plan_out: str = "", domain: int | None = None):
        self.env = dict(os.environ)
        self.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.domain = int(self.env.get("ROS_DOMAIN_ID", "0")) if domain is None else int(domain)
        self.env["ROS_DOMAIN_ID"] = str(self.domain)
        self.label, self.periods = label, periods
        self.logs = work / f"logs-{label}"
        self.logs.mkdir(parents=True, exist_ok=True)
        flat_controller = params.unflatten(params.flatten(controller_cfg))
        # The model in /** (planner, controller); the robot in the sim's own robot.* section. The sim
        # records the bag itself (sim.record, its in-process tap): what it publishes, the commands it
        # receives, /diagnostics and the plan — a recorder process taking eight 1 kHz streams through
        # DDS took more CPU than the sim and the controller together (bench/realtime.py).
        file = params_file(work / f"params-{label}.yaml", configs.model, {
            "sim_node": {"sim": {"mode": "lockstep", "initial_keyframe": "q_flex", "start_paused": True,
                                 "record": str(bag)},
                         "robot": params.unflatten(params.flatten(configs.robot))},
            "planning_node": {"reference": {"source": source, "path": source_path, "output": plan_out},
                              "planning": params.unflatten(params.flatten(planning_cfg))},
            "controller_node": {"use_sim_time": True, "controller": flat_controller},
        })
        self.ros_args = ["--ros-args", "--params-file", str(file)]
        self.procs = Supervisor(self.logs, self.env)
        self.period = configs.robot.simulation.control_period
        self.began: float | None = None

    def start(self, *names: str) -> None:
        """Starts these nodes (all when none is named) unless they run already."""
        started = {c.name for c in self.procs.children}
        for name, package in self.NODES:
            if (not names or name in names) and name not in started:
                self.began = time.monotonic() if self.began is None else self.began
                self.procs.start_node(package, name, *self.ros_args)

    def ask_for_stacks(self) -> list[str]:
        """After the nodes did not link: asks each for its stacks (into its log); returns those that
        had printed nothing before (a node that hung before its first line: in DDS's start-up, say)."""
        names = [c.name for c in self.procs.children]
        quiet = [name for name in names if not self.procs.output(name).strip()]
        self.procs.dump_stacks(names)
        return quiet

    def stop(self) -> None:
        self.procs.stop_all()

    def run(self, after_start: Callable[[], None] = lambda: None,
            after_loop: Callable[[], None] = lambda: None) -> None:
        """The run; ``after_start()`` once the loop runs (the study imports what it needs after the
        runs then), ``after_loop()`` once it has ended, before the nodes stop (the study starts its
        next run's nodes then)."""
        import rclpy  # noqa: PLC0415
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415
        from lifecycle_msgs.msg import State  # noqa: PLC0415
        from lifecycle_msgs.srv import GetState  # noqa: PLC0415
        from std_srvs.srv import SetBool  # noqa: PLC0415

        from biobiped_ros.executor import retire, spin_until  # noqa: PLC0415

        label, periods, period, procs = self.label, self.periods, self.period, self.procs
        target_ns = int(round(periods * period * 1e9))
        rclpy.init(args=["--ros-args", "-p", "use_sim_time:=false"], domain_id=self.domain)
        monitor = rclpy.create_node("biobiped_hop_monitor")
        latest = {"ns": -1, "matched": False}

        def on_diagnostics(msg: DiagnosticArray) -> None:     # the sim's, every 0.1 s of sim time
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == "biobiped_sim: drives":
                    latest["ns"] = max(latest["ns"], int(round(float(values.get("sim_time", "-1")) * 1e9)))
                elif status.name == "biobiped_sim: commands":
                    latest["matched"] = (int(values.get("command_writers_matched", "0")) >= 1
                                         and int(values.get("state_readers_matched", "0")) >= 1)

        monitor.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
        try:
            self.start()
            get_state = monitor.create_client(GetState, "/controller_node/get_state")
            asked = {"future": None}

            def active() -> bool:       # the controller's lifecycle state, asked again until it is active
                future = asked["future"]
                if future is not None and future.done():
                    if future.result() is not None and future.result().current_state.id == State.PRIMARY_STATE_ACTIVE:
                        return True
                    asked["future"] = future = None
                if future is None and get_state.service_is_ready():
                    asked["future"] = get_state.call_async(GetState.Request())
                return False

            def linked() -> bool:
                # matched, not only listed (the sim's diagnostics count its matched endpoints), and the
                # controller active: a command it sent before either would be lost, and the loop would
                # start with the sim republishing its first state until one arrives (0.2-2.2 s here)
                return latest["matched"] and active()

            deadline = time.monotonic() + self.LINK_TIMEOUT
            while not linked():
                rclpy.spin_once(monitor, timeout_sec=0.05)
                procs.check()
                if time.monotonic() > deadline:
                    quiet = self.ask_for_stacks()
                    raise StudyError(f"{label}: the nodes did not find each other within {self.LINK_TIMEOUT:g} s"
                                     + (f" ({', '.join(quiet)} had printed nothing)" if quiet else "")
                                     + f"; every node's stacks are at the end of its log, in {self.logs}")
            # The sim waits at t = 0 (lockstep) for a command stamped 0, and republishes its state until
            # one comes (a controller that still lost its first command would start the loop all the
            # same), and the sim's bag holds exactly what it published and received.
            resume = monitor.create_client(SetBool, "/sim_node/set_paused")
            while not resume.wait_for_service(timeout_sec=0.1):
                procs.check()
            future = resume.call_async(SetBool.Request(data=False))
            rclpy.spin_until_future_complete(monitor, future, timeout_sec=30)
            start = time.monotonic()
            cpu0 = procs.cpu_seconds()
            after_start()
            watch = {"report": -1.0, "checked": 0.0}

            def finished() -> bool:       # after each message, and every 50 ms; the checks every 0.1 s
                if latest["ns"] >= target_ns:
                    return True
                if time.monotonic() - watch["checked"] < 0.1:
                    return False
                watch["checked"] = time.monotonic()
                procs.check()
                t = max(latest["ns"], 0) * 1e-9
                if t - watch["report"] >= periods * period / 10 or watch["report"] < 0:
                    say(f"{label}: {t:6.2f} s of {periods * period:.2f} s simulated "
                        f"({time.monotonic() - start:.0f} s)")
                    watch["report"] = t
                if time.monotonic() - start > 60 + periods * period * 20:
                    raise StudyError(f"{label}: the lockstep loop stalled at {t:.3f} s of sim time; logs in {self.logs}")
                return False

            spin_until(monitor, finished)     # one executor: rclpy.spin_once per message costs more than one
            wall = time.monotonic() - start
            cpu = {name: (t - cpu0.get(name, 0.0)) / periods * 1e3 for name, t in procs.cpu_seconds().items()}
            say(f"{label}: loop {target_ns * 1e-9:.2f} s of sim time in {wall:.2f} s of wall time: "
                f"{target_ns * 1e-9 / wall:.2f}x real time; CPU per period "
                + ", ".join(f"{name.removesuffix('_node')} {ms:.3f} ms" for name, ms in cpu.items())
                + f" (nodes started and linked in {start - self.began:.1f} s)")
            after_loop()
            # The sim first: it writes what its tap holds and finishes the bag while the controller still
            # acknowledges its last states (stopped the other way round, the sim's publishers wait out
            # their timeout on a departed reader's acknowledgements), the planning node with it; then
            # the controller, whose last safe command a stopped lockstep sim does not need.
            procs.send("sim_node", signal.SIGINT)
            procs.send("planning_node", signal.SIGINT)
            procs.wait("sim_node")
            procs.stop("controller_node", signal.SIGTERM)
        finally:
            procs.stop_all()
            # kept, not destroyed: the study goes on after this run, and destroying the monitor's
            # entities once its peers are gone can deadlock in Fast DDS (biobiped_ros.executor.retire);
            # its participant goes when the process ends
            retire(monitor)
            rclpy.shutdown()


class OverRos(pipeline.RecordedRuns):
    """:class:`biobiped_bringup.pipeline.Runner` over ROS 2: each run a :class:`RosRun` in a domain of
    its own (a private one, then the next two in turn), so that the second run's sim and
    controller start while the first run's nodes stop (their start-up, ~3 s here, overlaps the stop
    and Step 2), and its planning node once the plan is written."""

    def __init__(self, configs: Configs, planning_cfg, controllers: dict, periods: int, bags: pathlib.Path,
                 work: pathlib.Path, plan_path: pathlib.Path, model_based: tuple[str, ...] = ("model_based",)):
        self.bags, self.periods, self.period = bags, periods, configs.model.simulation.control_period
        self.controllers = controllers
        self.plan_path, self.first = plan_path, model_based[0]
        # a private domain, not the workspace's, where a user's nodes may run (biobiped_ros.domains)
        domain = private_domain()
        self.runs = {"open_loop": RosRun(configs, planning_cfg, controllers["open_loop"], periods, bags / "open_loop",
                                         "open_loop", work, "excitation", domain=domain)}
        # each model-based run in the next domain (alternating, so that two in a row never share one)
        for k, name in enumerate(model_based):
            self.runs[name] = RosRun(configs, planning_cfg, controllers.get(name, controllers["model_based"]), periods,
                                     bags / name, name, work, "file", str(pipeline.plan_file(plan_path, name)),
                                     domain=domain + 1 + k % 2)

    def run(self, name: str, trajectory) -> None:
        if name == "open_loop":
            # What this process needs after the runs (MuJoCo, numba's kernels, SciPy: ~1.9 s of CPU
            # here) is imported while run 1's loop runs, which leaves a core part-idle: not while its
            # nodes start, each of them importing the same on two cores.
            importer = threading.Thread(target=lambda: [importlib.import_module(n) for n in AFTER_THE_RUNS],
                                        name="imports", daemon=True)
            self.runs["open_loop"].run(after_start=importer.start,
                                       after_loop=lambda: self.runs[self.first].start("sim_node", "controller_node"))
            importer.join()
        else:
            trajectory.save(pipeline.plan_file(self.plan_path, name))   # what its planning node publishes
            self.runs[name].run()

    def stop(self) -> None:
        for run in self.runs.values():
            run.stop()


# ----------------------------------------------------------------------------- the study
#: the modules the study uses after its runs (imported during run 1's loop on the ROS path)
AFTER_THE_RUNS = ("biobiped_bringup.metrics", "biobiped_bringup.report", "biobiped_data.runs",
                  "biobiped_planning.excitation", "biobiped_planning.reference", "biobiped_planning.steps",
                  "biobiped_sim.plant")

def run_study(cycles: int = 10, frequency: float = 2.0, config: str | None = None, overrides=(),
              out: str | None = None, in_process: bool = False, root: pathlib.Path | None = None,
              plant_overrides=(), model_overrides=(), ideal: bool = False, sensors: str = "ideal",
              reference: str = "all", robot: str | None = None) -> dict:
    """The study. ``overrides`` (``--set``) change the robot and the model, ``plant_overrides``
    (``--plant-set``) the simulated robot only, ``model_overrides`` (``--model-set``) the planner's
    and controller's model only; ``ideal``: the robot is the model (no unmodelled physics, no drive
    current limit); ``sensors``: ``ideal`` (exact) or ``robot`` (the robot's encoders); ``reference``:
    what the model-based plan is made from (:func:`biobiped_bringup.pipeline.make_plan`) — ``paper``
    (the default: the simulator's own q and tau_e,J of run 1, Step 2 only: the paper's experiment, the
    one route that reads the simulator's truth), ``positions`` (run 1's joint angles alone: Step 1
    with ``planning.step1.method``, then Step 2) or ``replay`` (run 1's measured joint angles and the
    driver's tau_e,J estimate from its measured motor angles, Step 2 only: with the planner's own
    model a replay of run 1's motor angles, the baseline), or ``all`` (the default: the three side by
    side, ``paper`` the study's own — its ``model_based`` run, Table 2 and the headline figures)."""

    root = pathlib.Path(root or os.getcwd())
    if cycles < 2:
        raise StudyError("--cycles must be at least 2 (the first cycle is a transient and is not evaluated)")
    if not frequency > 0:
        raise StudyError("--frequency must be positive")
    if reference not in (*REFERENCES, "all"):
        raise StudyError(f"--reference {reference!r}: valid are {', '.join(REFERENCES)}, all")
    references = REFERENCES if reference == "all" else (reference,)
    names = {ref: pipeline.run_name(ref, k == 0) for k, ref in enumerate(references)}
    both, node_overrides = split_overrides(overrides)
    try:
        for flag, given in (("--plant-set", plant_overrides), ("--model-set", model_overrides)):
            nodes = [o for o in given if o.startswith(("planning.", "controller."))]
            if nodes:
                raise params.ConfigError(f"{flag} {nodes[0]}: planning.* and controller.* keys go with --set")
        configs = robot_and_model(config, both, plant_overrides, model_overrides, ideal, sensors, robot)
        plant_config = configs.model
        planning_cfg = planning_config(config, node_overrides, frequency, cycles)
        open_cfg = controller_config(config, "pd", node_overrides)
        model_cfg = controller_config(config, "feedforward_pd", node_overrides)
    except ValueError as err:
        raise StudyError(str(err)) from None
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    if out:
        out_dir = pathlib.Path(out)
        bags_dir = out_dir / "bags"
    else:
        out_dir = root / "runs" / f"hop-{stamp}"
        bags_dir = root / "bags" / f"hop-{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    bags_dir.mkdir(parents=True, exist_ok=True)
    bags = {r: bags_dir / r for r in ("open_loop", *names.values())}
    for path in bags.values():
        if path.exists():
            raise StudyError(f"{path} exists already; choose another --out")
    period = plant_config.simulation.control_period
    periods = int(round(cycles / frequency / period))
    say(f"{cycles} cycles at {frequency:g} Hz ({periods} control periods), "
        f"{'in process' if in_process else 'over ROS 2 (lockstep, separate processes)'}; output {out_dir}")
    say(f"conditions: {conditions_text(configs)}")

    t0 = time.monotonic()
    plan_path = out_dir / "model_based_plan.npz"
    controllers = {"open_loop": open_cfg, "model_based": model_cfg}
    if in_process:
        runner = pipeline.InProcess(configs.robot, configs.model, planning_cfg, frequency, cycles, bags=bags_dir,
                                    controllers=controllers, plan_path=plan_path,
                                    label=lambda name: name.replace("_", " "))
    else:
        runner = OverRos(configs, planning_cfg, controllers, periods, bags_dir, out_dir, plan_path,
                         tuple(names.values()))

    def on_plan(plan) -> None:
        for note in plan.notes:
            say(f"  plan: {note}")
        for violation in plan.violations[:10]:
            say(f"  plan clamped: {violation}")

    try:
        outcome = pipeline.hop(runner, plant_config, planning_cfg, references, on_plan=on_plan, say=say)
    except (pipeline.PipelineError, BagError, ProcessError, ExecutableNotFound) as err:
        raise StudyError(str(err)) from None
    finally:
        if not in_process:
            runner.stop()                    # a run that failed leaves nothing running
    from biobiped_bringup import metrics as m  # noqa: PLC0415
    from biobiped_bringup.report import write_report  # noqa: PLC0415

    say("metrics from the bags")
    plan = outcome.plan
    runs = {"open_loop": outcome.open_loop, "model_based": outcome.model_based}
    result = {
        "runs": {r: {"bag": str(bags[r]), **m.run_metrics(runs[r], frequency, cycles)} for r in RUNS},
        "table2": m.table2(runs["open_loop"], runs["model_based"], frequency),
        "paper_table2": m.PAPER_TABLE2,
        "paper": {"duty_factor": m.PAPER_DUTY_FACTOR, "hop_height_m": m.PAPER_HOP_HEIGHT_M},
        "drives": {r: m.drive_figures(runs[r]) for r in RUNS},
        "slack": {r: m.slack_events(runs[r]) for r in RUNS},
        "limits": {"supply_voltage_V": plant_config.motor.supply_voltage,
                   "current_limit_A": model_cfg.limits.current},
        "plan_violations": [str(v) for v in plan.violations],
        "plan_notes": list(plan.notes),
        "plan_from": {"reference": references[0], "step1": _step1_text(references[0], planning_cfg)},
        "routes": {ref: {"bag": str(bags[names[ref]]), "plan": str(pipeline.plan_file(plan_path, names[ref])),
                         "step1": _step1_text(ref, planning_cfg),
                         **m.run_metrics(run, frequency, cycles),
                         "table2": m.table2(runs["open_loop"], run, frequency),
                         "plan_violations": len(route_plan.violations),
                         "plan_notes": list(route_plan.notes)}
                   for ref, (route_plan, run) in outcome.routes.items()},
        "refused_routes": dict(outcome.refused),
        "execution": "in_process" if in_process else "ros",
        "conditions": {"physics": configs.physics, "robot": configs.physics, "sensors": configs.sensors,
                       "text": conditions_text(configs),
                       "metrics_from": runs["open_loop"].source},
        "robot_differs_from_model": configs.differences(),
        "robot_only": configs.robot_only(),
        "robot": params.flatten(configs.robot),
        "model": params.flatten(configs.model),
        "wall_time_s": round(time.monotonic() - t0, 1),
    }
    (out_dir / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_report(out_dir, result, runs, frequency, configs.robot)
    print_summary(result, out_dir)
    return result


def _step1_text(reference: str, planning_cfg) -> str:
    return (planning_cfg.step1.method if reference == "positions" else
            "none (the simulator's own tau_e,J of run 1: the paper's experiment)" if reference == "paper"
            else "none (the driver's tau_e,J estimate from run 1's measured angles)")


def print_summary(result: dict, out_dir: pathlib.Path) -> None:
    r = result["runs"]
    lines = ["", "BioBiped1 hopping in place — open loop vs model based", "",
             f"{'':22s}{'open loop':>12s}{'model based':>14s}{'paper':>10s}",
             f"{'duty factor':22s}{r['open_loop']['duty_factor']:12.3f}{r['model_based']['duty_factor']:14.3f}"
             f"{result['paper']['duty_factor']:10.3f}",
             f"{'hop height [m]':22s}{r['open_loop']['hop_height_m']:12.3f}{r['model_based']['hop_height_m']:14.3f}"
             f"{result['paper']['hop_height_m']:10.3f}",
             f"{'electrical energy [J]':22s}{r['open_loop']['electrical_energy_J']:12.1f}"
             f"{r['model_based']['electrical_energy_J']:14.1f}{'':>10s}", "",
             "Table 2 (model based minus open loop, left leg)   this model | paper",
             f"{'':14s}{'hip':>16s}{'knee':>16s}{'ankle':>16s}"]
    units = {"sigma_q_deg": "sigma_q [deg]", "sigma_theta_deg": "sigma_th [deg]", "sigma_u_V": "sigma_u [V]",
             "sigma_i_A": "sigma_i [A]"}
    for key, label in units.items():
        ours, paper = result["table2"][key], result["paper_table2"][key]
        lines.append(f"{label:14s}" + "".join(f"{ours[j]:8.3f} |{paper[j]:6.3f}" for j in ("hip", "knee", "ankle")))
    if len(result["routes"]) > 1:
        lines += ["", "Plan routes side by side (model-based runs; sigma_q hip / knee / ankle [deg], energy vs open loop)"]
        e_open = r["open_loop"]["electrical_energy_J"]
        for ref, route in result["routes"].items():
            q = route["table2"]["sigma_q_deg"]
            lines.append(f"  {ref:10s} duty {route['duty_factor']:.3f}  hop {route['hop_height_m']:.3f} m  sigma_q "
                         f"{q['hip']:.3f} / {q['knee']:.3f} / {q['ankle']:.3f}  energy "
                         f"{route['electrical_energy_J'] / e_open:.3f}x")
    for ref, why in result.get("refused_routes", {}).items():
        lines.append(f"  {ref:10s} not run: {why}")
    lines += ["", f"report: {out_dir / 'report.md'} (one page with the plots and videos: {out_dir / 'report.html'})",
              f"metrics: {out_dir / 'metrics.json'}",
              f"bags: {result['runs']['open_loop']['bag']}, {result['runs']['model_based']['bag']}"]
    print("\n".join(lines), flush=True)
