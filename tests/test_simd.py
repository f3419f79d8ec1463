"""The SIMD width Numba compiles for (heavyhaul._simd): 512-bit vectors where the CPU has
AVX-512, unless the user chose otherwise."""

import os
import subprocess
import sys

import pytest

from heavyhaul import _simd


class Host:
    def __init__(self, avx512):
        self.avx512 = avx512

    def get(self, name, default=None):
        return self.avx512 if name == "avx512f" else default

    def flatten(self):
        return "+avx2,+fma" + (",+avx512f" if self.avx512 else "")


@pytest.mark.parametrize("avx512", [True, False])
def test_wide_vectors_are_asked_for_only_where_the_cpu_has_them(avx512):
    env = {}
    assert _simd.prefer_wide_vectors(env, Host(avx512)) is avx512
    if avx512:  # the host's own features, LLVM's 256-bit preference off
        assert env == {"NUMBA_CPU_FEATURES": "+avx2,+fma,+avx512f,-prefer-256-bit"}
    else:
        assert env == {}


def test_the_users_choice_stands():
    env = {"HEAVYHAUL_VECTOR_BITS": "256"}  # LLVM's own choice
    assert _simd.prefer_wide_vectors(env, Host(True)) is False
    assert "NUMBA_CPU_FEATURES" not in env
    env = {"NUMBA_CPU_FEATURES": "+avx2"}  # the user's features
    assert _simd.prefer_wide_vectors(env, Host(True)) is False
    assert env == {"NUMBA_CPU_FEATURES": "+avx2"}


def test_a_fake_host_never_reaches_the_process_environment():
    # a fake host's AVX-512 in os.environ reached the Dask workers a later test started,
    # which then compiled for it and died of SIGILL on a CPU without AVX-512
    before = os.environ.get("NUMBA_CPU_FEATURES")
    import numba.core.config as config
    numba_before = config.CPU_FEATURES
    _simd.prefer_wide_vectors({}, Host(True))
    assert os.environ.get("NUMBA_CPU_FEATURES") == before
    assert config.CPU_FEATURES == numba_before


def test_a_process_that_imports_heavyhaul_compiles_with_them():
    import llvmlite.binding
    if not llvmlite.binding.get_host_cpu_features().get("avx512f", False):
        pytest.skip("this CPU has no AVX-512")
    code = ("import numba, os; os.environ.pop('NUMBA_CPU_FEATURES', None); import heavyhaul; "
            "from numba.core.registry import cpu_target; "
            "print(cpu_target.target_context.codegen()._tm_features.split(',')[-1])")
    env = {k: v for k, v in __import__("os").environ.items()
           if k not in ("NUMBA_CPU_FEATURES", "HEAVYHAUL_VECTOR_BITS")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == _simd.TUNING


def test_importing_heavyhaul_asks_for_them(tmp_path):
    # on any host: a child process whose llvmlite reports a fake AVX-512 host; it only
    # imports heavyhaul (nothing compiled is run there)
    code = ("import llvmlite.binding as b\n"
            "class H:\n"
            "    def get(self, k, d=None): return True if k == 'avx512f' else d\n"
            "    def flatten(self): return '+avx512f'\n"
            "b.get_host_cpu_features = lambda: H()\n"
            "import os, heavyhaul\n"
            "print(os.environ.get('NUMBA_CPU_FEATURES'))\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CPU_FEATURES", "HEAVYHAUL_VECTOR_BITS")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "+avx512f," + _simd.TUNING
