"""Basins of attraction: the two wells of the double-well Duffing oscillator, resumable;
over the forcing's phase at the start against scipy's integration from that time."""

import math

import numpy as np
import pytest

import heavyhaul as hh
from conftest import drop_last_row
from heavyhaul.analysis.basins import basins


def duffing(gamma=0.2):
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=gamma, omega=1.2, phi=math.pi / 2))],
        x0=[1.0, 0.0])


KW = dict(x_range=(-2.0, 2.0), y_range=(-2.0, 2.0), n=(9, 6), transient=80, record=32,
          steps_per_period=200, u_bound=10.0)


@pytest.fixture(scope="module")
def wells():
    return basins(duffing(), "q_0", "qdot_0", **KW)


def test_the_double_well_has_two_1p_attractors_one_in_each_well(wells):
    assert list(wells["attractor_label"].values) == ["1P", "1P"]
    x = wells["attractor_strobe"].values[:, 0]
    assert sorted(np.sign(x)) == [-1.0, 1.0]  # one orbit in each well
    assert wells["attractor_fraction"].values.sum() == pytest.approx(1.0)
    assert 0.3 < wells["attractor_fraction"].values.min()  # both basins large, intertwined
    # a start deep in a well at rest stays in that well
    j, i = np.argmin(np.abs(wells["y"].values)), np.argmin(np.abs(wells["x"].values - 1.0))
    assert x[wells["attractor"].values[j, i]] > 0
    # each attractor is the 1P orbit shooting finds from its strobe point
    for k in range(2):
        po = hh.periodic_orbit(duffing(), guess=wells["attractor_strobe"].values[k],
                               steps_per_period=200, u_bound=10.0)
        assert np.abs(po["strobe"].values[0] - wells["attractor_strobe"].values[k]).max() < 1e-5
        assert po.attrs["stability"] == "stable"


def test_an_interrupted_grid_resumes_to_the_same_basins(wells):
    saved = []

    def stop_after_four_rows(ds):
        saved.append(ds)
        if int(ds["row_done"].sum()) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        basins(duffing(), "q_0", "qdot_0", checkpoint=stop_after_four_rows, **KW)
    partial = saved[-1]
    assert partial.attrs["complete"] == 0 and (partial["attractor"].values[4:] == -1).all()
    rows = []
    full = basins(duffing(), "q_0", "qdot_0", resume=partial,
                  progress=lambda done, total: rows.append(done), **KW)
    assert len(rows) == 6 - 4  # only the rows not done
    assert np.array_equal(full["attractor"].values, wells["attractor"].values)


def test_basins_over_the_start_phase_match_an_integration_started_at_that_time():
    """A start (q, 0) at phase s is the state at t = s / omega: the well it ends in,
    from scipy's DOP853 from that time, against the grid's attractor (measured: 28 of 28;
    the phase-0 row repeated agrees at 24). Every start is strobed at the same forcing
    phase, so the two orbits are two attractors, not one per row."""
    from scipy.integrate import solve_ivp

    b = basins(duffing(), "q_0", "phase", x_range=(-1.5, 1.5), y_range=(0.0, 1.5 * math.pi),
               n=(7, 4), transient=80, record=32, steps_per_period=200, u_bound=10.0)
    assert list(b["attractor_label"].values) == ["1P", "1P"]
    assert b.attrs["y_coordinate"] == "phase"
    assert np.allclose(b["y"].values, np.arange(4) * 50 * 2 * math.pi / 200)  # step grid
    well = np.sign(b["attractor_strobe"].values[:, 0])[b["attractor"].values]
    T, q0 = 2 * math.pi / 1.2, b["x"].values

    def f(t, z):  # the row's seven starts at once
        q, v = z[:7], z[7:]
        return np.concatenate([v, -0.3 * v + q - q ** 3 + 0.2 * math.sin(1.2 * t + math.pi / 2)])

    ref = np.zeros_like(well)
    for j, s in enumerate(b["y"].values):
        t0 = s / 1.2
        r = solve_ivp(f, (t0, t0 + 80 * T), np.r_[q0, np.zeros(7)], method="DOP853",
                      rtol=1e-9, atol=1e-12, t_eval=np.linspace(t0 + 60 * T, t0 + 80 * T, 2000))
        ref[j] = np.sign(r.y[:7].mean(axis=1))  # the well: the sign of the mean q
    assert np.array_equal(well, ref)
    assert len({tuple(r) for r in well}) > 1  # the phase matters on this grid


