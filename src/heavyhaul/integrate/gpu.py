"""The CUDA path of orbit sweeps: one GPU thread per parameter point, float64.

:func:`sweep` has the contract of :func:`heavyhaul.integrate.sections.sweep` and
:func:`heavyhaul.integrate.lanes.sweep`: the same ``Points``, ``Orbit``, chain bundle and
``Sections`` buffers, filled in place (strobe points, impact records, the ``res`` status
row, the exponent ``lam``, the final ``yend``), and it returns the mask of the points it
ran. Both methods run, ``rk4`` and ``rk4_event``, with the events of each point handled
in its own thread.

The kernel is the CPU core itself. Numba compiles an ``@njit`` function called from a
``cuda.jit`` kernel as a CUDA device function, so each thread runs
:func:`sections.start_point` and :func:`sections.run_point`, which take the steps of
:mod:`heavyhaul.integrate.kernels` (``step``, ``rk4_step``, ``event_step``, the impact
recorder, the Lyapunov twin): the same source as ``orbit_point``, with the thread's
buffers from ``cuda.local.array`` instead of numpy's allocations. What the CPU path
needed changed for that: ``orbit_point`` split into its allocations and those two
functions, and the scalar ``fpow`` written as ``math.pow`` (see ``lanemath``); the CPU
results are the same bits.

Layout:

* the chain's structure (nodes, kinds, offsets, the order by kind), the method, the
  impact element and whether the twin runs are constants of the kernel (one kernel for
  each): NVVM drops the code a sweep does not take and unrolls most loops over
  elements, so that most of the state stays in registers. For the paper preset's plain
  RK4 without the twin ptxas reports 168 registers and 176 bytes of stack per thread,
  no spills (sm_90); what is on the stack is the state that the loops over the gears,
  left rolled, index at run time (local memory, cached in L1);
* what differs between points (start row, inverse masses, parameters) goes to the
  device parameter-major (``PS.T``: thread ``j`` reads column ``j``), so the threads of
  a warp read one parameter of 32 neighbouring points from one stretch of memory;
  steps per period, phase and step are one value per thread;
* the outputs stay point-major, as the caller holds them: a thread writes a strobe row
  once a period and an impact record at an impact, rare beside its steps' reads;
* points go in chunks that fit the device's free memory (``chunk=`` sets them).

Float64 on the device is not the CPU's to the last bit (libdevice's ``exp``/``pow``/
``sin``, NVVM's contractions), so chaotic points part from the CPU's after some periods,
as the lanes' do. Under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) the kernel
runs as Python and its calls into the core run the CPU's compiled functions: the
simulator checks the kernel's layout, chunking and buffers against the CPU path
(``tests/test_gpu.py``), not the device's arithmetic.

Requires numba-cuda (``pip install 'numba-cuda[cu12]'``; the ``cuda`` extra) and an
NVIDIA driver; :func:`available` says whether a device can be used. Its speed on a
device: ``benchmarks/gpu.py``.
"""

from __future__ import annotations

import functools
import math
import os
import time

import numpy as np

from . import kernels as K
from . import sections as S

THREADS = 128  # threads per block
MAX_CHUNK = 1 << 20  # points per launch at most
MEMORY_SHARE = 0.5  # of the device's free memory, for one chunk's buffers

# numba.cuda, imported on first use (0.3-0.8 s), as a module global: the simulator
# swaps the module in a kernel's globals for its own
cuda = None


def _cuda():
    global cuda
    if cuda is None:
        from numba import cuda as module
        cuda = module
    return cuda


def simulated() -> bool:
    """True when Numba's CUDA simulator stands in for the device (``NUMBA_ENABLE_CUDASIM``)."""
    try:
        from numba.core import config
        return bool(config.ENABLE_CUDASIM)
    except Exception:  # pragma: no cover - numba always has its config
        return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") not in ("", "0")


@functools.lru_cache(maxsize=None)
def _device_present() -> bool:
    import importlib.util

    if importlib.util.find_spec("numba_cuda") is None:  # no numba-cuda: no import of numba.cuda
        return False
    try:
        c = _cuda()
        if getattr(c, "implementation", "") != "NVIDIA":
            return False  # Numba's built-in CUDA target, not numba-cuda: not tested
        return bool(c.is_available()) and len(c.gpus) > 0
    except Exception:
        return False


def available(simulator: bool = False) -> bool:
    """True if a real CUDA device can run :func:`sweep`: numba-cuda imports, finds a
    driver and at least one device. Under the simulator, ``simulator`` (default False:
    a simulated device is not one to choose the GPU path for). Never raises."""
    try:
        if simulated():
            return bool(simulator)
        return _device_present()
    except Exception:
        return False


def usable(pk, method) -> bool:
    """True if the CUDA path takes this chain and method (both methods, any chain)."""
    return method in (K.RK4, K.RK4_EVENT) and len(pk.minv) > 0


