"""The sim node's core without ROS (biobiped_sim.sim_core): lockstep gate, pause, watchdog, rate,
diagnostics. A fake clock stands in for the wall clock."""

from __future__ import annotations

import subprocess
import sys

import pytest

from biobiped_sim.sim_core import APPLY, ERROR, HOLD, OK, STALE, WARN, RateMeter, SimLoop, Watchdog

MS = 1_000_000


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_core_imports_without_rclpy():
    code = "import sys, biobiped_sim.sim_core; assert 'rclpy' not in sys.modules and 'mujoco' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_lockstep_applies_only_the_stamp_it_waits_on_and_holds_it_while_paused():
    loop = SimLoop("lockstep", MS, 0.02, 100)
    assert loop.gate(0) == APPLY
    loop.applied()
    assert loop.last_command_ns == 0
    loop.advanced()
    assert loop.now_ns == MS
    assert loop.gate(0) == STALE and loop.gate(5 * MS) == STALE and loop.stale == 2   # old and future stamps
    loop.set_paused(True)
    assert loop.gate(MS) == HOLD and loop.stale == 2
    loop.set_paused(False)
    assert loop.gate(MS) == APPLY


def test_realtime_applies_every_command_and_the_watchdog_trips_after_its_timeout():
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    assert loop.gate(123) == APPLY                               # realtime ignores stamps
    run, why = loop.tick()
    assert run and why == "no command yet (timeout 20 ms)" and loop.watchdog.trips == 1
    assert loop.tick() == (True, "")                            # tripped once, not again every tick
    assert loop.applied() is True and not loop.watchdog.tripped  # a fresh command re-enables
    clock.t += 0.019
    assert loop.tick() == (True, "")
    clock.t += 0.0015                                           # 20.5 ms since the command
    run, why = loop.tick()
    assert why == "last command 20.5 ms ago (timeout 20 ms)" and loop.watchdog.tripped
    assert loop.watchdog.trip_ns == loop.now_ns


def test_after_a_trip_only_a_command_answering_a_state_of_the_trip_or_later_re_enables():
    """Commands that waited in the queue while the sim's process stalled answer states from before
    the silence: applying one would drive the robot on an old command until the next trip."""
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    assert loop.gate(0) == APPLY and loop.applied() is False
    for _ in range(5):
        loop.advanced()
    clock.t += 1.2                                              # the stall
    assert loop.tick()[1] != "" and loop.watchdog.trip_ns == 5 * MS
    assert loop.gate(3 * MS) == STALE and loop.gate(4 * MS) == STALE and loop.stale_after_trip == 2
    assert loop.watchdog.tripped
    loop.advanced()
    assert loop.gate(5 * MS) == APPLY and loop.applied() is True  # answers the trip's own state
    assert loop.gate(2 * MS) == APPLY                            # re-enabled: stamps are not judged
    statuses = {s.name: dict(s.values) for s in loop.statuses([])}
    assert statuses["biobiped_sim: commands"]["stale_after_trip"] == "2"


def test_a_reset_after_a_trip_lets_the_restarted_periods_stamps_re_enable():
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    for _ in range(500):
        loop.advanced()
    loop.tick()                                                 # no command yet: trips at 0.5 s
    loop.reset()
    assert loop.gate(0) == APPLY and loop.applied() is True


def test_free_mode_never_trips():
    clock = Clock()
    loop = SimLoop("free", MS, 0.02, 100, clock=clock)
    clock.t += 10
    assert loop.tick() == (True, "")


def test_a_pause_is_not_the_controllers_silence():
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    loop.applied()
    loop.set_paused(True)
    clock.t += 5.0
    assert loop.tick() == (False, "")                          # paused: no step, no trip
    loop.set_paused(False)
    assert loop.tick() == (True, "")


def test_last_command_time_follows_the_periods_run_under_a_command():
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    loop.applied()
    loop.tick()
    loop.advanced()
    assert loop.last_command_ns == MS
    clock.t += 1.0
    loop.tick()                                                # trips
    loop.advanced()
    assert loop.last_command_ns == MS                          # drives at 0 V: not a commanded period


def test_rate_meter_measures_periods_per_wall_second():
    clock = Clock()
    meter = RateMeter(MS, clock)
    clock.t += 0.5
    meter.measure(1000)
    assert meter.rate == pytest.approx(2000.0) and meter.factor == pytest.approx(2.0)
    meter.restart(5000)
    clock.t += 2.0
    meter.measure(6000)
    assert meter.rate == pytest.approx(500.0) and meter.factor == pytest.approx(0.5)
    meter.measure(6000)                                        # no time, no periods: keeps the last figure
    assert meter.rate == pytest.approx(500.0)


