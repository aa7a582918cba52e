"""Test-session settings.

Hypothesis: under CI (``CI`` set, as ``.ci/run`` runs) every property test draws the same
examples on every run (``derandomize``) and keeps no example database, so a submission's result
cannot depend on a random search's luck; locally the search stays random and remembers what it
found, which is how new failures are found (and then pinned as explicit tests).

Parallel runs (``pytest -n ...``, pytest-xdist; the suite runs with ``-n auto --dist loadfile``
by default, see ``pyproject.toml``): the workers are separate processes sharing Numba's
on-disk cache (``src/flexslew/**/__pycache__``). Every process that imports flexslew's
compiled code updates the cache's indexes under a per-directory lock
(``flexslew._numba_cache``: why, and what it covers, is in its docstring), and so do these
workers, from the start (installed here, before any test compiles), and the subprocesses the
tests start.
"""

import os

from hypothesis import settings

from flexslew._numba_cache import lock_index_writes

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

lock_index_writes()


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
