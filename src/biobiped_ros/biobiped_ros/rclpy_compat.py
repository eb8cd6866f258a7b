"""The rclpy internals the project relies on, in one place, checked against the pinned rclpy.

:class:`biobiped_ros.executor.HotWait` waits on the 1 kHz hot path with rclpy's own wait-set
binding (``rclpy.impl.implementation_singleton.rclpy_implementation``: ``WaitSet``, and the entity
``handle`` objects of subscriptions, timers and the context: ``__enter__``/``__exit__``,
``pointer``, ``take_message``, ``is_timer_ready``, ``call_timer``), not a public API; the compiled
controller loop takes /clock down from a node's ``TimeSource`` (:func:`clock_subscription`). Importing this
module checks the installed rclpy against :data:`PINNED` (requirements.in) and warns on any other
version with what to re-check: tests/test_hot_path.py and the node tests exercise every one of them.
"""

from __future__ import annotations

import importlib.metadata
import warnings

from rclpy.exceptions import InvalidHandle  # noqa: F401 -- re-exported: what HotWait catches
from rclpy.impl.implementation_singleton import rclpy_implementation  # noqa: F401 -- the wait-set binding

DISTRIBUTION = "ros-jazzy-rclpy"
PINNED = "7.1.6"
RECHECK = ("biobiped_ros.executor.HotWait: rclpy_implementation.WaitSet(subscriptions, guards, timers, clients, "
           "services, events, context), entity.handle (context manager, .pointer, take_message(type, raw), "
           "is_timer_ready(), call_timer()), rclpy.exceptions.InvalidHandle; "
           "clock_subscription: Node._time_source, TimeSource._clock_sub, _subscribe_to_clock_topic(); "
           "run tests/test_hot_path.py and the node tests")


def installed() -> str | None:
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:   # a native (non-pip) ROS install
        return None


def check() -> str | None:
    """None when the installed rclpy is the pinned one (or not a wheel); else the warning's text."""
    version = installed()
    if version is None or version == PINNED:
        return None
    return f"rclpy {version} is not the pinned {PINNED}: re-check {RECHECK}"


if (_message := check()) is not None:
    warnings.warn(_message, RuntimeWarning, stacklevel=2)


def clock_subscription(node, on: bool) -> None:
    """Takes down (``on`` False) or puts back a node's /clock subscription, made and destroyed as
    rclpy's ``TimeSource`` does when ``use_sim_time`` changes, the ROS time override left enabled:
    while a compiled loop takes /clock itself and sets the node clock's time."""
    source = node._time_source
    if on and source._clock_sub is None:
        source._subscribe_to_clock_topic()
    elif not on and source._clock_sub is not None:
        node.destroy_subscription(source._clock_sub)
        source._clock_sub = None
