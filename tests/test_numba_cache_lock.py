"""Numba's cache index is updated under a lock by every process that imports flexslew's
compiled code (``flexslew._numba_cache``): two processes saving different signatures of one
function at once cannot both take the same data file.

Truths: the wrapper is in place after importing each compiled-code module in a fresh process
(and only then); a process that compiles a cached function blocks in the kernel's lock table
(``/proc/locks``) while another holds the directory's lock, writes no index meanwhile, and
writes it, with a working function, once the lock is released.
"""

import fcntl
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexslew import _numba_cache

#: the files with cached compiled code (``cache=True``; the list is checked whole below)
MODULES = ("flexslew._kernels", "flexslew._draws", "flexslew.three_axis._kernels3",
           "flexslew.explore.decimate")

PROBE = r"""
import sys
import numba.core.caching as c
before = getattr(c.IndexDataCacheFile.save, "_flexslew_locked", False)
import importlib
importlib.import_module(sys.argv[1])
print(before, getattr(c.IndexDataCacheFile.save, "_flexslew_locked", False))
"""


@pytest.mark.parametrize("module", MODULES)
def test_each_compiled_module_installs_the_lock(module):
    out = subprocess.run([sys.executable, "-c", PROBE, module], capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out == ["False", "True"], out


def test_every_file_of_cached_code_is_listed():
    src = Path(_numba_cache.__file__).parent
    cached = {".".join(("flexslew",) + p.relative_to(src).with_suffix("").parts)
              for p in src.rglob("*.py") if "cache=True" in p.read_text()}
    assert cached == set(MODULES)


def test_installing_twice_wraps_once():
    from numba.core import caching

    assert _numba_cache.lock_index_writes()
    first = caching.IndexDataCacheFile.save
    assert _numba_cache.lock_index_writes()
    assert caching.IndexDataCacheFile.save is first
    assert not getattr(first.__wrapped__, "_flexslew_locked", False)


CHILD = r"""
import sys
sys.path.insert(0, sys.argv[1])
from flexslew._numba_cache import lock_index_writes
assert lock_index_writes()
import lockprobe
print(lockprobe.f(41))
"""


def _waiters(inode: int) -> int:
    n = 0
    for line in Path("/proc/locks").read_text().splitlines():
        f = line.split()
        if "->" in f and f[f.index("->") + 1] == "FLOCK":
            dev = f[f.index("->") + 5]
            if dev.rsplit(":", 1)[-1] == str(inode):
                n += 1
    return n


@pytest.mark.skipif(not Path("/proc/locks").exists(), reason="needs Linux's /proc/locks")
def test_an_index_save_waits_for_the_directory_lock(tmp_path):
    (tmp_path / "lockprobe.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    with open(cache / _numba_cache.LOCK_NAME, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        inode = os.fstat(fh.fileno()).st_ino
        p = subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path)], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 300
            while _waiters(inode) == 0:
                assert p.poll() is None, ("the child finished without waiting for the lock",
                                          p.communicate())
                assert time.monotonic() < deadline, "the child never reached the index save"
                time.sleep(0.05)
            # blocked on the lock: no index written while it is held
            assert not list(cache.glob("lockprobe.f-*.nbi"))
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
        out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert out.split() == ["42"]
    assert len(list(cache.glob("lockprobe.f-*.nbi"))) == 1
    assert len(list(cache.glob("lockprobe.f-*.nbc"))) == 1
