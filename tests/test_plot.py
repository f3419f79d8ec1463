"""Figures (heavyhaul.plot): each returns its Figure, and writes a PNG only when given a path."""

import numpy as np
import pytest
from matplotlib.figure import Figure

import heavyhaul as hh
from heavyhaul import plot as PL
from heavyhaul.analysis.impact import impact_test


@pytest.fixture(scope="module")
def results():
    run = hh.simulate("paper", t_end=0.4)
    od = hh.orbit_diagram("paper", "omega", [5.0, 5.5], transient=2, record=4, lyapunov=False)
    imp = impact_test("paper", v0=(5,), check_step=False)
    return run, od, imp


def _drawings(results):
    run, od, imp = results
    return {"time_history": lambda p: PL.time_history(run, p),
            "phase_planes": lambda p: PL.phase_planes(run, p),
            "orbit": lambda p: PL.orbit(od, p),
            "poincare": lambda p: PL.poincare(od, p, section="strobe"),
            "orbit_stack": lambda p: PL.orbit_stack(
                [od.assign_attrs(stack_Ft=f) for f in (4e5, 5e5)], p, param2="Ft"),
            "impact_loops": lambda p: PL.impact_loops(imp, p)}


@pytest.mark.parametrize("name", ["time_history", "phase_planes", "orbit", "poincare",
                                  "orbit_stack", "impact_loops"])
def test_a_figure_is_returned_and_written_only_with_a_path(results, name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    draw = _drawings(results)[name]
    results[1].attrs.setdefault("stack_Ft", 5e5)  # as sweep.orbit_stack marks its diagrams
    fig = draw(None)
    assert isinstance(fig, Figure) and fig.axes
    assert list(tmp_path.iterdir()) == []  # nothing written without a path
    fig = draw(tmp_path / f"{name}.png")
    assert isinstance(fig, Figure)
    assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.all([ax.has_data() for ax in fig.axes[:1]])


def test_an_orbit_diagram_of_few_points_is_legible(results):
    # one-pixel markers vanished at small n; the white "not computed" swatch was blank
    od = results[1].copy()
    status = od["label"].values.astype(object)
    status[1] = "not computed"
    od["label"] = ("omega", status)
    fig = PL.orbit(od)
    dots = fig.axes[0].lines[0]
    assert dots.get_markersize() >= 3
    legend = fig.axes[1].get_legend()
    patches = {t.get_text(): p for t, p in zip(legend.get_texts(), legend.get_patches())}
    assert "not computed" in patches
    assert patches["not computed"].get_edgecolor()[3] > 0 and patches["not computed"].get_linewidth() > 0


def _title(fig):
    return fig._suptitle.get_text()


def test_every_figure_and_table_names_the_model_that_ran(tmp_path):
    # impact-test --config fitted.toml was titled "gear printed (envelope)": the
    # fitted gear ran; --set values and the file's appeared in no title
    import subprocess
    import sys

    from heavyhaul.results import load
    cfg = tmp_path / "fitted.toml"
    cfg.write_text('preset = "paper"\n[params]\ngear_model = "envelope"\n'
                   '[params.buffer.loading]\nF1 = 4.1e4\nF0 = -4.1e4\n')
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "impact-test", "--config", str(cfg),
                        "--set", "Mv=9e4", "--v0", "5", "--out", "i.nc"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    said = "preset paper, gear from fitted.toml (envelope, 2 values), Mv = 9e+04 kg"
    assert said in " ".join(r.stdout.split())  # the table's title, folded by rich
    ds = load(tmp_path / "i.nc")
    assert ds.attrs["config"] == "fitted.toml" and said in _title(PL.impact_loops(ds))
    # a value given that equals its default is no change; a swept one is not a fixed one
    P = hh.preset("paper", Cc=2e4, omega=5.0, gear="mt2")
    assert P.describe() == "preset paper, gear mt2 (eq8_solid), omega = 5 rad/s"
    od = hh.orbit_diagram(P, "omega", [5.0, 5.2], transient=1, record=2, lyapunov=False)
    assert "orbit diagram over omega: preset paper, gear mt2 (eq8_solid)\n" in _title(PL.orbit(od))
    run = hh.simulate(hh.preset("paper", **{"buffer.loading.F4": 1.6e4}), t_end=0.2)
    assert _title(PL.time_history(run)).startswith(
        "preset paper, gear printed (eq8, 1 value changed)\n")


def test_a_long_run_shows_its_last_periods_and_any_window(tmp_path):
    # the default 55 s run crammed 50 periods into one panel; plot had no window and
    # refused CSV results
    import subprocess
    import sys

    T = 2 * np.pi / 5.654
    run = hh.simulate("paper", t_end=20 * T, save_every=40)
    lo, hi = PL.time_history(run).axes[2].get_xlim()
    assert hi == pytest.approx(20 * T, rel=1e-3) and hi - lo == pytest.approx(6 * T, rel=1e-3)
    lo, hi = PL.time_history(run, t_from=1.0, t_to=2.0).axes[2].get_xlim()
    assert (lo, hi) == (1.0, 2.0)
    short = hh.simulate("paper", t_end=5 * T, save_every=40)
    assert PL.time_history(short).axes[2].get_xlim() == (0.0, float(short["t"][-1]))
    with pytest.raises(hh.ParameterError, match="t_from must leave a window"):
        PL.time_history(run, t_from=50.0)
    hh.save(run, tmp_path / "run.csv")
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "plot", "run.csv", "--t-from", "3",
                        "--t-to", "4"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run_time.png").read_bytes()[:4] == b"\x89PNG"
    back = hh.load(tmp_path / "run.csv")
    np.testing.assert_array_equal(back["X1"].values, run["X1"].values)
    assert back["X1"].attrs["units"] == "m" and back.attrs["param_Kc"] == run.attrs["param_Kc"]


def test_displacements_are_in_mm_in_every_figure(results):
    # X1 was in m in orbit diagrams and in mm in the time histories and Poincare maps
    run, od, imp = results
    fig = PL.orbit(od)
    assert fig.axes[0].get_ylabel() == "X1 at strobe section (mm)"
    y = fig.axes[0].lines[0].get_ydata()
    np.testing.assert_allclose(np.sort(y), np.sort(od["strobe_X1"].values.ravel() * 1e3))
    assert PL.poincare(od, section="strobe").axes[0].get_xlabel() == "X1 (mm)"
    assert "(mm)" in PL.time_history(run).axes[0].get_ylabel()


def test_a_stacked_diagram_has_units_a_title_and_a_label_band():
    # the --param2 diagram had no units, no title, no label band and raw 400000 ticks
    P = hh.preset("paper", Cc=3e4)
    stacked, _ = hh.orbit_stack(P, "omega", [5.0, 5.3], "Ft", [4e5, 5e5], transient=1,
                                record=2, lyapunov=False)
    fig = PL.orbit_stack(stacked)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "omega (rad/s)" and ax.get_ylabel() == "Ft (N)"
    assert ax.get_zlabel() == "X1 at strobe section (mm)"
    assert ax.yaxis.get_major_formatter()(4e5) == "400k"
    assert _title(fig).startswith("orbit diagrams over omega, stacked over Ft: preset paper, "
                                  "gear printed (eq8), Cc = 3e+04 N s/m")
    band = [ln for ln in ax.lines if ln.get_linewidth() == 4]
    assert len(band) == 4  # one swatch per point and diagram
    assert [t.get_text() for t in ax.get_legend().get_texts()] == sorted(
        {str(v) for v in stacked["label"].values.ravel()})
