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
#: what the C loop takes of the law's layout (bb_controller_loop_layout): checked when the library loads
LAYOUT = (MOTORS, kernel.ROWS, kernel.OUT_MODE, kernel.OUT_VOLTAGE, kernel.OUT_POSITION, kernel.OUT_VELOCITY,
          kernel.OUT_KP, kernel.OUT_KD, kernel.OUT_FEEDFORWARD, STALE)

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
        ("impl", ctypes.c_void_p), ("stop", ctypes.c_int32),
        ("fault", ctypes.c_int32),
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
        for name, restype in (("init", ctypes.c_int32), ("drain", None), ("run", ctypes.c_int32), ("fini", None)):
            function = getattr(lib, f"bb_controller_loop_{name}")
            function.argtypes, function.restype = [ctypes.POINTER(Loop)], restype
        lib.bb_controller_loop_size.restype = ctypes.c_int64
        if lib.bb_controller_loop_size() != ctypes.sizeof(Loop):
            raise CompiledLoopError(f"{path}: bb_controller_loop is {lib.bb_controller_loop_size()} bytes, the ctypes "
                                    f"mirror {ctypes.sizeof(Loop)}: rebuild the workspace (scripts/bootstrap.sh)")
        got = (ctypes.c_int64 * len(LAYOUT))()
        lib.bb_controller_loop_layout(got)
        if tuple(got) != LAYOUT:
            raise CompiledLoopError(f"{path}: the loop's layout {tuple(got)} is not biobiped_control.kernel's "
                                    f"{LAYOUT} (motors, rows, the OUT_* rows, STALE): rebuild the workspace "
                                    "(scripts/bootstrap.sh)")
        _LIBRARY = lib
    return _LIBRARY


class CompiledLoop:
    """The compiled loop of a configured node: made (its subscriptions on the node) by the
    constructor, at configure; :meth:`start` it at each activation with that activation's
    :class:`biobiped_control.controller.Controller` (its plan and the law's params), :meth:`stop` it
    (it returns within a period), :meth:`close` it at cleanup. The counters are read from
    :attr:`loop`."""

    def __init__(self, node, publisher, joints, names, rate: float, stale_periods: int, state_depth: int,
                 clock_depth: int) -> None:
        lib = library()
        self.node = node
        self.controller = None
        self._lib = lib
        loop = self.loop = Loop()
        loop.node, loop.context = node.handle.pointer, node.context.handle.pointer
        loop.publisher, loop.clock = publisher.handle.pointer, node.get_clock().handle.pointer
        for j, (joint, motor) in enumerate(zip(joints, names, strict=True)):
            loop.joint_names[j].value, loop.motor_names[j].value = joint.encode(), motor.encode()
        loop.period_ns = int(round(1e9 / rate))
        loop.stale_ns = int(round(stale_periods * 1e9 / rate))
        loop.state_depth, loop.clock_depth = state_depth, clock_depth
        loop.use_sim_time = int(bool(node.get_parameter("use_sim_time").value))
        if lib.bb_controller_loop_init(ctypes.byref(loop)) != 0:
            raise CompiledLoopError(f"the compiled controller loop: {loop.error.decode(errors='replace')}")
        self._thread: threading.Thread | None = None
        self.result: int | None = None

    def start(self, controller) -> None:
        """Starts the loop's thread on ``controller``'s plan and params (kept while it runs); on sim
        time rclpy's /clock subscription is taken down first (the loop feeds the node's clock), and
        put back by :meth:`stop`."""
        lp = self.loop
        self.controller = controller        # the loop points into controller.plan and .params
        lp.law = kernel.command_c.address
        lp.time, lp.position, lp.velocity, lp.torque = (a.ctypes.data_as(_D) for a in controller.plan)
        lp.samples = controller.plan[0].size
        lp.params = controller.params.ctypes.data_as(_D)
        lp.t_start = lp.last_commanded = -1
        lp.stop = lp.fault = 0
        lp.commands = lp.safe_commands = lp.overruns = lp.malformed = 0
        self.take_stats()
        self.result = None
        if lp.use_sim_time:
            rclpy_compat.clock_subscription(self.node, False)
        self._lib.bb_controller_loop_drain(ctypes.byref(lp))   # what came while inactive: not commanded
        self._thread = threading.Thread(target=self._run, name="compiled-controller-loop", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.result = self._lib.bb_controller_loop_run(ctypes.byref(self.loop))
        if self.result != 0 and self.loop.use_sim_time:
            rclpy_compat.clock_subscription(self.node, True)    # the node's clock (and diagnostics) go on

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

    def close(self) -> None:
        """Takes the loop's subscriptions down (after :meth:`stop`); the loop cannot start again."""
        if self._thread is not None:
            self.stop()
        self._lib.bb_controller_loop_fini(ctypes.byref(self.loop))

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
