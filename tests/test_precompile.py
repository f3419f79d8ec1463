"""``heavyhaul compile``: the kernels compiled before the first run (heavyhaul.precompile)."""

import subprocess
import sys

# In a fresh process: compile (or load) what `heavyhaul compile` does, then run every run
# of the quick report at a tiny resolution through the report's own code, and list each
# compiled function that gained a signature after the compile step: one the report would
# still compile on its first run. Whether the disk cache is warm does not matter, a
# function loaded from it gains its signature as one compiled does. The lane modules
# (generated, one per law form) compile in processes of their own: one whose function
# gains a signature counts as precompiled only if it is one of those the compile step
# builds, and only if it was loaded from the cache, not compiled here (that the compile
# step puts them there: the next tests).
SCRIPT = r"""
import sys, tempfile, warnings
from pathlib import Path
import numpy as np
from numba.core.dispatcher import Dispatcher
from heavyhaul.precompile import compile_kernels

def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("heavyhaul"):
            continue
        for attr, f in list(vars(mod).items()):
            if isinstance(f, Dispatcher):
                out[f"{name}.{attr}"] = set(map(str, f.signatures))
    return out

compile_kernels(say=lambda s: None)
from heavyhaul import precompile
from heavyhaul.integrate import kernels as K, lanes
from heavyhaul.report.items import sections
from heavyhaul.report.runs import _compute
lane_entries = set()
for _, params in precompile.LANE_MODELS:
    pk = precompile._lane_model(params).chain.pack()
    mod = lanes.module(pk, dict(lanes.form(pk, pk.p)), K.RK4_EVENT)
    lane_entries.add(mod.__name__.split(".")[1])
before = signatures()
folder = Path(tempfile.mkdtemp())
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    for s in sections():
        for run in s.runs("quick"):
            o = run.options
            if run.kind == "orbit":
                keep = 2
                o["values"] = list(o["values"])[:keep]
                if isinstance(o.get("steps_per_period"), (list, tuple, np.ndarray)):
                    o["steps_per_period"] = list(o["steps_per_period"])[:keep]
                else:
                    o["steps_per_period"] = 300
                o.update(transient=1, record=2)
                o["views"] = min(o.get("views", 2), 1)
            elif run.kind == "regime":
                o["xv"], o["yv"] = o["xv"][:1], o["yv"][:1]
                o.update(transient=1, record=2, steps_per_period=300)
            elif run.kind == "impact":
                o["v0"] = list(o["v0"])[:1]
            _compute(run, folder / f"{run.name}.nc", None)
after = signatures()
lanes_used = set()
for name in sorted(after):
    new = after[name] - before.get(name, set())
    stem = name.split(".")[1] if name.startswith("heavyhaul_kernels.lanes_") else None
    if new and stem:
        lanes_used.add(stem)
    if new and stem not in lane_entries:
        print("NOT PRECOMPILED", name, sorted(new))
for name, mod in list(sys.modules.items()):  # a lane module this process had to compile
    if name.startswith("heavyhaul_kernels.lanes_"):
        for attr, f in list(vars(mod).items()):
            if isinstance(f, Dispatcher) and sum(f.stats.cache_misses.values()):
                print("NOT PRECOMPILED (compiled in the report)", name, attr)
print("lane modules", len(lanes_used))
print("kinds", sorted({r.kind for s in sections() for r in s.runs("quick")}))
"""


def test_heavyhaul_compile_leaves_nothing_for_the_quick_report_to_compile():
    # make setup runs `heavyhaul compile` so that the quick report after installing
    # spends its time on its runs; a kernel left out would compile in the report again
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "NOT PRECOMPILED" not in r.stdout, r.stdout
    kinds = r.stdout.split("kinds", 1)[1]
    assert "orbit" in kinds and "regime" in kinds and "impact" in kinds  # all were run
    assert "lane modules 2" in r.stdout  # the two omega sweeps ran on the lanes


def test_the_command_says_what_it_compiles_or_loads(tmp_path, monkeypatch):
    from numba.core import config

    from heavyhaul import precompile

    said = []
    done = precompile.compile_kernels(say=said.append)  # cached by now: loads
    whats = [w for w, *_ in precompile.STEPS] + [precompile.LANES_WHAT]
    assert [w for w, _ in done] == whats
    assert all(any(line.startswith(f"{verb} {w}") for line in said
                   for verb in ("compiling", "loading")) for w in whats)
    assert all(precompile.cached(m, f) for _, _, m, f in precompile.STEPS)
    assert precompile.lanes_cached()
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path))  # an empty cache
    assert not any(precompile.cached(m, f) for _, _, m, f in precompile.STEPS)
    assert not precompile.lanes_cached()


