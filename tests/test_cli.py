"""Command line of the analyses: orbit-diagram, poincare, analyse; interrupted sweeps."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from heavyhaul.analysis.orbit import orbit_diagram
from heavyhaul.results import load


HH = [sys.executable, "-m", "heavyhaul"]


def run(args, cwd):
    return subprocess.run(HH + args, cwd=cwd, capture_output=True, text=True)


def test_orbit_diagram_cli_with_check_step_and_plot(tmp_path):
    # the chattering sharp switch at a coarse step: a label that changes at half the step
    r = run(["orbit-diagram", "--param", "omega", "--range", "4.5:5.5", "--n", "3",
             "--set", "branch_switch=sharp", "--integrator", "rk4", "--steps-per-period", "4000",
             "--transient", "3", "--record", "4", "--check-step", "--out", "od.nc",
             "--plot", "od.png"], tmp_path)
    assert r.returncode == 0, r.stderr
    ds = load(tmp_path / "od.nc")
    assert ds.sizes["omega"] == 3 and ds.attrs["check_step"] == 1
    # the half-step labels are those of an independent run at twice the steps
    import warnings
    import heavyhaul as hh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hh.ModelWarning)
        fine = orbit_diagram(hh.preset("paper", branch_switch="sharp"), "omega",
                             ds["omega"].values, transient=3, record=4, integrator="rk4",
                             steps_per_period=2 * ds["steps_per_period"].values)
    assert (fine["period"].values == ds["period_half_step"].values).all()
    changed = ds["omega"].values[ds["period"].values != fine["period"].values]
    line = next(ln for ln in r.stdout.splitlines() if "label changed at half the step" in ln)
    listed = line.split("omega = ")[1]
    assert len(changed) >= 1 and listed == ", ".join(f"{c:.6g}" for c in changed)
    # the labels the command prints are the file's
    counts = {}
    for lb in ds["label"].values:
        counts[str(lb)] = counts.get(str(lb), 0) + 1
    assert ", ".join(f"{k}: {v}" for k, v in counts.items()) in r.stdout
    assert (tmp_path / "od.png").stat().st_size > 20000


def test_orbit_diagram_cli_over_a_buffer_parameter_and_a_second_parameter(tmp_path):
    r = run(["orbit-diagram", "--preset", "twocar", "--param", "buffer.loading.xmax",
             "--values", "0.2,0.3", "--param2", "Mv", "--values2", "1e5,2e5", "--transient", "2",
             "--record", "3", "--no-lyapunov", "--out", "od3.nc", "--plot", "od3.png"], tmp_path)
    assert r.returncode == 0, r.stderr
    ds = load(tmp_path / "od3.nc")
    assert ds["strobe_X1"].dims[:2] == ("Mv", "buffer.loading.xmax")
    assert (tmp_path / "od3.png").exists()


def test_orbit_diagram_cli_starts_from_x0(tmp_path):
    x0 = [0.02, -0.03, 0.0, 0.1]
    r = run(["orbit-diagram", "--values", "5", "--transient", "2", "--record", "3",
             "--no-lyapunov", "--x0", ",".join(map(str, x0)), "--out", "x0.nc"], tmp_path)
    assert r.returncode == 0, r.stderr
    import heavyhaul as hh
    ref = orbit_diagram(hh.preset("paper"), "omega", [5.0], transient=2, record=3,
                        lyapunov=False, x0=x0)
    other = orbit_diagram(hh.preset("paper"), "omega", [5.0], transient=2, record=3,
                          lyapunov=False)
    ds = load(tmp_path / "x0.nc")
    assert np.array_equal(ds["strobe_X1"].values, ref["strobe_X1"].values)
    assert not np.array_equal(ds["strobe_X1"].values, other["strobe_X1"].values)


@pytest.mark.parametrize("args,needle", [
    (["--range", "5:5", "--n", "3"], "--range must not be empty"),
    (["--range", "4-5"], "--range must be A:B"),
    (["--param", "drive", "--values", "1"], "--param must be a numeric parameter"),
    (["--section", "both", "--values", "5"], "--section must be strobe or impact"),
    (["--values", "5", "--record", "1"], "--record must be an integer >= 2"),
    (["--range", "5:4"], "--range must be A:B with A < B"),
    (["--range", "4:inf"], "--range must be A:B with finite A and B"),
    (["--values", "4,nan"], "--values must be finite numbers"),
    (["--values", "5", "--x0", "0.1,0.2"], "--x0 must have 4 numbers"),
    (["--values", "5", "--x0", "0.1,a,0,0"], "--x0 must be comma-separated finite numbers"),
])
def test_orbit_diagram_cli_errors(args, needle, tmp_path):
    r = run(["orbit-diagram", *args], tmp_path)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


def test_poincare_and_analyse_cli(tmp_path):
    r = run(["poincare", "--set", "omega=5.18", "--transient", "3", "--record", "4",
             "--out", "p.nc", "--plot", "p.png"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "impacts per period" in r.stdout
    assert (tmp_path / "p.png").exists()
    r = run(["poincare", "--set", "omega=5.18", "--transient", "3", "--record", "4",
             "--section", "impact", "--out", "pi.nc", "--plot", "pi.png"], tmp_path)
    assert r.returncode == 0 and (tmp_path / "pi.png").exists(), r.stderr
    # a slack so wide that the contact is never reached: the impact section is never crossed
    r = run(["poincare", "--set", "d=0.5", "--transient", "2", "--record", "3",
             "--section", "impact", "--out", "pn.nc", "--plot", "pn.png"], tmp_path)
    assert r.returncode == 2 and "--section impact needs contact entries" in r.stderr
    assert "Traceback" not in r.stderr
    r = run(["analyse", "--set", "omega=5.18", "--transient", "3", "--record", "3",
             "--out-dir", "an"], tmp_path)
    assert r.returncode == 0, r.stderr
    for f in ("run.nc", "sections.nc", "time.png", "phase.png", "poincare.png"):
        assert (tmp_path / "an" / f).exists()


def test_interrupted_sweep_keeps_what_was_computed():
    calls = []

    def progress(done, total):
        calls.append(done)
        raise KeyboardInterrupt

    vals = np.linspace(4.0, 6.0, 12)
    ds = orbit_diagram("paper", "omega", vals, transient=1, record=2, lyapunov=False,
                       steps_per_period=40000, progress=progress)
    assert ds.attrs["complete"] == 0
    computed = ds["status"].values != "not computed"
    assert 0 < computed.sum() < len(vals)
    assert np.isfinite(ds["strobe"].values[computed]).all()
    assert (ds["label"].values[~computed] == "not computed").all()


KILL_KW = dict(transient=1, record=2, lyapunov=False, steps_per_period=40000)


@pytest.fixture(scope="module")
def killed_sweep(tmp_path_factory):
    """A sweep killed after its first checkpoint, as read back from its file, and the
    uninterrupted sweep."""
    vals = np.linspace(4.0, 6.0, 6)
    saved = []

    def stop_after_first(ds):
        saved.append(ds)
        if len(saved) == 1:
            raise KeyboardInterrupt  # as if killed after the first checkpoint

    orbit_diagram("paper", "omega", vals, checkpoint=stop_after_first, **KILL_KW)
    first = saved[0]
    n_first = int((first["status"].values != "not computed").sum())
    assert 0 < n_first < len(vals) and first.attrs["complete"] == 0
    from heavyhaul.results import save
    path = save(first, tmp_path_factory.mktemp("killed") / "part.nc")
    ref = orbit_diagram("paper", "omega", vals, **KILL_KW)
    return vals, path, ref


def test_a_killed_sweep_resumes_from_its_file(killed_sweep):
    vals, path, ref = killed_sweep
    back = load(path)
    kept = back["status"].values != "not computed"
    # mark a finished point: a resume that recomputed it would lose the mark
    j = int(np.flatnonzero(kept)[0])
    back["strobe"].values[j, 0, 0] += 1e-3
    full = orbit_diagram("paper", "omega", vals, resume=back, **KILL_KW)
    assert full.attrs["complete"] == 1
    assert full["strobe"].values[j, 0, 0] == ref["strobe"].values[j, 0, 0] + 1e-3
    np.testing.assert_array_equal(full["strobe"].values[~kept], ref["strobe"].values[~kept])
    assert list(full["label"].values) == list(ref["label"].values)


@pytest.mark.parametrize("change,option", [
    (dict(values=np.linspace(4.0, 6.0, 3)), "values"),
    (dict(values=np.linspace(4.0, 6.5, 6)), "values"),
    (dict(transient=2), "transient"), (dict(record=3), "record"),
    (dict(integrator="rk4"), "integrator"), (dict(lyapunov=True), "lyapunov"),
    (dict(seed="continue"), "seed"), (dict(direction="down"), "direction"),
    (dict(steps_per_period=30000), "steps_per_period")])
def test_resume_refuses_a_different_sweep(killed_sweep, change, option):
    # and names the argument that differs, with both values
    vals, path, ref = killed_sweep
    kw = {**KILL_KW, "values": vals, **change}
    with pytest.raises(Exception, match="resume needs a partial result of the same sweep: "
                       f"the file has {option}=.*, this sweep {option}="):
        orbit_diagram("paper", "omega", resume=load(path), **kw)


def _mark_not_computed(ds, idx):
    status = ds["status"].values.astype(object)
    status[idx] = "not computed"
    ds["status"] = (ds["status"].dims, status)
    return ds


def test_resume_and_dask_from_the_command_line(tmp_path):
    args = ["orbit-diagram", "--range", "4.5:5.5", "--n", "4", "--transient", "1", "--record",
            "2", "--no-lyapunov", "--steps-per-period", "40000"]
    r = run(args + ["--out", "full.nc"], tmp_path)
    assert r.returncode == 0, r.stderr
    full = load(tmp_path / "full.nc")
    # a partial file of the same sweep: two points missing, a kept one marked
    part = _mark_not_computed(load(tmp_path / "full.nc"), [1, 3])
    part.attrs["complete"] = 0
    part["strobe"].values[0, 0, 0] += 1e-3
    from heavyhaul.results import save
    save(part, tmp_path / "part.nc")
    r = run(args + ["--out", "part.nc", "--resume"], tmp_path)
    assert r.returncode == 0, r.stderr
    res = load(tmp_path / "part.nc")
    assert res.attrs["complete"] == 1
    assert res["strobe"].values[0, 0, 0] == full["strobe"].values[0, 0, 0] + 1e-3
    np.testing.assert_array_equal(res["strobe"].values[[1, 2, 3]], full["strobe"].values[[1, 2, 3]])
    r = run(args + ["--transient", "2", "--out", "part.nc", "--resume"], tmp_path)
    # the same refusal in the command line's words: the flag that differs, both values
    assert r.returncode == 2 and ("--resume needs a partial result of the same sweep: the "
                                  "file has --transient 1, this sweep --transient 2") in r.stderr
    # the same sweep on local Dask worker processes
    r = run(args + ["--dask", "local", "--out", "dask.nc"], tmp_path)
    assert r.returncode == 0, r.stderr
    dk = load(tmp_path / "dask.nc")
    np.testing.assert_array_equal(dk["strobe"].values, full["strobe"].values)
    assert list(dk["label"].values) == list(full["label"].values)


def test_cli_simulate_params_plot(tmp_path):
    hh_cmd = [sys.executable, "-m", "heavyhaul"]
    r = subprocess.run(hh_cmd + ["simulate", "--t-end", "1", "--set", "omega=5.2",
                                 "--set", "Ft=4e5", "--out", "run.nc"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(hh_cmd + ["plot", "run.nc"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run_time.png").stat().st_size > 10000
    assert (tmp_path / "run_phase.png").stat().st_size > 10000
    r = subprocess.run(hh_cmd + ["params", "--preset", "twocar"], capture_output=True, text=True)
    assert r.returncode == 0 and "K_train" in r.stdout and "paper Table 1" in r.stdout


BAD_OUTPUTS = [  # (command, what makes the output bad); each would compute for minutes
    (["simulate", "--t-end", "200"], "--out", "x.nc"),
    (["orbit-diagram", "--n", "400"], "--out", "x.nc"),
    (["orbit-diagram", "--n", "400", "--out", "ok.nc"], "--plot", "x.png"),
    (["poincare", "--record", "2000"], "--plot", "x.png"),
    (["impact-test", "--v0", "1,2,3,4,5,6,7,8,9", "--dt", "1e-7"], "--out", "x.nc"),
    (["fit-gear", str(Path(__file__).parents[1] / "examples" / "gear_mt2_synthetic.csv")], "--out",
     "x.toml"),
]


@pytest.mark.parametrize("where", ["a-file", "proc", "a-folder"])
@pytest.mark.parametrize("cmd,option,name", BAD_OUTPUTS, ids=[f"{c[0][0]}{c[1]}" for c in BAD_OUTPUTS])
def test_a_bad_output_path_is_refused_before_any_work(tmp_path, cmd, option, name, where):
    # parent is a file / a folder nobody may write / the output is a folder: one line, exit
    # 2, at once (the jobs above would each run for minutes: the timeout catches a check
    # that comes after the work)
    (tmp_path / "afile").write_text("")
    (tmp_path / "x.nc").mkdir()
    (tmp_path / "x.png").mkdir()
    (tmp_path / "x.toml").mkdir()
    target = {"a-file": f"afile/{name}", "proc": f"/proc/{name}", "a-folder": name}[where]
    r = subprocess.run(HH + cmd + [option, target], cwd=tmp_path, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.startswith(f"error: {option}") and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("cmd", [["plot", "run.nc"], ["analyse"]])
def test_a_bad_output_folder_is_refused_before_any_work(tmp_path, cmd):
    (tmp_path / "afile").write_text("")
    r = subprocess.run(HH + cmd + ["--out-dir", "afile"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("error: --out-dir must be a folder")


def test_help_says_what_it_means_and_there_is_a_version():
    # rich markup ate "[params] and [run]" and "[default: ...]"; flags showed <bool>
    r = subprocess.run(HH + ["simulate", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for text in ("TOML file with preset, [params] and [run]", "[default: run.nc]",
                 "[default: from the stiffest scale]", "[default: 50 forcing periods]",
                 "--set KEY=VALUE"):
        assert text in r.stdout, text
    assert "<bool>" not in r.stdout
    r = subprocess.run(HH + ["--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("heavyhaul ")


def test_plot_draws_any_result_and_refuses_anything_else(tmp_path):
    # plot junk.nc gave a ValueError, plot orbit.nc a KeyError 't', plot impact.nc a
    # TypeError: every heavyhaul result draws, anything else is one line, exit 2
    import xarray as xr
    for args in (["poincare", "--transient", "2", "--record", "3", "--out", "p.nc"],
                 ["orbit-diagram", "--values", "5,5.5", "--transient", "2", "--record", "3",
                  "--no-lyapunov", "--out", "o.nc"],
                 ["impact-test", "--v0", "5", "--out", "i.nc"],
                 ["simulate", "--t-end", "0.3", "--out", "r.nc"]):
        assert run(args, tmp_path).returncode == 0
    for name, figs in (("p", ["poincare"]), ("o", ["orbit"]), ("i", ["loops"]),
                       ("r", ["time", "phase"])):
        r = run(["plot", f"{name}.nc"], tmp_path)
        assert r.returncode == 0, r.stderr
        for f in figs:
            assert (tmp_path / f"{name}_{f}.png").read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "junk.nc").write_text("not a result")
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc")
    for bad, needle in (("junk.nc", "file must be a NetCDF result"),
                        ("other.nc", "file must be a heavyhaul result")):
        r = run(["plot", bad], tmp_path)
        assert r.returncode == 2 and r.stderr.startswith(f"error: {needle}"), r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
