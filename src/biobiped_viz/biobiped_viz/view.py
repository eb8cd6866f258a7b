"""``biobiped view``: the running stack in Foxglove, over Foxglove's WebSocket protocol.

A node subscribes raw to the stack's topics (:data:`biobiped_data.bags.TOPICS`) and forwards
each message's CDR bytes unchanged on a channel of the same name, with its ``ros2msg`` schema
(rosbags' message definitions, the same the bags carry). It also draws the robot as a 3-D scene
in Foxglove's own schema — ``/biobiped/scene`` (foxglove_msgs/msg/SceneUpdate as ROS 2 CDR, the
scene the sim's bags carry: :mod:`biobiped_viz.scene`) — at ``--scene-rate`` from the latest
ground-truth joint and motor states, trunk height, tendon and contact states, posed with the
plant's own model (MuJoCo's forward kinematics of the MJCF the sim runs). The server binds to
127.0.0.1 unless ``--host`` says otherwise.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from biobiped_data.topics import SCENE_TOPIC


class Scene:
    """The robot's scene (:class:`biobiped_viz.scene.RobotScene`) posed from recorded states with
    the plant's own model (:class:`biobiped_viz.render.PosedModel`)."""

    def __init__(self, config):
        from biobiped_viz.render import PosedModel  # noqa: PLC0415
        from biobiped_viz.scene import RobotScene  # noqa: PLC0415

        self.posed = PosedModel(config)
        self.scene = RobotScene(self.posed.model)

    def update(self, q, theta, hip_height, tendon_names=(), slack=(), in_contact=(False, False), grf=None,
               stamp_ns=0) -> bytes:
        """The scene of this state, serialized (ROS 2 CDR of foxglove_msgs/msg/SceneUpdate)."""
        self.posed.pose(q, theta, hip_height)
        return self.scene.serialize(self.posed.data, dict(zip(tendon_names, slack, strict=False)), in_contact,
                                    grf, stamp_ns)


def ros2msg_schemas(topics: dict[str, str]) -> dict[str, tuple[str, bytes]]:
    """topic -> (type name, ros2msg definition with its dependencies), as the bags' MCAP carries them."""
    from biobiped_data.bag_writer import typestore  # noqa: PLC0415

    store = typestore()
    return {t: (name, store.generate_msgdef(name, ros_version=2)[0].encode()) for t, name in topics.items()}


