"""The stack on the wall clock at 1 kHz: sim_node in realtime, controller_node
on the wall clock (as on the hardware), planning_node publishing the excitation, and a recording.

    scripts/run.sh python bench/realtime.py [--seconds S] [--setups a,b,...] [--loops python,compiled]
                                            [--cpus "sim_node=0 controller_node=1 ..."]

Setups, measured in turns in one run (each from a fresh start of its processes):
- ``bare``: sim + controller, nothing recorded (the baseline);
- ``recorder``: + the recorder as its own process (``biobiped record``: 8 topics at 1 kHz through DDS,
  at its default niceness 10 or ``--recorder-nice``), with the messages it lost (its summary);
- ``killed``: the ``recorder`` setup whose recorder is SIGKILLed at the end: how much sim time before
  the kill its repaired bag lacks (the last /joint_states stamp against the last /clock the bench saw);
- ``tap``: + the sim's in-process tap (``sim.record``: the sim writes its own serialized states and
  the commands it receives; a small subscriber in the same process takes the rest).
Per setup, after ``--warm-up`` s (start-up and first hop, not counted): real-time factor (sim time
over wall time between two of the sim's diagnostics), the sim's wall-clock period p50/p99/max,
command latency (state published -> its first command applied, on the sim's own clock)
p50/p99/max, periods the controller missed (states it never answered), answers that came after the
next state was out, periods the sim gave up to resynchronise, the controller's overruns, and CPU
per process (% of one core) and what it is per control period (ms of CPU). Each setup runs with
each of ``--loops``: the controller's per-period path in Python (rclpy) or compiled
(``controller.loop: compiled``, biobiped_rt's C loop). The ratios print against ``bare`` and, per
setup, the compiled loop's controller CPU against the Python one's. ``--cpus`` pins processes to
cores (``taskset -c``), as on a robot's computer: ``NAME=LIST`` per process, separated by spaces
(sim_node, controller_node, planning_node, recorder; LIST as taskset takes it: 0, 0-1, 0,1), the
others unpinned.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import sys
import tempfile
import time

import psutil
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from biobiped_bringup.configs import params_file
from biobiped_model.config import load_plant_config
from biobiped_ros.domains import private_domain
from biobiped_ros.executables import resolve_executable
from biobiped_ros.executor import spin_until
from biobiped_ros.processes import Supervisor

SETUPS = ("bare", "recorder", "killed", "tap")


def parse_cpus(spec: str) -> dict[str, str]:
    """``--cpus``: {process name: taskset's CPU list}."""
    names = ("sim_node", "controller_node", "planning_node", "recorder")
    pins = {}
    for item in filter(None, (part.strip() for part in spec.replace(";", " ").split())):
        name, _, cpus = item.partition("=")
        if name not in names or not cpus or not all(c.isdigit() or c in "-," for c in cpus):
            raise SystemExit(f"--cpus {item!r}: give NAME=LIST with NAME one of {', '.join(names)} and LIST like 0 or 0-1")
        pins[name] = cpus
    return pins


def last_stamp(bag: pathlib.Path) -> int:
    """The last /joint_states stamp of a killed recorder's bag, repaired first (biobiped_data.bags)."""
    from biobiped_data.bags import read_messages, repair  # noqa: PLC0415

    repair(bag)
    last = 0
    for _, _, msg in read_messages(bag, ["/joint_states"]):
        last = max(last, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
    return last


def run_setup(setup: str, seconds: float, warm_up: float, tmp: pathlib.Path, controller_loop: str = "python",
              cpus: dict[str, str] | None = None, recorder_nice: int | None = None) -> dict:
    sim = {"mode": "realtime", "start_paused": True}
    if setup == "tap":
        sim["record"] = str(tmp / f"bag-{setup}-{controller_loop}")
    name = f"{setup}-{controller_loop}"
    file = params_file(tmp / f"params-{name}.yaml", load_plant_config(), {
        "sim_node": {"sim": sim, "use_sim_time": False},
        "planning_node": {"reference": {"source": "excitation"},
                          "planning": {"excitation": {"cycles": int((seconds + warm_up) * 2 + 10)}}},
        "controller_node": {"use_sim_time": False, "controller": {"loop": controller_loop}},
    })
    ros_args = ["--ros-args", "--params-file", str(file)]
    (tmp / name).mkdir()
    children = Supervisor(tmp / name)      # logs, checks, stop in reverse
    cpus = cpus or {}

    def start(package: str, executable: str, *args: str) -> None:
        argv = [str(resolve_executable(package, executable)), *args]
        children.start(executable, ["taskset", "-c", cpus[executable], *argv] if executable in cpus else argv)

    recording = setup in ("recorder", "killed")
    if recording:
        start("biobiped_bringup", "recorder", "--out", str(tmp / f"bag-{name}"),
              *(() if recorder_nice is None else ("--nice", str(recorder_nice))))
    for executable, package in (("planning_node", "biobiped_planning"), ("controller_node", "biobiped_control"),
                                ("sim_node", "biobiped_sim")):
        start(package, executable, *ros_args)
    procs = {c.name: c.proc for c in children.children}
    node = rclpy.create_node(f"bench_realtime_{setup}_{controller_loop}")
    seen: dict[str, dict] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for s in msg.status:
            seen[s.name] = {"t": time.monotonic(), "level": s.level[0], "message": s.message,
                            **{kv.key: kv.value for kv in s.values}}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
    clock = {"ns": 0}
    node.create_subscription(Clock, "/clock", lambda m: clock.update(ns=m.clock.sec * 1_000_000_000 + m.clock.nanosec), 10)

    def wait(condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout

        def done() -> bool:
            children.check()
            if time.monotonic() > deadline:
                raise SystemExit(f"{setup}: timed out waiting for {what}")
            return condition()
        spin_until(node, done)

    try:
        wait(lambda: "biobiped_control: controller" in seen and node.count_publishers("/joint_states") >= 1
             and node.count_subscribers("/biobiped/motor_commands") >= 1, 90,
             "the controller to be active (its diagnostics) and the sim up")
        if recording:
            wait(lambda: node.count_subscribers("/biobiped/contacts") >= 1, 60, "the recorder")
        time.sleep(1.0)
        resume = node.create_client(SetBool, "/sim_node/set_paused")
        wait(resume.service_is_ready, 30, "the sim's pause service")
        future = resume.call_async(SetBool.Request(data=False))
        wait(future.done, 10, "the sim to run")
        t0 = time.monotonic()
        wait(lambda: time.monotonic() - t0 > warm_up, warm_up + 10, "the warm-up")
        # the percentiles of the measured span alone (not the start-up's first answers)
        reset = node.create_client(Trigger, "/sim_node/reset_statistics")
        wait(reset.service_is_ready, 10, "the sim's statistics service")
        future = reset.call_async(Trigger.Request())
        wait(future.done, 10, "the statistics reset")
        seen.pop("biobiped_sim: loop", None)
        wait(lambda: "biobiped_sim: loop" in seen, 10, "loop diagnostics after the reset")
        cpu0 = {n: p.cpu_times() for n, p in ((n, psutil.Process(p.pid)) for n, p in procs.items())}
        first = dict(seen["biobiped_sim: loop"]), dict(seen["biobiped_sim: drives"]), dict(seen["biobiped_control: controller"])
        t1 = time.monotonic()
        wait(lambda: time.monotonic() - t1 > seconds, seconds + 10, "the run")
        cpu1 = {n: psutil.Process(p.pid).cpu_times() for n, p in procs.items()}
        wall = time.monotonic() - t1
        last = dict(seen["biobiped_sim: loop"]), dict(seen["biobiped_sim: drives"]), dict(seen["biobiped_control: controller"])
        lost_ms = None
        if setup == "killed":
            wait(lambda: True, 1, "a spin")
            killed_at = clock["ns"]
            children.kill("recorder")
            lost_ms = (killed_at - last_stamp(tmp / f"bag-{name}")) * 1e-6
    finally:
        node.destroy_node()
        children.stop_all()
    recorder_lost = None
    if setup == "recorder":     # its summary, printed as it stopped (biobiped_bringup.recorder.Recorder.close)
        found = re.findall(r"^  lost: (\d+) message", (tmp / name / "recorder.log").read_text(), re.MULTILINE)
        recorder_lost = int(found[-1]) if found else None
    sim_dt = float(last[1]["sim_time"]) - float(first[1]["sim_time"])
    cpu = {n: 100 * ((cpu1[n].user + cpu1[n].system) - (cpu0[n].user + cpu0[n].system)) / wall for n in procs}
    loop = last[0]
    return {"setup": setup, "loop": controller_loop, "rtf": sim_dt / (last[1]["t"] - first[1]["t"]),
            "period": [loop[f"period_{k}_ms"] for k in ("p50", "p99", "max")],
            "latency": [loop[f"command_latency_{k}_ms"] for k in ("p50", "p99", "max")],
            "missed": int(last[0]["missed_periods"]) - int(first[0]["missed_periods"]),
            "late": int(last[0]["late_commands"]) - int(first[0]["late_commands"]),
            "behind": int(last[0]["periods_behind"]) - int(first[0]["periods_behind"]),
            "overruns": int(last[2]["overruns"]) - int(first[2]["overruns"]),
            "trips": int(last[1]["watchdog_trips"]) - int(first[1]["watchdog_trips"]),
            "cpu": cpu, "lost_ms": lost_ms, "recorder_lost": recorder_lost}


def main() -> None:
    os.environ["ROS_DOMAIN_ID"] = str(private_domain())      # not the workspace's (biobiped_ros.domains)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="measured per setup")
    parser.add_argument("--warm-up", type=float, default=3.0, help="s run before measuring")
    parser.add_argument("--setups", default=",".join(SETUPS))
    parser.add_argument("--loops", default="python,compiled", help="the controller's per-period path(s)")
    parser.add_argument("--cpus", default="", help="pin processes: NAME=LIST[ NAME=LIST...] (taskset -c LIST)")
    parser.add_argument("--recorder-nice", type=int, help="the recorder's --nice (default: its own, 10)")
    args = parser.parse_args()
    pins = parse_cpus(args.cpus)
    loops = [s for s in args.loops.split(",") if s]
    if not loops or set(loops) - {"python", "compiled"}:
        sys.exit(f"--loops {args.loops!r}: give python, compiled or both")
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST", "run through scripts/run.sh"
    setups = [s for s in args.setups.split(",") if s]
    unknown = sorted(set(setups) - set(SETUPS))
    if unknown:
        sys.exit(f"unknown setup(s) {unknown}; valid: {', '.join(SETUPS)}")
    rclpy.init()
    results = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for setup, loop in ((s, lp) for s in setups for lp in loops):
                r = run_setup(setup, args.seconds, args.warm_up, pathlib.Path(tmp), loop, pins, args.recorder_nice)
                results.append(r)
                per_period = {n: c / 100 for n, c in r["cpu"].items()}   # a share of a core x the 1 ms period
                print(f"{setup:9s} {loop:8s} real-time factor {r['rtf']:.4f}; period p50/p99/max {'/'.join(r['period'])} ms; "
                      f"command latency p50/p99/max {'/'.join(r['latency'])} ms; missed {r['missed']}, "
                      f"answered after the next state {r['late']}, "
                      f"given up {r['behind']}, controller overruns {r['overruns']}, watchdog trips {r['trips']}; "
                      "CPU " + ", ".join(f"{n} {c:.0f} % ({per_period[n]:.3f} ms per period)"
                                         for n, c in r["cpu"].items())
                      + ("" if r["lost_ms"] is None else f"; SIGKILLed recorder: {r['lost_ms']:.0f} ms of sim time "
                         "before the kill not in its repaired bag")
                      + ("" if r["recorder_lost"] is None else f"; the recorder lost {r['recorder_lost']} message(s) "
                         "over its whole run (its summary)"), flush=True)
    finally:
        rclpy.shutdown()
    for loop in loops:
        base = next((r for r in results if r["setup"] == "bare" and r["loop"] == loop), None)
        for r in results:
            if base is not None and r is not base and r["loop"] == loop:
                print(f"ratio {r['setup']}/bare ({loop}): real-time factor {r['rtf'] / base['rtf']:.3f}, "
                      f"sim CPU {r['cpu']['sim_node'] / base['cpu']['sim_node']:.2f}")
    for setup in setups:
        pair = {r["loop"]: r for r in results if r["setup"] == setup}
        if len(pair) == 2:
            print(f"ratio compiled/python ({setup}): controller CPU "
                  f"{pair['compiled']['cpu']['controller_node'] / pair['python']['cpu']['controller_node']:.3f}, "
                  f"missed {pair['compiled']['missed']} vs {pair['python']['missed']}")


if __name__ == "__main__":
    main()
