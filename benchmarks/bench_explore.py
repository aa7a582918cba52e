"""Latency of the live explorer (issue 16): from a slider change to the redrawn plot.

Not a test: run it by hand, ``python benchmarks/bench_explore.py [--json]``.

What is timed, in headless Chromium (the system one, driven by Playwright): the page's BokehJS
sets the slider model's value (exactly what a drag does: the value is synced to the server over
the websocket), the server simulates the design (the whole 60 s slew at 1 kHz), decimates the
series (min/max per pixel column), sends the new data, the browser applies it, and two animation
frames pass (the frame after the data arrived has been painted). The clock is the page's
``performance.now()``, from the assignment to the second frame. Each of ``--changes`` changes
waits for the previous one to be drawn (one change at a time: the latency of a single move).

A drag is measured apart (``--drag`` values 10 ms apart): how many runs the server made for
them (coalescing: only the newest value is simulated) and the time from the last value to its
drawn run.

The case: the paper's VSOFC + saturation compensator + input shaping (``vsofc-sc-is``, Fig. 10),
the control: the sliding slope lambda. Targets (the issue): median <= 100 ms, p95 <= 250 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--changes", type=int, default=50)
    ap.add_argument("--drag", type=int, default=30, help="values in the drag (0: no drag)")
    ap.add_argument("--scenario", default="vsofc-sc-is")
    ap.add_argument("--control", default="vsofc.lam")
    args = ap.parse_args(argv)

    import tempfile

    from playwright.sync_api import sync_playwright

    from flexslew.explore import ExplorerServer
    from flexslew.explore.browser import (ARGS, CHANGE_AND_WAIT, DRAG_AND_WAIT, READY,
                                          RUN_INFO, chromium)
    from flexslew.scenario import load_scenario

    exe = chromium()
    if exe is None:
        raise SystemExit("no chromium binary (apt-get install chromium)")
    load0 = os.getloadavg()
    out = tempfile.mkdtemp(prefix="bench-explore-")
    srv = ExplorerServer(load_scenario(args.scenario), out)
    srv.warm_up()
    srv.start()
    p = srv.state.by_name[args.control]
    v0 = srv.state.initial_design()[args.control]
    # distinct values on both sides of the initial one, inside the slider's range
    span = min(p.end - v0, v0 - p.start, 0.25 * (p.end - p.start))
    offs = np.linspace(-0.5, 0.5, args.changes + 3) * span
    values = [float(v0 + o) for o in np.random.default_rng(0).permutation(offs)]
    lat, sim, comp = [], [], []
    drag = None
    try:
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=exe, args=ARGS, headless=True)
            version = b.version
            try:
                page = b.new_page(viewport={"width": 1500, "height": 1100})
                errors = []
                page.on("console", lambda m: errors.append(m.text) if m.type == "error"
                        else None)
                page.goto(srv.url, wait_until="load")
                page.wait_for_function(READY, timeout=60_000)
                for i, v in enumerate(values):
                    ms = page.evaluate(CHANGE_AND_WAIT, [args.control, v, 60_000])
                    if i < 3:
                        continue                      # warm-up: not counted
                    info = page.evaluate(RUN_INFO)
                    lat.append(ms)
                    sim.append(info["sim_ms"])
                    comp.append(info["compute_ms"])
                if args.drag:
                    dv = [float(v0 + o) for o in np.linspace(-0.3, 0.3, args.drag) * span]
                    ms, runs = page.evaluate(DRAG_AND_WAIT, [args.control, dv, 10, 60_000])
                    drag = {"values": args.drag, "gap_ms": 10, "runs": runs,
                            "last_change_to_drawn_ms": ms}
            finally:
                b.close()
    finally:
        srv.stop()
    res = {
        "median_ms": statistics.median(lat),
        "p95_ms": float(np.percentile(lat, 95)),
        "changes": len(lat),
        "min_ms": min(lat), "max_ms": max(lat),
        "server_sim_median_ms": statistics.median(sim),
        "server_compute_median_ms": statistics.median(comp),
        "drag": drag,
        "console_errors": errors,
        "scenario": args.scenario, "control": args.control,
        "chromium": version, "python": platform.python_version(),
        "cpus": os.cpu_count(), "loadavg_before": load0, "loadavg_after": os.getloadavg(),
        "when_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"{args.scenario}, {args.control}: {len(lat)} changes, slider change -> redrawn "
              f"plot: median {res['median_ms']:.0f} ms, p95 {res['p95_ms']:.0f} ms "
              f"(min {res['min_ms']:.0f}, max {res['max_ms']:.0f}); server: simulate median "
              f"{res['server_sim_median_ms']:.0f} ms, simulate+metrics+decimate median "
              f"{res['server_compute_median_ms']:.0f} ms")
        if drag:
            print(f"drag of {drag['values']} values 10 ms apart: {drag['runs']} runs, last "
                  f"value drawn {drag['last_change_to_drawn_ms']:.0f} ms after it was set")
        print(f"load average before {load0[0]:.2f}, after {res['loadavg_after'][0]:.2f}; "
              f"{os.cpu_count()} cpus")


if __name__ == "__main__":
    main()
