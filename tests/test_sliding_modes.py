"""The sliding-mode variants: VSOFC's boundary layer ``sat(S / phi)`` and the super-twisting
algorithm (controllers/sliding_modes.py), each with the saturation compensator on and off."""

import math

import numpy as np
import pytest

from flexslew import (Actuator, ControllerError, Disturbance, FlexibleSpacecraft, ReferenceModel, Sample,
                      Uncertainty, VSOFC, simulate)
from flexslew.actuator import Sensors
from flexslew.controllers import REGISTRY, SuperTwisting, get, levant_gains
from flexslew.engine import _run
from flexslew.engine_reference import simulate_reference
from flexslew.shaping import paper_shaper

PLANT = FlexibleSpacecraft.paper()
REF = ReferenceModel(bandwidth=0.3, damping=1.0)
VS = dict(lam=0.6, lam0=1.0, delta_bar=0.004, eta=0.004, delta_B=0.6, sigma=0.5)

LAWS = {
    "sat_sc": VSOFC(**VS, switching="sat", phi=0.02, compensator=True, a=0.2, d_star=0.01,
                    H=0.1, w0=0.05),
    "sat_nosc": VSOFC(**VS, switching="sat", phi=0.02),
    "sat_nosc_noff": VSOFC(**{**VS, "eta": 0.04}, switching="sat", phi=0.02, feedforward=False),
    "sta_sc": SuperTwisting(k1=0.5, k2=0.005, compensator=True),
    "sta_nosc": SuperTwisting(k1=0.5, k2=0.005),
    "sta_sc_noff": SuperTwisting(k1=0.5, k2=0.005, compensator=True, feedforward=False,
                                 v0=1e-3),
}
ACTUATORS = {
    "saturation": Actuator(),
    "asymmetric": Actuator(torque_limit=0.3, u_min=-0.2),
    "rate_limit": Actuator(rate_limit=0.8),
    "lag": Actuator(lag=0.05),
    "rate_and_lag": Actuator(rate_limit=0.8, lag=0.05),
}


def test_registered_and_parameters():
    assert get("super_twisting") is SuperTwisting and REGISTRY["vsofc"] is VSOFC
    for c in LAWS.values():
        assert type(c)(**c.parameters()) == c
    assert VSOFC(switching="sat").name == "VSOFC (sat)"
    assert SuperTwisting(compensator=True).name == "STA + SC"


@pytest.mark.parametrize("make, match", [
    (lambda: VSOFC(switching="sat", phi=0.0), r"phi = 0\.0: must be > 0"),
    (lambda: VSOFC(switching="sta"), r"switching = 'sta': must be 'sign' or 'tanh' or 'sat'"),
    (lambda: SuperTwisting(k1=0.0), r"k1 = 0\.0: must be > 0"),
    (lambda: SuperTwisting(k2=-1.0), r"k2 = -1\.0: must be > 0"),
    (lambda: SuperTwisting(sigma=float("nan")), r"sigma = nan: must be finite"),
    (lambda: SuperTwisting(compensator="yes"), r"compensator"),
    (lambda: levant_gains(0.0), r"C = 0\.0: must be > 0"),
    (lambda: levant_gains(1.0, 1.0), r"delta_B = 1\.0: must satisfy"),
])
def test_bad_parameters_name_the_field(make, match):
    with pytest.raises(ControllerError, match=match):
        make()


@pytest.mark.parametrize("C, dB", [(1e-4, 0.0), (0.0333, 0.6), (2.0, 0.3)])
def test_levant_gains_meet_the_sufficient_conditions(C, dB):
    # Truth: Levant (1993): k2 > C / G_m, k1^2 >= 4 C G_M (k2 + C) / (G_m^2 (G_m k2 - C)).
    k1, k2 = levant_gains(C, dB)
    gm, gM = 1 - dB, 1 + dB
    assert k2 > C / gm
    assert k1 ** 2 >= 4 * C * gM * (k2 + C) / (gm ** 2 * (gm * k2 - C)) * (1 - 1e-12)


