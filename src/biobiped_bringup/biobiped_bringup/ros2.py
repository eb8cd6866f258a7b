"""``ros2``: the everyday ros2cli verbs on a pip-only workspace, on rclpy.

ros2cli, launch and rosbag2 have no wheels, so the workspace's environment has no ``ros2``; this
console script stands in for the verbs a user debugging a live stack types, with ros2cli's
arguments and output layout (YAML messages for ``echo``, ros2cli's ``hz`` lines):

    ros2 run PKG EXECUTABLE [ARGS]            ros2 topic list [-t] | info TOPIC | echo TOPIC [--once]
    ros2 topic hz TOPIC [--window N]          ros2 topic pub --once TOPIC TYPE 'YAML'
    ros2 node list | info NODE                ros2 param list NODE | get NODE NAME | describe NODE NAME
    ros2 param set NODE NAME VALUE            ros2 service list [-t] | call SERVICE TYPE ['YAML']
    ros2 lifecycle nodes | get NODE | set NODE TRANSITION
    ros2 bag info BAG | play BAG | record [-a | TOPIC ...] [-o OUT]
    ros2 interface show TYPE

Where a real ros2cli is importable (a native Jazzy install), :func:`main` hands over to it.
``ros2 launch`` and any other verb say what is not here and what to use instead. Every verb ends
cleanly on Ctrl-C; the process keeps DDS on loopback (rule 1).
"""

from __future__ import annotations

import argparse
import array
import importlib
import importlib.util
import math
import os
import pathlib
import sys
import time

import numpy as np
import yaml

from biobiped_bringup.errors import BringupError

DISCOVERY_S = 1.5          # how long a verb lets DDS discovery fill the graph before it reads it
SERVICE_TIMEOUT_S = 5.0
STACK_HINT = ("start the stack with `biobiped hop` (the study), or each node with `ros2 run PKG EXECUTABLE` in a "
              "terminal of its own (docs/running.md)")


class Ros2Error(BringupError, RuntimeError):
    """A verb that cannot do what was asked: said on stderr, exit code 1."""


class Stopped(BringupError):
    """Ctrl-C (SIGINT) or SIGTERM: the verb ends, exit code 0 (not an error: how a long verb stops)."""


# ----------------------------------------------------------------------------- messages
def message_class(type_name: str):
    """``pkg/msg/Name`` (or ``pkg/Name``) -> the message (or service) class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise Ros2Error(f"{type_name!r} is not a type name such as std_msgs/msg/String")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise Ros2Error(f"the type {type_name!r} is not installed") from None


def _plain(value):
    if hasattr(value, "get_fields_and_field_types"):
        return {name: _plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


class _Dumper(yaml.SafeDumper):
    pass


def _float(dumper, value: float):
    text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


_Dumper.add_representer(float, _float)


def message_to_yaml(msg) -> str:
    """A message as ros2cli's ``topic echo`` prints it: block YAML in field order."""
    return yaml.dump(_plain(msg), Dumper=_Dumper, sort_keys=False, default_flow_style=False, allow_unicode=True,
                     width=2**31)


def set_fields(msg, values: dict, where: str = "") -> None:
    """Fills ``msg`` from a mapping (``ros2 topic pub``'s and ``service call``'s YAML)."""
    if not isinstance(values, dict):
        raise Ros2Error(f"{where or 'the message'}: expected a mapping of field names, got {values!r}")
    fields = msg.get_fields_and_field_types()
    for name, value in values.items():
        if name not in fields:
            raise Ros2Error(f"{where + '.' if where else ''}{name}: no such field; the fields are {', '.join(fields)}")
        current = getattr(msg, name)
        if hasattr(current, "get_fields_and_field_types"):
            set_fields(current, value, f"{where + '.' if where else ''}{name}")
            continue
        try:
            setattr(msg, name, value)
        except (TypeError, ValueError, AssertionError) as err:
            raise Ros2Error(f"{where + '.' if where else ''}{name} = {value!r}: {err}") from None


