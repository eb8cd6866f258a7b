"""The study's sequence, written once: open loop → plan → model-based run.

:func:`hop` runs it over a :class:`Runner`, which says how a run is executed and what it leaves:

- :class:`InProcess` closes the loop in this process (:func:`biobiped_bringup.closed_loop.run_closed_loop`),
  without bags (design studies, robustness, calibration) or writing the bags the ROS path writes
  (the study's ``--in-process``);
- :class:`biobiped_bringup.study.OverRos` runs each run as sim, planner and controller processes.

The study (:func:`biobiped_bringup.study.run_study`), the design studies
(:func:`biobiped_design.design.evaluate`, ``sweep``), the Monte Carlo (``robustness``) and
``scripts/calibrate.py`` all call :func:`hop`; what they differ in is the runner and what they read
of the result (:func:`hop_figures` for the rows of a design study).
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from typing import Protocol

from biobiped_bringup.configs import Configs, controller_config
from biobiped_bringup.errors import BringupError
from biobiped_data.bags import BagError
from biobiped_data.topics import TOPICS
from biobiped_model.config import PlantConfig

RUNS = ("open_loop", "model_based")
REFERENCES = ("paper", "positions", "replay")   # what the model-based plan is made from (:func:`make_plan`); the first is the default


def run_name(reference: str, first: bool) -> str:
    """The model-based run of a plan route: ``model_based`` for the study's own (the first it
    runs), ``model_based_<route>`` for any other it runs beside it."""
    return "model_based" if first else f"model_based_{reference}"


def say(text: str) -> None:
    """A progress line of a study."""
    print(f"[hop] {text}", flush=True)


TRUTH_TOPIC = "/biobiped/ground_truth/joint_states"     # the simulator's exact q and tau_e,J


class PipelineError(BringupError, RuntimeError):
    """A run or its plan failed; the message says which and why."""


class Runner(Protocol):
    """Executes the study's runs on one robot and reads back what they left."""

    controllers: dict        # the controller config per run name ("model_based" for any other model-based run)

    def run(self, name: str, trajectory) -> None:
        """Runs ``name`` (one of :data:`RUNS`): the excitation when ``trajectory`` is None, else that plan."""

    def recording(self, name: str):
        """What the robot's sensors recorded of run ``name`` (measured joint angles and the driver's
        tau_e,J estimate), as a :class:`biobiped_planning.reference.JointReference`."""

    def truth(self, name: str):
        """The simulator's own joint angles and elastic joint torques of run ``name`` (its ground
        truth: only the ``paper`` route reads it), as a JointReference."""

    def samples(self, name: str):
        """Run ``name``'s samples, a :class:`biobiped_data.runs.Run`."""

    def where(self, name: str) -> str:
        """Where run ``name`` is recorded (for messages)."""


@dataclasses.dataclass
class Hop:
    """What :func:`hop` made: both runs' samples and the plan between them (the first route's), and
    every route's plan and model-based run (``routes``: {route: (plan, run)})."""

    open_loop: object            # biobiped_data.runs.Run
    plan: object                 # biobiped_model.trajectory.MotorTrajectory
    model_based: object          # biobiped_data.runs.Run
    routes: dict = dataclasses.field(default_factory=dict)
    refused: dict = dataclasses.field(default_factory=dict)   # {route: why the controller refused its plan}


def plan_source(reference: str) -> str:
    """What route ``reference`` plans from: the runner's ``truth`` of run 1 (``paper``: the
    simulator's own q and tau_e,J) or its ``recording`` (what the robot's sensors showed)."""
    return "truth" if reference == "paper" else "recording"


def make_plan(recorded, model: PlantConfig, planning, reference: str = "paper"):
    """The model-based plan from run 1: Step 2 on its q and tau_e,J (``paper``: the simulator's own,
    the paper's experiment; ``replay``: its /joint_states, whose tau_e,J is the driver's estimate from
    the measured motor angles, so that Step 2 with the planner's own model gives back those angles — a
    replay, kept as a baseline), or Steps 1–2 on its joint angles alone (``positions``)."""
    from biobiped_planning.reference import JointReference  # noqa: PLC0415
    from biobiped_planning.steps import plan  # noqa: PLC0415

    if reference not in REFERENCES:
        raise PipelineError(f"reference {reference!r}: valid are {', '.join(REFERENCES)}")
    if reference == "positions":
        recorded = JointReference(recorded.time, recorded.position, None, f"{recorded.source} (positions only)")
    return plan(recorded, model, planning)


