"""Typed configs as declared ROS parameters.

A node declares every leaf of its config dataclass as a ROS parameter (dotted names, e.g.
``structures.vas.stiffness``), with the leaf's doc, unit and range in the descriptor and its
default as the value; a params file (``--ros-args --params-file config/biobiped1.yaml``) or
parameter overrides set them. The values are then built into the frozen config with the same
validation as everywhere else, so a bad value stops start-up with the key, the value and the valid
range in the message.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import threading
import typing
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from biobiped_model import params

SIGNAL_CHECK_PERIOD = 0.05      # s: how soon a node executable notices SIGINT / SIGTERM


def _leaves(cls: type, prefix: str = ""):
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(hint):
            yield from _leaves(hint, key + ".")
        else:
            yield key, field.metadata


def declare_config(node: Node, cls: type, defaults: Any | None = None, prefix: str = "") -> Any:
    """Declares ``cls``'s leaves on ``node`` and builds the config from their values.

    Args:
        node: The node that owns the parameters.
        cls: The config dataclass.
        defaults: An instance whose values are the declared defaults (default: ``cls()``).
        prefix: Parameter name prefix, e.g. ``"sim."`` for ``sim.mode``.

    Raises:
        ConfigError: a value has the wrong type or is out of range.
    """
    defaults = cls() if defaults is None else defaults
    flat_defaults = params.flatten(defaults)
    values = {}
    for key, meta in _leaves(cls):
        description = " ".join(x for x in (meta.get("doc", ""), f"[{meta['unit']}]" if meta.get("unit") else "") if x)
        descriptor = ParameterDescriptor(description=description,
                                         additional_constraints=params.describe_range(meta),
                                         dynamic_typing=True)
        name = prefix + key
        if node.has_parameter(name):      # declared before (a lifecycle node configured again)
            value = node.get_parameter(name).value
        else:
            value = node.declare_parameter(name, flat_defaults[key], descriptor).value
        values[key] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
    where = f"node {node.get_name()!r} parameter " + prefix.rstrip(".")
    return params.build(cls, params.unflatten(values), where.rstrip() + (":" if not prefix else ""))


def stop_on_signals() -> threading.Event:
    """SIGINT and SIGTERM set the returned event, checked between spins. (rclpy's own handlers are
    to be off, ``SignalHandlerOptions.NO``: the context stays valid for a clean stop, and no
    exception is raised from a signal inside rclpy's C++, where it would come out garbled.)"""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def flush_publishers(node: Node, timeout: float = 2.0) -> bool:
    """Waits until every reliable subscriber acknowledged what ``node`` published (a process that
    exits earlier takes the samples still in its writers' histories with it: a recorder that lags
    would lose the last periods). True when all were acknowledged within ``timeout`` [s] each."""
    return all([pub.wait_for_all_acked(Duration(seconds=timeout)) for pub in node.publishers])


def spin_until(node: Node, done: Callable[[], bool]) -> None:
    """Spins ``node`` until ``done()`` (checked after each callback, and at least every
    :data:`SIGNAL_CHECK_PERIOD`, when a signal is handled too).

    One executor with the node added once, waiting without a timeout: ``rclpy.spin_once(node,
    timeout_sec=...)`` adds and removes the node and makes a timeout timer on every call, which
    costs more than a lockstep period's simulation. A slow timer on the node bounds each wait."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    timer = node.create_timer(SIGNAL_CHECK_PERIOD, lambda: None)
    try:
        while not done():
            executor.spin_once()
    finally:
        node.destroy_timer(timer)
        executor.remove_node(node)


def run_node(make: Callable[[], Node], program: str, args=None) -> int:
    """``main()`` of a node executable: spin until SIGINT or SIGTERM, then let the subscribers
    acknowledge what was published and stop; a bad parameter (any ValueError while the node is
    made) is printed and exits with code 2."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = None
    try:
        node = make()
        spin_until(node, stop.is_set)
        flush_publishers(node)
    except ValueError as err:
        print(f"{program}: {err}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
