"""The plain-RK4 accelerator: small stateless chains with the state in registers.

Every method runs in the one generic core (:mod:`heavyhaul.integrate.kernels`,
:mod:`heavyhaul.integrate.sections`). For plain RK4 on a small chain without
element state this module writes, per structure, a Python module whose RK4 loop
keeps the state in scalar locals and calls each element's force law with its
kind and nodes as literals; the parameters stay a run-time array, so a
parameter change never recompiles. It is the one place a loop exists twice,
kept because it measured 2.6x faster per step than the generic core on the
paper chain (benchmarks/bench.py) while its first call grows as N^2.1 and fails
beyond about 20 masses (benchmarks/results/compile_scaling.md): the drivers use
it up to ``MAX_MASSES`` masses, and tests hold it to the generic core. Its
``integrate`` and ``sweep`` take the core's bundles and write the core's layouts
(the constants of ``kernels`` and ``sections``, not numbers), so either is a
drop-in for the other.

The generated loop lets LLVM fuse multiply-adds (``fastmath={"contract"}``),
as GCC does by default for the C baseline; results then differ from the
generic kernel in the last bits (a test bounds it on a short horizon).

The files live in ``$HEAVYHAUL_CACHE_DIR`` (default ``~/.cache/heavyhaul``)
under a name that hashes the structure and the generator's version, and Numba
caches their machine code beside them, so a new process reuses both.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from pathlib import Path

from ..models import elements as el
from . import kernels as K
from . import laws
from . import sections as S
from ._cache import sources_digest
from .sections import MERGED

GENERATOR_VERSION = 15
MAX_MASSES = 6  # larger chains run in the generic core (compile time)


def cache_dir() -> Path:
    root = os.environ.get("HEAVYHAUL_CACHE_DIR") or Path.home() / ".cache" / "heavyhaul"
    return Path(root) / "kernels"


def structure(pk) -> tuple:
    """The compile-time part of a packed chain: mass count, element kinds, nodes, offsets."""
    return (len(pk.minv), tuple((int(k), int(a), int(b), int(o))
                                for k, a, b, o in zip(pk.kind, pk.a, pk.b, pk.off)))


def _seq(prefix: str, m: int) -> str:
    """``prefix0, prefix1, ...``: one name per state slot."""
    return ", ".join(f"{prefix}{i}" for i in range(m))


def _between(a: int, b: int, name) -> str:
    """``name(a) - name(b)``: an element's elongation from nodes a, b (-1: the ground)."""
    return " - ".join(([name(a)] if a >= 0 else ["0.0"]) + ([name(b)] if b >= 0 else []))


def _rhs(n: int, elems) -> list[str]:
    """``rhs`` (the forces with kinds, nodes and offsets as literals) and ``check``."""
    m = 2 * n
    ys = [f"y{i}" for i in range(m)]
    Y = _seq("y", m)

    def uw(a, b):
        return _between(a, b, lambda i: f"y{i}"), _between(a, b, lambda i: f"y{n + i}")

    body = []
    acc = {i: [] for i in range(n)}
    checks = []
    # Elements whose force needs no library call (contact with the printed friction,
    # spring) are evaluated first: 3-4 % faster per step on the paper chain than index
    # order (benchmarks/bench.py). The sums keep index order: results do not change.
    cheap_first = sorted(range(len(elems)), key=lambda e: elems[e][0] in (el.EQ8, el.HARMONIC))
    for e in cheap_first:
        k, a, b, o = elems[e]
        u, w = uw(a, b)
        body.append(f"    u{e} = {u}")
        body.append(f"    w{e} = {w}")
        names = {"o": str(o), "u": f"u{e}", "w": f"w{e}"}
        call = re.sub(r"\b[ouw]\b", lambda m: names[m.group()], el.one_pass_law(k))
        body.append(f"    f{e} = {call}")
    for e, (k, a, b, o) in enumerate(elems):
        u, w = uw(a, b)
        if a >= 0:
            acc[a].append(f"- f{e}")
        if b >= 0:
            acc[b].append(f"+ f{e}")
        if k != el.HARMONIC:
            checks.append(f"abs({u}) <= u_bound")
    body += [f"    a{i} = (0.0 {' '.join(acc[i])}) * minv[{i}]" for i in range(n)]
    ret = ", ".join([f"y{n + i}" for i in range(n)] + [f"a{i}" for i in range(n)])
    finite = " and ".join(f"{y} - {y} == 0.0" for y in ys)
    bounded = " and ".join(checks) or "True"
    return [
        '@njit(inline="always")',
        f"def rhs(p, minv, t, {Y}):",
        *body,
        f"    return {ret}",
        "",
        "",
        '@njit(inline="always")',
        f"def check(u_bound, {Y}):",
        f"    if not ({finite}):",
        "        return 1",
        f"    if not ({bounded}):",
        "        return 2",
        "    return 0",
        "",
        "",
    ]


