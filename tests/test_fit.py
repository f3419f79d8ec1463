"""Fitting a gear model to a force-displacement record."""

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

import heavyhaul as hh
from heavyhaul.results import load
from heavyhaul.analysis import fit as fitmod
from heavyhaul.analysis.fit import (Record, _gear_figures, fit_gear, read_record, synthetic_record,
                                    write_record)
from heavyhaul.errors import FitWarning

EXAMPLE = Path(__file__).parents[1] / "examples" / "gear_mt2_synthetic.csv"


@pytest.mark.parametrize("model", ["eq8", "envelope"])
def test_known_parameters_are_recovered_within_the_stated_uncertainty(model):
    P = hh.preset("paper", gear="mt2", gear_model="eq8_solid" if model == "eq8" else "envelope",
                  **{"buffer.K_lock": 3e8})
    fit = fit_gear(synthetic_record(P, noise=0.01, seed=7), model)
    truth = np.array([P[n] for n in fit.names])
    # the true parameters lie in the fit's 99 % joint confidence region ...
    assert fit.delta_chi2(truth) < chi2.ppf(0.99, len(truth))
    # ... and the rated figures of the true gear within 3 sigma of the fitted ones
    true_figures = _gear_figures(P, 0.083)
    for k, (v, s) in fit.figures.items():
        assert 0 < s < 0.02 * abs(v) and abs(v - true_figures[k]) < 3 * s, k
    assert fit.rms == pytest.approx(0.01 * 2.2e6, rel=0.1)  # down to the noise
    if model == "envelope":
        i = fit.names.index("buffer.K_lock")
        assert abs(fit.values[i] - 3e8) < 3 * fit.sigma[i] < 0.05 * 3e8
    # the test can fail: a gear 5 % stiffer is far outside the region
    assert fit.delta_chi2(truth * np.where(np.char.endswith(fit.names, "F1"), 1.05, 1.0)) > 100


def _write(tmp_path, x, F, extra=""):
    p = tmp_path / f"rec{len(list(tmp_path.iterdir()))}.csv"
    p.write_text("x,F\n" + "".join(f"{a},{b}\n" for a, b in zip(x, F)) + extra)
    return p


def test_bad_records_get_clear_errors(tmp_path):
    s = np.linspace(0, 0.08, 100)
    up, down = 1e6 * s / 0.08, 1e5 * s / 0.08
    loop_x, loop_F = np.r_[s, s[::-1]], np.r_[up, down[::-1]]
    cases = [
        (_write(tmp_path, loop_x[:10], loop_F[:10]), "at least"),
        (_write(tmp_path, s, up), "unloading branch"),
        (_write(tmp_path, loop_x, np.r_[up[::-1], down[::-1]]), "monotone"),
        (_write(tmp_path, loop_x, np.r_[up[:-1], np.nan, down[::-1]]), "finite"),
        (tmp_path / "missing.csv", "existing"),
    ]
    for path, needle in cases:
        with pytest.raises(hh.ParameterError, match=needle) as err:
            fit_gear(read_record(path) if path.exists() else path)
        assert "data" in str(err.value)
        path.unlink(missing_ok=True)
    bad = tmp_path / "cols.csv"
    bad.write_text("stroke,force\n0,0\n")
    with pytest.raises(hh.ParameterError, match="columns named x"):
        read_record(bad)
    # the library names its Python arguments and says the fix in Python
    with pytest.raises(hh.ParameterError, match=r"^model must be one of eq8, envelope; got "
                       r"'bilinear'\. Fix: use model='envelope'"):
        fit_gear(EXAMPLE, "bilinear")
    for kw, needle in ((dict(loss="l2"), "loss must be one of"),
                       (dict(weight="heavy"), "weight must be one of"),
                       (dict(fix={"buffer.loading.q": 1.0}), "fix names a free parameter")):
        with pytest.raises(hh.ParameterError, match="^" + needle) as err:
            fit_gear(EXAMPLE, **kw)
        assert "--" not in str(err.value), err.value


