"""The half-step check of a continued sweep, run beside it (heavyhaul.sweep.beside)."""

import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.analysis import orbit as O
from heavyhaul.errors import CoarseStepWarning
from heavyhaul.sweep.beside import Beside


def _count_to(n, progress):
    for k in range(1, n + 1):
        progress(k, n)
    return n


def _fails(progress):
    raise RuntimeError("a pass that fails")


def test_a_pass_beside_hands_over_only_what_it_was_started_for():
    said = []
    assert Beside(_count_to, (3,), {}, (10, 20)).result((10, 20), lambda *a: said.append(a)) == 3
    assert said == [(1, 3), (2, 3), (3, 3)]  # its progress, for the caller's bar
    # the first pass refined a step since: that result is not the check's
    assert Beside(_count_to, (3,), {}, (10, 20)).result((10, 40)) is None
    assert Beside(_fails, (), {}, ()).result(()) is None  # failed: the caller reruns it


def test_the_check_beside_gives_the_numbers_of_the_check_after(monkeypatch):
    # a continued sweep runs on one core; its half-step pass runs in another process at
    # the same time, with the same kernels: the same bits as the pass after it
    kw = dict(transient=4, record=6, seed="continue", direction="down", check_step=True,
              steps_per_period=400, kernel="core")
    vals = [4.1, 4.4, 4.7]
    P = hh.preset("paper", gear_model="envelope")
    handed = []
    result = Beside.result

    def counted(self, key, progress=None):
        out = result(self, key, progress)
        handed.append(out is not None)
        return out

    monkeypatch.setattr(O, "BESIDE_MIN_STEPS", 0)
    monkeypatch.setattr(Beside, "result", counted)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        bar = []
        a = hh.orbit_diagram(P, "omega", vals, progress=lambda *d: bar.append(d), **kw)
    assert handed == [True]
    assert bar.count((3, 3)) == 2  # the bar counts the check's points too
    # the other process's warnings are said here too: both passes' coarse steps
    coarse = [str(w.message) for w in said if issubclass(w.category, CoarseStepWarning)]
    assert len(coarse) == 2 and coarse[0] != coarse[1]
    monkeypatch.setattr(O, "_check_beside", lambda *a, **k: None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = hh.orbit_diagram(P, "omega", vals, **kw)
    for v in ("strobe", "lyapunov", "period", "period_half_step", "label_changed"):
        np.testing.assert_array_equal(a[v].values, b[v].values)
    assert list(a["label_half_step"].values) == list(b["label_half_step"].values)


def test_bad_input_to_a_checked_continued_sweep_is_refused_by_name():
    # the check beside is planned before the sweep validates its input: it must not be
    # the one to fail on it
    import pytest
    from heavyhaul.errors import ParameterError
    with pytest.raises(ParameterError, match="transient"):
        hh.orbit_diagram("paper", "omega", [4.0, 4.5], transient="x", seed="continue",
                         check_step=True)



def _checked_continued_sweep():
    O.BESIDE_MIN_STEPS = 0  # in the worker: a check beside even for this short sweep
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        od = hh.orbit_diagram(hh.preset("paper"), "omega", [4.5, 5.0], transient=1, record=3,
                              seed="continue", check_step=True, steps_per_period=2000,
                              kernel="core", lyapunov=False)
    return [str(v) for v in od["label_half_step"].values]


def test_a_pool_worker_runs_the_check_after_the_sweep():
    # a multiprocessing pool's worker is daemonic and may not start a process of its own
    import multiprocessing
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        assert len(pool.apply(_checked_continued_sweep)) == 2
