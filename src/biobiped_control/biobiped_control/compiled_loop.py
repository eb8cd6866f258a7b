"""The controller's per-period path compiled (``controller.loop: compiled``): the C loop of
``biobiped_rt`` (src/biobiped_rt/src/controller_loop.c) on the node's own rcl handles, calling the
compiled law (:data:`biobiped_control.kernel.command_c`) through its address.

:class:`CompiledLoop` runs it in a thread of its own while the node is active (ctypes releases the
GIL for the call); the node keeps the rest (lifecycle, parameters, the trajectory, diagnostics, the
fault's text). The loop takes the joint and motor states on subscriptions of its own (made in C on
the node, so rclpy's executor never wakes for them) and, on sim time, /clock too: it sets the node
clock's ROS time itself, and rclpy's own /clock subscription is taken down meanwhile
(:meth:`CompiledLoop.start`, :func:`biobiped_ros.rclpy_compat.clock_subscription`), so that nothing of
the 1 kHz path runs in Python.
"""

from __future__ import annotations

import ctypes
import pathlib
import threading

import numpy as np

from biobiped_control import kernel
from biobiped_control.core import WindowSummary
from biobiped_ros import rclpy_compat

MOTORS, NAME, TEXT, STALE = 6, 64, 256, 100     # controller_loop.h: BB_MOTORS, BB_NAME, BB_TEXT, BB_STALE

_D = ctypes.POINTER(ctypes.c_double)


class Loop(ctypes.Structure):
    """ctypes mirror of ``bb_controller_loop`` (include/biobiped_rt/controller_loop.h)."""

    _fields_ = [
        ("node", ctypes.c_void_p), ("context", ctypes.c_void_p), ("publisher", ctypes.c_void_p),
        ("clock", ctypes.c_void_p), ("law", ctypes.c_void_p),
        ("time", _D), ("position", _D), ("velocity", _D), ("torque", _D), ("samples", ctypes.c_int64),
        ("params", _D),
        ("joint_names", (ctypes.c_char * NAME) * MOTORS), ("motor_names", (ctypes.c_char * NAME) * MOTORS),
        ("stale_ns", ctypes.c_int64), ("period_ns", ctypes.c_int64),
        ("state_depth", ctypes.c_int32), ("use_sim_time", ctypes.c_int32), ("clock_depth", ctypes.c_int32),
        ("stop", ctypes.c_int32),
        ("running", ctypes.c_int32), ("fault", ctypes.c_int32),
        ("commands", ctypes.c_int64), ("safe_commands", ctypes.c_int64), ("overruns", ctypes.c_int64),
        ("malformed", ctypes.c_int64), ("t_start", ctypes.c_int64), ("last_commanded", ctypes.c_int64),
        ("fault_state", ctypes.c_double * (4 * MOTORS)),
        ("compute_ns_sum", ctypes.c_double), ("compute_ns_max", ctypes.c_double), ("compute_count", ctypes.c_int64),
        ("step_ns_sum", ctypes.c_double), ("step_ns_max", ctypes.c_double), ("step_count", ctypes.c_int64),
        ("error", ctypes.c_char * TEXT),
    ]


class CompiledLoopError(RuntimeError):
    """The compiled loop cannot run here (its library is missing or does not match) or failed."""


_LIBRARY = None


def library() -> ctypes.CDLL:
    """``libbiobiped_rt.so`` of the workspace's install (the ament index), loaded once; its struct
    size checked against :class:`Loop`."""
    global _LIBRARY
    if _LIBRARY is None:
        try:
            from ament_index_python.packages import PackageNotFoundError, get_package_prefix  # noqa: PLC0415

            path = pathlib.Path(get_package_prefix("biobiped_rt")) / "lib" / "libbiobiped_rt.so"
        except (ImportError, PackageNotFoundError) as err:
            raise CompiledLoopError(f"controller.loop compiled: the package biobiped_rt is not installed ({err}); "
                                    "build the workspace (scripts/bootstrap.sh) or use controller.loop python") from None
        if not path.exists():
            raise CompiledLoopError(f"controller.loop compiled: {path} does not exist; rebuild (scripts/bootstrap.sh)")
        lib = ctypes.CDLL(str(path))
        lib.bb_controller_loop_run.argtypes = [ctypes.POINTER(Loop)]
        lib.bb_controller_loop_run.restype = ctypes.c_int32
        lib.bb_controller_loop_size.restype = ctypes.c_int64
        if lib.bb_controller_loop_size() != ctypes.sizeof(Loop):
            raise CompiledLoopError(f"{path}: bb_controller_loop is {lib.bb_controller_loop_size()} bytes, the ctypes "
                                    f"mirror {ctypes.sizeof(Loop)}: rebuild the workspace (scripts/bootstrap.sh)")
        _LIBRARY = lib
    return _LIBRARY


