"""``heavyhaul compile``: the kernels compiled before the first run (heavyhaul.precompile)."""

import subprocess
import sys

# In a fresh process: compile (or load) what `heavyhaul compile` does, then run every run
# of the quick report at a tiny resolution through the report's own code, and list each
# compiled function that gained a signature after the compile step: one the report would
# still compile on its first run. Whether the disk cache is warm does not matter, a
# function loaded from it gains its signature as one compiled does.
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
from heavyhaul.report.items import sections
from heavyhaul.report.runs import _compute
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
for name in sorted(after):
    new = after[name] - before.get(name, set())
    if new:
        print("NOT PRECOMPILED", name, sorted(new))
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


def test_the_command_says_what_it_compiles_or_loads(tmp_path, monkeypatch):
    from numba.core import config

    from heavyhaul import precompile

    said = []
    done = precompile.compile_kernels(say=said.append)  # cached by now: loads
    assert [w for w, _ in done] == [w for w, *_ in precompile.STEPS]
    assert all(any(line.startswith(f"{verb} {w}") for line in said
                   for verb in ("compiling", "loading")) for w, *_ in precompile.STEPS)
    assert all(precompile.cached(m, f) for _, _, m, f in precompile.STEPS)
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path))  # an empty cache
    assert not any(precompile.cached(m, f) for _, _, m, f in precompile.STEPS)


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
    said = []
    precompile.compile_kernels(say=said.append)
    assert said[0] == "compiling a kernel"
    assert "not cached" in said[-1] and "NUMBA_CACHE_DIR" in said[-1]
    assert _cache._said == before  # the first run's note is left as it was
