"""Shaper designs (ZV-D^n, MZV, EI family), the registry ``SHAPERS`` and ``parse``."""

from __future__ import annotations

import difflib
import functools
import math
import re
import types
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .._validate import _short, as_float
from ..errors import ShaperError
from ._core import TIME_TOL, Shaper, check_mode, damped_factor, residual_phasor

__all__ = ["zv", "zvd", "zvdd", "zvddd", "zvdn", "mzv", "ei", "ei2", "ei3", "ShaperDef", "SHAPERS",
           "parse", "paper_shaper", "DEFAULT_VTOL"]

#: Default vibration tolerance of the EI family and of the insensitivity band (5 %).
DEFAULT_VTOL = 0.05


def _check_vtol(vtol, hi=1.0, who="vtol") -> float:
    v = as_float(who, vtol, error=ShaperError,
                 hint="pass the tolerable residual vibration as a ratio, e.g. 0.05 for 5 %")
    if not 0.0 < v < 1.0:
        raise ShaperError(f"{who} = {v}: must be in (0, 1) (a ratio of the unshaped vibration); "
                          "pass 0.05 for 5 %, not 5")
    if v > hi:
        raise ShaperError(f"{who} = {v}: this design supports vtol in (0, {hi}]; "
                          f"use a smaller tolerance or another shaper")
    return v


def _finish(times, amplitudes, omega, zeta, label) -> Shaper:
    """The designed sequence as a :class:`Shaper`, after checking what the arithmetic gave.

    Times of order ``1/omega`` overflow for a tiny ``omega`` and fall below the 1e-12 s time
    resolution for a huge one (the impulses would merge into one and the shaper would not
    shape): both are refused naming ``omega``.
    """
    t = np.asarray(times, dtype=float)
    a = np.asarray(amplitudes, dtype=float)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise ShaperError(f"omega = {omega} rad/s (zeta = {zeta}): the {label} impulse times "
                          f"{t.tolist()} s are not finite; the frequency is too small to shape, "
                          "give omega in rad/s (at least ~1e-300)")
    if t.size > 1 and np.min(np.diff(t)) <= TIME_TOL * max(1.0, float(t[-1])):
        raise ShaperError(f"omega = {omega} rad/s: the {label} impulses would be "
                          f"{float(np.min(np.diff(t))):.3g} s apart, below the shaper's time "
                          f"resolution of {TIME_TOL:g} s; the frequency is too high to shape "
                          "(give omega in rad/s, not Hz times a large factor)")
    return Shaper(t, a / a.sum(), modes=[(omega, zeta)], label=label)


def _damped(omega, zeta):
    r = damped_factor(zeta)
    wd = omega * r
    K = math.exp(-zeta * math.pi / r)
    return wd, K


# --------------------------------------------------------------------------------------------
# ZV-D^n and MZV: closed forms
# --------------------------------------------------------------------------------------------
def zvdn(omega, zeta=0.0, n: int = 0) -> Shaper:
    """ZV-D^n shaper: zero residual vibration and zero first ``n`` frequency derivatives.

    Parameters
    ----------
    omega : float
        Natural frequency of the mode, rad/s (> 0).
    zeta : float, default: 0.0
        Damping ratio in [0, 1).
    n : int, default: 0
        Number of derivative constraints: ``n = 0`` is ZV (2 impulses), ``1`` ZVD (3),
        ``2`` ZVDD (4); in general ``N = n + 2`` impulses half a damped period apart.

    Returns
    -------
    Shaper

    Notes
    -----
    The paper's Eq. 8 (SPEC §2), with ``N = n + 2``:

    .. math::

        A_i = \\binom{N-1}{i} K^i \\Big/ \\sum_j \\binom{N-1}{j} K^j, \\qquad
        t_i = i\\pi/\\omega_d, \\qquad K = e^{-\\zeta\\pi/\\sqrt{1-\\zeta^2}}

    It solves Eq. 7 for ``p = 0 .. N-2``: the residual phasor and its first ``n`` derivatives
    in ``omega`` vanish at the design mode (a zero of order ``n + 1``). Undamped, the residual at
    frequency ratio ``r = omega / omega_design`` is ``V(r) = |cos(pi r / 2)|^(n+1)``
    (exponent = number of impulses - 1).

    Examples
    --------
    >>> zvdn(1.0, 0.0, 1).amplitudes.tolist()
    [0.25, 0.5, 0.25]
    """
    omega, zeta = check_mode(omega, zeta)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ShaperError(f"n = {n!r}: must be an integer >= 0 (the number of derivative "
                          "constraints: 0 = ZV, 1 = ZVD, 2 = ZVDD)")
    n = int(n)
    if n > 40:
        raise ShaperError(f"n = {n}: at most 40 derivative constraints are supported")
    wd, K = _damped(omega, zeta)
    i = np.arange(n + 2)
    coef = np.array([math.comb(n + 1, int(k)) for k in i], dtype=float) * K ** i
    name = {0: "zv", 1: "zvd", 2: "zvdd", 3: "zvddd"}.get(n, f"zvd{n}")
    with np.errstate(all="ignore"):
        times = i * math.pi / wd if wd > 0 else np.full(i.size, np.inf)
    return _finish(times, coef, omega, zeta, name)