class CompiledLoop:
    """One activation's compiled loop: :meth:`start` it on the node's handles and a
    :class:`biobiped_control.controller.Controller` (its plan and the law's params), :meth:`stop`
    it (it returns within a period). The counters are read from :attr:`loop`."""

    def __init__(self, node, publisher, controller, rate: float, stale_periods: int, state_depth: int,
                 clock_depth: int) -> None:
        lib = library()
        self.node, self.controller = node, controller
        self._lib = lib
        loop = self.loop = Loop()      # it points into controller.plan and .params, which self.controller keeps
        loop.node, loop.context = node.handle.pointer, node.context.handle.pointer
        loop.publisher, loop.clock = publisher.handle.pointer, node.get_clock().handle.pointer
        loop.law = kernel.command_c.address
        loop.time, loop.position, loop.velocity, loop.torque = (a.ctypes.data_as(_D) for a in controller.plan)
        loop.samples = controller.plan[0].size
        loop.params = controller.params.ctypes.data_as(_D)
        for j, (joint, motor) in enumerate(zip(controller.joints, controller.names, strict=True)):
            loop.joint_names[j].value, loop.motor_names[j].value = joint.encode(), motor.encode()
        loop.period_ns = int(round(1e9 / rate))
        loop.stale_ns = int(round(stale_periods * 1e9 / rate))
        loop.state_depth, loop.clock_depth = state_depth, clock_depth
        loop.use_sim_time = int(bool(node.get_parameter("use_sim_time").value))
        loop.t_start = loop.last_commanded = -1
        self._thread: threading.Thread | None = None
        self.result: int | None = None

    def start(self) -> None:
        """Starts the loop's thread; on sim time rclpy's /clock subscription is taken down first (the
        loop feeds the node's clock), and put back by :meth:`stop`."""
        if self.loop.use_sim_time:
            rclpy_compat.clock_subscription(self.node, False)
        self._thread = threading.Thread(target=self._run, name="compiled-controller-loop", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.result = self._lib.bb_controller_loop_run(ctypes.byref(self.loop))

    def stop(self) -> None:
        """Stops the loop and waits for it; raises CompiledLoopError if it had failed."""
        self.loop.stop = 1
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self.loop.use_sim_time:
            rclpy_compat.clock_subscription(self.node, True)
        if self.result not in (None, 0):
            raise CompiledLoopError(f"the compiled controller loop failed: {self.loop.error.decode(errors='replace')}")

    def failed(self) -> str:
        """Why the loop's thread ended by itself ("" while it runs or after a clean stop)."""
        if self._thread is not None and not self._thread.is_alive() and self.result not in (None, 0):
            return self.loop.error.decode(errors="replace")
        return ""

    def take_stats(self) -> tuple[WindowSummary | None, WindowSummary | None]:
        """The stamp steps between commanded states and the compute time per period [ms] since the
        last call (None for one with no sample), then zeroed."""
        lp = self.loop
        step = WindowSummary(lp.step_ns_sum / lp.step_count * 1e-6, lp.step_ns_max * 1e-6) if lp.step_count else None
        compute = (WindowSummary(lp.compute_ns_sum / lp.compute_count * 1e-6, lp.compute_ns_max * 1e-6)
                   if lp.compute_count else None)
        lp.compute_ns_sum = lp.compute_ns_max = lp.step_ns_sum = lp.step_ns_max = 0.0
        lp.compute_count = lp.step_count = 0
        return step, compute

    def fault_state(self) -> np.ndarray:
        return np.array(self.loop.fault_state)
