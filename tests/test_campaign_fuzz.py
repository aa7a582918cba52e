"""Fuzzing the campaign tables: mutated ``[campaign]``, dispersion and requirement tables,
written as TOML under a scenario and read back the way a user's file is.

Each input is either refused with a CampaignError / ScenarioError that names the campaign field
at fault, or builds a campaign that rebuilds exactly from its manifest and runs, each row with
an error message or finite metrics (NaN only where a metric is undefined: never settled, no
residual window). Any other exception is a defect.
"""

import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from flexslew.campaign import Campaign, run_chunk
from flexslew.campaign.dispersion import PARAMETERS
from flexslew.campaign.manifest import campaign_from_manifest
from flexslew.errors import CampaignError, ScenarioError
from flexslew.metrics import METRIC_KEYS
from flexslew.scenario import Scenario, dumps_toml, shipped_text

#: Metrics that are NaN by definition for some runs (docs: never settles / no window).
MAY_BE_NAN = {"settling_time_s", "residual_energy", "pointing_rms_deg"}
N_EXAMPLES = 400

BASE = tomllib.loads(shipped_text("pid-awc-is"))
BASE.update(duration_s=2.0, dt_s=0.01)
BASE.pop("campaign", None)

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-10 ** 30, 10 ** 30),
                    st.sampled_from([0, 1, -1, 0.5, 0.9, 1.1, 2.0, 1e-300, 1e308]))
junk = st.one_of(numbers, st.text(max_size=8), st.booleans(), st.lists(numbers, max_size=3),
                 st.dictionaries(st.text(max_size=4), numbers, max_size=2))
per_mode = [p for p, d in PARAMETERS.items() if d.per_mode]
param_names = st.sampled_from(sorted(PARAMETERS) + [f"{p}.{i}" for p in per_mode
                                                    for i in (0, 1, 2, 6)] + ["nope", "J"])
near_one = st.one_of(st.floats(0.5, 1.5), numbers)


@st.composite
def distributions(draw):
    kind = draw(st.sampled_from(["uniform", "normal", "truncnormal", "choice", "bogus"]))
    if kind == "uniform":
        d = {"dist": kind, "low": draw(near_one), "high": draw(near_one)}
    elif kind == "normal":
        d = {"dist": kind, "mean": draw(near_one), "std": draw(st.floats(0, 0.2) | numbers)}
    elif kind == "truncnormal":
        d = {"dist": kind, "mean": draw(near_one), "std": draw(st.floats(0, 0.2) | numbers),
             "low": draw(near_one), "high": draw(near_one)}
    elif kind == "choice":
        d = {"dist": kind, "values": draw(st.lists(near_one, max_size=3) | junk)}
    else:
        d = {"dist": kind}
    if draw(st.integers(0, 9)) == 0 and len(d) > 1:          # drop a key
        d.pop(draw(st.sampled_from(sorted(d))))
    if draw(st.integers(0, 9)) == 0:                         # add a stray key
        d[draw(st.text(min_size=1, max_size=5))] = draw(junk)
    return d if draw(st.integers(0, 19)) else draw(junk)


requirements = st.lists(
    st.builds(lambda m, op, x: f"{m} {op} {x}",
              st.sampled_from(list(METRIC_KEYS) + ["nope"]),
              st.sampled_from(["<=", "<", ">=", ">", "=="]),
              st.one_of(numbers.map(repr), st.text(max_size=5),
                        st.just("9" * 400))) | st.text(max_size=10), max_size=3)


#: Valid dispersions of the 5-mode paper plant: (name, low, high) of a uniform draw.
VALID = [("stiffness_scale.1", 0.6, 1.4), ("frequency_scale.2", 0.9, 1.1),
         ("damping_scale", 0.5, 2.0), ("coupling_scale.1", 0.9, 1.1), ("J_scale", 0.9, 1.1),
         ("input_gain", -0.3, 0.3), ("torque_limit_Nm", 0.3, 0.7),
         ("disturbance_amplitude_Nm", 0.0, 0.2), ("theta_noise_rad", 0.0, 1e-4)]


@st.composite
def valid_distribution(draw, lo, hi):
    u, v = draw(st.floats(0, 0.5)), draw(st.floats(0.01, 0.5))
    a, b = lo + u * (hi - lo), lo + (u + v) * (hi - lo)
    kind = draw(st.sampled_from(["uniform", "truncnormal", "choice"]))
    if kind == "uniform":
        return {"dist": kind, "low": a, "high": b}
    if kind == "truncnormal":
        return {"dist": kind, "mean": (a + b) / 2, "std": max(b - a, 1e-6), "low": a,
                "high": b}
    return {"dist": kind, "values": [a, b]}