def test_example_record_is_labelled_synthetic_and_round_trips(tmp_path):
    assert "SYNTHETIC" in EXAMPLE.read_text().splitlines()[0]
    rec = read_record(EXAMPLE)
    back = read_record(write_record(rec, tmp_path / "r.csv"))
    np.testing.assert_allclose(back.F, rec.F, rtol=1e-6)
    np.testing.assert_array_equal(back.w * back.x >= 0, rec.w * rec.x >= 0)


def test_fit_gear_command_writes_a_preset_the_other_commands_accept(tmp_path):
    exe = [sys.executable, "-m", "heavyhaul"]
    out = tmp_path / "fitted.toml"
    # the default model (envelope; eq8 fitted this record badly) fits it
    r = subprocess.run(exe + ["fit-gear", str(EXAMPLE), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "buffer.K_lock" in r.stdout and "+-" in out.read_text()
    assert (tmp_path / "fitted.png").stat().st_size > 10_000
    table = np.loadtxt(tmp_path / "fitted_residuals.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 3], table[:, 2] - table[:, 1], rtol=1e-5, atol=1.0)
    r = subprocess.run(exe + ["simulate", "--config", str(out), "--t-end", "0.2", "--out",
                              str(tmp_path / "run.nc")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ds = load(tmp_path / "run.nc")
    assert ds.attrs["param_gear_model"] == "envelope"
    assert ds.attrs["param_buffer.K_lock"] == pytest.approx(3e8, rel=0.02)
    r = subprocess.run(exe + ["fit-gear", str(EXAMPLE), "--fix", "buffer.loading.q=1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "fix names a free parameter" in r.stderr
    assert "buffer.loading.q" in r.stderr and "Traceback" not in r.stderr


def test_header_units_are_read_and_unknown_ones_refused(tmp_path):
    # "x [mm],F [kN]" was fitted as metres and newtons (rms 2e10 N, every sigma inf)
    rec = read_record(EXAMPLE)
    lines = [ln for ln in EXAMPLE.read_text().splitlines() if ln and not ln.startswith("#")]
    body = [ln.split(",") for ln in lines[1:]]
    scaled = tmp_path / "mm_kN.csv"
    scaled.write_text("x [mm],F [kN],branch\n" + "\n".join(
        f"{float(x) * 1e3!r},{float(F) / 1e3!r},{b}" for x, F, b in body) + "\n")
    back = read_record(scaled)
    np.testing.assert_allclose(back.x, rec.x, rtol=1e-12)
    np.testing.assert_allclose(back.F, rec.F, rtol=1e-12)
    bad = tmp_path / "inch.csv"
    bad.write_text("x [in],F [N]\n0,0\n")
    with pytest.raises(hh.ParameterError, match="x \\[in\\] has a unit heavyhaul does not read"):
        read_record(bad)


def test_the_default_model_fits_the_example_to_its_noise_without_a_warning():
    # eq8, the default before, left residuals to 1.2 MN on this record and said nothing
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        fit = fit_gear(EXAMPLE)
    q = fit.quality
    assert fit.model == "envelope" and fit.ok and q.problems == []
    # the noise, estimated from the record alone, is the 1 % of 2.2 MN it was made with
    assert q.noise == pytest.approx(0.01 * 2.2e6, rel=0.03)
    assert q.rms < 1.02 * q.noise and q.max_residual < 5 * q.noise
    assert np.all(np.isfinite(fit.sigma)) and q.converged and q.undetermined == []


def _fit_warnings(record):
    return [str(w.message) for w in record if issubclass(w.category, FitWarning)]


def test_eq8_on_the_example_warns_that_the_fit_is_poor():
    with pytest.warns(FitWarning) as caught:
        fit = fit_gear(EXAMPLE, "eq8")
    (msg,) = _fit_warnings(caught)
    q = fit.quality
    assert q.poor and not q.failed and not fit.ok
    # both rules: the rms (3.9 times the noise) and the largest residual (1.16 MN, 53 times)
    assert msg.startswith("eq8 fit is poor: residual rms 8.5") and "times the record's noise" in msg
    assert "residual -1.16e+06 N at stroke 0.0698 m" in msg and len(q.shortfalls) == 2
    assert msg.endswith("Fix: try model='envelope': Eq. 8 has no locked segments at the "
                        "turning points.")
    assert 3 < q.rms / q.noise < 5 and q.max_residual > 50 * q.noise


def _loop(F, top=0.08):
    n = (len(F) + 1) // 2
    x = np.r_[np.linspace(0, top, n), np.linspace(top, 0, n)[1:]]
    return Record(x, F, np.where(np.arange(len(x)) < n, 1.0, -1.0), "test")


def test_a_fit_the_record_cannot_determine_is_reported_as_failed():
    # a record of pure noise
    with pytest.warns(FitWarning) as caught:
        fit = fit_gear(_loop(1e4 * np.random.default_rng(0).standard_normal(799)), "envelope")
    (msg,) = _fit_warnings(caught)
    assert fit.quality.failed and not fit.ok
    assert msg.startswith("envelope fit failed: the record's peak force 3.9e+04 N is 3.8 "
                          "times its noise")
    # a loop of 2 mm: eq8's parameters trade off (its Jacobian has no exact zero column)
    P = hh.preset("paper", gear="mt2", gear_model="envelope", **{"buffer.K_lock": 3e8})
    with pytest.warns(FitWarning) as caught:
        fit = fit_gear(synthetic_record(P, strokes=(0.002, 0.0), per_mm=50), "eq8")
    (msg,) = _fit_warnings(caught)
    assert msg.startswith("eq8 fit failed: not determined by the record (sigma inf): "
                          "buffer.loading.F1 = ")
    assert np.isinf(fit.sigma).sum() >= 4 and fit.quality.failed
    # a sharp switch: the envelope cannot tell K_lock, and says to try eq8
    P = hh.preset("paper", gear="mt2", gear_model="eq8_solid")
    with pytest.warns(FitWarning) as caught:
        fit = fit_gear(synthetic_record(P, seed=3), "envelope")
    (msg,) = _fit_warnings(caught)
    assert fit.quality.undetermined == ["buffer.K_lock"] and not fit.quality.poor
    assert "buffer.K_lock = " in msg and msg.endswith(
        "Fix: try model='eq8': the record's switches look sharp, it has no locked segment "
        "to fit buffer.K_lock by.")
    assert np.isinf(fit.sigma[fit.names.index("buffer.K_lock")])
    assert np.isfinite(fit.sigma[fit.names.index("buffer.loading.F1")])


def test_an_optimiser_that_does_not_converge_is_reported_as_failed(monkeypatch):
    from scipy.optimize import least_squares

    monkeypatch.setattr(fitmod, "least_squares",
                        lambda *a, **k: least_squares(*a, **{**k, "max_nfev": 3}))
    with pytest.warns(FitWarning) as caught:
        fit = fit_gear(EXAMPLE, "envelope")
    (msg,) = _fit_warnings(caught)
    assert not fit.quality.converged and fit.quality.failed
    assert msg.startswith("envelope fit failed: the optimiser stopped after ")


def test_fit_gear_command_says_a_poor_or_failed_fit_in_one_line_and_exits_1(tmp_path):
    exe = [sys.executable, "-m", "heavyhaul"]
    r = subprocess.run(exe + ["fit-gear", str(EXAMPLE), "--model", "eq8", "--out",
                              str(tmp_path / "eq8.toml")], capture_output=True, text=True)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert r.stderr.startswith("error: eq8 fit is poor: residual rms ")
    assert "envelope" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    # no preset from a poor fit (the other commands would run it); its residuals and figure
    # show where it misses
    assert not (tmp_path / "eq8.toml").exists()
    assert (tmp_path / "eq8_residuals.csv").exists() and (tmp_path / "eq8.png").exists()
    noise = write_record(_loop(1e4 * np.random.default_rng(0).standard_normal(799)),
                         tmp_path / "noise.csv")
    r = subprocess.run(exe + ["fit-gear", str(noise), "--out", str(tmp_path / "n.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.startswith("error: envelope fit failed: the record's")
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "n.toml").exists()
