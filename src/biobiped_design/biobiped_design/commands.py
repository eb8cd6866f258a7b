"""The ``biobiped`` subcommands of the design studies: ``sweep``, ``dimension``, ``robustness``,
``optimize``, ``execute`` (added to the command through the ``biobiped.commands`` entry points)."""

from __future__ import annotations

import pathlib
import sys

from biobiped_bringup.cli import loopback, repo_root, utc_stamp


def cmd_sweep(args) -> int:
    from biobiped_design import dimensioning  # noqa: PLC0415
    from biobiped_design.sweep import SweepError, run_sweep  # noqa: PLC0415

    out = pathlib.Path(args.out) if args.out else repo_root() / "runs" / f"sweep-{utc_stamp()}"
    try:
        catalogue = None
        if args.dimension:
            catalogue = (*dimensioning.load_catalogue(args.catalogue or str(repo_root() / "config" / "motors.yaml")),
                         args.margin)
        rows = run_sweep(args.vary, out, args.config, args.set, args.reference, args.plan, args.step3,
                         args.workers, args.dask, args.frequency, args.cycles, catalogue)
    except (SweepError, ValueError, OSError) as err:
        print(f"biobiped sweep: {err}", file=sys.stderr)
        return 2
    failed = sum(r["status"] != "ok" for r in rows)
    feasible = sum(bool(r.get("feasible")) for r in rows if r["status"] == "ok")
    print(f"{len(rows)} designs: {feasible} feasible, {len(rows) - failed - feasible} infeasible, {failed} failed")
    print(f"table: {out / 'results.csv'}\nreport: {out / 'report.md'} (one page: {out / 'report.html'})")
    return 0


def cmd_optimize(args) -> int:
    from biobiped_design.optimize import OptimizeError, run_optimize  # noqa: PLC0415

    space = args.space or str(repo_root() / "config" / "design_space.yaml")
    out = pathlib.Path(args.out) if args.out else repo_root() / "runs" / f"optimize-{utc_stamp()}"
    try:
        summary = run_optimize(space, out, args.trials, args.workers, args.seed, args.config, args.set,
                               args.reference, args.plan, args.verify, args.dimension, args.margin, args.catalogue,
                               args.frequency, args.cycles, route=args.route)
    except OptimizeError as err:
        print(f"biobiped optimize: {err}", file=sys.stderr)
        return 2
    print(f"{summary['trials']} candidates: {summary['feasible']} feasible, {summary['failed']} failed "
          f"({summary['search_s']:.1f} s)")
    winner = summary["winner"]
    if winner:
        name = f"objective:{summary['objectives'][0]}"
        print(f"winner: trial {winner['trial']}: {summary['objectives'][0]} {winner[name]:.4g} "
              f"(nominal {summary['nominal'][name]:.4g}); hops like the nominal in closed loop")
    elif summary["verified"]:
        print("no verified design hops like the nominal in closed loop: no winner (see the report)")
    print(f"study: {out / 'study.db'} (optuna-dashboard sqlite:///{out / 'study.db'})\n"
          f"table: {out / 'results.csv'}\nreport: {out / 'report.md'} (one page: {out / 'report.html'})")
    return 0


def cmd_dimension(args) -> int:
    import json  # noqa: PLC0415

    from biobiped_design import dimensioning  # noqa: PLC0415
    from biobiped_design.sweep import write_table  # noqa: PLC0415
    from biobiped_model.config import load_plant_config  # noqa: PLC0415
    from biobiped_model.trajectory import MotorTrajectory, TrajectoryError  # noqa: PLC0415

    catalogue = args.catalogue or str(repo_root() / "config" / "motors.yaml")
    try:
        motors, gears = dimensioning.load_catalogue(catalogue)
        plant_config = load_plant_config(args.config, args.set)
        plan = MotorTrajectory.load(args.plan)
        rows = dimensioning.dimension(plan, plant_config, motors, gears, args.margin)
    except (ValueError, OSError, TrajectoryError) as err:
        print(f"biobiped dimension: {err}", file=sys.stderr)
        return 2
    print(f"plan {args.plan} ({plan.duration:.2f} s); catalogue {catalogue}")
    print(dimensioning.text(rows, args.margin))
    if args.out:
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_table([{"key": r["motor"], "status": "ok", **r} for r in rows], out / "dimensioning.csv")
        (out / "dimensioning.json").write_text(json.dumps(rows, indent=2) + "\n")
        print(f"table: {out / 'dimensioning.csv'}")
    return 0


