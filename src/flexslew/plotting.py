"""Figures of a slew in the paper's layout, and overlays comparing cases (Matplotlib, Agg).

``plot_result`` draws the two panels of the paper's Figs. 4, 6-10: (a) hub angle with its
reference, rate, commanded and applied torque; (b) the first two modal displacements and the
vibration energy ``E(t)``. ``plot_overlay`` compares several runs on one quantity (energy on a
log scale, torque). Every function returns the ``Figure`` and saves it when given a path.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_result", "plot_overlay", "image_formats", "check_image_name", "DEFAULT_DPI"]

#: Resolution of saved figures (modest: ``flexslew reproduce`` writes a dozen of them).
DEFAULT_DPI = 90

_DEG = 180.0 / math.pi


def _figure(rows, cols, *, figsize, hspace=0.12):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # No pyplot: no global figure registry, and the user's pyplot backend is left alone; the
    # figure is drawn by Agg (its own canvas), on any machine, with or without a display.
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.9, wspace=0.22,
                        hspace=hspace)
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False)
    return fig, axes


#: Points per line after envelope decimation (about two per horizontal pixel).
MAX_POINTS = 1600


def _envelope(t, y, max_points: int = MAX_POINTS):
    """Decimate a long series for drawing without hiding anything: per bin of samples keep its
    minimum and its maximum, in time order. A chattering torque still draws as its full band, a
    smooth signal is unchanged to the eye, and drawing costs O(max_points), not O(samples)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.size
    bins = max_points // 2
    if n <= max_points:
        return t, y
    per = -(-n // bins)
    m = (n // per) * per
    yb = y[:m].reshape(-1, per)
    tb = t[:m].reshape(-1, per)
    with np.errstate(invalid="ignore"):
        i_lo = np.nanargmin(np.where(np.isnan(yb), np.inf, yb), axis=1)
        i_hi = np.nanargmax(np.where(np.isnan(yb), -np.inf, yb), axis=1)
    first = np.minimum(i_lo, i_hi)
    second = np.maximum(i_lo, i_hi)
    rows = np.arange(yb.shape[0])
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    allnan = np.all(np.isnan(yb), axis=1).repeat(2)
    yy[allnan] = np.nan
    if m < n:
        tt = np.concatenate([tt, t[m:]])
        yy = np.concatenate([yy, y[m:]])
    return tt, yy


def _line(ax, t, y, *args, **kw):
    return ax.plot(*_envelope(t, y), *args, **kw)


#: Share of the samples at which the slope reverses above which a series "chatters" and is
#: drawn as its band (min..max per bin) with its mean, not as a line.
CHATTER_SHARE = 0.2


def chatters(y) -> bool:
    """True when ``y`` reverses its slope at more than ``CHATTER_SHARE`` of its samples (a
    sign-law torque switching at the sample rate)."""
    d = np.diff(np.asarray(y, dtype=float))
    d = d[d != 0.0]
    if d.size < 10:
        return False
    return float(np.mean(np.signbit(d[1:]) != np.signbit(d[:-1]))) > CHATTER_SHARE


def _band(ax, t, y, *, color, label, bins: int = MAX_POINTS // 4, alpha=0.25, lw=0.9):
    """A chattering series drawn so it can be read: per bin of samples the band min..max
    (shaded) and the mean (line)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    per = max(1, -(-y.size // bins))
    m = (y.size // per) * per
    if m == 0:
        return ax.plot(t, y, color=color, lw=lw, label=label)
    yb, tb = y[:m].reshape(-1, per), t[:m].reshape(-1, per)
    tc = tb.mean(axis=1)
    ax.fill_between(tc, yb.min(axis=1), yb.max(axis=1), color=color, alpha=alpha, lw=0,
                    label=f"{label}: band (min..max per {per * (t[1] - t[0]):.3g} s)")
    return ax.plot(tc, yb.mean(axis=1), color=color, lw=lw, label=f"{label}: mean")


def _torque(ax, t, y, **kw):
    if chatters(y):
        return _band(ax, t, y, color=kw.get("color", "C3"), label=kw.get("label", ""),
                     lw=kw.get("lw", 0.9))
    return _line(ax, t, y, **kw)


def _save(fig, path, dpi):
    """Save to ``path`` when given: rendered in memory, written through
    :class:`flexslew._outdir.OutputDir` (atomic, a planted symlink replaced, never followed;
    OS failures and an unknown image format as ``OutputError``)."""
    if path is not None:
        from pathlib import Path

        from ._outdir import OutputDir
        p = Path(path)
        check_image_name(p.name, what=str(p))
        OutputDir(p.parent, what="figure directory").write_figure(p.name, fig, dpi=dpi)
    return fig


def image_formats() -> list[str]:
    """The file suffixes Matplotlib can write (``png``, ``pdf``, ``svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase
    return sorted(FigureCanvasBase.get_supported_filetypes())


def check_image_name(name: str, *, what: str) -> str:
    """The image format of file ``name`` (its suffix), or ``OutputError`` naming ``what``."""
    from pathlib import Path

    from .errors import OutputError
    fmt = Path(name).suffix.lstrip(".").lower()
    formats = image_formats()
    if fmt not in formats:
        given = f"unknown image format {fmt!r}" if fmt else "no image format suffix"
        raise OutputError(f"{what}: {given}; end the file name with one of "
                          f"{', '.join('.' + f for f in formats)} (e.g. .png, .pdf, .svg)")
    return fmt


def plot_result(result, path=None, title: str | None = None, *, dpi: int = DEFAULT_DPI):
    """The paper's two-panel figure of one run.

    Parameters
    ----------
    result : SimResult
    path : str or Path, optional
        Save the figure there (the format from the suffix, e.g. ``.png``).
    title : str, optional
        Default: the controller's name and the shaper's label.
    dpi : int, keyword-only, default: ``DEFAULT_DPI``

    Returns
    -------
    matplotlib.figure.Figure
        Left column (a): hub angle (deg) with the reference ``theta_m`` and the target, rate
        (deg/s), torque command and applied torque (N m) with the limits. Right column (b):
        modal displacements ``q_1``, ``q_2`` and the energy ``E(t)`` (all modes).
    """
    r = result
    t = r.t
    fig, ax = _figure(3, 2, figsize=(11, 7.5))
    a0, a1, a2 = ax[:, 0]
    b0, b1, b2 = ax[:, 1]
    target = r.hold * _DEG             # what the step metrics measure against
    _line(a0, t, r.theta * _DEG, lw=1.2, label=r"$\theta$")
    _line(a0, t, r.theta_ref * _DEG, "--", lw=1.0, label=r"reference $\theta_m$")
    a0.axhline(target, color="0.6", lw=0.8, ls=":", label=f"target {target:g}°")
    a0.set_ylabel("hub angle [deg]")
    a0.legend(loc="lower right", fontsize=8)
    _line(a1, t, r.theta_rate * _DEG, lw=1.0, label=r"$\dot\theta$")
    _line(a1, t, r.theta_ref_rate * _DEG, "--", lw=0.9, label=r"$\dot\theta_m$")
    a1.set_ylabel("rate [deg/s]")
    a1.legend(loc="upper right", fontsize=8)
    _torque(a2, t, r.torque_command, lw=0.6, color="0.55", label="command $u_c$")
    _torque(a2, t, r.torque, lw=0.9, color="C3", label="applied $T$")
    lo, hi = r.actuator.limits
    for lim in (lo, hi):
        a2.axhline(lim, color="k", lw=0.6, ls=":")
    span = hi - lo
    a2.set_ylim(lo - 0.15 * span, hi + 0.15 * span)
    a2.set_ylabel("torque [N m]")
    a2.set_xlabel("time [s]")
    a2.legend(loc="upper right", fontsize=8)
    n = r.q.shape[1]
    for i, axq in enumerate((b0, b1)):
        if i < n:
            _line(axq, t, r.q[:, i], lw=0.9, color=f"C{i + 4}")
            axq.set_ylabel(f"$q_{i + 1}$ [√kg m]")
        else:
            axq.text(0.5, 0.5, f"no mode {i + 1}", ha="center", transform=axq.transAxes)
    _line(b2, t, r.energy, lw=0.9, color="C2")
    b2.set_ylabel("energy $E$ [J]")
    b2.set_xlabel("time [s]")
    b2.axvline(r.residual_after, color="0.6", lw=0.8, ls=":")
    for axx in ax.ravel():
        axx.grid(True, lw=0.3, alpha=0.6)
        axx.set_xlim(t[0], t[-1])
    ax[0, 0].set_title("(a) hub angle, rate, torque", fontsize=10)
    ax[0, 1].set_title("(b) modal displacements, vibration energy", fontsize=10)
    if title is None:
        label = getattr(r.shaper, "label", "") if r.shaper is not None else ""
        title = getattr(r.controller, "name", "") + (f" + IS ({label})" if label else "")
    fig.suptitle(title)
    return _save(fig, path, dpi)


_QUANTITIES = {
    "energy": ("energy $E$ [J] (log scale)", lambda r: r.energy, True),
    "torque": ("applied torque [N m]", lambda r: r.torque, False),
    "theta": ("hub angle [deg]", lambda r: r.theta * _DEG, False),
    "error": ("|θ - target| [deg]", lambda r: np.abs(r.theta - r.hold) * _DEG, True),
}


def plot_overlay(results: dict, quantity: str = "energy", path=None, title: str | None = None,
                 *, panels=None, dpi: int = DEFAULT_DPI):
    """Overlay one quantity of several runs: ``results`` maps a label to a ``SimResult``.

    Parameters
    ----------
    results : dict
        ``{label: SimResult}``; colours follow this order.
    quantity : {"energy", "torque", "theta", "error"}
        ``energy`` and ``error`` (|theta - target|) on a log scale.
    path, title : optional
    panels : list of (panel title, list of labels), keyword-only, optional
        Split the overlay into stacked panels sharing the time axis (e.g. the smooth laws and
        the switching ones, whose torque bands would hide the others). Default: one panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if quantity not in _QUANTITIES:
        raise ValueError(f"quantity = {quantity!r}: must be one of {', '.join(_QUANTITIES)}")
    ylabel, get, log = _QUANTITIES[quantity]
    panels = panels or [(None, list(results))]
    colours = {label: f"C{i % 10}" for i, label in enumerate(results)}
    fig, ax = _figure(len(panels), 1, figsize=(10, 1.2 + 3.0 * len(panels)),
                      hspace=0.3)
    for a, (ptitle, labels) in zip(ax[:, 0], panels):
        for label in labels:
            r = results[label]
            y = np.asarray(get(r), dtype=float)
            if log:
                y = np.where(y > 0, y, np.nan)
            if quantity == "torque" and chatters(y):
                _band(a, r.t, y, color=colours[label], label=label, lw=0.7)
            else:
                _line(a, r.t, y, lw=0.8 if quantity != "torque" else 0.6, label=label,
                      color=colours[label], alpha=0.9)
        if log:
            a.set_yscale("log")
            top = max((np.nanmax(np.where(get(results[k]) > 0, get(results[k]), np.nan))
                       for k in labels), default=np.nan)
            if np.isfinite(top):
                a.set_ylim(bottom=top * 1e-6)   # six decades below the largest value
        a.set_ylabel(ylabel)
        a.grid(True, lw=0.3, alpha=0.6, which="both")
        a.legend(fontsize=8, ncol=2, loc="best")
        if ptitle:
            a.set_title(ptitle, fontsize=10)
        a.set_xlim(min(results[k].t[0] for k in labels), max(results[k].t[-1] for k in labels))
    ax[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or f"{quantity}: all cases")
    return _save(fig, path, dpi)


def plot_shaper_frequency(shaper, *, bands: dict, modes=(), free=(), vtol: float = 0.05,
                          title: str | None = None, omega_max: float | None = None):
    """The convolved shaper in the frequency domain: residual vibration ``V(omega)`` in %
    over absolute frequency (rad/s), with each design mode's band ``V <= vtol`` shaded and
    the plant's constrained (``modes``) and free-free (``free``) frequencies marked.

    ``bands``: ``{label: (lo, hi)}`` in rad/s; ``modes``, ``free``: ``[(label, omega, zeta)]``.
    ``V`` is evaluated at the damping of the first design mode.
    """
    import numpy as np
    from matplotlib.figure import Figure

    from .shaping import sensitivity

    zeta = float(shaper.modes[0][1]) if shaper.modes else 0.0
    marks = [w for _, w, _ in list(modes) + list(free)]
    marks += [w for _, w in (shaper.modes or [])]
    top = omega_max or 1.5 * max(marks + [1.0])
    w = np.linspace(top / 2000.0, top, 2000)
    V = 100.0 * np.asarray(sensitivity(shaper, w, zeta))
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(w, V, color="C0", lw=1.4, label=f"{shaper.label}  ({shaper.duration:.3g} s)")
    ax.axhline(100.0 * vtol, color="0.4", ls=":", lw=1, label=f"vtol = {100 * vtol:g} %")
    for i, (k, (lo, hi)) in enumerate(bands.items()):
        if lo == lo and hi == hi:
            ax.axvspan(lo, hi, color=f"C{(i % 8) + 1}", alpha=0.18, label=f"band V <= vtol: {k}")
    for lab, om, _ in modes:
        ax.axvline(om, color="k", lw=0.9, ls="--")
        ax.annotate(lab, (om, 95), rotation=90, fontsize=7, ha="right", va="top")
    for lab, om, _ in free:
        ax.axvline(om, color="C3", lw=0.9, ls="-.")
        ax.annotate(lab, (om, 60), rotation=90, fontsize=7, ha="right", va="top", color="C3")
    ax.set_xlim(0.0, top)
    ax.set_ylim(0.0, 105.0)
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("residual vibration V [%]")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title or "Shaper sensitivity over frequency", fontsize=9)
    return fig
