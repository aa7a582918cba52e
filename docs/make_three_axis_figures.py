"""The shipped three-axis case of docs/three_axis.md: metrics table and figures.

    PYTHONPATH=src python docs/make_three_axis_figures.py [--out docs/figures]

Flies the four shipped files (``flexslew/scenarios3/skew60-*.toml``) exactly as shipped, prints
the markdown table of their metrics and writes ``three_axis_<case>.png`` (six panels each) and
``three_axis_compare.png`` (pointing error and modal energy of the four) through ``OutputDir``.
"""

from __future__ import annotations

import argparse
import math

from flexslew._outdir import OutputDir
from flexslew.three_axis import scenario as s3
from flexslew.three_axis.plots import plot3, plot3_overlay

CASES = ("skew60-pid-awc", "skew60-pid-awc-zvd", "skew60-vsofc-sc-tanh",
         "skew60-vsofc-sc-tanh-zvd")
COLS = ("settling_time_s", "final_pointing_error_rad", "peak_energy", "residual_energy",
        "peak_wheel_torque_Nm", "peak_wheel_momentum_Nms", "saturation_fraction")


def _fmt(v):
    if isinstance(v, float) and math.isnan(v):
        return "never"
    return f"{v:.3g}" if abs(v) >= 0.01 or v == 0 else f"{v:.2e}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    out = OutputDir(args.out)
    results = {}
    print("| case | " + " | ".join(COLS) + " |")
    print("|---|" + "---:|" * len(COLS))
    for name in CASES:
        run = s3.load(name)
        r = run.simulate()
        m = run.metrics(r)
        results[name] = r
        print(f"| `{name}` | " + " | ".join(_fmt(m[k]) for k in COLS) + " |")
        title = f"{name} — 60 deg about [1, 1, 1]"
        out.write_figure(f"three_axis_{name}.png", plot3(r, title=title), dpi=80)
    out.write_figure("three_axis_compare.png", plot3_overlay(results, title="60 deg about "
                                                             "[1, 1, 1]: the four shipped cases"),
                     dpi=80)


if __name__ == "__main__":
    main()
