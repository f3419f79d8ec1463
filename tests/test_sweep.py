"""heavyhaul.sweep: where the points run (threads, continuation), resume, the two-parameter
stack."""

import numba
import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.orbit import orbit_diagram
from heavyhaul.sweep import orbit_stack

from test_model import forced


KW = dict(transient=20, record=40, steps_per_period=200, u_bound=1e3)


def test_a_stack_is_one_orbit_diagram_per_value_of_the_second_parameter():
    ds, parts = orbit_stack(forced(), "omega", [5.0, 7.0], "k.k", [200.0, 400.0], **KW)
    assert ds.sizes["k.k"] == 2 and ds.sizes["omega"] == 2 and len(parts) == 2
    assert ds.attrs["complete"] == 1
    np.testing.assert_array_equal(ds["k.k"].values, [200.0, 400.0])
    assert set(ds["label"].values.ravel()) == {"1P"}
    # each slice is the diagram of the model with that value, computed alone
    alone = hh.orbit_diagram(forced().with_value("k.k", 400.0), "omega", [5.0, 7.0], **KW)
    np.testing.assert_array_equal(ds["strobe"].sel({"k.k": 400.0}).values, alone["strobe"].values)


def test_an_interrupted_stack_keeps_the_diagrams_done():
    calls = []

    def progress_for(v2):
        def prog(done, total):
            calls.append(v2)
            if v2 == 400.0:
                raise KeyboardInterrupt
        return prog

    ds, parts = orbit_stack(forced(), "omega", [5.0, 7.0], "k.k", [200.0, 400.0, 600.0],
                            progress_for=progress_for, **KW)
    assert len(parts) == 2 and ds.attrs["complete"] == 0  # 600 never started
    assert parts[0].attrs["complete"] == 1 and parts[1].attrs["complete"] == 0
    assert 600.0 not in calls


def test_a_stack_refuses_resume_and_an_unknown_second_parameter():
    with pytest.raises(hh.ParameterError, match="one swept parameter"):
        orbit_stack(forced(), "omega", [5.0], "k.k", [1.0], resume=None, **KW)
    with pytest.raises(hh.ParameterError, match="element.field"):
        orbit_stack(forced(), "omega", [5.0], "stiffness", [1.0], **KW)


def test_parallel_sweep_equals_serial():
    vals = np.linspace(4.5, 5.5, 4)
    kw = dict(transient=3, record=4, steps_per_period=40000)
    par = orbit_diagram("paper", "omega", vals, **kw)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        ser = orbit_diagram("paper", "omega", vals, **kw)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(par["strobe"].values, ser["strobe"].values)
    np.testing.assert_array_equal(par["lyapunov"].values, ser["lyapunov"].values)


def test_a_resumed_continuation_takes_the_saved_gear_state(quiet, tmp_path):
    from heavyhaul.results import load, save
    P = hh.preset("paper").replace(gear_model="envelope", **{"buffer.travel": 1.0})
    kw = dict(transient=0, record=3, lyapunov=False, steps_per_period=4000, seed="continue")
    vals = [5.0, 5.1]
    ref = orbit_diagram(P, "omega", vals, **kw)
    saved = []

    def killed_after_first(ds):
        saved.append(ds)
        raise KeyboardInterrupt

    orbit_diagram(P, "omega", vals, checkpoint=killed_after_first, **kw)
    part = load(save(saved[0], tmp_path / "part.nc"))
    assert list(part["status"].values) == ["ok", "not computed"]
    # mark the finished point: a resume that recomputed it would lose the mark
    part["strobe"].values[0, 0, 0] += 1e-3
    done = orbit_diagram(P, "omega", vals, resume=part, **kw)
    assert done["strobe"].values[0, 0, 0] == ref["strobe"].values[0, 0, 0] + 1e-3
    # the second point starts from the first one's final state and gear force state
    np.testing.assert_array_equal(done["strobe"].values[1], ref["strobe"].values[1])
    old = part.drop_vars("element_state_end")  # a file from before the states were saved
    with pytest.warns(hh.ModelWarning, match="no element_state_end"):
        orbit_diagram(P, "omega", vals, resume=old, **kw)
    assert "element_state_end" not in orbit_diagram("paper", "omega", [5.0], transient=0,
                                                    record=2, lyapunov=False)
