"""The ``biobiped`` command line.

    biobiped hop [--cycles N] [--frequency HZ] [--config FILE] [--set KEY=VALUE ...] [--plant-set KEY=VALUE ...]
                 [--model-set KEY=VALUE ...] [--sensors ideal|robot] [--ideal] [--reference paper|positions|replay|all]
                 [--out DIR] [--in-process]
    biobiped plan REFERENCE [--source S] [--frequency HZ] [--cycles N] [--config FILE] [--set KEY=VALUE ...] [--out DIR]
                  [--hold-feet] [--no-remedies]
    biobiped sweep --vary KEY=VALUES [--vary ...] [--reference BAG | --plan NPZ] [--step3] [--workers N] [--dask ADDR]
    biobiped dimension PLAN.npz [--catalogue FILE] [--margin M] [--out DIR]
    biobiped robustness [--spec FILE] [--samples N] [--seed S] [--workers N] [--dask ADDR] [--out DIR]
    biobiped record [--out DIR] [--topics T ...] [--seconds S]
    biobiped play BAG [--rate R] [--loop] [--topics T ...] [--clock]
    biobiped bag-info BAG                         (repairs a killed recorder's bag first, as play does)
    biobiped bag-repair BAG
    biobiped run PACKAGE EXECUTABLE [ARGS ...]   what `ros2 run` does (ros2cli has no wheels)
    biobiped model [--config FILE] [--set KEY=VALUE ...] [--mjcf OUT.xml]

Every ROS process it starts keeps DDS on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""

from __future__ import annotations

import argparse
import datetime
import os
import pathlib
import sys
import time
import typing
from importlib.metadata import entry_points

from biobiped_ros.executables import ExecutableNotFound, resolve_executable

# MuJoCo picks its GL backend when first imported: EGL for the offscreen renderer where no display is
os.environ.setdefault("MUJOCO_GL", "egl")


COMMANDS = "biobiped.commands"   # entry points: add(subparsers) of a subcommand another package adds


def repo_root() -> pathlib.Path:
    """The workspace the CLI runs from (where bags/ and runs/ live): $BIOBIPED_ROOT or the cwd."""
    return pathlib.Path(os.environ.get("BIOBIPED_ROOT", os.getcwd()))


def utc_stamp() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")


def loopback() -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def cmd_record(args) -> int:
    import rclpy  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from biobiped_bringup.recorder import Recorder  # noqa: PLC0415
    from biobiped_data.topics import TOPICS  # noqa: PLC0415
    from biobiped_ros.executor import bounded_teardown, spin_until, stop_on_signals  # noqa: PLC0415

    loopback()
    topics = TOPICS
    if args.topics:
        unknown = [t for t in args.topics if t not in TOPICS]
        if unknown:
            print(f"biobiped record: unknown topic {unknown[0]!r}; known: {', '.join(TOPICS)}", file=sys.stderr)
            return 2
        topics = {t: TOPICS[t] for t in args.topics}
    out = pathlib.Path(args.out) if args.out else repo_root() / "bags" / f"record-{utc_stamp()}"
    if not 0 <= args.nice <= 19:
        print(f"biobiped record: --nice {args.nice}: give 0 (unchanged) to 19", file=sys.stderr)
        return 2
    if args.nice:
        os.nice(args.nice)      # below the control loop's processes: it falls behind (and says so) first
    rclpy.init(args=["--ros-args", "-p", f"use_sim_time:={'true' if args.use_sim_time else 'false'}"],
               signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = Recorder(out, topics)
    print(f"recording {len(topics)} topics to {out} at niceness {os.nice(0)} (Ctrl-C to stop)", flush=True)
    deadline = time.monotonic() + args.seconds if args.seconds else None
    try:
        spin_until(node, lambda: stop.is_set() or (deadline is not None and time.monotonic() >= deadline))
    finally:
        node.drain()
        print(node.close(), flush=True)
        with bounded_teardown():         # the bag is closed: a deadlocked DDS teardown only ends the process
            node.destroy_node()
            rclpy.shutdown()
    return 0


def cmd_bag_info(args) -> int:
    from biobiped_data.bags import BagError, bag_info  # noqa: PLC0415

    try:
        print(bag_info(args.bag))
    except BagError as err:
        print(f"biobiped bag-info: {err}", file=sys.stderr)
        return 2
    return 0


def cmd_bag_repair(args) -> int:
    from biobiped_data.bags import BagError, repair  # noqa: PLC0415

    try:
        print(repair(args.bag))
    except (BagError, OSError) as err:
        print(f"biobiped bag-repair: {err}", file=sys.stderr)
        return 2
    return 0


def cmd_render(args) -> int:
    """A video of a bag's run (MP4 or GIF by --out's suffix), or a picture of the standing keyframes."""
    from biobiped_data.bags import BagError  # noqa: PLC0415
    from biobiped_data.runs import load_run  # noqa: PLC0415
    from biobiped_model.config import load_plant_config  # noqa: PLC0415
    from biobiped_viz import render  # noqa: PLC0415

    if (args.bag is None) == (args.keyframes is None):
        print("biobiped render: give a BAG or --keyframes OUT.png", file=sys.stderr)
        return 2
    try:
        config = load_plant_config(args.config) if args.config else load_plant_config()
        renderer = render.RobotRenderer(config, *args.size,
                                        samples=args.samples if args.samples is not None
                                        else render.STILL_SAMPLES if args.keyframes else render.VIDEO_SAMPLES,
                                        camera=args.camera)
        if args.keyframes:
            import numpy as np  # noqa: PLC0415
            from PIL import Image  # noqa: PLC0415

            Image.fromarray(np.concatenate([renderer.keyframe(k) for k in ("q_flex", "q_ex")], axis=1)).save(args.keyframes)
            print(f"wrote {args.keyframes} (q_flex | q_ex)")
            return 0
        run = load_run(args.bag)
        renderer.frame_run(run)
        times = render.frame_times(run, args.start, args.stop, args.fps)
        out = pathlib.Path(args.out) if args.out else pathlib.Path(args.bag).with_suffix(".mp4")
        from tqdm import tqdm  # noqa: PLC0415

        label = args.label if args.label is not None else pathlib.Path(args.bag).name
        n = render.write_video(tqdm(renderer.run_frames(run, times, label=label, clock=True), total=len(times),
                                    desc="render", unit="frame"),
                               out, args.fps)
        print(f"wrote {out}: {n} frames, {times[0]:.2f}..{times[-1]:.2f} s of {args.bag}")
    except (BagError, ValueError, render.RenderUnavailable) as err:     # ConfigError is a ValueError
        print(f"biobiped render: {err}", file=sys.stderr)
        return 2
    return 0


def cmd_play(args) -> int:
    import rclpy  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from biobiped_bringup.recorder import Player  # noqa: PLC0415
    from biobiped_data.bags import BagError, bag_info, message_class, play  # noqa: PLC0415
    from biobiped_data.topics import qos_for  # noqa: PLC0415
    from biobiped_ros.executor import bounded_teardown, stop_on_signals  # noqa: PLC0415
    from biobiped_ros.peers import missing_peers  # noqa: PLC0415

    loopback()
    try:
        info = bag_info(args.bag)
    except BagError as err:
        print(f"biobiped play: {err}", file=sys.stderr)
        return 2
    classes, unplayable = {}, []
    for t in info.topics:
        if not args.topics or t.topic in args.topics:
            try:
                classes[t.topic] = message_class(t.type)
            except (ImportError, AttributeError):
                unplayable.append(f"{t.topic} ({t.type})")
    if unplayable and args.topics:
        print(f"biobiped play: no ROS message package installed for {', '.join(unplayable)}", file=sys.stderr)
        return 2
    if unplayable:    # e.g. the scene: Foxglove reads it from the bag; no ROS package for its type here
        print(f"not played (no ROS message package installed for the type): {', '.join(unplayable)}", flush=True)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = Player()
    for topic, kind in classes.items():
        # made now, not on first use, so that subscribers have matched before the first message
        node.publishers_[topic] = node.create_publisher(kind, topic, qos_for(topic))
    time.sleep(0.5)   # discovery
    silent = missing_peers(node, list(classes), "subscriber")
    if silent:
        print(f"biobiped play: {silent}; playing all the same", flush=True)
    print(f"playing {args.bag} ({info.duration:.3f} s) at {args.rate:g}x" + (" in a loop" if args.loop else ""), flush=True)
    try:
        sent = play(args.bag, node.publish_raw, args.rate, args.loop, list(classes),
                    node.publish_clock if args.clock else None, should_stop=stop.is_set)
        print(f"{'stopped after' if stop.is_set() else 'played'} {sent} messages", flush=True)
    except BagError as err:
        print(f"biobiped play: {err}", file=sys.stderr)
        return 2
    finally:
        with bounded_teardown():
            node.destroy_node()
            rclpy.shutdown()
    return 0


def cmd_hop(args) -> int:
    from biobiped_bringup.study import StudyError, run_study  # noqa: PLC0415

    loopback()
    try:
        run_study(cycles=args.cycles, frequency=args.frequency, config=args.config, overrides=args.set,
                  out=args.out, in_process=args.in_process, root=repo_root(), plant_overrides=args.plant_set,
                  model_overrides=args.model_set, ideal=args.ideal, sensors=args.sensors,
                  reference=args.reference, robot=args.robot)
    except StudyError as err:
        print(f"biobiped hop: {err}", file=sys.stderr)
        return 2
    return 0


def cmd_learn(args) -> int:
    from biobiped_bringup.learning import LearningError, run_learning  # noqa: PLC0415
    from biobiped_bringup.study import StudyError  # noqa: PLC0415
    from biobiped_data.bags import BagError  # noqa: PLC0415
    from biobiped_ros.executables import ExecutableNotFound  # noqa: PLC0415
    from biobiped_ros.processes import ProcessError  # noqa: PLC0415

    if args.ros:
        loopback()
    try:
        run_learning(cycles=args.cycles, frequency=args.frequency, config=args.config, overrides=args.set,
                     plant_overrides=args.plant_set, model_overrides=args.model_set, ideal=args.ideal,
                     sensors=args.sensors, reference=args.reference, trials=args.trials, robot=args.robot,
                     out=pathlib.Path(args.out) if args.out else None, root=repo_root(), identify=args.identify,
                     ros=args.ros)
    except (LearningError, StudyError, BagError, ProcessError, ExecutableNotFound) as err:
        print(f"biobiped learn: {err}", file=sys.stderr)
        return 2
    return 0


def cmd_identify(args) -> int:
    from biobiped_bringup.learning import LearningError, run_identify_command  # noqa: PLC0415

    try:
        run_identify_command(cycles=args.cycles, frequency=args.frequency, config=args.config, overrides=args.set,
                             plant_overrides=args.plant_set, model_overrides=args.model_set, sensors=args.sensors,
                             out=pathlib.Path(args.out) if args.out else None, root=repo_root(), robot=args.robot)
    except LearningError as err:
        print(f"biobiped identify: {err}", file=sys.stderr)
        return 2
    return 0


PLAN_SOURCES = {".csv": "csv", ".yaml": "keyframes", ".yml": "keyframes", ".npz": "file"}


def cmd_plan(args) -> int:
    """Plans a reference (Steps 1 and 2, or Step 2 on a recording with torques), prints what the
    actuation cannot give (per joint, time span and reason) and what would make it feasible (each
    change planned again), writes the plan, the report and a plot."""
    from biobiped_bringup.configs import planning_config, split_overrides  # noqa: PLC0415
    from biobiped_model import params  # noqa: PLC0415
    from biobiped_model.config import load_plant_config  # noqa: PLC0415
    from biobiped_planning import designed, feasibility, remedies  # noqa: PLC0415
    from biobiped_planning.sources import SOURCES, joint_reference, yaml_source  # noqa: PLC0415
    reference_arg = args.reference
    path = pathlib.Path(reference_arg)
    source = args.source
    if source is None:
        if reference_arg == "sinusoid":
            source = "sinusoid"
        elif path.is_dir() or path.suffix == ".mcap":
            source = "positions"
        elif path.suffix.lower() in (".yaml", ".yml") and path.is_file():
            source = yaml_source(path)
        else:
            source = PLAN_SOURCES.get(path.suffix.lower())
    if source is None or source in ("excitation", "file"):
        valid = [s for s in SOURCES if s not in ("excitation", "file")]
        print(f"biobiped plan: cannot tell what {reference_arg!r} is; give --source ({', '.join(valid)})",
              file=sys.stderr)
        return 2
    if source != "sinusoid" and not path.exists():
        print(f"biobiped plan: {reference_arg}: no such file or bag", file=sys.stderr)
        return 2
    found: list = []
    try:
        both, node_overrides = split_overrides(args.set)
        plant_config = load_plant_config(args.config, both)
        planning = planning_config(args.config, node_overrides, args.frequency, args.cycles)
        reference = joint_reference(source, "" if source == "sinusoid" else str(path), plant_config, planning,
                                    lambda text: print(f"  ... {text}", flush=True))
        if args.hold_feet:
            given = reference
            reference = remedies.held(reference, plant_config, planning)
            print(f"the feet held: the joints moved by {designed.deviation_text(given, reference)}")
        rigid, plan, report = remedies.plan_with_slides(reference, plant_config, planning)
        if reference.torque is None and not args.hold_feet and not report.feasible and args.remedies:
            print(f"not feasible ({len(report.spans)} span(s)): looking for what would make it feasible, "
                  "planning each change again ...", flush=True)
            found = remedies.remedies(reference, report, plant_config, planning, rigid,
                                      lambda text: print(f"  ... {text}", flush=True))
    except ValueError as err:
        print(f"biobiped plan: {err}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out) if args.out else repo_root() / "runs" / f"plan-{utc_stamp()}"
    out.mkdir(parents=True, exist_ok=True)
    step1_text = ("none: the reference's own tau_e,J (a recording's, or the model run of a designed hop)"
                  if reference.torque is not None else planning.step1.method)
    lines = [f"reference: {reference.source} ({reference.time.size} samples, {reference.duration:.3f} s)",
             f"Step 1: {step1_text}; Step 2: eqs. 4-11",
             f"peak |tau_m,d| per motor [N m]: {_per_motor(abs(plan.torque).max(axis=0))}",
             f"peak |i| per motor [A]: {_per_motor(abs(plan.feedforward_current).max(axis=0))}",
             report.text()]
    if "contact" in rigid.extra:
        contact = rigid.extra["contact"][:, :2].any(axis=1)
        height = rigid.extra["height"]
        line = (f"rigid model along it: left foot on the ground {100 * contact.mean():.1f} % of the time, "
                f"hip height {height.min():.3f}-{height.max():.3f} m")
        if "orbit_cycles" in rigid.extra:
            line += f"; started on its stable periodic orbit (found in {rigid.extra['orbit_cycles']} cycles)"
        lines.insert(2, line)
    if found:
        lines.append(remedies.text(found))
    held = next((r for r in found if r.cause == "slide"), None)
    if held is not None:
        consistent = out / "consistent"
        consistent.mkdir(exist_ok=True)
        held.plan.save(consistent / "plan.npz")
        (consistent / "feasibility.txt").write_text(held.report.text() + "\n")
        feasibility.plot(held.plan, plant_config, held.reference.position, consistent / "plan.png")
        lines.append(f"the consistent version's plan: {consistent / 'plan.npz'} "
                     f"(or plan it again: biobiped plan {reference_arg} --hold-feet)")
    text = "\n".join(lines)
    print(text)
    plan.save(out / "plan.npz")
    (out / "feasibility.txt").write_text(text + "\n")
    import yaml  # noqa: PLC0415

    (out / "config.yaml").write_text(yaml.safe_dump({"model": params.unflatten(params.flatten(plant_config)),
                                                     "planning": params.unflatten(params.flatten(planning))},
                                                    sort_keys=False))
    feasibility.plot(plan, plant_config, reference.position, out / "plan.png")
    print(f"plan: {out / 'plan.npz'}\nreport: {out / 'feasibility.txt'}\nplot: {out / 'plan.png'}")
    return 0


def _per_motor(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values[:3]) + " (left hip, knee, ankle)"


def _robot_options(parser, cycles: int, cycles_help: str) -> None:
    """The options of an in-process experiment on the robot: its length, the params file, what
    differs between robot and model, the robot's sensors."""
    parser.add_argument("--cycles", type=int, default=cycles, help=cycles_help)
    parser.add_argument("--frequency", type=float, default=2.0, help="f0 [Hz]")
    parser.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="on robot and model")
    parser.add_argument("--plant-set", action="append", default=[], metavar="KEY=VALUE", help="on the robot only")
    parser.add_argument("--model-set", action="append", default=[], metavar="KEY=VALUE", help="on the model only")
    parser.add_argument("--sensors", choices=("ideal", "robot"), default="ideal")
    parser.add_argument("--robot", default=None, metavar="NAME", help=ROBOT_HELP)