def _contact(m: int, contact) -> tuple[list[str], list[str]]:
    """The impact test inside the period loop and ``locate`` (its bisection on the step's
    Hermite interpolant) for the first contact element, or nothing without one."""
    if not contact:
        return [], []
    _, a, b, o = contact[0]
    Y, Z, K1 = _seq("y", m), _seq("z", m), _seq("k1_", m)

    def herm(i):
        return f"herm(th, h, y{i}, k1_{i}, z{i}, f1_{i})"

    impacts = [
        "        if rec:",
        f"            d = p[{o + el.C_D}]",
        f"            uc0 = {_between(a, b, lambda i: f'y{i}')}",
        f"            uc1 = {_between(a, b, lambda i: f'z{i}')}",
        "            if uc0 - d < 0.0 <= uc1 - d:",
        f"                locate(p, minv, t, h, 1.0, d, {Y}, {K1}, {Z}, rt, ry, rs, cnt)",
        "            elif -uc0 - d < 0.0 <= -uc1 - d:",
        f"                locate(p, minv, t, h, -1.0, d, {Y}, {K1}, {Z}, rt, ry, rs, cnt)",
    ]
    locate = [
        FLAGS,
        f"def locate(p, minv, t, h, side, d, {Y}, {K1}, {Z}, rt, ry, rs, cnt):",
        '    """Record a contact entry inside the step (rare: kept out of the hot loop)."""',
        f"    {_seq('f1_', m)} = rhs(p, minv, t + h, {Z})",
        "    lo = 0.0",
        "    hi = 1.0",
        "    for _ in range(52):",
        "        th = 0.5 * (lo + hi)",
        f"        if side * ({_between(a, b, herm)}) - d < 0.0:",
        "            lo = th",
        "        else:",
        "            hi = th",
        "    th = hi",
        "    if cnt[0] < rt.shape[0]:",
        "        c = cnt[0]",
        "        rt[c] = t + th * h",
        "        rs[c] = side",
        *[f"        ry[c, {i}] = {herm(i)}" for i in range(m)],
        "        cnt[0] = c + 1",
        "    else:",
        "        cnt[1] += 1",
        "",
        "",
    ]
    return impacts, locate


def _step(m: int, ind: int, src: str, dst: str, k1: str) -> list[str]:
    """RK4 step of the state named src0.. into dst0.., first stage into k1.., indented
    by ``ind``."""
    pad = " " * ind
    names = [f"{src}{i}" for i in range(m)]
    f = "rhs(p, minv, "

    def st(c, kk):
        return ", ".join(f"{x} + {c} * {kk}{i}" for i, x in enumerate(names))

    return [
        f"{pad}{_seq(k1, m)} = {f}t, {', '.join(names)})",
        f"{pad}{_seq('k2_', m)} = {f}t + 0.5 * h, {st('0.5 * h', k1)})",
        f"{pad}{_seq('k3_', m)} = {f}t + 0.5 * h, {st('0.5 * h', 'k2_')})",
        f"{pad}{_seq('k4_', m)} = {f}t + h, {st('h', 'k3_')})",
        *[f"{pad}{dst}{i} = {src}{i} + h / 6.0 * ({k1}{i} + 2.0 * (k2_{i} + k3_{i}) + k4_{i})"
          for i in range(m)],
    ]


def _integrate_fn(m: int, name: str, advance: list[str]) -> list[str]:
    """The saving loop of ``kernels.integrate`` (same arguments), ``advance`` the step."""
    Y, Z = _seq("y", m), _seq("z", m)
    return [
        FLAGS,
        f"def {name}(y, s, plan, ch, out, ylast, stat):",
        '    """Generated twin of heavyhaul.integrate.kernels.integrate (plain RK4)."""',
        "    minv, p, h, s0, u_bound = ch.minv, ch.p, plan.h, plan.step0, plan.u_bound",
        "    n_skip, n_save, save_every, n_tail = (plan.n_skip, plan.n_save, plan.save_every,",
        "                                          plan.n_tail)",
        f"    {Y} = {', '.join(f'y[{i}]' for i in range(m))}",
        "    stat[:] = 0",
        "    step_i = 0",
        "    for j in range(n_save + 1):",
        "        if j == 0:",
        "            count = n_skip",
        "        elif j < n_save:",
        "            count = save_every",
        "        else:",
        "            count = n_tail",
        "        for _ in range(count):",
        "            t = (s0 + step_i) * h",
        *advance,
        "            step_i += 1",
        f"            st = check(u_bound, {Z})",
        "            if st != 0:",
        f"                stat[{K.S_STATUS}] = st",
        f"                stat[{K.S_STEP}] = step_i",
        *[f"                ylast[{i}] = y{i}" for i in range(m)],
        "                return",
        f"            {Y} = {Z}",
        "        if j < n_save:",
        *[f"            out[j, {i}] = y{i}" for i in range(m)],
        f"            stat[{K.S_NSAVED}] = j + 1",
        *[f"    ylast[{i}] = y{i}" for i in range(m)],
        f"    stat[{K.S_STEP}] = step_i",
        "",
        "",
    ]