def test_the_cli_runs_it():
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "compile"], capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert "later runs load these kernels" in r.stdout


def test_a_cache_it_cannot_write_is_said(monkeypatch):
    # a read-only install compiles in memory only: every later run would compile again
    from heavyhaul import precompile
    from heavyhaul.integrate import _cache

    before = _cache._said
    monkeypatch.setattr(precompile, "STEPS", (("a kernel", lambda: None, "kernels", "x"),))
    monkeypatch.setattr(precompile, "cached", lambda module, function: False)
    monkeypatch.setattr(precompile, "lane_module_cold", lambda i: False)
    said = []
    precompile.compile_kernels(say=said.append)
    i = said.index("compiling a kernel")
    assert "not cached" in said[i + 2] and "NUMBA_CACHE_DIR" in said[i + 2]
    assert _cache._said == before  # the first run's note is left as it was


def test_lane_modules_that_fail_to_compile_are_said_and_left_to_their_first_use(monkeypatch):
    from heavyhaul import precompile

    popen = subprocess.Popen

    def failing(args, **kw):  # each lane process dies with its own message
        return popen([sys.executable, "-c", "import sys; sys.exit('no memory for LLVM')"], **kw)

    monkeypatch.setattr(precompile, "STEPS", ())
    monkeypatch.setattr(precompile, "lane_module_cold", lambda i: True)
    monkeypatch.setattr(precompile.subprocess, "Popen", failing)
    said = []
    done = precompile.compile_kernels(say=said.append)
    assert said[0] == f"compiling {precompile.LANES_WHAT}"
    assert "not compiled (they compile on their first use instead): no memory for LLVM" in said[-2]
    assert [w for w, _ in done] == [precompile.LANES_WHAT]


def test_each_lane_kernel_runs_its_point_on_its_lane_module(monkeypatch):
    # the compile step's child processes: each runs one point on the lanes of its model
    from heavyhaul import precompile
    from heavyhaul.integrate import lanes

    ran, sweep = [], lanes.sweep

    def counted(*args):
        done = sweep(*args)
        ran.append(int(done.sum()))
        return done

    monkeypatch.setattr(lanes, "sweep", counted)
    for i in range(len(precompile.LANE_MODELS)):
        ran.clear()
        precompile.lane_kernel(i)
        assert ran == [1]


def test_lane_modules_compiled_but_not_cached_are_said(monkeypatch):
    # the children succeed, yet the cache holds nothing (a read-only cache folder)
    from heavyhaul import precompile

    popen = subprocess.Popen
    monkeypatch.setattr(precompile, "STEPS", ())
    monkeypatch.setattr(precompile, "lane_module_cold", lambda i: True)
    monkeypatch.setattr(precompile, "lanes_cached", lambda: False)
    monkeypatch.setattr(precompile.subprocess, "Popen",
                        lambda args, **kw: popen([sys.executable, "-c", "pass"], **kw))
    said = []
    precompile.compile_kernels(say=said.append)
    assert "not cached" in said[-2] and "NUMBA_CACHE_DIR" in said[-2]


def test_every_report_run_given_lane_min_has_its_lane_module_built():
    # a report run given lane_min (quick or full) runs on the lanes however few its points;
    # its lane module is among those heavyhaul compile builds (rk4_event, the paper preset
    # with the same parameters set), or the report compiles it first (1-3 minutes)
    from heavyhaul import precompile
    from heavyhaul.report.items import sections

    built = [params for _, params in precompile.LANE_MODELS]
    given = [r for mode in ("quick", "full") for s in sections() for r in s.runs(mode)
             if r.options.get("lane_min") is not None]
    assert {r.name for r in given} >= {"omega_default", "omega_envelope"}
    for r in given:
        assert r.preset == "paper" and r.options["integrator"] == "rk4_event", r.name
        assert r.params in built, (r.name, r.params)


def test_looking_up_whether_a_lane_module_is_cold_leaves_its_compile_note(monkeypatch):
    # heavyhaul compile asks before it builds; a run in the same process that then
    # compiles the module still says so
    from heavyhaul import precompile
    from heavyhaul.integrate import lanes

    monkeypatch.setattr(lanes, "_noted", set())
    precompile.lane_module_cold(0)
    assert not lanes._noted
