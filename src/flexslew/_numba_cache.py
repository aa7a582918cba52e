"""Numba's on-disk cache, safe for processes that compile different signatures at once.

Numba writes each cache data file and each index file atomically (a unique temporary file,
then ``os.replace``), but adding an entry to a function's index is read-modify-write
(``numba.core.caching.IndexDataCacheFile.save``: load the index, pick the first free
data-file number, write the index, write the data). Two processes saving *different*
signatures of one function at the same moment can both pick ``.1.nbc``: the index then names
one signature's key while the data file may hold the other's code, which a later process
would load for the wrong signature (wrong results or a crash). Campaign workers on a Dask
cluster, or the test suite's parallel workers, compile at the same time on a fresh install.

:func:`lock_index_writes` wraps that ``save`` in an exclusive ``flock`` on one lock file per
cache directory (``flexslew-index.lock``), so that an index update is atomic between every
process that imports flexslew's compiled code. Same-signature saves need no lock (both write
the same key and equivalent code); loads need none (each file they read is replaced whole; a
data file not written yet is a cache miss and a compile). Where there is no ``fcntl`` (not
POSIX), no such method (another Numba) or no lock file can be made (a read-only cache
directory), Numba saves exactly as it would without the wrapper.

The files with cached compiled code call it at import (``_kernels``, ``_draws``, the
three-axis kernels, the explorer's decimation); it holds no compiled code itself, so it adds
no inlined callee to their cache keys (docs/develop.md, "Numba cache").
"""

import contextlib
import os

#: the lock file's name in each cache directory
LOCK_NAME = "flexslew-index.lock"


def lock_index_writes() -> bool:
    """Wrap Numba's index save in the per-directory lock (once per process); returns whether
    the wrapper is in place."""
    try:
        import fcntl
    except ImportError:
        return False
    from numba.core import caching

    cls = getattr(caching, "IndexDataCacheFile", None)
    save = getattr(cls, "save", None)
    if save is None:
        return False
    if getattr(save, "_flexslew_locked", False):
        return True

    def locked_save(self, *args, **kwargs):
        cache_path = getattr(self, "_cache_path", None)
        if not isinstance(cache_path, str):
            return save(self, *args, **kwargs)
        with contextlib.ExitStack() as stack:
            try:
                fh = stack.enter_context(open(os.path.join(cache_path, LOCK_NAME), "a"))
                fcntl.flock(fh, fcntl.LOCK_EX)
            except OSError:
                pass        # no lock possible here: Numba's own save, as without the wrapper
            return save(self, *args, **kwargs)

    locked_save._flexslew_locked = True
    locked_save.__wrapped__ = save
    cls.save = locked_save
    return True
