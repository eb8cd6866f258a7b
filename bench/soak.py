"""Memory over a long realtime run: sim_node (realtime), planning_node,
controller_node and the recorder as processes for --minutes; every process's resident memory
(RSS) sampled every 10 s. Prints each process's RSS after the first minute and at the end, and
the growth in between (the aim: < 5 %).

    scripts/run.sh python bench/soak.py [--minutes 10]

Not in `make bench` (it takes the minutes it is given); the recorder's bag goes to a temporary
folder and is deleted.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

import psutil

from biobiped_bringup.configs import params_file
from biobiped_model.config import load_plant_config
from biobiped_ros.domains import private_domain
from biobiped_ros.processes import Supervisor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(private_domain())      # not the workspace's (biobiped_ros.domains)
    cycles = int(args.minutes * 60 * 2 + 20)      # a plan longer than the run (2 Hz)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        file = params_file(tmp / "params.yaml", load_plant_config(), {
            "sim_node": {"sim": {"mode": "realtime"}, "use_sim_time": False},
            "planning_node": {"reference": {"source": "excitation"}, "planning": {"excitation": {"cycles": cycles}}},
            "controller_node": {"use_sim_time": False},
        })
        ros_args = ["--ros-args", "--params-file", str(file)]
        children = Supervisor(tmp)      # logs, checks, stop in reverse
        children.start_node("biobiped_bringup", "recorder", "--out", str(tmp / "bag"))
        for name, package in (("sim_node", "biobiped_sim"), ("planning_node", "biobiped_planning"),
                              ("controller_node", "biobiped_control")):
            children.start_node(package, name, *ros_args)
        procs = {c.name: c.proc for c in children.children}
        samples: dict[str, list[tuple[float, int]]] = {n: [] for n in procs}
        start = time.monotonic()
        try:
            while time.monotonic() - start < args.minutes * 60:
                children.check()
                for name, proc in procs.items():
                    samples[name].append((time.monotonic() - start, psutil.Process(proc.pid).memory_info().rss))
                time.sleep(10)
        finally:
            children.stop_all()
    print(f"{args.minutes:g} min in realtime; RSS after the first minute -> at the end:")
    for name, rows in samples.items():
        first = next((rss for t, rss in rows if t >= 60), rows[0][1])
        last = rows[-1][1]
        print(f"  {name:<16} {first / 2**20:8.1f} MiB -> {last / 2**20:8.1f} MiB  ({100 * (last - first) / first:+.2f} %)")


if __name__ == "__main__":
    main()
