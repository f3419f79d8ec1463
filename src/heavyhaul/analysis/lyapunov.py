"""Lyapunov spectrum of any ODE ``y' = f(t, y)``, by Benettin's method with QR.

The chain's own estimator (:mod:`heavyhaul.integrate.sections`) follows one
twin per trajectory through impacts and branch switches. This module is the
general form for a model written as a plain right-hand side: it checks the
renormalisation arithmetic on systems whose exponents are known (Lorenz, a
diagonal linear system), and it serves models outside the chain.

``k`` copies of the trajectory start ``d0`` away along orthonormal directions
and take the same fixed RK4 steps. Every ``every`` steps their separations are
re-orthonormalised (modified Gram-Schmidt) and rescaled to ``d0``; the mean log
stretch of the j-th direction over the record is the j-th exponent (1/s),
largest first. ``f(t, y, args, dy)`` is a Numba-compiled function that writes
``dy``; ``args`` is a float array of its parameters. A function passed as an
argument is compiled into :func:`spectrum` once per process (Numba cannot cache
it across processes); the chain's own estimator has no such cost.
"""

import math

import numpy as np
from numba import njit

from ..errors import ParameterError


@njit(cache=True)
def _rk4(f, t, y, h, args, k1, k2, k3, k4, tmp):
    m = y.shape[0]
    f(t, y, args, k1)
    for i in range(m):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    f(t + 0.5 * h, tmp, args, k2)
    for i in range(m):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    f(t + 0.5 * h, tmp, args, k3)
    for i in range(m):
        tmp[i] = y[i] + h * k3[i]
    f(t + h, tmp, args, k4)
    for i in range(m):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def spectrum(f, args, y0, h, n_trans, n_rec, every, k, d0):
    """The ``k`` largest exponents (1/s) after ``n_trans`` and over ``n_rec`` renormalisations.

    Returns ``(exponents, y_end)``; exponents are nan if a state stops being finite.
    """
    m = y0.shape[0]
    y = y0.copy()
    k1, k2, k3, k4, tmp = (np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m))
    t = 0.0
    for s in range(n_trans * every):
        _rk4(f, t, y, h, args, k1, k2, k3, k4, tmp)
        t = (s + 1) * h
    Z = np.empty((k, m))
    for j in range(k):
        for i in range(m):
            Z[j, i] = y[i] + (d0 if i == j else 0.0)
    acc = np.zeros(k)
    D = np.empty((k, m))
    step = n_trans * every
    for r in range(n_rec):
        for s in range(every):
            t = step * h
            _rk4(f, t, y, h, args, k1, k2, k3, k4, tmp)
            for j in range(k):
                _rk4(f, t, Z[j], h, args, k1, k2, k3, k4, tmp)
            step += 1
        for j in range(k):
            for i in range(m):
                D[j, i] = (Z[j, i] - y[i]) / d0
            for q in range(j):
                dot = 0.0
                for i in range(m):
                    dot += D[j, i] * D[q, i]
                for i in range(m):
                    D[j, i] -= dot * D[q, i]
            nrm = 0.0
            for i in range(m):
                nrm += D[j, i] * D[j, i]
            nrm = math.sqrt(nrm)
            if not (nrm > 0.0 and nrm < 1e300):
                acc[:] = math.nan
                return acc, y
            acc[j] += math.log(nrm)
            for i in range(m):
                D[j, i] /= nrm
                Z[j, i] = y[i] + d0 * D[j, i]
    return acc / (n_rec * every * h), y


