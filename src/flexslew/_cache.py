"""Small bounded caches for what does not change between runs with the same inputs.

The engine re-uses, between calls with equal plant, reference, shaper and ``dt``, the exact ZOH
of the plant (``discretise.cached_modal_zoh``), the on-grid shaper (``Shaper.on_grid``) and the
reference trajectory with its shaped command (``engine``). Keys are the *values* of the immutable
inputs (their exact bytes), never object ids, and only objects of the library's own classes are
cached (a subclass may compute differently). A cached value is never handed to a caller in a
form it can change: read-only arrays, immutable objects, or copies.

:func:`disabled` turns every cache off (for tests comparing cached and uncached runs).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import fields

import numpy as np

__all__ = ["LRU", "disabled", "clear", "plant_key", "plant_data_key", "shaper_key", "reference_key"]

_ENABLED = True
_ALL: list = []


class LRU:
    """A thread-safe least-recently-used map of at most ``maxsize`` entries."""

    def __init__(self, maxsize: int, name: str):
        self.maxsize, self.name = int(maxsize), name
        self._d: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0
        _ALL.append(self)

    def get(self, key, make):
        """The value under ``key``; on a miss ``make()``, stored (``key`` None: never cached)."""
        if key is None or not _ENABLED:
            return make()
        with self._lock:
            if key in self._d:
                self._d.move_to_end(key)
                self.hits += 1
                return self._d[key]
            self.misses += 1
        value = make()            # outside the lock: a slow miss does not block other threads
        with self._lock:
            self._d[key] = value
            self._d.move_to_end(key)
            while len(self._d) > self.maxsize:
                self._d.popitem(last=False)
        return value

    def __len__(self):
        return len(self._d)

    def clear(self):
        with self._lock:
            self._d.clear()
            self.hits = self.misses = 0


def clear() -> None:
    """Empty every cache."""
    for c in _ALL:
        c.clear()


@contextmanager
def disabled():
    """Run the block with every cache bypassed (nothing read, nothing stored)."""
    global _ENABLED
    old, _ENABLED = _ENABLED, False
    try:
        yield
    finally:
        _ENABLED = old


def _f(x: float) -> bytes:
    return np.float64(x).tobytes()


def frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (in place) and returned."""
    a.setflags(write=False)
    return a


def plant_key(plant):
    """The exact values a ``FlexibleSpacecraft`` computes with, or None (not cacheable)."""
    from .model import FlexibleSpacecraft

    if type(plant) is not FlexibleSpacecraft:
        return None
    return plant_data_key(plant._J, plant._delta, plant._Mqq, plant._Cqq, plant._Kqq)


def plant_data_key(J, delta, Mqq, Cqq, Kqq):
    """:func:`plant_key` of the plant holding these values (a batch's true plants, built as
    data: ``FlexibleSpacecraft.perturbed_stack``)."""
    return ("plant", _f(J), delta.shape, delta.tobytes(), Mqq.tobytes(), Cqq.tobytes(),
            Kqq.tobytes())


def shaper_key(shaper):
    """The exact values of a ``Shaper`` (times, amplitudes, modes, label), or None."""
    from .shaping import Shaper

    if type(shaper) is not Shaper:
        return None
    modes = np.asarray(shaper.modes, dtype=float)
    return ("shaper", shaper.times.tobytes(), shaper.amplitudes.tobytes(), modes.shape,
            modes.tobytes(), shaper.label)


def reference_key(reference):
    """The exact field values of a ``ReferenceModel``, or None."""
    from .reference import ReferenceModel

    if type(reference) is not ReferenceModel:
        return None
    out = ["reference"]
    for f in fields(reference):
        v = getattr(reference, f.name)
        out.append((f.name, type(v).__name__, _f(v) if isinstance(v, float) else v))
    return tuple(out)
