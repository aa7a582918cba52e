"""Realisation of a shaper on a controller sample grid (``Shaper.on_grid``)."""

from __future__ import annotations

import math

import numpy as np

from .._cache import LRU, shaper_key
from .._validate import as_float
from ..errors import ShaperError
from ._core import Shaper, damped_factor, residual_phasor

#: A design mode counts as a zero of the shaper when V is below this.
ZERO_TOL = 1e-9
#: A frequency derivative of the residual phasor counts as vanishing below this (relative).
DERIV_TOL = 1e-7
#: The realisation must leave at most this residual at a zero-type design mode.
GRID_TOL = 1e-9
#: Most samples a shaper may span on the grid (beyond, ``dt`` is not a sample period).
MAX_SAMPLES = 1e9
#: Samples per damped period below which ``dt`` is refused.
MIN_SAMPLES_PER_PERIOD = 4


def check_dt(shaper: Shaper, dt) -> float:
    """Validate ``dt`` against every design mode of ``shaper`` (Nyquist-type limit)."""
    dt = as_float("dt", dt, error=ShaperError, positive=True,
                  hint="pass the controller sample period in s")
    with np.errstate(all="ignore"):
        samples = shaper.duration / dt
    if not samples <= MAX_SAMPLES:
        raise ShaperError(f"dt = {dt:g} s: the shaper spans {samples:.3g} samples of dt "
                          f"({shaper.duration:g} s), more than {MAX_SAMPLES:g}; give the "
                          f"controller sample period in s")
    for om, ze in shaper.modes:
        wd = om * damped_factor(ze)
        per = 2.0 * math.pi / wd / dt
        if per <= MIN_SAMPLES_PER_PERIOD:
            raise ShaperError(
                f"dt = {dt:g} s: too coarse for the design mode omega = {om:g} rad/s "
                f"(zeta = {ze:g}): {per:.2f} samples per damped period, need more than "
                f"{MIN_SAMPLES_PER_PERIOD} (omega_d dt < pi/2) to place the impulses half a "
                f"period apart; use dt < {2 * math.pi / wd / MIN_SAMPLES_PER_PERIOD:.4g} s")
    return dt


def _zero_order(shaper: Shaper, om: float, ze: float) -> int:
    """Number of vanishing omega-derivatives of the residual phasor at a zero (Eq. 7)."""
    t, a = shaper.times, shaper.amplitudes
    tau = t - t[-1]
    mag = complex(ze, damped_factor(ze))
    k = 0
    while k < 40:
        d = abs(residual_phasor(t, a, om, ze, k + 1))
        scale = float(np.sum(np.abs(a) * np.abs(mag * tau) ** (k + 1))) or 1.0
        if d > DERIV_TOL * scale:
            break
        k += 1
    return k


def _rows(idx, dt, om, ze, order):
    """Real rows of ``d^order/d omega^order sum_j x_j exp(a omega (t_j - t_ref))``, scaled."""
    tau = (idx - idx[-1]) * dt
    a = complex(ze, damped_factor(ze))
    e = np.exp(a * om * tau) * (a * om * tau) ** order / math.factorial(order)
    return e


def _constraints(shaper: Shaper, idx: np.ndarray, dt: float, max_order=None):
    """Linear constraint system ``C x = b`` on the candidate samples ``idx``."""
    rows, rhs, checks = [np.ones(idx.size)], [1.0], []
    t, a = shaper.times, shaper.amplitudes
    tref = idx[-1] * dt
    for om, ze in dict.fromkeys(shaper.modes):
        v = abs(residual_phasor(t, a, om, ze))
        if v <= ZERO_TOL:
            k = _zero_order(shaper, om, ze)
            if max_order is not None:
                k = min(k, max_order)
            for p in range(k + 1):
                e = _rows(idx, dt, om, ze, p)
                s = max(np.max(np.abs(e)), 1e-300)
                rows += [e.real / s, e.imag / s]
                rhs += [0.0, 0.0]
            checks.append((om, ze, 0.0))
        else:
            # keep the value (and a zero slope, as at an EI hump) of the original residual:
            # sum x_j e^{a om (t_j - t_ref)} = c with |c| = V, phase of the original phasor
            w_ref = complex(np.sum(a * np.exp(complex(ze, damped_factor(ze)) * om
                                              * (t - tref))))
            c = v * w_ref / abs(w_ref)
            e = _rows(idx, dt, om, ze, 0)
            rows += [e.real, e.imag]
            rhs += [c.real, c.imag]
            d = residual_phasor(t, a, om, ze, 1)
            w = residual_phasor(t, a, om, ze)
            slope = 2 * (w.conjugate() * d).real
            if abs(slope) <= DERIV_TOL * max(1.0, shaper.duration) * v:
                e1 = _rows(idx, dt, om, ze, 1) / om  # derivative in omega
                rows.append((np.conj(c) * e1).real)
                rhs.append(0.0)
            checks.append((om, ze, v))
    return np.array(rows), np.array(rhs), checks


