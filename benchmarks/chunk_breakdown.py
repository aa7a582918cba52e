"""CPU time per sample of each part of one campaign chunk (``run_chunk``, one thread).

Like ``bench_campaign.py``'s ``chunk_breakdown_cpu_s``, with the batch metrics pass of issue 13
(``_kernels.metrics_batch``) among the wrapped functions: each part is timed by wrapping the
function that does it (``time.thread_time``, BLAS on one thread); best of 7 chunks of 32 fresh
samples of ``vsofc-sc-is`` (new true plants: the ZOH cache never hits, as in a campaign).

Run: ``PYTHONPATH=TREE/src python benchmarks/chunk_breakdown.py`` (one JSON line, ms per sample).
"""

import json
import os
import time

import numpy as np

from flexslew import _kernels, engine
from flexslew.campaign import Campaign, load_cases, runner
from flexslew.campaign.runner import single_threaded_blas
from flexslew.disturbance import Disturbance
from flexslew.uncertainty import Uncertainty

C = 32
cases, table = load_cases(["vsofc-sc-is"])
camp = Campaign.from_table(cases, table, samples=8 * C, chunk_size=C, seed=1)
values, seeds = camp.validate()
names = camp.dispersion.names
acc = {}


def timed(label, fn):
    def wrapper(*a, **k):
        c = time.thread_time()
        try:
            return fn(*a, **k)
        finally:
            acc[label] = acc.get(label, 0.0) + time.thread_time() - c
    return wrapper


targets = [(runner, "apply_values", "apply_values"), (Uncertainty, "true_plant", "true_plant"),
           (engine, "cached_modal_zoh", "zoh"), (Disturbance, "sequence", "disturbance_draws"),
           (_kernels, "closed_loop", "compiled_loop"), (_kernels, "metrics_batch", "metrics"),
           (_kernels, "metrics_kernel", "metrics"),
           (engine, "_sample_rows", "metrics_sample_rows")]
for obj, name, label in targets:
    if hasattr(obj, name):
        setattr(obj, name, timed(label, getattr(obj, name)))
best = None
with single_threaded_blas():
    runner.run_chunk(cases, names, values[:C], seeds[:C], np.arange(C), [])   # warm-up
    for r in range(1, 8):
        acc.clear()
        sl = slice(r * C, (r + 1) * C)
        c = time.thread_time()
        runner.run_chunk(cases, names, values[sl], seeds[sl], np.arange(sl.start, sl.stop), [])
        acc["total"] = time.thread_time() - c
        if best is None or acc["total"] < best["total"]:
            best = dict(acc)
best["rest"] = best["total"] - sum(v for k, v in best.items() if k != "total")
print(json.dumps({"load_average": round(os.getloadavg()[0], 2),
                  **{k: round(v / C * 1e3, 3) for k, v in best.items()}}))
