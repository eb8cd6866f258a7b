"""The controller node's core without ROS (biobiped_control.core): pairing, staleness, statistics."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from biobiped_control.core import ControllerStats, RunningStats, Staleness, StatePairing, StateSample


def sample(ns: int) -> StateSample:
    return StateSample(ns, np.zeros(6), np.zeros(6))


def test_the_core_imports_without_rclpy():
    code = "import sys, biobiped_control.core; assert 'rclpy' not in sys.modules and 'mujoco' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


@pytest.mark.parametrize("joints_first", [True, False])
def test_a_state_is_complete_when_both_topics_carry_its_stamp_in_either_order(joints_first):
    pairing = StatePairing()
    first, second = (pairing.offer_joints, pairing.offer_motors) if joints_first else \
        (pairing.offer_motors, pairing.offer_joints)
    first(sample(0))
    assert pairing.ready() is None
    second(sample(0))
    assert pairing.ready() == 0
    pairing.commanded(0)
    assert pairing.ready() is None                       # commanded once
    first(sample(1000))
    assert pairing.ready() is None and pairing.latest() is None   # stamps differ: not complete
    second(sample(1000))
    assert pairing.ready() == 1000


def test_a_republished_state_is_answered_once_more():
    pairing = StatePairing()
    pairing.offer_joints(sample(0))
    pairing.offer_motors(sample(0))
    assert pairing.ready() == 0
    pairing.commanded(0)
    pairing.offer_motors(sample(0))
    assert pairing.ready() is None                       # a motor state alone does not mark it
    pairing.offer_joints(sample(0))                      # the sim republished the state it waits on
    assert pairing.ready() == 0
    assert pairing.ready() is None                       # once


def test_commanded_returns_the_stamp_step():
    pairing = StatePairing()
    assert pairing.commanded(0) is None
    assert pairing.commanded(1_000_000) == 1_000_000
    assert pairing.commanded(1_000_000) is None          # the same stamp again
    assert pairing.commanded(3_000_000) == 2_000_000


def test_staleness():
    stale = Staleness(after_ns=5e6, since_ns=0)
    assert not stale.stale(5_000_000)
    assert stale.stale(5_000_001)
    stale.fresh(5_000_001)
    assert not stale.stale(10_000_000)


def test_running_stats_are_bounded_and_count_everything():
    stats = RunningStats(window=10)
    assert stats.mean == 0.0 and stats.max == 0.0
    for v in range(1000):
        stats.add(v)
    assert stats.count == 1000 and len(stats) == 10
    assert stats.max == 999 and stats.mean == pytest.approx(994.5)
    with pytest.raises(ValueError):
        RunningStats(0)


def test_controller_stats_values():
    stats = ControllerStats()
    stats.commands = 3
    stats.command_period_ms.add(1.0)
    stats.command_period_ms.add(3.0)
    values = dict(stats.values(1.25))
    assert values["commands"] == "3" and values["trajectory_time"] == "1.250"
    assert values["command_period_mean_ms"] == "2.0000" and values["command_period_max_ms"] == "3.0000"
