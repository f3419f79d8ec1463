"""The plain-RK4 accelerator (heavyhaul.integrate.codegen): compile once, the core's results."""

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import kernels as K


def test_parameter_changes_do_not_recompile(quiet):
    for omega in np.linspace(4, 6, 5):
        for Ft in (4e5, 5e5):
            for integrator in ("rk4_event", "rk4"):  # the core, and the accelerator
                hh.simulate(hh.preset("paper", omega=omega, Ft=Ft, mu=0.1), t_end=0.05,
                            integrator=integrator)
    hh.simulate(hh.preset("paper", branch_switch="sharp", drive="both"), t_end=0.05)
    hh.simulate("twocar", t_end=0.05, integrator="rk4")
    assert len(K.integrate.signatures) == 1
    from heavyhaul.integrate.codegen import plain_kernel
    from heavyhaul.models.chain import build_chain
    assert len(plain_kernel(build_chain(hh.preset("paper", omega=4.2)).pack()).signatures) == 1


@pytest.mark.parametrize("name,kw", [
    ("paper", {}),
    pytest.param("paper", dict(drive="both", no_adhesion=True), marks=pytest.mark.slow),  # 41 s
    ("paper", dict(friction="coulomb", branch_switch="sharp")),
    ("twocar", {})])
def test_generated_kernel_matches_generic(name, kw, quiet):
    import heavyhaul.simulation as S
    from heavyhaul.models.chain import build_chain
    P = hh.preset(name, **kw)
    pk = build_chain(P).pack()
    y0 = np.array(P.preset.x0)
    res = []
    for fast in (True, False):
        out = np.empty((21, y0.size))
        ylast = np.empty(y0.size)
        stat = np.zeros(5, dtype=np.int64)
        S._run_chunks(y0, 2e-5, 0, 21, 500, 0, K.RK4, 1.0, pk, out, ylast, stat, None, fast=fast)
        res.append(out)
    # 0.2 s, with impacts: only fused multiply-add rounding separates them
    np.testing.assert_allclose(res[0], res[1], rtol=0, atol=1e-9)
