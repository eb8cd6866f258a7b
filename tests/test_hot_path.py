"""The nodes' 1 kHz hot path (biobiped_ros.executor.spin_until with ``hot_entities``,
HotWait): hot subscriptions and timers are run from their own small wait set, everything else by
the executor every HOT_POLL_PERIOD — and nothing is lost, run twice or starved: every message of a
hot and of a polled subscription arrives once and in order, a service call is answered, and the
node can drop its hot set (the executor alone then) and take it back."""

from __future__ import annotations

import time


def test_hot_and_polled_entities_all_run_once_in_order(monkeypatch):
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import UInt32
    from std_srvs.srv import Trigger

    from biobiped_ros import executor
    from biobiped_ros.executor import retire, spin_until
    from rosutil import fresh_domain

    waits, inside = [], {"now": False}
    original = executor.HotWait.wait

    def wait(self, s, t, timeout):
        waits.append(1)
        inside["now"] = True
        try:
            return original(self, s, t, timeout)
        finally:
            inside["now"] = False

    monkeypatch.setattr(executor.HotWait, "wait", wait)

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    node = None
    try:
        class HotNode(Node):
            def __init__(self):
                super().__init__("hot_path_test", context=context)
                self.sent = 0
                self.hot, self.polled, self.answers, self.by_executor = [], [], [], []
                self.pub_hot = self.create_publisher(UInt32, "/hot_path/hot", 1000)
                self.pub_polled = self.create_publisher(UInt32, "/hot_path/polled", 1000)
                self.sub_hot = self.create_subscription(UInt32, "/hot_path/hot", self.on_hot, 1000)
                self.polled_at_last_hot = None
                self.create_subscription(UInt32, "/hot_path/polled", lambda m: self.polled.append(m.data), 1000)
                self.create_service(Trigger, "~/ping", lambda req, res: setattr(res, "success", True) or res)
                self.client = self.create_client(Trigger, "~/ping")
                self.future = None
                self.tick = self.create_timer(0.002, self.on_tick)
                self.hot_on = True

            def on_tick(self):
                if self.sent < 400:
                    self.sent += 1
                    self.pub_hot.publish(UInt32(data=self.sent))
                    self.pub_polled.publish(UInt32(data=self.sent))
                if self.future is None and self.client.service_is_ready():
                    self.future = self.client.call_async(Trigger.Request())
                self.hot_on = not (150 <= self.sent < 250)       # a stretch without a hot set

            def on_hot(self, m):
                self.hot.append(m.data)
                if not inside["now"]:
                    self.by_executor.append(m.data)
                if m.data == 400:
                    self.polled_at_last_hot = len(self.polled)

            def hot_entities(self):
                return ([self.sub_hot], [self.tick]) if self.hot_on else ([], [])

        node = HotNode()
        deadline = time.monotonic() + 60
        spin_until(node, lambda: time.monotonic() > deadline or (
            len(node.hot) == len(node.polled) == 400 and node.future is not None and node.future.done()))
        assert node.hot == list(range(1, 401)), "every hot message once, in order"
        assert node.polled == list(range(1, 401)), "every polled message once, in order"
        assert node.future.done() and node.future.result().success, "the service was answered"
        assert len(waits) > 100, "the hot path ran"
        # while the subscription is hot the executor leaves it out of its wait set: the executor ran
        # its callback only in the stretch without a hot set (150..249; ±10 messages, 20 ms, for
        # the turns of the loop in which the set changes)
        assert node.by_executor and all(140 <= k < 260 for k in node.by_executor), node.by_executor
        # the polled stream keeps up: everything ready runs at each poll, not one callback per poll
        # (400 messages at one per 2 ms; a poll leaves at most its period's worth behind, and a few)
        behind = executor.HOT_POLL_PERIOD / 0.002 + 5
        assert node.polled_at_last_hot >= 400 - behind, node.polled_at_last_hot
    finally:
        rclpy.shutdown(context=context)
        retire(context, node)          # kept, not destroyed (tests/rosutil.py)


def test_between_full_polls_the_executor_runs_only_when_something_of_its_own_is_ready(monkeypatch):
    """ReadyCheck: with a hot timer running, the executor's full poll (its wait set of every entity)
    runs once per FULL_POLL_PERIOD; in between, only when a subscription, timer, client or service
    of the node's own is ready — a service call is answered within a poll period all the same, and
    what only the executor waits on (a guard condition) is run by the next full poll."""
    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from biobiped_ros import executor
    from biobiped_ros.executor import retire, spin_until
    from rosutil import fresh_domain

    drains = []
    original = executor._drain
    monkeypatch.setattr(executor, "_drain", lambda ex, *a: (drains.append(time.monotonic()), original(ex, *a)))
    monkeypatch.setattr(executor, "FULL_POLL_PERIOD", 0.4)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    node = None
    try:
        node = Node("ready_check_test", context=context)
        ticks, guarded = [], []
        tick = node.create_timer(0.002, lambda: ticks.append(time.monotonic()))
        node.create_service(Trigger, "~/ping", lambda req, res: setattr(res, "success", True) or res)
        node.hot_entities = lambda: ([], [tick])
        guard = node.create_guard_condition(lambda: guarded.append(time.monotonic()))
        start = time.monotonic()
        spin_until(node, lambda: time.monotonic() - start > 1.0)
        idle = len(drains)
        assert len(ticks) > 200, "the hot timer ran"
        assert 2 <= idle <= 4, f"{idle} full polls in 1 s with nothing of the executor's ready"
        # a service call: answered at the next poll, whatever the full polls' period
        client = Node("ready_check_client", context=context)
        other = rclpy.executors.SingleThreadedExecutor(context=context)
        other.add_node(client)
        ping = client.create_client(Trigger, "/ready_check_test/ping")
        asked = {}

        def ask() -> bool:
            other.spin_once(timeout_sec=0)
            if "future" not in asked and ping.service_is_ready():
                asked["future"], asked["at"] = ping.call_async(Trigger.Request()), time.monotonic()
            return "future" in asked and asked["future"].done()

        deadline = time.monotonic() + 20
        spin_until(node, lambda: ask() or time.monotonic() > deadline)
        assert asked["future"].done() and asked["future"].result().success
        # the guard condition: only the executor waits on it — run by a full poll
        drains.clear()
        guard.trigger()
        triggered = time.monotonic()
        spin_until(node, lambda: bool(guarded) or time.monotonic() - triggered > 5)
        assert guarded and guarded[0] - triggered <= 0.4 + 0.1, "the guard condition waited past a full poll"
    finally:
        rclpy.shutdown(context=context)
        retire(context, node)
