"""``heavyhaul reproduce``: the paper's analyses rerun, as a report to browse.

:func:`reproduce` runs every section of :mod:`heavyhaul.report.items` at the mode's
resolution (``quick``: minutes, for a first look and CI; ``full``: the report at its
default resolution), each run cached by its inputs under ``<out>/runs``, and writes
``<out>/index.html`` (self-contained: no network; an explorer shows the Poincare map,
phase plane and time history of any point of an orbit diagram or regime map it is
clicked at) with its Markdown twin ``<out>/index.md``. Figures are in ``<out>/img``,
the explorer's data in ``<out>/data``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ParameterError
from .items import Figure, sections
from .runs import (Run, await_ready, claim, computed, done_here, execute, plan_beside,
                   start_beside, stop_beside)

MODES = ("quick", "full")
SECOND = "runs in a second process"  # the progress name of its runs


class Context:
    """What a section's build step draws with: figures and explorer data under ``out``."""

    def __init__(self, out: Path):
        self.out = out
        self.marks: dict[str, list] = {}
        self.explorers: dict[str, dict] = {}
        self._axes: dict[str, dict] = {}

    def figure(self, name: str, draw: Callable) -> str:
        """Draw with ``draw(None)`` (a Figure), keep its first axes' place for the
        explorer, write ``img/<name>``; return the name."""
        import matplotlib.pyplot as plt

        (self.out / "img").mkdir(parents=True, exist_ok=True)
        fig = draw(None)
        fig.savefig(self.out / "img" / name, dpi=110)  # lays the figure out, then draws it
        ax = fig.axes[0]
        b = ax.get_position()  # where the layout put the axes in the saved image
        self._axes[name] = dict(left=b.x0, right=b.x1, top=1 - b.y1, bottom=1 - b.y0,
                                xlim=list(ax.get_xlim()), ylim=list(ax.get_ylim()))
        plt.close(fig)
        return name

    def explorer(self, name: str, run: Run, figure: str) -> str | None:
        """Write ``data/<name>.js``: each point's label, exponent, strobe points and
        views, and where the axes of ``figure`` (drawn by :meth:`figure`) lie; return
        ``name``."""
        ds = run.result
        if "view_t" not in ds:
            return None
        if figure not in self._axes:
            raise ValueError(f"explorer {name!r}: figure {figure!r} has not been drawn")
        regime = "y" in ds.dims
        pts = []
        labels = ds["label"].values
        shape = labels.shape
        for idx in np.ndindex(shape):
            if str(labels[idx]) == "not computed":
                continue
            strobe = ds["strobe"].values[idx]
            vt = ds["view_t"].values[idx]
            vs = ds["view_state"].values[idx]
            ok = np.isfinite(vt)
            changed = bool(ds["label_changed"].values[idx]) if "label_changed" in ds else None
            x = float(ds["x"].values[idx[1]]) if regime else float(ds[ds.attrs["swept"]].values[idx[0]])
            p = dict(x=x, label=str(labels[idx]), lyapunov=_f(ds["lyapunov"].values[idx]),
                     changed=changed, status=str(ds["status"].values[idx]),
                     strobe=[[_f(a), _f(b)] for a, b in strobe[:, [0, strobe.shape[1] // 2]]
                             if math.isfinite(a)],
                     t=[_f(v) for v in vt[ok]],
                     q0=[_f(v) for v in vs[ok, 0]],
                     v0=[_f(v) for v in vs[ok, vs.shape[1] // 2]],
                     q1=[_f(v) for v in vs[ok, 1]] if vs.shape[1] >= 4 else [])
            if regime:
                p["y"] = float(ds["y"].values[idx[0]])
            if "peak_force" in ds:
                p["peak_force"] = _f(ds["peak_force"].values[idx])
            pts.append(p)
        model = run.model()
        n = model.chain.n
        data = dict(name=name, kind="map" if regime else "orbit", axes=self._axes[figure],
                    image=f"img/{figure}", points=pts,
                    x_name=(ds["x"].attrs.get("parameter") if regime else ds.attrs["swept"]),
                    y_name=ds["y"].attrs.get("parameter") if regime else None,
                    coords=["q_0", "qdot_0", "q_1" if n > 1 else ""],
                    command=run.command())
        self.explorers[name] = data
        (self.out / "data").mkdir(parents=True, exist_ok=True)
        (self.out / "data" / f"{name}.js").write_text(
            "window.HH = window.HH || {};\nHH[" + json.dumps(name) + "] = " +
            json.dumps(data, separators=(",", ":")) + ";\n")
        return name

    def history(self, run: Run, j: int, path, periods: int = 4):
        """Time history of point ``j`` of an orbit run: its next periods, from its end
        state (the run's own step and integrator)."""
        from .. import plot as P

        return P.time_history(self._going_on(run, j, periods), path)

    def phase(self, run: Run, j: int, path, periods: int = 8):
        """Phase planes of point ``j`` over its next ``periods`` forcing periods."""
        from .. import plot as P

        sim = self._going_on(run, j, periods)
        return P.phase_planes(sim, path, t_from=float(sim["t"].values[0]))

    @staticmethod
    def _going_on(run: Run, j: int, periods: int):
        from ..analysis.regime import going_on

        ds = run.result
        return going_on(run.model(), ds.attrs["swept"], ds, j, periods,
                        integrator=ds.attrs.get("integrator", "rk4_event"))


def _f(v) -> float | None:
    v = float(v)
    return round(v, 7) if math.isfinite(v) else None


class _Share:
    """This process's Numba threads while the second process runs (on one thread): one
    fewer than all, so that no core runs two threads; all again once it has ended.
    Called before each run and between a sweep's batches."""

    def __init__(self, second):
        import numba

        self.proc = second[0] if second is not None else None
        self.all = numba.get_num_threads()

    def __call__(self):
        import numba

        if self.proc is not None:
            alive = self.proc.poll() is None
            numba.set_num_threads(max(1, self.all - 1) if alive else self.all)

    def restore(self):
        import numba

        numba.set_num_threads(self.all)


# the second process is stopped once nothing under runs/ has changed for this long: its
# sweeps keep a checkpoint there after every batch (a continued sweep after every point),
# and the longest run without one, the full report's continuation, took 119 s on a slow day
RUNS_STALL_S = 1800.0


def _newest(folder: Path) -> int:
    """The newest modification time (ns) among the entries of ``folder``."""
    times = [0]
    for p in folder.iterdir():
        try:
            times.append(p.stat().st_mtime_ns)
        except FileNotFoundError:  # a checkpoint's temporary file, replaced meanwhile
            pass
    return max(times)


def _await(second, beside: list[Run], folder: Path, progress) -> None:
    """Wait for the second process (:func:`start_beside`'s ``second``), saying how many of
    its runs are done. One that has written nothing under ``folder`` for ``RUNS_STALL_S``
    is stopped (said in ``folder/beside.log``); its runs not finished are then computed
    here."""
    name = SECOND + " (" + ", ".join(r.name for r in beside) + ")"
    seen, since = _newest(folder), time.monotonic()
    while second[0].poll() is None:
        if progress:
            progress(name, sum(computed(r, folder) for r in beside), len(beside))
        now = _newest(folder)
        if now != seen:
            seen, since = now, time.monotonic()
        elif time.monotonic() - since > RUNS_STALL_S:
            stop_beside(second, interrupted=False)
            with open(folder / "beside.log", "a") as log:
                log.write(f"the second process had written nothing here for {RUNS_STALL_S:g}"
                          " s: stopped, its runs not finished computed here\n")
            return
        time.sleep(1.0)


def reproduce(out: str | Path = "report", mode: str = "quick",
              progress: Callable[[str, int, int], None] | None = None,
              only: list[str] | None = None,
              on_run: Callable[[Run], None] | None = None) -> Path:
    """Run the paper's analyses (``mode`` ``quick`` or ``full``) and write the report;
    return the path of ``index.html``. ``progress(run_name, done, total)`` reports each
    run's points, ``on_run(run)`` each finished run (its ``seconds``, ``cached``);
    ``only``: section keys to run (default all)."""
    from .write import write

    if mode not in MODES:
        raise ParameterError("mode", f"must be one of {', '.join(MODES)}", mode,
                             "use mode='quick' (minutes) or mode='full'")
    out = Path(out)
    secs = sections()
    keys = [s.key for s in secs]
    if only:
        bad = [k for k in only if k not in keys]
        if bad:
            raise ParameterError("only", f"must name sections ({', '.join(keys)})", bad[0],
                                 f"e.g. only=['{keys[0]}']")
        secs = [s for s in secs if s.key in only]
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context(out)
    t0 = time.perf_counter()
    plan = [(s, r) for s in secs for r in s.runs(mode)]
    # where a core would idle (serial runs, an impact test), a second process computes
    # some runs beside this one, then takes this one's from the end; they are loaded
    # here once it is done
    beside = plan_beside([r for _, r in plan], out / "runs")
    cached = {r.name for _, r in plan if computed(r, out / "runs")}
    here = [r for _, r in plan if all(r is not b for b in beside)]
    second = start_beside(mode, beside, out / "runs", then=here)
    share = _Share(second)
    try:
        waited = second is None
        for r in here:
            if not waited and r.kind != "impact":
                await_ready(second)  # its sweep kernels compiled: none compiled twice
                waited = True
            if second is not None and not claim(second[2], r.name):
                break  # the second process has taken the rest, from the end
            share()
            execute(r, out / "runs", lambda d, n, r=r: share() or (
                progress(r.name, d, n) if progress else None))
            if on_run:
                on_run(r)
        share.restore()
        left = [r for _, r in plan if r.result is None]  # the second process's runs
        if second is not None:
            done_here(second[2])  # nothing left here: it may take every core
            _await(second, left, out / "runs", progress)
        for r in left:  # loaded; computed here where the second process did not finish one
            execute(r, out / "runs",
                    (lambda d, n, r=r: progress(r.name, d, n)) if progress else None)
            r.cached = r.name in cached  # the second process only loaded it, or computed it
            if on_run:
                on_run(r)
    except BaseException as e:
        share.restore()
        if second is not None:
            stop_beside(second, interrupted=isinstance(e, KeyboardInterrupt))
        raise
    if second is not None:
        stop_beside(second, interrupted=False)
    runs_of = {s.key: [r for s2, r in plan if s2 is s] for s in secs}
    build(secs, runs_of, ctx, mode)
    return write(out, mode, secs, time.perf_counter() - t0)


# The sections a second process builds while this one builds the others: the omega
# section draws about half the figures (14 of the quick report's 31; alone 15 s of the
# 30 s of drawing under cProfile, a report with every run cached).
APART = ("omega",)
BUILD = """
import sys
from heavyhaul.report import build_apart
build_apart(sys.argv[1:])
"""


BUILD_WAIT_S = 600.0  # the longest this process waits for the second once its own are built


def _waited(proc, ctx) -> bool:
    """Whether the second process of :func:`build` ended with status 0 within
    ``BUILD_WAIT_S`` of this one's end; one still running then is stopped (and said so in
    ``runs/build.log``)."""
    import subprocess

    try:
        return proc.wait(timeout=BUILD_WAIT_S) == 0
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        with open(ctx.out / "runs" / "build.log", "a") as log:
            log.write(f"the second process had not finished {BUILD_WAIT_S:g} s after this "
                      "one's sections: stopped, its sections built here\n")
        return False


def build(secs, runs_of, ctx, mode) -> None:
    """Each section's figures, findings and tables (its build step), the cascade first (its
    continuation marks the omega x Cc map). With two CPUs or more the sections of
    :data:`APART` are built at the same time in a second process (:func:`build_apart`,
    from the runs as kept under ``runs``), where this process builds others too; one it did
    not build (its errors in ``runs/build.log``; it is stopped ``BUILD_WAIT_S`` after this
    process has built its own) is built here."""
    import os
    import pickle
    import subprocess
    import sys

    order = sorted(secs, key=lambda s: s.key != "cascade")
    apart = [s for s in order if s.key in APART] if (os.cpu_count() or 1) >= 2 else []
    if len(apart) == len(order):
        apart = []  # nothing to build here beside it
    proc = None
    got = ctx.out / "runs" / f".build-{os.getpid()}.pkl"
    if apart:
        got.parent.mkdir(parents=True, exist_ok=True)
        got.unlink(missing_ok=True)
        with open(ctx.out / "runs" / "build.log", "w") as log:
            proc = subprocess.Popen([sys.executable, "-c", BUILD, mode, str(ctx.out), str(got),
                                     *[s.key for s in apart]],
                                    stdout=subprocess.DEVNULL, stderr=log)
    try:
        for s in order:
            if s not in apart:
                s.figures, s.findings, s.tables = s.build(runs_of[s.key], ctx)
                s.ran = runs_of[s.key]
        if proc is not None:
            parts = pickle.loads(got.read_bytes()) if _waited(proc, ctx) and got.exists() else {}
        for s in apart:
            if s.key in parts:  # its figures name this process's runs again
                s.figures, s.findings, s.tables = parts[s.key]
                for f in s.figures:
                    f.runs = [runs_of[s.key][i] for i in f.runs]
            else:
                s.figures, s.findings, s.tables = s.build(runs_of[s.key], ctx)
            s.ran = runs_of[s.key]
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        got.unlink(missing_ok=True)


def build_apart(argv: list[str]) -> None:
    """The second process of :func:`build`: ``mode out file key ...``. It loads each
    section's runs (all computed: one that is not ends it, and this process builds that
    section), builds it, and pickles ``{key: (figures, findings, tables)}`` to ``file``,
    a figure's runs given as their places in the section's runs."""
    import pickle

    mode, out, file, *keys = argv
    out = Path(out)
    ctx = Context(out)
    parts = {}
    for s in sections():
        if s.key not in keys:
            continue
        runs = s.runs(mode)
        for r in runs:
            if not computed(r, out / "runs"):
                raise SystemExit(f"build_apart: run {r.name} of section {s.key} is not computed")
            execute(r, out / "runs")
        figs, finds, tables = s.build(runs, ctx)
        for f in figs:
            f.runs = [next(i for i, r in enumerate(runs) if r is q) for q in f.runs]
        parts[s.key] = (figs, finds, tables)
    Path(file).write_bytes(pickle.dumps(parts))


__all__ = ["reproduce", "build", "MODES", "Figure"]
