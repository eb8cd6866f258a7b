"""How the project's node executables spin, signal and end: one executor per process, the 1 kHz hot
path waited on alone (:class:`HotWait`, over rclpy's wait-set binding through
:mod:`biobiped_ros.rclpy_compat`), the executor's other entities polled every
:data:`HOT_POLL_PERIOD`; SIGINT/SIGTERM as an event; the process's end without the interpreter's
teardown, and a DDS teardown that cannot hang it (:func:`bounded_teardown`, :func:`retire`).
"""

from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
import threading
import time
import typing
from collections.abc import Callable, Sequence

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from biobiped_ros import rclpy_compat
from biobiped_ros.processes import STACKS_SIGNAL

SIGNAL_CHECK_PERIOD = 0.05      # s: how soon a node executable notices SIGINT / SIGTERM
# s: a node's DDS teardown (its entities, the context) takes 10-60 ms here; one still running after
# this long is Fast DDS's deadlock (docs/faults.md), which never ends by itself
TEARDOWN_LIMIT = 10.0
_RETIRED: list = []


@contextlib.contextmanager
def bounded_teardown(limit: float = TEARDOWN_LIMIT):
    """Bounds a process's DDS teardown (destroying its nodes, shutting rclpy down, the context).

    Fast DDS 2.14 can deadlock when an entity is destroyed while its event thread runs a timer
    callback that needs a lock the destroying thread holds (eProsima/Fast-DDS#6502, #6193; seen
    here after a peer's SIGKILL, docs/faults.md). The destroying thread holds the GIL in rclpy's
    binding, so no Python thread or signal handler runs again; faulthandler's watchdog is a C
    thread: after ``limit`` s it prints every thread's stack to stderr and ends the process with
    code 1. Only for a process's own teardown, once its data is written (a bag closed, the last
    command sent): the process ends then anyway."""
    faulthandler.dump_traceback_later(limit, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def stacks_on_signal() -> None:
    """On :data:`STACKS_SIGNAL`, faulthandler (a C signal handler: it runs while a thread holds the
    GIL in a DDS call) prints every thread's stack to stderr; the process goes on."""
    faulthandler.register(STACKS_SIGNAL, all_threads=True, chain=False)


def retire(*objects) -> None:
    """Keeps rclpy objects (nodes, executors, contexts) alive, undestroyed, until the process ends
    with ``os._exit`` (:func:`end_process`): for a process that goes on after a ROS run (a study
    between its runs, the test process between tests), where a DDS teardown that deadlocks
    (:func:`bounded_teardown`) would take the rest of its work with it. The caller removes them
    from its executor and shuts their context down; their DDS participant stays until the end."""
    _RETIRED.extend(objects)


def retired() -> int:
    """How many objects :func:`retire` keeps."""
    return len(_RETIRED)


def stop_on_signals() -> threading.Event:
    """SIGINT and SIGTERM set the returned event, checked between spins. (rclpy's own handlers are
    to be off, ``SignalHandlerOptions.NO``: the context stays valid for a clean stop, and no
    exception is raised from a signal inside rclpy's C++, where it would come out garbled.)
    :data:`~biobiped_ros.processes.STACKS_SIGNAL` prints every thread's stack (:func:`stacks_on_signal`)."""
    stacks_on_signal()
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def flush_publishers(node: Node, timeout: float = 2.0) -> bool:
    """Waits until every reliable subscriber acknowledged what ``node`` published (a process that
    exits earlier takes the samples still in its writers' histories with it: a recorder that lags
    would lose the last periods). True when all were acknowledged within ``timeout`` [s] each."""
    return all([pub.wait_for_all_acked(Duration(seconds=timeout)) for pub in node.publishers])


class _Waiting:
    """rclpy's wait-set binding (``rclpy.impl``) over a few entities: made once per set of sizes,
    refilled at each wait; :meth:`filled` holds the context's and the entities' handles while the
    caller waits and takes (raises ``InvalidHandle`` if one was destroyed meanwhile)."""

    def __init__(self, context) -> None:
        self.context = context
        self._rclpy = rclpy_compat.rclpy_implementation
        self._sizes: tuple[int, ...] | None = None
        self._wait_set = None

    @contextlib.contextmanager
    def filled(self, subscriptions: Sequence = (), timers: Sequence = (), clients: Sequence = (),
               services: Sequence = ()):
        entered = []
        try:
            with self.context.handle:
                for entity in (*subscriptions, *timers, *clients, *services):
                    entity.handle.__enter__()
                    entered.append(entity.handle)
                sizes = (len(subscriptions), len(timers), len(clients), len(services))
                if sizes != self._sizes:
                    self._wait_set = self._rclpy.WaitSet(sizes[0], 0, sizes[1], sizes[2], sizes[3], 0,
                                                         self.context.handle)
                    self._sizes = sizes
                ws = self._wait_set
                ws.clear_entities()
                for sub in subscriptions:
                    ws.add_subscription(sub.handle)
                for tmr in timers:
                    ws.add_timer(tmr.handle)
                for client in clients:
                    ws.add_client(client.handle)
                for service in services:
                    ws.add_service(service.handle)
                yield ws
        finally:
            for handle in reversed(entered):
                handle.__exit__(None, None, None)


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
        self._waiting = _Waiting(context)

    def wait(self, subscriptions: Sequence, timers: Sequence, timeout_s: float) -> int:
        """Waits up to ``timeout_s`` for one of them, then runs every ready one; how many ran."""
        ready = []
        try:
            with self._waiting.filled(subscriptions, timers) as ws:
                ws.wait(max(0, int(timeout_s * 1e9)))
                subs_ready = ws.get_ready_entities("subscription")
                timers_ready = ws.get_ready_entities("timer") if timers else ()
                for tmr in timers:
                    if tmr.handle.pointer in timers_ready and tmr.handle.is_timer_ready():
                        tmr.handle.call_timer()
                        ready.append((tmr.callback, None))
                for sub in subscriptions:
                    if sub.handle.pointer in subs_ready:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is not None:
                            ready.append((sub.callback, taken[0]))
        except rclpy_compat.InvalidHandle:     # an entity was destroyed meanwhile: the executor's turn next
            return 0
        for callback, message in ready:
            callback() if message is None else callback(message)
        return len(ready)


class ReadyCheck:
    """Whether any of a node's other entities — subscriptions, timers, services, clients — is
    ready now: one zero-timeout wait on them with rclpy's wait-set binding, as :class:`HotWait`'s.
    A tenth of what the executor's own poll costs when nothing is ready (it builds its wait set
    from every entity of the node, QoS event handlers and guard conditions included, in Python)."""

    KINDS = ("subscription", "timer", "client", "service")

    def __init__(self, context) -> None:
        self._waiting = _Waiting(context)

    def any_ready(self, subscriptions: Sequence, timers: Sequence, clients: Sequence, services: Sequence) -> bool:
        """True when one is ready (or one was destroyed meanwhile: let the executor see to it)."""
        groups = (list(subscriptions), list(timers), list(clients), list(services))
        try:
            with self._waiting.filled(*groups) as ws:
                ws.wait(0)
                return any(ws.get_ready_entities(kind) for kind, group in zip(self.KINDS, groups, strict=True) if group)
        except rclpy_compat.InvalidHandle:
            return True


#: s: how often the hot path (:class:`HotWait`) lets the executor run everything else that is ready.
#: Estimate: 50 ms. Basis: the slowest answer acceptable from what is not on the 1 kHz path — a
#: service call (reset, pause, a parameter set, a lifecycle transition) within a twentieth of a
#: second, the lockstep republish (200 ms) and the diagnostics (10 Hz) well inside it. Each poll
#: rebuilds the executor's wait set from every entity of the node: at 10 ms, py-spy (``--gil``,
#: during the study) put 17-18 % of the sim's and the controller's interpreter time in it.
HOT_POLL_PERIOD = 0.05
#: s: how often the hot path runs the executor's full poll whatever :class:`ReadyCheck` says: what
#: only the executor waits on (QoS event handlers, guard conditions: a task's future, an entity
#: made from another thread) is seen within this. Estimate: 1 s. Basis: none of those is on a
#: control path (a QoS mismatch warning, a coroutine callback); a full poll costs 0.7-0.9 ms of the
#: sim's thread (p50 / p90, bench/realtime.py), so at 20 Hz it delayed 2 % of the 1 kHz periods.
FULL_POLL_PERIOD = 1.0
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
    check = ReadyCheck(node.context) if hot is not None else None
    hot_set = _HotSet()
    next_poll = next_full = 0.0
    try:
        while not done():
            subscriptions, timers = hot() if hot is not None else ((), ())
            hot_set.take((*subscriptions, *timers))
            if not subscriptions and not timers:
                executor.spin_once()
                continue
            now = time.monotonic()
            if now >= next_poll:
                if now >= next_full:
                    _drain(executor)
                    next_full = now + FULL_POLL_PERIOD
                else:
                    hot_now = set(subscriptions) | set(timers)
                    if check.any_ready([e for e in node.subscriptions if e not in hot_now],
                                       [e for e in node.timers if e not in hot_now and e is not timer],
                                       node.clients, node.services):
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
    path between its runs. Objects kept by :func:`retire` are not destroyed (their participant
    goes with the process). Only for a process's own ``main()``."""
    import ctypes  # noqa: PLC0415
    import os  # noqa: PLC0415

    if not _RETIRED:
        with bounded_teardown(), contextlib.suppress(Exception):   # in use or destroyed already: ends all the same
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
    made) is printed and exits with code 2. The signals are set before ``rclpy.init``, so that
    :data:`STACKS_SIGNAL` shows a hang in DDS's start-up too."""
    stop = stop_on_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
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
        with bounded_teardown():
            if node is not None:
                logger = node.get_logger()
                node.destroy_node()
                if acknowledged is not None:
                    logger.info(f"stopped: acknowledged in {(acknowledged - signalled) * 1e3:.0f} ms, "
                                f"destroyed in {(time.monotonic() - acknowledged) * 1e3:.0f} ms")
            if rclpy.ok():
                rclpy.shutdown()
    return 0
