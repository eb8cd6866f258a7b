"""Lockstep loop rate through sim_node, against a bare rclpy ping-pong of the same message sizes.

    scripts/run.sh python bench/lockstep.py [--seconds S] [--rounds N]

Both run between two processes on this machine, with DDS on loopback:
1. lockstep: the installed ``sim_node`` (lockstep mode) and, here, a minimal echo node that
   answers each new ``/joint_states`` with a MotorCommands stamped like it (the hold command);
   one round trip = one control period of simulation (8 physics steps and six state messages);
2. ping-pong: a bare echo process answering a JointState of 6 joints with a MotorCommands of 6
   motors, nothing else done on either side.
Both far ends stay up for the whole run and the two are measured in turns, ``--rounds`` times
``--seconds`` each (the machine's speed drifts; turns see the same drift). Every process spins
one executor holding its node, waiting without a timeout (rclpy.spin_once(node, timeout_sec=...)
costs more per call than a round trip). It prints both rates per round, and the ratio of their
medians.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from biobiped_model.config import load_plant_config
from biobiped_msgs.msg import MotorCommands
from biobiped_ros import qos
from biobiped_ros.domains import private_domain
from biobiped_ros.messages import msg_from_command, stamp_ns
from biobiped_ros.processes import Supervisor
from biobiped_sim.plant import Plant

PONG = r'''
import rclpy, signal, sys
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
from biobiped_msgs.msg import MotorCommands
from sensor_msgs.msg import JointState
from biobiped_ros import qos
rclpy.init()
node = rclpy.create_node("bench_pong")
reply = MotorCommands(name=[f"m{i}" for i in range(6)], mode=bytes(6), voltage=[0.0] * 6, position=[0.0] * 6,
                      velocity=[0.0] * 6, kp=[0.0] * 6, kd=[0.0] * 6, feedforward_voltage=[0.0] * 6)
pub = node.create_publisher(MotorCommands, "/bench/pong", qos.COMMAND_IN)
def on_ping(msg):
    reply.header.stamp = msg.header.stamp
    pub.publish(reply)
node.create_subscription(JointState, "/bench/ping", on_ping, qos.STATE)
print("ready", flush=True)
try:
    rclpy.spin(node)      # one executor, no timeout
except BaseException:
    pass
'''


class Bench:
    """The bench's own side of both loops: one node on one executor."""

    def __init__(self):
        self.node = rclpy.create_node("bench_lockstep")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.node.create_timer(0.05, lambda: None)      # bounds each wait, for the deadlines
        self.active = None                               # "lockstep", "pingpong" or None
        self.count = 0
        self.last_state: JointState | None = None
        self.last_ns = -1
        # the lockstep reply: the hold command, made once and re-stamped (as the pong's reply is)
        self.reply = msg_from_command(Plant(load_plant_config()).hold_command("q_flex"), 0)
        self.command_pub = self.node.create_publisher(MotorCommands, "/biobiped/motor_commands", qos.COMMAND_IN)
        self.node.create_subscription(JointState, "/joint_states", self.on_state, qos.STATE)
        self.ping = JointState(name=[f"j{i}" for i in range(6)], position=[0.0] * 6, velocity=[0.0] * 6,
                               effort=[0.0] * 6)
        self.ping_pub = self.node.create_publisher(JointState, "/bench/ping", qos.STATE)
        self.pong_sub = self.node.create_subscription(MotorCommands, "/bench/pong", self.on_pong, qos.COMMAND_IN)

    def on_state(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns == self.last_ns:                           # a republished copy of the waiting state
            return
        self.last_ns, self.last_state = ns, msg
        if self.active == "lockstep":
            self.answer(msg)

    def answer(self, msg: JointState) -> None:
        self.count += 1
        self.reply.header.stamp = msg.header.stamp
        self.command_pub.publish(self.reply)

    def on_pong(self, msg: MotorCommands) -> None:
        if self.active != "pingpong":
            return
        self.count += 1
        self.ping.header.stamp.nanosec = self.count % 1_000_000_000
        self.ping_pub.publish(self.ping)

    def spin_until(self, condition, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise RuntimeError("timed out")
            self.executor.spin_once()

    def rate(self, loop: str, seconds: float, warm_up: int = 200) -> float:
        """Round trips per second of ``loop`` over ``seconds`` (after ``warm_up`` round trips)."""
        self.active, self.count = loop, 0
        if loop == "lockstep":
            self.spin_until(lambda: self.last_state is not None, 60)
            self.answer(self.last_state)                 # the sim waits at this state
        else:
            self.spin_until(lambda: self.ping_pub.get_subscription_count() > 0
                            and self.pong_sub.get_publisher_count() > 0, 30)
            self.ping_pub.publish(self.ping)
        self.spin_until(lambda: self.count > warm_up, 60)
        start, n0 = time.perf_counter(), self.count
        self.spin_until(lambda: time.perf_counter() - start > seconds, seconds + 10)
        rate = (self.count - n0) / (time.perf_counter() - start)
        self.active = None
        return rate


def start_sim(procs: Supervisor) -> None:
    """The installed sim_node in lockstep mode, resolved as ``ros2 run`` does."""
    params = procs.logs / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    sim:\n      mode: lockstep\n")
    procs.start_node("biobiped_sim", "sim_node", "--ros-args", "--params-file", str(params))


def main() -> None:
    os.environ["ROS_DOMAIN_ID"] = str(private_domain())      # not the workspace's (biobiped_ros.domains)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per loop and round")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST", "run through scripts/run.sh"
    rclpy.init()
    pingpong, lockstep = [], []
    with Supervisor(pathlib.Path(tempfile.mkdtemp())) as procs:
        procs.start("pong", [sys.executable, "-c", PONG])
        start_sim(procs)
        procs.wait_for_output("pong", r"ready", timeout=60)
        bench = Bench()
        for k in range(args.rounds):
            pingpong.append(bench.rate("pingpong", args.seconds))
            lockstep.append(bench.rate("lockstep", args.seconds))
            print(f"round {k + 1}: ping-pong {pingpong[-1]:6.0f} round trips/s, lockstep {lockstep[-1]:6.0f} "
                  f"periods/s, ratio {lockstep[-1] / pingpong[-1]:.3f}", flush=True)
        bench.node.destroy_node()
        rclpy.shutdown()
    pp, ls = statistics.median(pingpong), statistics.median(lockstep)
    print(f"bare rclpy ping-pong (JointState 6 -> MotorCommands 6): {pp:8.0f} round trips/s (median)")
    print(f"lockstep through sim_node (echo controller)          : {ls:8.0f} control periods/s "
          f"({ls * 1e-3:.2f}x real time at 1 kHz; median)")
    print(f"ratio lockstep / ping-pong                           : {ls / pp:8.3f}")
    plant = Plant(load_plant_config())
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    start = time.perf_counter()
    plant.advance(1000)
    period = (time.perf_counter() - start) / 1000
    ceiling = 1.0 / (1.0 / pp + period)
    print(f"ceiling: one round trip + one plant period ({period * 1e3:.3f} ms), no message work: "
          f"{ceiling:.0f}/s, ratio {ceiling / pp:.3f}")


if __name__ == "__main__":
    main()
