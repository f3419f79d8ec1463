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
            "orbit_stack": lambda p: PL.orbit_stack([od, od], "Ft", p),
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
