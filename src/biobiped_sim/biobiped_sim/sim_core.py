"""What the simulation node decides, without ROS: the lockstep gate, pause, the watchdog, the loop
rate, and the diagnostics they give.

``sim_node`` owns the plant and the ROS wiring and asks :class:`SimLoop` what to do with each
command and tick; tests/test_sim_core.py drives it with plain numbers and a fake clock.

- **lockstep**: the state of control period k is stamped t_k; only a command stamped t_k moves the
  sim to k+1 (:meth:`SimLoop.gate`: APPLY), an older or newer stamp is counted and ignored
  (STALE), and one that comes while paused is held until the pause ends (HOLD).
- **realtime** and **free**: every valid command is applied and held; in realtime a command older
  than the watchdog timeout trips it (:class:`Watchdog`): every drive to 0 V and ERROR
  diagnostics until a fresh valid command arrives.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

OK, WARN, ERROR = 0, 1, 2          # diagnostic_msgs/DiagnosticStatus levels (as bytes 0, 1, 2)
APPLY, STALE, HOLD = "apply", "stale", "hold"
REALTIME_BEHIND = 0.9     # realtime: a real-time factor below this over a diagnostics period is WARN
MODES = ("lockstep", "realtime", "free")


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
        self.period_index = 0
        self.rejected = 0
        self.last_rejection = ""
        self.stale = 0
        self.diverged = ""
        self.last_command_ns: int | None = None   # sim time of the period the last valid command was applied in

    @property
    def now_ns(self) -> int:
        return self.period_index * self.period_ns

    def reset(self) -> None:
        """Back to period 0 (the plant was reset)."""
        self.period_index = 0
        self.diverged = ""
        self.rate.restart(0)

    # ------------------------------------------------------------------ commands
    def gate(self, stamp_ns: int) -> str:
        """What to do with a decoded command stamped ``stamp_ns``: APPLY, STALE (lockstep, not the
        stamp the sim waits on: counted) or HOLD (lockstep while paused: keep it for the resume)."""
        if self.mode != "lockstep":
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

    def reject(self, why: str) -> None:
        self.rejected += 1
        self.last_rejection = why

    # ------------------------------------------------------------------ time
    def tick(self) -> tuple[bool, str]:
        """A timer tick (realtime, free): (advance now?, why the watchdog tripped now or "")."""
        if self.paused:
            return False, ""
        tripped = self.watchdog.check(self.now_ns) if self.mode == "realtime" else ""
        return True, tripped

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

    # ------------------------------------------------------------------ diagnostics
    def statuses(self, slack: Sequence[str], hardware_id: str = "biobiped1_sim") -> list[Status]:
        """drives (enabled / watchdog / diverged), commands (rejected, stale), tendons (slack),
        loop (rate)."""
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
                          (("rejected", str(self.rejected)), ("stale_lockstep", str(self.stale))))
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
        return Status("biobiped_sim: loop", level, message, values)
