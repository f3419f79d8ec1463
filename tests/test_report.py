"""``heavyhaul reproduce``: the quick report, its files, its cache, its findings, and the
page in a real headless browser (Debian's chromium, driven by selenium)."""

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from heavyhaul.report import items as I
from heavyhaul.report import runs as R
from heavyhaul.report.runs import Run

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The quick report, made by the command a user runs."""
    out = tmp_path_factory.mktemp("report")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "reproduce", "--out", str(out)],
                       capture_output=True, text=True, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    return out, r, time.perf_counter() - t0


def test_the_quick_report_has_every_figure_and_data_file_it_names(report):
    out, r, _ = report
    assert "report:" in r.stdout and "index.html" in r.stdout
    page = (out / "index.html").read_text()
    md = (out / "index.md").read_text()
    imgs = re.findall(r"src='(img/[^']+)'", page)
    assert len(imgs) >= 15
    for src in imgs:  # a PNG that is one, and named in the Markdown twin too
        assert (out / src).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src
        assert f"]({src})" in md, src
    scripts = re.findall(r"<script src='(data/[^']+)'>", page)
    assert len(scripts) >= 6
    for src in scripts:
        text = (out / src).read_text()
        data = json.loads(text.split("] = ", 1)[1].rstrip().rstrip(";"))
        assert data["points"] and (out / data["image"]).exists()
        assert all(p["label"] and p["t"] for p in data["points"] if p["label"] != "diverged")
    assert "http://" not in page and "https://" not in page  # nothing from the network
    # every finding of the page is in the Markdown twin's summary, with its verdict
    verdicts = re.findall(r"<td class=verdict[^>]*>([^<]+)</td>", page)
    assert len(verdicts) >= 15 and set(verdicts) <= set(I.VERDICTS)
    assert md.count("| **") == len(verdicts)


def test_each_explorer_knows_where_its_axes_lie_in_the_saved_image(report):
    """A click maps to a point through the axes' place the report records: it must be the
    place of the axes in the image as saved (constrained layout moves them again at every
    draw). The four spines (black, about a pixel wide) lie within a pixel of it."""
    import matplotlib.image as mi

    out, _, _ = report
    for f in sorted((out / "data").glob("*.js")):
        data = json.loads(f.read_text().split("] = ", 1)[1].rstrip().rstrip(";"))
        a = data["axes"]
        black = mi.imread(out / data["image"])[..., :3].max(axis=2) < 0.2
        h, w = black.shape
        cols = np.flatnonzero(black.sum(axis=0) > 0.25 * h) + 0.5  # pixel centres
        rows = np.flatnonzero(black.sum(axis=1) > 0.4 * w) + 0.5
        off = [np.abs(cols - a["left"] * w).min(), np.abs(cols - a["right"] * w).min(),
               np.abs(rows - a["top"] * h).min(), np.abs(rows - a["bottom"] * h).min()]
        assert max(off) < 1.0, (f.name, off)


def test_every_figure_names_its_command_periods_and_run_time(report):
    out, _, _ = report
    md = (out / "index.md").read_text()
    caps = [ln for ln in md.splitlines() if ln.startswith("*") and "heavyhaul " in ln]
    assert len(caps) >= 15
    for c in caps:
        assert re.search(r"`heavyhaul [a-z-]+ ", c) and re.search(r"\d+ s", c), c
        if "orbit-diagram" in c or "regime-map" in c:
            assert "forcing periods" in c and "step " in c and \
                ("step-checked" in c or "no step check" in c), c


def test_a_second_reproduce_loads_every_run_from_the_cache(report, tmp_path):
    out, _, first = report
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "reproduce", "--out", str(out)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    again = time.perf_counter() - t0
    md = (out / "index.md").read_text()
    runs = re.findall(r"; (\d+) s( \(cached\))?", md)
    assert runs and all(c for _, c in runs)  # every run loaded, none recomputed
    assert again < first


def test_a_run_is_keyed_by_its_inputs():
    a = Run("x", "orbit", {"Cc": 2e3}, dict(param="omega", values=[4.0, 5.0], transient=10,
                                             record=10))
    same = Run("x", "orbit", {"Cc": 2e3}, dict(param="omega", values=[4.0, 5.0], transient=10,
                                                record=10))
    assert a.key() == same.key()
    for other in (Run("x", "orbit", {"Cc": 3e3}, a.options),
                  Run("x", "orbit", a.params, {**a.options, "record": 11}),
                  Run("x", "orbit", a.params, {**a.options, "values": [4.0, 5.5]}),
                  Run("x", "orbit", a.params, a.options, preset="twocar")):
        assert other.key() != a.key()
    assert a.command().startswith("heavyhaul orbit-diagram --set Cc=2000 --param omega "
                                  "--values 4,5 --transient 10 --record 10")


def test_a_continuations_printed_command_makes_the_call_the_report_made(monkeypatch):
    """The command under a continuation's figure, run, calls ``continue_orbit`` with the
    options the report's run did: its steps per period and location tolerance too, not
    the command's defaults."""
    import shlex

    from typer.testing import CliRunner

    import heavyhaul as hh
    from heavyhaul.analysis import continuation as C
    from heavyhaul.cli import app

    calls = []

    def fake(model, param, start, stop, **kw):
        calls.append((param, start, stop, {k: v for k, v in kw.items()
                                           if v is not None and k != "progress"}))
        raise KeyboardInterrupt  # nothing to compute: the call is what is checked

    run = Run("b", "continuation", {"gear_model": "envelope_located", "Cc": 2e3}, dict(
        param="omega", start=5.5325, stop=5.55, max_period=4, transient=150,
        steps_per_period=17066, locate_tol=1e-5))
    monkeypatch.setattr(hh, "continue_orbit", fake)
    monkeypatch.setattr(C, "continue_orbit", fake)
    with pytest.raises(KeyboardInterrupt):
        R._compute(run, Path("unused.nc"), None)
    CliRunner().invoke(app, shlex.split(run.command())[1:])
    assert len(calls) == 2 and calls[0] == calls[1], calls