class LiveView:
    """The node and the Foxglove server (:func:`foxglove.start_server`)."""

    def __init__(self, node, config, host: str = "127.0.0.1", port: int = 8765, scene_rate: float = 30.0,
                 topics: dict[str, str] | None = None):
        import foxglove  # noqa: PLC0415

        from biobiped_data.bags import message_class  # noqa: PLC0415
        from biobiped_data.topics import SCENE_TOPICS, TOPICS, qos_for  # noqa: PLC0415
        from biobiped_ros.messages import StateDecoder  # noqa: PLC0415
        from biobiped_ros.peers import PeerWatch, sim_states  # noqa: PLC0415

        self.node = node
        self.topics = dict(topics or TOPICS)
        self.server = foxglove.start_server(name="biobiped", host=host, port=port)
        self.channels = {}
        for topic, (name, definition) in ros2msg_schemas({**self.topics, **SCENE_TOPICS}).items():
            self.channels[topic] = foxglove.Channel(topic, message_encoding="cdr",
                                                    schema=foxglove.Schema(name=name, encoding="ros2msg", data=definition))
        for topic in self.topics:
            node.create_subscription(message_class(self.topics[topic]), topic,
                                     lambda data, t=topic: self.on_message(t, data), qos_for(topic), raw=True)
        self.peers = PeerWatch(node, sim_states(list(self.topics)))     # says so when no sim publishes
        self.scene_channel = self.channels[SCENE_TOPIC]
        self.scene = Scene(config)
        self.decoders = {t: StateDecoder(k) for t, k in (("/biobiped/ground_truth/joint_states", "JointState"),
                                                          ("/biobiped/ground_truth/motor_states", "MotorStates"),
                                                          ("/joint_states", "JointState"),
                                                          ("/biobiped/motor_states", "MotorStates"))}
        self.latest: dict[str, object] = {}
        self.scenes = 0
        node.create_timer(1.0 / scene_rate, self.publish_scene)

    @property
    def port(self) -> int:
        return self.server.port

    def on_message(self, topic: str, data: bytes) -> None:
        from biobiped_data.bag_writer import leading_stamp  # noqa: PLC0415

        stamp = leading_stamp(data)
        self.channels[topic].log(bytes(data), log_time=stamp if stamp is not None else time.time_ns())
        self.latest[topic] = data

    def _state(self):
        from rclpy.serialization import deserialize_message  # noqa: PLC0415

        from biobiped_data.bags import message_class  # noqa: PLC0415

        truth = "/biobiped/ground_truth/joint_states" in self.latest
        jt = "/biobiped/ground_truth/joint_states" if truth else "/joint_states"
        mt = "/biobiped/ground_truth/motor_states" if truth else "/biobiped/motor_states"
        if jt not in self.latest or mt not in self.latest or "/biobiped/base_odometry" not in self.latest:
            return None
        ns, _, q, _ = self.decoders[jt].decode(self.latest[jt])
        _, _, theta, _ = self.decoders[mt].decode(self.latest[mt])
        odom = deserialize_message(self.latest["/biobiped/base_odometry"], message_class(self.topics["/biobiped/base_odometry"]))
        names, slack, contact, grf = (), (), (False, False), None
        if "/biobiped/tendon_states" in self.latest:
            t = deserialize_message(self.latest["/biobiped/tendon_states"], message_class(self.topics["/biobiped/tendon_states"]))
            names, slack = tuple(t.name), tuple(t.slack)
        if "/biobiped/contacts" in self.latest:
            c = deserialize_message(self.latest["/biobiped/contacts"], message_class(self.topics["/biobiped/contacts"]))
            contact = tuple(bool(v) for v in c.in_contact)
            grf = np.array([[f.x, f.y, f.z] for f in c.force]) if len(c.force) == len(contact) else None
        return q, theta, odom.pose.pose.position.z, names, slack, contact, grf, ns

    def publish_scene(self) -> None:
        state = self._state()
        if state is None:
            return
        *args, ns = state
        if not all(np.all(np.isfinite(a)) for a in args[:2]):
            return
        self.scene_channel.log(self.scene.update(*args, stamp_ns=ns), log_time=ns)
        self.scenes += 1

    def close(self) -> None:
        self.server.stop()


def arguments():
    """The command line of ``biobiped view``."""
    import argparse  # noqa: PLC0415

    parser = argparse.ArgumentParser(prog="biobiped view", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1", help="the address to listen on (default: loopback only)")
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--scene-rate", type=float, default=30.0, help="Hz of the 3-D scene")
    parser.add_argument("--config", help="the plant config (default: the installed one)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``biobiped view [--host H] [--port P] [--scene-rate HZ] [--config FILE]`` (and the node
    executable ``viewer``): serve the stack to Foxglove until SIGINT/SIGTERM."""
    import rclpy  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from biobiped_model.config import load_plant_config  # noqa: PLC0415
    from biobiped_ros.executor import bounded_teardown, spin_until, stop_on_signals  # noqa: PLC0415

    parser = arguments()
    args = parser.parse_args(argv)
    if not 0 < args.scene_rate <= 200:
        parser.error(f"--scene-rate {args.scene_rate:g}: give 0 < Hz <= 200")
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = rclpy.create_node("biobiped_view")
    try:
        view = LiveView(node, load_plant_config(args.config) if args.config else load_plant_config(), args.host,
                        args.port, args.scene_rate)
    except (OSError, RuntimeError, ValueError) as err:
        print(f"biobiped view: {err}", file=sys.stderr)
        return 2
    print(f"Foxglove: open ws://{args.host}:{view.port} (Foxglove > Open connection > Foxglove WebSocket)", flush=True)
    try:
        spin_until(node, stop.is_set)
    finally:
        view.close()
        with bounded_teardown():
            node.destroy_node()
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
