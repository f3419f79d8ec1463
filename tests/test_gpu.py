"""The CUDA path of orbit sweeps (heavyhaul.integrate.gpu), without a GPU.

Under Numba's CUDA simulator the kernel's own body (the thread's buffers, the
transposed parameters, chunks, recorders, output rows) runs as Python and its calls into
the core run the CPU's compiled functions, so a simulated sweep must give the CPU
sweep's bits: that holds the kernel's layout to the CPU path. The simulator must be on
before ``numba.cuda`` is first imported, so it runs in a subprocess
(``tests/gpu_sim.py``). Where numba-cuda and an NVVM are installed, the kernels are also
compiled to PTX for an H100 (sm_90), which checks that the core compiles for the device;
a GPU is never needed."""

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import heavyhaul
from heavyhaul.integrate import gpu
from heavyhaul.integrate import sections as S

from gpu_sim import CASES, RUNS

HERE = Path(__file__).parent


def _env(**extra):
    """This process's environment with the heavyhaul it imported first on the path (a
    mutated copy's, under tools/mutate.py)."""
    env = dict(os.environ, **extra)
    src = str(Path(heavyhaul.__file__).parents[1])
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    return env


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    path = tmp_path_factory.mktemp("gpu") / "sim.npz"
    r = subprocess.run([sys.executable, str(HERE / "gpu_sim.py"), str(path)],
                       env=_env(NUMBA_ENABLE_CUDASIM="1"), capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-4000:]
    with np.load(path) as d:
        return dict(d)


@pytest.mark.parametrize("case, method, chunk", RUNS, ids=[f"{c}-{m}" for c, m, _ in RUNS])
def test_a_simulated_sweep_is_the_cpu_sweep(sim, case, method, chunk):
    key = f"{case}/{method}"
    assert sim[f"{key}/ran"].all()
    for field in S.Sections._fields:
        a, b = sim[f"{key}/gpu/{field}"], sim[f"{key}/cpu/{field}"]
        assert a.shape == b.shape
        assert np.array_equal(a, b, equal_nan=True), (field, np.nanmax(np.abs(a - b)))


def test_the_compared_sweeps_hold_what_they_should(sim):
    # the comparison above means something only where the runs wrote their buffers
    for method in ("rk4", "rk4_event"):
        for case in ("paper", "envelope"):
            key = f"{case}/{method}/cpu"
            res = sim[f"{key}/res"]
            assert (res[:, S.P_STATUS] == 0).all()
            assert (res[:, S.P_NIMP] > 0).all()  # impacts recorded
            assert np.isfinite(sim[f"{key}/strobe"]).all()
            assert np.isfinite(sim[f"{key}/lam"]).all()
            # points differ: a kernel that read one point's parameters would not pass
            strobe = sim[f"{key}/strobe"]
            assert not np.allclose(strobe[0], strobe[1])
        env = sim[f"envelope/{method}/cpu/yend"]
        assert env.shape[1] == 4 + 2 * 2 and np.isfinite(env).all()  # two gears: F, u each
        res = sim[f"fail/{method}/cpu/res"]
        assert res[0, S.P_STATUS] == 0 and res[0, S.P_LOST] > 0  # capacity overflowed
        assert res[1, S.P_STATUS] == 2 and res[1, S.P_STEP] > 0  # beyond the bound
        assert np.isnan(sim[f"fail/{method}/cpu/lam"]).all()  # no twin
    assert len(CASES["paper"]["values"]) == 3  # two launches of chunk 2, one partial


def test_available_is_false_under_the_simulator_unless_asked(sim):
    assert bool(sim["simulated"])
    assert not bool(sim["available"])
    assert bool(sim["available_sim"])


def test_available_never_raises_and_says_no_without_a_device():
    ok = gpu.available()
    assert isinstance(ok, bool)
    if not ok:
        assert not gpu.available(simulator=True) or gpu.simulated()


def test_chunks_fit_the_memory_they_are_given():
    c = CASES["paper"]
    nv = len(c["values"])
    pts = S.Points(np.zeros((nv, 4)), np.ones(nv), np.ones(nv, dtype=np.int64),
                   np.zeros(nv, dtype=np.int64), np.ones((nv, 2)), np.ones((nv, 61)))
    out = S.Sections(np.zeros((nv, 100, 4)), np.zeros((nv, 1600)), np.zeros((nv, 1600, 4)),
                     np.zeros((nv, 1600)), np.zeros((nv, 6), dtype=np.int64),
                     np.zeros((nv, 1)), np.zeros((nv, 4)))
    per = 8 * (4 + 1 + 1 + 1 + 2 + 61 + 400 + 1600 * 6 + 6 + 1 + 4)
    assert gpu.chunk_points(pts, out, free_bytes=10 * per) == int(gpu.MEMORY_SHARE * 10)
    assert gpu.chunk_points(pts, out, free_bytes=1) == 1
    assert gpu.chunk_points(pts, out, free_bytes=1 << 60) == gpu.MAX_CHUNK


