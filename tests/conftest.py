import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import kernels as K


def run_chain(chain, y0, dt, n_steps, method="rk4"):
    """Final state of ``chain`` after ``n_steps`` steps (no saving in between)."""
    pk = chain.pack()
    out = np.empty((1, 2 * chain.n))
    ylast = np.empty(2 * chain.n)
    stat = np.zeros(5, dtype=np.int64)
    K.integrate(np.asarray(y0, float), 0, dt, 0, 1, 1, n_steps, K.METHODS[method], 1e3,
                *pk.args(), out, ylast, stat)
    assert stat[K.S_STATUS] == K.OK
    return ylast


@pytest.fixture
def quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hh.CoarseStepWarning)
        warnings.simplefilter("ignore", hh.ModelWarning)
        yield
