"""``make test-bits``: every Python process started with this folder on PYTHONPATH imports it at
start-up; numpy's float64 transcendental ufuncs then return results moved ``BIOBIPED_ULPS`` units
in the last place (default 1) towards +inf.

Machines of this kind differ in CPU: numpy picks its SIMD loops at run time (its AVX-512 loops for
sin, exp, log, ... differ from the AVX2 ones in the last bits), so a chaotic computation may take
another path on another machine. Running the suite with the last bits moved on purpose shows
whether any test depends on them. MuJoCo's compiled code is not touched (its wheel does not
dispatch on the CPU).
"""

import os

import numpy as np

ULPS = int(os.environ.get("BIOBIPED_ULPS", "1"))
NAMES = ("sin", "cos", "tan", "arctan", "arctan2", "tanh", "exp", "expm1", "log", "log1p", "power")


def _moved(values):
    for _ in range(ULPS):
        values = np.nextafter(values, np.inf)
    return values


def _wrap(ufunc):
    def moved(*args, **kwargs):
        result = ufunc(*args, **kwargs)
        out = kwargs.get("out")
        if out is not None:
            target = out[0] if isinstance(out, tuple) else out
            if isinstance(target, np.ndarray) and target.dtype == np.float64:
                np.copyto(target, _moved(target))
            return result
        if isinstance(result, (np.ndarray, np.float64)) and result.dtype == np.float64:
            return _moved(result)
        return result

    moved.__name__ = moved.__qualname__ = ufunc.__name__
    moved.__doc__ = ufunc.__doc__
    for attribute in ("outer", "reduce", "accumulate", "at", "nin", "nout", "types", "identity"):
        setattr(moved, attribute, getattr(ufunc, attribute))
    moved.unmoved = ufunc
    return moved


if ULPS:
    for _name in NAMES:
        setattr(np, _name, _wrap(getattr(np, _name)))
