"""CPU time per sample of each part of one campaign chunk (``run_chunk``, one thread).

``bench_campaign.py``'s ``chunk_breakdown_cpu_s`` alone (the same function), without the rest of
that benchmark: each part is timed by wrapping the function that does it (``time.thread_time``,
BLAS on one thread), including the batch metrics pass of issue 13 (``_kernels.metrics_batch``);
best of 7 chunks of 32 fresh samples of ``vsofc-sc-is`` (new true plants: the ZOH cache never
hits, as in a campaign), after one warm-up chunk.

Run: ``PYTHONPATH=TREE/src python benchmarks/chunk_breakdown.py`` (one JSON line, ms per sample).
"""

import json
import os

import numpy as np

from bench_campaign import _chunk_breakdown
from flexslew.campaign import Campaign, load_cases, runner
from flexslew.campaign.runner import single_threaded_blas

C = 32
cases, table = load_cases(["vsofc-sc-is"])
camp = Campaign.from_table(cases, table, samples=9 * C, chunk_size=C, seed=1)
values, seeds = camp.validate()
names = camp.dispersion.names
with single_threaded_blas():
    runner.run_chunk(cases, names, values[:C], seeds[:C], np.arange(C), [])   # warm-up
    best = _chunk_breakdown(cases, names, values, seeds, C, repeat=7)
print(json.dumps({"load_average": round(os.getloadavg()[0], 2),
                  **{k: round(v * 1e3, 3) for k, v in best.items()}}))
