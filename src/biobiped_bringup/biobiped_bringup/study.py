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

import dataclasses
import importlib
import json
import os
import pathlib
import random
import signal
import subprocess
import threading
import time
from collections.abc import Callable

import yaml

from biobiped_bringup.bags import TOPICS, BagError
from biobiped_model import params
from biobiped_model.config import ROBOT_ONLY, ROBOT_SENSORS, PlantConfig, default_config_path, load_plant_config

RUNS = ("open_loop", "model_based")
REFERENCES = ("recorded", "positions")   # what the model-based plan is made from (run_study)


class StudyError(RuntimeError):
    """The study could not run; the message says where it stopped."""


def say(text: str) -> None:
    print(f"[hop] {text}", flush=True)


# ----------------------------------------------------------------------------- configuration
def split_overrides(overrides) -> tuple[list[str], list[str]]:
    plant = [o for o in overrides if not o.startswith(("planning.", "controller."))]
    rest = [o for o in overrides if o.startswith(("planning.", "controller."))]
    return plant, rest


@dataclasses.dataclass(frozen=True)
class Configs:
    """The simulated robot (truth) and the model the planner and controller use: one schema."""

    robot: PlantConfig
    model: PlantConfig
    physics: str          # "paper": the robot's unmodelled physics on; "ideal": the robot is the model
    sensors: str          # "ideal": exact; "robot": the robot's encoders (ROBOT_SENSORS)

    def differences(self) -> dict[str, dict]:
        """Every dotted key where the robot differs from the model: {key: {robot, model}}."""
        robot, model = params.flatten(self.robot), params.flatten(self.model)
        return {k: {"robot": robot[k], "model": model[k]} for k in robot if robot[k] != model[k]}


def robot_and_model(config: str | None, both=(), robot_only=(), model_only=(), ideal: bool = False,
                    sensors: str = "ideal") -> Configs:
    """The robot and the model from the params file (section ``/**``), ``--set`` on both,
    ``--plant-set`` on the robot only and ``--model-set`` on the model only; ``ideal``: the robot
    without unmodelled physics or current limit; ``sensors`` ``robot``: the robot's encoders.

    Raises:
        ConfigError: a bad key or value, or a robot-only key (unmodelled, drive, sensors) given to the model.
    """
    if sensors not in ("ideal", "robot"):
        raise params.ConfigError(f"--sensors {sensors!r}; valid: ideal, robot")
    for text in model_only:
        key = params.parse_override(text)[0]
        if key.split(".")[0] in ROBOT_ONLY:
            raise params.ConfigError(f"--model-set {text}: {key} is the simulated robot's only (the model has no "
                                     f"{key.split('.')[0]}); use --plant-set")
    base = load_plant_config(config, both)
    model = params.override(base, model_only, "--model-set:")
    robot = base.ideal() if ideal else base
    if sensors == "robot":
        robot = robot.replace(**ROBOT_SENSORS)
    robot = params.override(robot, robot_only, "--plant-set:")
    return Configs(robot, model, "ideal" if ideal else "paper", sensors)


def conditions_text(configs: Configs) -> str:
    """One line naming the conditions a study ran under."""
    physics = {"paper": "the robot's unmodelled physics on (joint and cable damping, gearbox and hip friction, "
                        "drive current limit), which the planner's inverse neglects, as in the paper",
               "ideal": "the robot is the model (no unmodelled physics, no drive current limit)"}.get(
        configs.physics, configs.physics)
    sensors = {"ideal": "exact sensors", "robot": "the robot's encoders (grid, noise, latency)"}.get(
        configs.sensors, configs.sensors)
    other = [k for k in configs.differences() if k.split(".")[0] not in ROBOT_ONLY]
    errors = f"; parameter errors in {', '.join(other)}" if other else ""
    return f"{physics}; {sensors}{errors}"