def zv(omega, zeta=0.0) -> Shaper:
    """ZV shaper (2 impulses, half a damped period): ``zvdn(omega, zeta, 0)``.

    Notes
    -----
    Eq. 8 with ``N = 2``; undamped ``A = [1/2, 1/2]`` at ``t = [0, pi/omega]``.
    """
    return zvdn(omega, zeta, 0)


def zvd(omega, zeta=0.0) -> Shaper:
    """ZVD shaper (3 impulses, one damped period): ``zvdn(omega, zeta, 1)``.

    Notes
    -----
    Eq. 8 with ``N = 3``; undamped ``A = [1/4, 1/2, 1/4]``.
    """
    return zvdn(omega, zeta, 1)


def zvdd(omega, zeta=0.0) -> Shaper:
    """ZVDD shaper (4 impulses, 1.5 damped periods): ``zvdn(omega, zeta, 2)``; the paper's
    mode-1 shaper.

    Notes
    -----
    Eq. 8 with ``N = 4``; undamped ``A = [1, 3, 3, 1] / 8``.
    """
    return zvdn(omega, zeta, 2)


def zvddd(omega, zeta=0.0) -> Shaper:
    """ZVDDD shaper (5 impulses, two damped periods): ``zvdn(omega, zeta, 3)``."""
    return zvdn(omega, zeta, 3)


def mzv(omega, zeta=0.0) -> Shaper:
    """MZV ("modified ZV") shaper: 3 impulses 3/8 of a damped period apart.

    Zero vibration at the design mode, 0.75 damped periods long: between ZV (0.5) and ZVD (1)
    in duration and in insensitivity.

    Notes
    -----
    Undamped: ``A = [1 - 1/sqrt2, sqrt2 - 1, 1 - 1/sqrt2]`` at ``t = [0, 3T/8, 3T/4]``: the
    three unit phasors at 0, 135 and 270 degrees cancel. With damping, ``A_i`` is multiplied
    by ``K'^i``, ``K' = exp(-0.75 zeta pi / sqrt(1 - zeta^2))`` (the decay over 3/8 period),
    which keeps the cancellation exact for every ``zeta`` (SPEC §2 residual).

    References
    ----------
    As tabulated in Klipper's ``klippy/extras/shaper_defs.py`` (D. Butyugin); an instance of
    the vector-diagram construction of W. Singhose, W. Seering, N. Singer, "Residual vibration
    reduction using vector diagrams to generate shaped inputs", J. Mech. Des. 116 (1994).
    """
    omega, zeta = check_mode(omega, zeta)
    wd, _ = _damped(omega, zeta)
    Td = 2.0 * math.pi / wd if wd > 0 else math.inf
    Kp = math.exp(-0.75 * zeta * math.pi / damped_factor(zeta))
    a1 = 1.0 - 1.0 / math.sqrt(2.0)
    a = np.array([a1, (math.sqrt(2.0) - 1.0) * Kp, a1 * Kp * Kp])
    with np.errstate(all="ignore"):
        times = np.array([0.0, 0.375, 0.75]) * Td
    return _finish(times, a, omega, zeta, "mzv")


