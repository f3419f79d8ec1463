"""Would generating only the right-hand side make the core faster?

issue 11 asked that only what depends on the chain's structure be generated. This
benchmark writes, for the paper chain, a module whose ``rhs`` is unrolled for the
structure (literal nodes, offsets and kinds, no loops over ``ch.order``) and binds the
core's own RK4 step, event step and saving loop to it (their source, taken from
``heavyhaul.integrate.kernels`` as it is, not written again). It then times that
against the core, per step, for both switches and both methods, in the same run.

Run: ``.venv/bin/python benchmarks/generated_rhs.py`` (results:
``benchmarks/results/generated_rhs.md``).
"""

from __future__ import annotations

import importlib.util
import inspect
import tempfile
import time
from pathlib import Path

import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.models import elements as el
from heavyhaul.models.chain import build_chain

CALLS = {el.SPRING: "el.spring_force(p, {o}, u, w)",
         el.HARMONIC: "el.harmonic_force(p, {o}, t)",
         el.ENVELOPE: "el.envelope_force(p, {o}, s, {so}, u, w)"}
FROZEN = {el.CONTACT: "contact", el.EQ8: "eq8"}


def rhs_source(pk) -> str:
    """The core's ``rhs`` unrolled for ``pk``'s structure, in the core's order (by kind)."""
    n = len(pk.minv)
    lines = ["@njit(**HOT)", "def rhs(t, y, s, ch, wk, frozen, dy):",
             "    p = ch.p", "    fe = wk.fe", "    minv = ch.minv"]
    for e in sorted(range(len(pk.kind)), key=lambda e: pk.kind[e]):
        k, a, b, o = int(pk.kind[e]), int(pk.a[e]), int(pk.b[e]), int(pk.off[e])
        if k != el.HARMONIC:
            lines += ["    u = " + (f"y[{a}]" if a >= 0 else "0.0") + (f" - y[{b}]" if b >= 0 else ""),
                      "    w = " + (f"y[{n + a}]" if a >= 0 else "0.0")
                      + (f" - y[{n + b}]" if b >= 0 else "")]
        if k in FROZEN:
            f = FROZEN[k]
            lines += ["    if frozen:", f"        fe[{e}] = el.{f}_force(p, {o}, u, w, wk.modes[{e}])",
                      "    else:", f"        fe[{e}] = el.{f}_force_natural(p, {o}, u, w)"]
        else:
            lines.append(f"    fe[{e}] = " + CALLS[k].format(o=o, so=int(pk.soff[e])))
    lines += [f"    dy[{i}] = y[{n + i}]" for i in range(n)]
    for i in range(n):  # the core's sum: element order from zero, then times 1/m
        expr = "0.0"
        for e in range(len(pk.kind)):
            if pk.a[e] == i:
                expr = f"({expr} - fe[{e}])"
            if pk.b[e] == i:
                expr = f"({expr} + fe[{e}])"
        lines.append(f"    dy[{n + i}] = {expr} * minv[{i}]")
    return "\n".join(lines)


def generated(pk, folder: Path):
    src = ["from heavyhaul.integrate import kernels as _k",
           "globals().update({k: v for k, v in vars(_k).items() if not k.startswith('__')})",
           "", rhs_source(pk), ""]
    for f in (K.rk4_step, K.plain_impacts, K.event_step, K.step, K._integrate, K.integrate):
        src += [inspect.getsource(f.py_func), ""]
    path = folder / "rhs_only.py"
    path.write_text("\n".join(src))
    spec = importlib.util.spec_from_file_location("rhs_only", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.integrate


def per_step(f, pk, y0, plan, repeat=9):
    out, ylast, stat = np.empty((1, 4)), np.empty(4), np.zeros(K.STAT_SIZE, dtype=np.int64)
    f(y0, pk.state0(), plan, pk.kernel(), out, ylast, stat)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        f(y0, pk.state0(), plan, pk.kernel(), out, ylast, stat)
        best = min(best, time.perf_counter() - t)
    return best, ylast.copy()


def main():
    print(f"{'switch':7s} {'method':10s} {'core ns/step':>13s} {'rhs generated':>14s} "
          f"{'speed-up':>9s} {'same bits':>9s}")
    with tempfile.TemporaryDirectory() as tmp:
        for switch in ("sharp", "smooth"):
            P = hh.preset("paper", branch_switch=switch, omega=5.0)
            pk = build_chain(P).pack()
            (Path(tmp) / switch).mkdir()
            gen = generated(pk, Path(tmp) / switch)
            y0 = np.array(P.preset.x0)
            for name in ("rk4", "rk4_event"):
                n = 30_000 if (switch, name) == ("sharp", "rk4_event") else 300_000
                plan = K.plan(0, 1e-4, 0, 1, 1, n, K.METHODS[name], 1.0)
                tc, yc = per_step(K.integrate, pk, y0, plan)
                tg, yg = per_step(gen, pk, y0, plan)
                print(f"{switch:7s} {name:10s} {tc / n * 1e9:13.0f} {tg / n * 1e9:14.0f} "
                      f"{tc / tg:8.2f}x {str(bool(np.array_equal(yc, yg))):>9s}")


if __name__ == "__main__":
    main()
