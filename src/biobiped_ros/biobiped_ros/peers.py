"""Saying which peer is missing: a node that waits for another (the view, the recorder and the
controller for a sim's states, the player for subscribers) says, a few seconds after it starts,
which of its topics has no publisher (or no subscriber) on which ``ROS_DOMAIN_ID`` — the usual
cause being a peer started in another domain (biobiped_ros.domains) — and says so again once a
peer has come."""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

WAIT = 3.0          # s: how long a node waits for its peers before it says which are missing
SIM_STATES = ("/joint_states", "/biobiped/motor_states")    # what a running sim publishes, always


def sim_states(topics: Sequence[str]) -> list[str]:
    """The topics of ``topics`` that tell whether a sim (or the robot) runs: its states where
    ``topics`` has them (a command or plan may well be absent), else all of ``topics``."""
    states = [t for t in SIM_STATES if t in topics]
    return states or list(topics)


def without_peers(node: Node, topics: Sequence[str], wants: str) -> list[str]:
    """The topics of ``topics`` with no publisher (``wants="publisher"``) or no subscriber."""
    count = node.count_publishers if wants == "publisher" else node.count_subscribers
    return [t for t in topics if count(t) == 0]


def missing_peers(node: Node, topics: Sequence[str], wants: str) -> str | None:
    """One line naming the topics of ``topics`` without a peer (:func:`without_peers`) and the
    node's domain; None when each has one."""
    missing = without_peers(node, topics, wants)
    if not missing:
        return None
    return (f"no {wants} on {', '.join(missing)} in ROS_DOMAIN_ID={node.context.get_domain_id()}: "
            "is the peer running in this domain? (every terminal of the workspace shares one: scripts/env.sh)")


class PeerWatch:
    """Watches ``topics`` of ``node`` for publishers (``wants="publisher"``: the node subscribes)
    or subscribers (``wants="subscriber"``: the node publishes); after ``after`` s it warns once,
    in one line, of those that have none, then logs each that gets one. :attr:`missing` is what it
    last found missing (empty before the first check)."""

    def __init__(self, node: Node, topics: Sequence[str], wants: str = "publisher", after: float = WAIT):
        if wants not in ("publisher", "subscriber"):
            raise ValueError(f"wants={wants!r}: 'publisher' or 'subscriber'")
        self.node, self.topics, self.wants = node, list(topics), wants
        self.missing: list[str] = []
        self.warned = False
        # the steady clock: a node on sim time has no /clock before the sim it waits for
        self.timer = node.create_timer(after, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self) -> None:
        log = self.node.get_logger()
        if not self.warned:
            self.warned = True
            line = missing_peers(self.node, self.topics, self.wants)
            if line:
                log.warning(f"after {self.timer.timer_period_ns * 1e-9:.0f} s, {line}")
        missing = without_peers(self.node, self.topics, self.wants)
        for topic in self.missing:
            if topic not in missing:
                log.info(f"{topic}: a {self.wants} came")
        self.missing = missing
        if not missing:
            self.timer.cancel()
