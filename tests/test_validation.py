"""Validation at the library's edges and the numerically exact small-parameter forms (issue 9).

Independent truths: closed-form limits (a -> 0 of ``(e^{a dt} - 1)/a`` is ``dt``; a rigid
reference under tiny gains moves as ``kp r t^2 / (2 J)``), and high-precision evaluations done
here with Python's ``decimal`` (50 significant digits) -- no floating-point code of flexslew is
reused by the oracle.
"""

from __future__ import annotations

import math
import warnings
from decimal import Decimal, getcontext

import numpy as np
import pytest

from flexslew._validate import as_bool, as_float, as_int, as_vector
from flexslew.actuator import MAX_RATE_NOISE, MAX_THETA_NOISE, Sensors
from flexslew.discretise import _block_zoh, modal_zoh
from flexslew.disturbance import Disturbance
from flexslew.errors import (FlexslewError, ModelError, ShaperError, SimulationError)
from flexslew.metrics import check_residual_after, compute_metrics
from flexslew.model import FlexibleSpacecraft
from flexslew.reference import ReferenceModel
from flexslew.shaping import Shaper, parse, zv, zvd
from flexslew.shaping._core import damped_factor
from flexslew.uncertainty import Uncertainty

getcontext().prec = 50


# --------------------------------------------------------------------------------------------
# a high-precision oracle: complex phi1(z) = (e^z - 1) / z = sum z^k / (k + 1)! in Decimal
# --------------------------------------------------------------------------------------------
def _phi1_decimal(zr: float, zi: float) -> tuple[Decimal, Decimal]:
    zr, zi = Decimal(zr), Decimal(zi)
    term_r, term_i = Decimal(1), Decimal(0)       # z^k / (k + 1)!, k = 0
    sr, si = Decimal(0), Decimal(0)
    for k in range(200):
        sr += term_r
        si += term_i
        # next term: term * z / (k + 2)
        term_r, term_i = ((term_r * zr - term_i * zi) / (k + 2),
                          (term_r * zi + term_i * zr) / (k + 2))
        if abs(term_r) + abs(term_i) < Decimal(10) ** -45 * (abs(sr) + abs(si)):
            break
    return sr, si


def _gam_decimal(alpha, beta, g, dt):
    """``Gam = dt phi1(lambda dt) (g0 + i g1)``, ``lambda = alpha - i beta`` (see _block_zoh)."""
    pr, pi = _phi1_decimal(alpha * dt, -beta * dt)
    g0, g1, d = Decimal(g[0]), Decimal(g[1]), Decimal(dt)
    return np.array([float(d * (pr * g0 - pi * g1)), float(d * (pr * g1 + pi * g0))])


@pytest.mark.parametrize("omega", [0.0, 1e-300, 1e-150, 1e-20, 1e-8, 1e-4, 1e-2, 3.161, 150.0])
@pytest.mark.parametrize("zeta", [0.0, 0.004, 0.5])
@pytest.mark.parametrize("dt", [1e-3, 0.1])
def test_block_input_integral_matches_high_precision(omega, zeta, dt):
    # The block input vector is the rate form (e^{lambda dt} - 1)/lambda g: against the Decimal
    # series to 4 ulp-level relative error, including the limit lambda -> 0 (where it is dt g)
    # and tiny rates (1e-300) where alpha^2 + beta^2 underflows.
    if omega * dt >= math.pi:
        pytest.skip("beyond the Nyquist limit")
    alpha = -zeta * omega
    beta = omega * math.sqrt((1 - zeta) * (1 + zeta))
    g = np.array([0.37, -1.25])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        phi, gam = _block_zoh(alpha, beta, g, dt)
    ref = _gam_decimal(alpha, beta, g, dt)
    assert np.all(np.isfinite(phi)) and np.all(np.isfinite(gam))
    assert np.max(np.abs(gam - ref)) <= 1e-15 * np.max(np.abs(ref))
    if omega == 0.0:
        assert np.array_equal(gam, dt * g)                     # the exact limit
        assert np.array_equal(phi, [1.0, 0.0, -0.0, 1.0])