def hop(runner: Runner, model: PlantConfig, planning, references: str | tuple[str, ...] = "paper",
        on_plan: Callable[[object], None] = lambda plan: None, say: Callable[[str], None] = lambda text: None) -> Hop:
    """Run 1 (the open-loop excitation), then per plan route (``references``, one or several of
    :data:`REFERENCES`) the plan from run 1 (:func:`make_plan`; the planner's ``model``) and its
    model-based run (feedforward + PD; :func:`run_name`). ``on_plan(plan)`` before each."""
    references = (references,) if isinstance(references, str) else tuple(references)
    for reference in references:
        if reference not in REFERENCES:
            raise PipelineError(f"reference {reference!r}: valid are {', '.join(REFERENCES)}")
    total = 1 + len(references)
    say(f"run 1/{total}: open-loop excitation (PD tracking of sinusoidal motor positions)")
    runner.run("open_loop", None)
    routes, sources, refused = {}, {}, {}    # run 1's truth and recording, each read once
    for k, reference in enumerate(references):
        if reference == "replay":
            say("Step 2 on run 1's /joint_states (measured angles, the driver's tau_e,J estimate from the measured "
                "motor angles): a replay of run 1's motor angles, the baseline")
        elif reference == "paper":
            say("Step 2 on run 1's q and tau_e,J from the simulator itself (its ground truth), as the paper's study "
                "does")
        else:
            say(f"Steps 1 ({planning.step1.method}) and 2 on run 1's joint angles alone (/joint_states positions)")
        try:
            kind = plan_source(reference)
            if kind not in sources:
                sources[kind] = getattr(runner, kind)("open_loop")
            plan = make_plan(sources[kind], model, planning, reference)
        except (ValueError, BagError) as err:
            raise PipelineError(f"planning on {runner.where('open_loop')}: {err}") from None
        on_plan(plan)
        name = run_name(reference, k == 0)
        problem = refusal(runner, name, plan)
        if problem is not None:
            if k == 0:
                raise PipelineError(f"the {reference} route's plan: {problem}")
            say(f"run {k + 2}/{total}: the {reference} route's plan is refused by the controller: {problem}")
            refused[reference] = problem
            continue
        say(f"run {k + 2}/{total}: model-based feedforward + PD ({reference} route)")
        runner.run(name, plan)
        routes[reference] = (plan, runner.samples(name))
    first = routes[references[0]]
    return Hop(runner.samples("open_loop"), first[0], first[1], routes, refused)


def refusal(runner: Runner, name: str, plan) -> str | None:
    """Why run ``name``'s controller will refuse ``plan`` (:class:`biobiped_control.controller.PlanRefused`,
    checked here so that a run over ROS is not started to be refused), or None."""
    from biobiped_model.trajectory import demand_problem  # noqa: PLC0415

    limits = runner.controllers.get(name, runner.controllers["model_based"]).limits
    problem = demand_problem(plan, limits.current, limits.plan_current_multiple)
    return None if problem is None else f"plan refused: {problem}"


def plan_file(first: pathlib.Path, name: str) -> pathlib.Path:
    """Where run ``name``'s plan is saved, ``first`` being the first route's (``model_based``)."""
    return first if name == "model_based" else first.with_name(f"{name}_plan.npz")


class RecordedRuns:
    """What a runner that records each run as a bag (``bags/<run>``) reads back from it."""

    bags: pathlib.Path | None
    periods: int
    period: float

    @property
    def duration(self) -> float:
        return self.periods * self.period

    def where(self, name: str) -> str:
        return str(self.bags / name)

    def recording(self, name: str):
        from biobiped_planning.reference import from_bag  # noqa: PLC0415

        # Exactly the planned run: a controller stopped a period late leaves one more state in the
        # bag, and the zero-phase filters would carry it into every sample of the plan.
        return from_bag(self.bags / name).until(self.duration)

    def truth(self, name: str):
        from biobiped_planning.reference import from_bag  # noqa: PLC0415

        return from_bag(self.bags / name, TRUTH_TOPIC).until(self.duration)

    def samples(self, name: str):
        return read_samples(self.bags / name, self.duration, self.periods)


