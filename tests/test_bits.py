"""scripts/bits (``make test-bits``): numpy's transcendental ufuncs moved in the last bits, as
another CPU's SIMD loops may give them."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

BITS = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "bits"

PROBE = """
import json, math
import numpy as np
x = np.array([0.5, 1.5, -2.0])
unmoved = {name: getattr(getattr(np, name), "unmoved", getattr(np, name)) for name in ("sin", "exp")}
out = np.empty(3)
np.exp(x, out=out)
print(json.dumps({
    "sin": float(np.sin(0.5)), "sin_exact": math.sin(0.5),
    "exp_array": np.exp(x).tolist(), "exp_unmoved": unmoved["exp"](x).tolist(), "exp_out": out.tolist(),
    "float32": float(np.sin(np.float32(0.5))), "float32_unmoved": float(unmoved["sin"](np.float32(0.5))),
    "add": float(np.add(0.1, 0.2)), "name": np.sin.__name__, "outer": np.sin.outer == unmoved["sin"].outer,
}))
"""


def probe(ulps: str) -> dict:
    env = dict(os.environ, BIOBIPED_ULPS=ulps, PYTHONPATH=os.pathsep.join([str(BITS), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.process
def test_the_last_bits_move_by_the_asked_units_and_nothing_else_changes():
    import numpy as np

    two = probe("2")
    assert two["sin"] == np.nextafter(np.nextafter(two["sin_exact"], np.inf), np.inf)      # libm's sin(0.5), 2 ULP up
    moved = np.nextafter(np.nextafter(np.array(two["exp_unmoved"]), np.inf), np.inf)
    assert two["exp_array"] == moved.tolist() and two["exp_out"] == moved.tolist()         # returned and out= alike
    assert two["float32"] == two["float32_unmoved"]                                          # float64 only
    assert two["add"] == 0.1 + 0.2 and two["name"] == "sin" and two["outer"]
    none = probe("0")
    assert none["sin"] == none["sin_exact"] and none["exp_array"] == none["exp_unmoved"]
