"""heavyhaul.sweep: the two-parameter stack, and where the points run."""

import numpy as np
import pytest

import heavyhaul as hh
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
