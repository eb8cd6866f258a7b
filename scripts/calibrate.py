"""Calibration of the estimated parameters against the paper's hopping (issue 6, item 5).

    scripts/run.sh python scripts/calibrate.py evaluate [--set KEY=VALUE ...]
    scripts/run.sh python scripts/calibrate.py search --iterations 150 [--seed 1] [--set ...]
    scripts/run.sh python scripts/calibrate.py neighbours [--set ...]

``evaluate`` runs the study in process without bags (open-loop excitation, Step 2 on its q and
tau_e,J, model-based run; the same Plant, Controller and step2 as ``biobiped hop``) and prints the
duty factor, hop height, sigma_q and the energy ratio. ``search`` is the (1+1) evolution strategy
that produced the "calibrated" values of config/biobiped1.yaml: it perturbs the keys of SPACE
within their ranges and keeps a candidate when the cost (distance to the paper's duty factor and
hop height, cycle-to-cycle spread, sigma_q beyond 0.7 x the paper's, energy beyond 0.98 x the open
loop's; the worse of the candidate and a slightly nudged copy) drops. ``neighbours`` evaluates
the shipped point and seven close to it (phase, mass split, sole pitch, physics step). ``filters``
runs Step 2's filter settings on the robot's sensors (``biobiped hop --sensors robot``). Plant keys
are given as --set overrides, planning keys as --set planning.KEY.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing

import numpy as np

from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_bringup.metrics import run_metrics, table2
from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_model.config import ROBOT_SENSORS, load_plant_config
from biobiped_model.params import override
from biobiped_planning.config import PlanningConfig
from biobiped_planning.excitation import excitation
from biobiped_planning.reference import JointReference
from biobiped_planning.steps import step2
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors

PAPER_DUTY, PAPER_HOP = 0.2557, 0.26
PAPER_SIGMA_Q = np.array([0.8252, 1.7741, 3.0559])
CYCLES, FREQUENCY = 10, 2.0
# key, low, high: the ranges the config comments state
SPACE = [("robot.foot.sole_pitch_at_zero_deg", 12.0, 20.0), ("robot.foot.length", 0.13, 0.17),
         ("robot.foot.heel_distance", 0.03, 0.06), ("structures.vas.lever_angle_deg", 20.0, 75.0),
         ("structures.vas.guide_point.x", 0.03, 0.07), ("robot.trunk.mass", 4.0, 6.0),
         ("structures.gl_ilio.stiffness", 80.0, 300.0), ("lever_scale", 0.8, 1.25),
         ("shank_fraction", 0.12, 0.45), ("planning.excitation.phase_deg", 90.0, 180.0)]


def overrides_of(x) -> list[str]:
    """--set strings of a point of SPACE (10 kg in total; the legs' mass split thigh/shank/foot)."""
    v = dict(zip((k for k, _, _ in SPACE), x, strict=True))
    per_leg = (10.0 - v["robot.trunk.mass"]) / 2
    foot = 0.3 * per_leg / 2.8
    shank = (per_leg - foot) * v["shank_fraction"]
    levers = [round(float(0.01 * (i + 1) * v["lever_scale"]), 6) for i in range(1, 5)]
    out = [f"{k}={v[k]:.6g}" for k in ("robot.foot.sole_pitch_at_zero_deg", "robot.foot.length",
                                         "robot.foot.heel_distance", "structures.vas.lever_angle_deg",
                                         "robot.trunk.mass", "structures.gl_ilio.stiffness",
                                         "planning.excitation.phase_deg")]
    return out + [f"structures.vas.guide_point=[{v['structures.vas.guide_point.x']:.6g},0.15]",
                  f"robot.thigh.mass={per_leg - foot - shank:.6g}", f"robot.shank.mass={shank:.6g}",
                  f"robot.foot.mass={foot:.6g}", f"structures.attachment_levers={levers}"]


def evaluate(sets: list[str], robot_sets: tuple[str, ...] = ()) -> dict:
    """The study in process: ``sets`` change the robot and the model, ``robot_sets`` the simulated
    robot only (e.g. its sensors)."""
    plant_sets = [s for s in sets if not s.startswith("planning.")]
    planning = override(PlanningConfig(), [s[len("planning."):] for s in sets if s.startswith("planning.")])
    config = load_plant_config(None, plant_sets)
    robot = override(config, robot_sets, "robot:")
    periods = int(round(CYCLES / FREQUENCY / config.simulation.control_period))
    runs = {}
    for mode in ("pd", "feedforward_pd"):
        plant = Plant(robot)
        plant.reset("q_flex")
        if mode == "pd":
            trajectory = excitation(plant, FREQUENCY, CYCLES, planning.excitation.phase)
        else:
            t = np.arange(periods + 1) * config.simulation.control_period
            trajectory = step2(JointReference(t, runs["pd"].measured_q, runs["pd"].measured_effort, "open loop"),
                               config, planning)
        controller = Controller(dataclasses.replace(ControllerConfig(), mode=mode), config, trajectory)
        runs[mode] = run_closed_loop(plant, controller, periods,
                                     sensors=Sensors(robot, config, plant.readout_layout()))
    # the study's metrics (biobiped_bringup.metrics), on the runs' arrays instead of their bags
    open_loop = run_metrics(runs["pd"], FREQUENCY, CYCLES)
    model_based = run_metrics(runs["feedforward_pd"], FREQUENCY, CYCLES)
    sigma = table2(runs["pd"], runs["feedforward_pd"], FREQUENCY)["sigma_q_deg"]
    spread = np.std(open_loop["duty_factor_per_cycle"]) + np.std(open_loop["hop_height_per_cycle_m"])
    return {"duty_factor": open_loop["duty_factor"], "hop_height_m": open_loop["hop_height_m"],
            "spread": float(spread), "sigma_q_deg": [round(sigma[j], 4) for j in ("hip", "knee", "ankle")],
            "energy_ratio": model_based["electrical_energy_J"] / open_loop["electrical_energy_J"]}


def cost(r: dict) -> float:
    c = ((r["duty_factor"] - PAPER_DUTY) / 0.03) ** 2 + ((r["hop_height_m"] - PAPER_HOP) / 0.04) ** 2
    c += 10 * r["spread"] + 3 * float(np.sum(np.maximum(np.array(r["sigma_q_deg"]) / PAPER_SIGMA_Q - 0.7, 0) ** 2))
    return c + 100 * max(0.0, r["energy_ratio"] - 0.98)


# A chaotic hop replicates by luck: each candidate is also run nudged by this much (0.3 deg of
# phase, 3 g moved from the legs to the trunk) and scored by the worse of the two.
NUDGE = np.array([0, 0, 0, 0, 0, 0.003, 0, 0, 0, 0.3])


def _scored(args):
    x, sets = args
    try:
        nominal = evaluate(overrides_of(x) + sets)
        nudged = evaluate(overrides_of(x + NUDGE) + sets)
    except Exception as err:  # noqa: BLE001  (a diverging candidate is just a bad one)
        return x, math.inf, {"error": str(err)[:200]}
    worst = dict(nominal, sigma_q_deg=np.maximum(nominal["sigma_q_deg"], nudged["sigma_q_deg"]).tolist(),
                 energy_ratio=max(nominal["energy_ratio"], nudged["energy_ratio"]),
                 spread=max(nominal["spread"], nudged["spread"]))
    return x, cost(worst), dict(nominal, nudged_sigma_q_deg=nudged["sigma_q_deg"],
                                nudged_energy_ratio=nudged["energy_ratio"])


def search(x0, iterations: int, seed: int, sets: list[str]) -> None:
    low, high = np.array([s[1] for s in SPACE]), np.array([s[2] for s in SPACE])
    rng = np.random.default_rng(seed)
    with multiprocessing.Pool(2) as pool:
        x, best, r = _scored((np.asarray(x0, float), sets))
        print(json.dumps({"iteration": 0, "cost": best, **r, "set": overrides_of(x)}), flush=True)
        sigma = 0.08
        for it in range(1, iterations + 1):
            trials = [(np.clip(x + rng.normal(size=x.size) * sigma * (high - low), low, high), sets) for _ in range(2)]
            for y, c, r in pool.map(_scored, trials):
                if c < best:
                    x, best, sigma = y, c, min(sigma * 1.3, 0.25)
                    print(json.dumps({"iteration": it, "cost": round(c, 3), **r, "set": overrides_of(x)}), flush=True)
                else:
                    sigma = max(sigma * 0.95, 0.02)
        print(f"done: best cost {best:.3f}", flush=True)


START = "[16.76, 0.1582, 0.0475, 20.0, 0.0427, 4.9676, 208.1, 1.23, 0.14858, 145.9]"


def neighbours(x0, sets: list[str]) -> None:
    """The shipped point and seven close to it: how much of the result is the point's luck."""
    x0 = np.asarray(x0, float)

    def moved(i, dx):
        x = x0.copy()
        x[i] += dx
        return overrides_of(x)
    cases = {"as shipped": [], "phase +0.3 deg": moved(9, 0.3), "phase -0.3 deg": moved(9, -0.3),
             "trunk +3 g (legs -3 g)": moved(5, 0.003), "trunk -3 g (legs +3 g)": moved(5, -0.003),
             "sole pitch +0.1 deg": moved(0, 0.1),
             "the previous calibration's mass split": ["robot.thigh.mass=2.01143", "robot.shank.mass=0.274286",
                                                        "robot.foot.mass=0.274286"],
             "half the physics step": ["simulation.physics_step=6.25e-5"]}
    with multiprocessing.Pool(2) as pool:
        results = pool.map(evaluate, [c + sets for c in cases.values()])
    print(f"{'point':40s} {'duty':>6s} {'hop [m]':>8s}   sigma_q hip / knee / ankle [deg]   energy vs open loop")
    for name, r in zip(cases, results, strict=True):
        s = r["sigma_q_deg"]
        print(f"{name:40s} {r['duty_factor']:6.3f} {r['hop_height_m']:8.3f}   {s[0]:6.3f} / {s[1]:6.3f} / {s[2]:6.3f}"
              f"           {r['energy_ratio']:.4f}")


def _filtered(args):
    (cutoff_in, cutoff_out, order), sets = args
    grid = [f"planning.filtering.input_cutoff={cutoff_in}", f"planning.filtering.output_cutoff={cutoff_out}",
            f"planning.filtering.order={order}"]
    robot = tuple(f"{k}={v}" for k, v in ROBOT_SENSORS.items())
    try:
        return (cutoff_in, cutoff_out, order), evaluate(sets + grid, robot)
    except Exception as err:  # noqa: BLE001  (a filter that breaks the plan is a result too)
        return (cutoff_in, cutoff_out, order), {"error": str(err)[:120]}


def filters(sets: list[str]) -> None:
    """Step 2 on the robot's sensors (biobiped hop --sensors robot): the input filter's cutoff (on
    q and the tau_e,J estimate, before the inverse and the fourfold derivative), the output
    filter's (on theta_d, before its derivatives), and the Butterworth order, against sigma_q and
    the energy ratio."""
    grid = [(i, o, n) for n in (2, 4) for o in (150.0, 75.0) for i in (0.0, 300.0, 100.0, 50.0)]
    with multiprocessing.Pool(2) as pool:
        results = pool.map(_filtered, [(g, sets) for g in grid])
    print(f"{'input [Hz]':>10s} {'output [Hz]':>11s} {'order':>5s}   sigma_q hip / knee / ankle [deg]   energy vs open loop")
    for (i, o, n), r in results:
        if "error" in r:
            print(f"{i or 'off':>10} {o:>11g} {n:>5d}   {r['error']}")
            continue
        q = r["sigma_q_deg"]
        print(f"{i or 'off':>10} {o:>11g} {n:>5d}   {q[0]:6.3f} / {q[1]:6.3f} / {q[2]:6.3f}           {r['energy_ratio']:.4f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=("evaluate", "search", "neighbours", "filters"))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--start", default=START,
                        help="starting point in SPACE order (JSON list); default: the calibrated values")
    args = parser.parse_args()
    if args.command == "evaluate":
        print(json.dumps(evaluate(args.set), indent=1))
    elif args.command == "filters":
        filters(args.set)
    elif args.command == "neighbours":
        neighbours(json.loads(args.start), args.set)
    else:
        search(json.loads(args.start), args.iterations, args.seed, args.set)


if __name__ == "__main__":
    main()