ROBOT_HELP = ("the simulated robot, by name (config/robots.yaml): hardware (the default: every loss of its "
              "datasheets, the winding's inductance, the 15 A drive), paper (what the paper's forward model has: "
              "the dampings and the hip transmission's friction) or ideal (the model itself)")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="biobiped", description="BioBiped stack command line")
    sub = parser.add_subparsers(dest="command", required=True)
    hop = sub.add_parser("hop", help="the paper's hopping study: open loop vs model based, Table 2")
    hop.add_argument("--cycles", type=int, default=10)
    hop.add_argument("--frequency", type=float, default=2.0, help="f0 [Hz]")
    hop.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    hop.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config value by its dotted key, e.g. structures.vas.stiffness=12.0e3")
    hop.add_argument("--plant-set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a value of the simulated robot only (the planner and controller keep the model's)")
    hop.add_argument("--model-set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a value of the planner's and controller's model only")
    hop.add_argument("--sensors", choices=("ideal", "robot"), default="ideal",
                     help="ideal: exact sensors (default, as the paper's simulation); robot: the robot's encoders "
                          "(grid, noise, one period of latency)")
    hop.add_argument("--ideal", action="store_true", help="the same as --robot ideal")
    hop.add_argument("--robot", default=None, metavar="NAME", help=ROBOT_HELP)
    from biobiped_bringup.pipeline import REFERENCES  # noqa: PLC0415  (light: its imports are the configs')

    hop.add_argument("--reference", choices=(*REFERENCES, "all"), default="all",
                     help="the model-based plan from the simulator's own q and tau_e,J of run 1 (paper: Step 2, the "
                          "paper's experiment; the one route that reads the simulator's truth), from run 1's joint "
                          "angles alone (positions: Steps 1 and 2), from its measured angles and the driver's torque "
                          "estimate (replay: Step 2 gives back run 1's motor angles; a baseline), or all three side by "
                          "side (all, the default: paper the study's own)")
    hop.add_argument("--out", help="output folder (default: runs/hop-<UTC>/, bags in bags/hop-<UTC>/)")
    hop.add_argument("--in-process", action="store_true", help="run without DDS (same plant and controller code)")
    learn = sub.add_parser("learn", help="learning from trials: open loop, a plan, model-based trials that each "
                                         "update it from the one before (in process, a bag per trial)")
    _robot_options(learn, cycles=10, cycles_help="of the excitation and of each trial")
    learn.add_argument("--trials", type=int, help="model-based trials in all (default: planning.learning.trials)")
    learn.add_argument("--reference", choices=REFERENCES, default="paper", help="the route of the first plan")
    learn.add_argument("--ideal", action="store_true", help="the same as --robot ideal")
    learn.add_argument("--out", help="output folder (default: runs/learn-<UTC>/, its bags in OUT/bags/)")
    learn.add_argument("--ros", action="store_true",
                       help="every run over ROS 2 (sim, planner and controller processes, lockstep, a recorder's bag)")
    learn.add_argument("--identify", action="store_true",
                       help="first identify the robot's guide friction and gearhead play (biobiped identify) and plan with them")
    ident = sub.add_parser("identify", help="identify the losses the inverse neglects (guide friction, gearhead play, "
                                            "damping) from the hung robot's encoders")
    _robot_options(ident, cycles=6, cycles_help="of the excitation, the robot hung")
    ident.add_argument("--out", help="output folder (default: runs/identify-<UTC>/)")
    plan = sub.add_parser("plan", help="plan a reference (Steps 1-2), report what the actuation cannot give, plot it")
    plan.add_argument("reference", help="a .csv, a keyframes .yaml, a bag (its joint angles), or 'sinusoid'")
    plan.add_argument("--source", help="how to read REFERENCE: csv, keyframes, sinusoid, bag (angles and torques: "
                                       "Step 2 only), positions (a bag's angles: Steps 1-2), mean_cycle (a bag's mean "
                                       "cycle, repeated); default from its name")
    plan.add_argument("--frequency", type=float, default=2.0, help="of the sinusoid and the mean cycle [Hz]")
    plan.add_argument("--cycles", type=int, default=10, help="of the sinusoid and the mean cycle")
    plan.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    plan.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a model value, or planning.* (e.g. planning.step1.method=pd)")
    plan.add_argument("--out", help="output folder (default: runs/plan-<UTC>/)")
    plan.add_argument("--hold-feet", action="store_true",
                      help="plan the contact-consistent version: each stance foot held where it starts")
    plan.add_argument("--no-remedies", dest="remedies", action="store_false",
                      help="do not look for what would make an infeasible plan feasible (it plans each change again)")
    for command in sorted(entry_points(group=COMMANDS), key=lambda e: e.name):
        command.load()(sub)             # the subcommands other packages add (biobiped_design: sweep, ...)
    record = sub.add_parser("record", help="record the stack's topics into a rosbag2-MCAP bag")
    record.add_argument("--out", help="bag folder (default: bags/record-<UTC>/)")
    record.add_argument("--topics", nargs="+", help="topics (default: all of the stack's, docs/architecture.md)")
    record.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    record.add_argument("--use-sim-time", action="store_true")
    record.add_argument("--nice", type=int, default=10,
                        help="lower the recorder's CPU priority by this much (0-19; default 10, nice's own): on a "
                             "busy computer the control loop keeps its CPU and the recorder loses messages (counted, "
                             "reported) rather than slow it")
    play = sub.add_parser("play", help="replay a bag with its recorded timing")
    play.add_argument("bag")
    play.add_argument("--rate", type=float, default=1.0)
    play.add_argument("--loop", action="store_true")
    play.add_argument("--topics", nargs="+")
    play.add_argument("--clock", action="store_true", help="also publish /clock from the bag's time")
    ren = sub.add_parser("render", help="a video of a bag's run (MP4/GIF), or a picture of the standing keyframes")
    ren.add_argument("bag", nargs="?")
    ren.add_argument("--out", help="FILE.mp4 or FILE.gif (default: BAG.mp4 beside the bag)")
    ren.add_argument("--from", dest="start", type=float, default=0.0, help="s from the run's start")
    ren.add_argument("--to", dest="stop", type=float, default=None, help="s from the run's start (default: its end)")
    ren.add_argument("--fps", type=float, default=30.0)
    ren.add_argument("--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"))
    ren.add_argument("--samples", type=int, default=None,
                     help="multisamples a pixel (default: 0 for a video, 4 for --keyframes; see render.VIDEO_SAMPLES)")
    ren.add_argument("--config", help="the plant config the bag's robot was built from (default: the installed one)")
    ren.add_argument("--keyframes", metavar="OUT.png", help="render the standing keyframes q_flex and q_ex instead")
    ren.add_argument("--camera", default="oblique",
                     help="a preset of biobiped_viz.render.CAMERAS: oblique (default: 30 deg off the hip axis, "
                          "both legs in view), side (along it), front; another name is refused")
    ren.add_argument("--label", help="the name written on each frame (default: the bag's folder name)")
    fix = sub.add_parser("bag-repair", help="rebuild a killed recorder's bag (metadata and MCAP summary)")
    fix.add_argument("bag")
    info = sub.add_parser("bag-info", help="topics, types, counts and duration of a bag")
    info.add_argument("bag")
    sub.add_parser("run", help="run a package's executable, as ros2 run does", add_help=False)
    sub.add_parser("model", help="print the plant model and its standing equilibria", add_help=False)
    sub.add_parser("view", help="serve the running stack to Foxglove (WebSocket, 127.0.0.1:8765)", add_help=False)
    args, rest = parser.parse_known_args(argv)
    if args.command == "run":
        if len(rest) < 2:
            parser.error("usage: biobiped run PACKAGE EXECUTABLE [ARGS ...]")
        try:
            path = resolve_executable(rest[0], rest[1])
        except ExecutableNotFound as err:
            raise SystemExit(f"biobiped run: {err}") from None
        loopback()
        os.execv(str(path), [str(path), *rest[2:]])
    if args.command == "view":
        from biobiped_viz.view import main as view_main  # noqa: PLC0415

        loopback()
        return view_main(rest)
    if args.command == "model":
        from biobiped_sim.model_info import main as model_main  # noqa: PLC0415

        return model_main(rest)
    if rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if getattr(args, "handler", None) is not None:
        return args.handler(args)
    return {"hop": cmd_hop, "learn": cmd_learn, "identify": cmd_identify, "plan": cmd_plan, "record": cmd_record,
            "play": cmd_play, "bag-info": cmd_bag_info,
            "bag-repair": cmd_bag_repair, "render": cmd_render}[args.command](args)


def run() -> typing.NoReturn:
    """The ``biobiped`` console script: :func:`main`, then the process ends; with ``os._exit``
    (:func:`biobiped_ros.executor.end_process`) once a study kept its runs' rclpy objects
    undestroyed (:func:`biobiped_ros.executor.retire`), so that the interpreter's teardown does not
    destroy them either."""
    code = main()
    executor = sys.modules.get("biobiped_ros.executor")
    if executor is not None and executor.retired():
        executor.end_process(code)
    sys.exit(code)


def recorder_main() -> int:
    """``ros2 run biobiped_bringup recorder [--out DIR] ...``: the recorder as a node executable."""
    return main(["record", *[a for a in sys.argv[1:] if a != "--ros-args"]])


if __name__ == "__main__":
    run()
