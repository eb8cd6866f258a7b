"""What the simulation node decides, without ROS: the lockstep gate, pause, the watchdog, the loop
rate, and the diagnostics they give.

``sim_node`` owns the plant and the ROS wiring and asks :class:`SimLoop` what to do with each
command and tick; tests/test_sim_core.py drives it with plain numbers and a fake clock.

- **lockstep**: the state of control period k is stamped t_k; only a command stamped t_k moves the
  sim to k+1 (:meth:`SimLoop.gate`: APPLY), an older or newer stamp is counted and ignored
  (STALE), and one that comes while paused is held until the pause ends (HOLD).
- **realtime** and **free**: every valid command is applied and held; in realtime a command older
  than the watchdog timeout trips it (:class:`Watchdog`): every drive to 0 V and ERROR
  diagnostics until a fresh valid command arrives — one stamped with a state of the trip's period
  or later. A command stamped before the trip is STALE (counted): it answers a state from before
  the silence, e.g. one that waited in the queue while the sim's process stalled, and re-enabling
  on it would drive the robot with an old command until the watchdog trips again (what a fresh
  clone's CI once showed: a 1.2 s stall, a trip, the queued commands, 81 ms of sim time driven).
"""

from __future__ import annotations

import collections
import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

OK, WARN, ERROR = 0, 1, 2          # diagnostic_msgs/DiagnosticStatus levels (as bytes 0, 1, 2)
APPLY, STALE, HOLD = "apply", "stale", "hold"
REALTIME_BEHIND = 0.9     # realtime: a real-time factor below this over a diagnostics period is WARN
MODES = ("lockstep", "realtime", "free")
#: realtime: at most this many periods are run at once to catch up with the wall clock — a timer
#: tick late by up to this many periods costs no sim time; a sim later than that is behind: it gives
#: the rest up (counted) and resynchronises, rather than burst further (each period it runs at once
#: is eight more messages for its subscribers to take, while they are behind too)
CATCH_UP = 3


@dataclasses.dataclass(frozen=True)
class Status:
    """One diagnostics status, as DiagnosticStatus carries it."""

    name: str
    level: int
    message: str
    values: tuple[tuple[str, str], ...] = ()