def test_an_omega_sweeps_printed_command_makes_the_call_the_report_made(monkeypatch):
    """The quick report's omega sweeps and the full report's ``omega_default`` run on the
    SIMD lanes (``lane_min`` 1, their lane modules compiled by ``heavyhaul compile``), and
    the command under their figures says so: run, it calls ``orbit_diagram`` with the
    report's options."""
    import shlex

    from typer.testing import CliRunner

    import heavyhaul as hh
    from heavyhaul.analysis import orbit as O
    from heavyhaul.cli import app

    calls = []

    def fake(model, param, values, **kw):
        keep = ("transient", "record", "check_step", "integrator", "lane_min")
        calls.append((param, [float(v) for v in values], {k: kw.get(k) for k in keep}))
        raise KeyboardInterrupt  # nothing to compute: the call is what is checked

    runs = {r.name: r for s in I.sections() for r in s.runs("quick")}
    for name in ("omega_default", "omega_envelope"):
        run = runs[name]
        assert run.options["lane_min"] == 1 and "--lane-min 1" in run.command()
        monkeypatch.setattr(hh, "orbit_diagram", fake)
        monkeypatch.setattr(O, "orbit_diagram", fake)
        monkeypatch.setattr(O, "estimate_time", lambda *a, **k: dict(
            seconds=1.0, threads=1, remembered=None, per_step=1e-6, calibrated_at=5.0,
            lanes=True))
        calls.clear()
        with pytest.raises(KeyboardInterrupt):
            R._compute(run, Path("unused.nc"), None)
        CliRunner().invoke(app, shlex.split(run.command())[1:])
        assert len(calls) == 2 and calls[0] == calls[1], calls
    full = {r.name: r for s in I.sections() for r in s.runs("full")}
    assert "lane_min" not in full["omega_envelope"].options  # the full report's 41: 16
    assert full["omega_default"].options["lane_min"] == 1  # its 14 on the lanes too
    assert "--lane-min 1" in full["omega_default"].command()


