import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import codegen

PATHS = ["generic", "generated"]  # the kernels of kernels.py/sections.py, and codegen's


def run_chain(chain, y0, dt, n_steps, method="rk4", path="generic"):
    """Final state of ``chain`` after ``n_steps`` steps (no saving in between)."""
    pk = chain.pack()
    out = np.empty((1, 2 * chain.n))
    ylast = np.empty(2 * chain.n)
    stat = np.zeros(5, dtype=np.int64)
    y0 = np.asarray(y0, float)
    if path == "generic":
        K.integrate(y0, 0, dt, 0, 1, 1, n_steps, K.METHODS[method], 1e3, *pk.args(), out, ylast,
                    stat)
    elif method == "rk4":
        codegen.plain_kernel(pk)(y0, 0, dt, 0, 1, 1, n_steps, 1e3, pk.minv, pk.p, out, ylast, stat)
    else:
        codegen.event_kernel(pk)(y0, 0, dt, 0, 1, 1, n_steps, 1e3, *pk.args(), out, ylast, stat)
    assert stat[K.S_STATUS] == K.OK
    assert stat[K.S_STEP] == n_steps
    return ylast


@pytest.fixture
def quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hh.CoarseStepWarning)
        warnings.simplefilter("ignore", hh.ModelWarning)
        yield
