"""MuJoCo's C functions for compiled (numba) code, bound once by symbol name: the simulator's
physics step (:mod:`biobiped_sim.kernel`) and the planner's prescribed Step 1
(:mod:`biobiped_planning.prescribed`) call MuJoCo through these, on the addresses of a plant's
``MjModel``/``MjData`` and their buffers (:meth:`biobiped_sim.plant.Plant.binding`).

The library is the one the ``mujoco`` module loaded, made visible to numba's linker, so that the
compiled functions can be cached. Addresses are passed as 64-bit integers (x86-64 / aarch64 ABI).
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding
import mujoco
import numba

LIBRARY = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
if not LIBRARY:
    raise ImportError(f"no libmujoco.so* beside {mujoco.__file__}: the compiled plant step needs MuJoCo's C library")
llvmlite.binding.load_library_permanently(LIBRARY[0])

POINTER = numba.types.uint64
# mj_step1(m, d), mj_step2(m, d)
mj_step1 = numba.types.ExternalFunction("mj_step1", numba.types.void(POINTER, POINTER))
mj_step2 = numba.types.ExternalFunction("mj_step2", numba.types.void(POINTER, POINTER))
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target[nv])
mj_apply_ft = numba.types.ExternalFunction(
    "mj_applyFT", numba.types.void(POINTER, POINTER, POINTER, POINTER, POINTER, numba.types.int32, POINTER))
# mj_mulM(m, d, res[nv], vec[nv])
mj_mul_m = numba.types.ExternalFunction("mj_mulM", numba.types.void(POINTER, POINTER, POINTER, POINTER))
# mj_jacSite(m, d, jacp[3 nv], jacr[3 nv] or NULL, site)
mj_jac_site = numba.types.ExternalFunction(
    "mj_jacSite", numba.types.void(POINTER, POINTER, POINTER, POINTER, numba.types.int32))