@st.composite
def campaign_tables(draw):
    """A valid table, then 0 to 2 mutations of its fields (junk values, broken
    distributions, stray keys): about half the inputs run, half are refused."""
    picks = draw(st.lists(st.sampled_from(VALID), max_size=3, unique_by=lambda v: v[0]))
    t = {"seed": draw(st.integers(0, 2 ** 63 - 1)), "samples": draw(st.integers(1, 3)),
         "chunk_size": draw(st.integers(1, 4)),
         "requirements": [f"{m} {op} {x!r}" for m, op, x in draw(st.lists(st.tuples(
             st.sampled_from(METRIC_KEYS), st.sampled_from(["<=", "<", ">=", ">"]),
             st.floats(-1e6, 1e6)), max_size=2))],
         "dispersions": {n: draw(valid_distribution(lo, hi)) for n, lo, hi in picks}}
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2]))):
        field = draw(st.sampled_from(["seed", "samples", "chunk_size", "requirements",
                                      "dispersion", "dispersion-name", "stray", "drop"]))
        if field == "seed":
            t["seed"] = draw(st.integers(-3, 2 ** 70) | junk)
        elif field == "samples":
            t["samples"] = draw(st.sampled_from([0, -1, 2.0, "2", True, 10 ** 10 + 1,
                                                 10 ** 30]) | junk)
        elif field == "chunk_size":
            t["chunk_size"] = draw(st.sampled_from([0, 1.5, False, 10 ** 6]) | junk)
        elif field == "requirements":
            t["requirements"] = draw(requirements | junk)
        elif field == "dispersion":
            if not isinstance(t.get("dispersions"), dict):
                t["dispersions"] = {}
            t["dispersions"][draw(param_names)] = draw(distributions())
        elif field == "dispersion-name":
            t["dispersions"] = draw(st.dictionaries(param_names, distributions(), max_size=2)
                                    | junk)
            if draw(st.booleans()) and isinstance(t["dispersions"], dict):
                t["dispersions"]["disturbance_seed"] = draw(st.sampled_from(
                    ["per-sample", "fixed", "x", 1]))
        elif field == "stray":
            t[draw(st.text(min_size=1, max_size=6))] = draw(junk)
        else:
            t.pop(draw(st.sampled_from(sorted(t))), None)
    if isinstance(t.get("samples"), int) and not isinstance(t["samples"], bool) \
            and 3 < t["samples"] <= 10 ** 10:
        t["samples"] = 3                     # keep every run small
    return t


def _names_field(msg: str) -> bool:
    return any(w in msg for w in ("campaign", "requirement", "dispersion", "samples", "seed",
                                  "chunk_size"))


@settings(max_examples=N_EXAMPLES, deadline=5000, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(campaign_tables())
def test_fuzzed_campaign_tables(table):
    text = dumps_toml({**BASE, "campaign": table})
    try:
        data = tomllib.loads(text)
        sc = Scenario.from_dict(data, source="fuzz.toml", name="fuzz")
        run = sc.build()
        camp = Campaign.from_table([("fuzz", run)], sc.campaign)
        if camp.samples <= 3:          # the table's default (1000) is built, not run
            camp.validate()
    except (CampaignError, ScenarioError) as exc:
        event(f"refused: {type(exc).__name__}")
        assert _names_field(str(exc)), str(exc)
        assert len(str(exc)) < 2000
        return
    event(f"ran: {camp.samples} samples, {len(camp.dispersion.names)} dispersed")
    # a campaign that runs: it rebuilds exactly from its manifest (data only) ...
    again = campaign_from_manifest(camp.manifest(), "fuzz")
    assert again.manifest() == camp.manifest()
    if camp.samples > 3:
        return
    # ... and every row has an error message, or finite metrics (NaN only where undefined)
    idx = np.arange(camp.samples)
    values, seeds = camp.draws(idx)
    cols = run_chunk(camp.cases, camp.dispersion.names, values, seeds, idx,
                     [str(r) for r in camp.requirements])
    assert cols["sample"].tolist() == idx.tolist()
    for j, err in enumerate(cols["error"]):
        if err is not None:
            assert isinstance(err, str) and err and not cols["passed"][j]
            continue
        for k in METRIC_KEYS:
            v = float(cols[k][j])
            assert math.isfinite(v) or (k in MAY_BE_NAN and math.isnan(v)), (k, v)
