"""Fuzzing the new scenario sections of issue 12: ``type = "lti"`` systems, ``tune = true``,
``shaper.design_frequencies`` and ``robust:`` specs, and the example files mutated.

Truth (docs/develop.md, "Errors"): a file either loads, and its controller / shaper is built,
or is refused with a ``ScenarioError`` naming the file; never another exception.
Bounded: ``max_examples`` 150 per test, ``deadline`` 20 s per example; the file runs in about
20 s here (measured; the runs themselves are not simulated).
"""

from __future__ import annotations

import copy
import tomllib
from datetime import timedelta
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexslew.errors import ScenarioError
from flexslew.scenario import Scenario

FUZZ = settings(max_examples=150, deadline=timedelta(seconds=20),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = [tomllib.loads(p.read_text()) for p in sorted((ROOT / "examples").glob("*.toml"))]

numbers = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=64),
                    st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1.0]))
vec = st.lists(numbers, min_size=0, max_size=4)
mat = st.lists(st.lists(numbers, min_size=0, max_size=3), min_size=0, max_size=3)
junk = st.one_of(st.none(), st.booleans(), st.text(max_size=5), numbers, vec, mat,
                 st.dictionaries(st.text(max_size=3), numbers, max_size=2))


def _load(data):
    data = {k: v for k, v in data.items() if v is not None}
    try:
        sc = Scenario.from_dict(data, source="fuzz.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml: "), str(exc)
        return None
    spec = sc.build()
    sc.resolved_toml()
    return spec


@FUZZ
@given(num=st.one_of(st.none(), vec, st.lists(vec, max_size=3)), den=st.one_of(st.none(), vec),
       A=st.one_of(st.none(), mat), B=st.one_of(st.none(), mat), C=st.one_of(st.none(), mat),
       D=st.one_of(st.none(), mat), inputs=st.sampled_from([None, "angle", "angle_rate", "x"]),
       disc=st.sampled_from(["zoh", "tustin", "euler"]))
def test_lti_sections(num, den, A, B, C, D, inputs, disc):
    ctrl = {"type": "lti", "num": num, "den": den, "A": A, "B": B, "C": C, "D": D,
            "inputs": inputs, "discretisation": disc}
    spec = _load({"duration_s": 1.0, "controller": {k: v for k, v in ctrl.items()
                                                     if v is not None}})
    if spec is not None:
        import numpy as np
        assert np.all(np.isfinite(spec.controller.as_array(spec.plant.nominal_input_gain(),
                                                           spec.dt)))


@FUZZ
@given(base=st.sampled_from(EXAMPLES), section=st.sampled_from(
    ["controller", "reference", "actuator", "disturbance", "uncertainty", "shaper", "plant"]),
    key=st.sampled_from(["tune", "bandwidth", "torque_limit_Nm", "u_min_Nm", "amplitude_Nm",
                         "kind", "input_gain", "input_gain_amplitude", "design_frequencies",
                         "modes", "freq_error", "target_deg", "J", "frequencies", "damping",
                         "kp", "ki", "lam", "eta", "beta"]),
    value=st.one_of(junk, st.sampled_from(["closed-loop", "unconstrained", "constrained",
                                           "design modes", ["robust:1.0:0.01"],
                                           ["robust:1.05:0.005", "zv:2.67:0.005"], True])))
def test_mutated_examples(base, section, key, value):
    data = copy.deepcopy(base)
    sec = data.setdefault(section, {})
    if value is None:
        sec.pop(key, None)
    else:
        sec[key] = value
    _load(data)
