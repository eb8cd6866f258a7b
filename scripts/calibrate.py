"""Calibration of the estimated parameters against the paper's hopping.

    scripts/run.sh python scripts/calibrate.py evaluate [--set KEY=VALUE ...]
    scripts/run.sh python scripts/calibrate.py search --iterations 150 [--seed 1] [--set ...]
    scripts/run.sh python scripts/calibrate.py neighbours [--set ...]

``evaluate`` runs the study in process without bags (``biobiped_bringup.pipeline.hop``: open-loop
excitation, Step 2 on its q and tau_e,J, model-based run, as ``biobiped hop``) and prints the
duty factor, hop height, sigma_q and the energy ratio. ``search`` is a (1+1) evolution strategy:
it perturbs the keys of SPACE within their ranges and keeps a candidate when the cost drops — the
open loop's distance to the paper's duty factor and hop height and its cycle-to-cycle spread, the
worse of the candidate and a slightly nudged copy (:func:`cost`: nothing of the model-based run).
The values config/biobiped1.yaml ships were found with this objective (its header says how).
``evaluate`` and ``neighbours`` print the model-based run's figures too (the ``paper`` route), which
the search never reads. ``neighbours`` evaluates
the shipped point and seven close to it (phase, mass split, sole pitch, physics step). ``filters``
runs Step 2's filter settings on the robot's sensors (``biobiped hop --sensors robot``). Plant keys
are given as --set overrides, planning keys as --set planning.KEY.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing

import numpy as np

from biobiped_bringup import pipeline
from biobiped_bringup.configs import planning_config, split_overrides
from biobiped_bringup.metrics import run_metrics, table2
from biobiped_model.config import ROBOT_SENSORS, load_plant_config
from biobiped_model.params import override

PAPER_DUTY, PAPER_HOP = 0.2557, 0.26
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


def _configs(sets: list[str], robot_sets: tuple[str, ...] = ()):
    plant_sets, node_sets = split_overrides(sets)
    planning = planning_config(None, node_sets, FREQUENCY, CYCLES)
    config = load_plant_config(None, plant_sets)
    return override(config, robot_sets, "robot:"), config, planning


def _open_loop_figures(run) -> dict:
    figures = run_metrics(run, FREQUENCY, CYCLES)
    spread = np.std(figures["duty_factor_per_cycle"]) + np.std(figures["hop_height_per_cycle_m"])
    return {"duty_factor": figures["duty_factor"], "hop_height_m": figures["hop_height_m"], "spread": float(spread)}


def open_loop(sets: list[str]) -> dict:
    """The open-loop excitation alone, in process (the study's run 1): duty factor, hop height and
    their cycle-to-cycle spread — all the calibration's objective reads."""
    robot, config, planning = _configs(sets)
    runner = pipeline.InProcess(robot, config, planning, FREQUENCY, CYCLES)
    runner.run("open_loop", None)
    return _open_loop_figures(runner.samples("open_loop"))


def evaluate(sets: list[str], robot_sets: tuple[str, ...] = ()) -> dict:
    """The study in process (:func:`biobiped_bringup.pipeline.hop`, no bags): ``sets`` change the
    robot and the model, ``robot_sets`` the simulated robot only (e.g. its sensors). Reported, never
    fitted: the calibration's cost reads the open loop's figures only."""
    robot, config, planning = _configs(sets, robot_sets)
    outcome = pipeline.hop(pipeline.InProcess(robot, config, planning, FREQUENCY, CYCLES), config, planning)
    # the study's metrics (biobiped_bringup.metrics), on the runs' arrays instead of their bags
    sigma = table2(outcome.open_loop, outcome.model_based, FREQUENCY)["sigma_q_deg"]
    energy = {name: run_metrics(run, FREQUENCY, CYCLES)["electrical_energy_J"]
              for name, run in (("open_loop", outcome.open_loop), ("model_based", outcome.model_based))}
    return {**_open_loop_figures(outcome.open_loop), "sigma_q_deg": [round(sigma[j], 4) for j in ("hip", "knee", "ankle")],
            "energy_ratio": energy["model_based"] / energy["open_loop"]}


def cost(r: dict) -> float:
    """Distance of the open loop to what the paper reports of its own open loop (duty factor 25.57 %,
    hop height 0.26 m: highest minus lowest hip height per cycle, the study's definition) and the
    cycle-to-cycle spread. Nothing of the model-based run enters (tests/test_calibration.py)."""
    c = ((r["duty_factor"] - PAPER_DUTY) / 0.03) ** 2 + ((r["hop_height_m"] - PAPER_HOP) / 0.04) ** 2
    return c + 10 * r["spread"]


# A chaotic hop replicates by luck: each candidate is also run nudged by this much (0.3 deg of
# phase, 3 g moved from the legs to the trunk) and scored by the worse of the two.
NUDGE = np.array([0, 0, 0, 0, 0, 0.003, 0, 0, 0, 0.3])


def _scored(args):
    x, sets = args
    try:
        nominal = open_loop(overrides_of(x) + sets)
        nudged = open_loop(overrides_of(x + NUDGE) + sets)
    except Exception as err:  # noqa: BLE001  (a diverging candidate is just a bad one)
        return x, math.inf, {"error": str(err)[:200]}
    return x, max(cost(nominal), cost(nudged)), dict(nominal, nudged=nudged)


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


START = "[12.51, 0.1482, 0.0482, 26.68, 0.0532, 6.0, 185.1, 1.25, 0.12, 141.6]"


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
             "the previous calibration's mass split": ["robot.thigh.mass=1.9128", "robot.shank.mass=0.3338",
                                                        "robot.foot.mass=0.2696"],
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