@pytest.mark.parametrize("omega", [1e-150, 1e-20, 1e-6])
def test_zoh_of_a_plant_with_a_tiny_frequency_is_finite_and_rigid_like(omega):
    # A mode of 1e-20 rad/s over dt = 0.01 s behaves as a second rigid body: its block is
    # Phi = I, Gam = dt g (to rounding), and the dense form equals the dense expm of the
    # physical plant, which for a near-zero frequency is the double-integrator step.
    plant = FlexibleSpacecraft(30.0, [2.0], [omega], 0.004)
    z = modal_zoh(plant, 0.01)
    assert all(np.all(np.isfinite(a)) for a in (z.Phi, z.Gam, z.T, z.Q))
    P, G = z.dense()
    n1 = 2
    # theta and q respond to a unit torque held dt as x = B dt^2/2, x' = B dt (M^-1 b)
    Mb = np.linalg.solve(plant.M, plant.b)
    assert np.allclose(G[:n1], Mb * 0.01 ** 2 / 2, rtol=1e-9, atol=1e-18)
    assert np.allclose(G[n1:], Mb * 0.01, rtol=1e-9, atol=1e-18)


def test_a_frequency_whose_square_underflows_is_refused_naming_it():
    with pytest.raises(ModelError, match=r"frequencies\[0\] = 1e-300"):
        FlexibleSpacecraft(30.0, [2.0], [1e-300], 0.0)
    with pytest.raises(ModelError, match=r"frequencies\[1\] = 1e\+200"):
        FlexibleSpacecraft(30.0, [2.0, 0.1], [3.0, 1e200], 0.0)


def test_huge_data_that_overflow_the_state_matrices_are_refused():
    # omega^2 = 1.44e308 is finite, but M^-1 K multiplies it by 1 / (1 - 0.25): overflow.
    with pytest.raises(ModelError, match="J = "):
        FlexibleSpacecraft(1.0, [0.5], [1.2e154], 0.1)
    # J = 1e-300: M is numerically singular, its computed inverse is not symmetric and
    # M^-1 K came out 0 where it is 1e440; refused rather than silently wrong
    with pytest.raises(ModelError, match="numerically singular"):
        FlexibleSpacecraft(1e-300, [1e-160], [1e150], 0.1)


# --------------------------------------------------------------------------------------------
# sqrt(1 - zeta^2) near zeta = 1
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.0, 0.004, 0.5, 0.9, 1 - 1e-10, np.nextafter(1.0, 0.0)])
def test_damped_factor_is_exact_to_rounding_up_to_one_ulp_below_one(zeta):
    z = Decimal(float(zeta))
    exact = ((1 - z) * (1 + z)).sqrt()
    got = Decimal(damped_factor(float(zeta)))
    assert abs(got - exact) <= Decimal(2.3e-16) * exact          # two ulp


def test_the_cancelling_form_was_wrong_near_one():
    # Why the factored form: 1 - zeta*zeta loses the digits that (1 - zeta)(1 + zeta) keeps.
    # Over 200 fixed draws of 1 - zeta in [1e-13, 1e-9]: the old form errs by more than 1e-12
    # (measured 2.5e-10 at worst), the new one stays within two ulp.
    zetas = 1 - 10 ** np.random.default_rng(1).uniform(-13, -9, 200)
    old, new = [], []
    for z in zetas:
        exact = float(((1 - Decimal(z)) * (1 + Decimal(z))).sqrt())
        old.append(abs(math.sqrt(1 - z * z) - exact) / exact)
        new.append(abs(damped_factor(z) - exact) / exact)
    assert max(old) > 1e-12 and max(new) <= 2.3e-16


@pytest.mark.parametrize("design", [zv, zvd])
def test_zv_family_one_ulp_below_critical_damping(design):
    # Eq. 8 at zeta -> 1: K = exp(-zeta pi / sqrt(1 - zeta^2)) -> 0, the sequence becomes one
    # impulse at 0 with vanishing followers; the times pi / omega_d are finite and the residual
    # at the design mode stays zero.
    zeta = float(np.nextafter(1.0, 0.0))
    s = design(3.0, zeta)
    assert np.all(np.isfinite(s.times)) and s.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
    assert s.residual_vibration(3.0, zeta) <= 1e-12


