"""Cost of one learning trial (``biobiped learn``) next to one closed-loop run of the same length.

    scripts/run.sh python bench/learning.py [--cycles N] [--repeats R]

Both in process and recorded as bags, as ``biobiped learn`` runs them: the baseline is a
model-based run of the plan and its reading back; the trial is the same plus the learning update
from the run before (biobiped_planning.learning.update: the PD's effort from the motor encoders,
filtered, into tau_m,d). The aim is <= 1.1x. Best of R repeats, all measured in this run.
"""

from __future__ import annotations

import argparse
import pathlib
import tempfile
import time

from biobiped_bringup.configs import controller_config, planning_config, robot_and_model
from biobiped_bringup.pipeline import InProcess, make_plan
from biobiped_planning.learning import update


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10)
    parser.add_argument("--frequency", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    configs = robot_and_model(None)
    planning = planning_config(None, [], args.frequency, args.cycles)
    controllers = {"open_loop": controller_config(None, "pd", []),
                   "model_based": controller_config(None, "feedforward_pd", [])}
    with tempfile.TemporaryDirectory() as folder:
        runner = InProcess(configs.robot, configs.model, planning, args.frequency, args.cycles,
                           bags=pathlib.Path(folder), controllers=controllers, label=lambda name: name)
        runner.run("open_loop", None)
        plan = make_plan(runner.truth("open_loop"), configs.model, planning, "paper")
        runner.run("trial_0", plan)                 # compiled kernels and caches warm before any timing
        previous = runner.samples("trial_0")
        best = {"run": float("inf"), "trial": float("inf")}
        for k in range(args.repeats):
            start = time.perf_counter()
            runner.run(f"run_{k}", plan)
            runner.samples(f"run_{k}")
            best["run"] = min(best["run"], time.perf_counter() - start)
            start = time.perf_counter()
            learned = update(plan, previous.measured_theta, previous.measured_theta_dot, configs.model,
                             planning.learning)
            runner.run(f"trial_{k + 1}", learned)
            runner.samples(f"trial_{k + 1}")
            best["trial"] = min(best["trial"], time.perf_counter() - start)
    print(f"{args.cycles} cycles at {args.frequency:g} Hz, in process with bags, best of {args.repeats}")
    print(f"closed-loop run (baseline)      : {best['run']:7.3f} s")
    print(f"learning trial (update + run)   : {best['trial']:7.3f} s  = {best['trial'] / best['run']:.3f} x the run "
          "(aim <= 1.1)")


if __name__ == "__main__":
    main()
