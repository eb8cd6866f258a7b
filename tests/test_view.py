"""The live view (biobiped_viz.view): a WebSocket client speaking Foxglove's protocol connects to
the server on a free loopback port, subscribes to /joint_states and the 3-D scene, and gets
messages that decode — the stack's CDR with rclpy, the scene (foxglove_msgs/msg/SceneUpdate, ROS 2
CDR) with rosbags from nothing but the schema the server advertised; the server listens on 127.0.0.1
only."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

import numpy as np
import psutil
import pytest


class Client(threading.Thread):
    """A Foxglove WebSocket client in its own thread: advertised channels and received messages."""

    def __init__(self, port: int, topics: list[str]):
        super().__init__(daemon=True)
        self.port, self.topics = port, topics
        self.channels: dict[str, dict] = {}
        self.messages: dict[str, list[bytes]] = {t: [] for t in topics}
        self.subprotocol = None
        self.error: BaseException | None = None
        self.done = threading.Event()

    def run(self) -> None:
        try:
            asyncio.run(self._run())
        except BaseException as err:  # noqa: BLE001 -- reported by the test
            self.error = err

    async def _run(self) -> None:
        import websockets

        async with websockets.connect(f"ws://127.0.0.1:{self.port}",
                                      subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
            self.subprotocol = ws.subprotocol
            subscribed: dict[int, str] = {}
            deadline = time.monotonic() + 30
            while not self.done.is_set() and time.monotonic() < deadline:
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(raw, str):
                    msg = json.loads(raw)
                    if msg.get("op") == "advertise":
                        wanted = []
                        for channel in msg["channels"]:
                            self.channels[channel["topic"]] = channel
                            if channel["topic"] in self.topics:
                                sub_id = len(subscribed) + 1
                                subscribed[sub_id] = channel["topic"]
                                wanted.append({"id": sub_id, "channelId": channel["id"]})
                        if wanted:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                elif raw[0] == 0x01:                       # message data: op, subscription id, log time, payload
                    sub_id, _ = struct.unpack_from("<IQ", raw, 1)
                    if sub_id in subscribed:
                        self.messages[subscribed[sub_id]].append(bytes(raw[13:]))


def decode_with_schema(channel: dict, payload: bytes):
    """A ros2msg channel's message decoded with a type store built from its advertised schema alone."""
    from rosbags.typesys import Stores, get_typestore

    from biobiped_viz.foxglove_msgs import types_from_schema

    store = get_typestore(Stores.EMPTY)
    name = channel["schemaName"]
    store.register(types_from_schema(name, channel["schema"]))
    return store.deserialize_cdr(payload, name)


@pytest.fixture
def view(ros, config):
    from biobiped_viz.view import LiveView

    node = ros.node("live_view")
    v = LiveView(node, config, port=0, scene_rate=50.0)
    yield v
    v.close()


def test_a_foxglove_client_gets_joint_states_and_the_scene_on_loopback(ros, config, view):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from biobiped_data.bags import message_class
    from biobiped_data.topics import TOPICS
    from biobiped_ros import qos
    from biobiped_ros.messages import STATE_TOPICS, StateMessages
    from biobiped_sim.plant import Plant

    listening = [c for c in psutil.Process().net_connections("tcp") if c.status == psutil.CONN_LISTEN
                 and c.laddr.port == view.port]
    assert listening and all(c.laddr.ip == "127.0.0.1" for c in listening), listening

    plant = Plant(config)
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    states = StateMessages(plant)
    talker = ros.node("state_talker")
    pubs = {name: talker.create_publisher(message_class(TOPICS[topic]), topic, qos.STATE)
            for name, (topic, _) in STATE_TOPICS.items()}
    ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), timeout=30,
                   what="the view's subscriptions")
    client = Client(view.port, ["/joint_states", "/biobiped/scene"])
    client.start()
    k = 0

    def enough() -> bool:
        return len(client.messages["/joint_states"]) >= 5 and len(client.messages["/biobiped/scene"]) >= 2

    deadline = time.monotonic() + 30
    heights = {}
    while not enough():
        assert time.monotonic() < deadline, (client.error, {t: len(m) for t, m in client.messages.items()})
        assert client.error is None, client.error
        plant.advance()
        k += 1
        heights[k * 1_000_000] = plant.base_height()
        for name, data in states.serialize(k * 1_000_000).items():
            pubs[name].publish(data)
        ros.spin_for(0.005)
    client.done.set()
    client.join(timeout=10)
    assert client.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
    joint = client.channels["/joint_states"]
    assert joint["encoding"] == "cdr" and joint["schemaEncoding"] == "ros2msg"
    assert joint["schemaName"] == "sensor_msgs/msg/JointState" and "float64[] position" in joint["schema"]
    msg = deserialize_message(client.messages["/joint_states"][-1], JointState)
    assert list(msg.name) == ["left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle"]
    assert np.all(np.isfinite(msg.position)) and 0 < msg.header.stamp.nanosec <= k * 1_000_000
    scene = client.channels["/biobiped/scene"]
    assert scene["schemaName"] == "foxglove_msgs/msg/SceneUpdate" and scene["encoding"] == "cdr"
    assert scene["schemaEncoding"] == "ros2msg"
    update = decode_with_schema(scene, client.messages["/biobiped/scene"][-1])
    entity = update.entities[0]
    assert entity.frame_id == "world" and len(entity.cubes) == 1
    assert len(entity.lines) == 2 + 8                         # two legs, eight cables
    trunk_z = entity.cubes[0].pose.position.z
    stamp = entity.timestamp.sec * 1_000_000_000 + entity.timestamp.nanosec
    # the state it was posed from: the trunk where the plant had it then
    assert trunk_z == pytest.approx(heights[stamp], abs=1e-9), (trunk_z, heights[stamp])
    assert len(entity.arrows) == 2 and all(a.shaft_length > 0.05 for a in entity.arrows)   # standing: both GRFs
    every = {t for t in TOPICS}
    assert every | {"/biobiped/scene"} <= set(client.channels), "every stack topic is advertised"


