"""The SIMD width Numba compiles for (heavyhaul._simd): 512-bit vectors where the CPU has
AVX-512, unless the user chose otherwise."""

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


@pytest.fixture
def clean_env(monkeypatch):
    monkeypatch.delenv("NUMBA_CPU_FEATURES", raising=False)
    monkeypatch.delenv("HEAVYHAUL_VECTOR_BITS", raising=False)
    import numba.core.config as config
    monkeypatch.setattr(config, "CPU_FEATURES", config.CPU_FEATURES)  # restored after
    return monkeypatch


@pytest.mark.parametrize("avx512", [True, False])
def test_wide_vectors_are_asked_for_only_where_the_cpu_has_them(clean_env, avx512):
    import os

    import llvmlite.binding
    clean_env.setattr(llvmlite.binding, "get_host_cpu_features", lambda: Host(avx512))
    assert _simd.prefer_wide_vectors() is avx512
    if avx512:  # the host's own features, LLVM's 256-bit preference off, numba told too
        assert os.environ["NUMBA_CPU_FEATURES"] == "+avx2,+fma,+avx512f,-prefer-256-bit"
        import numba.core.config as config
        assert config.CPU_FEATURES == os.environ["NUMBA_CPU_FEATURES"]
    else:
        assert "NUMBA_CPU_FEATURES" not in os.environ


def test_the_users_choice_stands(clean_env):
    import os

    import llvmlite.binding
    clean_env.setattr(llvmlite.binding, "get_host_cpu_features", lambda: Host(True))
    clean_env.setenv("HEAVYHAUL_VECTOR_BITS", "256")  # LLVM's own choice
    assert _simd.prefer_wide_vectors() is False and "NUMBA_CPU_FEATURES" not in os.environ
    clean_env.delenv("HEAVYHAUL_VECTOR_BITS")
    clean_env.setenv("NUMBA_CPU_FEATURES", "+avx2")  # the user's features
    assert _simd.prefer_wide_vectors() is False
    assert os.environ["NUMBA_CPU_FEATURES"] == "+avx2"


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
