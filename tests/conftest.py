"""Shared test set-up. Every ROS process a test starts keeps DDS on loopback, in its own domain."""

from __future__ import annotations

import faulthandler
import os
import random
import subprocess
import sys

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# the session's own private domain, never the workspace's (a user's nodes may run there;
# biobiped_ros.domains), and the next two: session- and module-scoped fixtures run there, a study
# they start too (BIOBIPED_PRIVATE_DOMAIN; without it a study would draw a random private domain,
# which may be one an earlier test of the session used and whose kept nodes, rosutil.RosHarness,
# still offer their transient-local plans). Each test with ROS gets domains after them.
os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid()).randint(51, 226))
os.environ["BIOBIPED_PRIVATE_DOMAIN"] = os.environ["ROS_DOMAIN_ID"]


@pytest.fixture(scope="session")
def config():
    """The plant config of config/biobiped1.yaml."""
    from biobiped_model.config import load_plant_config

    return load_plant_config()


@pytest.fixture(scope="session")
def plant_factory():
    """Builds a fresh plant for a config (tests change plants, so none is shared)."""
    from biobiped_sim.plant import Plant

    def make(config):
        return Plant(config)

    return make


@pytest.fixture(autouse=True)
def _own_domain(request, monkeypatch):
    """A test with ROS (the `ros` fixture, or the `process` mark: it starts nodes) runs in a domain
    of its own (rosutil.fresh_domain), it and the processes it starts."""
    process = request.node.get_closest_marker("process") is not None
    if "ros" in request.fixturenames or process:
        from biobiped_ros.domains import PRIVATE_VARIABLE
        from rosutil import fresh_domain

        domain = fresh_domain(3 if process else 1)      # a study it starts uses three
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        monkeypatch.setenv(PRIVATE_VARIABLE, str(domain))


@pytest.fixture
def ros(_own_domain):
    """A private rclpy context and executor for in-process node tests (see rosutil.py)."""
    from rosutil import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()


# ---- a hang that no timeout in Python ends ----------------------------------------------------
# pytest-timeout's thread needs the GIL; a Fast DDS deadlock inside rclpy's binding holds it
# (docs/faults.md). faulthandler's watchdog is a C thread: a test still running a minute after its
# timeout has every thread's stack printed and ends the session (exit code 1) instead of hanging
# until CI's limit. The session itself ends with os._exit once its results are written: the rclpy
# objects the tests kept (rosutil.RosHarness.close) are not destroyed by the interpreter's teardown.
# The stacks go to the session's own stderr (the terminal, CI's log), not to fd 2 as it is during a
# test: pytest's capture has fd 2 in a temporary file then, which the watchdog's exit discards (a
# fresh clone's suite once ended so, "Error 1" and not a line). Global capture is suspended while
# pytest_configure runs: fd 2 is the session's stderr there.
_outcome: dict = {"status": None, "stderr": None}


def pytest_configure(config):
    _outcome["stderr"] = os.fdopen(os.dup(2), "w")


def _watchdog(item) -> None:
    marker = item.get_closest_marker("timeout")
    limit = float(marker.args[0]) if marker and marker.args else float(item.config.getini("timeout") or 300)
    faulthandler.dump_traceback_later(limit + 60, exit=True, file=_outcome["stderr"] or sys.stderr)


def pytest_sessionfinish(session, exitstatus):
    _outcome["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    executor = sys.modules.get("biobiped_ros.executor")
    if _outcome["status"] is None or executor is None or not executor.retired():
        return
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    os._exit(_outcome["status"])


# ---- test tiers -------------------------------------------------------------------------------
# `process`: the test starts the project's programs (nodes, studies, scripts) as OS processes;
# `slow`: the test (its fixtures included) takes more than about 10 s of a core. The fast tier,
# `make test-fast` (pytest -m "not slow and not process"), is the rest. A test that starts one of
# the project's programs (:func:`_project_program`) without the `process` mark fails here, so the
# fast tier stays free of them.
_running: dict = {"item": None}
_popen_init = subprocess.Popen.__init__


def _project_program(args) -> bool:
    """A node executable, the `biobiped` command, a module of the project run with -m, or a script
    of scripts/ (not ffmpeg, node or a `python -c` import check)."""
    words = [str(a) for a in (args if isinstance(args, (list, tuple)) else [args])]
    return any("/install/" in w or "scripts/" in w or w.startswith("biobiped") or w.endswith("/biobiped")
               for w in words)


def _tracking_popen_init(self, *args, **kwargs):
    item = _running["item"]
    command = args[0] if args else kwargs.get("args")
    if item is not None and item.get_closest_marker("process") is None and _project_program(command):
        item.stash.setdefault(_UNMARKED, []).append(str(command)[:160])
    _popen_init(self, *args, **kwargs)


_UNMARKED = pytest.StashKey[list]()
subprocess.Popen.__init__ = _tracking_popen_init


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _running["item"] = item
    _watchdog(item)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        _running["item"] = None


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    started = item.stash.get(_UNMARKED, [])
    if started:
        pytest.fail(f"{item.nodeid} started a process without the `process` mark: {started[0]}", pytrace=False)
