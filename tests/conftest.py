import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import codegen

# The longest files first (seconds of a fresh 2-core run, most of it compiling or the
# quick report), so that make test's workers (pytest-xdist --dist loadfile with
# --no-loadscope-reorder: whole files, in this order) start them at once and the short
# files fill in beside them. xdist's own order, the most tests first, started the quick
# report's file among the last, and one worker ran it alone at the end.
LONGEST_FIRST = ("test_report.py", "test_cli.py", "test_periodic.py", "test_lanes.py",
                 "test_examples.py", "test_dp5.py", "test_sections.py", "test_fit.py",
                 "test_element_protocol.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))  # stable


PATHS = ["generic", "generated"]  # the core (kernels.py/sections.py), and codegen's plain RK4


def generated_only_for_rk4(method, path):
    if path == "generated" and method != "rk4":
        pytest.skip("the generated accelerator is plain RK4 only; rk4_event runs in the core")


def run_chain(chain, y0, dt, n_steps, method="rk4", path="generic"):
    """Final state of ``chain`` after ``n_steps`` steps (no saving in between)."""
    generated_only_for_rk4(method, path)
    pk = chain.pack()
    out = np.empty((1, 2 * chain.n + pk.n_state))
    ylast = np.empty(2 * chain.n)
    stat = np.zeros(5, dtype=np.int64)
    y0 = np.asarray(y0, float)
    kern = K.integrate if path == "generic" else codegen.plain_kernel(pk)
    kern(y0, pk.state0(), K.plan(0, dt, 0, 1, 1, n_steps, K.METHODS[method], 1e3), pk.kernel(),
         out, ylast, stat)
    assert stat[K.S_STATUS] == K.OK
    assert stat[K.S_STEP] == n_steps
    return ylast


@pytest.fixture
def quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hh.CoarseStepWarning)
        warnings.simplefilter("ignore", hh.ModelWarning)
        yield


def drop_last_row(ds, path):
    """Rewrite ``path`` as a partial grid: ``ds`` with its last row not done."""
    part = ds.copy(deep=True)
    part["row_done"].values[-1] = False
    part.attrs["complete"] = 0
    path.unlink()
    hh.save(part, path)
