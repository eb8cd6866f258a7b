"""Typed configs as declared ROS parameters.

A node declares every leaf of its config dataclass as a ROS parameter (dotted names, e.g.
``structures.vas.stiffness``), with the leaf's doc, unit and range in the descriptor (a
FloatingPointRange or IntegerRange where the leaf is a bounded number), read-only unless the node
applies changes while it runs, and its default as the value; a params file (``--ros-args --params-file config/biobiped1.yaml``) or
parameter overrides set them. The values are then built into the frozen config with the same
validation as everywhere else, so a bad value stops start-up with the key, the value and the valid
range in the message.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import sys
import threading
import time
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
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
            yield key, hint, field.metadata


def descriptor_of(hint: Any, meta: Mapping[str, Any], read_only: bool) -> ParameterDescriptor:
    """The ROS descriptor of a config leaf: its doc and unit, its range as a FloatingPointRange or
    IntegerRange (scalars; the range of a list is per element and stated in the constraints text),
    choices and lengths in the constraints text, and whether it may change while the node runs."""
    description = " ".join(x for x in (meta.get("doc", ""), f"[{meta['unit']}]" if meta.get("unit") else "") if x)
    descriptor = ParameterDescriptor(description=description, additional_constraints=params.describe_range(meta),
                                     dynamic_typing=True, read_only=read_only)
    low, high = meta.get("low"), meta.get("high")
    if low is not None or high is not None:
        if hint is float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if low is None else float(low), to_value=math.inf if high is None else float(high),
                step=0.0)]
        elif hint is int:
            descriptor.integer_range = [IntegerRange(
                from_value=-(2**63) if low is None else int(low), to_value=2**63 - 1 if high is None else int(high),
                step=1)]
    return descriptor


def declare_config(node: Node, cls: type, defaults: Any | None = None, prefix: str = "",
                   dynamic: Iterable[str] = ()) -> Any:
    """Declares ``cls``'s leaves on ``node`` and builds the config from their values.

    Every parameter carries its doc, unit and range (:func:`descriptor_of`) and is read-only,
    except the keys in ``dynamic`` (the node applies those while it runs: :func:`on_change`);
    ``ros2 param set`` on a read-only one is refused with rclpy's reason ("Trying to set a
    read-only parameter"). The values are validated here with the config's own messages first.

    Args:
        node: The node that owns the parameters.
        cls: The config dataclass.
        defaults: An instance whose values are the declared defaults (default: ``cls()``).
        prefix: Parameter name prefix, e.g. ``"sim."`` for ``sim.mode``.
        dynamic: Keys of ``cls`` (without the prefix) that may change at run time.

    Raises:
        ConfigError: a value has the wrong type or is out of range.
    """
    defaults = cls() if defaults is None else defaults
    flat_defaults = params.flatten(defaults)
    dynamic = set(dynamic)
    leaves = list(_leaves(cls))
    unknown = dynamic - {key for key, _, _ in leaves}
    if unknown:
        raise ValueError(f"declare_config: no such keys to make dynamic: {sorted(unknown)}")
    values, fresh = {}, []
    for key, _, meta in leaves:
        name = prefix + key
        if node.has_parameter(name):      # declared before (a lifecycle node configured again)
            value = node.get_parameter(name).value
        else:
            # Declared without its range first: a value out of range gets the config's message
            # below (key, value, valid range), not rclpy's exception.
            plain = ParameterDescriptor(description=meta.get("doc", ""), dynamic_typing=True)
            value = node.declare_parameter(name, flat_defaults[key], plain).value
            fresh.append(key)
        values[key] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
    where = f"node {node.get_name()!r} parameter " + prefix.rstrip(".")
    config = params.build(cls, params.unflatten(values), where.rstrip() + (":" if not prefix else ""))
    hints = {key: (hint, meta) for key, hint, meta in leaves}
    for key in fresh:
        node.set_descriptor(prefix + key, descriptor_of(*hints[key], read_only=key not in dynamic))
    return config


def on_change(node: Node, cls: type, prefix: str, apply: Mapping[str, Callable[[Any], None]]) -> None:
    """Lets ``ros2 param set`` change the dynamic keys ``apply`` names (declared with
    ``declare_config(..., dynamic=...)``): a new value is validated like the config file's (refused
    with the key, the value and the valid range otherwise) and handed to its function."""

    def callback(parameters) -> SetParametersResult:
        changes = []
        for parameter in parameters:
            key = parameter.name[len(prefix):] if parameter.name.startswith(prefix) else None
            if key not in apply:
                continue
            try:
                changes.append((key, params.check_leaf(cls, key, parameter.value, parameter.name)))
            except params.ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        for key, value in changes:
            apply[key](value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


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


class HotWait:
    """One wait on a node's hot path — the few subscriptions and timers a 1 kHz loop runs on
    (``node.hot_entities()``) — and their callbacks called directly.

    rclpy's SingleThreadedExecutor rebuilds its wait set from every entity of the node on each wake:
    the parameter and lifecycle services, every QoS event handler, all timers; with two state
    messages, a command and a timer per period that costs more than the period's own work in the
    controller (py-spy during the study: over half of its samples in the executor's wait-set code).
    This waits on the hot entities alone; the caller runs the executor over everything else
    without waiting every :data:`HOT_POLL_PERIOD` (the hot entities are left out of the executor's
    wait set while they are hot: :class:`_HotPathOnly`).
    Uses rclpy's own wait-set binding (``rclpy.impl``; rclpy is pinned in requirements.lock)."""

    def __init__(self, context) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation  # noqa: PLC0415

        self.context = context
        self._rclpy = rclpy_implementation
        self._sizes: tuple[int, int] | None = None
        self._wait_set = None

    def wait(self, subscriptions: Sequence, timers: Sequence, timeout_s: float) -> int:
        """Waits up to ``timeout_s`` for one of them, then runs every ready one; how many ran."""
        from rclpy.exceptions import InvalidHandle  # noqa: PLC0415

        entered = []
        try:
            with self.context.handle:
                for entity in (*subscriptions, *timers):
                    entity.handle.__enter__()
                    entered.append(entity.handle)
                sizes = (len(subscriptions), len(timers))
                if sizes != self._sizes:
                    self._wait_set = self._rclpy.WaitSet(sizes[0], 0, sizes[1], 0, 0, 0, self.context.handle)
                    self._sizes = sizes
                ws = self._wait_set
                ws.clear_entities()
                for sub in subscriptions:
                    ws.add_subscription(sub.handle)
                for tmr in timers:
                    ws.add_timer(tmr.handle)
                ws.wait(max(0, int(timeout_s * 1e9)))
                subs_ready = ws.get_ready_entities("subscription")
                timers_ready = ws.get_ready_entities("timer") if timers else ()
                ready = []
                for tmr in timers:
                    if tmr.handle.pointer in timers_ready and tmr.handle.is_timer_ready():
                        tmr.handle.call_timer()
                        ready.append((tmr.callback, None))
                for sub in subscriptions:
                    if sub.handle.pointer in subs_ready:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is not None:
                            ready.append((sub.callback, taken[0]))
        except InvalidHandle:          # an entity was destroyed meanwhile: the executor's turn next
            return 0
        finally:
            for handle in reversed(entered):
                handle.__exit__(None, None, None)
        for callback, message in ready:
            callback() if message is None else callback(message)
        return len(ready)


#: s: how often the hot path (:class:`HotWait`) lets the executor run everything else that is ready.
#: Estimate: 50 ms. Basis: the slowest answer acceptable from what is not on the 1 kHz path — a
#: service call (reset, pause, a parameter set, a lifecycle transition) within a twentieth of a
#: second, the lockstep republish (200 ms) and the diagnostics (10 Hz) well inside it. Each poll
#: rebuilds the executor's wait set from every entity of the node: at 10 ms, py-spy (``--gil``,
#: during the study) put 17-18 % of the sim's and the controller's interpreter time in it.
HOT_POLL_PERIOD = 0.05
HOT_POLL_LIMIT = 200      # callbacks per poll at most (a burst of service calls waits for the next)


def _drain(executor, limit: int = HOT_POLL_LIMIT) -> None:
    """Runs every callback ``executor`` has ready now, without waiting (at most ``limit``)."""
    from rclpy.executors import ConditionReachedException, ShutdownException, TimeoutException  # noqa: PLC0415

    ran = False
    for _ in range(limit):
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0)
        except TimeoutException:
            # rclpy 7.1 raises it after every callback of a zero-timeout wait, not only when nothing
            # was ready: stop only at a wait that found nothing
            if not ran:
                return
            ran = False
            continue
        except (ShutdownException, ConditionReachedException):
            return
        ran = True
        handler()
        if handler.exception() is not None:
            raise handler.exception()


