"""How high the planner's model hops at a frequency over a wider excitation family than the design searches.

    scripts/run.sh python scripts/hop_family.py [--frequency 2.5] [--members 150] [--seed 1] [--no-identify]

The design (biobiped_planning.hop_design) searches theta = B + shift A + scale A sin(w t + phi), one
scale and one shift for every motor. This samples members with a scale, a shift and a phase lag of
their own per joint (hip, knee, ankle; both legs alike; scale 0.4-2, shift -0.8-0.8, knee and ankle
lags -1.2-1.2 rad behind the hip), runs the design model (its identified losses from the hung
robot's excitation, as `biobiped execute --identify` does; `--no-identify`: none) for 12 cycles
from standing and reports each member's last four cycles: a period-one hop when their heights lie
within 10 mm and their duty factors within 0.02. Ends with the highest period-one hops and the
spring bound of hop_design.reach.
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

from biobiped_bringup.configs import controller_config, planning_config, robot_and_model
from biobiped_bringup.learning import identified_model
from biobiped_planning.hop_design import model_hop, reach

PERIOD_ONE = (0.010, 0.02)      # the last four cycles' height range [m] and duty factor range of a period-one hop
JUDGED = 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frequency", type=float, default=2.5)
    parser.add_argument("--members", type=int, default=150)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-identify", action="store_true")
    args = parser.parse_args()
    configs = robot_and_model(None, [], (), (), False, "ideal")
    model = configs.model
    planning = planning_config(None, [], 2.0, 10)
    if not args.no_identify:
        model, _ = identified_model(configs.robot, model, planning, controller_config(None, "pd", []), 2.0, None, print)
    phase = np.radians(planning.excitation.phase_deg)
    rng = np.random.default_rng(args.seed)
    periodic = []
    for _ in tqdm(range(args.members), desc="members", unit="run"):
        scale, shift = rng.uniform(0.4, 2.0, 3), rng.uniform(-0.8, 0.8, 3)
        lag = np.concatenate([[0.0], rng.uniform(-1.2, 1.2, 2)])
        try:
            hop = model_hop(model, args.frequency, scale, shift, phase, cycles=12, lag=lag)
        except (ValueError, RuntimeError):          # a member the model does not survive
            continue
        heights, duties = hop.heights[-JUDGED:], hop.duties[-JUDGED:]
        if np.ptp(heights) <= PERIOD_ONE[0] and np.ptp(duties) <= PERIOD_ONE[1]:
            periodic.append((float(heights.mean()), float(duties.mean()), scale, shift, lag))
    periodic.sort(key=lambda member: -member[0])
    print(f"{len(periodic)} of {args.members} members hop with period one at {args.frequency:g} Hz; the highest:")
    for height, duty, scale, shift, lag in periodic[:8]:
        print(f"  {height:.3f} m, duty {duty:.3f}: scale {np.round(scale, 2)}, shift {np.round(shift, 2)}, "
              f"lag {np.round(lag, 2)} rad")
    if periodic:
        print(reach(model, periodic[0][0], args.frequency))


if __name__ == "__main__":
    main()