def test_the_route_finding_chains_the_doublings_and_places_the_papers_frequency():
    """The located route's finding lists the doublings that chain from the 1P (a fold or
    a doubling of another orbit breaks no chain and joins none), says that going up they
    are inverse doublings as omega falls, and where the paper's 2P frequency lies: on the
    2P's stretch (reproduced), elsewhere (partly)."""
    def branch(kinds, at, periods, ends=(5.5325, 5.535)):
        return xr.Dataset({"param": ("point", list(ends)),
                           "special_kind": ("special", kinds),
                           "special_param": ("special", at),
                           "special_period": ("special", periods)},
                          attrs={"param": "omega", "stopped": "max_period"})

    br = branch(["fold", "period-doubling", "period-doubling", "period-doubling"],
                [5.5324, 5.5337, 5.5347, 5.5349], [1, 1, 2, 4])
    f = I.route_finding(br, 5.536)
    assert "up: 1P -> 2P at 5.5337; 2P -> 4P at 5.5347; 4P -> 8P at 5.5349 (" in f.found
    assert "as omega falls, inverse doublings (periods halving)" in f.found
    assert f.verdict == "partly" and "5.536 lies outside the continued stretch" in f.found
    f = I.route_finding(br, 5.534)
    assert f.verdict == "reproduced" and "5.534 lies on the 2P's stretch" in f.found
    assert I.route_finding(br, 5.5348).verdict == "partly"  # on the 4P's stretch
    folded = branch(list(br["special_kind"].values), list(br["special_param"].values),
                    list(br["special_period"].values), ends=(5.5325, 5.5322, 5.535))
    assert "5.5323 is not on the 2P's stretch" in I.route_finding(folded, 5.5323).found
    lone = branch(["period-doubling", "period-doubling"], [5.5337, 5.5347], [1, 4])
    assert I.route_finding(lone, 5.534).verdict == "not reproduced"
    assert "no period doubling of the 1P" in I.route_finding(
        branch(["fold"], [5.5324], [1]), 5.534).found


def _diagram(labels, half=None):
    n = len(labels)
    ds = xr.Dataset({"label": ("omega", np.array(labels, dtype=object))},
                    coords={"omega": np.linspace(4.0, 5.0, n)}, attrs={"swept": "omega"})
    if half is not None:
        ds["label_half_step"] = ("omega", np.array(half, dtype=object))
        ds["label_changed"] = ("omega", np.array(labels) != np.array(half))
    return ds


def test_a_label_that_changes_at_half_the_step_counts_as_not_converged():
    ds = _diagram(["1P", "2P", "chaotic", "1P"], half=["1P", "4P", "chaotic", "1P"])
    text = I.summary(ds)
    assert "not converged" in text and "4.333" in text and "2P at" not in text
    assert I.kinds_found(ds) == {"1P", "chaotic"}  # the 2P is not counted
    assert I.label_at(ds, 4.33) == ("2P", False)
    assert I.verdict_kinds({"nP", "chaotic"}, I.kinds_found(ds)) == "partly"
    assert I.verdict_kinds({"nP", "chaotic"}, I.kinds_found(_diagram(["2P", "chaotic"]))) \
        == "reproduced"
    assert I.verdict_kinds({"nP"}, I.kinds_found(_diagram(["1P", "1P"]))) == "not reproduced"


def test_an_inverse_doubling_is_chaos_then_periods_halving_in_the_sweep_order():
    # omega rises 4 -> 5 over the points; "down" reads them from 5 to 4
    down = _diagram(["1P", "2P", "4P", "chaotic", "1P"])
    found, verdict = I.halving(down, "down")
    assert verdict == "reproduced" and "then 4P at 4.5, then 2P at 4.25, then 1P at 4" in found
    assert I.halving(down, "up")[1] == "not reproduced"  # read upwards: doublings into chaos
    assert I.halving(_diagram(["chaotic", "2P", "1P"]))[1] == "partly"  # one fall only
    assert I.halving(_diagram(["chaotic", "3P", "1P"]))[1] == "not reproduced"
    assert I.halving(_diagram(["chaotic", "16P", "4P", "4P", "2P"]))[1] == "reproduced"
    # a fall through a point whose label changes at half the step is not counted
    unchecked = _diagram(["chaotic", "4P", "2P", "1P"], half=["chaotic", "4P", "8P", "1P"])
    assert I.halving(unchecked)[1] == "not reproduced"


def test_phase_locking_is_quasi_periodic_motion_next_to_a_periodic_orbit():
    found, verdict = I.locking(_diagram(["quasi-periodic", "quasi-periodic", "1P", "2P"]))
    assert verdict == "reproduced" and "4.3333 -> 4.6667 (1P)" in found
    assert I.locking(_diagram(["1P", "1P", "2P"]))[1] == "not reproduced"
    assert "no quasi-periodic point" in I.locking(_diagram(["1P", "1P"]))[0]
    # the locked orbit must survive halving the step
    assert I.locking(_diagram(["quasi-periodic", "1P"], half=["quasi-periodic", "2P"]))[1] \
        == "not reproduced"


