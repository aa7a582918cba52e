"""Test-session settings.

Hypothesis: under CI (``CI`` set, as ``.ci/run`` runs) every property test draws the same
examples on every run (``derandomize``) and keeps no example database, so a submission's result
cannot depend on a random search's luck; locally the search stays random and remembers what it
found, which is how new failures are found (and then pinned as explicit tests).

Parallel runs (``pytest -n ...``, pytest-xdist; the suite runs with ``-n auto --dist loadfile``
by default, see ``pyproject.toml``): the workers are separate processes sharing Numba's on-disk
cache (``src/flexslew/**/__pycache__``). Numba writes each data file and each index file
atomically (a unique temporary file, then ``os.replace``), but adding an entry to a function's
index is read-modify-write (``IndexDataCacheFile.save``: load the index, pick the first free
data-file number, write the index, write the data). Two processes saving *different*
signatures of one function at the same moment can both pick ``.1.nbc``; the index then names
one signature's key and the data file may hold the other's code, which a later process would
load for the wrong signature. ``_lock_numba_index_writes`` holds an exclusive ``flock`` on one
lock file per cache directory around that read-modify-write in every test process, so the
save is atomic between workers. (Same-signature saves need no lock: both write the same key and
equivalent code. Loads need none: they read an index and a data file that are each replaced
whole; a data file not yet written is a cache miss and a compile.) Subprocesses that tests
start do not take the lock: what is left is a subprocess and a worker saving two signatures of
one function within the same few milliseconds (in this suite three functions get two
signatures: ``_kernels._py_output``, ``_kernels._py_update``, ``decimate._mark_extremes``).
"""

import contextlib
import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def _lock_numba_index_writes() -> None:
    import fcntl

    from numba.core import caching

    cls = getattr(caching, "IndexDataCacheFile", None)
    save = getattr(cls, "save", None)
    if save is None or getattr(save, "_flexslew_locked", False):
        # a Numba without this class or method (the bounds allow newer ones): nothing to wrap,
        # and a parallel run is then as safe as that Numba's own cache makes it
        return

    def locked_save(self, key, data):
        cache_path = getattr(self, "_cache_path", None)
        if not isinstance(cache_path, str):
            return save(self, key, data)
        path = os.path.join(cache_path, "flexslew-index.lock")
        with contextlib.ExitStack() as stack:
            try:
                fh = stack.enter_context(open(path, "a"))
                fcntl.flock(fh, fcntl.LOCK_EX)
            except OSError:
                # no lock file possible here (read-only cache directory): Numba's own save
                # then fails or succeeds exactly as without this wrapper
                pass
            return save(self, key, data)

    locked_save._flexslew_locked = True
    cls.save = locked_save


_lock_numba_index_writes()


#: The test files that take longest from a cold Numba cache (first-time compiles included),
#: longest first: measured on the 2-core CI machine's kind (sum of each file's test durations,
#: `pytest --durations=0` on a fresh cache, 2026-12-21). Files not named keep their order after
#: these. With `--dist loadfile` each worker takes the next file when it is done, so starting
#: with the long ones keeps the two workers busy until the end instead of one of them idling
#: while the other runs a long file last (longest-processing-time-first scheduling).
LONG_FIRST = (
    "test_explore_browser.py", "test_engine.py", "test_campaign.py", "test_active_scenario.py",
    "test_numba_controller.py", "test_campaign_cluster.py", "test_engine_block.py",
    "test_kernel_cache.py", "test_reproduce.py", "test_active.py", "test_sliding_modes.py",
    "test_three_axis_scenario.py", "test_python_controller.py", "test_engine_inputs.py",
    "test_fuzz_cli.py", "test_cli_report.py", "test_three_axis_nonlinear_panels.py",
    "test_explore.py", "test_fuzz_scenario.py", "test_campaign_faults.py", "test_analysis.py",
)


def pytest_collection_modifyitems(session, config, items):
    """Run the files of :data:`LONG_FIRST` first, in that order (a stable sort: the tests of a
    file keep their order, and so do the other files). The same order on every worker."""
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FIRST)))