def _nonneg_polish(C, b, x0, x):
    """Minimum change from ``x0`` subject to ``C x = b`` and ``x >= lb`` (small QP).

    ``lb`` is 0, except that the last sample keeps at least half its split amplitude, so the
    sequence keeps its end time (the residual at an EI hump depends on it).
    """
    from scipy.optimize import minimize

    lb = np.zeros_like(x0)
    lb[-1] = 0.5 * max(x0[-1], 0.0)
    res = minimize(lambda y: 0.5 * np.sum((y - x0) ** 2), np.maximum(x, lb),
                   jac=lambda y: y - x0, method="SLSQP",
                   bounds=[(lo, None) for lo in lb],
                   constraints=[{"type": "eq", "fun": lambda y: C @ y - b,
                                 "jac": lambda y: C}],
                   options={"ftol": 1e-16, "maxiter": 500})
    y = res.x
    free = y > lb + 1e-10
    for _ in range(5):  # exact re-solve with the active bounds fixed (active-set polish)
        if not free.any():
            return None
        z = lb.copy()
        Cf = C[:, free]
        rhs = b - C[:, ~free] @ lb[~free]
        z[free] = x0[free] + np.linalg.lstsq(Cf, rhs - Cf @ x0[free], rcond=None)[0]
        if np.max(np.abs(C @ z - b)) > 1e-13:
            return None
        if np.all(z >= lb):
            return z
        free &= z > lb
    return None


#: On-grid realisations kept between calls (a Shaper is immutable, so it is shared as is).
_GRID_CACHE = LRU(64, "on_grid")


def realise_on_grid(shaper: Shaper, dt) -> Shaper:
    """See :meth:`Shaper.on_grid`. Kept in a bounded cache keyed on the shaper's exact values
    (times, amplitudes, modes, label) and ``dt``; the result is an immutable ``Shaper``."""
    dt = check_dt(shaper, dt)
    key = shaper_key(shaper)
    return _GRID_CACHE.get(None if key is None else (key, np.float64(dt).tobytes()),
                           lambda: _realise(shaper, dt))


def _realise(shaper: Shaper, dt: float) -> Shaper:
    t, A = shaper.times, shaper.amplitudes
    u = t / dt
    lo = np.floor(u + 1e-9)
    frac = np.where(np.abs(u - np.rint(u)) <= 1e-9, 0.0, u - lo)
    base = np.rint(u).astype(np.int64)
    lo = lo.astype(np.int64)
    # split each impulse linearly between its neighbouring samples
    cand0 = {}
    for k in range(t.size):
        if frac[k] == 0.0:
            cand0[base[k]] = cand0.get(base[k], 0.0) + A[k]
        else:
            cand0[lo[k]] = cand0.get(lo[k], 0.0) + A[k] * (1 - frac[k])
            cand0[lo[k] + 1] = cand0.get(lo[k] + 1, 0.0) + A[k] * frac[k]
    if not shaper.modes:
        idx = np.array(sorted(cand0))
        x = np.array([cand0[i] for i in idx])
        return _build(shaper, idx, x, dt)

    accepted = None
    signed = False  # an exact realisation exists, but only with a negative amplitude
    end = max(cand0)  # the last sample of the split sequence
    for max_order in (None, 1, 0):  # derivative constraints are best effort
        for widen in range(4):      # more neighbouring samples, more freedom
            ids = set()
            for i in cand0:
                ids.update(range(max(0, i - widen), i + widen + 1))
            idx = np.array(sorted(ids), dtype=np.int64)
            x0 = np.array([cand0.get(i, 0.0) for i in idx])
            C, b, checks = _constraints(shaper, idx, dt, max_order)
            x = x0 + np.linalg.lstsq(C, b - C @ x0, rcond=None)[0]
            if np.max(np.abs(C @ x - b)) > 1e-12:
                continue
            if not _meets(shaper, idx, x, dt, checks):
                continue  # e.g. the last sample lost its amplitude (hump value moves)
            if shaper.is_positive and x.min() < 0:
                signed = True
                y = _nonneg_polish(C, b, x0, x)
                if (y is None or not _meets(shaper, idx, y, dt, checks)) and idx[-1] > end:
                    # The samples added after the end have no split amplitude, so the QP may
                    # empty the last one; the sequence then ends earlier and the residual at
                    # an EI hump (taken at the last impulse) moves. Retry with the widened
                    # samples up to the end only, the end sample keeping half its split.
                    idx = idx[idx <= end]
                    x0 = np.array([cand0.get(i, 0.0) for i in idx])
                    C, b, checks = _constraints(shaper, idx, dt, max_order)
                    x = x0 + np.linalg.lstsq(C, b - C @ x0, rcond=None)[0]
                    y = None
                    if np.max(np.abs(C @ x - b)) <= 1e-12:
                        y = x if x.min() >= 0 else _nonneg_polish(C, b, x0, x)
                if y is None or not _meets(shaper, idx, y, dt, checks):
                    continue
                x = y
            accepted = (idx, x, checks)
            break
        if accepted:
            break
    if accepted is None:
        if signed:
            raise ShaperError(
                f"dt = {dt:g} s: {shaper.label or 'the'} shaper is positive, but on this grid "
                "its constraint equations hold only with a negative amplitude (no non-negative "
                "realisation found within 3 samples of the impulses); use a smaller or "
                "slightly different dt")
        raise ShaperError(f"dt = {dt:g} s: the constraint equations of {shaper.label or 'the'} "
                          "shaper cannot be satisfied on this grid; use a smaller dt")
    idx, x, checks = accepted
    return _build(shaper, idx, x, dt)


def _meets(shaper, idx, x, dt, checks) -> bool:
    """The realised sequence has the original's residual at every design mode."""
    try:
        out = _build(shaper, idx, x, dt)
    except ShaperError:
        return False
    return all(abs(out.residual_vibration(om, ze) - target) <= GRID_TOL
               for om, ze, target in checks)


def _build(shaper, idx, x, dt) -> Shaper:
    x = np.where(np.abs(x) < 1e-15, 0.0, x)
    keep = x != 0.0
    idx, x = idx[keep], x[keep]
    idx = idx - idx[0]
    return Shaper(idx.astype(float) * dt, x / x.sum(), modes=shaper.modes,
                  label=f"{shaper.label}@dt={dt:g}" if shaper.label else f"@dt={dt:g}")
