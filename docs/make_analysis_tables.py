"""Print the tables of docs/analysis.md (run from anywhere: ``python docs/make_analysis_tables.py``).

Every measured number in docs/analysis.md comes from this script; tests/test_analysis.py checks
that the page quotes its current output (tests/doctables.py: the same text, every number to one
unit in the last digit shown).
"""

from __future__ import annotations

import math
import warnings

from flexslew.analysis import analyse, analyse_scenario
from flexslew.controllers import lead_lag, lqr_rigid, pd_notch
from flexslew.model import FlexibleSpacecraft

#: The paper's cases with a linear (or linearisable) controller; the four sign-law VSOFC cases
#: are refused (no linearisation).
CASES = ("pid-awc", "pid-awc-is", "vsofc-sc-is-tanh")


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _at(x, w, fmt="{:.4g}"):
    if not math.isfinite(x):
        return "inf" if x == math.inf else "none"
    return f"{fmt.format(x)} at {w:.4g}"


def margins_row(name, a):
    gm = _at(a.gain_margin_db, a.gain_margin_frequency) if math.isfinite(a.gain_margin) \
        else "inf"
    return [name, "continuous" if a.dt == 0 else "discrete", "yes" if a.stable else "NO", gm,
            _at(a.lower_gain_margin, a.lower_gain_margin_frequency),
            _at(a.phase_margin_deg, a.phase_margin_frequency),
            f"{a.stability_margin:.4g}"]


HEAD = ["case", "time", "stable", "GM dB at rad/s", "lower GM (x) at rad/s",
        "PM deg at rad/s", "min abs(1 + L)"]


def main():
    warnings.simplefilter("ignore")
    rows, res = [], {}
    for case in CASES:
        for cont in (False, True):
            a = analyse_scenario(case, continuous=cont)
            res[case, cont] = a
            rows.append(margins_row(case, a))
    print(table(HEAD, rows))
    print()
    p = res["pid-awc", False]
    t = res["vsofc-sc-is-tanh", False]
    rows = [[str(m.mode), f"{m.open_loop_frequency:.4f}", f"{m.open_loop_damping:.5f}",
             f"{m.closed_loop_damping:.5f}", f"{n.closed_loop_damping:.5f}"]
            for m, n in zip(p.modes, t.modes)]
    print(table(["mode", "omega rad/s (open loop)", "zeta open loop", "zeta CL pid-awc",
                 "zeta CL vsofc-sc-is-tanh"], rows))
    print()
    plant = FlexibleSpacecraft.paper()
    rows = [margins_row(c.name, analyse(c, plant, dt=1e-3))
            for c in (pd_notch(plant), lead_lag(plant), lqr_rigid(plant))]
    print(table(HEAD, rows))


if __name__ == "__main__":
    main()
