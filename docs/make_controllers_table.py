"""The chattering-vs-tracking table of docs/controllers.md: the paper's case vsofc-sc-is (VSOFC +
saturation compensator + input shaping, 60 deg, +-0.5 N m, d(t) gaussian 0.1 N m, D_B(t) = 0.5
sin 4t, seed 0) with each sliding-mode law in place of its controller.

    PYTHONPATH=src python docs/make_controllers_table.py
"""

import dataclasses

import flexslew
from flexslew.controllers import SuperTwisting, levant_gains
from flexslew.scenario import load_scenario

KEYS = ("chattering_index", "final_error_deg", "pointing_rms_deg", "residual_energy")


def laws(base):
    out = {"sign (paper, Eq. 41b)": base,
           "tanh(20 S)": dataclasses.replace(base, switching="tanh", beta=20.0),
           "sat(S / 0.05)": dataclasses.replace(base, switching="sat", phi=0.05),
           "sat(S / 0.005)": dataclasses.replace(base, switching="sat", phi=0.005)}
    for C in (1.0 / 29.986, 1e-3, 1e-4):
        k1, k2 = levant_gains(C, base.delta_B)
        out[f"super-twisting, C = {C:.3g} (k1 = {k1:.3g}, k2 = {k2:.3g})"] = SuperTwisting(
            lam=base.lam, k1=k1, k2=k2, compensator=True, sigma=base.sigma)
    k1, k2 = levant_gains(1e-3, base.delta_B)
    out["super-twisting, C = 0.001, no compensator"] = SuperTwisting(lam=base.lam, k1=k1, k2=k2)
    return out


def main():
    spec = load_scenario("vsofc-sc-is").build()
    kw = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)
          if f.name not in ("plant", "controller", "name")}
    print("| law | " + " | ".join(KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))
    for name, c in laws(spec.controller).items():
        m = flexslew.simulate(spec.plant, c, **kw).metrics()
        print(f"| {name} | " + " | ".join(f"{m[k]:.4g}" for k in KEYS) + " |")


if __name__ == "__main__":
    main()
