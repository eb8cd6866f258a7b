"""Memory over a long realtime run (issue 15, item 6): sim_node (realtime), planning_node,
controller_node and the recorder as processes for --minutes; every process's resident memory
(RSS) sampled every 10 s. Prints each process's RSS after the first minute and at the end, and
the growth in between (issue 15's aim: < 5 %).

    scripts/run.sh python bench/soak.py [--minutes 10]

Not in `make bench` (it takes the minutes it is given); the recorder's bag goes to a temporary
folder and is deleted.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import signal
import subprocess
import tempfile
import time

import psutil

from biobiped_bringup.study import params_file
from biobiped_model.config import load_plant_config
from biobiped_ros.executables import resolve_executable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", "177")
    cycles = int(args.minutes * 60 * 2 + 20)      # a plan longer than the run (2 Hz)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        file = params_file(tmp / "params.yaml", load_plant_config(), {
            "sim_node": {"sim": {"mode": "realtime"}, "use_sim_time": False},
            "planning_node": {"reference": {"source": "excitation"}, "planning": {"excitation": {"cycles": cycles}}},
            "controller_node": {"use_sim_time": False},
        })
        ros_args = ["--ros-args", "--params-file", str(file)]
        procs = {
            "recorder": subprocess.Popen([str(resolve_executable("biobiped_bringup", "recorder")), "--out", str(tmp / "bag")],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
            "sim_node": subprocess.Popen([str(resolve_executable("biobiped_sim", "sim_node")), *ros_args],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
            "planning_node": subprocess.Popen([str(resolve_executable("biobiped_planning", "planning_node")), *ros_args],
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
            "controller_node": subprocess.Popen([str(resolve_executable("biobiped_control", "controller_node")), *ros_args],
                                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        }
        samples: dict[str, list[tuple[float, int]]] = {n: [] for n in procs}
        start = time.monotonic()
        try:
            while time.monotonic() - start < args.minutes * 60:
                for name, proc in procs.items():
                    if proc.poll() is not None:
                        raise SystemExit(f"{name} exited with {proc.returncode}")
                    samples[name].append((time.monotonic() - start, psutil.Process(proc.pid).memory_info().rss))
                time.sleep(10)
        finally:
            for proc in procs.values():
                proc.send_signal(signal.SIGINT)
            for proc in procs.values():
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
    print(f"{args.minutes:g} min in realtime; RSS after the first minute -> at the end:")
    for name, rows in samples.items():
        first = next((rss for t, rss in rows if t >= 60), rows[0][1])
        last = rows[-1][1]
        print(f"  {name:<16} {first / 2**20:8.1f} MiB -> {last / 2**20:8.1f} MiB  ({100 * (last - first) / first:+.2f} %)")


if __name__ == "__main__":
    main()
