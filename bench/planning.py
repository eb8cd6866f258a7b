"""Time of the paper's Steps 1-2 for 10 cycles at 2 Hz, next to a plant rollout of the same length.

    scripts/run.sh python bench/planning.py [--cycles N] [--repeats R]

Step 1 is itself a (rigid) rollout, so it costs about what the elastic rollout costs — the PD
(the paper's first option) a rollout of the rigid plant, the prescribed one (the default) the
compiled hybrid dynamics of biobiped_planning.prescribed; Step 2 is array work on the whole trajectory
at once. Best of R repeats, all measured in this run.
"""

from __future__ import annotations

import argparse
import time

from biobiped_bringup.configs import planning_config
from biobiped_model.config import load_plant_config
from biobiped_planning.reference import sinusoid
from biobiped_planning.steps import step1_pd, step1_prescribed, step2
from biobiped_sim.plant import MotorCommand, Plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10)
    parser.add_argument("--frequency", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    config, planning = load_plant_config(), planning_config(None, [], args.frequency, args.cycles)
    postures = config.postures
    reference = sinusoid(postures.q_flex.radians, postures.q_ex.radians, args.frequency,
                         args.cycles / args.frequency, config.simulation.control_period)
    best = {"step1": float("inf"), "prescribed": float("inf"), "step2": float("inf"), "rollout": float("inf")}
    step1_prescribed(reference.until(0.01), config, planning)       # compiled (or loaded from the cache) outside the timing
    for _ in range(args.repeats):
        start = time.perf_counter()
        rigid = step1_pd(reference, config, planning)
        best["step1"] = min(best["step1"], time.perf_counter() - start)
        start = time.perf_counter()
        step1_prescribed(reference, config, planning)
        best["prescribed"] = min(best["prescribed"], time.perf_counter() - start)
        start = time.perf_counter()
        trajectory = step2(rigid, config, planning)
        best["step2"] = min(best["step2"], time.perf_counter() - start)
        plant = Plant(config)
        plant.reset("q_flex")
        kp, kd = plant.gains()
        names = plant.index.motor_names
        start = time.perf_counter()
        for k in range(trajectory.time.size - 1):
            plant.set_command(MotorCommand.impedance(names, trajectory.position[k], trajectory.velocity[k], kp, kd,
                                                     trajectory.feedforward_voltage[k]))
            plant.advance()
        best["rollout"] = min(best["rollout"], time.perf_counter() - start)
    duration = reference.duration
    print(f"{args.cycles} cycles at {args.frequency:g} Hz = {duration:g} s simulated, {reference.time.size} samples, "
          f"best of {args.repeats}")
    print(f"plant rollout (elastic, FF + PD) : {best['rollout']:7.3f} s")
    print(f"Step 1 (rigid rollout, joint PD) : {best['step1']:7.3f} s  = {best['step1'] / best['rollout']:.2f} x rollout")
    print(f"Step 1 (joints prescribed)       : {best['prescribed']:7.3f} s  = "
          f"{best['prescribed'] / best['rollout']:.2f} x rollout (the aim: <= 1.5)")
    print(f"Step 2 (inverse, filters, eq. 4) : {best['step2']:7.3f} s  = {best['step2'] / best['rollout']:.3f} x rollout")


if __name__ == "__main__":
    main()
