"""Strict inputs of the controllers and of ``simulate`` / ``simulate_batch`` (issue 9), and the
exact small-rate hold coefficients of the controller filters.

Truths: the error convention of docs/develop.md (a ``FlexslewError`` naming the field); the
limit ``(1 - exp(-a dt)) / a -> dt`` as ``a -> 0`` and a 400-digit evaluation with
``decimal``; the slow reference path, which integrates the filter states ``w`` and ``gamma`` by
DOP853 (no hold coefficients shared with the kernel).
"""

import decimal
import math

import numpy as np
import pytest

from flexslew import (Actuator, ControllerError, Disturbance, FlexibleSpacecraft, PIDAntiWindup,
                      ReferenceModel, Sample, Sensors, SimulationError, Uncertainty, VSOFC,
                      simulate, simulate_batch)
from flexslew.controllers.base import MAX_AMPLIFICATION, MAX_PARAM
from flexslew.engine_reference import simulate_reference
from flexslew.shaping import parse

PLANT = FlexibleSpacecraft.paper()
NO_DIST = Disturbance.none()
REF = ReferenceModel(bandwidth=0.3, damping=1.0)
VS = dict(lam=0.6, lam0=1.0, delta_bar=0.004, eta=0.004, delta_B=0.6, sigma=0.5, beta=20.0)


# --- controllers: booleans, strings, magnitudes ---------------------------------------------------
@pytest.mark.parametrize("cls, name", [(VSOFC, "compensator"), (VSOFC, "feedforward"),
                                       (PIDAntiWindup, "anti_windup")])
@pytest.mark.parametrize("value", ["false", "true", 0, 1, None, 0.0, [True]])
def test_controller_switches_take_only_booleans(cls, name, value):
    # 0.1.0 read VSOFC(compensator="false") as True (a non-empty string)
    with pytest.raises(ControllerError, match=rf"^{name} = .*must be true or false"):
        cls(**{name: value})


@pytest.mark.parametrize("cls, name", [(VSOFC, "compensator"), (VSOFC, "feedforward"),
                                       (PIDAntiWindup, "anti_windup")])
def test_controller_switches_accept_numpy_booleans(cls, name):
    assert getattr(cls(**{name: np.bool_(False)}), name) is False
    assert getattr(cls(**{name: np.bool_(True)}), name) is True


@pytest.mark.parametrize("value", [1, None, ["sign"], b"sign", "Sign"])
def test_switching_is_a_string_option(value):
    with pytest.raises(ControllerError, match=r"^switching = .*must be 'sign' or 'tanh'"):
        VSOFC(switching=value)


@pytest.mark.parametrize("cls, kw", [
    (VSOFC, dict(lam=10 ** 400)),                 # an int that no float holds
    (VSOFC, dict(lam=True)),                      # a boolean is not a number
    (VSOFC, dict(beta=1e200)),                    # beta z overflows for |z| > 1e108
    (VSOFC, dict(sigma=1e300)),
    (VSOFC, dict(lam0=2e100)),
    (VSOFC, dict(Pi=1e150)),
    (VSOFC, dict(H=-1e200)),
    (VSOFC, dict(eta=1e308)),                     # delta_bar + eta would overflow
    (PIDAntiWindup, dict(kp=1e101)),
    (PIDAntiWindup, dict(kd=10 ** 309)),
    (PIDAntiWindup, dict(ki=False)),
])
def test_controller_magnitudes_bounded(cls, kw):
    # Truth: MAX_PARAM = 1e100 (controllers/base.py): a product of three parameters stays finite.
    (name, _), = kw.items()
    with pytest.raises(ControllerError, match=rf"^{name} = "):
        cls(**kw)


def test_largest_allowed_parameters_keep_every_product_finite():
    c = VSOFC(lam=MAX_PARAM, beta=MAX_PARAM, Pi=MAX_PARAM, H=MAX_PARAM, delta_bar=MAX_PARAM,
              eta=MAX_PARAM, delta_B=1 - 1 / MAX_AMPLIFICATION)
    # the largest constant the law forms: (delta_bar + eta) / (1 - delta_B) / b_hat
    assert math.isfinite(c.gain() / PLANT.nominal_input_gain())
    assert math.isfinite(c.Pi * c.H * c.beta)


