"""Parameters: rules, one-line errors, config files, provenance."""

import subprocess
import sys

import pytest

import heavyhaul as hh
from heavyhaul.params import PRESETS, load_config


@pytest.mark.parametrize("key,value,rule", [
    ("M_L", -1, "must be > 0"), ("Kc", 0, "must be > 0"), ("d", -0.01, "must be >= 0"),
    ("cospsi", 1.2, "must be in (0, 1]"), ("cospsi", 0, "must be in (0, 1]"),
    ("omega", float("nan"), "must be finite"), ("Ft", "abc", "must be a number"),
    ("drive", "left", "must be one of right, both"), ("no_adhesion", "maybe", "true or false"),
    ("buffer.loading.xmax", 0, "must be > 0"),
])
def test_bad_values_name_parameter_rule_value_fix(key, value, rule):
    with pytest.raises(hh.ParameterError) as exc:
        hh.preset("paper", **{key: value})
    msg = str(exc.value)
    assert msg.startswith(key) and rule in msg and repr(value) in msg and "Fix:" in msg
    assert "\n" not in msg


def test_unknown_key_suggests_the_right_one():
    with pytest.raises(hh.ParameterError, match="did you mean 'omega'"):
        hh.preset("paper", omgea=5)
    with pytest.raises(hh.ParameterError, match="K_train"):
        hh.preset("paper", K_train=1.0)  # a twocar parameter
    with pytest.raises(hh.ParameterError, match="preset must be one of"):
        hh.Params("papr")


def test_every_parameter_has_unit_source_and_a_valid_default():
    for name, pre in PRESETS.items():
        P = hh.Params(name)
        for key in P:
            spec = P.spec(key)
            assert spec.source and spec.doc
            assert spec.check(spec.default) == spec.default
        assert ("paper Table 1" in P.spec("buffer.loading.F0").source)
        assert "assumption" in P.spec("Kc").source


def test_config_file_flattens_and_cli_overrides(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('preset = "paper"\n[params]\nomega = 5.2\n[params.buffer.loading]\nxmax = 0.3\n'
                   '[run]\nt_end = 0.05\n')
    c = load_config(cfg)
    assert c["params"] == {"omega": 5.2, "buffer.loading.xmax": 0.3}
    out = tmp_path / "r.nc"
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "simulate", "--config", str(cfg),
                        "--set", "omega=4.0", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from heavyhaul.results import load
    ds = load(out)
    assert ds.attrs["param_omega"] == 4.0 and ds.attrs["param_buffer.loading.xmax"] == 0.3
    assert ds.attrs["t_end"] == 0.05


@pytest.mark.parametrize("args,needle", [
    (["--set", "cospsi=1.5"], "cospsi must be in (0, 1]"),
    (["--preset", "papr"], "preset must be one of"),
    (["--set", "omega"], "--set takes KEY=VALUE"),
    (["--x0", "1,2"], "x0 must have 4 numbers [X1, X2, V1, V2] (m, m, m/s, m/s), paper Section 3.1; got [1.0, 2.0]."),
    (["--integrator", "euler"], "integrator must be one of"),
    (["--out", "x.txt", "--t-end", "0.01"], "--out must end in"),
])
def test_cli_errors_are_one_line_without_traceback(args, needle, tmp_path):
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "simulate", *args], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args", [[], ["simulate", "--bogus"], ["nosuch"]])
def test_cli_usage_errors_are_clean(args, tmp_path):
    r = subprocess.run([sys.executable, "-m", "heavyhaul", *args], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr + r.stdout
    assert "Usage" in r.stdout + r.stderr