# --------------------------------------------------------------------------------------------
# The EI family: solved from the constraint equations
# --------------------------------------------------------------------------------------------
#: Supported (zeta_max, vtol_max) of the EI family; measured, with margin, as the region where
#: the continuation from zeta = 0 converges to a positive, time-ordered sequence whose humps
#: are the maxima of V between its outer nulls (see docs/shaping.md).
_EI_LIMITS = {"ei": (0.30, 0.20), "ei2": (0.15, 0.20), "ei3": (0.15, 0.10)}
_EI_N = {"ei": 3, "ei2": 4, "ei3": 5}
#: Smallest supported vtol of the EI family. As vtol -> 0 the humps and nulls merge into the
#: multiple zero of ZV-D^n (ei -> zvd, ei2 -> zvdd, ei3 -> zvddd) and the equations become
#: singular; proper solutions were found over the whole damping range down to vtol = 3.2e-6
#: (not at 1e-6, docs/shaping.md), so 1e-5 is supported, with a margin of 3.
_EI_VTOL_MIN = 1e-5


def _ei_undamped(kind: str, v: float):
    """Closed-form undamped EI sequences (times in units of 1/omega)."""
    if kind == "ei":
        A = [(1 + v) / 4, (1 - v) / 2, (1 + v) / 4]
    elif kind == "ei2":
        v2 = v * v
        X = (v2 * (math.sqrt(1 - v2) + 1)) ** (1 / 3)
        a1 = (3 * X * X + 2 * X + 3 * v2) / (16 * X)
        A = [a1, 0.5 - a1, 0.5 - a1, a1]
    else:
        a1 = (1 + 3 * v + 2 * math.sqrt(2 * v * (v + 1))) / 16
        a2 = (1 - v) / 4
        A = [a1, a2, 1 - 2 * (a1 + a2), a2, a1]
    A = np.array(A)
    return math.pi * np.arange(A.size), A


def _ei_features(tau, A):
    """Nulls and humps of the undamped sequence ``(tau, A)`` on ``r`` in [0.2, 1.8]."""
    r = np.linspace(0.2, 1.8, 16001)
    v = np.abs(residual_phasor(tau, A, r, 0.0))
    inner = slice(1, -1)
    mins = r[inner][(v[inner] < v[:-2]) & (v[inner] <= v[2:])]
    maxs = r[inner][(v[inner] > v[:-2]) & (v[inner] >= v[2:])]
    return mins, maxs


def _ei_unpack(x, N):
    return x[:N], np.concatenate([[0.0], x[N:2 * N - 1]]), x[2 * N - 1:]


def _ei_equations(x, kind, zeta, v):
    """Constraint equations in normalised units (design frequency 1, time * omega)."""
    N = _EI_N[kind]
    A, tau, f = _ei_unpack(x, N)
    out = [A.sum() - 1.0]

    def null(r):  # zero residual: real and imaginary parts
        w = residual_phasor(tau, A, r, zeta)
        out.extend((w.real, w.imag))

    def hump(r):  # V = vtol with zero slope: d|w|^2/dr = 2 Re(conj(w) w') = 0
        w = residual_phasor(tau, A, r, zeta)
        d = residual_phasor(tau, A, r, zeta, 1)
        out.extend(((abs(w) ** 2 - v * v) / v, 2.0 * (w.conjugate() * d).real / v))

    if kind == "ei":      # hump at the design frequency, nulls either side
        hump(1.0); null(f[0]); null(f[1])
    elif kind == "ei2":   # null at the design frequency, humps either side, outer nulls
        null(1.0); null(f[0]); null(f[1]); hump(f[2]); hump(f[3])
    else:                 # hump at the design frequency, two nulls and one hump each side
        hump(1.0)
        for r in f[:4]:
            null(r)
        hump(f[4]); hump(f[5])
    return np.array(out)