def _parse_yaml(text: str | None, what: str) -> dict:
    if text is None or not text.strip():
        return {}
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise Ros2Error(f"{what}: not YAML: {err}") from None
    return {} if value is None else value


# ----------------------------------------------------------------------------- the node
class Session:
    """An rclpy context and a node of the verb's own (``_ros2_<pid>``), discovery given time."""

    def __init__(self) -> None:
        import rclpy  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

        from biobiped_ros.executor import stop_on_signals  # noqa: PLC0415

        # a signal only sets a flag, checked between spins (raised inside rclpy's C++ it comes out garbled)
        self.stop = stop_on_signals()
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"_ros2_{os.getpid()}", context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._discovered = False

    def discover(self, seconds: float = DISCOVERY_S) -> None:
        if not self._discovered:
            self.spin(seconds)
            self._discovered = True

    def spin_once(self, timeout: float) -> None:
        """One spin of at most ``timeout`` [s]; raises :class:`Stopped` once a signal came."""
        if self.stop.is_set():
            raise Stopped
        self.executor.spin_once(timeout_sec=timeout)
        if self.stop.is_set():
            raise Stopped

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, done, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not done():
            if time.monotonic() > end:
                return False
            self.spin_once(0.05)
        return True

    def own(self, name: str) -> bool:
        return name.lstrip("/").startswith("_ros2_")

    def nodes(self) -> list[str]:
        self.discover()
        out = []
        for name, namespace in self.node.get_node_names_and_namespaces():
            full = (namespace.rstrip("/") + "/" + name) if namespace != "/" else "/" + name
            if not self.own(name):
                out.append(full)
        return sorted(set(out))

    def split(self, node: str) -> tuple[str, str]:
        node = node if node.startswith("/") else "/" + node
        namespace, _, name = node.rpartition("/")
        return name, namespace or "/"

    def require_node(self, node: str) -> str:
        full = node if node.startswith("/") else "/" + node
        if full not in self.nodes():
            raise Ros2Error(f"Node not found: {full}")
        return full

    def call(self, service: str, kind, request, timeout: float = SERVICE_TIMEOUT_S):
        client = self.node.create_client(kind, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise Ros2Error(f"service {service} is not available (waited {timeout:g} s)")
            future = client.call_async(request)
            if not self.spin_until(future.done, timeout):
                raise Ros2Error(f"service {service}: no response within {timeout:g} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self.rclpy.shutdown(context=self.context)


def _topic_type(session: Session, topic: str, given: str | None = None) -> str:
    if given:
        return given
    session.discover()
    for name, types in session.node.get_topic_names_and_types():
        if name == topic:
            return types[0]
    raise Ros2Error(f"the type of {topic} cannot be determined: no publisher or subscription on the graph "
                    "(give the type, or start the node that publishes it)")


def _subscription_qos(session: Session, topic: str):
    """Reliable unless a publisher of the topic is best effort (then best effort: the two match)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    qos = QoSProfile(depth=100)
    for info in session.node.get_publishers_info_by_topic(topic):
        if info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


# ----------------------------------------------------------------------------- verbs
def topic_list(session: Session, args) -> int:
    session.discover()
    for name, types in sorted(session.node.get_topic_names_and_types()):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def topic_info(session: Session, args) -> int:
    kind = _topic_type(session, args.topic)
    print(f"Type: {kind}\n")
    pubs = [i for i in session.node.get_publishers_info_by_topic(args.topic) if not session.own(i.node_name)]
    subs = [i for i in session.node.get_subscriptions_info_by_topic(args.topic) if not session.own(i.node_name)]
    print(f"Publisher count: {len(pubs)}\n")
    if args.verbose:
        for i in pubs:
            print(f"Node name: {i.node_name}\nNode namespace: {i.node_namespace}\nTopic type: {i.topic_type}\n")
    print(f"Subscription count: {len(subs)}")
    if args.verbose:
        for i in subs:
            print(f"\nNode name: {i.node_name}\nNode namespace: {i.node_namespace}\nTopic type: {i.topic_type}")
    return 0


def topic_echo(session: Session, args) -> int:
    kind = message_class(_topic_type(session, args.topic, args.type))
    got = {"n": 0}

    def show(msg) -> None:
        if args.once and got["n"]:
            return
        got["n"] += 1
        sys.stdout.write(message_to_yaml(msg) + "---\n")
        sys.stdout.flush()

    session.node.create_subscription(kind, args.topic, show, _subscription_qos(session, args.topic))
    while not (args.once and got["n"]):
        session.spin_once(0.1)
    return 0


def topic_hz(session: Session, args) -> int:
    kind = message_class(_topic_type(session, args.topic, args.type))
    times: list[float] = []

    def stamp(_data) -> None:
        times.append(time.monotonic())
        if len(times) > args.window + 1:
            del times[: len(times) - args.window - 1]

    session.node.create_subscription(kind, args.topic, stamp, _subscription_qos(session, args.topic), raw=True)
    printed = 0
    next_print = time.monotonic() + 1.0
    while args.count is None or printed < args.count:
        session.spin_once(0.02)
        if time.monotonic() < next_print:
            continue
        next_print += 1.0
        if len(times) < 2:
            print("no new messages")
            continue
        gaps = np.diff(times)
        print(f"average rate: {1.0 / gaps.mean():.3f}\n\tmin: {gaps.min():.3f}s max: {gaps.max():.3f}s "
              f"std dev: {gaps.std():.5f}s window: {len(gaps) + 1}", flush=True)
        printed += 1
    return 0


def topic_pub(session: Session, args) -> int:
    if not args.once:
        raise Ros2Error("ros2 topic pub: only --once is implemented here (a rate or -t: use a node, "
                        "or call pub --once in a loop)")
    kind = message_class(args.type)
    msg = kind()
    set_fields(msg, _parse_yaml(args.values, "values"))
    publisher = session.node.create_publisher(kind, args.topic, 10)
    print("publisher: beginning loop")
    session.spin_until(lambda: publisher.get_subscription_count() > 0, 1.0)
    publisher.publish(msg)
    print(f"publishing #1: {msg}\n")
    session.spin(0.2)        # its reliable delivery
    return 0


def node_list(session: Session, args) -> int:
    for name in session.nodes():
        print(name)
    return 0


def node_info(session: Session, args) -> int:
    full = session.require_node(args.node)
    name, namespace = session.split(full)
    n = session.node
    print(full)
    for title, entries in (
            ("Subscribers", n.get_subscriber_names_and_types_by_node(name, namespace)),
            ("Publishers", n.get_publisher_names_and_types_by_node(name, namespace)),
            ("Service Servers", n.get_service_names_and_types_by_node(name, namespace)),
            ("Service Clients", n.get_client_names_and_types_by_node(name, namespace))):
        print(f"  {title}:")
        for topic, types in sorted(entries):
            print(f"    {topic}: {', '.join(types)}")
    print("  Action Servers:\n  Action Clients:")
    return 0


_TYPES = {1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array", 6: "boolean array",
          7: "integer array", 8: "double array", 9: "string array"}
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value", 5: "byte_array_value",
                 6: "bool_array_value", 7: "integer_array_value", 8: "double_array_value", 9: "string_array_value"}
_LABELS = {1: "Boolean value is", 2: "Integer value is", 3: "Double value is", 4: "String value is",
           5: "Byte values are", 6: "Boolean values are", 7: "Integer values are", 8: "Double values are",
           9: "String values are"}


def _param_call(session: Session, node: str, what: str, kind, **request):
    """The node's parameter service ``what`` called with ``request``'s fields."""
    return session.call(f"{session.require_node(node)}/{what}", kind, kind.Request(**request))


def _one(items, unset: str):
    """The one value or descriptor asked for; None (``unset`` printed) when the node has no such parameter."""
    item = items[0] if items else None
    if item is None or item.type == 0:
        print(unset)
        return None
    return item


def param_list(session: Session, args) -> int:
    from rcl_interfaces.srv import ListParameters  # noqa: PLC0415

    response = _param_call(session, args.node, "list_parameters", ListParameters)
    print(f"{session.require_node(args.node)}:")
    for name in sorted(response.result.names):
        print(f"  {name}")
    return 0


def param_get(session: Session, args) -> int:
    from rcl_interfaces.srv import GetParameters  # noqa: PLC0415

    value = _one(_param_call(session, args.node, "get_parameters", GetParameters, names=[args.name]).values,
                 "Parameter not set.")
    if value is None:
        return 1
    shown = getattr(value, _VALUE_FIELDS[value.type])
    if value.type >= 5:
        shown = list(shown)
    print(f"{_LABELS[value.type]}: {shown}")
    return 0


def param_describe(session: Session, args) -> int:
    from rcl_interfaces.srv import DescribeParameters  # noqa: PLC0415

    d = _one(_param_call(session, args.node, "describe_parameters", DescribeParameters, names=[args.name]).descriptors,
             f"Parameter not set: {args.name}")
    if d is None:
        return 1
    lines = [f"Parameter name: {d.name}", f"  Type: {_TYPES.get(d.type, d.type)}"]
    if d.description:
        lines.append(f"  Description: {d.description}")
    lines.append("  Constraints:")
    if d.read_only:
        lines.append("    Read only: true")
    if d.dynamic_typing:
        lines.append("    Dynamic typing: true")
    for r in list(d.floating_point_range) + list(d.integer_range):
        lines += [f"    Min value: {r.from_value}", f"    Max value: {r.to_value}"]
        if r.step:
            lines.append(f"    Step: {r.step}")
    if d.additional_constraints:
        lines.append(f"    {d.additional_constraints}")
    print("\n".join(lines))
    return 0


def _parameter_value(text: str):
    from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: PLC0415

    value = yaml.safe_load(text)
    out = ParameterValue()
    if isinstance(value, bool):
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        out.type, out.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, list) and value and all(isinstance(v, bool) for v in value):
        out.type, out.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, value
    elif isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        out.type, out.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, value
    elif isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                     for v in value):
        out.type, out.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(v) for v in value]
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        out.type, out.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, value
    else:
        out.type, out.string_value = ParameterType.PARAMETER_STRING, text
    return out


def param_set(session: Session, args) -> int:
    from rcl_interfaces.msg import Parameter  # noqa: PLC0415
    from rcl_interfaces.srv import SetParameters  # noqa: PLC0415

    result = _param_call(session, args.node, "set_parameters", SetParameters,
                         parameters=[Parameter(name=args.name, value=_parameter_value(args.value))]).results[0]
    if result.successful:
        print("Set parameter successful")
        return 0
    print(f"Setting parameter failed: {result.reason}" if result.reason else "Setting parameter failed")
    return 1


def service_list(session: Session, args) -> int:
    session.discover()
    for name, types in sorted(session.node.get_service_names_and_types()):
        if "/_ros2_" in name:
            continue
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def service_call(session: Session, args) -> int:
    kind = _service_class(args.type)
    request = kind.Request()
    set_fields(request, _parse_yaml(args.values, "values"))
    print(f"requester: making request: {request}\n")
    response = session.call(args.service, kind, request)
    print(f"response:\n{response}\n")
    return 0


def _service_class(type_name: str):
    """``pkg/srv/Name`` or ``pkg/Name`` -> the service class."""
    parts = type_name.split("/")
    return message_class("/".join([parts[0], "srv", parts[-1]]) if len(parts) == 2 else type_name)


_STATES = {0: "unknown", 1: "unconfigured", 2: "inactive", 3: "active", 4: "finalized"}


def lifecycle_nodes(session: Session, args) -> int:
    session.discover()
    names = sorted(name[: -len("/get_state")] for name, types in session.node.get_service_names_and_types()
                   if name.endswith("/get_state") and "lifecycle_msgs/srv/GetState" in types)
    for name in names:
        print(name)
    return 0


def lifecycle_get(session: Session, args) -> int:
    from lifecycle_msgs.srv import GetState  # noqa: PLC0415

    full = session.require_node(args.node)
    state = session.call(f"{full}/get_state", GetState, GetState.Request()).current_state
    print(f"{state.label} [{state.id}]")
    return 0


def lifecycle_set(session: Session, args) -> int:
    from lifecycle_msgs.msg import Transition  # noqa: PLC0415
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions  # noqa: PLC0415

    full = session.require_node(args.node)
    available = session.call(f"{full}/get_available_transitions", GetAvailableTransitions,
                             GetAvailableTransitions.Request()).available_transitions
    match = [t.transition for t in available if t.transition.label == args.transition
             or str(t.transition.id) == args.transition]
    if not match:
        labels = ", ".join(t.transition.label for t in available) or "none"
        raise Ros2Error(f"Unknown transition requested, available ones are: {labels}")
    response = session.call(f"{full}/change_state", ChangeState,
                            ChangeState.Request(transition=Transition(id=match[0].id, label=match[0].label)))
    print("Transitioning successful" if response.success else "Transitioning failed")
    return 0 if response.success else 1


def interface_show(args) -> int:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory  # noqa: PLC0415

    parts = args.type.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise Ros2Error(f"{args.type!r} is not a type name such as std_msgs/msg/String")
    try:
        share = pathlib.Path(get_package_share_directory(parts[0]))
    except PackageNotFoundError:
        raise Ros2Error(f"Unknown package '{parts[0]}'") from None
    path = share / parts[1] / f"{parts[2]}.{parts[1]}"
    if not path.exists():
        raise Ros2Error(f"Unknown interface '{args.type}'")
    print(path.read_text().rstrip("\n"))
    return 0


def bag(args, rest: list[str]) -> int:
    from biobiped_bringup import cli  # noqa: PLC0415

    if args.bag_verb == "info":
        return cli.main(["bag-info", *rest])
    if args.bag_verb == "play":
        play = argparse.ArgumentParser(prog="ros2 bag play")
        play.add_argument("bag")
        play.add_argument("-r", "--rate", type=float)
        play.add_argument("-l", "--loop", action="store_true")
        play.add_argument("--topics", nargs="+")
        play.add_argument("--clock", nargs="?", const=True, help="publish /clock from the bag's time")
        opts = play.parse_args(rest)
        return cli.main(["play", opts.bag] + (["--rate", str(opts.rate)] if opts.rate else [])
                        + (["--loop"] if opts.loop else []) + (["--topics", *opts.topics] if opts.topics else [])
                        + (["--clock"] if opts.clock else []))
    record = argparse.ArgumentParser(prog="ros2 bag record")
    record.add_argument("topics", nargs="*")
    record.add_argument("-a", "--all", action="store_true")
    record.add_argument("-o", "--output")
    record.add_argument("--use-sim-time", action="store_true")
    opts = record.parse_args(rest)
    if not opts.all and not opts.topics:
        raise Ros2Error("ros2 bag record: give topics or -a (the stack's topics)")
    argv = ["record"] + (["--out", opts.output] if opts.output else []) + (["--use-sim-time"] if opts.use_sim_time
                                                                            else [])
    if opts.topics and not opts.all:
        argv += ["--topics", *opts.topics]
    return cli.main(argv)


def run_executable(rest: list[str]) -> int:
    from biobiped_ros.executables import ExecutableNotFound, resolve_executable  # noqa: PLC0415

    if len(rest) < 2:
        raise Ros2Error("usage: ros2 run PACKAGE EXECUTABLE [ARGS ...]")
    try:
        path = resolve_executable(rest[0], rest[1])
    except ExecutableNotFound as err:
        raise Ros2Error(str(err)) from None
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.execv(str(path), [str(path), *rest[2:]])
    return 0      # not reached


# ----------------------------------------------------------------------------- the command
def _positional(parser, *names: str):
    """``parser`` with positional arguments ``names`` (a trailing ``?``: optional)."""
    for name in names:
        if name.endswith("?"):
            parser.add_argument(name[:-1], nargs="?")
        else:
            parser.add_argument(name)
    return parser


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ros2", description="the everyday ros2cli verbs on this workspace (rclpy)")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")
    topic = verbs.add_parser("topic").add_subparsers(dest="sub", required=True)
    topic.add_parser("list").add_argument("-t", "--show-types", action="store_true")
    _positional(topic.add_parser("info"), "topic").add_argument("-v", "--verbose", action="store_true")
    _positional(topic.add_parser("echo"), "topic", "type?").add_argument("--once", action="store_true")
    t = _positional(topic.add_parser("hz"), "topic", "type?")
    t.add_argument("-w", "--window", type=int, default=10000)
    t.add_argument("--count", type=int, help="stop after this many reports (default: until Ctrl-C)")
    _positional(topic.add_parser("pub"), "topic", "type", "values?").add_argument("--once", "-1", action="store_true")
    node = verbs.add_parser("node").add_subparsers(dest="sub", required=True)
    node.add_parser("list")
    _positional(node.add_parser("info"), "node")
    param = verbs.add_parser("param").add_subparsers(dest="sub", required=True)
    _positional(param.add_parser("list"), "node")
    _positional(param.add_parser("get"), "node", "name")
    _positional(param.add_parser("describe"), "node", "name")
    _positional(param.add_parser("set"), "node", "name", "value")
    service = verbs.add_parser("service").add_subparsers(dest="sub", required=True)
    service.add_parser("list").add_argument("-t", "--show-types", action="store_true")
    _positional(service.add_parser("call"), "service", "type", "values?")
    lifecycle = verbs.add_parser("lifecycle").add_subparsers(dest="sub", required=True)
    lifecycle.add_parser("nodes")
    _positional(lifecycle.add_parser("get"), "node")
    _positional(lifecycle.add_parser("set"), "node", "transition")
    interface = verbs.add_parser("interface").add_subparsers(dest="sub", required=True)
    _positional(interface.add_parser("show"), "type")
    b = verbs.add_parser("bag", add_help=False)
    b.add_argument("bag_verb", choices=("info", "play", "record"))
    verbs.add_parser("run", add_help=False)
    return p


VERBS = {("topic", "list"): topic_list, ("topic", "info"): topic_info, ("topic", "echo"): topic_echo,
         ("topic", "hz"): topic_hz, ("topic", "pub"): topic_pub, ("node", "list"): node_list,
         ("node", "info"): node_info, ("param", "list"): param_list, ("param", "get"): param_get,
         ("param", "describe"): param_describe, ("param", "set"): param_set, ("service", "list"): service_list,
         ("service", "call"): service_call, ("lifecycle", "nodes"): lifecycle_nodes,
         ("lifecycle", "get"): lifecycle_get, ("lifecycle", "set"): lifecycle_set}
KNOWN = {"topic", "node", "param", "service", "lifecycle", "interface", "bag", "run"}


def real_ros2cli():
    """The real ros2cli's entry point where one is importable (a native install), else None."""
    if importlib.util.find_spec("ros2cli") is None:
        return None
    try:
        from ros2cli.cli import main as real  # noqa: PLC0415
    except ImportError:
        return None
    return real


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    real = real_ros2cli()
    if real is not None:
        return real()
    if argv and argv[0] == "launch":
        print(f"ros2 launch: not available on this workspace (the launch system has no wheels); {STACK_HINT}.",
              file=sys.stderr)
        return 2
    if argv and not argv[0].startswith("-") and argv[0] not in KNOWN:
        print(f"ros2 {argv[0]}: not implemented on this workspace; the verbs here: {', '.join(sorted(KNOWN))} "
              f"(ros2cli is not installed: ROS 2 from PyPI has no wheel of it)", file=sys.stderr)
        return 2
    try:
        if argv and argv[0] == "run":
            return run_executable(argv[1:])
        args, rest = parser().parse_known_args(argv)
        if args.verb == "bag":
            return bag(args, rest)
        if rest:
            parser().error(f"unrecognized arguments: {' '.join(rest)}")
        if args.verb == "interface":
            return interface_show(args)
        session = Session()
        try:
            return VERBS[(args.verb, args.sub)](session, args)
        except Stopped:
            return 0
        finally:
            session.close()
    except Ros2Error as err:
        print(str(err), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0


def console() -> None:
    """The ``ros2`` console script."""
    sys.exit(main())


if __name__ == "__main__":
    console()
