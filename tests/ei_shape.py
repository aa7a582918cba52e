"""A reusable check that an EI-family shaper has the shape its name promises.

Second method: it looks only at the public :class:`~flexslew.shaping.Shaper` (times, amplitudes)
and its sensitivity curve, never at the solver's unknowns. A proper EI design of ``nh`` humps
(``ei`` 1, ``ei2`` 2, ``ei3`` 3; Singhose et al. 1994, 1997) has, inside the insensitivity
band around the design frequency, exactly the alternating pattern

    null, hump, null, hump, ..., hump, null          (nh humps, nh + 1 nulls)

with every hump equal to ``vtol``, every null an exact zero of ``V``, the hump set bracketing
the design frequency (``ei``/``ei3``: the middle hump AT it; ``ei2``: the middle null at it, one
hump either side), and all amplitudes positive. :func:`ei_defects` lists what is wrong (empty
list = proper); the tests and the docs study (docs/make_ei_study.py) both use it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

HUMPS = {"ei": 1, "ei2": 2, "ei3": 3}
#: A refined hump must equal vtol to this relative tolerance (the solve gives ~1e-11).
HUMP_RTOL = 1e-6
#: A refined null must be below this (the solve gives exact zeros, ~1e-12).
NULL_ATOL = 1e-6
#: The middle hump (ei, ei3) or null (ei2) must sit this close to the design ratio 1.
CENTRE_TOL = 1e-6

_R = np.linspace(0.02, 4.0, 39801)   # frequency ratio grid, step 1e-4


def _refine(f, a, b):
    res = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-12})
    return float(res.x), float(res.fun)


def ei_features(shaper, zeta, vtol):
    """Refined extrema of ``V(r)``, ``r = omega / omega_design`` on [0.02, 4].

    Returns ``(kinds, ratios, values)``: ``kinds`` a string of ``'n'`` (local minimum) and
    ``'h'`` (local maximum) in frequency order, their ratios and ``V`` values, each refined by
    a bounded scalar search between the grid neighbours (step 1e-4).
    """
    (omega, _), = shaper.modes
    V = lambda r: float(shaper.residual_vibration(omega * r, zeta))  # noqa: E731
    v = shaper.residual_vibration(omega * _R, zeta)
    kinds, ratios, values = [], [], []
    for j in range(1, _R.size - 1):
        if v[j] > v[j - 1] and v[j] >= v[j + 1]:
            x, f = _refine(lambda r: -V(r), _R[j - 1], _R[j + 1])
            kinds.append("h"), ratios.append(x), values.append(-f)
        elif v[j] < v[j - 1] and v[j] <= v[j + 1]:
            x, f = _refine(lambda r: V(r) ** 2, _R[j - 1], _R[j + 1])
            kinds.append("n"), ratios.append(x), values.append(float(np.sqrt(f)))
    return "".join(kinds), np.array(ratios), np.array(values)


def ei_defects(shaper, kind, zeta, vtol) -> list[str]:
    """What keeps ``shaper`` from being a proper ``kind`` EI design at ``(zeta, vtol)``.

    An empty list means proper. The design frequency is the shaper's single design mode.
    The ``2 nh + 1`` extrema centred on the one nearest ``r = 1`` must alternate null, hump,
    ..., null (a hump at the centre for ``ei``/``ei3``, a null for ``ei2``); every hump equals
    ``vtol`` and every null is zero, so ``V <= vtol`` between the outer nulls. (Beyond them
    ``V`` may stay below ``vtol`` when the mode is well damped: no condition there.)
    """
    nh = HUMPS[kind]
    bad = []
    if np.any(shaper.amplitudes <= 0):
        bad.append(f"amplitudes not all positive: {shaper.amplitudes.tolist()}")
    kinds, ratios, values = ei_features(shaper, zeta, vtol)
    want = "n" + "hn" * nh
    c = int(np.argmin(np.abs(ratios - 1.0))) if ratios.size else -1
    lo, hi = c - nh, c + nh + 1
    got = kinds[max(lo, 0):hi] if c >= 0 else ""
    if got != want or lo < 0:
        near = slice(max(c - nh - 1, 0), c + nh + 2)
        where = ", ".join(f"{k}@{x:.4f}(V={y:.3g})" for k, x, y in
                          zip(kinds[near], ratios[near], values[near]))
        bad.append(f"extrema around r = 1 are {got!r}, expected {want!r}: {where}")
        return bad
    r, y = ratios[lo:hi], values[lo:hi]
    for x, h in zip(r[1::2], y[1::2]):
        if abs(h - vtol) > HUMP_RTOL * vtol:
            bad.append(f"hump at r = {x:.6f} has V = {h:.8g}, not vtol = {vtol:g}")
    for x, n in zip(r[0::2], y[0::2]):
        if n > NULL_ATOL:
            bad.append(f"minimum at r = {x:.6f} has V = {n:.3g}, not a null (< {NULL_ATOL:g})")
    if abs(r[nh] - 1.0) > CENTRE_TOL:
        bad.append(f"middle {'null' if nh % 2 == 0 else 'hump'} at r = {r[nh]:.6f}, "
                   "not at the design frequency")
    return bad