def _ei_start(kind, v):
    tau, A = _ei_undamped(kind, v)
    mins, maxs = _ei_features(tau, A)
    need = {"ei": (2, 0), "ei2": (2, 2), "ei3": (4, 2)}[kind]
    if (kind == "ei2" and (mins.size < need[0] or maxs.size < need[1])) or (
            kind != "ei2" and (mins.size != need[0] or maxs.size < need[1])):
        return None      # the tolerance is too small (or large) to show the nulls and humps
    if kind == "ei":
        f = list(mins)
    elif kind == "ei2":
        f = [mins[0], mins[-1], maxs[0], maxs[-1]]
    else:
        f = list(mins) + [maxs[0], maxs[-1]]
    return np.concatenate([A, tau[1:], f])


#: Order of the unknown feature frequencies (indices into ``f``, the design frequency as
#: ``None``) from low to high: outer null, hump, null, ... The equations alone do not fix it —
#: two nulls may merge, or a side hump slide past a null, and still satisfy every equation
#: (ei3 at zeta = 0.08, vtol = 0.05 once did: a double null at 1.316 and a "hump" at 1.114
#: with V = 0.0498 between it and the design hump).
_EI_ORDER = {"ei": (0, None, 1), "ei2": (0, 2, None, 3, 1), "ei3": (0, 4, 1, None, 2, 5, 3)}
#: Smallest accepted gap between adjacent features (ratio units).
_EI_GAP = 1e-6
#: Continuation step in zeta: solutions are carried along the grid k * _EI_DZ from the
#: undamped closed form (halved on a rejected step).
_EI_DZ = 0.01