class InProcess(RecordedRuns):
    """The runs in this process: ``robot`` simulated, ``model`` the planner's and controller's, the
    robot's sensors between them, each run ``cycles`` at ``frequency`` from standing in q_flex.

    ``bags``: None, no bags (the runs' samples kept in memory); or a folder, each run written there
    as the ROS path's sim records it (``bags/<run>``, :func:`run_in_process`)
    and read back from it, the plan saved to ``plan_path``. ``controllers``: the controller config
    per run (default: the params file's ``controller_node`` section, PD for the open loop,
    feedforward + PD for the model-based run and any other). ``label(run)``: the run's name in
    progress lines.
    """

    def __init__(self, robot: PlantConfig, model: PlantConfig, planning, frequency: float, cycles: int,
                 bags: pathlib.Path | None = None, controllers: dict | None = None,
                 plan_path: pathlib.Path | None = None, label: Callable[[str], str] = lambda name: name):

        self.robot, self.model, self.planning = robot, model, planning
        self.frequency, self.cycles = frequency, cycles
        self.period = model.simulation.control_period
        self.periods = int(round(cycles / frequency / self.period))
        self.bags, self.plan_path, self.label = bags, plan_path, label
        self.controllers = controllers or {"open_loop": controller_config(None, "pd", []),
                                           "model_based": controller_config(None, "feedforward_pd", [])}
        self._runs: dict = {}
        self.plants: dict = {}          # without bags: each run's simulated robot as the run left it

    def trajectory(self, trajectory):
        """The trajectory of a run: the excitation on the planner's model when None."""
        if trajectory is not None:
            return trajectory
        from biobiped_planning.excitation import excitation  # noqa: PLC0415

        return excitation(self.model, self.frequency, self.cycles, self.planning.excitation.phase)

    def run(self, name: str, trajectory) -> None:
        trajectory = self.trajectory(trajectory)
        controller_cfg = self.controllers.get(name, self.controllers["model_based"])
        if self.bags is None:
            from biobiped_bringup.closed_loop import run_closed_loop  # noqa: PLC0415
            from biobiped_control.controller import Controller  # noqa: PLC0415
            from biobiped_sim.plant import Plant  # noqa: PLC0415
            from biobiped_sim.sensors import Sensors  # noqa: PLC0415

            plant = self.plants[name] = Plant(self.robot)
            plant.reset("q_flex")
            self._runs[name] = run_closed_loop(plant, Controller(controller_cfg, self.model, trajectory), self.periods,
                                               sensors=Sensors(self.robot, self.model, plant.readout_layout()))
            return

        if self.plan_path is not None and name != "open_loop":
            trajectory.save(plan_file(self.plan_path, name))
        run_in_process(Configs(self.robot, self.model, "as given", "as given"), trajectory, controller_cfg,
                       self.periods, self.bags / name, self.label(name))

    def where(self, name: str) -> str:
        return super().where(name) if self.bags is not None else f"the in-process {name.replace('_', '-')} run"

    def recording(self, name: str):
        from biobiped_planning.reference import JointReference  # noqa: PLC0415

        if self.bags is not None:
            return super().recording(name)
        run = self._runs[name]
        return JointReference(run.time, run.measured_q, run.measured_effort, "open loop")

    def truth(self, name: str):
        from biobiped_planning.reference import JointReference  # noqa: PLC0415

        if self.bags is not None:
            return super().truth(name)
        run = self._runs[name]
        return JointReference(run.time, run.q, run.effort, "open loop (the simulator's q and tau_e,J)")

    def samples(self, name: str):
        return super().samples(name) if self.bags is not None else self._runs[name]


