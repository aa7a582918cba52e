"""The EI-family study quoted in docs/shaping.md: over the supported (zeta, vtol) range, is each
design of the promised shape, and how long is it?

Run from the repository root (about two minutes)::

    PYTHONPATH=src:tests python docs/make_ei_study.py

The shape check is tests/ei_shape.py (``ei_defects``: humps at vtol, exact nulls between and
outside them, the middle hump or null at the design frequency, positive amplitudes), which
looks only at the public Shaper. The duration ratio is duration / (periods * T_d).
"""

from __future__ import annotations

import math

import numpy as np

from ei_shape import ei_defects
from flexslew.errors import ShaperError
from flexslew.shaping import SHAPERS

NZ, NV = 31, 13


def study(kind, nz=NZ, nv=NV):
    d = SHAPERS[kind]
    zs = np.linspace(0.0, d.zeta_range[1], nz)
    vs = np.geomspace(d.vtol_min, d.vtol_max, nv)
    ratios, bad, refused = [], [], []
    for v in vs:
        for z in zs:
            z, v = float(z), float(v)
            try:
                s = d(1.0, z, v)
            except ShaperError:
                refused.append((z, v))
                continue
            if ei_defects(s, kind, z, v):
                bad.append((z, v))
            else:
                ratios.append(s.duration / (d.periods * 2 * math.pi / math.sqrt(1 - z * z)))
    return len(zs) * len(vs), ratios, bad, refused


def table() -> str:
    rows = ["| design | ζ range | vtol range | designs | proper | refused | improper "
            "| duration / (periods·T_d) |", "|---|---|---|---|---|---|---|---|"]
    for kind in ("ei", "ei2", "ei3"):
        d = SHAPERS[kind]
        n, ratios, bad, refused = study(kind)
        rows.append(f"| `{kind}` | [0, {d.zeta_range[1]:g}] | [{d.vtol_min:g}, {d.vtol_max:g}] "
                    f"| {n} | {len(ratios)} | {len(refused)} | {len(bad)} "
                    f"| {min(ratios):.4f} – {max(ratios):.4f} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(table())