class Watchdog:
    """Trips when no valid command came for longer than ``timeout`` [s] of the wall clock."""

    def __init__(self, timeout: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout = timeout
        self.clock = clock
        self.last_command: float | None = None     # wall time of the last valid command
        self.tripped = False
        self.trips = 0
        self.trip_ns: int | None = None             # sim time of the last trip

    def feed(self) -> bool:
        """A valid command arrived now; True when that re-enabled tripped drives."""
        self.last_command = self.clock()
        recovered, self.tripped = self.tripped, False
        return recovered

    def check(self, sim_ns: int) -> str:
        """Trips if the last command is too old; then returns why ("" otherwise, or when tripped already)."""
        age = None if self.last_command is None else self.clock() - self.last_command
        if self.tripped or (age is not None and age <= self.timeout):
            return ""
        self.tripped = True
        self.trips += 1
        self.trip_ns = sim_ns
        what = "no command yet" if age is None else f"last command {age * 1e3:.1f} ms ago"
        return f"{what} (timeout {self.timeout * 1e3:g} ms)"

    def resumed(self) -> None:
        """The sim was paused: the pause does not count as the controller's silence."""
        if self.last_command is not None:
            self.last_command = self.clock()


class RateMeter:
    """Periods per wall second and real-time factor, measured between calls of :meth:`measure`."""

    def __init__(self, period_ns: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_ns = period_ns
        self.clock = clock
        self.rate: float | None = None
        self.factor: float | None = None
        self._mark = (clock(), 0)

    def restart(self, period_index: int) -> None:
        """Measure from here on (after a reset or a pause, which are not the loop's)."""
        self._mark = (self.clock(), period_index)

    def measure(self, period_index: int) -> None:
        now = self.clock()
        wall, index = self._mark
        if now > wall and period_index > index:
            periods = period_index - index
            self.rate = periods / (now - wall)
            self.factor = periods * self.period_ns * 1e-9 / (now - wall)
        self._mark = (now, period_index)


class Histogram:
    """Counts of a stream of durations [s] in fixed bins (``step`` wide up to ``top``, one bin
    beyond): quantiles over a whole run in constant memory, and the exact maximum."""

    def __init__(self, step: float = 1e-5, top: float = 0.05) -> None:
        self.step = step
        self.counts = np.zeros(int(round(top / step)) + 1, np.int64)
        self.count = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        self.counts[min(len(self.counts) - 1, max(0, int(seconds / self.step)))] += 1
        self.count += 1
        self.max = max(self.max, seconds)

    def quantile(self, q: float) -> float | None:
        """The upper edge of the bin holding quantile ``q`` (None when empty; beyond ``top``: the max)."""
        if not self.count:
            return None
        k = int(np.searchsorted(np.cumsum(self.counts), max(q * self.count, 1)))
        return self.max if k >= len(self.counts) - 1 else min((k + 1) * self.step, self.max)

    def summary_ms(self, name: str) -> tuple[tuple[str, str], ...]:
        """p50, p99 and max in ms, as diagnostics values named ``name_p50_ms`` etc."""
        cells = (("p50", self.quantile(0.5)), ("p99", self.quantile(0.99)), ("max", self.max if self.count else None))
        return tuple((f"{name}_{k}_ms", "" if v is None else f"{v * 1e3:.3f}") for k, v in cells)


class Timing:
    """Wall-clock periods and command latency as the sim sees them on its own clock (in lockstep the
    period is the loop's, and the latency the controller's answer time through DDS).

    - *period*: wall time between two successive published states (republished copies not counted);
    - *command latency*: from publishing the state stamped t_k to applying the first command
      stamped t_k, whenever it comes;
    - *late*: such first answers that came after the next state was out (the drive held the
      previous command for a while);
    - *missed*: states never answered — a command stamped t_k did not come within :data:`WINDOW`
      periods (the controller skipped the period)."""

    WINDOW = 32

    def __init__(self, clock: Callable[[], float]) -> None:
        self.clock = clock
        self.period = Histogram()
        self.latency = Histogram()
        self.missed = 0
        self.late = 0
        self._recent: collections.OrderedDict[int, float] = collections.OrderedDict()   # unanswered: stamp -> wall
        self._latest: int | None = None
        self._latest_t = 0.0

    def restart(self) -> None:
        self._recent.clear()
        self._latest = None

    def clear(self) -> None:
        """Every statistic back to none: what follows is measured on its own (``~/reset_statistics``)."""
        self.period, self.latency = Histogram(), Histogram()
        self.missed = self.late = 0
        self.restart()

    def published(self, stamp_ns: int) -> None:
        if stamp_ns == self._latest:
            return                           # a republished copy
        now = self.clock()
        if self._latest is not None:
            self.period.add(now - self._latest_t)
        self._latest, self._latest_t = stamp_ns, now
        self._recent[stamp_ns] = now
        while len(self._recent) > self.WINDOW:
            self._recent.popitem(last=False)
            self.missed += 1

    def answered(self, stamp_ns: int) -> None:
        sent = self._recent.pop(stamp_ns, None)
        if sent is None:
            return                           # answered already, or too old, or never published
        self.latency.add(self.clock() - sent)
        if stamp_ns != self._latest:
            self.late += 1


class SimLoop:
    """The sim's loop state: the period it is at, pause, the gate, the watchdog, the rate, the
    counters of rejected and stale commands, divergence."""

    def __init__(self, mode: str, period_ns: int, watchdog_timeout: float, diagnostics_every: int,
                 paused: bool = False, clock: Callable[[], float] = time.monotonic) -> None:
        if mode not in MODES:
            raise ValueError(f"sim mode {mode!r}; valid: {', '.join(MODES)}")
        self.mode = mode
        self.period_ns = period_ns
        self.diagnostics_every = max(1, int(diagnostics_every))
        self.paused = paused
        self.clock = clock
        self.watchdog = Watchdog(watchdog_timeout, clock)
        self.rate = RateMeter(period_ns, clock)
        self.timing = Timing(clock)
        self._schedule = (clock(), 0)    # realtime: (wall time, period index) the pacing counts from
        self.behind = 0                  # realtime: periods given up to resynchronise with the wall clock
        self.period_index = 0
        self.rejected = 0
        self.last_rejection = ""
        self.stale = 0
        self.stale_after_trip = 0        # realtime: commands stamped before the trip, not applied
        self._fresh_ns = 0               # realtime, tripped: the oldest stamp that re-enables
        self.republished = 0             # lockstep: waiting states sent again (their command did not come)
        self.diverged = ""
        self.last_command_ns: int | None = None   # sim time of the period the last valid command was applied in

    @property
    def now_ns(self) -> int:
        return self.period_index * self.period_ns

    def reset(self) -> None:
        """Back to period 0 (the plant was reset)."""
        self.period_index = 0
        self._fresh_ns = 0
        self.diverged = ""
        self.rate.restart(0)
        self.timing.restart()
        self._schedule = (self.clock(), 0)

    # ------------------------------------------------------------------ commands
    def gate(self, stamp_ns: int) -> str:
        """What to do with a decoded command stamped ``stamp_ns``: APPLY, STALE (lockstep, not the
        stamp the sim waits on; realtime with the watchdog tripped, stamped before the trip: counted)
        or HOLD (lockstep while paused: keep it for the resume)."""
        if self.mode != "lockstep":
            if self.watchdog.tripped and stamp_ns < self._fresh_ns:
                self.stale_after_trip += 1
                return STALE
            return APPLY
        if stamp_ns != self.now_ns:
            self.stale += 1
            return STALE
        return HOLD if self.paused else APPLY

    def applied(self) -> bool:
        """A valid command was applied. Lockstep: it was for this period (the sim advances next);
        else it feeds the watchdog. True when that re-enabled tripped drives."""
        if self.mode == "lockstep":
            self.last_command_ns = self.now_ns
            return False
        return self.watchdog.feed()

    def answered(self, stamp_ns: int) -> None:
        """A valid command stamped ``stamp_ns`` was applied: its latency is measured."""
        self.timing.answered(stamp_ns)

    def published(self) -> None:
        """The state of this period went out: its wall time is kept."""
        self.timing.published(self.now_ns)

    def reject(self, why: str) -> None:
        self.rejected += 1
        self.last_rejection = why

    # ------------------------------------------------------------------ time
    def tick(self) -> tuple[bool, str]:
        """A timer tick (realtime, free): (advance now?, why the watchdog tripped now or "")."""
        if self.paused:
            return False, ""
        tripped = self.watchdog.check(self.now_ns) if self.mode == "realtime" else ""
        if tripped:
            self._fresh_ns = self.now_ns
        return True, tripped

    def due(self) -> int:
        """How many periods to run now: 1 in free mode; in realtime as many as the wall clock has
        moved on since the schedule's start, to the nearest period (a timer tick early or late by
        less than half a period runs one), at most :data:`CATCH_UP` — further behind, the schedule
        restarts from here and the periods given up are counted (``behind``)."""
        if self.mode != "realtime":
            return 1
        wall, index = self._schedule
        target = index + int(((self.clock() - wall) * 1e9 + self.period_ns / 2) // self.period_ns)
        n = target - self.period_index
        if n > CATCH_UP:
            self.behind += n - CATCH_UP
            self._schedule = (self.clock(), self.period_index + CATCH_UP)
            return CATCH_UP
        return max(n, 0)

    def advanced(self) -> bool:
        """The plant advanced one period; True when diagnostics are due (the rate is measured then)."""
        self.period_index += 1
        if self.mode != "lockstep" and not self.watchdog.tripped:
            self.last_command_ns = self.now_ns
        if self.period_index % self.diagnostics_every == 0:
            self.rate.measure(self.period_index)
            return True
        return False

    def set_paused(self, paused: bool) -> None:
        self.paused = paused
        if not paused:
            self.rate.restart(self.period_index)
            self.watchdog.resumed()
            self.timing.restart()
            self._schedule = (self.clock(), self.period_index)

    # ------------------------------------------------------------------ diagnostics
    def statuses(self, slack: Sequence[str], hardware_id: str = "biobiped1_sim",
                 links: Sequence[tuple[str, str]] = ()) -> list[Status]:
        """drives (enabled / watchdog / diverged), commands (rejected, stale; ``links``: the node's
        matched endpoints), tendons (slack), loop (rate)."""
        wd = self.watchdog
        if self.diverged:
            level, message = ERROR, f"plant diverged: {self.diverged}"
        elif wd.tripped:
            level, message = ERROR, "watchdog tripped: drives at 0 V"
        else:
            level, message = OK, "drives enabled"
        values = [("mode", self.mode), ("watchdog_trips", str(wd.trips)), ("paused", str(self.paused)),
                  ("sim_time", f"{self.now_ns / 1e9:.6f}")]
        if wd.trip_ns is not None:
            values.append(("last_trip_sim_time", f"{wd.trip_ns / 1e9:.6f}"))
        if self.last_command_ns is not None:
            values.append(("last_command_sim_time", f"{self.last_command_ns / 1e9:.6f}"))
        drives = Status("biobiped_sim: drives", level, message, tuple(values))
        commands = Status("biobiped_sim: commands", WARN if self.rejected else OK,
                          f"{self.rejected} rejected" + (f"; last: {self.last_rejection}" if self.rejected else ""),
                          (("rejected", str(self.rejected)), ("stale_lockstep", str(self.stale)),
                           ("stale_after_trip", str(self.stale_after_trip)),
                           ("lockstep_republished", str(self.republished)), *links))
        tendons = Status("biobiped_sim: tendons", OK, "slack: " + (", ".join(slack) if slack else "none"))
        return [drives, commands, tendons, self.loop_status()]

    def loop_status(self) -> Status:
        """How fast the loop runs against the wall clock; in realtime, WARN when it falls behind."""
        factor, level = self.rate.factor, OK
        if self.paused:
            message = "paused"
        elif factor is None:
            message = "not measured yet"
        elif self.mode == "realtime" and factor < REALTIME_BEHIND:
            level = WARN
            message = (f"behind the wall clock: {factor:.2f}x real time (a period's work takes longer "
                       f"than the {self.period_ns / 1e6:g} ms period)")
        else:
            message = f"{factor:.2f}x real time"
        values = (("periods_per_second", "" if factor is None else f"{self.rate.rate:.1f}"),
                  ("real_time_factor", "" if factor is None else f"{factor:.3f}"))
        t = self.timing
        values += (*t.period.summary_ms("period"), *t.latency.summary_ms("command_latency"))
        if self.mode == "realtime":
            values += (("missed_periods", str(t.missed)), ("late_commands", str(t.late)),
                       ("periods_behind", str(self.behind)))
        return Status("biobiped_sim: loop", level, message, values)
