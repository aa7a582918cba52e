"""Per-phase timeline of one ``flexslew campaign ...`` command, in wall and CPU time.

Runs the command in this process with a few library functions wrapped (nothing else changes):
``load_cases``, ``Campaign.validate``, the executor's start (``_executor``, or
``_EarlyChunks.start`` where the first chunks start before ``validate``), ``run_chunk`` (each
chunk, in its worker thread), ``Store.write_chunk``, ``Store.finalize`` and ``write_report``. Works on any
flexslew tree on ``PYTHONPATH`` with these functions (the base of issue 13 and later), so the
same measurement can be made before and after a change.

Prints, on stderr, one line per phase (wall start -> end since the process started, and the CPU
time of the thread that ran it), then one ``PHASECPU {...}`` JSON line: CPU seconds of the
whole process (all threads) up to the executor's (or the early chunks') start, in the run
phase (from there to ``finalize``), and after it; the total; and ``estimate_2core`` =
before + run / 2 + after, a model of the command alone on 2 cores (the run phase uses both,
the rest one), not a measurement. Where the report draws a figure in a forked child
(``report_child``: the CPU of the process's waited-for children, ``os.times``), the report
counts as the longer of this process's report and the child's. ``gc_collections`` /
``gc_cpu`` count the cyclic garbage collector's collections by generation and their CPU time
(``gc.callbacks``, every thread) up to that line.

At exit it prints one ``EXITCPU {...}`` JSON line from an ``atexit`` handler registered before
anything else (so it runs after every other one, the command's own included): the process's
CPU time then. The interpreter's teardown after it (module clean-up and its garbage
collections) is the process's total CPU (``/usr/bin/time``: user + sys) minus that.

Run: ``python benchmarks/campaign_phases.py campaign vsofc-sc-is --samples 1000 --out DIR --json``
(``/usr/bin/time -f "%e %U %S" python benchmarks/campaign_phases.py ...`` for the teardown)
"""

import atexit
import json
import os
import sys
import threading
import time

T0 = time.perf_counter()


GC = {"n": [0, 0, 0], "cpu": [0.0, 0.0, 0.0]}      # collections and their CPU, by generation
_GC_START = {}


def _gc_callback(phase, info):
    """Count each collection of the cyclic garbage collector and its CPU time (it holds the
    GIL, so the thread that runs it does nothing else meanwhile)."""
    key = threading.get_ident()
    if phase == "start":
        _GC_START[key] = time.thread_time()
    elif key in _GC_START:
        g = info["generation"]
        GC["n"][g] += 1
        GC["cpu"][g] += time.thread_time() - _GC_START.pop(key)


def _at_exit():
    print("EXITCPU " + json.dumps({"process_cpu_at_exit": time.process_time(),
                                   "wall_at_exit": time.perf_counter() - T0}), file=sys.stderr)


atexit.register(_at_exit)
import gc  # noqa: E402

gc.callbacks.append(_gc_callback)
EVENTS = []          # (label, wall start, wall end, thread name, thread CPU)
FIRST_CPU = {}       # label -> process CPU time at its first call


def _timed(fn, name):
    """``fn`` recording its wall span, thread and thread CPU into EVENTS."""
    def wrapper(*args, **kw):
        t, c = time.perf_counter(), time.thread_time()
        FIRST_CPU.setdefault(name, time.process_time())
        try:
            return fn(*args, **kw)
        finally:
            EVENTS.append((name, t - T0, time.perf_counter() - T0,
                           threading.current_thread().name, time.thread_time() - c))
    return wrapper


def _wrap(owner, name):
    setattr(owner, name, _timed(getattr(owner, name), name))


def _wrap_classmethod(cls, name):
    setattr(cls, name, staticmethod(_timed(getattr(cls, name), name)))


def main(argv):
    import flexslew.campaign as campaign
    import flexslew.campaign.definition as definition
    import flexslew.campaign.report as report
    import flexslew.campaign.runner as runner
    import flexslew.campaign.store as store
    from flexslew.cli import main as cli_main

    for owner, name in [(campaign, "load_cases"), (definition.Campaign, "validate"),
                        (runner, "_executor"), (runner, "run_chunk"),
                        (store.Store, "write_chunk"), (store.Store, "finalize"),
                        (report, "write_report")]:
        _wrap(owner, name)
    if hasattr(runner, "_EarlyChunks"):      # the first chunks start before validate
        _wrap_classmethod(runner._EarlyChunks, "start")
    sys.argv = ["flexslew", *argv]
    try:
        cli_main()
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    end = time.process_time()
    many = {}
    for name, a, b, thread, cpu in EVENTS:
        if name in ("run_chunk", "write_chunk"):
            n, wall, c, first, last = many.get(name, (0, 0.0, 0.0, a, b))
            many[name] = (n + 1, wall + b - a, c + cpu, min(first, a), max(last, b))
            continue
        print(f"{name:14s} {a:7.3f} -> {b:7.3f} s  ({b - a:.3f} s wall, {cpu:.3f} s CPU, "
              f"{thread})", file=sys.stderr)
    for name, (n, wall, cpu, first, last) in many.items():
        print(f"{name:14s} x{n}: {first:.3f} -> {last:.3f} s, sum {wall:.3f} s wall, "
              f"{cpu:.3f} s CPU", file=sys.stderr)
    # the run starts with the executor, or with the early chunks (issue 13) when they ran
    before = min(FIRST_CPU[k] for k in ("_executor", "start") if k in FIRST_CPU)
    run = FIRST_CPU["finalize"] - before
    after = end - FIRST_CPU["finalize"]
    report_cpu = sum(e[4] for e in EVENTS if e[0] == "write_report")
    t = os.times()
    child = t.children_user + t.children_system     # the report's forked figure (issue 13)
    print("PHASECPU " + json.dumps({
        "to_run_start": before, "run": run, "finalize_and_report": after,
        "report": report_cpu, "report_child": child, "total": end,
        "estimate_2core": before + run / 2 + after - report_cpu + max(report_cpu, child),
        "wall_total": time.perf_counter() - T0, "load_average": os.getloadavg()[0],
        "gc_collections": list(GC["n"]), "gc_cpu": [round(c, 4) for c in GC["cpu"]],
        "gc_cpu_total": sum(GC["cpu"])}),
        file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
