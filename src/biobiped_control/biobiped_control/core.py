"""What the controller node decides, without ROS: which state to command, when the state is stale,
and its statistics (bounded).

:class:`StatePairing` pairs the joint and motor states of one stamp; :class:`Staleness` says when no
complete state came for too long; :class:`RunningStats` keeps count, mean and maximum of a stream
over a sliding window of fixed size, so a controller that runs for days holds the same memory as one
that ran a second. ``controller_node`` feeds them from its subscriptions and timers; the tests
(tests/test_control_core.py) drive them with plain numbers.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class StateSample:
    """A state message reduced to what the law needs: its stamp [ns] and positions and velocities
    in the controller's name order."""

    ns: int
    position: np.ndarray
    velocity: np.ndarray


class StatePairing:
    """Joint and motor states of the same stamp make one complete state; each complete state is
    commanded once, unless the source sends the same stamp again (the lockstep sim republishes a
    state it waits on: its command was lost, or it is paused), which is then answered once more."""

    def __init__(self) -> None:
        self.joints: StateSample | None = None
        self.motors: StateSample | None = None
        self.last_commanded: int | None = None   # stamp of the last state a command was computed from
        self._again = False

    def offer_joints(self, sample: StateSample) -> None:
        """Takes a joint state (a republished one marks its stamp to be answered again)."""
        if sample.ns == self.last_commanded:
            self._again = True
        self.joints = sample

    def offer_motors(self, sample: StateSample) -> None:
        """Takes a motor state."""
        self.motors = sample

    def ready(self) -> int | None:
        """The stamp of a complete state not yet commanded (or sent again), else None. Asking
        consumes the 'sent again' mark."""
        if self.joints is None or self.motors is None or self.joints.ns != self.motors.ns:
            return None
        ns = self.joints.ns
        if ns == self.last_commanded and not self._again:
            return None
        self._again = False
        return ns

    def latest(self) -> int | None:
        """The stamp of the latest complete state (new or not), else None."""
        if self.joints is None or self.motors is None or self.joints.ns != self.motors.ns:
            return None
        return self.joints.ns

    def commanded(self, ns: int) -> int | None:
        """Records that a command for stamp ``ns`` went out; the stamp step since the last one [ns]
        (None for the first, or the same stamp again)."""
        step = None if self.last_commanded is None or ns == self.last_commanded else ns - self.last_commanded
        self.last_commanded = ns
        return step


class Staleness:
    """No complete state for longer than ``after_ns`` since the last one (or since activation)."""

    def __init__(self, after_ns: float, since_ns: int) -> None:
        self.after_ns = after_ns
        self.fresh_ns = since_ns

    def fresh(self, now_ns: int) -> None:
        """A complete state arrived at ``now_ns`` (the node's clock)."""
        self.fresh_ns = now_ns

    def stale(self, now_ns: int) -> bool:
        return now_ns - self.fresh_ns > self.after_ns


class RunningStats:
    """Count of every value added, and mean and maximum of the last ``window`` of them."""

    def __init__(self, window: int = 1000) -> None:
        if window < 1:
            raise ValueError(f"RunningStats window must be at least 1, got {window}")
        self.count = 0
        self._recent: collections.deque[float] = collections.deque(maxlen=window)

    def add(self, value: float) -> None:
        self.count += 1
        self._recent.append(float(value))

    def __len__(self) -> int:
        """How many values the window holds (at most ``window``)."""
        return len(self._recent)

    @property
    def mean(self) -> float:
        """Mean of the window (0 when empty)."""
        return float(np.mean(self._recent)) if self._recent else 0.0

    @property
    def max(self) -> float:
        """Maximum of the window (0 when empty)."""
        return max(self._recent) if self._recent else 0.0


@dataclasses.dataclass(frozen=True)
class WindowSummary:
    """Mean and maximum of a stream over a window that is summed elsewhere: the compiled loop's
    counters since the node last read them (a diagnostics period), read like :class:`RunningStats`."""

    mean: float = 0.0
    max: float = 0.0


@dataclasses.dataclass
class ControllerStats:
    """What the controller reports in its diagnostics."""

    commands: int = 0
    safe_commands: int = 0
    overruns: int = 0
    command_period_ms: RunningStats | WindowSummary = dataclasses.field(default_factory=RunningStats)
    compute_ms: RunningStats | WindowSummary = dataclasses.field(default_factory=RunningStats)

    def values(self, trajectory_time: float) -> list[tuple[str, str]]:
        """Key-value pairs for a diagnostics status."""
        return [("commands", str(self.commands)), ("safe_commands", str(self.safe_commands)),
                ("overruns", str(self.overruns)), ("trajectory_time", f"{trajectory_time:.3f}"),
                ("command_period_mean_ms", f"{self.command_period_ms.mean:.4f}"),
                ("command_period_max_ms", f"{self.command_period_ms.max:.4f}"),
                ("compute_mean_ms", f"{self.compute_ms.mean:.4f}"), ("compute_max_ms", f"{self.compute_ms.max:.4f}")]