# --------------------------------------------------------------------------------------------
# the reference model: tiny rates against their limit, overflow named
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("bw", [1e-20, 1e-8])
def test_reference_under_tiny_gains_follows_the_small_time_limit(bw):
    # Rigid reference J th'' = kp (r - th) - kd th': for omega_r t << 1 it is th = r omega_r^2
    # t^2 / 2 to relative order omega_r t (here <= 1e-6).
    plant = FlexibleSpacecraft.paper()
    ref = ReferenceModel(target=1.0, bandwidth=bw, damping=0.9, rigid=True)
    tr = ref.trajectory(plant, np.ones(101), 0.01)
    t = np.arange(101) * 0.01
    expect = bw ** 2 * t ** 2 / 2
    assert np.allclose(tr["theta_m"][1:], expect[1:], rtol=1e-6, atol=0)


@pytest.mark.parametrize("kw, name", [({"bandwidth": 1e-300}, "bandwidth"),
                                      ({"bandwidth": 1e200}, "bandwidth"),
                                      ({"damping": 1e300, "bandwidth": 1e10}, "damping")])
def test_reference_gains_that_leave_the_float_range_name_the_input(kw, name):
    with pytest.raises(SimulationError, match=name):
        ReferenceModel(**kw).trajectory(FlexibleSpacecraft.paper(), np.ones(11), 0.01)


@pytest.mark.parametrize("bw, rigid", [(1e8, False), (1e10, False), (1e12, True)])
def test_a_reference_too_stiff_for_dt_is_refused(bw, rigid):
    # bandwidth 1e20 used to give theta_m ~ 1e-24 for a unit step (silently wrong): the
    # sampled law must keep the target at rest, Phi x* + Gam r = x*.
    with pytest.raises(SimulationError, match="too stiff"):
        ReferenceModel(target=1.0, bandwidth=bw, rigid=rigid).trajectory(
            FlexibleSpacecraft.paper(), np.ones(11), 0.01)
    # the same law sampled finely enough is accepted and settles on the target
    ok = ReferenceModel(target=1.0, bandwidth=1e3, rigid=rigid).trajectory(
        FlexibleSpacecraft.paper(), np.ones(11), 0.01)
    assert abs(ok["theta_m"][-1] - 1.0) < 1e-3


def test_reference_options_are_strict():
    for bad in ("false", 0, 1, None):
        with pytest.raises(SimulationError, match="rigid"):
            ReferenceModel(rigid=bad)
    for bad in (True, 2.5, "2"):
        with pytest.raises(SimulationError, match="n_modes"):
            ReferenceModel(n_modes=bad)


# --------------------------------------------------------------------------------------------
# decisions of issue 9: residual window, sensor-noise bounds, shaper longer than the run
# --------------------------------------------------------------------------------------------
def test_residual_window_after_the_run_is_nan_not_the_run_peak():
    th = np.ones(11)
    E = np.r_[5.0, np.zeros(10)]                 # the run's peak is at t = 0
    for r in (1.5, 1e300):
        m = compute_metrics(th, np.zeros(11), E, 0.1, 1.0, (-1, 1), r)
        assert math.isnan(m["residual_energy"]) and m["peak_energy"] == 5.0
    assert compute_metrics(th, np.zeros(11), E, 0.1, 1.0, (-1, 1), 0.0)["residual_energy"] == 5.0
    for bad in (math.inf, -1.0, math.nan, True, "x"):
        with pytest.raises(SimulationError, match="residual_after"):
            compute_metrics(th, np.zeros(11), E, 0.1, 1.0, (-1, 1), bad)
    # the engine's form: a start beyond the run is clamped to one sample after its end
    assert check_residual_after(1e300, 2.0, 0.01) == pytest.approx(2.01)
    assert check_residual_after(1.0, 2.0, 0.01) == 1.0


