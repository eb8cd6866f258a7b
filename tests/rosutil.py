"""Helpers for in-process node tests: a private rclpy context in a domain of its own, spinning until
a condition, and a teardown that cannot hang the test process."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor

from biobiped_ros.domains import PRIVATE
from biobiped_ros.executor import retire

_BASE = int(os.environ["ROS_DOMAIN_ID"])     # the session's (tests/conftest.py)
# the session's domain and the next two are for session- and module-scoped fixtures (a study's three)
_NEXT = {"offset": 3}


def fresh_domain(span: int = 1) -> int:
    """The next private test domain (biobiped_ros.domains.PRIVATE) and the ``span - 1`` after it
    (a study over ROS uses three). No two tests of a session share one: what a test leaves (a peer
    still stopping, nodes kept by :func:`retire` with their transient-local plans) must meet no
    later test, so a session that would need more domains than the range has fails here, saying so."""
    size = PRIVATE.stop - PRIVATE.start
    first = PRIVATE.start + (_BASE - PRIVATE.start + _NEXT["offset"]) % size
    if first + span > PRIVATE.stop:                 # wrap before a span would leave the range
        _NEXT["offset"] += PRIVATE.stop - first
        first = PRIVATE.start
    _NEXT["offset"] += span
    if _NEXT["offset"] > size:
        raise RuntimeError(f"this session has handed out all {size} private ROS domains "
                           f"({PRIVATE.start}..{PRIVATE.stop - 1}); tests would meet an earlier test's kept nodes")
    return first


class RosHarness:
    """A private context and executor; nodes added to it spin together.

    :meth:`close` does not destroy the nodes: destroying DDS entities can deadlock in Fast DDS 2.14
    (eProsima/Fast-DDS#6502; docs/faults.md), inside rclpy's binding with the GIL held, where no
    timeout can end it. The context is shut down and the nodes kept (biobiped_ros.executor.retire),
    in a domain no later test uses; the test process ends with ``os._exit`` (tests/conftest.py)."""

    def __init__(self, domain: int | None = None):
        assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
        self.domain = int(os.environ["ROS_DOMAIN_ID"]) if domain is None else domain
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str):
        return self.add(rclpy.create_node(name, context=self.context))

    def spin_until(self, condition: Callable[[], bool], timeout: float = 10.0, what: str = "condition") -> None:
        """Spins until ``condition()`` holds; fails after ``timeout`` s of wall time."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        """Spins for a while (to show that something does NOT happen)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def restart(self) -> None:
        """Closes this context and starts a new one in a fresh domain: a second run of a test that
        must not meet the first one's nodes (which stay, undestroyed)."""
        self.close()
        self.__init__(fresh_domain())

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)
        retire(self.context, self.executor, *self.nodes)
