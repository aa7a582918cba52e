"""Decimation for drawing: min/max per pixel column, so that no peak is lost.

A 60 s run at 1 kHz has 60 001 samples per series; a plot 600 pixels wide shows 600 columns.
Drawing every sample costs transfer and render time for nothing, and plain striding
(``y[::100]``) drops peaks: a torque spike or a vibration burst between two kept samples
vanishes. :func:`minmax_decimate` keeps, in each pixel column, the first sample, the last, the
smallest and the largest (in time order), so the drawn line covers exactly the vertical extent
of the data in every column and joins the columns where the data joins them (the "M4"
aggregation of Jugel et al., VLDB 2014; the idea, not their code). The per-column scan is a
small compiled loop (Numba, ``nogil``: the web server's event loop runs meanwhile): one pass
over each series, 0.1-0.2 ms for 60 001 samples, where the NumPy forms took 1-4 ms.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexslew._numba_cache import lock_index_writes

lock_index_writes()     # this file's cache index updates atomic between processes

__all__ = ["minmax_decimate", "minmax_indices", "column_of", "column_runs"]


@njit(cache=True, nogil=True)
def _mark_extremes(y, starts, keep):
    """Mark in ``keep`` the first and last sample of each column (the runs of ``y`` that begin
    at ``starts``) and the first sample of its minimum and of its maximum (NaNs skipped; a
    column of NaNs only marks its first and last sample). One pass, no temporaries."""
    m = y.shape[0]
    c = starts.shape[0]
    for j in range(c):
        a = starts[j]
        b = starts[j + 1] if j + 1 < c else m
        keep[a] = True
        keep[b - 1] = True
        imin = -1
        imax = -1
        vmin = 0.0
        vmax = 0.0
        for i in range(a, b):
            v = y[i]
            if v == v:                         # not NaN
                if imin < 0 or v < vmin:
                    vmin = v
                    imin = i
                if imax < 0 or v > vmax:
                    vmax = v
                    imax = i
        if imin >= 0:
            keep[imin] = True
            keep[imax] = True


def column_of(x: np.ndarray, n_columns: int, lo: float, hi: float) -> np.ndarray:
    """The pixel column (0..n_columns-1) of each abscissa in ``[lo, hi]``."""
    span = hi - lo
    if not span > 0:
        return np.zeros(x.shape, dtype=np.int64)
    c = np.floor((x - lo) * (n_columns / span)).astype(np.int64)
    return np.clip(c, 0, n_columns - 1)


def column_runs(x, n_columns: int, *, x_range=None):
    """The pixel columns of the abscissae ``x`` over ``x_range``: what
    :func:`minmax_indices` needs that does not depend on the series (compute it once for
    several tables on the same ``x``).

    Returns ``(i0, i1, starts)``: the samples ``x[i0:i1]`` lie in the window, and ``starts``
    (relative to ``i0``) are the first sample of each non-empty column, or ``None`` when the
    window holds at most ``4 * n_columns`` samples (then all of them are drawn).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"minmax_indices: x must be 1-D, got shape {x.shape}")
    n_columns = int(n_columns)
    if n_columns < 1:
        raise ValueError(f"minmax_indices: n_columns = {n_columns}: must be >= 1")
    if x.size == 0:
        return 0, 0, None
    lo, hi = (float(x[0]), float(x[-1])) if x_range is None else map(float, x_range)
    i0 = int(np.searchsorted(x, lo, side="left"))
    i1 = int(np.searchsorted(x, hi, side="right"))
    if i1 - i0 <= 4 * n_columns:
        return i0, i1, None
    col = column_of(x[i0:i1], n_columns, lo, hi)
    # columns are contiguous runs (x sorted)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    return i0, i1, starts


def minmax_indices(x, ys, n_columns: int, *, x_range=None, runs=None) -> np.ndarray:
    """Indices of the samples to draw for several series sharing the abscissae ``x``.

    Per pixel column: its first and last sample and, for every series in ``ys``, the sample of
    its minimum and of its maximum (the first one, when it occurs more than once; NaNs
    ignored); the union over the series, in time order. Each series drawn through these
    indices has, in every column, exactly its min and max.

    Parameters
    ----------
    x : array_like, shape (n,)
        Abscissae, non-decreasing (time).
    ys : array_like, shape (n,) or (n, k), or a list of arrays of shape (n,)
        One series, or ``k`` series as columns or as a list (not copied).
    n_columns : int
        Pixel columns across ``x_range``.
    x_range : (lo, hi), optional
        The visible window; samples outside it are dropped, except the nearest one on each side
        (so that the line runs to the plot's edge). Default: the data's extent.
    runs : optional
        ``column_runs(x, n_columns, x_range=x_range)``, when already computed.

    Returns
    -------
    ndarray of int64
        Sorted, distinct indices into ``x``: every sample in the window when there are at most
        ``4 * n_columns`` of them.
    """
    x = np.asarray(x, dtype=float)
    if isinstance(ys, (list, tuple)):
        series = [np.asarray(y, dtype=float) for y in ys]
    else:
        Y = np.asarray(ys, dtype=float)
        series = [Y] if Y.ndim == 1 else [Y[:, k] for k in range(Y.shape[1])] if Y.ndim == 2 \
            else [Y]
    if x.ndim != 1 or not series or any(y.shape != x.shape for y in series):
        got = [y.shape for y in series] if isinstance(ys, (list, tuple)) else np.shape(ys)
        raise ValueError(f"minmax_indices: x must be 1-D and ys (n,) or (n, k) or a list of (n,) "
                         f"arrays with the same n, got {x.shape} and {got}")
    i0, i1, starts = column_runs(x, n_columns, x_range=x_range) if runs is None else runs
    if x.size == 0:
        return np.zeros(0, dtype=np.int64)
    before = [i0 - 1] if i0 > 0 else []          # the neighbours just outside the window
    after = [i1] if i1 < x.size else []
    if starts is None:
        return np.r_[before, np.arange(i0, i1), after].astype(np.int64)
    m = i1 - i0
    keep = np.zeros(m, dtype=bool)
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    for y in series:
        _mark_extremes(y[i0:i1], starts, keep)
    idx = np.flatnonzero(keep) + i0
    return np.r_[before, idx, after].astype(np.int64)


def minmax_decimate(x, y, n_columns: int, *, x_range=None):
    """One series decimated for drawing: ``(x[idx], y[idx])`` with ``idx`` from
    :func:`minmax_indices` (at most ``4 * n_columns`` points, plus the two window neighbours).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"minmax_decimate: x and y must have the same shape, got {x.shape} and "
                         f"{y.shape}")
    idx = minmax_indices(x, y, n_columns, x_range=x_range)
    return x[idx], y[idx]
