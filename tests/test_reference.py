"""The DOP853 reference with events (heavyhaul.integrate.reference)."""

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate.reference import reference


def test_reference_refuses_sliding():
    with pytest.raises(RuntimeError, match="sticks"):
        reference(hh.preset("paper", branch_switch="sharp"), np.array([0.0, 0.5]))
