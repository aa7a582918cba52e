"""Fuzz suite of the public Python API (issue 9, "Trust").

Every public constructor and function of the model, appendage, reference, actuator, disturbance,
uncertainty, metrics and shaping modules is called with arguments drawn from strategies that mix
valid values, boundary values, huge/tiny/negative/NaN/inf numbers, booleans, strings, None,
lists and nested junk. The independent truth each call is held to (docs/develop.md, "Errors"):

* an argument that is not a valid value of its documented type and range must raise a
  ``FlexslewError`` whose message names one of the call's arguments (never another exception,
  never a silently substituted default);
* valid arguments give either such an error (a constraint between them, or a value that would
  overflow) or a result that is finite and physically meaningful: plant matrices finite, ``M``
  positive definite, frequencies positive; shaper amplitudes summing to 1, times sorted from 0,
  zero residual at the design mode; finite reference trajectories and disturbance sequences.

Each test draws a bounded number of examples (``max_examples``, ``deadline`` set); the file runs
in well under a minute. ``classify`` returns the defect class of one call (None: no defect) so
that the same checks can be counted over many draws outside pytest.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexslew.actuator import Actuator, Sensors
from flexslew.appendage import Appendage, from_appendages
from flexslew.controllers import VSOFC
from flexslew.discretise import modal_zoh
from flexslew.disturbance import Disturbance
from flexslew.engine import simulate
from flexslew.errors import DivergenceError, FlexslewError, SimulationError
from flexslew.metrics import compute_metrics
from flexslew.model import FlexibleSpacecraft
from flexslew.reference import ReferenceModel
from flexslew.shaping import (SHAPERS, Shaper, design_robust, design_robust_modes,
                              insensitivity, parse, sensitivity, zvdn)
from flexslew.uncertainty import Uncertainty

#: Examples per test (FLEXSLEW_FUZZ_EXAMPLES scales a deeper run; CI keeps the default).
N_EXAMPLES = int(os.environ.get("FLEXSLEW_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck))
SLOW = settings(FUZZ, max_examples=max(1, N_EXAMPLES // 4))

# --------------------------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------------------------
NASTY_NUMBERS = [0.0, -0.0, -1.0, 1e-300, 5e-324, -5e-324, 1e-20, 1e300, 1.7e308, -1e300,
                 math.nan, math.inf, -math.inf, 10 ** 400, -(10 ** 400), np.float64(math.nan),
                 np.nextafter(1.0, 0.0), 1.0, 1e154, 1e-154]
NASTY_OTHER = [True, False, np.bool_(True), None, "", "abc", "nan", "1e999", [], [1.0, "x"],
               {"a": 1}, (None,), [[1.0, 2.0], [3.0]], np.array([1.0, 2.0]), object(),
               complex(1, 1), b"1"]
JUNK = st.one_of(st.sampled_from(NASTY_NUMBERS), st.sampled_from(NASTY_OTHER),
                 st.floats(allow_nan=True, allow_infinity=True),
                 st.integers(-10 ** 30, 10 ** 30), st.text(max_size=4),
                 st.lists(st.one_of(st.floats(), st.none(), st.booleans()), max_size=3))


def mix(valid):
    """Mostly valid values, often junk."""
    return st.one_of(valid, valid, JUNK)


def pos(lo=1e-3, hi=1e3):
    return st.floats(lo, hi)


# --------------------------------------------------------------------------------------------
# what is a valid value (None: either outcome is acceptable, e.g. the numeric string "2")
# --------------------------------------------------------------------------------------------
def _real(x):
    if isinstance(x, (bool, np.bool_)):
        return False
    if isinstance(x, str):
        try:
            return None if math.isfinite(float(x)) else False
        except ValueError:
            return False
    if isinstance(x, (int, np.integer)):
        return abs(x) < 1e308
    if isinstance(x, (float, np.floating)):
        return math.isfinite(x)
    return False


def real(lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    def ok(x):
        r = _real(x)
        if not r:
            return r
        v = float(x)
        good = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
        return None if (r is None and good) else good
    return ok


def integer(lo, hi):
    def ok(x):
        if isinstance(x, (bool, np.bool_)) or isinstance(x, str):
            return False
        if isinstance(x, (int, np.integer)):
            return lo <= x <= hi
        if isinstance(x, (float, np.floating)):
            return math.isfinite(x) and x == int(x) and lo <= x <= hi
        return False
    return ok


def boolean(x):
    return isinstance(x, (bool, np.bool_))


def vector(elem, length=None):
    def ok(x):
        if isinstance(x, (str, bytes, dict)) or x is None:
            return False
        if _real(x) is True:          # a scalar broadcasts where a vector is taken
            seq = [x]
        else:
            try:
                seq = list(x)
            except TypeError:
                return False
        if length is not None and len(seq) != length:
            return False
        res = [elem(v) for v in seq]
        if any(r is False for r in res):
            return False
        return None if any(r is None for r in res) else True
    return ok


def one_of_values(*values):
    return lambda x: isinstance(x, str) and x in values


def optional(pred):
    return lambda x: True if x is None else pred(x)


def validity(spec: dict, args: dict):
    """(invalid names, ambiguous) for the drawn ``args`` against ``spec`` (name -> predicate)."""
    bad, amb = [], False
    for name, pred in spec.items():
        if name not in args:
            continue
        r = pred(args[name])
        if r is False:
            bad.append(name)
        elif r is None:
            amb = True
    return bad, amb


# --------------------------------------------------------------------------------------------
# the classification of one call
# --------------------------------------------------------------------------------------------
TRACEBACK, SILENT, NONPHYSICAL, UNNAMED = ("traceback", "silent-accept", "non-physical",
                                           "message-unnamed")


def classify(call, spec, args, check, names=None):
    """Defect class of ``call(**args)`` (None: none) and a detail text.

    ``check(result)`` returns None when the result is physically meaningful, else a text.
    ``names``: words one of which an error message must contain (default: the argument names).
    """
    bad, amb = validity(spec, args)
    names = list(names or spec)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)   # an overflow is a defect too
            result = call(**args)
            problem = check(result)
    except FlexslewError as exc:
        msg = str(exc)
        if not any(n in msg for n in names):
            return UNNAMED, f"{type(exc).__name__}: {msg[:160]}"
        return None, ""
    except Exception as exc:  # noqa: BLE001 - any other exception is the defect under test
        return TRACEBACK, f"{type(exc).__name__}: {str(exc)[:160]}"
    if bad and not amb:
        return SILENT, f"accepted invalid {bad}"
    if problem:
        return NONPHYSICAL, problem
    return None, ""


def assert_ok(call, spec, args, check, names=None):
    cls, detail = classify(call, spec, args, check, names)
    assert cls is None, f"{cls}: {detail} for {args!r}"


# --------------------------------------------------------------------------------------------
# physical checks of results
# --------------------------------------------------------------------------------------------
def _finite(*arrays):
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


def check_plant(p):
    if not isinstance(p, FlexibleSpacecraft):
        return f"not a plant: {p!r}"
    if not _finite(p.M, p.C, p.K):
        return "plant matrices not finite"
    try:
        np.linalg.cholesky(p.M)
    except np.linalg.LinAlgError:
        return "M not positive definite"
    w = p.frequencies
    if p.n_modes and not (_finite(w) and np.all(w > 0)):
        return f"frequencies {w}"
    if not _finite(*p.state_space()):
        return "state space not finite"
    g = p.nominal_input_gain()
    if not (math.isfinite(g) and g > 0):
        return f"input gain {g}"
    wu, shapes = p.unconstrained_modes()
    if p.n_modes and not (_finite(wu, shapes) and np.all(wu > 0)):
        return f"unconstrained frequencies {wu}"
    return None


def check_plant_zoh(p):
    """The plant, and its sampled form at dt = 1e-3 s when dt is fine enough for it."""
    problem = check_plant(p)
    if problem:
        return problem
    try:
        z = modal_zoh(p, 1e-3)
    except SimulationError as exc:  # dt too coarse for the mode, or an overdamped mode: fine
        return None if ("dt" in str(exc) or "overdamped" in str(exc)) else str(exc)
    if not _finite(z.Phi, z.Gam, z.T, z.Q):
        return "ZOH not finite"
    return None


def check_shaper(s, positive=True, mode=None, zero=True):
    if not isinstance(s, Shaper):
        return f"not a shaper: {s!r}"
    t, a = s.times, s.amplitudes
    if not _finite(t, a):
        return "times/amplitudes not finite"
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        return f"times not sorted from 0: {t}"
    if abs(a.sum() - 1.0) > 1e-9:
        return f"amplitudes sum to {a.sum()}"
    if positive and np.any(a < 0):
        return f"negative amplitudes {a}"
    if mode is not None and zero:
        v = s.residual_vibration(*mode)
        if not v <= 1e-6:
            return f"residual {v} at the design mode {mode}"
    return None


PAPER = FlexibleSpacecraft.paper()
PAPER2 = FlexibleSpacecraft.paper(2)

# --------------------------------------------------------------------------------------------
# model
# --------------------------------------------------------------------------------------------
PLANT_SPEC = {"J": real(0, lo_open=True), "coupling": vector(real()),
              "frequencies": vector(real(0, lo_open=True)),
              "damping": optional(vector(real(0, 1, hi_open=True)))}


@st.composite
def plant_args(draw):
    n = draw(st.integers(0, 3))
    w = st.lists(st.floats(0.1, 200.0), min_size=n, max_size=n)
    d = st.lists(st.floats(0.0, 0.5), min_size=n, max_size=n)
    z = st.one_of(st.none(), st.floats(0.0, 0.3), st.lists(st.floats(0.0, 0.3), min_size=n,
                                                            max_size=n))
    return {"J": draw(mix(st.floats(10.0, 1e4))), "coupling": draw(mix(d)),
            "frequencies": draw(mix(w)), "damping": draw(mix(z))}


def _plant_call(J, coupling, frequencies, damping):
    # the length relation is a constraint between valid arguments: an error naming them is fine
    return FlexibleSpacecraft(J, coupling, frequencies, damping)


@FUZZ
@given(plant_args())
def test_fuzz_flexible_spacecraft(args):
    assert_ok(_plant_call, PLANT_SPEC, args, check_plant_zoh)


@FUZZ
@given(st.one_of(st.integers(-3, 8), JUNK))
def test_fuzz_paper(n):
    assert_ok(lambda n_modes: FlexibleSpacecraft.paper(n_modes), {"n_modes": integer(1, 5)},
              {"n_modes": n}, check_plant)


@FUZZ
@given(st.one_of(st.integers(-2, 7), JUNK))
def test_fuzz_truncated(n):
    assert_ok(lambda n_modes: PAPER.truncated(n_modes), {"n_modes": integer(0, 5)},
              {"n_modes": n}, check_plant)


PERTURB_SPEC = {"frequencies": optional(vector(real(0, lo_open=True), 5)),
                "damping": optional(vector(real(0, 1, hi_open=True))),
                "J": optional(real(0, lo_open=True)), "coupling": optional(vector(real(), 5)),
                "frequency_scale": optional(vector(real(0, lo_open=True))),
                "coupling_scale": optional(vector(real())),
                "J_scale": optional(real(0, lo_open=True))}


@st.composite
def perturb_args(draw):
    keys = draw(st.sets(st.sampled_from(sorted(PERTURB_SPEC)), min_size=1, max_size=3))
    valid = {"frequencies": st.lists(st.floats(1.0, 100.0), min_size=5, max_size=5),
             "damping": st.floats(0.0, 0.5), "J": st.floats(30.0, 100.0),
             "coupling": st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
             "frequency_scale": st.floats(0.5, 2.0), "coupling_scale": st.floats(0.5, 1.5),
             "J_scale": st.floats(0.9, 3.0)}
    return {k: draw(mix(valid[k])) for k in keys}


@FUZZ
@given(perturb_args())
def test_fuzz_perturbed(args):
    assert_ok(lambda **kw: PAPER.perturbed(**kw), PERTURB_SPEC, args, check_plant_zoh)


# --------------------------------------------------------------------------------------------
# appendage
# --------------------------------------------------------------------------------------------
APP_SPEC = {"length": real(0, lo_open=True), "mass_per_length": real(0, lo_open=True),
            "EI": real(0, lo_open=True), "tip_mass": real(0), "hub_radius": real(0),
            "kelvin_voigt": real(0)}


@st.composite
def appendage_args(draw):
    return {"length": draw(mix(pos(0.5, 5.0))), "mass_per_length": draw(mix(pos(0.1, 5.0))),
            "EI": draw(mix(pos(1.0, 100.0))), "tip_mass": draw(mix(st.floats(0.0, 2.0))),
            "hub_radius": draw(mix(st.floats(0.0, 1.0))),
            "kelvin_voigt": draw(mix(st.sampled_from([0.0, 1e-3])))}


@FUZZ
@given(appendage_args())
def test_fuzz_appendage(args):
    def check(a):
        return None if _finite(a.mass, a.frequency_scale) and a.frequency_scale > 0 else \
            f"mass {a.mass}, frequency scale {a.frequency_scale}"
    assert_ok(lambda **kw: Appendage(**kw), APP_SPEC, args, check)


FROM_SPEC = {"J_hub": real(0), "n_functions": integer(1, 60), "basis": one_of_values(
    "cantilever", "polynomial"), "n_modes": optional(integer(1, 60)),
    "damping": optional(vector(real(0, 1, hi_open=True))),
    "quadrature_points": optional(integer(1, 10_000))}


@st.composite
def from_args(draw):
    return {"J_hub": draw(mix(st.floats(0.0, 50.0))),
            "n_functions": draw(mix(st.integers(1, 8))),
            "basis": draw(mix(st.sampled_from(["cantilever", "polynomial"]))),
            "n_modes": draw(mix(st.one_of(st.none(), st.integers(1, 4)))),
            "damping": draw(mix(st.one_of(st.none(), st.floats(0.0, 0.1)))),
            "quadrature_points": draw(mix(st.one_of(st.none(), st.integers(20, 80))))}


@FUZZ
@given(from_args())
def test_fuzz_from_appendages(args):
    app = Appendage(2.0, 1.551, 9.18)
    assert_ok(lambda **kw: from_appendages(appendage=app, **kw), FROM_SPEC, args, check_plant,
              names=list(FROM_SPEC) + ["appendage"])


# --------------------------------------------------------------------------------------------
# reference model
# --------------------------------------------------------------------------------------------
REF_SPEC = {"target": real(), "bandwidth": real(0, lo_open=True),
            "damping": real(0, lo_open=True), "n_modes": integer(0, math.inf),
            "rigid": boolean, "kp": optional(real(0, lo_open=True)),
            "kd": optional(real(0, lo_open=True))}


@st.composite
def ref_args(draw):
    return {"target": draw(mix(st.floats(-3.0, 3.0))),
            "bandwidth": draw(mix(st.floats(0.01, 5.0))),
            "damping": draw(mix(st.floats(0.1, 2.0))),
            "n_modes": draw(mix(st.integers(0, 5))), "rigid": draw(mix(st.booleans())),
            "kp": draw(mix(st.one_of(st.none(), st.floats(0.1, 50.0)))),
            "kd": draw(mix(st.one_of(st.none(), st.floats(0.1, 50.0))))}


def _ref_check(r):
    kp, kd = r.gains(PAPER)
    if not (math.isfinite(kp) and math.isfinite(kd) and kp > 0 and kd > 0):
        return f"gains {kp}, {kd}"
    rs = np.full(201, r.target)
    tr = r.trajectory(PAPER, rs, 0.01)
    if not _finite(*tr.values()):
        return "trajectory not finite"
    return None


@FUZZ
@given(ref_args())
def test_fuzz_reference_model(args):
    assert_ok(lambda **kw: ReferenceModel(**kw), REF_SPEC, args, _ref_check,
              names=list(REF_SPEC) + ["dt"])


@FUZZ
@given(mix(st.floats(-180.0, 180.0)))
def test_fuzz_reference_degrees(x):
    assert_ok(lambda target_deg: ReferenceModel.degrees(target_deg),
              {"target_deg": real()}, {"target_deg": x}, _ref_check, names=["target"])


# --------------------------------------------------------------------------------------------
# actuator, sensors, disturbance, uncertainty
# --------------------------------------------------------------------------------------------
ACT_SPEC = {"torque_limit": real(0, lo_open=True), "u_min": optional(real(hi=0, hi_open=True)),
            "lag": real(0), "rate_limit": real(0)}


@st.composite
def act_args(draw):
    return {"torque_limit": draw(mix(st.floats(0.01, 10.0))),
            "u_min": draw(mix(st.one_of(st.none(), st.floats(-10.0, -0.01)))),
            "lag": draw(mix(st.floats(0.0, 1.0))), "rate_limit": draw(mix(st.floats(0.0, 100.0)))}


def _act_check(a):
    lo, hi = a.limits
    return None if _finite(lo, hi, a.lag, a.rate_limit) and lo < 0 < hi else f"limits {lo, hi}"


@FUZZ
@given(act_args())
def test_fuzz_actuator(args):
    assert_ok(lambda **kw: Actuator(**kw), ACT_SPEC, args, _act_check)


SENS_SPEC = {"theta_noise": real(0, math.pi), "rate_noise": real(0, 2 * math.pi)}


@FUZZ
@given(st.fixed_dictionaries({"theta_noise": mix(st.floats(0.0, 1e-2)),
                              "rate_noise": mix(st.floats(0.0, 1e-2))}))
def test_fuzz_sensors(args):
    # The documented bounds (actuator.py): an angle noise above pi rad or a rate noise above
    # 2 pi rad/s carries no information about a slew and is refused.
    assert_ok(lambda **kw: Sensors(**kw), SENS_SPEC, args,
              lambda s: None if _finite(s.theta_noise, s.rate_noise) else "noise not finite")


DIST_SPEC = {"kind": one_of_values("none", "gaussian", "constant", "sinusoid"),
             "amplitude": real(0), "hold": optional(real(0, lo_open=True)),
             "frequency": real(0), "phase": real()}


@st.composite
def dist_args(draw):
    return {"kind": draw(mix(st.sampled_from(["none", "gaussian", "constant", "sinusoid"]))),
            "amplitude": draw(mix(st.floats(0.0, 1.0))),
            "hold": draw(mix(st.one_of(st.none(), st.sampled_from([0.01, 0.05, 0.5, 100.0])))),
            "frequency": draw(mix(st.floats(0.0, 10.0))), "phase": draw(mix(st.floats(-4, 4)))}


def _dist_check(d):
    seq = d.sequence(200, 0.01, np.random.default_rng(1))
    return None if _finite(seq) else "sequence not finite"


@FUZZ
@given(dist_args())
def test_fuzz_disturbance(args):
    assert_ok(lambda **kw: Disturbance(**kw), DIST_SPEC, args, _dist_check,
              names=list(DIST_SPEC) + ["dt"])


UNC_SPEC = {"frequency_scale": vector(real(0, lo_open=True)),
            "damping_scale": vector(real(0, lo_open=True)),
            "J_scale": real(0, lo_open=True), "coupling_scale": vector(real(0, lo_open=True)),
            "input_gain": real(-1, 1, True, True), "input_gain_amplitude": real(0, 1, hi_open=True),
            "input_gain_frequency": real(0)}


@st.composite
def unc_args(draw):
    keys = draw(st.sets(st.sampled_from(sorted(UNC_SPEC)), min_size=1, max_size=3))
    valid = {"frequency_scale": st.one_of(st.floats(0.5, 2.0),
                                          st.lists(st.floats(0.5, 2.0), min_size=5, max_size=5)),
             "damping_scale": st.floats(0.5, 2.0), "J_scale": st.floats(0.9, 2.0),
             "coupling_scale": st.floats(0.5, 1.2), "input_gain": st.floats(-0.4, 0.4),
             "input_gain_amplitude": st.floats(0.0, 0.5),
             "input_gain_frequency": st.floats(0.0, 10.0)}
    return {k: draw(mix(valid[k])) for k in keys}


def _unc_check(u):
    problem = check_plant(u.true_plant(PAPER))
    if problem:
        return problem
    db = u.input_gain_sequence(200, 0.01)
    return None if _finite(db) and np.all(np.abs(db) < 1) else "D_B not finite or >= 1"


@FUZZ
@given(unc_args())
def test_fuzz_uncertainty(args):
    assert_ok(lambda **kw: Uncertainty(**kw), UNC_SPEC, args, _unc_check,
              names=list(UNC_SPEC) + ["D_B", "dt"])


# --------------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------------
@FUZZ
@given(mix(st.one_of(st.floats(0.0, 2.0), st.sampled_from([0.0, 1.0, 1.05, 1e300]))))
def test_fuzz_residual_after(x):
    # Decided in issue 9 (metrics.check_residual_after): residual_after must be finite and
    # >= 0; a window that starts after the run (1 s here) holds no sample and reports
    # residual_energy = NaN, never the peak of the whole run (E decreases from 1 to 0 here).
    th = np.linspace(0.0, 1.0, 11)
    E = np.linspace(1.0, 0.0, 11)

    def check(m):
        r = m["residual_energy"]
        if float(x) > 1.0 + 1e-9:
            return None if math.isnan(r) else f"window after the run gave {r}"
        k = math.ceil(float(x) / 0.1 - 1e-9)          # first sample in the window
        return None if r == pytest.approx(E[k]) else f"residual {r}, expected {E[k]}"
    assert_ok(lambda residual_after: compute_metrics(th, np.zeros(11), E, 0.1, 1.0, (-1, 1),
                                                     residual_after),
              {"residual_after": real(0)}, {"residual_after": x}, check)


# --------------------------------------------------------------------------------------------
# shaping
# --------------------------------------------------------------------------------------------
MODE_SPEC = {"omega": real(0, lo_open=True), "zeta": real(0, 1, hi_open=True)}


@st.composite
def design_args(draw):
    name = draw(st.sampled_from(sorted(SHAPERS)))
    d = SHAPERS[name]
    zhi = min(d.zeta_range[1], 0.99)
    args = {"omega": draw(mix(st.one_of(st.floats(0.05, 500.0),
                                        st.sampled_from([1e-300, 1e-20, 1e20, 1e300])))),
            "zeta": draw(mix(st.one_of(st.floats(0.0, zhi),
                                       st.sampled_from([0.0, np.nextafter(1.0, 0.0)]))))}
    if d.uses_vtol:
        args["vtol"] = draw(mix(st.one_of(st.floats(0.01, d.vtol_max),
                                          st.sampled_from([1e-300, 1e-20, d.vtol_max]))))
    return name, args


@FUZZ
@given(design_args())
def test_fuzz_shaper_designs(case):
    name, args = case
    d = SHAPERS[name]
    spec = dict(MODE_SPEC, zeta=real(0, d.zeta_range[1], hi_open=d.zeta_range[1] >= 1))
    if d.uses_vtol:
        spec["vtol"] = real(0, d.vtol_max, lo_open=True)

    def check(s):
        return check_shaper(s, d.positive, (args["omega"], args["zeta"]), d.zero_at_design)
    assert_ok(lambda **kw: d.design(**kw), spec, args, check)


@FUZZ
@given(mix(st.floats(0.1, 100.0)), mix(st.floats(0.0, 0.5)), mix(st.integers(0, 6)))
def test_fuzz_zvdn(omega, zeta, n):
    spec = dict(MODE_SPEC, n=integer(0, 40))
    assert_ok(lambda **kw: zvdn(**kw), spec, {"omega": omega, "zeta": zeta, "n": n},
              lambda s: check_shaper(s, True, (omega, zeta)))


SPEC_TEXT = st.one_of(
    st.builds(lambda k, w, z: f"{k}:{w}:{z}", st.sampled_from(sorted(SHAPERS) + ["zvd5", "none"]),
              st.sampled_from(["3.161", "1e-300", "1e308", "nan", "-1", "", "x", "1e999"]),
              st.sampled_from(["0.004", "0.9999999999999999", "1", "-0", "inf", "", "a"])),
    st.text(max_size=12), st.sampled_from(["", ":", "::", "zv:", "zv::", "zv:1:2:3", "none",
                                           "none:1", "ZVDD:3.161", " zv : 3 "]))


@FUZZ
@given(st.one_of(SPEC_TEXT, st.lists(SPEC_TEXT, max_size=3), JUNK),
       mix(st.floats(0.01, 0.1)))
def test_fuzz_parse(spec, vtol):
    def check(s):
        return check_shaper(s, positive=True)
    # the validity of a spec string is what parse decides (any outcome but a traceback or a
    # non-physical shaper is fine); vtol must be a ratio in (0, 1) whatever the types
    assert_ok(lambda **kw: parse(kw["spec"], vtol=kw["vtol"]),
              {"spec": lambda x: None, "vtol": real(0, 1, True, True)},
              {"spec": spec, "vtol": vtol}, check, names=["spec", "vtol", "OMEGA", "ZETA", "omega", "zeta", "n ="])


SHAPER_SPEC = {"times": vector(real(0)), "amplitudes": vector(real())}


@FUZZ
@given(st.fixed_dictionaries({"times": mix(st.sampled_from([[0.0], [0.0, 1.0], [0.0, 0.5, 1.0]])),
                              "amplitudes": mix(st.sampled_from([[1.0], [0.5, 0.5],
                                                                 [0.25, 0.5, 0.25]]))}))
def test_fuzz_shaper_constructor(args):
    assert_ok(lambda **kw: Shaper(**kw), SHAPER_SPEC, args,
              lambda s: check_shaper(s, positive=False), names=list(SHAPER_SPEC) + ["sum"])


GRID_SHAPERS = [parse("zvdd:3.161:0.004"), parse("ei:3.161:0.004"),
                parse(["zvdd:3.161:0.004", "zv:16.954:0.004"]), Shaper.unit()]


@FUZZ
@given(st.sampled_from(range(len(GRID_SHAPERS))),
       mix(st.one_of(st.sampled_from([1e-3, 0.01, 0.05, 0.3, 1e-300, 1e300]),
                     st.floats(1e-4, 0.2))))
def test_fuzz_on_grid(i, dt):
    s = GRID_SHAPERS[i]

    def check(g):
        problem = check_shaper(g, positive=False)
        if problem:
            return problem
        k = g.times / float(dt)
        if np.max(np.abs(k - np.rint(k))) > 1e-6:
            return "times off the grid"
        for m in s.modes:
            if g.residual_vibration(*m) > s.residual_vibration(*m) + 1e-8:
                return f"residual at {m} grew"
        return None
    assert_ok(lambda dt: s.on_grid(dt), {"dt": real(0, lo_open=True)}, {"dt": dt}, check)


@FUZZ
@given(st.fixed_dictionaries({"omegas": mix(st.lists(st.floats(0.0, 100.0), min_size=1,
                                                      max_size=5)),
                              "zeta": mix(st.floats(0.0, 0.9))}))
def test_fuzz_sensitivity(args):
    s = GRID_SHAPERS[0]

    def check(v):
        return None if _finite(v) and np.all((v >= 0) & (v <= 1 + 1e-12)) else f"V = {v}"
    assert_ok(lambda **kw: sensitivity(s, **kw),
              {"omegas": vector(real()), "zeta": real(0, 1, hi_open=True)}, args, check)


@SLOW
@given(st.fixed_dictionaries({"omega_design": mix(st.floats(2.5, 4.0)),
                              "zeta": mix(st.floats(0.0, 0.01)),
                              "vtol": mix(st.floats(0.01, 0.5))}))
def test_fuzz_insensitivity(args):
    s = GRID_SHAPERS[0]

    def check(band):
        lo, hi = band
        return None if 0 <= lo <= args["omega_design"] <= hi else f"band {band}"
    assert_ok(lambda **kw: insensitivity(s, **kw),
              {"omega_design": real(0, lo_open=True), "zeta": real(0, 1, hi_open=True),
               "vtol": real(0, 1, True, True)}, args, check)


@SLOW
@given(st.fixed_dictionaries({"omega": mix(st.floats(0.5, 50.0)), "zeta": mix(st.floats(0, 0.1)),
                              "freq_error": mix(st.floats(0.0, 0.3)),
                              "vtol": mix(st.floats(0.02, 0.2))}))
def test_fuzz_design_robust(args):
    def check(r):
        problem = check_shaper(r.shaper)
        if problem:
            return problem
        c = [x for x in r.candidates if x.name == r.choice][0]
        return None if c.worst_residual <= args["vtol"] * (1 + 1e-9) else "worst > vtol"
    spec = dict(MODE_SPEC, freq_error=real(0, 1, hi_open=True), vtol=real(0, 1, True, True))
    assert_ok(lambda **kw: design_robust(**kw), spec, args, check)


@SLOW
@given(mix(st.lists(st.tuples(st.floats(1.0, 20.0), st.floats(0.0, 0.05)), min_size=1,
                    max_size=2)),
       mix(st.floats(0.0, 0.2)))
def test_fuzz_design_robust_modes(modes, freq_error):
    def modes_ok(x):
        if isinstance(x, (str, bytes, dict)) or x is None or _real(x) is not False:
            return False
        try:
            items = list(x)
        except TypeError:
            return False
        if not items:
            return False
        for m in items:
            try:
                om, ze = m
            except (TypeError, ValueError):
                return False
            if not (MODE_SPEC["omega"](om) and MODE_SPEC["zeta"](ze)):
                return False
        return True
    spec = {"modes": modes_ok, "freq_error": vector(real(0, 1, hi_open=True))}
    assert_ok(lambda **kw: design_robust_modes(**kw), spec,
              {"modes": modes, "freq_error": freq_error}, lambda r: check_shaper(r.shaper))


# --------------------------------------------------------------------------------------------
# end to end: a short run of the default controller on fuzzed plants, actuators, disturbances
# --------------------------------------------------------------------------------------------
@st.composite
def e2e_args(draw):
    """Valid but extreme plants, actuators, disturbances (junk is fuzzed per constructor)."""
    n = draw(st.integers(1, 3))
    J = draw(st.one_of(st.floats(5.0, 500.0), st.sampled_from([1e-3, 1e8])))
    w = draw(st.lists(st.one_of(st.floats(0.5, 300.0), st.sampled_from([1e-6, 1e-3, 1e4])),
                      min_size=n, max_size=n))
    d = [x * math.sqrt(J / n) for x in draw(st.lists(st.floats(0.0, 0.9), min_size=n,
                                                     max_size=n))]
    z = draw(st.one_of(st.floats(0.0, 0.5), st.sampled_from([0.0, 0.999, np.nextafter(1, 0)])))
    act = {"torque_limit": draw(st.one_of(st.floats(0.01, 10.0), st.sampled_from([1e-6, 1e6]))),
           "u_min": draw(st.one_of(st.none(), st.floats(-10.0, -0.01))),
           "lag": draw(st.sampled_from([0.0, 1e-9, 0.05, 1.0, 1e6])),
           "rate_limit": draw(st.sampled_from([0.0, 1e-3, 10.0, 1e9]))}
    dist = {"kind": draw(st.sampled_from(["none", "gaussian", "constant", "sinusoid"])),
            "amplitude": draw(st.one_of(st.floats(0.0, 1.0), st.sampled_from([1e3, 1e30]))),
            "hold": draw(st.sampled_from([None, 0.01, 0.05, 100.0, 1e300])),
            "frequency": draw(st.one_of(st.floats(0.0, 10.0), st.sampled_from([1e6]))),
            "phase": draw(st.floats(-4.0, 4.0))}
    unc = {"frequency_scale": draw(st.one_of(st.floats(0.5, 2.0), st.sampled_from([1e-3, 1e3]))),
           "damping_scale": draw(st.floats(0.5, 2.0)), "J_scale": draw(st.floats(0.9, 2.0)),
           "input_gain_amplitude": draw(st.sampled_from([0.0, 0.5, 0.999]))}
    sens = {"theta_noise": draw(st.sampled_from([0.0, 1e-4, math.pi])),
            "rate_noise": draw(st.sampled_from([0.0, 1e-4, 2 * math.pi]))}
    return {"plant": (J, d, w, z), "actuator": act, "disturbance": dist, "uncertainty": unc,
            "sensors": sens}


def e2e_outcome(args):
    """Defect class of a 2 s run at dt = 0.01 s of the default VSOFC (None: none)."""
    try:
        plant = FlexibleSpacecraft(*args["plant"])
        act = Actuator(**args["actuator"])
        dist = Disturbance(**args["disturbance"])
        unc = Uncertainty(**args["uncertainty"])
        sens = Sensors(**args["sensors"])
    except FlexslewError:
        return None, ""             # construction is fuzzed above; here only runs matter
    except Exception as exc:  # noqa: BLE001
        return TRACEBACK, f"{type(exc).__name__}: {exc}"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            r = simulate(plant, VSOFC(), duration=2.0, dt=0.01, actuator=act,
                         disturbance=dist, uncertainty=unc, sensors=sens, seed=3,
                         residual_after=1.0)
            m = r.metrics()
    except DivergenceError as exc:
        return (None, "") if "diverged" in str(exc) else (UNNAMED, str(exc))
    except FlexslewError as exc:
        named = any(k in str(exc) for k in ("dt", "mode", "damping", "frequen", "J", "plant",
                                            "hold", "amplitude", "torque", "coupling",
                                            "uncertainty"))
        return (None, "") if named else (UNNAMED, str(exc))
    except Exception as exc:  # noqa: BLE001
        return TRACEBACK, f"{type(exc).__name__}: {str(exc)[:160]}"
    finite = [k for k in m if k not in ("settling_time_s", "pointing_rms_deg")]
    if not (all(math.isfinite(m[k]) for k in finite)
            and _finite(r.theta, r.torque, r.energy, r.q)):
        return NONPHYSICAL, f"metrics {m}"
    return None, ""


@settings(FUZZ, max_examples=max(1, N_EXAMPLES // 2))
@given(e2e_args())
def test_fuzz_simulate_end_to_end(args):
    cls, detail = e2e_outcome(args)
    assert cls is None, f"{cls}: {detail} for {args!r}"


# --------------------------------------------------------------------------------------------
# the examples of the red-team report, pinned
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("call", [
    lambda: ReferenceModel(bandwidth=1e200).trajectory(PAPER, np.ones(11), 0.01),
    lambda: ReferenceModel(damping=1e300).trajectory(PAPER, np.ones(11), 0.01),
    lambda: SHAPERS["ei"](3.161, 0.004, 1e-300),
    lambda: parse("zv:1e-320"),
    lambda: parse("zv:1e308"),
    lambda: Disturbance(kind=np.array(["none"])),
    lambda: FlexibleSpacecraft(1e300, [1e150], [1e200], 0.1),
    lambda: FlexibleSpacecraft.paper(True),
    lambda: FlexibleSpacecraft.paper(2.5),
    lambda: PAPER.truncated(True),
    lambda: ReferenceModel(rigid="false"),
    lambda: ReferenceModel(n_modes=True),
    lambda: Uncertainty(frequency_scale=True),
    lambda: Uncertainty(damping_scale=None),
    lambda: Uncertainty(frequency_scale="abc"),
    lambda: Uncertainty(damping_scale=300.0).true_plant(PAPER),
    lambda: Sensors(theta_noise=1e300),
    lambda: compute_metrics(np.ones(11), np.zeros(11), np.ones(11), 0.1, 1.0, (-1, 1), math.inf),
    lambda: from_appendages(10.0, Appendage(2.0, 1.5, 10.0), n_functions=10 ** 12),
])
def test_red_team_examples_raise_a_flexslew_error(call):
    with pytest.raises(FlexslewError):
        call()


def test_a_hold_longer_than_the_run_is_one_draw_held_throughout():
    # Red-team example: hold = 1e300 s used to try to repeat one draw 1e302 times. A hold at
    # least as long as the run is one N(0, 1) draw held over every sample: the first draw of
    # the same seeded stream, times the amplitude.
    d = Disturbance(kind="gaussian", amplitude=0.1, hold=1e300)
    seq = d.sequence(100, 0.01, np.random.default_rng(5))
    first = 0.1 * np.random.default_rng(5).standard_normal(1)[0]
    assert np.all(seq == seq[0]) and seq[0] == pytest.approx(first, rel=1e-15)