def test_sensor_noise_is_bounded_physically():
    Sensors(theta_noise=MAX_THETA_NOISE, rate_noise=MAX_RATE_NOISE)
    with pytest.raises(SimulationError, match="theta_noise = 10.0"):
        Sensors(theta_noise=10.0)                        # degrees for radians
    with pytest.raises(SimulationError, match="rate_noise"):
        Sensors(rate_noise=1e300)


def test_check_fits_refuses_a_shaper_longer_than_the_run():
    s = parse("zvdd:3.161:0.004")                        # last impulse at ~2.98 s
    assert s.check_fits(3.0) == pytest.approx(s.duration)
    with pytest.raises(ShaperError, match=r"duration = 2 s.*last impulse at 2\.98"):
        s.check_fits(2.0)
    # on the grid: the last impulse acts at sample round(t_N / dt)
    g = s.on_grid(0.01)
    g.check_fits(g.duration, dt=0.01)
    with pytest.raises(ShaperError, match="after the run ends"):
        g.check_fits(g.duration - 0.01, dt=0.01)
    Shaper.unit().check_fits(1e-3)


# --------------------------------------------------------------------------------------------
# the validators: no booleans, bytes or strings as numbers; wrong types never defaulted
# --------------------------------------------------------------------------------------------
def test_validators_refuse_lookalikes():
    for bad in (True, np.bool_(False), b"1", 1 + 0j, np.array([1.0])):
        with pytest.raises(FlexslewError, match="x"):
            as_float("x", bad)
    for bad in (True, [1.0, True], "1.0", b"1", None, [None], {"a": 1}, 10 ** 400, [1 + 1j]):
        with pytest.raises(FlexslewError, match="v"):
            as_vector("v", bad)
    for bad in (1, "true", None):
        with pytest.raises(FlexslewError, match="b"):
            as_bool("b", bad)
    with pytest.raises(FlexslewError, match="not text"):
        as_float("x", "2.5")                    # VSOFC(lam="0.6") is a caller's mistake
    assert as_int("n", 3.0) == 3 and as_float("x", "2.5", text=True) == 2.5   # text formats


@pytest.mark.parametrize("call, name", [
    (lambda: Disturbance(kind=np.array(["none"])), "kind"),
    (lambda: Disturbance(kind=None), "kind"),
    (lambda: Uncertainty(frequency_scale=None), "frequency_scale"),
    (lambda: Uncertainty(damping_scale=[]), "damping_scale"),
    (lambda: Uncertainty(coupling_scale=True), "coupling_scale"),
    (lambda: Uncertainty(damping_scale=300.0).true_plant(FlexibleSpacecraft.paper()),
     "damping_scale"),
    (lambda: Uncertainty(frequency_scale=[1.0, 2.0]).true_plant(FlexibleSpacecraft.paper()),
     "frequency_scale"),
    (lambda: FlexibleSpacecraft.paper().perturbed(J_scale=True), "J_scale"),
    (lambda: FlexibleSpacecraft.paper().perturbed(frequency_scale=1e308), "frequency_scale"),
    (lambda: FlexibleSpacecraft.paper(True), "n_modes"),
    (lambda: FlexibleSpacecraft.paper().truncated(1.5), "n_modes"),
    (lambda: parse(True), "spec"),
    (lambda: parse("zv:3.0", vtol="x"), "vtol"),
    (lambda: zv(1e-320), "omega"),
    (lambda: zv(1e20), "omega"),
    (lambda: Shaper([0.0], [1.0], modes=5), "modes"),
])
def test_wrong_inputs_raise_naming_the_argument(call, name):
    with pytest.raises(FlexslewError, match=name):
        call()


def test_disturbance_after_arithmetic():
    with pytest.raises(SimulationError, match="frequency"):
        Disturbance(kind="sinusoid", frequency=1e308).sequence(1000, 0.01, None)
    with pytest.raises(SimulationError, match="amplitude"):
        Disturbance(kind="gaussian", amplitude=1.7e308).sequence(1000, 0.01,
                                                                 np.random.default_rng(0))
    with pytest.raises(SimulationError, match="rng"):
        Disturbance.paper().sequence(10, 0.01, None)