def cmd_robustness(args) -> int:
    from biobiped_design.robustness import RobustnessError, run_robustness  # noqa: PLC0415

    loopback()
    spec = args.spec or str(repo_root() / "config" / "robustness.yaml")
    out = pathlib.Path(args.out) if args.out else repo_root() / "runs" / f"robustness-{utc_stamp()}"
    try:
        rows = run_robustness(spec, out, args.config, args.samples, args.seed, args.workers, args.dask,
                              args.frequency, args.cycles, args.trials, args.robot)
    except RobustnessError as err:
        print(f"biobiped robustness: {err}", file=sys.stderr)
        return 2
    print((out / "report.md").read_text().split("![")[0].strip())
    print(f"\ntable: {out / 'results.csv'}\nreport: {out / 'report.md'} ({len(rows)} samples; one page: {out / 'report.html'})")
    return 0


def add_sweep(sub) -> None:
    """``biobiped sweep``."""
    sweep = sub.add_parser("sweep", help="design study: vary config keys, recompute the motor requirements")
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=VALUES",
                       help="a,b,c or start:stop:n or start:stop:n:log; several --vary make a grid")
    sweep.add_argument("--reference", help="a recording (bag) whose joint angles and tau_e,J are the motion")
    sweep.add_argument("--plan", help="a plan (.npz) whose q_hat and tau_hat are the motion")
    sweep.add_argument("--step3", action="store_true", help="also run each design in closed loop (duty, hop, energy, sigma_q)")
    sweep.add_argument("--workers", type=int, help="processes (default: the machine's cores; 1: in this process)")
    sweep.add_argument("--dask", metavar="ADDRESS", help="run on an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    _design_options(sweep, "design", "runs/sweep-<UTC>/); an existing one resumes")
    sweep.set_defaults(handler=cmd_sweep)


def _design_options(parser, row: str, out: str) -> None:
    """The options ``sweep`` and ``optimize`` share: dimensioning, the motion's rate, the base design, the folder."""
    parser.add_argument("--dimension", action="store_true", help=f"also rank the catalogue's motor-gearboxes per {row}")
    parser.add_argument("--margin", type=float, default=0.2, help="--dimension: reserve on every limit (default 0.2)")
    parser.add_argument("--catalogue", help="motors and gearboxes (default: config/motors.yaml)")
    parser.add_argument("--frequency", type=float, default=2.0)
    parser.add_argument("--cycles", type=int, default=10)
    parser.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml): the base design")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="the base design's overrides")
    parser.add_argument("--out", help=f"output folder (default: {out}")


def add_optimize(sub) -> None:
    """``biobiped optimize``."""
    opt = sub.add_parser("optimize", help="search a design space for the design that asks least of the motors")
    opt.add_argument("space", nargs="?", help="the design space (default: config/design_space.yaml)")
    opt.add_argument("--trials", type=int, default=200, help="candidates in all (a resumed study counts its own)")
    opt.add_argument("--workers", type=int, default=1, help="processes sharing the study (default 1: this process)")
    opt.add_argument("--seed", type=int, help="the samplers' seed: the same seed, space and motion give the same "
                                              "trials in one process (default: drawn afresh; processes joining one "
                                              "study with --seed need distinct seeds)")
    opt.add_argument("--reference", help="a recording (bag) whose joint angles and tau_e,J are the motion")
    opt.add_argument("--plan", help="a plan (.npz) whose q_hat and tau_hat are the motion")
    opt.add_argument("--route", choices=("recorded", "paper"), default="recorded",
                     help="the default motion's tau_hat: the open loop's recorded /joint_states (the driver's estimate; "
                          "for the nominal design a replay), or its simulated tau_e,J (paper: the paper's route)")
    opt.add_argument("--verify", type=int, default=3,
                     help="run this many of the best feasible designs in closed loop on the robot (default 3; 0: none)")
    _design_options(opt, "candidate", "runs/optimize-<UTC>/); an existing one resumes its study")
    opt.set_defaults(handler=cmd_optimize)