def node_config(cls, config: str | None, node: str, key: str, overrides):
    """``cls`` from the ``node`` section's ``key`` subtree of the params file (the values the node
    itself would read), with the ``--set key.x=...`` overrides on top."""
    path = default_config_path() if config is None else config
    section = params.read_params_file(path, node).get(key, {})
    if not isinstance(section, dict):
        raise params.ConfigError(f"{path}: {node}.ros__parameters.{key} must be a mapping")
    own = [o[len(key) + 1:] for o in overrides if o.startswith(key + ".")]
    try:
        return params.load(cls, None, own, values=section)
    except params.ConfigError as err:
        raise params.ConfigError(f"{path} ({node}) / --set {key}: {str(err).removeprefix('config: ')}") from None


def planning_config(config: str | None, overrides, frequency: float, cycles: int):
    from biobiped_planning.config import PlanningConfig  # noqa: PLC0415

    cfg = node_config(PlanningConfig, config, "planning_node", "planning", overrides)
    return dataclasses.replace(cfg, excitation=dataclasses.replace(cfg.excitation, frequency=frequency, cycles=cycles))


def controller_config(config: str | None, mode: str, overrides):
    from biobiped_control.config import ControllerConfig  # noqa: PLC0415

    cfg = node_config(ControllerConfig, config, "controller_node", "controller", overrides)
    return dataclasses.replace(cfg, mode=mode)


