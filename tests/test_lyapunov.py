"""The spectrum of any ODE (heavyhaul.analysis.lyapunov) on systems with known exponents."""

import numpy as np
import pytest
from numba import njit

from heavyhaul.analysis.lyapunov import lyapunov_spectrum
from heavyhaul.errors import ParameterError


@njit(cache=True)
def lorenz(t, y, args, dy):
    dy[0] = args[0] * (y[1] - y[0])
    dy[1] = y[0] * (args[1] - y[2]) - y[1]
    dy[2] = y[0] * y[1] - args[2] * y[2]


def test_lorenz_exponents():
    # sigma = 10, rho = 28, beta = 8/3: lambda_1 = 0.906 (Sprott, "Chaos and
    # Time-Series Analysis", 2003), lambda_2 = 0, and the sum is the divergence
    # -(sigma + 1 + beta) = -13.667 exactly.
    lam = lyapunov_spectrum(lorenz, [1.0, 1.0, 20.0], args=(10.0, 28.0, 8 / 3), h=0.005,
                            transient=50.0, record=3000.0, renorm=0.1)
    assert lam[0] == pytest.approx(0.906, abs=0.03)
    assert abs(lam[1]) < 0.02
    assert lam.sum() == pytest.approx(-(10 + 1 + 8 / 3), rel=2e-3)


@njit(cache=True)
def rossler(t, y, args, dy):
    dy[0] = -y[1] - y[2]
    dy[1] = y[0] + args[0] * y[1]
    dy[2] = args[1] + y[2] * (y[0] - args[2])


def test_rossler_exponents():
    # a = b = 0.2, c = 5.7: lambda = 0.0714, 0, -5.3943 (Sprott, "Chaos and Time-Series
    # Analysis", 2003, Table A.1); the sum is the mean divergence a + <x> - c.
    lam = lyapunov_spectrum(rossler, [1.0, 1.0, 1.0], args=(0.2, 0.2, 5.7), h=0.01,
                            transient=200.0, record=20000.0, renorm=1.0)
    assert lam[0] == pytest.approx(0.0714, abs=0.01)
    assert abs(lam[1]) < 0.01
    assert lam[2] == pytest.approx(-5.3943, rel=0.01)


@njit(cache=True)
def diagonal(t, y, args, dy):
    for i in range(y.shape[0]):
        dy[i] = args[i] * y[i]


def test_diagonal_linear_system_exponents_are_its_rates():
    rates = np.array([0.3, -0.2, -1.5])
    lam = lyapunov_spectrum(diagonal, [1e-3, 1e-3, 1e-3], args=rates, h=0.01, transient=0.0,
                            record=20.0, renorm=0.5)
    assert lam == pytest.approx(np.sort(rates)[::-1], abs=1e-6)


def test_spectrum_input_errors():
    with pytest.raises(ParameterError, match="renorm"):
        lyapunov_spectrum(lorenz, [1.0, 1.0, 1.0], args=(10.0, 28.0, 8 / 3), h=0.01,
                          transient=0.0, record=1.0, renorm=0.0)
