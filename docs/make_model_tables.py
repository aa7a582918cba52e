"""Print the tables of docs/model.md (run from anywhere: ``python docs/make_model_tables.py``).

Every number in docs/model.md comes from this script; tests/test_model.py checks that the doc
quotes its current output: the same text, and every number equal to one unit in the last digit
shown (rounding-level relative errors print as "< 1e-12"). The exact hub-beam and tip-mass cantilever frequencies come
from the independent solvers in tests/test_appendage.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_appendage import exact_unconstrained, tip_mass_cantilever_roots  # noqa: E402

from flexslew.appendage import Appendage, from_appendages, paper_appendage  # noqa: E402
from flexslew.model import PAPER_FREQUENCIES, FlexibleSpacecraft  # noqa: E402


#: Relative errors below this are rounding: their digits differ between machines and library
#: versions, so the table states the floor instead of printing them.
REL_FLOOR = 1e-12


def _rel(x: float) -> str:
    return f"{x:.1e}" if abs(x) >= REL_FLOOR else f"< {REL_FLOOR:.0e}"


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main():
    J_hub, ap = paper_appendage()
    rho, L = ap.mass_per_length, ap.length
    paper = FlexibleSpacecraft.paper()
    built = from_appendages(J_hub, ap, n_functions=12, n_modes=5, damping=0.004)
    wu_paper = paper.unconstrained_modes()[0]
    wu_built = built.unconstrained_modes()[0]
    blocks = []

    blocks.append(table(
        ["quantity", "value"],
        [["L (m)", f"{L:g}"], ["ρ (kg/m)", f"{rho:g}"],
         ["EI = 0.5919 ρL⁴ (N m²)", f"{ap.EI:.4f}"],
         ["sqrt(EI / (ρL⁴)) (rad/s)", f"{ap.frequency_scale:.5f}"],
         ["J_hub = 1.75 ρL³ (kg m²)", f"{J_hub:.4f}"],
         ["2ρL³/3, both beams about the hub axis (kg m²)", f"{2 * rho * L ** 3 / 3:.4f}"],
         ["J (kg m²)", f"{paper.J:.4f}"],
         ["Σ δᵢ², 5 modes (kg m²)", f"{np.sum(paper.coupling ** 2):.4f}"],
         ["J − Σ δᵢ² (kg m²)", f"{paper.J - np.sum(paper.coupling ** 2):.4f}"],
         ["b̂ = 1 / (J − δᵀδ) (1/(kg m²))", f"{paper.nominal_input_gain():.5f}"]]))

    rows = []
    for i in range(5):
        rows.append([str(i + 1), f"{PAPER_FREQUENCIES[i]:.3f}", f"{wu_paper[i]:.3f}",
                     f"{built.frequencies[i]:.3f}", f"{wu_built[i]:.3f}",
                     f"{100 * (wu_built[i] / PAPER_FREQUENCIES[i] - 1):+.2f} %",
                     f"{paper.coupling[i]:.5f}", f"{paper.participation()[i]:.4f}"])
    blocks.append(table(
        ["mode", "paper() ω (constrained) = paper's list", "paper() ω unconstrained",
         "appendages ω constrained", "appendages ω unconstrained",
         "appendages unconstrained vs paper's list", "δ (√kg m)", "δ²/J"], rows))

    # convergence of the unconstrained frequencies (Rayleigh-Ritz, from above)
    cases = [("paper_appendage()", J_hub, ap),
             ("r0 = 0.3 m, m_t = 0.5 kg", J_hub, Appendage(L, rho, ap.EI, hub_radius=0.3,
                                                          tip_mass=0.5))]
    for label, jh, a in cases:
        exact = exact_unconstrained(jh, a, 4)
        rows = []
        for basis in ("cantilever", "polynomial"):
            for n in (2, 4, 8, 16, 32):
                w = from_appendages(jh, a, n_functions=n, basis=basis).unconstrained_modes()[0]
                cells = [f"{w[k]:.7f} ({_rel(w[k] / exact[k] - 1)})" if k < w.size else "—"
                         for k in range(4)]
                rows.append([basis, str(n)] + cells)
        rows.append(["exact", "—"] + [f"{x:.7f}" for x in exact])
        blocks.append(f"Unconstrained ω (rad/s), {label}; in brackets ω/ω_exact − 1 "
                      f"(below {REL_FLOOR:.0e}, the rounding floor, as < {REL_FLOOR:.0e}):\n\n"
                      + table(["basis", "n_functions", "ω₁", "ω₂", "ω₃", "ω₄"], rows))

    # omega_2 / omega_1 of a uniform cantilever with a tip mass
    rows = []
    for mu in (0.0, 0.1, 0.5, 1.0, 5.0):
        a = tip_mass_cantilever_roots(mu, 2)
        rows.append([f"{mu:g}", f"{a[0]:.4f}", f"{a[1]:.4f}", f"{(a[1] / a[0]) ** 2:.3f}"])
    rows.append(["paper's list", "—", "—", f"{PAPER_FREQUENCIES[1] / PAPER_FREQUENCIES[0]:.3f}"])
    rows.append(["appendages, unconstrained", "—", "—", f"{wu_built[1] / wu_built[0]:.3f}"])
    blocks.append(table(["tip mass m_t / (ρL)", "β₁L", "β₂L", "ω₂/ω₁"], rows))

    # peak-energy scale of SPEC Sec. 1
    T = 0.5
    acc = T / paper.J
    E = 4 * paper.coupling[0] ** 2 * acc ** 2 / paper.frequencies[0] ** 2
    blocks.append(table(["quantity", "value"],
                        [["T (N m)", f"{T:g}"], ["a = T / J (rad/s²)", f"{acc:.5f}"],
                         ["E ≈ 4 δ₁² a² / ω₁²", f"{E:.2e}"],
                         ["paper's PID + AWC peak energy", "> 0.6"]]))
    print("\n\n".join(blocks))


if __name__ == "__main__":
    main()