def add_dimension(sub) -> None:
    """``biobiped dimension``."""
    dim = sub.add_parser("dimension", help="which catalogue motor-gearbox combinations can run a plan")
    dim.add_argument("plan", help="a plan (.npz), e.g. runs/hop-<UTC>/model_based_plan.npz")
    dim.add_argument("--catalogue", help="motors and gearboxes (default: config/motors.yaml)")
    dim.add_argument("--margin", type=float, default=0.2, help="reserve on every limit (default 0.2 = 20 %%)")
    dim.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml): the structures and drive")
    dim.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    dim.add_argument("--out", help="also write dimensioning.csv and .json here")
    dim.set_defaults(handler=cmd_dimension)


def add_robustness(sub) -> None:
    """``biobiped robustness``."""
    rob = sub.add_parser("robustness", help="Monte Carlo: the method on robots that differ from the model")
    rob.add_argument("--spec", help="distributions (default: config/robustness.yaml)")
    rob.add_argument("--samples", type=int, help="override the spec's sample count")
    rob.add_argument("--seed", type=int, help="override the spec's seed")
    rob.add_argument("--workers", type=int, help="processes (default: the machine's cores; 1: in this process)")
    rob.add_argument("--dask", metavar="ADDRESS", help="run on an existing Dask scheduler")
    rob.add_argument("--frequency", type=float, default=2.0)
    rob.add_argument("--cycles", type=int, default=10)
    rob.add_argument("--trials", type=int, help="> 1: each sample also learns from this many trials on the first "
                                               "route (biobiped learn; default: the spec's trials, 1)")
    rob.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    rob.add_argument("--robot", metavar="NAME", help="the named robot the samples are drawn around "
                                                      "(config/robots.yaml; default: the spec's robot, hardware)")
    rob.add_argument("--out", help="output folder (default: runs/robustness-<UTC>/); an existing one resumes")
    rob.set_defaults(handler=cmd_robustness)


def cmd_execute(args) -> int:
    from biobiped_design.execute import ExecutionError, execute  # noqa: PLC0415

    out = pathlib.Path(args.out) if args.out else repo_root() / "runs" / f"execute-{utc_stamp()}"
    try:
        execute(args.reference, out, args.config, args.set, args.plant_set, args.model_set, args.sensors,
                args.trials, args.hold_feet, args.identify, args.source, args.robot)
    except (ExecutionError, ValueError, OSError) as err:
        print(f"biobiped execute: {err}", file=sys.stderr)
        return 2
    return 0


def add_execute(sub) -> None:
    """``biobiped execute``."""
    ex = sub.add_parser("execute", help="plan a motion (Steps 1-2) and run it on the robot, judged against its "
                                        "reference: joints, feet, hop, energy, motors")
    ex.add_argument("reference", help="a designed motion or keyframes (.yaml) or a joint reference (.csv)")
    ex.add_argument("--source", help="how to read REFERENCE (default from its name and contents)")
    ex.add_argument("--trials", type=int,
                    help="runs on the robot: each after the first on the plan learned from the one before (default 1); "
                         "a designed hop: at most this many to learn its start (default 40, HOP_TRIALS)")
    ex.add_argument("--hold-feet", action="store_true", help="plan the contact-consistent version of the reference")
    ex.add_argument("--identify", action="store_true",
                    help="first identify the robot's losses (biobiped identify) and plan with them")
    ex.add_argument("--config", help="ROS params file (default: config/biobiped1.yaml)")
    ex.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="on robot and model")
    ex.add_argument("--plant-set", action="append", default=[], metavar="KEY=VALUE", help="on the robot only")
    ex.add_argument("--model-set", action="append", default=[], metavar="KEY=VALUE", help="on the model only")
    ex.add_argument("--sensors", choices=("ideal", "robot"), default="ideal")
    ex.add_argument("--robot", metavar="NAME", help="the simulated robot by name (config/robots.yaml; default hardware)")
    ex.add_argument("--out", help="output folder (default: runs/execute-<UTC>/)")
    ex.set_defaults(handler=cmd_execute)
