"""The compiled law's C entry point (biobiped_control.kernel.command_c), called through its address
as a loop written in C would, gives the Python Controller's commands over random plans and states,
in every mode and output, with the guards."""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest

from biobiped_control import kernel
from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_model.trajectory import MotorTrajectory

D = ctypes.POINTER(ctypes.c_double)
COMMAND_C = ctypes.CFUNCTYPE(ctypes.c_int32, D, ctypes.c_int64, D, D, D, ctypes.c_double, D, D, ctypes.c_int64,
                             D)(kernel.command_c.address)


def pointer(a: np.ndarray):
    assert a.flags.c_contiguous and a.dtype == np.float64
    return a.ctypes.data_as(D)


def random_plan(rng, n: int) -> MotorTrajectory:
    time = np.cumsum(rng.uniform(5e-4, 2e-3, n))
    time -= time[0]
    walk = np.cumsum(rng.normal(0.0, 0.02, (n, 6)), axis=0)
    z = np.zeros((n, 6))
    return MotorTrajectory("model_based", time, walk, rng.normal(0.0, 2.0, (n, 6)), z, rng.normal(0.0, 5.0, (n, 6)),
                           z, z, z, z)


def call_c(controller: Controller, t: float, q, q_dot, theta, theta_dot) -> tuple[int, np.ndarray]:
    time, position, velocity, torque = controller.plan
    state = np.ascontiguousarray(np.concatenate([q, q_dot, theta, theta_dot]))
    out = np.full((kernel.ROWS, 6), np.nan)
    status = COMMAND_C(pointer(time), time.size, pointer(position), pointer(velocity), pointer(torque), t,
                       pointer(state), pointer(controller.params), 6, pointer(out))
    return status, out


@pytest.mark.parametrize("mode", ["feedforward_pd", "pd", "feedforward"])
@pytest.mark.parametrize("output", ["impedance", "voltage"])
def test_the_c_entry_point_gives_the_python_controllers_commands(config, mode, output):
    rng = np.random.default_rng(7)
    limits = dataclasses.replace(ControllerConfig().limits, voltage=18.0, current=9.0)   # binding often
    cfg = ControllerConfig(mode=mode, output=output, pd_gain_scale=1.7, limits=limits)
    if output == "voltage" and mode != "feedforward":
        cfg = dataclasses.replace(cfg, rate=100000.0)        # the paper's hip gains need it in VOLTAGE mode
    bound = 0
    for _ in range(20):
        plan = random_plan(rng, int(rng.integers(2, 400)))
        controller = Controller(cfg, config, plan)
        start = int(rng.integers(0, 10**12))
        for k in range(25):
            # stamps before, inside and past the plan (the first one starts it)
            ns = start + (0 if k == 0 else int(rng.uniform(-0.1, 1.2) * plan.time[-1] * 1e9))
            q = rng.uniform(controller.q_low, controller.q_high)
            q_dot, theta, theta_dot = rng.normal(0, 3, 6), q + rng.normal(0, 0.2, 6), rng.normal(0, 5, 6)
            command, fault = controller.command(ns, q, q_dot, theta, theta_dot)
            assert fault == ""
            status, out = call_c(controller, (ns - controller.t_start) * 1e-9, q, q_dot, theta, theta_dot)
            assert status == kernel.OK
            for row, name in enumerate(("mode", "voltage", "position", "velocity", "kp", "kd", "feedforward_voltage")):
                np.testing.assert_allclose(out[row], getattr(command, name), rtol=1e-12, atol=1e-12, err_msg=name)
            if output == "voltage":
                bound += int(np.sum(np.isclose(np.abs(out[kernel.OUT_VOLTAGE]), 18.0)))
    if output == "voltage" and mode != "feedforward":
        assert bound > 0, "the voltage limit must bind in some of these cases"


def test_the_c_entry_point_guards_as_the_controller_does(config):
    plan = random_plan(np.random.default_rng(3), 50)
    controller = Controller(ControllerConfig(), config, plan)
    q = np.zeros(6)
    for bad, expected in ((np.array([0.0, np.nan, 0, 0, 0, 0]), kernel.NOT_FINITE),
                          (np.array([0.0, 0, np.radians(60.0), 0, 0, 0]), kernel.OUTSIDE + 2),
                          (np.array([np.radians(-45.0), 0, 0, 0, 0, 0]), kernel.OUTSIDE)):
        state = (bad, q, q, q) if expected != kernel.NOT_FINITE else (q, q, q, bad)
        command, fault = controller.command(10**9, *state)
        status, out = call_c(controller, 0.0, *state)
        assert status == expected and fault == controller.fault(status, state[0])
        assert fault != ""
        assert controller.t_start is None, "a refused state must not start the trajectory"
        np.testing.assert_array_equal(out[kernel.OUT_MODE], command.mode)
        np.testing.assert_array_equal(out[1:], 0.0)
        np.testing.assert_array_equal(command.voltage, 0.0)


def test_the_compiled_loops_library_is_refused_when_its_layout_is_not_the_kernels(monkeypatch):
    """The C loop takes the law's out rows by index (controller_loop.c): the library's layout is
    checked against the kernel's when it loads, and a mismatch is refused with what to do."""
    from biobiped_control import compiled_loop  # the ROS side, only here

    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    assert compiled_loop.library() is not None
    swapped = list(compiled_loop.LAYOUT)
    swapped[2], swapped[3] = swapped[3], swapped[2]        # OUT_MODE and OUT_VOLTAGE swapped
    monkeypatch.setattr(compiled_loop, "LAYOUT", tuple(swapped))
    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    with pytest.raises(compiled_loop.CompiledLoopError, match="layout"):
        compiled_loop.library()