# ----------------------------------------------------------------------------- in-process runs
def run_in_process(configs: Configs | PlantConfig, trajectory, controller_cfg, periods: int, bag: pathlib.Path,
                   label: str):
    """Closes the loop robot <-> controller here (:func:`run_closed_loop`, the robot's sensors in
    between), writing the bag the ROS path's recorder writes; returns the run's samples. A single
    PlantConfig is the robot and the model at once."""
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from biobiped_bringup.bags import BagWriter, rosbags_qos  # noqa: PLC0415
    from biobiped_bringup.closed_loop import run_closed_loop  # noqa: PLC0415
    from biobiped_bringup.recorder import qos_for  # noqa: PLC0415
    from biobiped_control.controller import Controller  # noqa: PLC0415
    from biobiped_ros import qos  # noqa: PLC0415
    from biobiped_ros.bag_writer import SCENE_TOPIC, SCENE_TOPICS  # noqa: PLC0415
    from biobiped_ros.messages import STATE_TOPICS, StateMessages, msg_from_command  # noqa: PLC0415
    from biobiped_ros.trajectory_msgs import to_msg  # noqa: PLC0415
    from biobiped_sim.plant import Plant  # noqa: PLC0415
    from biobiped_sim.scene import SCENE_RATE, RobotScene, scene_periods  # noqa: PLC0415
    from biobiped_sim.sensors import Sensors  # noqa: PLC0415

    if isinstance(configs, PlantConfig):
        configs = Configs(configs, configs, "as given", "as given")
    plant = Plant(configs.robot)
    plant.reset("q_flex")
    messages = StateMessages(plant)
    sensors = Sensors(configs.robot, configs.model, plant.readout_layout())
    controller = Controller(controller_cfg, configs.model, trajectory)
    topics = {t: ty for t, ty in TOPICS.items() if t != "/diagnostics"}
    writer = BagWriter(bag, {**topics, **SCENE_TOPICS},
                       {**{t: rosbags_qos(qos_for(t)) for t in topics}, SCENE_TOPIC: rosbags_qos(qos.STATE)})
    period = configs.robot.simulation.control_period
    every = max(1, periods // 10)
    scene, scene_every = RobotScene(plant.model), scene_periods(SCENE_RATE, period)
    layout, structures = plant.readout_layout(), plant.index.structure_names

    def on_state(ns: int, truth, measured) -> None:
        for name, data in messages.serialize(ns, measured, truth).items():       # serialized, in the sim's order
            writer.write(STATE_TOPICS[name][0], ns, data)
        if (ns // int(round(period * 1e9))) % scene_every == 0:                  # the sim node's scenes, as its tap
            writer.write(SCENE_TOPIC, ns, scene.from_readout(plant.data, truth, layout, structures, ns))

    def on_command(ns: int, command, fault: str) -> None:
        writer.write("/biobiped/motor_commands", ns, serialize_message(msg_from_command(command, ns)))

    def progress(k: int) -> None:
        if k % every == 0:
            say(f"{label}: {k * period:6.2f} s of {periods * period:.2f} s simulated")

    try:
        writer.write("/biobiped/trajectory", 0, serialize_message(to_msg(trajectory)))
        return run_closed_loop(plant, controller, periods, sensors=sensors, on_state=on_state,
                               on_command=on_command, progress=progress)
    finally:
        writer.close()


# ----------------------------------------------------------------------------- runs over ROS
class Processes:
    """Child processes of one run, with logs; stopped in reverse order."""

    def __init__(self, logs: pathlib.Path, env: dict):
        self.logs = logs
        self.env = env
        self.children: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.logs / f"{name}.log", "w")  # noqa: SIM115  (closed with the process)
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=self.env)
        self.children.append((name, proc))
        return proc

    def check(self) -> None:
        for name, proc in self.children:
            if proc.poll() is not None:
                tail = (self.logs / f"{name}.log").read_text()[-2000:]
                raise StudyError(f"{name} exited with code {proc.returncode}; its log ends:\n{tail}")

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system) each running child has used so far [s]."""
        import psutil  # noqa: PLC0415

        out = {}
        for name, proc in self.children:
            try:
                times = psutil.Process(proc.pid).cpu_times()
            except psutil.Error:          # exited meanwhile: check() says so
                continue
            out[name] = times.user + times.system
        return out

    def send(self, name: str, sig) -> None:
        """Sends ``sig`` to the child ``name`` if it runs, without waiting."""
        for n, proc in self.children:
            if n == name and proc.poll() is None:
                proc.send_signal(sig)

    def wait(self, name: str, timeout: float = 30.0) -> None:
        """Waits for the child ``name`` to exit (signalled already); killed after ``timeout``."""
        self.stop(name, None, timeout)

    def stop(self, name: str, sig=signal.SIGINT, timeout: float = 30.0) -> None:
        for n, proc in self.children:
            if n == name and proc.poll() is None:
                if sig is not None:
                    proc.send_signal(sig)
                try:
                    proc.wait(timeout=timeout)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()

    def stop_all(self) -> None:
        for name, _ in reversed(self.children):
            self.stop(name, signal.SIGINT, timeout=15.0)


def params_file(path: pathlib.Path, model: PlantConfig, sections: dict) -> pathlib.Path:
    """A ROS params file with the model in ``/**`` (every key, resolved) and node sections."""
    doc = {"/**": {"ros__parameters": params.unflatten(params.flatten(model))}}
    for node, values in sections.items():
        doc[node] = {"ros__parameters": values}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class RosRun:
    """One run of the study over ROS 2: sim_node (lockstep, recording its bag), planning_node and
    controller_node as child processes in a ROS domain of their own, and this process watching the
    sim's diagnostics. :meth:`start` starts nodes (all, or some ahead of time: the next run's sim and
    controller start while this one stops, in their own domain so that nothing crosses); :meth:`run`
    starts what is not running yet, waits for the nodes to link, runs the loop to its end, stops the
    nodes and prints the loop's speed and its CPU per control period."""

    NODES = (("planning_node", "biobiped_planning"), ("controller_node", "biobiped_control"),
             ("sim_node", "biobiped_sim"))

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
        self.procs = Processes(self.logs, self.env)
        self.period = configs.robot.simulation.control_period
        self.began: float | None = None

    def start(self, *names: str) -> None:
        """Starts these nodes (all when none is named) unless they run already."""
        from biobiped_ros.executables import resolve_executable  # noqa: PLC0415

        running = {n for n, _ in self.procs.children}
        for name, package in self.NODES:
            if (not names or name in names) and name not in running:
                self.began = time.monotonic() if self.began is None else self.began
                self.procs.start(name, [str(resolve_executable(package, name)), *self.ros_args])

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

        from biobiped_ros.ros_params import spin_until  # noqa: PLC0415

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

            deadline = time.monotonic() + 90
            while not linked():
                rclpy.spin_once(monitor, timeout_sec=0.05)
                procs.check()
                if time.monotonic() > deadline:
                    raise StudyError(f"{label}: the nodes did not find each other within 90 s; logs in {self.logs}")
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
            monitor.destroy_node()
            rclpy.shutdown()


# ----------------------------------------------------------------------------- the study
#: the modules the study uses after its runs (imported during run 1's loop on the ROS path)
AFTER_THE_RUNS = ("biobiped_bringup.metrics", "biobiped_bringup.report", "biobiped_bringup.runs",
                  "biobiped_planning.excitation", "biobiped_planning.reference", "biobiped_planning.steps",
                  "biobiped_sim.plant")

def run_study(cycles: int = 10, frequency: float = 2.0, config: str | None = None, overrides=(),
              out: str | None = None, in_process: bool = False, root: pathlib.Path | None = None,
              plant_overrides=(), model_overrides=(), ideal: bool = False, sensors: str = "ideal",
              reference: str = "recorded") -> dict:
    """The study. ``overrides`` (``--set``) change the robot and the model, ``plant_overrides``
    (``--plant-set``) the simulated robot only, ``model_overrides`` (``--model-set``) the planner's
    and controller's model only; ``ideal``: the robot is the model (no unmodelled physics, no drive
    current limit); ``sensors``: ``ideal`` (exact) or ``robot`` (the robot's encoders); ``reference``:
    what the model-based plan is made from — ``recorded`` (run 1's joint angles and tau_e,J, Step 2
    only: the paper's route) or ``positions`` (run 1's joint angles alone: Step 1 with
    ``planning.step1.method``, then Step 2)."""

    root = pathlib.Path(root or os.getcwd())
    if cycles < 2:
        raise StudyError("--cycles must be at least 2 (the first cycle is a transient and is not evaluated)")
    if not frequency > 0:
        raise StudyError("--frequency must be positive")
    if reference not in REFERENCES:
        raise StudyError(f"--reference {reference!r}: valid are {', '.join(REFERENCES)}")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(120, 199)))
    both, node_overrides = split_overrides(overrides)
    try:
        for flag, given in (("--plant-set", plant_overrides), ("--model-set", model_overrides)):
            nodes = [o for o in given if o.startswith(("planning.", "controller."))]
            if nodes:
                raise params.ConfigError(f"{flag} {nodes[0]}: planning.* and controller.* keys go with --set")
        configs = robot_and_model(config, both, plant_overrides, model_overrides, ideal, sensors)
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
    bags = {r: bags_dir / r for r in RUNS}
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
    runs_over_ros: dict[str, RosRun] = {}
    if not in_process:
        # Each run in a domain of its own: the second run's sim and controller start while the first
        # run's nodes stop (their start-up, ~3 s here, overlaps the stop and Step 2), and its planning
        # node once the plan is written.
        domain = int(os.environ["ROS_DOMAIN_ID"])
        runs_over_ros = {
            "open_loop": RosRun(configs, planning_cfg, open_cfg, periods, bags["open_loop"], "open_loop", out_dir,
                                "excitation", domain=domain),
            "model_based": RosRun(configs, planning_cfg, model_cfg, periods, bags["model_based"], "model_based",
                                  out_dir, "file", str(plan_path), domain=domain + 1 if domain < 232 else domain - 1),
        }
        # What this process needs after the runs (MuJoCo, numba's kernels, SciPy: ~1.9 s of CPU here)
        # is imported while run 1's loop runs, which leaves a core part-idle: not while its nodes
        # start, each of them importing the same on two cores.
        importer = threading.Thread(target=lambda: [importlib.import_module(n) for n in AFTER_THE_RUNS],
                                    name="imports", daemon=True)
    try:
        say("run 1/2: open-loop excitation (PD tracking of sinusoidal motor positions)")
        if not in_process:
            runs_over_ros["open_loop"].run(
                after_start=importer.start,
                after_loop=lambda: runs_over_ros["model_based"].start("sim_node", "controller_node"))
            importer.join()
        from biobiped_bringup import metrics as m  # noqa: PLC0415
        from biobiped_bringup.report import write_report  # noqa: PLC0415
        from biobiped_bringup.runs import load_run  # noqa: PLC0415
        from biobiped_planning.excitation import excitation  # noqa: PLC0415
        from biobiped_planning.reference import JointReference, from_bag  # noqa: PLC0415
        from biobiped_planning.steps import plan as make_plan  # noqa: PLC0415
        from biobiped_sim.plant import Plant  # noqa: PLC0415

        if in_process:
            pattern = excitation(Plant(plant_config), frequency, cycles, planning_cfg.excitation.phase)
            run_in_process(configs, pattern, open_cfg, periods, bags["open_loop"], "open loop")
        if reference == "recorded":
            say("Step 2 on run 1's bag (its measured joint angles and the driver's tau_e,J estimate, /joint_states)")
        else:
            say(f"Steps 1 ({planning_cfg.step1.method}) and 2 on run 1's joint angles alone (/joint_states positions)")
        try:
            # Exactly the planned run: a controller stopped a period late leaves one more state in the
            # bag, and the zero-phase filters would carry it into every sample of the plan.
            recorded = from_bag(bags["open_loop"]).until(periods * period)
            if reference == "positions":
                recorded = JointReference(recorded.time, recorded.position, None, f"{recorded.source} (positions only)")
            plan = make_plan(recorded, plant_config, planning_cfg)
        except (ValueError, BagError) as err:
            raise StudyError(f"planning on {bags['open_loop']}: {err}") from None
        plan.save(plan_path)
        for violation in plan.violations[:10]:
            say(f"  plan clamped: {violation}")
        say("run 2/2: model-based feedforward + PD")
        if in_process:
            run_in_process(configs, plan, model_cfg, periods, bags["model_based"], "model based")
        else:
            runs_over_ros["model_based"].run()
    finally:
        for run in runs_over_ros.values():      # a run that failed leaves nothing running
            run.stop()

    say("metrics from the bags")
    try:
        runs = {r: load_run(bags[r], periods * period) for r in RUNS}
        for r, run in runs.items():
            if run.stamps.size != periods + 1:
                raise BagError(f"{bags[r]}: {run.stamps.size} complete control periods, expected {periods + 1}")
    except BagError as err:
        raise StudyError(str(err)) from None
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
        "plan_from": {"reference": reference,
                      "step1": planning_cfg.step1.method if reference == "positions" else "none (recorded tau_e,J)"},
        "execution": "in_process" if in_process else "ros",
        "conditions": {"physics": configs.physics, "sensors": configs.sensors, "text": conditions_text(configs),
                       "metrics_from": runs["open_loop"].source},
        "robot_differs_from_model": configs.differences(),
        "robot": params.flatten(configs.robot),
        "model": params.flatten(configs.model),
        "wall_time_s": round(time.monotonic() - t0, 1),
    }
    (out_dir / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_report(out_dir, result, runs, frequency, configs.robot)
    print_summary(result, out_dir)
    return result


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
    lines += ["", f"report: {out_dir / 'report.md'}", f"metrics: {out_dir / 'metrics.json'}",
              f"bags: {result['runs']['open_loop']['bag']}, {result['runs']['model_based']['bag']}"]
    print("\n".join(lines), flush=True)