@pytest.mark.parametrize("dB", [np.nextafter(1.0, 0.0), 1 - 1e-9, 1 - 0.99e-6])
def test_delta_b_next_to_one_refused(dB):
    # Truth: 1 / (1 - delta_B) <= MAX_AMPLIFICATION = 1e6; one ulp below 1 it is 9e15.
    with pytest.raises(ControllerError, match=r"^delta_B = .*must be <= 1 - 1e-06"):
        VSOFC(delta_B=dB)
    VSOFC(delta_B=1 - 1e-6)                           # the bound itself is accepted


@pytest.mark.parametrize("tt", [1e-101, 5e-324])
def test_tracking_time_whose_reciprocal_overflows_refused(tt):
    with pytest.raises(ControllerError, match=r"^tracking_time = .*must be >= 1e-100"):
        PIDAntiWindup(tracking_time=tt)


# --- simulate / simulate_batch arguments ----------------------------------------------------------
def _sim(**kw):
    args = dict(duration=0.05, dt=1e-3)
    args.update(kw)
    return simulate(PLANT, PIDAntiWindup(), **args)


@pytest.mark.parametrize("seed", [-1, 10 ** 5000, True, 2 ** 63, 1.5, "1", None, float("nan")],
                         ids=["neg", "5000digits", "bool", "2**63", "1.5", "str", "None", "nan"])
def test_bad_seed(seed):
    with pytest.raises(SimulationError, match=r"^seed = .*(integer|must be)"):
        _sim(seed=seed)
    with pytest.raises(SimulationError, match=r"^seed = "):
        Sample(seed=seed)


def test_largest_seed_runs_and_is_stored():
    assert _sim(seed=2 ** 63 - 1).seed == 2 ** 63 - 1
    assert _sim(seed=np.int64(5)).seed == 5


@pytest.mark.parametrize("shaper", ["zv:3", 3, ["zv:3"], (0.0, 1.0)])
def test_shaper_of_wrong_type_names_shaper_and_the_fix(shaper):
    with pytest.raises(SimulationError, match=r"^shaper = .*flexslew\.shaping\.Shaper.*"
                                              r"flexslew\.shaping\.parse"):
        _sim(shaper=shaper)
    with pytest.raises(SimulationError, match=r"^shaper = "):
        simulate_batch(PLANT, PIDAntiWindup(), [Sample()], duration=0.05, dt=1e-3,
                       shaper=shaper)


def test_string_shaper_fix_is_the_parse_call():
    with pytest.raises(SimulationError, match=r"parse\('zv:3'\)"):
        _sim(shaper="zv:3")
    _sim(shaper=parse("zv:3"))                        # the fix works


@pytest.mark.parametrize("name, cls", [("actuator", Actuator), ("disturbance", Disturbance),
                                       ("uncertainty", Uncertainty), ("sensors", Sensors)])
@pytest.mark.parametrize("value", [0, False, "", "x", [], 0.5])
def test_falsy_or_wrong_parts_are_refused_not_replaced(name, cls, value):
    # 0.1.0: `actuator or Actuator()` silently replaced actuator=0 by the default
    with pytest.raises(SimulationError, match=rf"^{name} = .*must be a flexslew\.{cls.__name__}"):
        _sim(**{name: value})
    with pytest.raises(SimulationError, match=rf"^{name} = "):
        Sample(**{name: value})


def test_none_parts_are_the_defaults():
    assert Sample(actuator=None, disturbance=None, uncertainty=None, sensors=None) == Sample()


@pytest.mark.parametrize("value", ["x", 0, 1.0, ReferenceModel])
def test_reference_of_wrong_type(value):
    with pytest.raises(SimulationError, match=r"^reference = .*must be a flexslew\.ReferenceModel"):
        _sim(reference=value)


