"""Campaign benchmark: 1000 samples of VSOFC + compensator + shaper (60 s at 1 kHz each).

Reports, in one run (ratios are what to compare across machines):

- the per-sample cost of one ``simulate`` call, and of the batch engine (one chunk of
  ``--chunk-size`` samples in one ``simulate_batch`` call, one thread): their ratio;
- where a chunk's time goes: per-sample ZOH set-up (``modal_zoh``), disturbance draws, the
  compiled loop, metrics;
- the time spent drawing the campaign's random numbers (dispersion draws and checks) and the
  disturbance sequences (inside the engine);
- samples per second on the embedded default (threads) with 1 and 2 workers, and on a Dask
  LocalCluster with 1 and 2 workers (scaling);
- the wall time of ``flexslew campaign vsofc-sc-is --samples N`` from the command's start,
  with the CPU time of the process (user + system) and the CPU time of each phase
  (``cpu_timings_s``: all threads of the process, from ``CampaignRun.cpu_timings``).

Every per-sample cost is given twice: wall time (``..._s``, best of the repeats) and CPU time
of the measuring thread (``..._cpu_s``, ``time.thread_time``, BLAS limited to one thread).
On a machine shared with other jobs the wall times are inflated by whatever else runs; the
CPU times are what this code costs, and the ratios within one run are what to compare.

``chunk_breakdown_cpu_s`` (one chunk of ``--chunk-size`` samples through ``run_chunk``, one
thread, CPU time per sample) times each part of the chunk by wrapping the function that does
it: the dispersed values applied to the run (``apply_values``), the true plant
(``Uncertainty.true_plant``), its exact ZOH (``cached_modal_zoh``), the disturbance draws
(``Disturbance.sequence``), the compiled loop (``_kernels.closed_loop``), the metrics
(``_kernels.metrics_kernel``, once per sample), the sample-major copy of the series the
metrics read (``engine._sample_rows``, where it exists) and the rest.

``cli_2core_estimate_s`` is a model, not a measurement: the command's CPU time outside its
run phase (start-up, draws, report: one thread) plus its run phase's CPU time over 2 cores
(``--workers`` default), i.e. what the command would take on the 2 cores alone.

Run: ``python benchmarks/bench_campaign.py [--samples 1000] [--skip-dask] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def _best2(fn, repeat):
    """(best wall time, best CPU time of this thread) over ``repeat`` calls."""
    ws, cs = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.thread_time()
        fn()
        cs.append(time.thread_time() - c)
        ws.append(time.perf_counter() - t)
    return min(ws), min(cs)


def _chunk_breakdown(cases, names, values, seeds, C, repeat=3) -> dict:
    """CPU time per sample of each part of ``run_chunk`` (one thread), best of ``repeat``.

    Each repeat runs other samples (chunks 1, 2, ... of the draws), so that every true plant
    is new, as in a campaign (the ZOH cache of ``cached_modal_zoh`` never hits there)."""
    from flexslew import _kernels, engine
    from flexslew.campaign import runner
    from flexslew.disturbance import Disturbance
    from flexslew.uncertainty import Uncertainty

    acc = {}

    def timed(label, fn):
        def wrapper(*args, **kw):
            c = time.thread_time()
            try:
                return fn(*args, **kw)
            finally:
                acc[label] = acc.get(label, 0.0) + time.thread_time() - c
        return wrapper

    targets = [(runner, "apply_values", "apply_values"),
               (Uncertainty, "true_plant", "true_plant"),
               (engine, "cached_modal_zoh", "zoh"),
               # a batch's true plants as data, their ZOHs computed together (issue 13;
               # absent in older trees)
               (engine, "true_plant_stack", "true_plant"),
               (engine, "cached_zoh_stack", "zoh"),
               (engine, "cached_zoh_data", "zoh"),
               (Disturbance, "sequence", "disturbance_draws"),
               (_kernels, "closed_loop", "compiled_loop"),
               (_kernels, "metrics_kernel", "metrics_kernel"),
               # the batch metrics pass (issue 13; absent in older trees)
               (_kernels, "metrics_batch", "metrics_batch"),
               # the sample-major copy the metrics read (issue 13; absent in older trees)
               (engine, "_sample_rows", "metrics_sample_rows")]
    try:      # a batch's draws straight into the loop's layout (issue 13; absent in older trees)
        from flexslew import _draws
        targets.append((_draws, "gaussian_columns", "disturbance_draws"))
    except ImportError:
        pass
    targets = [t for t in targets if hasattr(t[0], t[1])]
    saved = [(obj, name, getattr(obj, name)) for obj, name, _ in targets]
    best = None
    try:
        for obj, name, label in targets:
            setattr(obj, name, timed(label, getattr(obj, name)))
        for r in range(repeat):
            acc.clear()
            sl = slice((r + 1) * C, (r + 2) * C)
            c = time.thread_time()
            runner.run_chunk(cases, names, values[sl], seeds[sl], np.arange(sl.start, sl.stop),
                             [])
            acc["total"] = time.thread_time() - c
            if best is None or acc["total"] < best["total"]:
                best = dict(acc)
    finally:
        for obj, name, fn in saved:
            setattr(obj, name, fn)
    parts = sum(v for k, v in best.items() if k != "total")
    best["rest"] = best["total"] - parts
    return {k: v / C for k, v in best.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--chunk-size", type=int, default=32)
    ap.add_argument("--scenario", default="vsofc-sc-is")
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    from flexslew.campaign import Campaign, load_cases, run_campaign
    from flexslew.campaign.dispersion import apply_values
    from flexslew.campaign.runner import run_chunk, single_threaded_blas
    from flexslew.discretise import modal_zoh
    from flexslew.engine import simulate, simulate_batch

    cases, table = load_cases([a.scenario])
    name, run = cases[0]
    camp = Campaign.from_table(cases, table, samples=a.samples, chunk_size=a.chunk_size, seed=1)
    out = {"scenario": a.scenario, "samples": a.samples, "chunk_size": a.chunk_size,
           "duration_s": run.duration, "dt_s": run.dt, "cores": os.cpu_count(),
           "load_average": os.getloadavg()[0]}

    # --- random numbers -----------------------------------------------------------------------
    t = time.perf_counter()
    values, seeds = camp.validate()
    out["draws_and_checks_s"] = time.perf_counter() - t
    t = time.perf_counter()
    camp.draws(np.arange(a.samples))
    out["draws_only_s"] = time.perf_counter() - t
    steps = int(round(run.duration / run.dt)) + 1
    k = min(a.samples, 100)
    t = time.perf_counter()
    for i in range(k):
        run.disturbance.sequence(steps, run.dt, np.random.default_rng(int(seeds[i])))
    out["disturbance_draws_per_sample_s"] = (time.perf_counter() - t) / k

    names = camp.dispersion.names
    C = a.chunk_size
    samples = [apply_values(names, values[i], run, int(seeds[i])) for i in range(C)]
    kw = dict(reference=run.reference, shaper=run.shaper, duration=run.duration, dt=run.dt)
    with single_threaded_blas():
        # warm up (JIT cache load, shaper realisation)
        simulate_batch(run.plant, run.controller, samples[:2], **kw)
        sim, sim_cpu = _best2(lambda: simulate(
            run.plant, run.controller, actuator=samples[0].actuator,
            disturbance=samples[0].disturbance, uncertainty=samples[0].uncertainty,
            sensors=samples[0].sensors, seed=samples[0].seed, **kw), 5)
        # like with like: the batch computes every sample's energy and metrics; simulate
        # defers its energy pass to the first read (issue 13), which metrics() makes
        simm, simm_cpu = _best2(lambda: simulate(
            run.plant, run.controller, actuator=samples[0].actuator,
            disturbance=samples[0].disturbance, uncertainty=samples[0].uncertainty,
            sensors=samples[0].sensors, seed=samples[0].seed, **kw).metrics(), 5)
        # each repeat on other samples (chunks 4, 5, 6 of the draws): new true plants, as in
        # a campaign, so that the ZOH cache (cached_modal_zoh) does not hit
        n_chunks = max(1, a.samples // C)
        fresh = [[apply_values(names, values[i], run, int(seeds[i]))
                  for i in range(((4 + r) % n_chunks) * C, ((4 + r) % n_chunks + 1) * C)]
                 for r in range(3)]
        batch, batch_cpu = _best2(lambda: simulate_batch(run.plant, run.controller,
                                                         fresh.pop(), **kw), 3)
        k7 = (7 % n_chunks) * C
        chunk, chunk_cpu = _best2(lambda: run_chunk(cases, names, values[k7:k7 + C],
                                                    seeds[k7:k7 + C], np.arange(k7, k7 + C),
                                                    []), 1)
        plants = [s.uncertainty.true_plant(run.plant) for s in samples]
        zoh = _best(lambda: [modal_zoh(p, run.dt) for p in plants], 1) / C
        repeat = max(1, min(3, a.samples // C - 1))
        breakdown = _chunk_breakdown(cases, names, values, seeds, C, repeat)
    out["simulate_per_sample_s"] = sim
    out["batch_per_sample_s"] = batch / C
    out["run_chunk_per_sample_s"] = chunk / C
    out["simulate_over_batch"] = sim / (batch / C)
    out["simulate_metrics_per_sample_s"] = simm
    out["simulate_metrics_over_batch"] = simm / (batch / C)
    out["simulate_per_sample_cpu_s"] = sim_cpu
    out["batch_per_sample_cpu_s"] = batch_cpu / C
    out["run_chunk_per_sample_cpu_s"] = chunk_cpu / C
    out["simulate_over_batch_cpu"] = sim_cpu / (batch_cpu / C)
    out["simulate_metrics_over_batch_cpu"] = simm_cpu / (batch_cpu / C)
    out["zoh_setup_per_sample_s"] = zoh
    out["loop_and_rest_per_sample_s"] = batch / C - zoh - out["disturbance_draws_per_sample_s"]
    out["chunk_breakdown_cpu_s"] = breakdown

    # --- whole campaigns ------------------------------------------------------------------------
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        runs = [("threads", None, 1), ("threads", None, 2)]
        if not a.skip_dask:
            runs += [("dask-local", "local", 1), ("dask-local", "local", 2)]
        for label, sched, w in runs:
            d = tmp / f"{label}-{w}"
            client = cluster = None
            if sched == "local":
                # start and warm the workers (imports, Numba cache load) outside the timing;
                # their start-up is reported separately
                from distributed import Client, LocalCluster
                t = time.perf_counter()
                cluster = LocalCluster(n_workers=w, threads_per_worker=1, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=40)
                client = Client(cluster)
                warm = Campaign.from_table(cases, table, samples=2 * w, chunk_size=1, seed=99)
                run_campaign(warm, tmp / f"warm-{w}", scheduler=client, report=False)
                out[f"{label}_{w}w_cluster_start_and_warm_s"] = time.perf_counter() - t
                sched = client
            t = time.perf_counter()
            try:
                r = run_campaign(camp, d, scheduler=sched, workers=w, report=False)
            finally:
                if client is not None:
                    client.close()
                    cluster.close()
            wall = time.perf_counter() - t
            out[f"{label}_{w}w_wall_s"] = wall
            # from the first chunk (issue 13: the first chunks may start before validate)
            run_s = r.timings.get("run_from_first_chunk", r.timings["run"])
            out[f"{label}_{w}w_run_s"] = run_s
            out[f"{label}_{w}w_samples_per_s"] = a.samples / run_s
        out["threads_scaling_1_to_2"] = out["threads_1w_run_s"] / out["threads_2w_run_s"]
        if not a.skip_dask:
            out["dask_scaling_1_to_2"] = out["dask-local_1w_run_s"] / out["dask-local_2w_run_s"]
        if not a.skip_cli:
            import resource
            exe = str(Path(sys.executable).with_name("flexslew"))
            out["cli_load_average"] = os.getloadavg()[0]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            p = subprocess.run([exe, "campaign", a.scenario, "--samples", str(a.samples),
                                "--seed", "1", "--out", str(tmp / "cli"), "--json"],
                               capture_output=True, text=True)
            out["cli_wall_s"] = time.perf_counter() - t
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            out["cli_cpu_s"] = ((after.ru_utime - before.ru_utime)
                                + (after.ru_stime - before.ru_stime))
            out["cli_sys_cpu_s"] = after.ru_stime - before.ru_stime
            if p.returncode == 0:
                res = json.loads(p.stdout)
                tim = res["timings_s"]
                out["cli_timings_s"] = tim
                out["cli_startup_s"] = out["cli_wall_s"] - tim["total"]
                cpu = res.get("cpu_timings_s")
                if cpu:
                    out["cli_cpu_timings_s"] = cpu
                    out["cli_startup_cpu_s"] = out["cli_cpu_s"] - cpu["total"]
                    out["cli_2core_estimate_s"] = out["cli_cpu_s"] - cpu["run"] / 2
            else:
                out["cli_error"] = p.stderr[-500:]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out["load_average_end"] = os.getloadavg()[0]

    if a.json:
        print(json.dumps(out, indent=2))
        return
    w = max(len(k) for k in out)
    for k, v in out.items():
        if isinstance(v, float):
            v = (f"{v * 1e3:.2f} ms" if k.endswith(("per_sample_s", "per_sample_cpu_s"))
                 else f"{v:.3f}")
        elif k == "chunk_breakdown_cpu_s":
            v = ", ".join(f"{kk} {vv * 1e3:.2f} ms" for kk, vv in v.items())
        elif isinstance(v, dict):
            v = ", ".join(f"{kk} {vv:.3f}" for kk, vv in v.items())
        print(f"{k:<{w}}  {v}")


if __name__ == "__main__":
    main()