def structure(ch) -> tuple:
    """What a kernel is compiled for: masses, elements, state size and the element
    tables of the chain bundle ``ch``."""
    return (int(ch.minv.shape[0]), int(ch.kind.shape[0]), int(ch.n_state),
            *(tuple(int(v) for v in np.asarray(a)) for a in (ch.a, ch.b, ch.kind, ch.off,
                                                             ch.soff, ch.order, ch.kstart)))


def kernel_function(struct: tuple, method: int, contact_e: int, twin: bool):
    """The Python function of the kernel for one chain structure, method, impact element
    and twin (on or off), which it holds as constants (what ``cuda.jit`` compiles;
    ``tests/test_gpu.py`` compiles it to PTX), and its argument types.

    Arguments: the chunk's points transposed (``Y0T[i, j]``, ``MINVT``, ``PST``) and per
    point (``H``, ``NPER``, ``NPRE``), the shared settings of ``Orbit``, then the
    ``Sections`` buffers, point-major."""
    from numba import float64, int64, void

    _cuda()
    n, ne, ns, a, b, kind, off, soff, order, kstart = struct
    m = 2 * n
    A = np.array(a, dtype=np.int64)  # constants of the kernel (frozen at compile time)
    B = np.array(b, dtype=np.int64)
    KIND = np.array(kind, dtype=np.int64)
    OFF = np.array(off, dtype=np.int64)
    SOFF = np.array(soff, dtype=np.int64)
    ORDER = np.array(order, dtype=np.int64)
    KSTART = np.array(kstart, dtype=np.int64)
    NE = max(1, ne)
    NSB = max(1, ns)
    METHOD = int(method)
    CONTACT = int(contact_e)
    TWIN = bool(twin)
    Chain, Work, Recorder, Orbit, Sections = K.Chain, K.Work, K.Recorder, S.Orbit, S.Sections
    start_point, run_point = S.start_point, S.run_point
    STAT, R_E = K.STAT_SIZE, K.R_E
    if simulated():
        # the simulator hands the kernel wrapped arrays, which the compiled core does not
        # take: the numpy arrays beneath (inputs as contiguous copies, as the CPU has them)
        def col(x):
            return np.ascontiguousarray(_unwrap(x))

        row = _unwrap
    else:
        @cuda.jit(device=True, inline="always")
        def col(x):
            return x

        row = col

    def kernel(Y0T, MINVT, PST, H, NPER, NPRE, n_trans, n_rec, u_bound, d0,
               strobe, rt, ry, rs, res, lam, yend):
        j = cuda.grid(1)
        if j >= H.shape[0]:
            return
        minv = cuda.local.array(n, float64)
        for i in range(n):
            minv[i] = MINVT[i, j]
        ch = Chain(minv, A, B, KIND, OFF, SOFF, col(PST[:, j]), ORDER, KSTART, ns)
        # constant method, element and twin: NVVM drops what the kernel does not take,
        # and the recorder's indices are known (the state stays in registers)
        op = Orbit(H[j], NPER[j], NPRE[j], n_trans, n_rec, METHOD, u_bound,
                   d0 if TWIN else 0.0, CONTACT)
        y = cuda.local.array(m, float64)
        z = cuda.local.array(m, float64)
        s_ = cuda.local.array(NSB, float64)
        zs_ = cuda.local.array(NSB, float64)
        stat = cuda.local.array(STAT, int64)
        for i in range(STAT):
            stat[i] = 0
        wk = Work(cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(NE, float64),
                  cuda.local.array(NE, int64), stat)
        wz = Work(cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(m, float64),
                  cuda.local.array(m, float64), cuda.local.array(NE, float64),
                  cuda.local.array(NE, int64), stat)
        ri = cuda.local.array(4, int64)
        ri0 = cuda.local.array(4, int64)
        for i in range(4):
            ri[i] = 0
            ri0[i] = 0
        ri[R_E] = CONTACT
        ri0[R_E] = -1
        rtj, ryj, rsj = row(rt[j]), row(ry[j]), row(rs[j])
        rec = Recorder(ri, rtj, ryj, rsj)
        norec = Recorder(ri0, rtj[:0], ryj[:0], rsj[:0])
        out = Sections(row(strobe[j]), rtj, ryj, rsj, row(res[j]), row(lam[j]), row(yend[j]))
        s = s_[:ns]
        zs = zs_[:ns]
        start_point(col(Y0T[:, j]), y, s, z, zs, op, ch, wk, wz)
        run_point(y, s, z, zs, op, ch, wk, wz, rec, norec, out)

    f2, f3, i1, i2 = float64[:, ::1], float64[:, :, ::1], int64[::1], int64[:, ::1]
    sig = void(f2, f2, f2, float64[::1], i1, i1, int64, int64, float64, float64,
               f3, f2, f3, f2, i2, f2, f2)
    return kernel, sig


