"""Long work says how long it will take, and shows its progress without a terminal too."""

import io
import os
import subprocess
import sys

import numpy as np
import pytest

from heavyhaul.analysis.orbit import estimate_time
from heavyhaul.cli.progress import Reporter, duration, eta


def test_durations_and_time_left_read_as_a_person_says_them():
    assert [duration(s) for s in (0.4, 42, 200, 3 * 3600 + 5 * 60 + 9)] == [
        "0 s", "42 s", "3 min 20 s", "3 h 05 min"]
    assert eta(0, 10, 0.0, estimate=120.0) == 120.0  # nothing done: the estimate
    assert eta(4, 10, 20.0, estimate=120.0) == 30.0  # then the rate so far
    assert eta(0, 10, 0.0) is None


def test_a_log_gets_periodic_lines_with_the_time_left():
    out = io.StringIO()  # not a terminal
    with Reporter("omega sweep", 4, "points", estimate=80.0, stream=out, every=0.0) as rep:
        for k in range(1, 5):
            rep.update(k)
    lines = out.getvalue().splitlines()
    assert lines[0] == "omega sweep: 0/4 points, 0 s elapsed, about 1 min 20 s left"
    assert len(lines) == 5 and lines[-1].startswith("omega sweep: 4/4 points, ")
    assert lines[-1].endswith(", done") and "left" in lines[2]
    quiet = io.StringIO()
    with Reporter("x", 4, stream=quiet, every=3600.0) as rep:
        rep.update(1)
        rep.update(2)
    assert quiet.getvalue().splitlines() == ["x: 2/4 points, 0 s elapsed, about 0 s left"]
    silent = io.StringIO()  # nothing to say before the first unit: nothing said
    with pytest.raises(ValueError), Reporter("integrating", 1.0, unit="", stream=silent):
        raise ValueError("bad input, refused before any work")
    assert silent.getvalue() == ""


def test_the_estimate_scales_with_the_work():
    vals = np.linspace(4.5, 5.5, 4)
    # recalibrated: a calibration another test remembered (at another omega, in the
    # shared cache) would be reused here, as it is meant to be
    kw = dict(transient=3, record=3, lyapunov=False, recalibrate=True)
    e = estimate_time("paper", "omega", vals, **kw)
    import numba
    assert e["threads"] == min(4, numba.get_num_threads()) and e["per_step"] > 0
    assert e["calibrated_at"] in vals
    # the rule's steps per period at each point (T/h): the calibrated time per step times
    # the steps of the whole sweep over the threads that share it
    steps = np.array([round(2 * np.pi / w / 3.383617355397429e-05) for w in vals])
    expect = e["per_step"] * steps.sum() * 6 / e["threads"]
    assert e["seconds"] == pytest.approx(expect, rel=0.02)
    serial = estimate_time("paper", "omega", vals, seed="continue", **kw)
    assert serial["threads"] == 1


def test_orbit_diagram_says_how_long_before_it_starts(tmp_path):
    # the default orbit-diagram ran for half an hour with nothing saying so
    env = dict(os.environ, HEAVYHAUL_PROGRESS_EVERY="0")
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "orbit-diagram", "--range", "4.5:5.5",
                        "--n", "4", "--transient", "2", "--record", "3", "--no-lyapunov"],
                       cwd=tmp_path, capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("note: ")]
    assert lines[0].startswith("estimate: about ") and " for 4 point(s) x 5 forcing periods " \
        in lines[0]
    assert lines[1].startswith("omega sweep: 0/4 points, 0 s elapsed, about ")
    assert lines[-1].startswith("omega sweep: 4/4 points") and lines[-1].endswith(", done")


def test_a_calibration_is_remembered_and_reused_without_running(tmp_path, monkeypatch):
    # every CLI call spent 0.5 s calibrating its estimate, also the second time
    import heavyhaul.analysis.orbit as O

    monkeypatch.setattr(O, "rates_file", lambda: tmp_path / "rates.json")
    vals = np.linspace(4.5, 5.5, 4)
    kw = dict(transient=3, record=3, lyapunov=False)
    first = estimate_time("paper", "omega", vals, **kw)
    assert first["remembered"] is None and first["calibration_s"] > 0
    other = estimate_time("paper", "omega", vals, integrator="rk4", **kw)  # another key
    assert other["remembered"] is None

    def run(*a, **k):
        raise AssertionError("a remembered calibration ran the model")
    monkeypatch.setattr(O, "orbit_diagram", run)
    again = estimate_time("paper", "omega", vals, **kw)
    assert again["remembered"] is not None and again["seconds"] == pytest.approx(first["seconds"])
    # another range of the same sweep: the remembered step (s) sets every point's steps
    wider = estimate_time("paper", "omega", np.linspace(4.0, 6.0, 4), **kw)
    steps = np.array([round(2 * np.pi / w / 3.383617355397429e-05) for w in np.linspace(4, 6, 4)])
    assert wider["seconds"] == pytest.approx(first["per_step"] * steps.sum() * 6
                                             / first["threads"], rel=0.02)
    with pytest.raises(AssertionError, match="ran the model"):
        estimate_time("paper", "omega", vals, recalibrate=True, **kw)
    with pytest.raises(AssertionError, match="ran the model"):  # another model: calibrates
        estimate_time(__import__("heavyhaul").preset("paper", Ft=4e5), "omega", vals, **kw)


def test_the_estimate_counts_the_check_beside_a_continued_sweep(monkeypatch):
    # a continued sweep's half-step pass runs beside it (twice its steps, at the same
    # time) where a second thread and enough work make it worth a process
    import numba

    from heavyhaul.analysis import orbit as O
    vals = np.linspace(4.5, 5.5, 4)
    kw = dict(transient=3, record=3, lyapunov=False, seed="continue")
    plain = estimate_time("paper", "omega", vals, **kw)["seconds"]
    monkeypatch.setattr(O, "BESIDE_MIN_STEPS", 0)
    beside = estimate_time("paper", "omega", vals, check_step=True, **kw)["seconds"]
    assert beside == pytest.approx((2 if numba.get_num_threads() > 1 else 3) * plain)
    monkeypatch.setattr(O, "BESIDE_MIN_STEPS", 1e30)  # too short: the check after it
    assert estimate_time("paper", "omega", vals, check_step=True, **kw)["seconds"] == \
        pytest.approx(3 * plain)


def test_the_estimate_of_a_small_lane_sweep_charges_whole_blocks():
    # lane_min = 1 puts 3 points on the lanes: one block of 8 with the twin, on one thread,
    # at the calibrated cost of 8 points' steps (a block costs its width however filled)
    from heavyhaul.integrate import lanes as LN

    vals = np.linspace(5.0, 5.1, 3)
    kw = dict(transient=3, record=3, integrator="rk4_event", steps_per_period=1000)
    e = estimate_time("paper", "omega", vals, lane_min=1, **kw)
    assert e["lanes"] and e["threads"] == 1
    assert e["seconds"] == pytest.approx(e["per_step"] * 1000 * 6 * (LN.NL // 2), rel=1e-9)
    assert not estimate_time("paper", "omega", vals, **kw)["lanes"]  # 16 by default
    with pytest.raises(Exception, match="lane_min"):
        estimate_time("paper", "omega", vals, lane_min=0, **kw)
