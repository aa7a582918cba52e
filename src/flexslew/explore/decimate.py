"""Decimation for drawing: min/max per pixel column, so that no peak is lost.

A 60 s run at 1 kHz has 60 001 samples per series; a plot 600 pixels wide shows 600 columns.
Drawing every sample costs transfer and render time for nothing, and plain striding
(``y[::100]``) drops peaks: a torque spike or a vibration burst between two kept samples
vanishes. :func:`minmax_decimate` keeps, in each pixel column, the first sample, the last, the
smallest and the largest (in time order), so the drawn line covers exactly the vertical extent
of the data in every column and joins the columns where the data joins them (the "M4"
aggregation of Jugel et al., VLDB 2014; the idea, not their code).
"""

from __future__ import annotations

import numpy as np

__all__ = ["minmax_decimate", "minmax_indices", "column_of"]


def column_of(x: np.ndarray, n_columns: int, lo: float, hi: float) -> np.ndarray:
    """The pixel column (0..n_columns-1) of each abscissa in ``[lo, hi]``."""
    span = hi - lo
    if not span > 0:
        return np.zeros(x.shape, dtype=np.int64)
    c = np.floor((x - lo) * (n_columns / span)).astype(np.int64)
    return np.clip(c, 0, n_columns - 1)


def minmax_indices(x, ys, n_columns: int, *, x_range=None) -> np.ndarray:
    """Indices of the samples to draw for several series sharing the abscissae ``x``.

    Per pixel column: its first and last sample and, for every series in ``ys``, the sample of
    its minimum and of its maximum (NaNs ignored); the union over the series, in time order.
    Each series drawn through these indices has, in every column, exactly its min and max.

    Parameters
    ----------
    x : array_like, shape (n,)
        Abscissae, non-decreasing (time).
    ys : array_like, shape (n,) or (n, k)
        One series or ``k`` series as columns.
    n_columns : int
        Pixel columns across ``x_range``.
    x_range : (lo, hi), optional
        The visible window; samples outside it are dropped, except the nearest one on each side
        (so that the line runs to the plot's edge). Default: the data's extent.

    Returns
    -------
    ndarray of int64
        Sorted, distinct indices into ``x``: every sample in the window when there are at most
        ``4 * n_columns`` of them.
    """
    x = np.asarray(x, dtype=float)
    Y = np.asarray(ys, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    if x.ndim != 1 or Y.ndim != 2 or Y.shape[0] != x.shape[0]:
        raise ValueError(f"minmax_indices: x must be 1-D and ys (n,) or (n, k) with the same n, "
                         f"got {x.shape} and {np.shape(ys)}")
    n_columns = int(n_columns)
    if n_columns < 1:
        raise ValueError(f"minmax_indices: n_columns = {n_columns}: must be >= 1")
    if x.size == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = (float(x[0]), float(x[-1])) if x_range is None else map(float, x_range)
    i0 = int(np.searchsorted(x, lo, side="left"))
    i1 = int(np.searchsorted(x, hi, side="right"))
    before = [i0 - 1] if i0 > 0 else []          # the neighbours just outside the window
    after = [i1] if i1 < x.size else []
    m = i1 - i0
    if m <= 4 * n_columns:
        return np.r_[before, np.arange(i0, i1), after].astype(np.int64)
    col = column_of(x[i0:i1], n_columns, lo, hi)
    # columns are contiguous runs (x sorted)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    ends = np.r_[starts[1:], m] - 1
    runs = ends - starts + 1
    width = int(runs.max())
    row = np.repeat(np.arange(starts.size), runs)
    pos = np.arange(m) - starts[row]
    # a (columns, width, k) table of the samples padded with NaN; arg-min/max per column
    table = np.full((starts.size, width, Y.shape[1]), np.nan)
    table[row, pos] = Y[i0:i1]
    nan = np.isnan(table)
    amin = np.argmin(np.where(nan, np.inf, table), axis=1)    # (columns, k)
    amax = np.argmax(np.where(nan, -np.inf, table), axis=1)
    keep = np.concatenate([starts, ends, (starts[:, None] + amin).ravel(),
                           (starts[:, None] + amax).ravel()])
    idx = np.unique(keep) + i0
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