@pytest.mark.parametrize("value", ["x", 0, object()])
def test_batch_reference_of_wrong_type(value):
    # the batch's metrics target is read from the reference only after _run has checked it
    with pytest.raises(SimulationError, match=r"^reference = .*must be a flexslew\.ReferenceModel"):
        simulate_batch(FlexibleSpacecraft.paper(), PIDAntiWindup(), [Sample(seed=1), Sample(seed=2)],
                       reference=value, duration=0.1, dt=1e-3)


@pytest.mark.parametrize("samples, match", [
    ([0], r"^samples\[0\] = 0: must be a flexslew\.Sample"),
    ([Sample(), "x"], r"^samples\[1\] = 'x'"),
    (Sample(), r"^samples = .*wrap one sample in a list"),
    (3, r"^samples = 3"),
])
def test_batch_samples_checked(samples, match):
    with pytest.raises(SimulationError, match=match):
        simulate_batch(PLANT, PIDAntiWindup(), samples, duration=0.05, dt=1e-3)


@pytest.mark.parametrize("value, match", [
    (float("inf"), r"must be finite"), (float("nan"), r"must be finite"),
    (-1.0, r"must be >= 0"), (0.06, r"must be <= duration = 0\.05 s"), (True, r"boolean"),
    ("soon", r"must be a real number"), ([1.0], r"must be a real number"),
])
def test_residual_after_checked(value, match):
    with pytest.raises(SimulationError, match=r"^residual_after = .*" + match):
        _sim(residual_after=value)
    with pytest.raises(SimulationError, match=r"^residual_after = "):
        simulate_batch(PLANT, PIDAntiWindup(), [Sample()], duration=0.05, dt=1e-3,
                       residual_after=value)


def test_residual_after_inside_the_run_and_default():
    # Truth: residual_energy = max E over t >= residual_after (metrics.py)
    r = _sim(residual_after=0.02)
    assert r.metrics()["residual_energy"] == pytest.approx(float(np.max(r.energy[20:])), rel=0,
                                                           abs=0)
    # the default window (30 s) lies beyond a 0.05 s run: no window, NaN, as documented
    assert math.isnan(_sim().metrics()["residual_energy"])


# --- hold coefficients: the small-rate limit -----------------------------------------------------
@pytest.mark.parametrize("a", [1e-300, 1e-20, 1e-12, 1e-8, 1e-3, 0.5, 1.0, 7.0, 1e3, 1e100])
@pytest.mark.parametrize("dt", [1e-3, 0.05])
def test_hold_coefficients_against_decimal(a, dt):
    # Truth: (exp(-a dt), (1 - exp(-a dt)) / a) in 400-digit decimal arithmetic (enough for
    # 1 - exp(-1e-303) to keep 90 digits), rounded once to float.
    from flexslew._kernels import hold_coefficients
    ctx = decimal.Context(prec=400)
    A, D = decimal.Decimal(a), decimal.Decimal(dt)      # the exact binary values
    ex = ctx.exp(ctx.minus(ctx.multiply(A, D)))
    e_exact = float(ex)
    c_exact = float(ctx.divide(ctx.subtract(decimal.Decimal(1), ex), A))
    e, c = hold_coefficients(a, dt)
    # a dt rounds to float once (relative 1.1e-16); exp amplifies that by its condition number
    # a dt, so the tolerance is a few ulp times (1 + a dt)
    tol = 4e-16 * (1.0 + a * dt)
    assert e == pytest.approx(e_exact, rel=tol, abs=0)
    assert c == pytest.approx(c_exact, rel=tol, abs=0)


@pytest.mark.parametrize("a", [1e-300, 1e-20])
def test_hold_coefficient_limit_is_dt(a):
    # Truth: lim_{a->0} (1 - exp(-a dt)) / a = dt (first-order Taylor; the error is a dt^2 / 2,
    # below one ulp of dt here). The 0.1.0 form (1 - exp(-a dt)) / a gave 0.
    from flexslew._kernels import hold_coefficients
    assert hold_coefficients(a, 1e-3) == (1.0, 1e-3)
    assert (1.0 - math.exp(-a * 1e-3)) / a == 0.0             # what 0.1.0 computed


