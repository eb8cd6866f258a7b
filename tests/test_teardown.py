"""A DDS teardown that cannot hang a process (biobiped_ros.executor.bounded_teardown; docs/faults.md)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest


def run_python(code: str, timeout: float = 30.0) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    return done, time.monotonic() - start


@pytest.mark.slow
def test_a_teardown_that_blocks_holding_the_gil_ends_the_process_with_every_stack():
    # libc's sleep through ctypes.PyDLL keeps the GIL, as rclpy's binding does inside Fast DDS: no
    # Python thread or signal handler runs until it returns (30 s); the watchdog ends it after 1 s
    done, took = run_python(
        "import ctypes\n"
        "from biobiped_ros.executor import bounded_teardown\n"
        "with bounded_teardown(1.0):\n"
        "    ctypes.PyDLL(None).sleep(30)\n"
        "print('returned')\n")
    assert done.returncode == 1, (done.returncode, done.stderr[-2000:])
    assert "returned" not in done.stdout
    # faulthandler's report: the timeout, then where each thread stood (the blocking call, line 4)
    assert "Timeout (0:00:01)!" in done.stderr and 'File "<string>", line 4' in done.stderr, done.stderr[-2000:]
    assert took < 20.0, f"the process ended after {took:.1f} s, not at the watchdog's 1 s"


@pytest.mark.slow
def test_a_teardown_that_returns_disarms_the_watchdog():
    done, _ = run_python(
        "import time\n"
        "from biobiped_ros.executor import bounded_teardown, retire, retired\n"
        "with bounded_teardown(0.5):\n"
        "    pass\n"
        "time.sleep(1.5)\n"
        "retire(object(), object())\n"
        "print('alive', retired())\n")
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["alive", "2"]
