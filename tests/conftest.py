"""Test-session settings.

Hypothesis: under CI (``CI`` set, as ``.ci/run`` runs) every property test draws the same
examples on every run (``derandomize``) and keeps no example database, so a submission's result
cannot depend on a random search's luck; locally the search stays random and remembers what it
found, which is how new failures are found (and then pinned as explicit tests).
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
