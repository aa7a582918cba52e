"""Gaussian draws of a seeded NumPy generator in compiled code (the disturbance of Eq. 48).

``gaussian_fill(rng, out, scale)`` writes ``rng.standard_normal(out.size) * scale`` into
``out``: Numba's ``Generator.standard_normal`` is NumPy's own algorithm (the ziggurat on the
generator's bit stream, which it advances in place), so the values and the generator's state
afterwards are NumPy's bit for bit (``tests/test_batch_setup.py``); measured about 2x faster than
``Generator.standard_normal(out=...)`` here, and it runs without the GIL. The product by
``scale`` is the one IEEE multiplication NumPy's ``out *= scale`` does.

``gaussian_columns`` writes a batch's streams straight into the loop's time-major array, 8
samples per compiled call (a single column: ``gaussian_fill``).

Imports no flexslew module but the cache-index lock, which holds no compiled code (the Numba
cache is keyed on this file, docs/develop.md).
"""

import numpy as np
from numba import njit

from flexslew._numba_cache import lock_index_writes

lock_index_writes()     # this file's cache index updates atomic between processes


@njit(cache=True, nogil=True)
def _fill(rng, out, scale):
    for i in range(out.shape[0]):
        out[i] = rng.standard_normal() * scale


def gaussian_fill(rng: np.random.Generator, out: np.ndarray, scale: float) -> np.ndarray:
    """``out[:] = rng.standard_normal(out.size) * scale``, advancing ``rng`` as NumPy does.

    Only for a generator on NumPy's default bit generator (``PCG64``, what ``default_rng``
    gives) and a contiguous 1-d float64 ``out``; anything else takes NumPy's own call (the
    same values)."""
    if (type(rng.bit_generator) is np.random.PCG64 and isinstance(out, np.ndarray)
            and out.ndim == 1 and out.dtype == np.float64 and out.flags.c_contiguous
            and out.flags.writeable):
        _fill(rng, out, float(scale))
        return out
    rng.standard_normal(out=out)
    with np.errstate(over="ignore"):
        out *= scale
    return out


#: Samples whose draws one compiled call writes together: 8 float64 of a row are one 64-byte
#: cache line of the time-major array, written whole.
GROUP = 8


@njit(cache=True, nogil=True)
def _fill8(g0, g1, g2, g3, g4, g5, g6, g7, scale, out, j0, count):
    for i in range(out.shape[0]):
        out[i, j0] = g0.standard_normal() * scale[0]
        if count > 1:
            out[i, j0 + 1] = g1.standard_normal() * scale[1]
        if count > 2:
            out[i, j0 + 2] = g2.standard_normal() * scale[2]
        if count > 3:
            out[i, j0 + 3] = g3.standard_normal() * scale[3]
        if count > 4:
            out[i, j0 + 4] = g4.standard_normal() * scale[4]
        if count > 5:
            out[i, j0 + 5] = g5.standard_normal() * scale[5]
        if count > 6:
            out[i, j0 + 6] = g6.standard_normal() * scale[6]
        if count > 7:
            out[i, j0 + 7] = g7.standard_normal() * scale[7]


def gaussian_columns(rngs, scales, out: np.ndarray, cols) -> None:
    """``out[:, j] = rngs[j].standard_normal(len(out)) * scales[j]`` for each ``j`` of
    ``cols``: the draws of a batch straight into its time-major ``(steps, B)`` array (no
    sample-major copy to transpose), each generator advanced as NumPy would. ``out`` a
    C-ordered float64 array; generators not on PCG64 take NumPy's call."""
    fast = []
    for j in cols:
        if type(rngs[j].bit_generator) is np.random.PCG64:
            fast.append(j)
        else:
            out[:, j] = gaussian_fill(rngs[j], np.empty(out.shape[0]), scales[j])
    for k in range(0, len(fast), GROUP):
        grp = fast[k:k + GROUP]
        if len(grp) == 1 or grp != list(range(grp[0], grp[0] + len(grp))):
            # one column (a single run: _fill8 is compiled for batches only), or not adjacent
            for j in grp:
                col = out[:, j]
                if col.flags.c_contiguous:          # B = 1: the column is the array
                    gaussian_fill(rngs[j], col, scales[j])
                else:
                    col[:] = gaussian_fill(rngs[j], np.empty(out.shape[0]), scales[j])
            continue
        g = [rngs[j] for j in grp]
        g += [g[0]] * (GROUP - len(g))       # unused (count): any generator of the type
        sc = np.zeros(GROUP)
        sc[:len(grp)] = [float(scales[j]) for j in grp]
        _fill8(*g, sc, out, grp[0], len(grp))
