"""Design studies and Monte Carlo throughput, all measured in this run.

    scripts/run.sh python bench/design.py [--samples N]

- a 64-design sweep (VAS x SOL stiffness, 8 x 8, Step 2 only) on the local process pool: its
  wall time, the nominal open-loop reference run included and without it;
- one robustness sample (open loop + Step 2 + model based on a perturbed robot with the robot's
  encoders, 10 cycles at 2 Hz, no bags) in this process: its time, and the plant's own physics
  (kernel.advance) within it;
- the process pool's speed-up: N samples with 1 worker and with every core, the workers' start-up
  (spawn, imports, loading the compiled kernels) included;
- the steady state: K warm processes each running 3 samples at once against one alone.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import os
import pathlib
import pstats
import sys
import tempfile
import time

from biobiped_bringup.configs import planning_config, robot_and_model
from biobiped_design import robustness
from biobiped_design.parallel import run_tasks
from biobiped_design.sweep import run_sweep
from biobiped_ros.domains import private_domain
from biobiped_ros.processes import Supervisor


def sample_tasks(n: int):
    configs = robot_and_model(None, sensors="robot")
    spec = robustness.load_spec(pathlib.Path(__file__).resolve().parents[1] / "config" / "robustness.yaml")
    return robustness.sample_tasks(dataclasses.replace(spec, samples=n), configs, planning_config(None, [], 2.0, 10),
                                   2.0, 10)


def warm_worker(first: int) -> None:
    """One process: warm up on a sample, then time 3 more (printed as seconds)."""
    tasks = sample_tasks(first + 4)
    robustness.sample_task(tasks[first][1])
    start = time.perf_counter()
    for _, task in tasks[first + 1:first + 4]:
        robustness.sample_task(task)
    print(time.perf_counter() - start, flush=True)


def steady_state(cores: int) -> tuple[float, float]:
    """Seconds for 3 samples in one warm process alone, and the mean over ``cores`` processes at once."""
    with Supervisor(pathlib.Path(tempfile.mkdtemp())) as procs:
        def seconds(names: list[str]) -> list[float]:
            for name in names:
                procs.start(name, [sys.executable, __file__, "--warm-worker", "0"])
            return [float(procs.finish(name, None, timeout=600)[1].split()[-1]) for name in names]

        alone = seconds(["alone"])[0]
        together = seconds([f"together-{k}" for k in range(cores)])
    return alone, sum(together) / len(together)


def main() -> None:
    os.environ["ROS_DOMAIN_ID"] = str(private_domain())      # not the workspace's (biobiped_ros.domains)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--warm-worker", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.warm_worker is not None:
        warm_worker(args.warm_worker)
        return
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        start = time.perf_counter()
        rows = run_sweep(["structures.vas.stiffness=8e3:24e3:8", "structures.sol.stiffness=7e3:20e3:8"], tmp / "sweep")
        total = time.perf_counter() - start
        report = (tmp / "sweep" / "report.md").read_text()
        planning_s = float(report.split(" designs (")[1].split(" in ")[1].split(" s;")[0])
        print(f"sweep of {len(rows)} designs (8 x 8 and the nominal, Step 2 only, {cores} workers): {total:.1f} s "
              f"in all; {planning_s:.1f} s for the reference run and the designs (the aim: under a minute)")
        tasks = sample_tasks(args.samples)
        robustness.sample_task(tasks[0][1])                          # compiled kernels loaded
        profile = cProfile.Profile()
        start = time.perf_counter()
        profile.runcall(robustness.sample_task, tasks[0][1])
        one = time.perf_counter() - start
        stats = pstats.Stats(profile)
        physics = sum(v[2] for k, v in stats.stats.items() if k[2] == "<built-in method biobiped_sim.kernel.advance>")
        start = time.perf_counter()
        robustness.sample_task(tasks[0][1])
        one = min(one, time.perf_counter() - start)
        print(f"one robustness sample, 10 cycles, this process: {one:.2f} s (aim <= 1 s); the plant's physics "
              f"(kernel.advance, profiled run) {physics:.2f} s of it")
        start = time.perf_counter()
        serial = run_tasks(robustness.sample_task, tasks, tmp / "serial.jsonl", workers=1, label="1 worker")
        t1 = time.perf_counter() - start
        start = time.perf_counter()
        pooled = run_tasks(robustness.sample_task, tasks, tmp / "pool.jsonl", workers=cores, label=f"{cores} workers")
        tn = time.perf_counter() - start
        same = [{k: v for k, v in r.items()} for r in serial] == [{k: v for k, v in r.items()} for r in pooled]
        print(f"{args.samples} samples: 1 worker {t1:.1f} s, {cores} workers {tn:.1f} s: speed-up {t1 / tn:.2f}x "
              f"(aim >= 1.8 on 2 cores; spawning the workers included); rows identical: {same}")
    alone, together = steady_state(cores)
    print(f"steady state: 3 samples in one warm process {alone:.2f} s alone, {together:.2f} s each with {cores} at once: "
          f"{cores} x {alone / together:.2f} = {cores * alone / together:.2f}x the throughput of one")


if __name__ == "__main__":
    main()