def test_diagnostics_are_due_every_n_periods_and_measure_the_rate_then():
    clock = Clock()
    loop = SimLoop("lockstep", MS, 0.02, 3, clock=clock)
    clock.t += 0.003
    due = [loop.advanced() for _ in range(6)]
    assert due == [False, False, True, False, False, True]
    assert loop.rate.factor is not None


def test_statuses_report_the_drives_commands_tendons_and_loop():
    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 10, clock=clock)
    drives, commands, tendons, rate = loop.statuses(["left_vas"])
    assert drives.level == OK and drives.message == "drives enabled"
    assert commands.level == OK and tendons.message == "slack: left_vas" and rate.message == "not measured yet"
    loop.reject("motor 'x': unknown")
    loop.tick()
    drives, commands, _, _ = loop.statuses([])
    assert drives.level == ERROR and "watchdog" in drives.message
    assert dict(drives.values)["watchdog_trips"] == "1"
    assert commands.level == WARN and commands.message == "1 rejected; last: motor 'x': unknown"
    loop.diverged = "non-finite state"
    assert loop.statuses([])[0].message == "plant diverged: non-finite state"


def test_the_loop_status_warns_only_in_realtime_when_behind():
    clock = Clock()
    for mode, level in (("realtime", WARN), ("free", OK), ("lockstep", OK)):
        loop = SimLoop(mode, MS, 0.02, 10, clock=clock)
        clock.t += 0.1                                          # 10 periods in 0.1 s: 0.1x real time
        for _ in range(10):
            loop.advanced()
        status = loop.loop_status()
        assert status.level == level, mode
        assert dict(status.values)["real_time_factor"] == "0.100"


def test_watchdog_alone():
    clock = Clock()
    dog = Watchdog(0.5, clock)
    dog.feed()
    clock.t += 0.5
    assert dog.check(0) == ""                                   # at the timeout: not yet
    clock.t += 0.01
    assert dog.check(7) != "" and dog.trip_ns == 7


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="valid: lockstep, realtime, free"):
        SimLoop("fast", MS, 0.02, 1)


def test_realtime_runs_as_many_periods_as_the_wall_clock_moved_on_and_resynchronises_beyond_catch_up():
    from biobiped_sim.sim_core import CATCH_UP

    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    loop.set_paused(False)                      # the schedule starts here
    clock.t += 0.0004
    assert loop.due() == 0                      # less than half a period in
    clock.t += 0.0002
    assert loop.due() == 1                      # a tick 0.4 ms early still runs its period
    loop.advanced()
    clock.t += 0.0031                           # 3.7 ms in: a late tick catches up 3 periods
    assert loop.due() == 3
    for _ in range(3):
        loop.advanced()
    clock.t += 0.05                             # 50 ms behind: CATCH_UP now, the rest given up
    assert loop.due() == CATCH_UP and loop.behind == 54 - 4 - CATCH_UP
    for _ in range(CATCH_UP):
        loop.advanced()
    clock.t += 0.001
    assert loop.due() == 1                      # on the new schedule
    assert SimLoop("free", MS, 0.02, 100, clock=clock).due() == 1


def test_realtime_timing_measures_periods_latency_and_missed_answers_on_the_sims_clock():
    from biobiped_sim.sim_core import Histogram, Timing

    clock = Clock()
    loop = SimLoop("realtime", MS, 0.02, 100, clock=clock)
    loop.published()                            # state t_0
    clock.t += 0.0003
    loop.answered(0)                            # answered after 0.3 ms
    loop.answered(0)                            # the same answer again: not a second latency
    clock.t += 0.0007
    loop.advanced()
    loop.published()                            # state t_1, 1 ms after t_0
    loop.published()                            # a republished copy: no period
    clock.t += 0.0012
    loop.advanced()
    loop.published()                            # state t_2 1.2 ms later, t_1 not answered yet
    loop.answered(MS)                           # the answer to t_1 comes late: 1.2 ms after its state
    t = loop.timing
    assert t.late == 1 and t.latency.count == 2 and t.missed == 0
    assert t.latency.max == pytest.approx(0.0012)
    assert t.period.count == 2 and t.period.max == pytest.approx(0.0012)
    for _ in range(Timing.WINDOW + 1):          # t_2 .. never answered: missed once out of the window
        clock.t += 0.001
        loop.advanced()
        loop.published()
    assert t.missed == 2                        # t_2 and t_3 fell out unanswered
    values = dict(loop.loop_status().values)
    assert values["missed_periods"] == "2" and values["period_max_ms"] == "1.200"
    h = Histogram(step=1e-3, top=0.01)
    for v in [0.0005] * 98 + [0.0035, 0.5]:
        h.add(v)
    assert h.quantile(0.5) == pytest.approx(0.001) and h.quantile(0.99) == pytest.approx(0.004)
    assert h.quantile(1.0) == 0.5 and h.max == 0.5           # beyond the top bin: the exact max
