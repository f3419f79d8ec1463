"""The core's steps (heavyhaul.integrate.kernels): orders of RK4 and the event step, across
switches, against exact solutions and the reference; the chatter count."""

import warnings

import numpy as np
import pytest
from scipy.linalg import expm

import heavyhaul as hh
from heavyhaul.integrate.reference import reference
from heavyhaul.models import elements as el
from heavyhaul.models.chain import Chain, Element

from conftest import PATHS, run_chain


Y0 = np.array([0.01, -0.02, 0.3, 0.1])


LINEAR = Chain(
    (415.0, 300.0),
    ("a", "b"),
    (Element("s0", el.SPRING, 0, -1, (2e6, 150.0, 0.0)),
     Element("s1", el.SPRING, 0, 1, (5e6, 80.0, 0.0)),
     Element("s2", el.SPRING, 1, -1, (1e6, 40.0, 0.0))),
)


def exact_linear(t):
    m = np.array(LINEAR.masses)
    Kmat = np.array([[2e6 + 5e6, -5e6], [-5e6, 5e6 + 1e6]])
    C = np.array([[150.0 + 80.0, -80.0], [-80.0, 80.0 + 40.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Kmat / m[:, None], -C / m[:, None]]])
    return expm(A * t) @ Y0


def slope(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_rk4_order_on_linear_chain(method, path):
    T = 0.05
    ns = [100, 200, 400, 800]
    errs = [np.abs(run_chain(LINEAR, Y0, T / n, n, method, path) - exact_linear(T)).max()
            for n in ns]
    assert 3.7 <= slope([T / n for n in ns], errs) <= 4.3
    assert errs[-1] < 1e-8


def _errors(P, method, hs, T, ref):
    errs = []
    for h in hs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = hh.simulate(P, t_end=T, dt=h, integrator=method, save_every=10**9)
        errs.append(np.abs(ds.attrs["x_end"] - ref).max())
    return np.array(errs)


def test_orders_across_switches_against_reference():
    # v_eps = 0.1 keeps the blend out of the way so that the switches decide the order.
    P = hh.preset("paper", omega=5.0, v_eps=0.1)
    T = 0.1  # holds impacts, the slack crossings and gear velocity reversals
    ref = reference(P, np.array([0.0, T]))[-1]
    hs = np.array([1e-5, 5e-6, 2.5e-6, 1.25e-6])
    plain = _errors(P, "rk4", hs, T, ref)
    event = _errors(P, "rk4_event", hs, T, ref)
    # README: "order about 1" and "about 3.7" (measured 0.91 and 3.73)
    assert 3.5 < slope(hs, event) < 4.3
    assert slope(hs, plain) < 2.0
    assert event[-1] < plain[-1] / 100


def test_event_integrator_reports_chatter_on_sharp_switch(quiet):
    ds = hh.simulate(hh.preset("paper", branch_switch="sharp"), t_end=0.5, dt=2e-5)
    assert ds.attrs["n_chatter_steps"] > 0
    assert "Filippov" in ds.attrs["notes"]