class _HotPathOnly(CallbackGroup):
    """The callback group of the entities :class:`HotWait` runs while they are hot: rclpy's executor
    leaves them out of its wait set (``Executor.can_execute``). Before, every poll of the executor
    also took the hot messages that were ready then, each through a rebuild of its whole wait set:
    py-spy (``--gil``, during the study) put 23 % of the controller's and 12 % of the sim's
    interpreter time in the executor's own code."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class _HotSet:
    """The entities now hot: their own callback groups kept, the executor's :class:`_HotPathOnly` in
    their place; :meth:`take` a new set (what left it gets its group back), :meth:`release` all."""

    def __init__(self) -> None:
        self.group = _HotPathOnly()
        self._kept: dict = {}          # entity -> its own callback group
        self._last: tuple = ()

    def take(self, entities: Sequence) -> None:
        entities = tuple(entities)
        if entities == self._last:
            return
        self._last = entities
        current = set(entities)
        for entity in [e for e in self._kept if e not in current]:
            entity.callback_group = self._kept.pop(entity)
        for entity in current:
            if entity not in self._kept:
                self._kept[entity] = entity.callback_group
                entity.callback_group = self.group

    def release(self) -> None:
        self.take(())


def spin_until(node: Node, done: Callable[[], bool]) -> None:
    """Spins ``node`` until ``done()`` (checked after each callback, and at least every
    :data:`SIGNAL_CHECK_PERIOD`, when a signal is handled too).

    One executor with the node added once, waiting without a timeout: ``rclpy.spin_once(node,
    timeout_sec=...)`` adds and removes the node and makes a timeout timer on every call, which
    costs more than a lockstep period's simulation. A slow timer on the node bounds each wait.
    A node with ``hot_entities()`` (subscriptions, timers) is spun on those with :class:`HotWait`
    while it returns any, and the executor runs the rest every :data:`HOT_POLL_PERIOD`."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    # on the steady clock: a node on sim time whose /clock died (the sim was stopped or killed) still
    # wakes up to see its signal
    timer = node.create_timer(SIGNAL_CHECK_PERIOD, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))
    hot = getattr(node, "hot_entities", None)
    waiter = HotWait(node.context) if hot is not None else None
    hot_set = _HotSet()
    next_poll = 0.0
    try:
        while not done():
            subscriptions, timers = hot() if hot is not None else ((), ())
            hot_set.take((*subscriptions, *timers))
            if not subscriptions and not timers:
                executor.spin_once()
                continue
            now = time.monotonic()
            if now >= next_poll:
                _drain(executor)
                next_poll = now + HOT_POLL_PERIOD
            else:
                waiter.wait(subscriptions, timers, next_poll - now)
    finally:
        hot_set.release()
        node.destroy_timer(timer)
        executor.remove_node(node)


