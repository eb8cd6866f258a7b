"""Where the drives' electrical energy goes in the hopping study, and how close a plan can get.

    scripts/run.sh python scripts/energy_budget.py [--set KEY=VALUE ...]

Runs the study in process (``biobiped_bringup.pipeline.hop``: open-loop excitation, Step 2 on
its q and tau_e,J, model-based run) and a third run, "replay": the model-based controller on the
open loop's own motor angles (theta as measured each period, tau_m,d from eq. 4 of them through
the same ``steps.motor_feedforward``) — what a Step 2 that recovered the open loop's motor motion
exactly, slack spans included, would command. Each drive's energy u i is split into copper loss
R_a i^2 (the plant's ``copper_loss`` counters, integrated every physics step) and the rest, the
mechanical output k_v n_g theta_dot i. Prints per motor
of the left leg (the right is its mirror) and in total, and sigma_q of both closed-loop runs.
"""

from __future__ import annotations

import argparse

import numpy as np

from biobiped_bringup import pipeline
from biobiped_bringup.configs import planning_config, split_overrides
from biobiped_model.config import load_plant_config
from biobiped_model.motor import MotorModel
from biobiped_model.trajectory import MotorTrajectory
from biobiped_planning.steps import motor_feedforward
from calibrate import CYCLES, FREQUENCY


def replay_plan(time: np.ndarray, theta: np.ndarray, q: np.ndarray, config) -> MotorTrajectory:
    """A model-based plan whose theta_d is the measured theta itself."""
    theta_dot, theta_ddot, torque, voltage = motor_feedforward(theta, q, config.simulation.control_period, config)
    supply = config.motor.supply_voltage
    voltage = np.clip(voltage, -supply, supply)
    current = MotorModel(config.motor).current(voltage, theta_dot)
    return MotorTrajectory("model_based", time.copy(), theta, theta_dot, theta_ddot, torque, voltage, current,
                           q, np.zeros_like(q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="plant keys as in the config; planning keys as planning.KEY")
    args = parser.parse_args()
    plant_sets, node_sets = split_overrides(args.set)
    planning = planning_config(None, node_sets, FREQUENCY, CYCLES)
    config = load_plant_config(None, plant_sets)
    runner = pipeline.InProcess(config, config, planning, FREQUENCY, CYCLES)
    outcome = pipeline.hop(runner, config, planning)
    ol = outcome.open_loop
    runner.run("replay", replay_plan(ol.time, ol.theta, ol.q, config))
    runs = {}
    for name, key in (("open loop", "open_loop"), ("model based", "model_based"), ("replay", "replay")):
        plant = runner.plants[key]
        runs[name] = dict(q=runner.samples(key).q, total=plant.motor_energy.copy(), copper=plant.copper_loss.copy(),
                          mechanical=plant.motor_energy - plant.copper_loss)
        print(f"[energy] {name}: {plant.electrical_energy:.1f} J", flush=True)

    base = runs["open loop"]
    first = int(round(1.0 / FREQUENCY / config.simulation.control_period))    # sigma_q from cycle 2 on, as the study
    print("\nelectrical energy per drive [J] (left leg): u i = copper R_a i^2 + mechanical k_v n_g theta_dot i")
    print(f"{'run':12s} {'':10s} {'hip':>9s} {'knee':>9s} {'ankle':>9s} {'all six':>9s} {'vs open loop':>13s}")
    for name, run in runs.items():
        for part in ("total", "copper", "mechanical"):
            row = run[part]
            ratio = f"{run['total'].sum() / base['total'].sum():13.4f}" if part == "total" else ""
            print(f"{name if part == 'total' else '':12s} {part:10s} {row[0]:9.2f} {row[1]:9.2f} {row[2]:9.2f} "
                  f"{row.sum():9.1f} {ratio}")
    for name in ("model based", "replay"):
        sigma = np.degrees(np.std(runs[name]["q"][first:, :3] - base["q"][first:, :3], axis=0))
        print(f"sigma_q {name:12s} hip {sigma[0]:.3f}  knee {sigma[1]:.3f}  ankle {sigma[2]:.3f} deg")


if __name__ == "__main__":
    main()