def _orbit_fn(m: int, name: str, setup, advance, twin, finish, recording) -> list[str]:
    """The period loop of ``sections.orbit_point`` (same arguments): strobe, twin
    renormalisation."""
    Y, Z, Q = _seq("y", m), _seq("z", m), _seq("q", m)
    return [
        FLAGS,
        f"def {name}(y, op, ch, out):",
        '    """Generated twin of heavyhaul.integrate.sections.orbit_point (plain RK4)."""',
        "    minv, p, h, n_per, n_pre = ch.minv, ch.p, op.h, op.n_per, op.n_pre",
        "    n_trans, n_rec, u_bound, d0 = op.n_trans, op.n_rec, op.u_bound, op.d0",
        "    strobe, rt, ry, rs, res, lam, yend = (out.strobe, out.rt, out.ry, out.rs, out.res,",
        "                                          out.lam, out.yend)",
        f"    {Y} = {', '.join(f'y[{i}]' for i in range(m))}",
        f"    {Q} = {Y}",
        "    q0 += d0",
        *setup,
        "    res[:] = 0",
        "    lam[0] = math.nan",
        "    acc = 0.0",
        "    total = n_pre + (n_trans + n_rec) * n_per",
        "    k = -1 if n_pre > 0 else 0",
        "    left = n_pre if n_pre > 0 else n_per",
        f"    {recording}",
        "    for step_i in range(total):",
        "        t = step_i * h",
        *advance,
        "        if d0 > 0:",
        *twin,
        f"        st = check(u_bound, {Z})",
        "        if st != 0:",
        f"            res[{S.P_STATUS}] = st",
        f"            res[{S.P_STEP}] = step_i + 1",
        "            break",
        f"        {Y} = {Z}",
        "        left -= 1",
        "        if left == 0:",
        "            if k >= n_trans:",
        *[f"                strobe[k - n_trans, {i}] = y{i}" for i in range(m)],
        "            if d0 > 0:",
        f"                dist = math.sqrt({' + '.join(f'(q{i} - y{i}) ** 2' for i in range(m))})",
        "                if not (dist < 1e300):",
        f"                    res[{S.P_STATUS}] = {K.NONFINITE}",
        f"                    res[{S.P_STEP}] = step_i + 1",
        "                    break",
        f"                floor = {MERGED} * max(1e-300, {', '.join(f'abs(y{i})' for i in range(m))})",
        "                if dist <= floor:",
        "                    if k >= n_trans:",
        "                        acc += math.log(floor / d0)",
        f"                        res[{S.P_MERGED}] += 1",
        f"                    {Q} = {Y}",
        "                    q0 += d0",
        "                else:",
        "                    if k >= n_trans:",
        "                        acc += math.log(dist / d0)",
        "                    r = d0 / dist",
        *[f"                    q{i} = y{i} + (q{i} - y{i}) * r" for i in range(m)],
        "            k += 1",
        "            left = n_per",
        f"            {recording}",
        *finish,
        f"    if d0 > 0 and res[{S.P_STATUS}] == 0 and n_rec > 0:",
        "        lam[0] = acc / (n_rec * n_per * h)",
        *[f"    yend[{i}] = y{i}" for i in range(m)],
        "",
        "",
    ]


