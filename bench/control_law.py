"""Cost of one control period's law: the compiled C entry point a loop in C would call
(biobiped_control.kernel.command_c, through its address) next to the Python Controller.command the
nodes call today (the same compiled law behind numba's dispatcher and the command's arrays).

    scripts/run.sh python bench/control_law.py [--calls N] [--repeats R]

A third figure is the law called from a compiled loop (numba), with no Python between periods:
what a loop written in C pays for it. The plan is the study's excitation (5 s at 1 kHz), the state a fixed pose, the stamps one control
period apart. Each figure is the best of R repeats of N calls, all measured in this run; the ratio
is what the law costs a compiled loop against the Python one (the issue's budget for the whole
controller period is 0.15 ms).
"""

from __future__ import annotations

import argparse
import ctypes
import time

import numba
import numpy as np

from biobiped_control import kernel
from biobiped_control.config import ControllerConfig
from biobiped_control.controller import Controller
from biobiped_model.config import load_plant_config
from biobiped_planning.excitation import excitation

D = ctypes.POINTER(ctypes.c_double)


@numba.njit
def compiled_loop(time_, position, velocity, torque, state, params, out, calls):
    """``calls`` periods of the law with no Python between them (what a loop in C pays for it)."""
    total = 0
    for k in range(calls):
        total += kernel.command_into(time_, position, velocity, torque, k * 1e-3 % 5.0, state, params, out)
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = load_plant_config()
    controller = Controller(ControllerConfig(), config, excitation(config, 2.0, 10, 0.0))
    q = theta = np.zeros(6)
    controller.command(0, q, q, theta, theta)
    # a C loop's view: raw pointers, no Python objects per call (ctypes' own call overhead included)
    entry = ctypes.CFUNCTYPE(ctypes.c_int32, D, ctypes.c_int64, D, D, D, ctypes.c_double, D, D, ctypes.c_int64,
                             D)(kernel.command_c.address)
    time_, position, velocity, torque = (a.ctypes.data_as(D) for a in controller.plan)
    state, out = np.zeros(24), np.zeros((kernel.ROWS, 6))
    sp, pp, op, n = state.ctypes.data_as(D), controller.params.ctypes.data_as(D), out.ctypes.data_as(D), controller.plan[0].size
    best = {"python": float("inf"), "c": float("inf"), "loop": float("inf")}
    compiled_loop(*controller.plan, state, controller.params, out, 1)
    for _ in range(args.repeats):
        start = time.perf_counter()
        for k in range(args.calls):
            controller.command(k * 1_000_000, q, q, theta, theta)
        best["python"] = min(best["python"], (time.perf_counter() - start) / args.calls)
        start = time.perf_counter()
        for k in range(args.calls):
            entry(time_, n, position, velocity, torque, k * 1e-3 % 5.0, sp, pp, 6, op)
        best["c"] = min(best["c"], (time.perf_counter() - start) / args.calls)
        start = time.perf_counter()
        compiled_loop(*controller.plan, state, controller.params, out, args.calls)
        best["loop"] = min(best["loop"], (time.perf_counter() - start) / args.calls)
    print(f"control law per period: Python Controller.command {best['python'] * 1e6:.2f} us, "
          f"C entry point (through ctypes) {best['c'] * 1e6:.2f} us (ratio {best['c'] / best['python']:.3f}), "
          f"in a compiled loop {best['loop'] * 1e6:.3f} us (ratio {best['loop'] / best['python']:.4f})")


if __name__ == "__main__":
    main()
