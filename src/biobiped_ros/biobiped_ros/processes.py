"""Child processes, supervised: the one place the project starts node processes and programs.

A :class:`Supervisor` starts each child with its output (stdout and stderr) in a log file of its
own, checks that they still run, signals, kills and stops them (in reverse order at the end), and
says what went wrong with a typed error carrying the child's log. The study's runs, the benches
and the process tests all start their processes through it; node executables are found as
``ros2 run`` finds them (:func:`biobiped_ros.executables.resolve_executable`).
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import time
from collections.abc import Sequence

from biobiped_ros.errors import RosError
from biobiped_ros.executables import resolve_executable

#: a node executable prints every thread's stack to its stderr (its log) on this signal and goes on
#: (:func:`biobiped_ros.executor.stop_on_signals`): how a node that hangs before it says anything
#: shows where (:meth:`Supervisor.dump_stacks`)
STACKS_SIGNAL = signal.SIGUSR1


class ProcessError(RosError, RuntimeError):
    """A supervised child did not do what it was started for; the message ends with its log."""


class ProcessExited(ProcessError):
    """A child exited while it should have been running."""


class ProcessTimeout(ProcessError):
    """A child did not exit, or did not print what was waited for, in time."""


class Child:
    """One started child: its name, process and log file."""

    def __init__(self, name: str, proc: subprocess.Popen, log: pathlib.Path):
        self.name, self.proc, self.log = name, proc, log

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        """Everything the child printed so far."""
        return self.log.read_text(errors="replace") if self.log.exists() else ""


class Supervisor:
    """Child processes with logs in ``logs`` (created), started with ``env`` (default: this
    process's environment). A name started again is a new child (its log ``<name>-2.log``, ...);
    operations by name act on the newest child of that name. A context manager: stops every child
    on exit."""

    def __init__(self, logs: pathlib.Path, env: dict | None = None):
        self.logs = pathlib.Path(logs)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ) if env is None else dict(env)
        self.children: list[Child] = []

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()

    # -------------------------------------------------------------------------------------- start
    def start(self, name: str, argv: Sequence[str]) -> Child:
        """Starts ``argv`` as the child ``name``, its output in ``<logs>/<name>.log``."""
        count = sum(c.name == name for c in self.children)
        log = self.logs / (f"{name}.log" if count == 0 else f"{name}-{count + 1}.log")
        with open(log, "w") as out:
            proc = subprocess.Popen([str(a) for a in argv], stdout=out, stderr=subprocess.STDOUT, env=self.env)
        child = Child(name, proc, log)
        self.children.append(child)
        return child

    def start_node(self, package: str, executable: str, *args: str, name: str | None = None) -> Child:
        """Starts a package's executable as ``ros2 run package executable args...`` would."""
        return self.start(name or executable, [str(resolve_executable(package, executable)), *args])

    # -------------------------------------------------------------------------------------- look
    def child(self, name: str) -> Child:
        for child in reversed(self.children):
            if child.name == name:
                return child
        raise KeyError(f"no child {name!r}; started: {', '.join(c.name for c in self.children) or 'none'}")

    def output(self, name: str) -> str:
        return self.child(name).output()

    def check(self) -> None:
        """Raises :class:`ProcessExited` for the first child that is no longer running."""
        for child in self.children:
            if not child.running():
                raise ProcessExited(f"{child.name} exited with code {child.proc.returncode}; "
                                    f"its log ({child.log}) ends:\n{child.output()[-2000:]}")

    def wait_for_output(self, name: str, pattern: str, timeout: float = 30.0) -> re.Match:
        """Waits until the child's output matches ``pattern`` (a regular expression)."""
        child, deadline = self.child(name), time.monotonic() + timeout
        while (found := re.search(pattern, child.output())) is None:
            if not child.running():
                raise ProcessExited(f"{name} exited with code {child.proc.returncode} before printing "
                                    f"{pattern!r}; its log ends:\n{child.output()[-2000:]}")
            if time.monotonic() > deadline:
                raise ProcessTimeout(f"{name} did not print {pattern!r} within {timeout:g} s; "
                                     f"its log ends:\n{child.output()[-2000:]}")
            time.sleep(0.02)
        return found

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system) each running child has used so far [s]."""
        import psutil  # noqa: PLC0415

        out = {}
        for child in self.children:
            try:
                times = psutil.Process(child.pid).cpu_times()
            except psutil.Error:          # exited meanwhile: check() says so
                continue
            out[child.name] = times.user + times.system
        return out

    def dump_stacks(self, names: Sequence[str], wait: float = 1.0) -> list[str]:
        """Asks the running children ``names`` to print every thread's stack into their logs
        (:data:`STACKS_SIGNAL`, which every node executable handles — sent to a child that does not,
        it ends it); returns the names asked, after ``wait`` s for the output."""
        asked = []
        for name in names:
            child = self.child(name)
            if child.running():
                child.proc.send_signal(STACKS_SIGNAL)
                asked.append(name)
        if asked:
            time.sleep(wait)
        return asked

    # -------------------------------------------------------------------------------------- stop
    def send(self, name: str, sig: int) -> None:
        """Sends ``sig`` to the child ``name`` if it runs, without waiting."""
        child = self.child(name)
        if child.running():
            child.proc.send_signal(sig)

    def kill(self, name: str, timeout: float = 10.0) -> None:
        """SIGKILL, and waits for it to be gone."""
        self.stop(name, signal.SIGKILL, timeout)

    def wait(self, name: str, timeout: float = 30.0) -> int:
        """Waits for the child ``name`` to exit (signalled already); killed after ``timeout``."""
        return self.stop(name, None, timeout)

    def stop(self, name: str, sig: int | None = signal.SIGINT, timeout: float = 30.0) -> int:
        """Sends ``sig`` (None: none) and waits up to ``timeout`` for the exit, then kills it.
        Returns the exit code."""
        child = self.child(name)
        _end(child, sig, timeout)
        return child.proc.returncode

    def finish(self, name: str, sig: int | None = signal.SIGINT, timeout: float = 30.0) -> tuple[int, str]:
        """:meth:`stop`, then raises :class:`ProcessTimeout` if it had to be killed; returns the exit
        code and everything the child printed."""
        child = self.child(name)
        if _end(child, sig, timeout):
            raise ProcessTimeout(f"{name} did not exit within {timeout:g} s of signal {sig}; killed. "
                                 f"Its log ends:\n{child.output()[-2000:]}")
        return child.proc.returncode, child.output()

    def stop_all(self, timeout: float = 15.0) -> None:
        """SIGINT to every running child, newest first, each waited for (then killed)."""
        for child in reversed(self.children):
            _end(child, signal.SIGINT, timeout)


def _end(child: Child, sig: int | None, timeout: float) -> bool:
    """Signals a running child and waits for its exit; kills it after ``timeout``. True if killed."""
    if not child.running():
        return False
    if sig is not None:
        child.proc.send_signal(sig)
    try:
        child.proc.wait(timeout=timeout)
        return False
    except subprocess.TimeoutExpired:
        child.proc.kill()
        child.proc.wait()
        return True