@pytest.mark.parametrize("sigma", [1e-300, 1e-20])
def test_tiny_sigma_compensator_still_acts(sigma):
    # Truth (i): gamma' = b_hat (T - u_c) as sigma -> 0: gamma is the running sum
    # sum_j dt b_hat (T_j - u_j), nonzero once the wheel saturates (0.1.0: gamma stayed 0).
    # Truth (ii): the reference path integrating gamma by DOP853 (no shared coefficient).
    dt = 1e-3
    c = VSOFC(**{**VS, "sigma": sigma}, compensator=True, switching="tanh")
    kw = dict(reference=REF, duration=2.0, dt=dt, disturbance=NO_DIST)
    r = simulate(PLANT, c, **kw)
    b_hat = PLANT.nominal_input_gain()
    sat = r.torque != r.torque_command
    assert sat.sum() > 100                                    # the wheel saturates
    assert np.max(np.abs(r.gamma)) > 1e-3
    running = np.concatenate([[0.0], np.cumsum(dt * b_hat * (r.torque - r.torque_command))[:-1]])
    np.testing.assert_allclose(r.gamma, running, rtol=1e-12, atol=1e-15)
    ref = simulate_reference(PLANT, c, mode="sampled", **kw)
    assert float(np.max(np.abs(r.gamma - ref.gamma))) <= 1e-9
    assert float(np.max(np.abs(r.theta - ref.theta))) <= 1e-9


@pytest.mark.parametrize("lam0", [1e-300, 1e-20])
def test_tiny_lam0_bounding_filter_still_integrates(lam0):
    # Truth: the reference path integrating w' = -lam0 w + a|S| + d* by DOP853; with lam0 -> 0
    # w grows like d* t and raises the switching gain k = (H w + ...) / (1 - delta_B). The 0.1.0
    # coefficient (1 - exp(-lam0 dt)) / lam0 = 0 froze w at w0.
    c = VSOFC(**{**VS, "lam0": lam0}, d_star=0.05, H=0.5, switching="tanh")
    kw = dict(reference=REF, duration=2.0, dt=1e-3, disturbance=NO_DIST)
    r = simulate(PLANT, c, **kw)
    ref = simulate_reference(PLANT, c, mode="sampled", **kw)
    frozen = simulate(PLANT, VSOFC(**VS, switching="tanh"), **kw)   # w = 0: k constant
    # w acts: u_c = T_m - k tanh(beta S) / b_hat, k grows by H d* t / (1 - delta_B) = 0.125 t
    assert float(np.max(np.abs(r.torque_command - frozen.torque_command))) > 1.0
    assert float(np.max(np.abs(r.theta - ref.theta))) <= 1e-9
    assert float(np.max(np.abs(r.torque_command - ref.torque_command))) <= 1e-9


def test_a_run_shorter_than_its_shaper_is_said():
    # Truth: the paper's shaper issues its last impulse at 3.17 s (its duration); a 2 s run would
    # command only part of the slew (issue 9: "a shaper longer than the run ... no warning").
    from flexslew import FlexibleSpacecraft, VSOFC, simulate
    import warnings

    from flexslew.errors import ShortRunWarning
    from flexslew.shaping import paper_shaper
    sh = paper_shaper()
    with pytest.warns(ShortRunWarning, match="after the run ends"):
        simulate(FlexibleSpacecraft.paper(), VSOFC(), shaper=sh, duration=2.0, dt=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ShortRunWarning)
        r = simulate(FlexibleSpacecraft.paper(), VSOFC(), shaper=sh, duration=4.0, dt=0.01)
    assert r.command[-1] == pytest.approx(r.reference.target, rel=1e-12)


def test_a_subnormal_dt_is_refused_not_an_overflow():
    # Found by the keyword fuzz: dt = 5e-324 made duration / dt infinite and int() overflowed.
    from flexslew.engine import steps_for
    with pytest.raises(SimulationError, match="samples: more than"):
        steps_for(60.0, 5e-324)
