"""The report's runs: each cached by its inputs, with the command that makes it.

A run is one call of a heavyhaul analysis (``orbit_diagram``, ``regime_map``,
``impact_test``, ``continue_orbit``) with named settings. Its result is kept in
``<report>/runs/<name>-<key>.nc``, the key a hash of the call, its settings, the
heavyhaul version and the numerical sources: a second ``reproduce`` loads what it
has and computes only what changed. Each run also knows the ``heavyhaul`` command
that computes the same result, which the report prints under its figure.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..errors import recorded_warnings

# The settings the report calls $E in the docs: the envelope gear with the printed
# brackets as envelopes, no solid stop, contact damping lowered to about 0.5 % of
# critical (docs/phenomena.md).
ENVELOPE = {"gear_model": "envelope", "buffer.travel": 1.0, "Cc": 2e3}


@dataclass
class Run:
    """One analysis call: ``kind`` (orbit, regime, impact, continuation), the preset and
    its parameters, and the call's options."""
    name: str
    kind: str
    params: dict[str, Any]
    options: dict[str, Any]
    preset: str = "paper"
    result: xr.Dataset | None = None
    seconds: float = math.nan
    cached: bool = False

    def key(self) -> str:
        from .. import __version__
        from ..integrate._cache import sources_digest

        text = json.dumps([self.kind, self.preset, self.params, _plain(self.options),
                           __version__, sources_digest(), _package_digest()], sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    def command(self) -> str:
        """The ``heavyhaul`` command that computes this run."""
        sets = " ".join(f"--set {k}={_num(v)}" for k, v in self.params.items())
        pre = f"--preset {self.preset} " if self.preset != "paper" else ""
        o = self.options
        common = _flags(o, ("transient", "record", "steps_per_period", "integrator"))
        if self.kind == "orbit":
            vals = o["values"]
            span = _span(vals)
            extra = " --check-step" if o.get("check_step") else ""
            extra += f" --kernel {o['kernel']}" if o.get("kernel") else ""
            extra += f" --lane-min {o['lane_min']}" if o.get("lane_min") else ""
            extra += f" --x0 {','.join(_num(v) for v in o['x0'])}" if o.get("x0") else ""
            extra += f" --seed {o['seed']} --direction {o.get('direction', 'up')}" \
                if o.get("seed", "fixed") != "fixed" else ""
            return (f"heavyhaul orbit-diagram {pre}{sets} --param {o['param']} {span}"
                    f" {common}{extra}").replace("  ", " ")
        if self.kind == "regime":
            x = f"--x {o['x']}={_num(o['xv'][0])}:{_num(o['xv'][-1])}:{len(o['xv'])}"
            y = f"--y {o['y']}={_num(o['yv'][0])}:{_num(o['yv'][-1])}:{len(o['yv'])}"
            extra = " --check-step" if o.get("check_step") else ""
            return f"heavyhaul regime-map {pre}{sets} {x} {y} {common}{extra}".replace("  ", " ")
        if self.kind == "impact":
            speeds = ",".join(_num(v) for v in o["v0"])
            return (f"heavyhaul impact-test {pre}{sets} --v0 {speeds} --target "
                    f"{o.get('target', 'wagon')}").replace("  ", " ")
        if self.kind == "continuation":
            extra = "".join(f" --{k.replace('_', '-')} {_num(o[k])}"
                            for k in ("steps_per_period", "locate_tol") if k in o)
            return (f"heavyhaul continue {pre}{sets} --from {o['param']}={_num(o['start'])} "
                    f"--to {_num(o['stop'])} --switch --max-period {o['max_period']} "
                    f"--transient {o['transient']}{extra}").replace("  ", " ")
        raise ValueError(self.kind)

    def model(self):
        from ..model import as_model
        from ..params import Params

        return as_model(Params(self.preset, {k: str(v) for k, v in self.params.items()}))


def _num(v) -> str:
    """``v`` as short as it reads back exactly (4.5666... whole: the command reruns the
    run's own values)."""
    if isinstance(v, str):
        return v
    short = f"{float(v):g}"
    return short if float(short) == float(v) else repr(float(v))


def _span(vals) -> str:
    vals = np.asarray(vals, dtype=float)
    if len(vals) > 2 and np.allclose(np.diff(vals), vals[1] - vals[0]):
        return f"--range {_num(vals[0])}:{_num(vals[-1])} --n {len(vals)}"
    return "--values " + ",".join(_num(v) for v in vals)


def _flags(o, keys) -> str:
    out = []
    for k in keys:
        v = o.get(k)
        if v is None or (k == "integrator" and v == "rk4_event"):
            continue
        if isinstance(v, (list, tuple, np.ndarray)):
            continue  # per-point steps: in the caption instead
        out.append(f"--{k.replace('_', '-')} {v}")
    return " ".join(out)


def _plain(o):
    if isinstance(o, dict):
        return {k: _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, np.ndarray)):
        return [_plain(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return o


_DIGEST: list[str] = []


def _package_digest() -> str:
    """A hash of the analysis and integration sources: a changed algorithm recomputes."""
    if not _DIGEST:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha1()
        for sub in ("analysis", "integrate", "models", "sweep"):
            for p in sorted((root / sub).glob("*.py")):
                h.update(p.read_bytes())
        for p in ("simulation.py", "model.py", "params.py", "gears.py"):
            h.update((root / p).read_bytes())
        _DIGEST.append(h.hexdigest()[:12])
    return _DIGEST[0]


def warm_kernels() -> None:
    """Compile the orbit sweeps' kernels (``sections.sweep``, ``kernels.element_kinematics``)
    into Numba's cache with one tiny sweep: what the second process (:func:`start_beside`)
    does first where they are not cached yet."""
    import warnings

    from ..precompile import sweep_kernels

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep_kernels()


READY_WAIT_S = 600.0  # the longest this process waits for those kernels (then stops it)
BESIDE = """
import sys
from heavyhaul.report.runs import beside_main
beside_main(sys.argv[1:])
"""


def computed(run: Run, folder: Path) -> bool:
    return (folder / f"{run.name}-{run.key()}.nc").exists()


def serial(run: Run) -> bool:
    """A run that keeps one core busy whatever the machine has: a continuation, a sweep
    that follows its attractor (seed ``continue``) without the step check (with it, the
    check runs in a process of its own: ``heavyhaul.sweep.beside``)."""
    return run.kind == "continuation" or (run.kind == "orbit"
                                          and run.options.get("seed") == "continue"
                                          and not run.options.get("check_step"))


def plan_beside(runs: list[Run], folder: Path) -> list[Run]:
    """The runs (of ``runs``, in their order) that a second process computes while this
    one computes the others, where a core would otherwise idle: every serial run, and the
    first sweep where an impact test (one core) comes before it. None with one CPU, and
    none where nothing would be left here to run beside them; cached runs stay here."""
    import os

    todo = [r for r in runs if not computed(r, folder)]
    if (os.cpu_count() or 1) < 2:
        return []
    beside = [r for r in todo if serial(r)]
    first = next((i for i, r in enumerate(todo) if r.kind != "impact"), None)
    if (first is not None and any(r.kind == "impact" for r in todo[:first])
            and not serial(todo[first])):
        beside.insert(0, todo[first])
    if len(beside) == len(todo):
        return []
    return beside


def start_beside(mode: str, beside: list[Run], folder: Path, then: list[Run] = ()):
    """Start the second process on ``beside`` (runs of the report in ``mode``), on one
    Numba thread until this process has no runs left (then on all, :func:`widen`): it
    compiles the sweep kernels where they are cold, says so (a file),
    then computes and keeps each run under ``folder`` as :func:`execute` does; after
    them it takes runs of ``then`` (this process's, in its order) from the end, each
    one that this process has not claimed yet (:func:`claim`), so that both end
    together. Returns ``(process, ready file, claims folder)``, or None for no runs. Its
    errors go to ``folder/beside.log``; a run it did not finish is computed here
    afterwards."""
    import os
    import subprocess
    import sys

    if not beside:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    ready = folder / f".beside-ready-{os.getpid()}"
    ready.unlink(missing_ok=True)
    claims = folder / f".claims-{os.getpid()}"
    claims.mkdir(exist_ok=True)
    with open(folder / "beside.log", "w") as log:
        proc = subprocess.Popen([sys.executable, "-c", BESIDE, mode, str(folder), str(ready),
                                 str(claims), *[r.name for r in beside], "--",
                                 *[r.name for r in then]],
                                stdout=subprocess.DEVNULL, stderr=log)
    return proc, ready, claims


DONE = ".done-here"  # in the claims folder: this process has no runs left


def done_here(claims: Path) -> None:
    """Say that this process has no runs left: the second may use every Numba thread."""
    (claims / DONE).touch()


def widen(claims: Path) -> None:
    """In the second process, before each run and between a sweep's batches: every
    Numba thread once this process has no runs left (:func:`done_here`), one until then."""
    import numba

    if numba.get_num_threads() == 1 and (claims / DONE).exists():
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def claim(claims: Path, name: str) -> bool:
    """Claim run ``name`` for this process: True once, for the first process to ask."""
    import os

    try:
        os.close(os.open(claims / name, os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return False
    return True


def take_from_end(names: list[str], claims: Path, compute) -> None:
    """``compute`` each of ``names`` from the last back, while this process is first to
    claim it: the first one the other has claimed ends it (the other goes forward)."""
    for name in reversed(names):
        if not claim(claims, name):
            return
        compute(name)


def beside_main(argv: list[str]) -> None:
    """The second process: ``mode folder ready claims name ... -- name ...``. It runs on
    one Numba thread (this process keeps the other cores) until this process has no runs
    left."""
    import numba

    from ..integrate import sections as S
    from ..integrate._cache import cold
    from .items import sections

    numba.set_num_threads(1)
    mode, folder, ready, claims, *names = argv
    k = names.index("--")
    own, then = names[:k], names[k + 1:]
    claims = Path(claims)
    if cold(S.__file__):
        warm_kernels()
    Path(ready).touch()
    runs = {r.name: r for s in sections() for r in s.runs(mode)}

    def run(name):
        widen(claims)
        execute(runs[name], Path(folder), lambda d, n: widen(claims))

    for name in own:
        run(name)
    take_from_end(then, claims, run)


def await_ready(beside) -> None:
    """Wait until the second process has the sweep kernels compiled (or has ended; at
    most ``READY_WAIT_S``, then it is stopped and this process computes its runs)."""
    proc, ready, _ = beside
    t0 = time.perf_counter()
    while not ready.exists() and proc.poll() is None:
        if time.perf_counter() - t0 > READY_WAIT_S:
            stop_beside(beside, interrupted=False)
            return
        time.sleep(0.1)


def stop_beside(beside, interrupted: bool) -> None:
    """End the second process: after Ctrl-C let it keep what it has (it was interrupted
    too, or is now), else stop it at once."""
    import signal
    import subprocess

    import shutil

    proc, ready, claims = beside
    try:
        if proc.poll() is None:
            if interrupted:
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.send_signal(signal.SIGINT)
                    try:
                        proc.wait(timeout=60)
                    except subprocess.TimeoutExpired:
                        pass
            if proc.poll() is None:
                proc.kill()
            proc.wait()
    finally:
        ready.unlink(missing_ok=True)
        shutil.rmtree(claims, ignore_errors=True)


def execute(run: Run, folder: Path, progress=None) -> Run:
    """Load ``run`` from ``folder`` if it was computed with the same inputs, else compute
    and keep it (a regime map keeps its finished rows as it goes)."""
    from ..results import load, save

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{run.name}-{run.key()}.nc"
    if path.exists():
        ds = load(path)
        if ds.attrs.get("complete", 1):
            run.result, run.seconds, run.cached = ds, float(ds.attrs["run_seconds"]), True
            return run
    t0 = time.perf_counter()
    # checkpoints of a sweep go beside it: only a finished run has the run's own name
    part = path.with_suffix(".part.nc")
    with recorded_warnings() as caught:
        ds = _compute(run, part, progress)
    said = list(dict.fromkeys(str(w.message) for w in caught))
    ds.attrs["run_warnings"] = "\n".join(said)
    if not ds.attrs.get("complete", 1):  # a sweep stopped by Ctrl-C returns what it has
        save(ds, part)
        raise KeyboardInterrupt
    run.seconds = time.perf_counter() - t0 + float(ds.attrs.get("run_seconds_before", 0.0))
    ds.attrs["run_seconds"] = run.seconds
    ds.attrs["report_command"] = run.command()
    save(ds, path)
    part.unlink(missing_ok=True)
    run.result = ds
    return run


def _compute(run: Run, path: Path, progress) -> xr.Dataset:
    """Compute ``run``, writing a sweep's checkpoints to ``path`` and resuming from a
    partial file there."""
    import heavyhaul as hh
    from ..results import load, save

    o = dict(run.options)
    model = run.model()
    if run.kind == "orbit":
        from ..analysis.regime import point_views

        param, values, views = o.pop("param"), o.pop("values"), o.pop("views", 2)
        resume = load(path) if path.exists() else None  # an interrupted run's points
        ds = hh.orbit_diagram(model, param, values, progress=progress, resume=resume,
                              checkpoint=lambda d: save(d, path), **o)
        if views:  # each point run on from its end state: the explorer's views
            peak, vt, vs = point_views(model, param, ds, views, o.get("integrator", "rk4_event"))
            ds["peak_force"] = (param, peak, {"units": "N"})
            ds["view_t"] = ((param, "view"), vt, {"units": "s"})
            ds["view_state"] = ((param, "view", "state"), vs)
        return ds
    if run.kind == "regime":
        x, xv, y, yv = o.pop("x"), o.pop("xv"), o.pop("y"), o.pop("yv")
        resume = None
        if path.exists():
            old = load(path)
            if not old.attrs.get("complete", 1):
                resume = old
        return hh.regime_map(model, x, xv, y, yv, progress=progress, resume=resume,
                             checkpoint=lambda d: save(d, path), **o)
    if run.kind == "impact":
        return hh.impact_test(model.params, o["v0"], target=o.get("target", "wagon"))
    if run.kind == "continuation":
        return hh.continue_orbit(model, o["param"], o["start"], o["stop"], switch=True,
                                 max_period=o["max_period"], transient=o["transient"],
                                 locate_tol=o.get("locate_tol"),
                                 steps_per_period=o.get("steps_per_period"))
    raise ValueError(run.kind)
