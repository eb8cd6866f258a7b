"""Lockstep loop rate through sim_node, against a bare rclpy ping-pong of the same message sizes.

    scripts/run.sh python bench/lockstep.py [--seconds S]

Both run between two processes on this machine, with DDS on loopback:
1. lockstep: the installed ``sim_node`` (lockstep mode) and, here, a minimal echo node that
   answers each new ``/joint_states`` with a MotorCommands stamped like it (the hold command);
   one round trip = one control period of simulation (8 physics steps and six state messages);
2. ping-pong: a bare echo process answering a JointState of 6 joints with a MotorCommands of 6
   motors, nothing else done on either side.
It prints control periods per second, round trips per second, and their ratio.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import rclpy
from biobiped_msgs.msg import MotorCommands
from sensor_msgs.msg import JointState

from biobiped_sim.config import load_plant_config
from biobiped_sim.messages import msg_from_command, stamp_ns
from biobiped_sim.plant import Plant
from biobiped_sim.sim_node import COMMAND_QOS, STATE_QOS

PONG = r'''
import rclpy, signal, sys
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
from biobiped_msgs.msg import MotorCommands
from sensor_msgs.msg import JointState
from biobiped_sim.sim_node import COMMAND_QOS, STATE_QOS
rclpy.init()
node = rclpy.create_node("bench_pong")
reply = MotorCommands(name=[f"m{i}" for i in range(6)], mode=bytes(6), voltage=[0.0] * 6, position=[0.0] * 6,
                      velocity=[0.0] * 6, kp=[0.0] * 6, kd=[0.0] * 6, feedforward_voltage=[0.0] * 6)
pub = node.create_publisher(MotorCommands, "/bench/pong", COMMAND_QOS)
def on_ping(msg):
    reply.header.stamp = msg.header.stamp
    pub.publish(reply)
node.create_subscription(JointState, "/bench/ping", on_ping, STATE_QOS)
print("ready", flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
'''


def spin_until(node, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError("timed out")
        rclpy.spin_once(node, timeout_sec=0.01)


def lockstep_rate(node, seconds: float) -> float:
    exe = subprocess.run([sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as p;"
                          "print(p('biobiped_sim'))"], capture_output=True, text=True, check=True).stdout.strip()
    params = pathlib.Path(tempfile.mkdtemp()) / "params.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    sim:\n      mode: lockstep\n")
    proc = subprocess.Popen([f"{exe}/lib/biobiped_sim/sim_node", "--ros-args", "--params-file", str(params)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # the hold command, made once and re-stamped (as the ping-pong's reply is made once)
        reply = msg_from_command(Plant(load_plant_config()).hold_command("q_flex"), 0)
        pub = node.create_publisher(MotorCommands, "/biobiped/motor_commands", COMMAND_QOS)
        state = {"last": -1, "count": 0}

        def on_state(msg):
            ns = stamp_ns(msg.header.stamp)
            if ns == state["last"]:
                return
            state["last"] = ns
            state["count"] += 1
            reply.header.stamp = msg.header.stamp
            pub.publish(reply)

        sub = node.create_subscription(JointState, "/joint_states", on_state, STATE_QOS)
        spin_until(node, lambda: state["count"] > 200, 60)     # warm up
        start, n0 = time.perf_counter(), state["count"]
        spin_until(node, lambda: time.perf_counter() - start > seconds, seconds + 10)
        rate = (state["count"] - n0) / (time.perf_counter() - start)
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
        return rate
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def pingpong_rate(node, seconds: float) -> float:
    proc = subprocess.Popen([sys.executable, "-c", PONG], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        pub = node.create_publisher(JointState, "/bench/ping", STATE_QOS)
        ping = JointState(name=[f"j{i}" for i in range(6)], position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)
        state = {"count": 0}

        def on_pong(msg):
            state["count"] += 1
            ping.header.stamp.nanosec = state["count"] % 1_000_000_000
            pub.publish(ping)

        sub = node.create_subscription(MotorCommands, "/bench/pong", on_pong, COMMAND_QOS)
        spin_until(node, lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 30)
        pub.publish(ping)
        spin_until(node, lambda: state["count"] > 200, 30)
        start, n0 = time.perf_counter(), state["count"]
        spin_until(node, lambda: time.perf_counter() - start > seconds, seconds + 10)
        return (state["count"] - n0) / (time.perf_counter() - start)
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST", "run through scripts/run.sh"
    rclpy.init()
    node = rclpy.create_node("bench_lockstep")
    try:
        pingpong = pingpong_rate(node, args.seconds)
        lockstep = lockstep_rate(node, args.seconds)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    print(f"bare rclpy ping-pong (JointState 6 -> MotorCommands 6): {pingpong:8.0f} round trips/s")
    print(f"lockstep through sim_node (echo controller)          : {lockstep:8.0f} control periods/s "
          f"({lockstep * 1e-3:.2f}x real time at 1 kHz)")
    print(f"ratio lockstep / ping-pong                           : {lockstep / pingpong:8.3f}")
    plant = Plant(load_plant_config())
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    start = time.perf_counter()
    plant.advance(1000)
    period = (time.perf_counter() - start) / 1000
    ceiling = 1.0 / (1.0 / pingpong + period)
    print(f"ceiling: one round trip + one plant period ({period * 1e3:.3f} ms), no message work: "
          f"{ceiling:.0f}/s, ratio {ceiling / pingpong:.3f}")


if __name__ == "__main__":
    main()