def test_a_start_phase_advances_every_harmonic_elements_phase():
    from heavyhaul.analysis.basins import at_phase
    from heavyhaul.models import elements as el

    for m in (hh.Model.from_params(hh.preset("paper", phi=0.3, drive="both")), duffing()):
        before = [e.params[2] for e in m.chain.elements if e.kind == el.HARMONIC]
        after = [e.params[2] for e in at_phase(m, 1.25).chain.elements if e.kind == el.HARMONIC]
        assert before and np.allclose(np.subtract(after, before), 1.25)


def test_bad_coordinates_are_named():
    with pytest.raises(hh.ParameterError) as e:
        basins(duffing(), "q_3", "qdot_0", **KW)
    assert e.value.name == "x"
    with pytest.raises(hh.ParameterError, match="the phase goes up") as e:
        basins(duffing(), "phase", "qdot_0", **KW)
    assert e.value.name == "x"


def test_basins_cli_writes_the_grid_and_resumes_a_partial_file(tmp_path):
    import subprocess
    import sys

    args = [sys.executable, "-m", "heavyhaul", "basins", "--set", "branch_switch=smooth",
            "--set", "v_eps=0.05", "--x-range=-0.02:0.02", "--y-range=-0.2:0.2", "--n", "2,3",
            "--transient", "20", "--record", "8", "--plot"]
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ds = hh.load(tmp_path / "basins.nc")
    assert ds.sizes["x"] == 2 and ds.sizes["y"] == 3 and ds.attrs["complete"] == 1
    assert "attractor 0: 1P, 100.0 % of the starts" in r.stdout
    assert (tmp_path / "basins.png").stat().st_size > 10_000
    # a partial file (its last row not done) is resumed, not recomputed from scratch
    drop_last_row(ds, tmp_path / "basins.nc")
    r2 = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True)
    assert r2.returncode == 0 and "resuming" in r2.stderr and "2 of 3 rows done" in r2.stderr
    # the same grid on local Dask worker processes
    pytest.importorskip("distributed")
    r3 = subprocess.run(args + ["--dask", "local", "--out", "dask.nc"], cwd=tmp_path,
                        capture_output=True, text=True)
    assert r3.returncode == 0, r3.stderr
    dk = hh.load(tmp_path / "dask.nc")
    np.testing.assert_array_equal(dk["strobe"].values, ds["strobe"].values)


def test_basins_cli_over_the_start_phase(tmp_path):
    import subprocess
    import sys

    args = [sys.executable, "-m", "heavyhaul", "basins", "--set", "branch_switch=smooth",
            "--set", "v_eps=0.05", "--y", "phase", "--x-range=-0.02:0.02",
            "--y-range=0:3.14", "--n", "2,2", "--transient", "20", "--record", "8", "--plot"]
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "2 x 2 starts over q_0 x phase" in r.stdout
    ds = hh.load(tmp_path / "basins.nc")
    assert ds.attrs["y_coordinate"] == "phase" and ds["y"].values[-1] == pytest.approx(3.14, abs=1e-3)
    assert (tmp_path / "basins.png").stat().st_size > 10_000
    r = subprocess.run(args[:-1] + ["--x", "phase", "--y", "q_0", "--out", "bad.nc"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and "the phase goes up" in r.stderr and "Traceback" not in r.stderr
