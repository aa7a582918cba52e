"""First-compile CPU time of the loop forms, each in a fresh process and Numba cache (issue 13).

Prints one JSON line per case: ``simulate`` (import, the bench case's single run, its
metrics), and for PID and VSOFC + SC tanh a recorded batch of 4 (the phase loop, with what it
calls first) then ``simulate_batch`` of the same (the block loop). ``time.process_time``.

Run: ``PYTHONPATH=TREE/src python benchmarks/cold_compile.py`` (interleave two trees yourself).
"""

import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
c0 = time.process_time()
import flexslew as fs
from flexslew.engine import Sample, _run
from flexslew.shaping import paper_shaper
case = sys.argv[1]
P = fs.FlexibleSpacecraft.paper()
out = {"case": case}
if case == "simulate":
    r = fs.simulate(P, fs.VSOFC(compensator=True, switching="tanh"), shaper=paper_shaper(),
                    duration=60.0, dt=1e-3, disturbance=fs.Disturbance.none())
    r.metrics()
    out["cpu_s"] = time.process_time() - c0
else:
    c = {"pid": fs.PIDAntiWindup(), "vsofc": fs.VSOFC(compensator=True, switching="tanh")}[case]
    samples = [Sample(seed=i) for i in range(4)]
    kw = dict(reference=None, shaper=paper_shaper(), duration=0.5, dt=1e-3)
    t0 = time.process_time()
    _run(P, c, samples, record_xi=False, **kw)
    t1 = time.process_time()
    fs.simulate_batch(P, c, samples, **kw)
    out.update(phase_cpu_s=t1 - t0, block_cpu_s=time.process_time() - t1)
print(json.dumps(out))
"""


def main():
    for case in ("simulate", "pid", "vsofc"):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            res = subprocess.run([sys.executable, "-c", CHILD, case], env=env, check=True,
                                 capture_output=True, text=True)
            line = json.loads(res.stdout.strip().splitlines()[-1])
            line["load_average"] = round(os.getloadavg()[0], 2)
            print(json.dumps({k: round(v, 3) if isinstance(v, float) else v
                              for k, v in line.items()}))


if __name__ == "__main__":
    main()