def _ei_accept(x, kind, zeta, v) -> bool:
    """The solution has the promised shape: the equations hold, amplitudes are positive,
    times ordered, and the features alternate null, hump, ..., null in frequency with the
    design frequency in the middle; on a grid between the outer nulls V has exactly the
    design's humps as maxima and never exceeds vtol."""
    N = _EI_N[kind]
    if not np.all(np.isfinite(x)):
        return False
    A, tau, f = _ei_unpack(x, N)
    if np.max(np.abs(_ei_equations(x, kind, zeta, v))) > 1e-11:
        return False
    if np.any(A <= 0) or np.any(np.diff(tau) <= 1e-6):
        return False
    feats = np.array([1.0 if i is None else f[i] for i in _EI_ORDER[kind]])
    if np.any(np.diff(feats) <= _EI_GAP) or feats[0] <= 0:
        return False
    r = np.linspace(feats[0], feats[-1], 8001)
    w = np.abs(residual_phasor(tau, A, r, zeta))
    humps = np.count_nonzero((w[1:-1] > w[:-2]) & (w[1:-1] >= w[2:]))
    return bool(humps == len(feats) // 2 and np.max(w) <= v * (1 + 1e-6))


def _ei_root(x0, kind, z, v):
    """One Newton-type solve from ``x0``; the solution if it is accepted, else None."""
    from scipy.optimize import root

    with np.errstate(all="ignore"):  # trial iterates may leave the physical region
        sol = root(_ei_equations, x0, args=(kind, z, v), method="hybr",
                   options={"xtol": 1e-14})
        return sol.x if _ei_accept(sol.x, kind, z, v) else None


@functools.lru_cache(maxsize=2048)
def _ei_solve(kind: str, zeta: float, v: float) -> tuple | None:
    """The EI solution at ``(zeta, vtol)``, or None when none of the promised shape is found.

    Continuation in zeta from the undamped closed form along the grid ``k * _EI_DZ``: the
    solution at ``zeta`` starts from the one at the grid point below it (cached), so the
    result depends on ``(kind, zeta, vtol)`` only, never on the call history. A rejected
    step is split in halves down to 1e-4.
    """
    if zeta == 0.0:
        try:
            with np.errstate(all="ignore"):
                x0 = _ei_start(kind, v)
        except (ArithmeticError, IndexError, ValueError):
            x0 = None
        if x0 is None or not np.all(np.isfinite(x0)):
            return None
        x = _ei_root(x0, kind, 0.0, v)
        return None if x is None else tuple(x)
    k = max(math.floor(zeta / _EI_DZ - 1e-9), 0)     # the grid point strictly below zeta
    base = _ei_solve(kind, k * _EI_DZ, v)
    if base is None:
        return None
    x, z_done, step = np.array(base), k * _EI_DZ, zeta - k * _EI_DZ
    while z_done < zeta:
        z_try = min(zeta, z_done + step)
        y = _ei_root(x, kind, z_try, v)
        if y is None:
            step /= 2.0
            if step < 1e-4:
                return None
            continue
        x, z_done = y, z_try
    return tuple(x)


def _ei_design(kind: str, omega, zeta, vtol) -> Shaper:
    omega, zeta = check_mode(omega, zeta)
    zmax, vmax = _EI_LIMITS[kind]
    v = _check_vtol(vtol, vmax)
    if v < _EI_VTOL_MIN:
        twin = {"ei": "zvd", "ei2": "zvdd", "ei3": "zvddd"}[kind]
        raise ShaperError(f"vtol = {v:g}: {kind} supports vtol in [{_EI_VTOL_MIN:g}, {vmax:g}]; "
                          f"at smaller tolerances it is {twin} to within vtol (its humps and "
                          f"nulls merge into {twin}'s multiple zero), so use {twin}")
    if zeta > zmax:
        raise ShaperError(f"zeta = {zeta}: {kind} supports damping ratios in [0, {zmax}]; "
                          "use zvd/zvdd (any damping) for a heavily damped mode")
    sol = _ei_solve(kind, zeta, v)
    if sol is None:
        raise ShaperError(f"{kind}(zeta = {zeta}, vtol = {v}): no solution of the {kind} "
                          "shape (humps at vtol with nulls between them, around the design "
                          "frequency) was found; use vtol nearer the default 0.05, less damping, "
                          "or a ZV-D^n shaper (zvd/zvdd/zvddd, exact for any damping)")
    x = np.array(sol)
    A, tau, _ = _ei_unpack(x, _EI_N[kind])
    with np.errstate(all="ignore"):
        times = tau / omega
    return _finish(times, A, omega, zeta, kind)


def ei(omega, zeta=0.0, vtol=DEFAULT_VTOL) -> Shaper:
    """Extra-insensitive (one-hump EI) shaper: 3 impulses, about one damped period.

    Parameters
    ----------
    omega : float
        Design frequency, rad/s.
    zeta : float, default: 0.0
        Damping ratio, supported range [0, 0.3].
    vtol : float, default: 0.05
        Residual vibration allowed at the design frequency, supported range [1e-5, 0.2].

    Returns
    -------
    Shaper

    Notes
    -----
    Solves exactly (``scipy.optimize.root``, continuation in ``zeta`` from the undamped closed
    form) the constraint equations of Singhose et al.: unit sum; ``V = vtol`` and ``dV/domega
    = 0`` at the design frequency (the hump); ``V = 0`` at one frequency below and one above
    (the nulls; real and imaginary parts of the SPEC §2 residual). Undamped this is
    ``A = [(1+V)/4, (1-V)/2, (1+V)/4]`` at ``t = [0, T/2, T]``.

    References
    ----------
    W. Singhose, W. Seering, N. Singer, "Residual vibration reduction using vector diagrams to
    generate shaped inputs", J. Mech. Des. 116 (1994) 654-659.
    """
    return _ei_design("ei", omega, zeta, vtol)


def ei2(omega, zeta=0.0, vtol=DEFAULT_VTOL) -> Shaper:
    """Two-hump EI shaper: 4 impulses, about 1.5 damped periods.

    Notes
    -----
    Constraints: unit sum; ``V = 0`` at the design frequency; two humps (``V = vtol``, zero
    slope) either side; two outer nulls. Undamped closed form ``X = (V^2 (sqrt(1-V^2)+1))^(1/3)``,
    ``A_1 = A_4 = (3X^2 + 2X + 3V^2) / (16X)``, ``A_2 = A_3 = 1/2 - A_1``, ``t_i = i T / 2``.
    Supported: ``zeta`` in [0, 0.15], ``vtol`` in [1e-5, 0.2].

    References
    ----------
    W. Singhose, L. Porter, T. Tuttle, N. Singer, "Vibration reduction using multi-hump input
    shapers", J. Dyn. Sys. Meas. Control 119 (1997) 320-326.
    """
    return _ei_design("ei2", omega, zeta, vtol)


def ei3(omega, zeta=0.0, vtol=DEFAULT_VTOL) -> Shaper:
    """Three-hump EI shaper: 5 impulses, about two damped periods.

    Notes
    -----
    Constraints: unit sum; a hump (``V = vtol``, zero slope) at the design frequency and one
    either side; four nulls between and outside them. Undamped closed form
    ``A_1 = A_5 = (1 + 3V + 2 sqrt(2V(V+1))) / 16``, ``A_2 = A_4 = (1 - V)/4``,
    ``A_3 = 1 - 2(A_1 + A_2)``, ``t_i = i T / 2``. Supported: ``zeta`` in [0, 0.15],
    ``vtol`` in [1e-5, 0.1].

    References
    ----------
    Singhose, Porter, Tuttle, Singer (1997), as for :func:`ei2`.
    """
    return _ei_design("ei3", omega, zeta, vtol)


# --------------------------------------------------------------------------------------------
# The registry
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShaperDef:
    """One row of the shaper table :data:`SHAPERS`.

    Attributes
    ----------
    name : str
        Registry key, also the ``TYPE`` of :func:`parse`.
    design : callable
        ``design(omega, zeta)`` (ZV-D^n, MZV) or ``design(omega, zeta, vtol)`` (EI family).
    impulses : int
        Number of impulses.
    periods : float
        Duration in damped periods at zeta = 0.
    zeta_range : (float, float)
        Supported damping ratios (``hi`` excluded only when it is 1).
    positive : bool
        All amplitudes non-negative.
    zero_at_design : bool
        Zero residual at the design frequency (False for the EI humps).
    uses_vtol : bool
        The design takes a vibration tolerance.
    vtol_max : float
        Largest supported ``vtol`` (1 when unused).
    reference : str
    vtol_min : float, default: 0.0
        Smallest supported ``vtol`` (the EI family: 1e-5).
    """

    name: str
    design: Callable
    impulses: int
    periods: float
    zeta_range: tuple
    positive: bool
    zero_at_design: bool
    uses_vtol: bool
    vtol_max: float
    reference: str
    vtol_min: float = 0.0

    def __call__(self, omega, zeta=0.0, vtol=DEFAULT_VTOL) -> Shaper:
        """Design this shaper; ``vtol`` is passed on only to the designs that use it."""
        if self.uses_vtol:
            return self.design(omega, zeta, vtol)
        return self.design(omega, zeta)

    def supports(self, zeta, vtol=DEFAULT_VTOL) -> bool:
        lo, hi = self.zeta_range
        ok_z = lo <= zeta and (zeta < hi if hi >= 1.0 else zeta <= hi)
        return bool(ok_z and (not self.uses_vtol or (0 < vtol <= self.vtol_max
                                                  and vtol >= self.vtol_min)))


_SINGER = ("N. Singer, W. Seering, 'Preshaping command inputs to reduce system vibration', "
           "J. Dyn. Sys. Meas. Control 112 (1990); paper Eq. 8")
_EI94 = "Singhose, Seering & Singer, J. Mech. Des. 116 (1994)"
_EI97 = "Singhose, Porter, Tuttle & Singer, J. Dyn. Sys. Meas. Control 119 (1997)"

#: The shaper catalogue, ordered by duration. Consumers iterate it; tests run over every row.
SHAPERS = types.MappingProxyType({d.name: d for d in (
    ShaperDef("zv", zv, 2, 0.5, (0.0, 1.0), True, True, False, 1.0, _SINGER),
    ShaperDef("mzv", mzv, 3, 0.75, (0.0, 1.0), True, True, False, 1.0,
              "Klipper shaper_defs.py; vector diagrams, " + _EI94),
    ShaperDef("zvd", zvd, 3, 1.0, (0.0, 1.0), True, True, False, 1.0, _SINGER),
    ShaperDef("ei", ei, 3, 1.0, (0.0, _EI_LIMITS["ei"][0]), True, False, True,
              _EI_LIMITS["ei"][1], _EI94, _EI_VTOL_MIN),
    ShaperDef("zvdd", zvdd, 4, 1.5, (0.0, 1.0), True, True, False, 1.0, _SINGER),
    ShaperDef("ei2", ei2, 4, 1.5, (0.0, _EI_LIMITS["ei2"][0]), True, True, True,
              _EI_LIMITS["ei2"][1], _EI97, _EI_VTOL_MIN),
    ShaperDef("zvddd", zvddd, 5, 2.0, (0.0, 1.0), True, True, False, 1.0, _SINGER),
    ShaperDef("ei3", ei3, 5, 2.0, (0.0, _EI_LIMITS["ei3"][0]), True, False, True,
              _EI_LIMITS["ei3"][1], _EI97, _EI_VTOL_MIN),
)})

_ALIASES = {"2hump_ei": "ei2", "3hump_ei": "ei3", "zvd2": "zvdd", "zvd1": "zvd", "zvd0": "zv",
            "zvd3": "zvddd", "none": "none"}


# --------------------------------------------------------------------------------------------
# parse
# --------------------------------------------------------------------------------------------
def _parse_one(spec: str, vtol) -> Shaper:
    if not isinstance(spec, str):
        raise ShaperError(f"shaper spec {_short(spec)}: must be a string TYPE:OMEGA[:ZETA], "
                          "e.g. 'zvdd:3.161:0.004'")
    parts = spec.strip().split(":")
    kind = parts[0].strip().lower()
    kind = _ALIASES.get(kind, kind)
    if kind == "none" and len(parts) == 1:
        return Shaper.unit()
    if not 2 <= len(parts) <= 3:
        raise ShaperError(f"shaper spec {spec!r}: expected TYPE:OMEGA[:ZETA] "
                          "(OMEGA in rad/s), e.g. 'zvdd:3.161:0.004'")
    m = re.fullmatch(r"zvd(\d+)", kind)
    if kind not in SHAPERS and not m:
        names = list(SHAPERS) + ["zvd<n>", "none"]
        near = difflib.get_close_matches(kind, list(SHAPERS) + list(_ALIASES), n=1, cutoff=0.4)
        hint = f"did you mean {_ALIASES.get(near[0], near[0])!r}? " if near else ""
        raise ShaperError(f"shaper spec {spec!r}: unknown type {parts[0]!r}; {hint}"
                          f"known types: {', '.join(names)}")
    omega = as_float(f"OMEGA in {spec!r}", parts[1], error=ShaperError, positive=True, text=True,
                     hint="give the mode frequency in rad/s")
    zeta = as_float(f"ZETA in {spec!r}", parts[2], error=ShaperError, text=True,
                    hint="give the damping ratio, e.g. 0.004") if len(parts) == 3 else 0.0
    if m:
        return zvdn(omega, zeta, int(m.group(1)))
    return SHAPERS[kind](omega, zeta, vtol)


def parse(spec, *, vtol=DEFAULT_VTOL) -> Shaper:
    """Build a shaper from ``"TYPE:OMEGA[:ZETA]"`` or a list of them (convolved).

    Parameters
    ----------
    spec : str or sequence of str
        ``TYPE`` is a key of :data:`SHAPERS` (or ``zvd<n>`` for ZV-D^n, ``none``); ``OMEGA`` in
        rad/s; ``ZETA`` defaults to 0.
    vtol : float, keyword-only, default: 0.05
        Tolerance passed to the EI designs.

    Returns
    -------
    Shaper
        The convolution of the listed shapers (paper Eq. 9).

    Examples
    --------
    >>> parse(["zvdd:3.161:0.004", "zv:16.954:0.004"]).n_impulses
    8
    """
    if isinstance(spec, str):
        specs = [spec]
    elif isinstance(spec, (list, tuple)):
        specs = list(spec)
    else:
        raise ShaperError(f"shaper spec = {_short(spec)}: must be a string TYPE:OMEGA[:ZETA] or "
                          "a list of them, e.g. 'zvdd:3.161:0.004'")
    vtol = _check_vtol(vtol)
    if not specs:
        raise ShaperError("shaper spec: empty list; give at least one TYPE:OMEGA[:ZETA]")
    out = None
    for s in specs:
        sh = _parse_one(s, vtol)
        out = sh if out is None else out * sh
    return out


def paper_shaper() -> Shaper:
    """The paper's shaper (Sec. 4): ZVDD on mode 1 convolved with ZV on mode 2, zeta = 0.004."""
    return parse(["zvdd:3.161:0.004", "zv:16.954:0.004"])
