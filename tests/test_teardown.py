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


def test_a_node_asked_for_its_stacks_prints_them_while_it_holds_the_gil_and_goes_on(tmp_path):
    # what the study does when its nodes do not link: each prints where its threads stand (run_node
    # registers the signal); a child blocked in C holding the GIL, as in a DDS call, prints them too
    from biobiped_ros.processes import Supervisor

    code = ("import ctypes\n"
            "from biobiped_ros.executor import stacks_on_signal\n"
            "stacks_on_signal()\n"
            "print('ready', flush=True)\n"
            "ctypes.PyDLL(None).sleep(5)\n"
            "print('went on', flush=True)\n")
    with Supervisor(tmp_path) as procs:
        procs.start("blocked", [sys.executable, "-c", code])
        procs.wait_for_output("blocked", "ready")
        time.sleep(0.3)                                  # into the sleep
        assert procs.dump_stacks(["blocked"], wait=0.5) == ["blocked"]
        assert 'File "<string>", line 5' in procs.output("blocked"), procs.output("blocked")
        assert procs.wait("blocked", timeout=10) == 0, procs.output("blocked")
        assert "went on" in procs.output("blocked")
        assert procs.dump_stacks(["blocked"]) == []     # not running: not signalled


@pytest.mark.process
def test_study_nodes_that_do_not_link_are_reported_with_every_nodes_stacks(tmp_path, monkeypatch):
    # a run whose sim never starts: the study's link wait ends, each node prints its stacks into its
    # log (the node executables handle the signal: they are not ended by it) and the error says so;
    # the planning node runs through run_node, the controller through its own run()
    from biobiped_bringup.configs import controller_config, planning_config, robot_and_model
    from biobiped_bringup.study import RosRun, StudyError

    monkeypatch.setattr(RosRun, "LINK_TIMEOUT", 10.0)
    monkeypatch.setattr(RosRun, "NODES", tuple(node for node in RosRun.NODES if node[0] != "sim_node"))
    run = RosRun(robot_and_model(None), planning_config(None, (), 2.0, 2), controller_config(None, "pd", ()), 100,
                 tmp_path / "bag", "unlinked", tmp_path, "excitation")
    with pytest.raises(StudyError, match=r"did not find each other within 10 s; every node's stacks") as raised:
        run.run()
    print(raised.value)
    for name in ("planning_node", "controller_node"):
        log = (tmp_path / "logs-unlinked" / f"{name}.log").read_text()
        assert "Current thread 0x" in log and "(most recent call first)" in log, log[-2000:]
