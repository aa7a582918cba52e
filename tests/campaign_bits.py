"""Campaign result tables as exact bits, for bit-for-bit comparisons between runs."""

import numpy as np


def as_bits(table) -> dict:
    """Every column as exact bits (floats viewed as integers: NaN == NaN, -0.0 != 0.0)."""
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if name in ("case", "error"):
            out[name] = col.to_pylist()
        else:
            a = np.asarray(col.to_numpy(zero_copy_only=False))
            out[name] = a.view(np.int64).tolist() if a.dtype == np.float64 else a.tolist()
    return out
