"""Figures of a three-axis run (Matplotlib, Agg; no pyplot), written through ``OutputDir``.

``plot3(result)``: six panels sharing the time axis: the attitude error about the three body
axes (the rotation vector of ``q_target^-1 (x) q``, deg) and the body rates (deg/s); the
eigen-axis pointing error and the vibration energy ``eta'^T eta' + eta^T Omega^2 eta`` (log
scales); the wheel speeds relative to the body (rpm) and the wheel momenta (N m s).
``plot3_overlay(results)`` compares several runs on pointing error and energy (log).
"""

from __future__ import annotations

import math

import numpy as np

from ..plotting import _envelope, _figure
from .quaternion import qconj, qmul, rotation_vector

__all__ = ["plot3", "plot3_overlay"]

_DEG = 180.0 / math.pi
_RPM = 60.0 / (2.0 * math.pi)
_AX = ("x", "y", "z")


def _line(ax, t, y, *args, **kw):
    return ax.plot(*_envelope(t, y), *args, **kw)


def _positive(y, floor=1e-16):
    return np.maximum(np.asarray(y, float), floor)


def plot3(result, *, title: str | None = None):
    """The six-panel figure of one :class:`~flexslew.three_axis.Result3`; returns the Figure."""
    fig, ax = _figure(3, 2, figsize=(11.0, 8.5), hspace=0.18)
    t = result.t
    err = rotation_vector(qmul(qconj(result.slew.final), result.q)) if result.slew is not None \
        else rotation_vector(qmul(qconj(result.q[0]), result.q))
    for i in range(3):
        _line(ax[0, 0], t, err[:, i] * _DEG, lw=0.9, label=_AX[i])
        _line(ax[0, 1], t, result.omega[:, i] * _DEG, lw=0.9, label=_AX[i])
    ax[0, 0].set_ylabel("attitude error, deg")
    ax[0, 1].set_ylabel("body rate, deg/s")
    pe = result.pointing_error() if result.slew is not None else np.linalg.norm(err, axis=1)
    _line(ax[1, 0], t, _positive(pe), "k", lw=0.9)
    ax[1, 0].set_yscale("log")
    ax[1, 0].set_ylabel("pointing error, rad")
    E = result.vibration_energy()
    _line(ax[1, 1], t, _positive(E, 1e-300), "C3", lw=0.9)
    ax[1, 1].set_yscale("log")
    if np.max(E) > 0:
        ax[1, 1].set_ylim(bottom=float(np.max(E)) * 1e-6)    # six decades below the peak
    ax[1, 1].set_ylabel("modal energy")
    nw = result.wheel_momentum.shape[1]
    for i in range(nw):
        _line(ax[2, 0], t, result.wheel_speed[:, i] * _RPM, lw=0.9, label=f"wheel {i + 1}")
        _line(ax[2, 1], t, result.wheel_momentum[:, i], lw=0.9, label=f"wheel {i + 1}")
    if nw:
        lim = result.actuator.momentum_limit
        if np.all(np.isfinite(lim)):
            for s in (1, -1):
                ax[2, 1].axhline(s * float(lim.max()), color="0.5", ls=":", lw=0.8)
    else:
        for a in ax[2]:
            a.text(0.5, 0.5, "no wheels (direct body torque)", ha="center", va="center",
                   transform=a.transAxes)
    ax[2, 0].set_ylabel("wheel speed, rpm")
    ax[2, 1].set_ylabel("wheel momentum, N m s")
    for a in ax[0]:
        a.legend(loc="upper right", fontsize=8)
    if nw:
        ax[2, 0].legend(loc="upper right", fontsize=8, ncol=2)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    for a in ax[2]:
        a.set_xlabel("time, s")
    fig.suptitle(title or "three-axis slew")
    return fig


def plot3_overlay(results: dict, *, title: str | None = None):
    """Pointing error and modal energy (log) of several runs ``{label: Result3}``."""
    fig, ax = _figure(2, 1, figsize=(9.0, 6.5), hspace=0.12)
    for label, r in results.items():
        _line(ax[0, 0], r.t, _positive(r.pointing_error()), lw=0.9, label=label)
        _line(ax[1, 0], r.t, _positive(r.vibration_energy(), 1e-300), lw=0.9, label=label)
    peak = max(float(np.max(r.vibration_energy())) for r in results.values())
    if peak > 0:
        ax[1, 0].set_ylim(bottom=peak * 1e-6)
    ax[0, 0].set_yscale("log")
    ax[0, 0].set_ylabel("pointing error, rad")
    ax[1, 0].set_yscale("log")
    ax[1, 0].set_ylabel("modal energy")
    ax[1, 0].set_xlabel("time, s")
    ax[0, 0].legend(fontsize=8)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    fig.suptitle(title or "three-axis slews compared")
    return fig
