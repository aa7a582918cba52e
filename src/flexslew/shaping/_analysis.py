"""Analysis of shapers: sensitivity curve, insensitivity band, robust selection, figure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import _short, as_float, as_vector
from ..errors import ShaperError
from ._core import Shaper, check_mode
from ._designs import DEFAULT_VTOL, SHAPERS, _check_vtol

__all__ = ["sensitivity", "insensitivity", "design_robust", "design_robust_modes",
           "RobustDesign", "RobustCandidate", "plot_sensitivity"]

#: Relative slack on ``V <= vtol`` (an EI hump equals vtol up to round-off).
_SLACK = 1e-9
#: Durations within this relative difference count as a tie in design_robust.
_TIE = 5e-3


def _check_shaper(shaper):
    if not isinstance(shaper, Shaper):
        raise ShaperError(f"shaper: expected a flexslew.shaping.Shaper, got "
                          f"{type(shaper).__name__}; build one with zvd(...) or parse(...)")
    return shaper


def sensitivity(shaper: Shaper, omegas, zeta=0.0) -> np.ndarray:
    """The sensitivity curve: residual vibration ``V(omega, zeta)`` over ``omegas``.

    Parameters
    ----------
    shaper : Shaper
    omegas : array_like
        Frequencies, rad/s.
    zeta : float, default: 0.0
        Damping ratio of the plant mode.

    Returns
    -------
    ndarray
        ``V`` at each frequency (SPEC §2 residual).
    """
    _check_shaper(shaper)
    om = as_vector("omegas", omegas, error=ShaperError, hint="frequencies in rad/s")
    if np.any(om < 0):
        i = int(np.flatnonzero(om < 0)[0])
        raise ShaperError(f"omegas[{i}] = {om[i]}: must be >= 0 rad/s")
    return np.asarray(shaper.residual_vibration(om, zeta), dtype=float)


def _band_edge(shaper, omega, zeta, vtol, direction):
    """First crossing of ``V = vtol`` walking from ``omega`` in ``direction`` (-1 or +1)."""
    from scipy.optimize import brentq

    limit = vtol * (1 + _SLACK)
    if direction < 0:
        r = np.linspace(1.0, 1e-6, 20001)
    else:
        r = 1.0 + np.linspace(0.0, 9.0, 90001)
    v = shaper.residual_vibration(omega * r, zeta)
    out = np.flatnonzero(v > limit)
    if out.size == 0:
        return 0.0 if direction < 0 else np.inf
    j = int(out[0])
    a, b = omega * r[j - 1], omega * r[j]
    f = lambda w: shaper.residual_vibration(w, zeta) - vtol  # noqa: E731
    fa = f(a)
    if fa > 0:  # touching point at round-off level: the last point inside is the edge
        return float(a)
    return float(brentq(f, min(a, b), max(a, b), xtol=1e-14 * omega, rtol=1e-14))


def insensitivity(shaper: Shaper, omega_design, zeta=0.0, vtol=DEFAULT_VTOL) -> tuple:
    """The insensitivity band: frequencies around ``omega_design`` where ``V <= vtol``.

    Parameters
    ----------
    shaper : Shaper
    omega_design : float
        Frequency the band is grown from, rad/s (the mode the shaper targets).
    zeta : float, default: 0.0
        Damping ratio of the plant mode.
    vtol : float, default: 0.05
        Tolerable residual vibration (ratio).

    Returns
    -------
    (lo, hi) : tuple of float
        Band edges in rad/s (``hi`` may be ``inf``). The normalised insensitivity is
        ``(hi - lo) / omega_design``.

    Raises
    ------
    ShaperError
        If ``V(omega_design) > vtol``: the shaper does not suppress this mode.

    Notes
    -----
    A walk on a fine grid (step 1e-4 omega_design) finds the first sample outside the band on
    each side; ``scipy.optimize.brentq`` then solves ``V(omega) = vtol`` to ~1e-14 relative.
    """
    _check_shaper(shaper)
    omega, zeta = check_mode(omega_design, zeta, name="omega_design")
    vtol = _check_vtol(vtol)
    v0 = shaper.residual_vibration(omega, zeta)
    if v0 > vtol * (1 + _SLACK):
        raise ShaperError(f"omega_design = {omega:g} rad/s: V = {v0:.4g} > vtol = {vtol:g} at "
                          "the design frequency, so there is no band; check the frequency "
                          "or raise vtol")
    return (_band_edge(shaper, omega, zeta, vtol, -1), _band_edge(shaper, omega, zeta, vtol, +1))


def _worst(shaper, lo, hi, zeta) -> float:
    """Maximum of V on [lo, hi]: fine grid, then a bounded refinement of the peak."""
    from scipy.optimize import minimize_scalar

    w = np.linspace(lo, hi, 4001)
    v = shaper.residual_vibration(w, zeta)
    j = int(np.argmax(v))
    best = float(v[j])
    if 0 < j < w.size - 1:
        res = minimize_scalar(lambda x: -shaper.residual_vibration(x, zeta),
                              bounds=(w[j - 1], w[j + 1]), method="bounded",
                              options={"xatol": 1e-12 * hi})
        best = max(best, -float(res.fun))
    return best


@dataclass(frozen=True)
class RobustCandidate:
    """One evaluated row of the registry in :func:`design_robust`."""

    name: str
    duration: float
    worst_residual: float
    ok: bool
    note: str


@dataclass(frozen=True)
class RobustDesign:
    """Result of :func:`design_robust` / :func:`design_robust_modes`.

    Attributes
    ----------
    shaper : Shaper
        The chosen shaper (the convolution of the per-mode choices for several modes).
    choice : str
        Registry name of the choice (``"zvd*ei"`` for several modes).
    reason : str
        Why: the choice's worst residual over the band and why each shorter candidate failed.
    candidates : tuple of RobustCandidate
        Every registry row evaluated (single mode), in registry order.
    parts : tuple of RobustDesign
        Per-mode results (several modes); empty for one mode.
    """

    shaper: Shaper
    choice: str
    reason: str
    candidates: tuple = ()
    parts: tuple = ()


def _check_freq_error(freq_error) -> float:
    e = as_float("freq_error", freq_error, error=ShaperError, nonnegative=True,
                 hint="pass the relative frequency uncertainty, e.g. 0.2 for +-20 %")
    if not e < 1.0:
        raise ShaperError(f"freq_error = {e}: must be in [0, 1) (a relative error); "
                          "pass 0.2 for +-20 %, not 20")
    return e


def design_robust(omega, zeta=0.0, freq_error=0.1, vtol=DEFAULT_VTOL) -> RobustDesign:
    """The shortest registry shaper whose residual stays <= ``vtol`` over
    ``omega (1 +- freq_error)``.

    Parameters
    ----------
    omega : float
        Nominal frequency, rad/s.
    zeta : float, default: 0.0
        Damping ratio.
    freq_error : float, default: 0.1
        Relative frequency uncertainty in [0, 1).
    vtol : float, default: 0.05
        Tolerable residual vibration; also the EI designs' tolerance.

    Returns
    -------
    RobustDesign

    Raises
    ------
    ShaperError
        When no registry shaper meets the requirement (the message gives the best one).

    Notes
    -----
    Every row of :data:`SHAPERS` whose damping (and ``vtol``) range admits the input is designed
    at ``omega``; its worst residual over the band is found on a fine grid refined at the peak.
    Among those within tolerance the shortest wins; candidates within 0.5 % of the shortest
    duration (ZVD and EI, whose lengths differ only through damping) count as a tie, broken by
    the smaller worst residual over the band.
    """
    omega, zeta = check_mode(omega, zeta)
    e = _check_freq_error(freq_error)
    vtol = _check_vtol(vtol)
    lo, hi = omega * (1 - e), omega * (1 + e)
    cands, designs = [], {}
    for d in SHAPERS.values():
        if not d.supports(zeta, vtol):
            why = (f"vtol {vtol:g} outside (0, {d.vtol_max:g}]"
                   if d.supports(zeta) else
                   f"zeta {zeta:g} outside [{d.zeta_range[0]:g}, {d.zeta_range[1]:g}]")
            cands.append(RobustCandidate(d.name, float("nan"), float("nan"), False,
                                         f"not applicable: {why}"))
            continue
        s = d(omega, zeta, vtol)
        worst = _worst(s, lo, hi, zeta)
        ok = worst <= vtol * (1 + _SLACK)
        cands.append(RobustCandidate(d.name, s.duration, worst, ok,
                                     "meets vtol" if ok else "residual above vtol"))
        designs[d.name] = s
    good = [c for c in cands if c.ok]
    band = f"omega = {omega:g} rad/s +- {100 * e:g} % ({lo:.6g}..{hi:.6g} rad/s)"
    if not good:
        tried = [c for c in cands if np.isfinite(c.worst_residual)]
        best = min(tried, key=lambda c: c.worst_residual)
        raise ShaperError(f"design_robust: no shaper in SHAPERS keeps V <= {vtol:g} over {band}; "
                          f"the best, {best.name}, reaches V = {best.worst_residual:.4g}; "
                          "raise vtol, reduce freq_error, or convolve two shapers detuned "
                          "across the band")
    shortest = min(c.duration for c in good)
    # near-ties (within _TIE of the shortest, e.g. ZVD and EI): the smaller worst residual wins
    ties = [c for c in good if c.duration <= shortest * (1 + _TIE)]
    pick = min(ties, key=lambda c: (c.worst_residual, c.duration))
    shorter = [c for c in cands if c.name != pick.name and
               (not np.isfinite(c.duration) or c.duration <= pick.duration * (1 + _TIE))]
    lines = [f"{pick.name} ({pick.duration:.6g} s): worst V = {100 * pick.worst_residual:.3g} % "
             f"<= {100 * vtol:g} % over {band}"]
    for c in shorter:
        if not np.isfinite(c.duration):
            lines.append(f"{c.name}: {c.note}")
        elif c.ok:
            lines.append(f"{c.name} ({c.duration:.6g} s) also meets vtol, within "
                         f"{100 * _TIE:g} % of the duration, but its worst V is higher "
                         f"({100 * c.worst_residual:.3g} %)")
        else:
            lines.append(f"{c.name} ({c.duration:.6g} s) too sensitive: worst V = "
                         f"{100 * c.worst_residual:.3g} %")
    return RobustDesign(designs[pick.name], pick.name, "; ".join(lines), tuple(cands))


def design_robust_modes(modes, freq_error=0.1, vtol=DEFAULT_VTOL) -> RobustDesign:
    """:func:`design_robust` for several modes, convolving the per-mode choices.

    Parameters
    ----------
    modes : sequence of (omega, zeta)
        Modes to suppress, rad/s and ratio.
    freq_error : float or sequence of float, default: 0.1
        Relative frequency uncertainty, one value for all modes or one per mode.
    vtol : float, default: 0.05

    Returns
    -------
    RobustDesign
        ``shaper`` is the convolution (Eq. 9), ``parts`` the per-mode results.

    Notes
    -----
    The residual of a convolution is the product of its factors' residuals, and a positive
    shaper has ``V <= 1`` everywhere, so each mode stays within ``vtol`` over its band.
    """
    if isinstance(modes, (str, bytes, dict)) or not hasattr(modes, "__iter__"):
        raise ShaperError(f"modes = {_short(modes)}: must be a sequence of (omega, zeta) pairs")
    ms = list(modes)
    if not ms:
        raise ShaperError("modes: empty; give at least one (omega, zeta) pair")
    errs = as_vector("freq_error", freq_error, error=ShaperError,
                     hint="one relative error for all modes or one per mode")
    if errs.size == 1:
        errs = np.full(len(ms), errs[0])
    elif errs.size != len(ms):
        raise ShaperError(f"freq_error: has {errs.size} entries, expected 1 or {len(ms)} "
                          "(one per mode)")
    parts = []
    for i, m in enumerate(ms):
        try:
            om, ze = m
        except (TypeError, ValueError):
            raise ShaperError(f"modes[{i}] = {_short(m)}: must be an (omega, zeta) "
                              "pair") from None
        try:
            parts.append(design_robust(om, ze, float(errs[i]), vtol))
        except ShaperError as exc:
            raise ShaperError(f"modes[{i}] = {_short(m)}: {exc}") from None
    shaper = parts[0].shaper
    for p in parts[1:]:
        shaper = shaper * p.shaper
    reason = " | ".join(f"mode {i + 1}: {p.reason}" for i, p in enumerate(parts))
    return RobustDesign(shaper, "*".join(p.choice for p in parts), reason, (), tuple(parts))


def plot_sensitivity(curves, path, *, vtol=DEFAULT_VTOL, ratio=(0.0, 2.5), title=None):
    """Write a sensitivity figure: ``V`` against ``omega / omega_design``, one line per shaper.

    Parameters
    ----------
    curves : sequence of (label, Shaper, omega_design, zeta)
    path : str or path-like
        Output file (format from the suffix).
    vtol : float, keyword-only, default: 0.05
        Level drawn as a dashed line.
    ratio : (float, float), keyword-only
        Range of ``omega / omega_design``.
    title : str, keyword-only, optional

    Returns
    -------
    pathlib.Path
    """
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = np.linspace(max(ratio[0], 1e-3), ratio[1], 1500)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=120)
    for label, shaper, om, ze in curves:
        ax.plot(r, 100 * sensitivity(shaper, om * r, ze), label=label, lw=1.4)
    ax.axhline(100 * vtol, color="k", ls="--", lw=1, label=f"vtol = {100 * vtol:g} %")
    ax.set_xlabel(r"frequency ratio $\omega / \omega_{design}$")
    ax.set_ylabel("residual vibration V [%]")
    ax.set_xlim(r[0], r[-1])
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="upper center")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