def test_the_view_listens_on_loopback_unless_asked():
    from biobiped_viz.view import arguments

    assert arguments().parse_args([]).host == "127.0.0.1"
    assert arguments().parse_args(["--host", "0.0.0.0"]).host == "0.0.0.0"      # only when asked


def run_sh(*words: str) -> list[str]:
    """``bash scripts/run.sh <words>``: a shell of its own, as a user types the command in a terminal."""
    import pathlib

    return ["bash", str(pathlib.Path(__file__).resolve().parents[1] / "scripts" / "run.sh"), *words]


@pytest.mark.process
@pytest.mark.slow
def test_a_sim_and_a_view_started_in_two_shells_find_each_other(tmp_path):
    """Two terminals, as the README has them: the sim (realtime) in one, the view in the other; the
    view's Foxglove client gets the sim's joint states. (Both in this test's private domain,
    exported as a user would; that each shell of the workspace gets the same domain without it is
    test_packages' test.)"""
    from biobiped_ros.processes import Supervisor

    with Supervisor(tmp_path / "logs") as procs:
        procs.start("sim", run_sh("biobiped", "run", "biobiped_sim", "sim_node", "--ros-args",
                                  "-p", "sim.mode:=realtime", "-p", "use_sim_time:=false"))
        procs.start("view", run_sh("biobiped", "view", "--port", "0"))
        port = int(procs.wait_for_output("view", r"ws://127\.0\.0\.1:(\d+)", 60).group(1))
        client = Client(port, ["/joint_states"])
        client.start()
        deadline = time.monotonic() + 60
        while len(client.messages["/joint_states"]) < 20:
            assert client.error is None, client.error
            assert time.monotonic() < deadline, (f"{len(client.messages['/joint_states'])} joint states in 60 s\n"
                                                 f"view:\n{procs.output('view')[-2000:]}\nsim:\n{procs.output('sim')[-2000:]}")
            procs.check()
            time.sleep(0.1)
        client.done.set()
        client.join(timeout=10)


@pytest.mark.process
def test_a_view_with_no_sim_says_which_topics_have_no_publisher_on_which_domain(tmp_path):
    import os

    from biobiped_ros.processes import Supervisor

    with Supervisor(tmp_path / "logs") as procs:
        procs.start("view", run_sh("biobiped", "view", "--port", "0"))
        procs.wait_for_output("view", r"ws://127\.0\.0\.1:\d+", 60)
        started = time.monotonic()
        line = procs.wait_for_output("view", r"no publisher on [^\n]*", 10).group(0)
        took = time.monotonic() - started
    assert "/joint_states" in line and f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" in line, line
    assert took < 5.0, f"said so {took:.1f} s after it served"


def test_a_peer_watch_names_the_silent_topics_once_and_says_when_a_peer_comes(ros):
    """biobiped_ros.peers.PeerWatch on a node of its own: no publisher on /joint_states at the first
    check (one warning naming the topic and the domain), then one comes (logged, watch stops)."""
    from sensor_msgs.msg import JointState

    from biobiped_ros.peers import PeerWatch, missing_peers

    node = ros.node("watching")
    node.create_subscription(JointState, "/joint_states", lambda m: None, 10)
    watch = PeerWatch(node, ["/joint_states"], after=0.2)
    line = missing_peers(node, ["/joint_states"], "publisher")
    assert line.startswith(f"no publisher on /joint_states in ROS_DOMAIN_ID={ros.domain}:"), line
    ros.spin_until(lambda: watch.warned, timeout=5, what="the first check")
    assert watch.missing == ["/joint_states"]
    talker = ros.node("talker")
    talker.create_publisher(JointState, "/joint_states", 10)
    ros.spin_until(lambda: not watch.missing, timeout=10, what="the watch to see the publisher")
    assert watch.timer.is_canceled()
    assert missing_peers(node, ["/joint_states"], "publisher") is None