def _nvvm_reason():
    """Why the kernels cannot be compiled to PTX here ("" if they can)."""
    if importlib.util.find_spec("numba_cuda") is None:
        return "numba-cuda is not installed (the cuda extra)"
    code = ("from numba.cuda.cudadrv.nvvm import NVVM\n"
            "NVVM()\n")
    r = subprocess.run([sys.executable, "-c", code], env=_env(NUMBA_ENABLE_CUDASIM="0"),
                       capture_output=True, text=True, timeout=300)
    return "" if r.returncode == 0 else "no NVVM: " + (r.stderr.strip().splitlines() or [""])[-1]


PTX = textwrap.dedent("""
    import sys
    import numba.cuda.dispatcher as D
    from numba import cuda

    class Device:  # no GPU here: device functions are compiled for this one
        compute_capability = (9, 0)

    D.get_current_device = lambda: Device()
    import heavyhaul as hh
    from heavyhaul.integrate import gpu, kernels as K

    # plain RK4 without the twin (the benchmark's), the event method with it and with
    # the envelope gears' element state
    for preset, method, twin in (("paper", "rk4", False), ("envelope", "rk4_event", True)):
        kw = {"gear_model": "envelope"} if preset == "envelope" else {}
        model = hh.Model.from_params(hh.preset("paper", **kw))
        fn, sig = gpu.kernel_function(gpu.structure(model.chain.pack().kernel()),
                                      K.METHODS[method], model.contact_element, twin)
        ptx, _ = cuda.compile_ptx(fn, sig, cc=(9, 0))
        open(f"{sys.argv[1]}/{preset}-{method}.ptx", "w").write(ptx)
""")


def test_the_kernels_compile_to_ptx(tmp_path):
    why = _nvvm_reason()
    if why:
        pytest.skip(why)
    r = subprocess.run([sys.executable, "-c", PTX, str(tmp_path)],
                       env=_env(NUMBA_ENABLE_CUDASIM="0"), capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, r.stderr[-4000:]
    for name in ("paper-rk4", "envelope-rk4_event"):
        ptx = (tmp_path / f"{name}.ptx").read_text()
        assert ".target sm_90" in ptx and ".entry" in ptx
        assert "fma.rn.f64" in ptx and "div.rn.f64" in ptx  # the float64 arithmetic


ORBIT_SIM = r"""
import sys, warnings
import numpy as np
import heavyhaul as hh
from heavyhaul.integrate import gpu
warnings.simplefilter("ignore")
kw = dict(transient=3, record=4, steps_per_period=400, integrator=sys.argv[1])
a = hh.orbit_diagram("paper", "omega", [4.5, 5.0, 5.5], device="cuda", **kw)
# the device runs the core's step (with rk4, the accelerator's fused sums differ in the
# last bits)
b = hh.orbit_diagram("paper", "omega", [4.5, 5.0, 5.5], device="cpu", kernel="core", **kw)
c = hh.orbit_diagram("paper", "omega", [4.5, 5.0, 5.5], kernel="core", **kw)  # auto: a
# simulator is no GPU
for k in ("strobe", "lyapunov", "status", "impact_t"):
    f = b[k].values.dtype.kind == "f"
    assert np.array_equal(a[k].values, b[k].values, equal_nan=f), k
    assert np.array_equal(c[k].values, b[k].values, equal_nan=f), k
print("OK", gpu.available(), gpu.available(simulator=True))
"""


@pytest.mark.parametrize("integrator", ["rk4", "rk4_event"])
def test_orbit_diagram_on_the_device_is_the_cpu_diagram(integrator):
    # device="cuda" routes the points to the CUDA sweep (here the simulator)
    r = subprocess.run([sys.executable, "-c", ORBIT_SIM, integrator], capture_output=True,
                       text=True, env=_env(NUMBA_ENABLE_CUDASIM="1"), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split() == ["OK", "False", "True"]


def test_device_cuda_without_a_gpu_is_refused():
    from heavyhaul.errors import ParameterError

    if gpu.available():
        pytest.skip("a GPU is present")
    with pytest.raises(ParameterError, match="device.*numba-cuda"):
        heavyhaul.orbit_diagram("paper", "omega", [5.0], device="cuda", transient=1, record=2)
    with pytest.raises(ParameterError, match="device.*auto, cpu, cuda"):
        heavyhaul.orbit_diagram("paper", "omega", [5.0], device="gpu", transient=1, record=2)