def _browser():
    if not (CHROMIUM and DRIVER):
        if os.environ.get("CI"):
            pytest.fail("chromium and chromedriver are missing on CI: `make browser` installs "
                        "them (make test runs it)")
        pytest.skip("no chromium/chromedriver here: `make browser` installs them (as root)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,1000"):
        opts.add_argument(a)
    opts.binary_location = CHROMIUM
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=opts)  # no driver download


def test_the_report_in_a_headless_browser(report, tmp_path):
    """The page loads without console errors, every image loads, and a click on a point
    of an orbit diagram and of a regime map shows that point's views."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    out, _, _ = report
    d = _browser()
    try:
        d.get((out / "index.html").as_uri())
        time.sleep(1.0)
        imgs = d.find_elements(By.TAG_NAME, "img")
        assert imgs
        broken = [i.get_attribute("src") for i in imgs if not d.execute_script(
            "return arguments[0].complete && arguments[0].naturalWidth > 0", i)]
        assert not broken
        names = d.execute_script("return Object.keys(window.HH || {})")
        figs = d.find_elements(By.CSS_SELECTOR, "figure.explore")
        assert len(figs) == len(names) >= 6
        for kind in ("orbit", "map"):
            fig = next(f for f in figs if d.execute_script(
                "return HH[arguments[0]].kind", f.get_attribute("data-name")) == kind)
            data = d.execute_script("return HH[arguments[0]]", fig.get_attribute("data-name"))
            p = data["points"][len(data["points"]) // 2]  # aim at this point's pixel
            a = data["axes"]
            fx = a["left"] + (p["x"] - a["xlim"][0]) / (a["xlim"][1] - a["xlim"][0]) * \
                (a["right"] - a["left"])
            y = p.get("y", 0.5 * (a["ylim"][0] + a["ylim"][1]))
            fy = a["bottom"] - (y - a["ylim"][0]) / (a["ylim"][1] - a["ylim"][0]) * \
                (a["bottom"] - a["top"])
            img = fig.find_element(By.TAG_NAME, "img")
            d.execute_script("arguments[0].scrollIntoView()", img)
            w, h = img.size["width"], img.size["height"]
            ActionChains(d).move_to_element_with_offset(
                img, int((fx - 0.5) * w), int((fy - 0.5) * h)).click().perform()
            time.sleep(0.3)
            views = fig.find_element(By.CSS_SELECTOR, ".views")
            assert views.is_displayed()
            text = fig.find_element(By.CSS_SELECTOR, ".what").text
            assert f"{p['x']:.6g}"[:5] in text and p["label"] in text, (text, p)
            if kind == "map":
                assert f"{data['y_name']} = {p['y']:.6g}"[:-1] in text, (text, p)
            drawn = d.execute_script(
                "var c=arguments[0].querySelector('canvas.phase').getContext('2d');"
                "var px=c.getImageData(0,0,330,260).data, n=0;"
                "for(var i=0;i<px.length;i+=4){if(px[i]<100&&px[i+2]>100)n++;} return n;",
                fig)
            assert drawn > 50  # the phase plane's curve is on the canvas
            d.execute_script("arguments[0].scrollIntoView()", views)
            d.save_screenshot(str(tmp_path / f"report_{kind}.png"))
            shutil.copy(tmp_path / f"report_{kind}.png", out / f"screenshot_{kind}.png")
        errors = [e for e in d.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
    finally:
        d.quit()


def test_an_interrupted_reproduce_keeps_its_finished_runs_and_points(tmp_path):
    """Ctrl-C in the middle of a sweep: the runs before it are kept whole, the sweep's
    finished points in its partial file; the same call goes on from there."""
    from heavyhaul.report import reproduce

    seen = []

    def stop_in_the_second_sweep(name, done, total):
        if name == "procedure_4e5":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path / "r", "quick", only=["procedure"],
                  progress=stop_in_the_second_sweep)
    runs = tmp_path / "r" / "runs"
    assert len(list(runs.glob("procedure_5e5-*[0-9a-f].nc"))) == 1  # finished, kept
    part = list(runs.glob("procedure_4e5-*.part.nc"))
    assert len(part) == 1  # the interrupted sweep's finished batch
    kept = int((xr.open_dataset(part[0])["status"].values != "not computed").sum())
    assert 0 < kept < 12
    reproduce(tmp_path / "r", "quick", only=["procedure"], on_run=seen.append)
    assert [r.cached for r in seen] == [True, False, False]
    assert not list(runs.glob("*.part.nc"))
    fresh = []
    reproduce(tmp_path / "f", "quick", only=["procedure"], on_run=fresh.append)
    for a, b in zip(seen, fresh):
        assert list(a.result["label"].values) == list(b.result["label"].values)
        np.testing.assert_array_equal(a.result["strobe"].values, b.result["strobe"].values)


def test_a_trend_counts_only_converged_chaos_and_must_hold_row_after_row():
    def rmap(rows, changed=None):
        lab = np.array(rows, dtype=object)
        ds = xr.Dataset({"label": (("y", "x"), lab)},
                        coords={"y": ("y", np.arange(len(rows), dtype=float),
                                      {"parameter": "Mv"}), "x": np.arange(len(rows[0]))})
        if changed is not None:
            ds["label_changed"] = (("y", "x"), np.array(changed))
            ds["label_half_step"] = ds["label"]
        return ds

    up = [["1P", "1P"], ["chaotic", "1P"], ["chaotic", "chaotic"]]
    assert I._trend(rmap(up), "c", +1).verdict == "reproduced"
    assert I._trend(rmap(up), "c", -1).verdict == "not reproduced"
    zigzag = [["chaotic", "1P"], ["1P", "1P"], ["chaotic", "chaotic"]]
    assert I._trend(rmap(zigzag), "c", +1).verdict == "partly"
    # the top row's chaos changes at half the step: without it there is no trend
    unchecked = [[False, False], [False, False], [True, True]]
    assert I._trend(rmap(up, unchecked), "c", +1).verdict == "not reproduced"


def test_a_second_process_takes_the_serial_runs_and_the_sweep_after_an_impact_test(
        monkeypatch, tmp_path):
    from heavyhaul.report import runs as R

    impact, sweep = Run("i", "impact", {}, {"v0": 1.0}), Run("o", "orbit", {}, {"values": [1]})
    other = Run("p", "orbit", {}, {"values": [2]})
    follow = Run("c", "orbit", {}, {"values": [3], "seed": "continue"})
    branch = Run("b", "continuation", {}, {"param": "Cc"})
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert R.plan_beside([impact, sweep, other, follow, branch], tmp_path) == [sweep, follow,
                                                                               branch]
    assert R.plan_beside([sweep, impact, other, follow], tmp_path) == [follow]
    assert R.plan_beside([impact, sweep, other], tmp_path) == [sweep]
    assert R.plan_beside([impact, sweep], tmp_path) == [sweep]  # beside the impact test
    assert R.plan_beside([follow, branch], tmp_path) == []  # nothing left to run beside them
    assert R.plan_beside([impact], tmp_path) == []
    checked = Run("k", "orbit", {}, {"values": [4], "seed": "continue", "check_step": True})
    assert R.plan_beside([sweep, checked, follow], tmp_path) == [follow]  # two cores already
    (tmp_path / f"c-{follow.key()}.nc").touch()
    assert R.plan_beside([sweep, other, follow], tmp_path) == []  # cached: loaded here
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert R.plan_beside([impact, sweep, other, follow, branch], tmp_path) == []


class _Proc:
    """A stand-in for the second process: done at once."""

    def poll(self):
        return 0


def test_reproduce_waits_for_the_second_process_and_loads_its_runs(monkeypatch, tmp_path):
    import heavyhaul.report as rep

    log = []
    claims = tmp_path / "claims"
    claims.mkdir()
    monkeypatch.setattr(rep, "start_beside", lambda mode, runs, folder, then: (
        log.append("start " + ",".join(r.name for r in runs)) or (_Proc(), None, claims)))
    monkeypatch.setattr(rep, "await_ready", lambda second: log.append("ready"))
    monkeypatch.setattr(rep, "stop_beside",
                        lambda second, interrupted: log.append(f"stop {interrupted}"))
    monkeypatch.setattr(rep, "_await", lambda proc, runs, folder, progress: log.append(
        "wait" if (claims / R.DONE).exists() else "wait, not said"))  # it may take all cores

    def execute(run, folder, progress=None):
        log.append(run.name)
        run.result = "done"
        if run.name == "cascade_cc":
            raise RuntimeError("stop")

    monkeypatch.setattr(rep, "execute", execute)
    with pytest.raises(RuntimeError, match="stop"):
        rep.reproduce(tmp_path, "quick", only=["gears", "omega", "cascade"])
    assert log == ["start omega_default,cascade_cc", "impact_printed", "impact_mt2", "ready",
                   "omega_envelope", "wait", "omega_default", "cascade_cc", "stop False"]
    log.clear()
    for f in claims.iterdir():
        f.unlink()
    (claims / "omega_envelope").touch()  # the second process has taken it, from the end
    env = next(r for s in I.sections() if s.key == "omega" for r in s.runs("quick")
               if r.name == "omega_envelope")
    (tmp_path / "runs").mkdir(exist_ok=True)
    (tmp_path / "runs" / f"omega_envelope-{env.key()}.nc").touch()  # it had it cached
    said = []
    with pytest.raises(Exception):  # the report's build has no real runs: stop there
        rep.reproduce(tmp_path, "quick", only=["gears", "omega"],
                      on_run=lambda r: said.append((r.name, r.cached)))
    assert log == ["start omega_default", "impact_printed", "impact_mt2", "ready", "wait",
                   "omega_default", "omega_envelope", "stop False"]
    assert said[-2:] == [("omega_default", False), ("omega_envelope", True)]
    log.clear()
    for f in claims.iterdir():
        f.unlink()

    def interrupted(run, folder, progress=None):
        log.append(run.name)
        raise KeyboardInterrupt

    monkeypatch.setattr(rep, "execute", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rep.reproduce(tmp_path, "quick", only=["gears", "omega"])
    assert log == ["start omega_default", "impact_printed", "stop True"]  # it keeps its part


def test_the_second_process_takes_every_thread_once_this_one_has_no_runs_left(tmp_path):
    import numba

    from heavyhaul.report import runs as R

    n, was = numba.config.NUMBA_NUM_THREADS, numba.get_num_threads()
    if n < 2:
        pytest.skip("one Numba thread")
    try:
        numba.set_num_threads(1)
        R.widen(tmp_path)
        assert numba.get_num_threads() == 1  # this process still runs: one core each
        R.done_here(tmp_path)
        R.widen(tmp_path)
        assert numba.get_num_threads() == n
    finally:
        numba.set_num_threads(was)


def test_the_second_process_takes_runs_from_the_end_until_one_is_claimed(tmp_path):
    from heavyhaul.report import runs as R

    assert R.claim(tmp_path, "map_ft") and not R.claim(tmp_path, "map_ft")  # once only
    R.claim(tmp_path, "b")  # this process has gone forward to b
    done = []
    R.take_from_end(["a", "b", "c", "d"], tmp_path, done.append)
    assert done == ["d", "c"]


def test_the_second_process_computed_its_runs_without_an_error(report):
    out, _, _ = report
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: no second process")
    log = (out / "runs" / "beside.log").read_text()
    assert "Error" not in log and "Traceback" not in log, log
    assert list((out / "runs").glob("cascade_cc-*.nc"))  # one of its runs, kept there
    assert not list((out / "runs").glob(".beside-ready-*"))  # its signal cleaned up
    assert not list((out / "runs").glob(".claims-*"))  # and its claims


def test_the_sections_built_in_a_second_process_are_the_ones_built_here(
        report, tmp_path, monkeypatch):
    import heavyhaul.report as rep

    out, _, _ = report
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: no second process")
    assert (out / "runs" / "build.log").read_text() == ""  # it built its sections
    assert not list((out / "runs").glob(".build-*"))  # and what it sent was taken
    here = tmp_path / "here"
    shutil.copytree(out / "runs", here / "runs")
    monkeypatch.setattr(rep, "APART", ())  # every section built in this process
    rep.reproduce(here, "quick")
    # all but the line with the report's time, and the runs (all loaded here) as computed
    a, b = ((d / "index.md").read_text().replace(" (cached)", "").splitlines()
            for d in (out, here))
    assert a[:2] + a[3:] == b[:2] + b[3:]
    for sub in ("img", "data"):
        files = sorted(p.name for p in (out / sub).iterdir())
        assert files == sorted(p.name for p in (here / sub).iterdir())
        for f in files:
            assert (out / sub / f).read_bytes() == (here / sub / f).read_bytes(), f


def _runs_copy(report, here):
    """The quick report's folder, and ``here`` with a copy of its runs (skipped with one
    CPU: no second process)."""
    out, _, _ = report
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: no second process")
    shutil.copytree(out / "runs", here / "runs")
    return out, here


def test_a_second_build_process_that_hangs_is_stopped_and_its_sections_built_here(
        report, tmp_path, monkeypatch):
    import heavyhaul.report as rep

    out, here = _runs_copy(report, tmp_path / "hang")
    monkeypatch.setattr(rep, "BUILD", "import time\ntime.sleep(120)\n")  # no answer in time
    monkeypatch.setattr(rep, "BUILD_WAIT_S", 1.0)
    rep.reproduce(here, "quick")
    assert "stopped, its sections built here" in (here / "runs" / "build.log").read_text()
    a, b = ((d / "index.md").read_text().replace(" (cached)", "").splitlines()
            for d in (out, here))
    assert a[:2] + a[3:] == b[:2] + b[3:]  # the same report, every section built here
    assert not list((here / "runs").glob(".build-*"))


def test_a_second_runs_process_that_writes_nothing_is_stopped_and_its_runs_computed_here(
        report, tmp_path, monkeypatch):
    import heavyhaul.report as rep
    from heavyhaul.report import runs as R

    out, here = _runs_copy(report, tmp_path / "stall")
    for name in ("impact_mt2", "procedure_4e5"):  # the second process takes procedure_4e5
        for f in (here / "runs").glob(f"{name}-*.nc"):
            f.unlink()
    # it says its kernels are ready, then hangs
    monkeypatch.setattr(R, "BESIDE", "import pathlib, sys, time\n"
                        "pathlib.Path(sys.argv[3]).touch()\ntime.sleep(120)\n")
    monkeypatch.setattr(rep, "RUNS_STALL_S", 1.0)
    rep.reproduce(here, "quick")
    log = (here / "runs" / "beside.log").read_text()
    assert "stopped, its runs not finished computed here" in log, log
    a, b = (re.sub(r"\b\d+ s( \(cached\))?", "N s", (d / "index.md").read_text()).splitlines()
            for d in (out, here))
    assert a[:2] + a[3:] == b[:2] + b[3:]  # the same report but its times: runs computed here
    assert not list((here / "runs").glob(".claims-*"))


def test_the_warming_process_runs(report):
    # after the quick report the kernels are cached: this is its code, run as it is run
    r = subprocess.run([sys.executable, "-c", "from heavyhaul.report.runs import "
                        "warm_kernels; warm_kernels()"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr


def test_this_process_leaves_a_core_to_the_second_while_it_runs():
    import numba

    import heavyhaul.report as rep

    n = numba.get_num_threads()
    if n < 2:
        pytest.skip("one Numba thread: nothing to leave")

    class Alive:
        code = None

        def poll(self):
            return self.code

    proc = Alive()
    share = rep._Share((proc, None))
    try:
        share()
        assert numba.get_num_threads() == n - 1  # the second process has one
        proc.code = 0
        share()
        assert numba.get_num_threads() == n  # it has ended: all again
    finally:
        share.restore()
    assert numba.get_num_threads() == n


def test_a_continuation_finding_names_its_doublings_and_the_mirror():
    """The report's continuation finding gives the located doublings with their unit and
    whether the branch's orbits are symmetric or come in mirror pairs."""
    import xarray as xr

    from heavyhaul.report.items import branch_found

    br = xr.Dataset({"param": ("point", [3820.0, 3800.0, 3780.0], {"units": "N s/m"}),
                     "asymmetry": ("point", [0.2, 0.3, 1e-9]),
                     "special_kind": ("special", ["period-doubling", "fold"]),
                     "special_param": ("special", [3799.11, 3790.0])},
                    attrs={"param": "Cc", "mirror_flow": 1})
    text = branch_found(br)
    assert "at Cc = 3799.1 N s/m;" in text and "3790" not in text
    assert "1 of 3 points are symmetric orbits (Cc = 3780)" in text
    br.attrs["mirror_flow"] = 0
    assert "no orbit has a mirror image" in branch_found(br)