_HERM = [
    '@njit(inline="always")',
    "def herm(th, h, y0, f0, y1, f1):",
    "    t2 = th * th",
    "    t3 = t2 * th",
    "    return ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + th) * h * f0",
    "            + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * f1)",
    "",
    "",
]
_SWEEP = [
    '@njit(cache=True, parallel=True)',
    "def sweep(pts, op, ch, out):",
    '    """Generated twin of heavyhaul.integrate.sections.sweep (plain RK4)."""',
    "    for j in prange(pts.PS.shape[0]):",
    "        opj = Orbit(pts.H[j], pts.NPER[j], pts.NPRE[j], op.n_trans, op.n_rec, op.method,",
    "                    op.u_bound, op.d0, op.contact_e)",
    "        chj = Chain(pts.MINV[j], ch.a, ch.b, ch.kind, ch.off, ch.soff, pts.PS[j], ch.order,",
    "                    ch.kstart, ch.n_state)",
    "        outj = Sections(out.strobe[j], out.rt[j], out.ry[j], out.rs[j], out.res[j],",
    "                        out.lam[j], out.yend[j])",
    "        orbit_point(pts.Y0[j], opj, chj, outj)",
    "",
    "",
]


def _source(struct) -> str:
    """The module for structure ``struct``: ``rhs``, ``check``, ``herm``, ``integrate``,
    ``locate`` (with a contact), ``orbit_point`` and ``sweep``."""
    n, elems = struct
    m = 2 * n
    contact = [(e, a, b, o) for e, (k, a, b, o) in enumerate(elems) if k == el.CONTACT]
    impacts, locate = _contact(m, contact)
    lines = [
        '"""Generated by heavyhaul.integrate.codegen: do not edit."""',
        "import math",
        "",
        "import numpy as np",
        "from numba import njit, prange",
        "from heavyhaul.integrate.laws import " + ", ".join(laws.ONE_PASS),
        "from heavyhaul.integrate.kernels import Chain",
        "from heavyhaul.integrate.sections import Orbit, Sections",
        "",
        "",
        *_rhs(n, elems),
        *_HERM,
        *_integrate_fn(m, "integrate", _step(m, 12, "y", "z", "k1_")),
        *locate,
        *_orbit_fn(m, "orbit_point", ["    cnt = np.zeros(2, dtype=np.int64)"],
                   _step(m, 8, "y", "z", "k1_") + impacts, _step(m, 12, "q", "q", "g1_"),
                   [f"    res[{S.P_NIMP}] = cnt[0]", f"    res[{S.P_LOST}] = cnt[1]",
                    f"    res[{S.P_CHATTER}] = 0  # plain RK4 has no chattering count"],
                   "rec = k >= n_trans and op.contact_e >= 0"),
        *_SWEEP,
    ]
    return "\n".join(lines)


FLAGS = '@njit(cache=True, error_model="numpy", fastmath={"contract"})'
# Loops that must vectorise run without reference counting (an array passed to an
# inlined law otherwise costs an atomic pair per use and blocks LLVM's vectoriser).
HOT_FLAGS = '@njit(cache=True, error_model="numpy", fastmath={"contract"}, _nrt=False)'


_loaded: dict[str, object] = {}


def load(src: str, prefix: str, version: int):
    """The module of generated source ``src``, written once into the cache folder
    (named by a hash of it, its generator's ``version`` and the inlined sources) and
    loaded once per process."""
    if src in _loaded:
        return _loaded[src]
    # The force laws are inlined: their source is part of the key (see _cache.py).
    digest = hashlib.sha1(f"{version}{sources_digest()}{src}".encode()).hexdigest()[:16]
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{prefix}_{digest}.py"
    if not path.exists() or path.read_text() != src:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(src)
        os.replace(tmp, path)
    name = f"heavyhaul_kernels.{prefix}_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    _loaded[src] = mod
    return mod


def module(pk):
    """The generated module for the structure of packed chain ``pk`` (written and loaded once)."""
    return load(_source(structure(pk)), "chain", GENERATOR_VERSION)


def plain_kernel(pk):
    """The compiled plain-RK4 ``integrate`` for the structure of packed chain ``pk``.

    Same arguments, status codes and ``stat`` layout as
    :func:`heavyhaul.integrate.kernels.integrate` (the plan's method is RK4; the
    element state ``s`` is empty: the accelerator takes stateless chains only).
    """
    return module(pk).integrate


def plain_sweep(pk):
    """The compiled plain-RK4 parallel ``sweep`` of sections for ``pk``'s structure.

    Same arguments and outputs as :func:`heavyhaul.integrate.sections.sweep` with
    ``method = rk4``.
    """
    return module(pk).sweep


def usable(pk, method) -> bool:
    """True if the accelerator takes this packed chain and method: plain RK4, at most
    ``MAX_MASSES`` masses, every element of a kind with a one-pass law to call
    (``elements.one_pass_law``; a stateful kind has none)."""
    from .kernels import RK4
    return (method == RK4 and len(pk.minv) <= MAX_MASSES
            and all(el.one_pass_law(k) for k in pk.kind))