def _unwrap(x):
    """The numpy array under a simulator array (``FakeWithinKernelCUDAArray``)."""
    x = getattr(x, "_item", x)
    return getattr(x, "_ary", x)


@functools.lru_cache(maxsize=32)
def compiled(struct: tuple, method: int, contact_e: int, twin: bool,
             max_registers: int | None = None):
    """The kernel of ``kernel_function``, compiled (once per process: the first call of a
    new structure, method, element or twin takes about a minute). ``max_registers``
    caps the registers per thread (more threads per multiprocessor, some state in local
    memory); None: what the compiler takes (168 for the paper preset's plain RK4
    without the twin, sm_90)."""
    fn, sig = kernel_function(struct, method, contact_e, twin)
    if max_registers:
        return cuda.jit(sig, max_registers=int(max_registers))(fn)
    return cuda.jit(sig)(fn)


def _inputs(pts, lo, hi):
    """A chunk's inputs as the kernel takes them: transposed, contiguous, typed."""
    sl = slice(lo, hi)
    return (np.ascontiguousarray(np.asarray(pts.Y0[sl], dtype=np.float64).T),
            np.ascontiguousarray(np.asarray(pts.MINV[sl], dtype=np.float64).T),
            np.ascontiguousarray(np.asarray(pts.PS[sl], dtype=np.float64).T),
            np.ascontiguousarray(pts.H[sl], dtype=np.float64),
            np.ascontiguousarray(pts.NPER[sl], dtype=np.int64),
            np.ascontiguousarray(pts.NPRE[sl], dtype=np.int64))


def _per_point_bytes(pts, out) -> int:
    arrays = list(pts) + list(out)
    return int(sum(a[0].nbytes if a.ndim > 1 else a.itemsize for a in arrays if len(a)))


def chunk_points(pts, out, free_bytes: int | None = None) -> int:
    """Points per launch: the chunk's inputs and outputs in ``MEMORY_SHARE`` of the
    device's free memory (``free_bytes``; asked of the device if None), at most
    ``MAX_CHUNK``."""
    if free_bytes is None:
        free_bytes = _cuda().current_context().get_memory_info()[0]
    per = max(1, _per_point_bytes(pts, out))
    return int(max(1, min(MAX_CHUNK, MEMORY_SHARE * free_bytes // per)))


def sweep(pk, pts, op, ch, out, *, chunk: int | None = None, threads: int = THREADS,
          max_registers: int | None = None, stats: dict | None = None) -> np.ndarray:
    """Run every point of ``pts`` (as :func:`sections.sweep`: same structure ``ch``, its
    own masses and parameters; ``op``'s ``h``, ``n_per``, ``n_pre`` are taken per point)
    on the CUDA device, one thread per point, ``chunk`` points per launch (default:
    what fits the device's memory), ``threads`` per block, registers capped at
    ``max_registers`` (see ``compiled``). Fills ``out`` in place; returns the mask of
    the points it ran (all, or none for a method it does not take).

    ``stats``, if given, receives the seconds of the compile (``compile_s``, 0 when the
    kernel was compiled before), of the kernels (``kernel_s``) and of the copies and
    transpositions (``copy_s``), and the number of launches (``chunks``)."""
    _cuda()
    npts = int(pts.PS.shape[0])
    ran = np.zeros(npts, dtype=bool)
    if npts == 0 or not usable(pk, op.method):
        return ran
    t0 = time.perf_counter()
    kern = compiled(structure(ch), int(op.method), int(op.contact_e), bool(op.d0 > 0),
                    max_registers)
    times = dict(compile_s=time.perf_counter() - t0, kernel_s=0.0, copy_s=0.0, chunks=0)
    size = int(chunk) if chunk else (64 if simulated() else chunk_points(pts, out))
    for lo in range(0, npts, size):
        hi = min(npts, lo + size)
        t0 = time.perf_counter()
        din = [cuda.to_device(a) for a in _inputs(pts, lo, hi)]
        dout = [cuda.to_device(np.ascontiguousarray(a[lo:hi])) for a in out]
        t1 = time.perf_counter()
        tpb = threads if not simulated() else min(threads, 32 * math.ceil((hi - lo) / 32))
        blocks = -(-(hi - lo) // tpb)
        kern[blocks, tpb](*din, int(op.n_trans), int(op.n_rec), float(op.u_bound),
                          float(op.d0), *dout)
        cuda.synchronize()
        t2 = time.perf_counter()
        for a, d in zip(out, dout):
            a[lo:hi] = d.copy_to_host()
        ran[lo:hi] = True
        times["kernel_s"] += t2 - t1
        times["copy_s"] += (t1 - t0) + (time.perf_counter() - t2)
        times["chunks"] += 1
    if stats is not None:
        stats.update(times)
    return ran