def test_sat_is_linear_inside_the_layer_and_sign_outside():
    # Truth: sat(z / phi) = z / phi for |z| <= phi, sign(z) beyond; k = (delta_bar + eta) / (1 -
    # delta_B) with H = Pi = 0; no compensator, no feedforward: u_c = -k sat(S / phi) / b_hat.
    from flexslew.controllers import Signals
    c = VSOFC(**VS, switching="sat", phi=0.1, feedforward=False)
    k = (0.004 + 0.004) / 0.4
    for S, sw in [(0.05, 0.5), (-0.02, -0.2), (0.3, 1.0), (-5.0, -1.0), (0.0, 0.0)]:
        sig = Signals(np.array([0.0, S]), 0.0, 0.0, 0.0, 0.0)      # e = 0: S = e'
        uc, (Sv, g, _w) = c.output(c.initial_state(), sig, 0.5, 1e-3)
        assert Sv == S and g == 0.0
        assert uc == pytest.approx(-k * sw / 0.5, rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("actuator", list(ACTUATORS), ids=list(ACTUATORS))
@pytest.mark.parametrize("law", list(LAWS), ids=list(LAWS))
def test_single_run_is_its_batch_row(law, actuator):
    # Truth: the single and batch loop forms call the same inlined law (_kernels._control /
    # _update / _switch): every series of a single run equals its batch row bit for bit; the
    # batch mixes sensor noise and D_B(t) on and off. (Same matrix as tests/test_engine.py.)
    c, act = LAWS[law], ACTUATORS[actuator]
    noisy = Sensors(theta_noise=1e-4, rate_noise=1e-4)
    samples = [Sample(seed=1, actuator=act),
               Sample(seed=2, actuator=act, sensors=noisy),
               Sample(seed=3, actuator=act, uncertainty=Uncertainty.paper()),
               Sample(seed=4, actuator=act, sensors=noisy, uncertainty=Uncertainty.paper())]
    kw = dict(reference=REF, shaper=paper_shaper(), duration=3.0, dt=1e-3)
    batch = _run(PLANT, c, samples, record_xi=False, **kw)
    assert np.all(batch["status"] == -1)
    saturated = False
    for j, s in enumerate(samples):
        one = _run(PLANT, c, [s], record_xi=False, **kw)
        rec = simulate(PLANT, c, uncertainty=s.uncertainty, actuator=s.actuator,
                       sensors=s.sensors, seed=s.seed, **kw)
        series = dict(theta=rec.theta, theta_rate=rec.theta_rate,
                      torque_command=rec.torque_command, torque=rec.torque, S=rec.S,
                      gamma=rec.gamma, energy=rec.energy)
        for (name, single), b, o in zip(series.items(), batch["outs"], one["outs"]):
            assert np.array_equal(single, b[:, j], equal_nan=True), (name, j)
            assert np.array_equal(single, o[:, 0], equal_nan=True), (name, j)
        assert list(rec.channels) == list(batch["channels"]) == list(c.channels)
        for name, single in rec.channels.items():
            assert np.array_equal(single, batch["channels"][name][:, j], equal_nan=True)
            assert np.array_equal(single, one["channels"][name][:, 0], equal_nan=True)
        saturated |= bool(np.any(rec.torque != rec.torque_command))
    assert saturated


@pytest.mark.parametrize("law", list(LAWS), ids=list(LAWS))
def test_python_step_is_the_compiled_law(law):
    # Truth: the controller's own protocol step fed what the compiled loop recorded (open loop,
    # so a rounding difference cannot grow through the plant) gives the kernel's command and
    # channels at every sample, to 1e-12 of the command's scale.
    from replay import replay          # tests/replay.py
    c = LAWS[law]
    dt = 1e-3
    r = simulate(PLANT, c, reference=REF, duration=4.0, dt=dt, actuator=Actuator(rate_limit=1.0),
                 uncertainty=Uncertainty.paper(), seed=2)
    uc, chs = replay(c, r, PLANT.nominal_input_gain(), dt)
    rec = np.array(chs, dtype=float).reshape(r.t.size, 3)
    assert np.any(r.torque != r.torque_command)
    scale = np.max(np.abs(r.torque_command))
    np.testing.assert_allclose(uc, r.torque_command, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(rec[:, 0], r.S, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec[:, 1], r.gamma, rtol=0, atol=1e-12)
    third = "v" if isinstance(c, SuperTwisting) else "w"
    assert list(r.channels) == list(c.channels) == ["S", "gamma", third]
    for i, name in enumerate(c.channels):          # every channel, by name
        np.testing.assert_allclose(rec[:, i], r.channels[name], rtol=0, atol=1e-12, err_msg=name)
    if isinstance(c, SuperTwisting):
        assert np.ptp(r.channels["v"]) > 0            # the integral term moves


@pytest.mark.parametrize("law", ["sat_sc", "sat_nosc", "sta_sc", "sta_nosc"])
def test_matches_sampled_reference_path(law):
    # Truth: engine_reference (DOP853 between samples, rtol 1e-12): its own VSOFC formula for the
    # boundary layer; the super-twisting controller through its own Python step (output, update).
    c = LAWS[law]
    kw = dict(reference=REF, shaper=paper_shaper(), duration=3.0, dt=1e-3,
              uncertainty=Uncertainty.paper(), disturbance=Disturbance.paper(), seed=7)
    r = simulate(PLANT, c, **kw)
    ref = simulate_reference(PLANT, c, mode="sampled", **kw)
    assert np.max(np.abs(r.torque)) == pytest.approx(0.5)          # the limit is exercised
    for name in ("theta", "theta_rate", "q", "torque", "S", "gamma", "energy"):
        a, b = getattr(r, name), getattr(ref, name)
        assert float(np.max(np.abs(a - b))) <= 1e-9, name


def test_sat_continuous_reference_accepted():
    # sat is continuous: the continuous-time reference path runs it (sign is refused there).
    c = VSOFC(**VS, switching="sat", phi=0.02, compensator=True)
    r = simulate_reference(PLANT, c, reference=REF, duration=0.5, dt=1e-3, mode="continuous")
    assert np.all(np.isfinite(r.theta))
    with pytest.raises(Exception, match="switching = 'tanh' or 'sat'"):
        simulate_reference(PLANT, VSOFC(**VS), reference=REF, duration=0.5, dt=1e-3,
                           mode="continuous")
    assert math.isfinite(r.theta[-1])