def run_in_process(configs: Configs | PlantConfig, trajectory, controller_cfg, periods: int, bag: pathlib.Path,
                   label: str):
    """Closes the loop robot <-> controller here (:func:`run_closed_loop`, the robot's sensors in
    between), writing the bag the ROS path's recorder writes; returns the run's samples. A single
    PlantConfig is the robot and the model at once."""
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from biobiped_bringup.closed_loop import run_closed_loop  # noqa: PLC0415
    from biobiped_control.controller import Controller  # noqa: PLC0415
    from biobiped_data.bag_writer import BagWriter, rosbags_qos  # noqa: PLC0415
    from biobiped_data.topics import SCENE_TOPIC, SCENE_TOPICS, qos_for  # noqa: PLC0415
    from biobiped_ros import qos  # noqa: PLC0415
    from biobiped_ros.messages import STATE_TOPICS, StateMessages, msg_from_command  # noqa: PLC0415
    from biobiped_ros.trajectory_msgs import to_msg  # noqa: PLC0415
    from biobiped_sim.hooks import SCENE_RATE, scene_periods  # noqa: PLC0415
    from biobiped_sim.plant import Plant  # noqa: PLC0415
    from biobiped_sim.sensors import Sensors  # noqa: PLC0415
    from biobiped_viz.scene import RobotScene  # noqa: PLC0415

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


def read_samples(bag: pathlib.Path, duration: float, periods: int):
    """A run's samples from its bag, checked to hold every control period."""
    from biobiped_data.runs import load_run  # noqa: PLC0415

    run = load_run(bag, duration)
    if run.stamps.size != periods + 1:
        raise BagError(f"{bag}: {run.stamps.size} complete control periods, expected {periods + 1}")
    return run


JOINTS = ("hip", "knee", "ankle")
FLIGHT_S = 0.02   # a hop has a flight phase: both feet off the ground this long in every cycle


def flight_times(run, frequency: float) -> list[float]:
    """Per evaluated cycle, how long both feet are off the ground [s]."""
    from biobiped_bringup.metrics import cycle_slices  # noqa: PLC0415

    return [float((~run.in_contact[s].any(axis=1)).sum() * run.period) for s in cycle_slices(run, frequency)]


def hops(run, frequency: float, min_flight: float = FLIGHT_S) -> bool:
    """Whether the run hops: in every evaluated cycle the feet are off the ground for at least
    ``min_flight`` (default :data:`FLIGHT_S`, 20 ms: 4 % of a 2 Hz cycle; the robustness study asks
    for half the nominal open loop's flight)."""
    return all(t >= min_flight for t in flight_times(run, frequency))


def hop_figures(result: Hop, frequency: float, cycles: int, min_flight: float = FLIGHT_S) -> dict:
    """A design study's row of a :func:`hop`: duty factor, hop height, energy of both runs, whether
    each hops (:func:`hops`), sigma_q per joint and the energy ratio — of the first route; with
    several routes, each one's as ``<route>:`` columns too."""
    from biobiped_bringup import metrics as m  # noqa: PLC0415

    def of(name: str, r) -> dict:
        figures = m.run_metrics(r, frequency, cycles)
        return {f"{name}_duty_factor": figures["duty_factor"], f"{name}_hop_height_m": figures["hop_height_m"],
                f"{name}_energy_J": figures["electrical_energy_J"], f"{name}_hops": hops(r, frequency, min_flight)}

    def compared(r) -> dict:
        table = m.table2(result.open_loop, r, frequency)
        return {f"sigma_q_{joint}_deg": table["sigma_q_deg"][joint] for joint in JOINTS}

    row = {**of("open_loop", result.open_loop), **of("model_based", result.model_based), **compared(result.model_based)}
    row["energy_ratio"] = row["model_based_energy_J"] / row["open_loop_energy_J"]
    row["plan_peak_current_A"] = result.plan.peak_current()[1]
    for reference, why in result.refused.items():
        row.update({f"{reference}:refused": why, f"{reference}:model_based_hops": False})
    if len(result.routes) + len(result.refused) > 1:
        for reference, (_, r) in result.routes.items():
            extra = {**of("model_based", r), **compared(r), "plan_peak_current_A": result.routes[reference][0].peak_current()[1]}
            extra["energy_ratio"] = extra["model_based_energy_J"] / row["open_loop_energy_J"]
            row.update({f"{reference}:{k}": v for k, v in extra.items()})
    return row


def closed_loop_figures(robot: PlantConfig, model: PlantConfig, planning, frequency: float, cycles: int,
                        references: str | tuple[str, ...] = "paper", min_flight: float = FLIGHT_S) -> dict:
    """The study in process without bags on ``robot`` with the planner's and controller's
    ``model``: :func:`hop` (over the plan routes ``references``) and its :func:`hop_figures`."""
    outcome = hop(InProcess(robot, model, planning, frequency, cycles), model, planning, references)
    return hop_figures(outcome, frequency, cycles, min_flight)