def lyapunov_spectrum(f, y0, *, args=(), h: float, transient: float, record: float,
                      renorm: float, k: int | None = None, d0: float = 1e-8) -> np.ndarray:
    """Exponents of ``y' = f(t, y, args, dy)`` (1/s), largest first.

    ``transient`` and ``record`` are durations (s), ``renorm`` the time between
    re-orthonormalisations, ``h`` the RK4 step; ``k`` exponents (default all).

    >>> from numba import njit
    >>> @njit
    ... def lorenz(t, y, args, dy):
    ...     dy[0] = args[0] * (y[1] - y[0])
    ...     dy[1] = y[0] * (args[1] - y[2]) - y[1]
    ...     dy[2] = y[0] * y[1] - args[2] * y[2]
    >>> lyapunov_spectrum(lorenz, [1.0, 1.0, 20.0], args=(10.0, 28.0, 8 / 3), h=0.005,
    ...                   transient=50.0, record=3000.0, renorm=0.1)  # doctest: +SKIP
    array([  0.906...,  0.00...,  -14.57...])
    """
    y0 = np.asarray(y0, dtype=np.float64)
    k = y0.size if k is None else k
    for name, v in (("h", h), ("renorm", renorm), ("record", record), ("d0", d0)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(name, "must be a finite number > 0", v,
                                 f"e.g. {name}={dict(h=0.005, renorm=0.1, record=1000.0, d0=1e-8)[name]}")
    if not 1 <= k <= y0.size:
        raise ParameterError("k", f"must be in 1..{y0.size} (the state's size)", k,
                             f"e.g. k={y0.size}")
    every = max(1, round(renorm / h))
    lam, _ = spectrum(f, np.asarray(args, dtype=np.float64), y0, h, round(transient / (every * h)),
                      max(1, round(record / (every * h))), every, k, d0)
    return lam


def lyapunov_exponents(model, *, transient: int = 300, record: int = 300,
                       steps_per_period=None, phi0: float = 0.0, x0=None,
                       u_bound: float = 1.0, progress=None) -> dict:
    """All Lyapunov exponents (1/s, largest first) of a chain model's forced motion.

    The variational equations of the chain with the saltation matrix at every event
    (:mod:`heavyhaul.integrate.variational`) carry an orthonormal frame along the
    trajectory; it is re-orthonormalised by QR once per forcing period and the mean log
    stretch of each direction over ``record`` periods is its exponent. There is one
    exponent per coordinate of the map's state ``[y, s]`` (positions, velocities, and
    the element states the numerical map carries: the envelope gear's force and
    elongation). The forcing's time direction, whose exponent is 0 in the extended phase
    space, is not a coordinate here and is not counted.

    Returns a dict: ``exponents``; ``sum`` (of the exponents) and ``contraction`` (the
    time average of the right-hand side's divergence plus the logs of the saltation
    determinants, ``saltation`` their share: the mean log growth of the flow's
    mechanical phase volume); ``chatter_steps``; ``periods``; ``steps_per_period``.

    The exponents are those of the RK4 map. A mode the step does not resolve (``h
    lambda`` of order 1: the contact's stiffness, the smooth blend, the gear's rate
    term at small velocities) contracts in the map at RK4's rate ``|R(h lambda)|``, not
    at ``e^(h lambda)``; then the lowest exponents are the step's, not the flow's, and
    ``sum`` differs from ``contraction``. Where the step resolves every mode the two
    agree (Liouville's formula with the saltation determinants), and that is the check
    that the lower spectrum means something. The largest exponents are unaffected.

    >>> import heavyhaul as hh
    >>> hh.lyapunov_exponents("paper", transient=100, record=100)["exponents"]  # doctest: +SKIP
    array([ -2.889..., -4.8..., ...])
    """
    from .periodic import Setup

    for name, v, lo in (("transient", transient, 0), ("record", record, 1)):
        if not (isinstance(v, (int, np.integer)) and v >= lo):
            raise ParameterError(name, f"must be an integer >= {lo}", v, f"e.g. {name}=300")
    S = Setup(model, steps_per_period, phi0, u_bound)
    z = S.settle(S.start(x0), transient)
    Q = np.eye(S.q)
    sums = np.zeros(S.q)
    vol = salt = 0.0
    chatter = 0
    for k in range(record):
        fl = S.checked(S.run(z, 1, V0=Q, step0=S.npre + k * S.nper)[0], "the exponents")
        Q, R = np.linalg.qr(fl.matrix)
        d = np.diag(R)
        sums += np.log(np.abs(d))
        Q = Q * np.sign(d)[None, :]
        vol += fl.log_volume
        salt += fl.log_saltation
        chatter += fl.chatter
        z = fl.z
        if progress is not None:
            progress(k + 1, record)
    span = record * S.T
    lam = np.sort(sums / span)[::-1]
    return dict(exponents=lam, sum=float(lam.sum()), contraction=vol / span,
                saltation=salt / span, chatter_steps=chatter, periods=record,
                steps_per_period=S.nper)
