"""The force laws written again, in plain numpy, straight from the equations.

The tests use these instead of the compiled elements wherever they need a force
that must not come from the code under test: the energy books, the envelope
bounds, the gear figures. Paper Eqs. 4-8 and docs/model.md:

* contact: ``N = Kc (Y -+ d)/cos(psi) + Cc Ydot`` in contact, ``F = cos(psi) N + mu sin(psi) N``;
* Eq. 8: ``sgn(X) [F0 + F1 e^(g1 s) + F2 e^(g2 s) + F3 + F4 (s/xmax)^p e^(-g3 |V/vmax|^r)]``,
  loading when ``X V >= 0`` (sharp) or blended with ``w = (1 + tanh(sgn(X) V / v_eps))/2``;
  beyond ``buffer.travel`` (gear models other than ``eq8``) ``K_solid (s - travel)`` adds;
* envelope: ``F_k = clip(F_{k-1} + K_lock (u_k - u_{k-1}), lower(u_k), upper(u_k))``.
"""

import math

import numpy as np


def bracket(P, branch, s, v):
    """The bracket of Eq. 8 on ``branch`` ("loading"/"unloading") at stroke s >= 0, rate v."""
    g = {k: P[f"buffer.{branch}.{k}"] for k in ("F0", "F1", "F2", "F3", "F4", "g1", "g2",
                                                 "xmax", "p")}
    s = np.asarray(s, float)
    rate = np.exp(-P["g3"] * np.abs(np.asarray(v, float) / P["vmax"]) ** P["r"])
    return (g["F0"] + g["F1"] * np.exp(g["g1"] * s) + g["F2"] * np.exp(g["g2"] * s) + g["F3"]
            + g["F4"] * (s / g["xmax"]) ** g["p"] * rate)


def solid(P, s):
    if P["gear_model"] == "eq8":
        return np.zeros_like(np.asarray(s, float))
    return P["buffer.K_solid"] * np.maximum(np.asarray(s, float) - P["buffer.travel"], 0.0)


def eq8(P, X, V):
    """Draft-gear force of Eq. 8 (``branch_switch`` of P) at displacement X and velocity V."""
    X, V = np.asarray(X, float), np.asarray(V, float)
    sx = np.where(X >= 0, 1.0, -1.0)
    s = np.abs(X)
    bl = bracket(P, "loading", s, V) + solid(P, s)
    bu = bracket(P, "unloading", s, V) + solid(P, s)
    if P["branch_switch"] == "sharp":
        return sx * np.where(X * V >= 0, bl, bu)
    w = 0.5 * (1 + np.tanh(sx * V / P["v_eps"]))
    return sx * (bu + (bl - bu) * w)


def envelope_bounds(P, u, w):
    """(lower, upper) envelope of the gear: the unloading and loading brackets, odd in u."""
    u = np.asarray(u, float)
    s = np.abs(u)
    bl = bracket(P, "loading", s, w) + solid(P, s)
    bu = bracket(P, "unloading", s, w) + solid(P, s)
    return np.where(u >= 0, bu, -bl), np.where(u >= 0, bl, -bu)


def envelope_replay(P, u, w):
    """The envelope gear's force along the sampled path (u_k, w_k) from rest at zero stroke."""
    lo, hi = envelope_bounds(P, u, w)
    F = np.empty(len(u))
    f, u_prev = 0.0, 0.0
    k = P["buffer.K_lock"]
    for i in range(len(u)):
        f = min(max(f + k * (u[i] - u_prev), lo[i]), hi[i])
        u_prev = u[i]
        F[i] = f
    return F


def gear(P, X, V):
    """The gear force that ``P["gear_model"]`` selects, along a path sampled every step."""
    if P["gear_model"] == "envelope":
        return envelope_replay(P, X, V)
    return eq8(P, X, V)


def contact(P, Y, Yd):
    """Coupler contact force, Eqs. 4-7 with the printed friction."""
    cos = P["cospsi"]
    sin = math.sqrt(1 - cos**2)
    d = P["d"]
    Y, Yd = np.asarray(Y, float), np.asarray(Yd, float)
    N = np.where(Y >= d, P["Kc"] * (Y - d) / cos + P["Cc"] * Yd,
                 np.where(Y <= -d, P["Kc"] * (Y + d) / cos + P["Cc"] * Yd, 0.0))
    return cos * N + P["mu"] * sin * N


def branch_work(P, branch, s):
    """Closed-form work of ``branch`` from 0 to stroke s (quasi-static: g3 = 0 or V = 0),
    solid stop included: the integral of Eq. 8's bracket."""
    g = {k: P[f"buffer.{branch}.{k}"] for k in ("F0", "F1", "F2", "F3", "F4", "g1", "g2",
                                                "xmax", "p")}

    def expint(F, gg):
        return F * s if gg == 0 else F * (math.exp(gg * s) - 1) / gg

    w = ((g["F0"] + g["F3"]) * s + expint(g["F1"], g["g1"]) + expint(g["F2"], g["g2"])
         + g["F4"] * g["xmax"] * (s / g["xmax"]) ** (g["p"] + 1) / (g["p"] + 1))
    if P["gear_model"] != "eq8" and s > P["buffer.travel"]:
        w += 0.5 * P["buffer.K_solid"] * (s - P["buffer.travel"]) ** 2
    return w