def end_process(code: int) -> typing.NoReturn:
    """Ends a node's process once its node is destroyed and rclpy shut down: the context destroyed
    (its DDS participant leaves cleanly), Python's and C's standard streams flushed (ROS's console
    log lines), then ``os._exit`` — without the interpreter's teardown of its modules, which took
    0.4-0.5 s of every node process here (numba's and MuJoCo's among them) and is on the study's
    path between its runs. Only for a process's own ``main()``."""
    import contextlib  # noqa: PLC0415
    import ctypes  # noqa: PLC0415
    import os  # noqa: PLC0415

    with contextlib.suppress(Exception):     # in use or destroyed already: the process ends all the same
        rclpy.get_default_context().destroy()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)
    os._exit(code)


def run_node(make: Callable[[], Node], program: str, args=None) -> int:
    """``main()`` of a node executable: spin until SIGINT or SIGTERM, then let the subscribers
    acknowledge what was published and stop; a bad parameter (any ValueError while the node is
    made) is printed and exits with code 2."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = None
    signalled = acknowledged = None
    try:
        node = make()
        spin_until(node, stop.is_set)
        signalled = time.monotonic()
        flush_publishers(node)
        acknowledged = time.monotonic()
    except ValueError as err:
        print(f"{program}: {err}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            logger = node.get_logger()
            node.destroy_node()
            if acknowledged is not None:
                logger.info(f"stopped: acknowledged in {(acknowledged - signalled) * 1e3:.0f} ms, "
                            f"destroyed in {(time.monotonic() - acknowledged) * 1e3:.0f} ms")
        if rclpy.ok():
            rclpy.shutdown()
    return 0
