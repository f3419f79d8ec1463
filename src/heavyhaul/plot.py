"""Figures in the paper's style: time history and phase planes (Figs. 8, 13, 14)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import xarray as xr  # noqa: E402


def _title(ds: xr.Dataset) -> str:
    a = ds.attrs
    return (f"preset {a.get('preset')}: omega = {a.get('param_omega', float('nan')):.4g} rad/s, "
            f"Ft = {a.get('param_Ft', float('nan')):.3g} N, {a.get('integrator')} "
            f"dt = {a.get('dt', float('nan')):.3g} s, switch {a.get('param_branch_switch')}")


def _limits(ax, ds, names, scale, t_from):
    """Fit the y-axis to the motion after ``t_from`` so the start transient does not flatten it."""
    late = ds.sel(t=slice(t_from, None))
    lo = min(float(late[k].min()) for k in names) * scale
    hi = max(float(late[k].max()) for k in names) * scale
    pad = 0.15 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad, hi + pad)


def time_history(ds: xr.Dataset, path: str | Path) -> Path:
    """X1, X2 and Y; the forces; the car acceleration, against time.

    The axes are scaled to the motion after the first tenth of the run: the
    paper's initial state starts 90 mm deep in the contact, and its first
    milliseconds would otherwise flatten everything else (they run off-scale).
    """
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    t = ds["t"]
    t_from = float(t[0] + 0.1 * (t[-1] - t[0]))
    for k in ("X1", "X2", "Y"):
        ax[0].plot(t, ds[k] * 1e3, lw=0.8, label=k)
    d = ds.attrs.get("param_d")
    if d is not None:
        for s in (1, -1):
            ax[0].axhline(s * d * 1e3, color="0.6", ls=":", lw=0.8)
    ax[0].set_ylabel("displacement (mm)")
    ax[0].legend(loc="upper right", ncol=3)
    for k in ("F_eq", "F_DGL", "F_DGR", "F_p"):
        ax[1].plot(t, ds[k] / 1e3, lw=0.8, label=k)
    ax[1].set_ylabel("force (kN)")
    ax[1].legend(loc="upper right", ncol=4)
    _limits(ax[0], ds, ("X1", "X2", "Y"), 1e3, t_from)
    _limits(ax[1], ds, ("F_eq", "F_DGL", "F_DGR", "F_p"), 1e-3, t_from)
    _limits(ax[2], ds, ("a_car",), 1.0, t_from)
    ax[2].plot(t, ds["a_car"], lw=0.8, color="C3")
    ax[2].set_ylabel("a_car (m/s$^2$)")
    ax[2].set_xlabel("t (s)")
    fig.suptitle(_title(ds), fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def phase_planes(ds: xr.Dataset, path: str | Path, t_from: float | None = None) -> Path:
    """Phase planes Y-Ydot (with the slack band) and X1-V1 for ``t >= t_from``.

    ``t_from`` defaults to the middle of the run, so that the start transient
    (the paper's x0 sits 90 mm deep in the contact) does not swamp the attractor.
    """
    t = ds["t"].values
    if t_from is None:
        t_from = t[0] + 0.5 * (t[-1] - t[0])
    ds = ds.sel(t=slice(t_from, None))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    ax[0].plot(ds["Y"] * 1e3, ds["Ydot"], lw=0.5)
    d = ds.attrs.get("param_d")
    if d is not None:
        ax[0].axvspan(-d * 1e3, d * 1e3, color="0.9", zorder=0, label="free slack |Y| < d")
        ax[0].legend(loc="upper left")
    ax[0].set_xlabel("Y (mm)")
    ax[0].set_ylabel("dY/dt (m/s)")
    ax[1].plot(ds["X1"] * 1e3, ds["V1"], lw=0.5, color="C1")
    ax[1].set_xlabel("X1 (mm)")
    ax[1].set_ylabel("V1 (m/s)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(_title(ds) + f"\nt >= {t_from:.4g} s", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
