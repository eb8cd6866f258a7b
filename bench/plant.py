"""Physics steps per second: the plant API against a bare ``mujoco.mj_step`` loop, same model.

    make bench            (or: scripts/run.sh python bench/plant.py [--seconds S] [--repeats N])

Both loops start from the standing keyframe q_flex with the motors holding it and run the same
number of physics steps; the bare loop runs MuJoCo alone (no u-SEA cables, no paper contact: the
robot just falls through the floor, which costs MuJoCo nothing extra with contact off), so the
ratio is what the plant's per-step work costs (the u-SEA cables, the paper's contact law and the
energy counters, compiled with MuJoCo's step in biobiped_sim.kernel; the first repeat is preceded
by one period to load or compile it). Best of N repeats, measured in one run.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from biobiped_model.config import load_plant_config
from biobiped_sim.plant import Plant


def bare_loop(model, data, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def plant_loop(plant: Plant, periods: int) -> float:
    start = time.perf_counter()
    plant.advance(periods)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = load_plant_config()
    plant = Plant(config)
    periods = int(round(args.seconds / plant.control_period))
    steps = periods * plant.substeps
    plant.advance()                                   # load (or compile) the compiled step first
    best_plant, best_bare = float("inf"), float("inf")
    for _ in range(args.repeats):
        plant.reset("q_flex")
        plant.set_command(plant.hold_command("q_flex"))
        best_plant = min(best_plant, plant_loop(plant, periods))
        plant.reset("q_flex")
        plant.set_command(plant.hold_command("q_flex"))
        data = mujoco.MjData(plant.model)
        data.qpos[:] = plant.data.qpos
        data.ctrl[:] = plant.data.ctrl
        best_bare = min(best_bare, bare_loop(plant.model, data, steps))
    plant_rate = steps / best_plant
    bare_rate = steps / best_bare
    print(f"model: {plant.model.nv} dof, physics step {config.simulation.physics_step} s, "
          f"{steps} steps per repeat, best of {args.repeats}")
    print(f"bare mujoco.mj_step : {bare_rate:10.0f} steps/s")
    print(f"Plant.advance       : {plant_rate:10.0f} steps/s  ({plant_rate * config.simulation.physics_step:.1f}x real time)")
    print(f"ratio plant / bare  : {plant_rate / bare_rate:10.3f}")


if __name__ == "__main__":
    main()
