"""Gaussian draws of a seeded NumPy generator in compiled code (the disturbance of Eq. 48).

``gaussian_fill(rng, out, scale)`` writes ``rng.standard_normal(out.size) * scale`` into
``out``: Numba's ``Generator.standard_normal`` is NumPy's own algorithm (the ziggurat on the
generator's bit stream, which it advances in place), so the values and the generator's state
afterwards are NumPy's bit for bit (``tests/test_batch_setup.py``); measured about 2x faster than
``Generator.standard_normal(out=...)`` here, and it runs without the GIL. The product by
``scale`` is the one IEEE multiplication NumPy's ``out *= scale`` does.

Imports no flexslew module (the Numba cache is keyed on this file, docs/develop.md).
"""

import numpy as np
from numba import njit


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
