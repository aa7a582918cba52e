"""Tests of ``flexslew.controllers.LTIController``: python-control systems run in the compiled loop.

Truths: python-control's own simulation (``interconnect`` + ``forced_response``) of the same
discretised loop on the unsaturated plant; the controller's protocol step (Python) replayed on
the recorded signals; the definition of conditional integration; the error conventions.
"""

import numpy as np
import pytest

control = pytest.importorskip("control")

from flexslew import (Actuator, ControllerError, Disturbance, FlexibleSpacecraft,  # noqa: E402
                      ReferenceModel, Sample, Uncertainty, simulate, simulate_batch)
from flexslew.controllers import LTIController, lead_lag, lqr_rigid, pd_notch  # noqa: E402
from replay import replay  # noqa: E402  (tests/replay.py)

PLANT = FlexibleSpacecraft.paper()
NO_DIST = Disturbance.none()
BIG = Actuator(torque_limit=1e6)
REF = ReferenceModel(bandwidth=0.3, damping=1.0)
DT = 1e-3


def _pi_d(ki=0.02, kp=1.6, kd=11.0):
    """PI on e plus D on e': K(s) = [kp + ki / s, kd] (an integrator, for anti-windup)."""
    return control.ss([[0.0]], [[ki, 0.0]], [[1.0]], [[kp, kd]])


DESIGNS = {
    "pd_notch_tustin": lambda: pd_notch(PLANT),
    "pd_notch_zoh": lambda: pd_notch(PLANT, method="zoh"),
    "lead_lag": lambda: lead_lag(PLANT),
    "lqr_rigid": lambda: lqr_rigid(PLANT),
    "pi_d_no_ff": lambda: LTIController(_pi_d(), feedforward=False),
    "discrete_given": lambda: LTIController(control.c2d(_pi_d(), DT, "tustin")),
}


def _python_control_loop(c: LTIController, r):
    """The sampled loop built and simulated by python-control alone."""
    P = control.c2d(PLANT.to_control(), DT, "zoh")
    P = control.ss(P.A, P.B, P.C, P.D, DT, inputs=["T"], outputs=["theta", "theta_rate"])
    two = c.inputs == "angle_rate"
    E = control.ss([], [], [], [[1, 0, -1, 0], [0, 1, 0, -1]] if two else [[1, 0, -1, 0]], DT,
                   inputs=["thm", "thmr", "theta", "theta_rate"],
                   outputs=["e", "ed"] if two else ["e"])
    sys_ = control.ss(c.system)
    if sys_.dt == 0 and sys_.nstates:
        sys_ = control.c2d(sys_, DT, c.method)
    K = control.ss(sys_.A, sys_.B, sys_.C, sys_.D, DT, inputs=["e", "ed"] if two else ["e"],
                   outputs=["uk"])
    S = control.ss([], [], [], [[1.0, 1.0 if c.feedforward else 0.0]], DT, inputs=["uk", "Tm"],
                   outputs=["T"])
    loop = control.interconnect([P, E, K, S], inplist=["thm", "thmr", "Tm"],
                                outlist=["theta", "theta_rate", "T"], dt=DT)
    U = np.vstack([r.theta_ref, r.theta_ref_rate, r.torque_ref])
    return control.forced_response(loop, T=r.t, U=U).outputs


@pytest.mark.parametrize("design", list(DESIGNS), ids=list(DESIGNS))
def test_equals_python_control_closed_loop(design):
    # Truth: python-control's interconnection of the ZOH plant, the error junction, the
    # discretised controller and the feedforward sum, run by control.forced_response with the
    # reference model's theta_m, theta_m', T_m as inputs. No saturation (huge limit): linear.
    c = DESIGNS[design]()
    r = simulate(PLANT, c, reference=REF, duration=8.0, dt=DT, actuator=BIG, disturbance=NO_DIST)
    y = _python_control_loop(c, r)
    scale = max(1.0, float(np.max(np.abs(r.theta))))
    assert float(np.max(np.abs(r.theta - y[0]))) <= 1e-9 * scale
    assert float(np.max(np.abs(r.theta_rate - y[1]))) <= 1e-9 * scale
    assert float(np.max(np.abs(r.torque - y[2]))) <= 1e-9 * max(1.0, np.max(np.abs(y[2])))
    assert float(np.max(np.abs(r.theta))) > 0.3 and float(np.max(np.abs(r.torque))) > 0.1


@pytest.mark.parametrize("design, aw", [("pd_notch_tustin", False), ("lead_lag", True),
                                        ("pi_d_no_ff", True)])
def test_matches_sampled_reference_path(design, aw):
    # Truth: engine_reference (mode="sampled"): the plant and the reference model integrated by
    # DOP853 (rtol 1e-12) between samples, the controller run by its own Python step; with
    # saturation, D_B(t) and the disturbance.
    from flexslew.engine_reference import simulate_reference
    c0 = DESIGNS[design]()
    c = LTIController(c0.system, inputs=c0.inputs, method=c0.method,
                      feedforward=c0.feedforward, anti_windup=aw)
    kw = dict(reference=REF, duration=3.0, dt=DT, uncertainty=Uncertainty.paper(), seed=7,
              actuator=Actuator(torque_limit=0.3))
    r = simulate(PLANT, c, **kw)
    ref = simulate_reference(PLANT, c, mode="sampled", **kw)
    assert np.any(r.torque != r.torque_command)
    for name in ("theta", "theta_rate", "q", "torque", "torque_command", "energy"):
        assert float(np.max(np.abs(getattr(r, name) - getattr(ref, name)))) <= 1e-9, name


def test_notch_sits_at_the_first_unconstrained_mode():
    # Truth: N(j w1) = 0 for zeta_zero = 0, w1 the first free-free frequency (model.py).
    c = pd_notch(PLANT)
    w1 = PLANT.unconstrained_modes()[0][0]
    g = control.ss(c.system)(1j * w1)
    assert np.max(np.abs(g)) <= 1e-9 * 8.1
    assert abs(w1 - 3.6938) < 1e-3


def test_lead_lag_unit_loop_gain_at_crossover():
    # Truth: |C(j wc)| = J wc^2, the unit loop gain on 1 / (J s^2) (lead_lag docstring).
    c = lead_lag(PLANT, crossover=0.15)
    assert abs(c.system(0.15j)) == pytest.approx(PLANT.J * 0.15 ** 2, rel=1e-12)


def test_lqr_gain_is_the_riccati_solution():
    # Truth: for e'' = -u / J, Q = diag(q, 0), R = 1: kp = sqrt(q), kd = sqrt(2 J kp) (the
    # algebraic Riccati equation of the double integrator, solved by hand).
    c = lqr_rigid(PLANT, Q=((0.5, 0.0), (0.0, 0.0)), R=1.0)
    kp = np.sqrt(0.5)
    np.testing.assert_allclose(control.ss(c.system).D, [[kp, np.sqrt(2 * PLANT.J * kp)]],
                               rtol=1e-9)


def _replay(c, r):
    uc, chs = replay(c, r, PLANT.nominal_input_gain(), DT)
    assert all(ch == () for ch in chs)
    return uc


@pytest.mark.parametrize("aw", [False, True])
@pytest.mark.parametrize("design", ["pd_notch_tustin", "pi_d_no_ff", "lead_lag"])
def test_python_step_is_the_compiled_law(design, aw):
    # Truth: the protocol step (Python) replayed open loop on the recorded signals and applied
    # torques gives the kernel's commanded torque (saturated, rate-limited run).
    c0 = DESIGNS[design]()
    c = LTIController(c0.system, inputs=c0.inputs, method=c0.method,
                      feedforward=c0.feedforward, anti_windup=aw)
    r = simulate(PLANT, c, reference=REF, duration=6.0, dt=DT,
                 actuator=Actuator(torque_limit=0.3, rate_limit=1.0),
                 uncertainty=Uncertainty.paper(), seed=4)
    assert np.any(r.torque != r.torque_command)
    uc = _replay(c, r)
    np.testing.assert_allclose(uc, r.torque_command, rtol=0,
                               atol=1e-12 * np.max(np.abs(r.torque_command)))


def test_conditional_integration_stops_windup():
    # Truth: the definition: while saturated, the integrator state is held when its step would
    # push the command further past the limit, so the integral stays smaller and the overshoot
    # of the saturated slew is smaller than without anti-windup.
    kw = dict(reference=REF, duration=60.0, dt=DT, disturbance=NO_DIST,
              actuator=Actuator(torque_limit=0.2))
    plain = simulate(PLANT, LTIController(_pi_d(ki=0.05), feedforward=False), **kw)
    held = simulate(PLANT, LTIController(_pi_d(ki=0.05), feedforward=False, anti_windup=True),
                    **kw)
    assert np.mean(plain.torque != plain.torque_command) > 0.05          # it saturates
    ov_plain = plain.metrics()["overshoot_pct"]
    ov_held = held.metrics()["overshoot_pct"]
    assert ov_held < 0.5 * ov_plain, (ov_held, ov_plain)


def test_batch_rows_equal_single_runs():
    c = pd_notch(PLANT, anti_windup=True)
    samples = [Sample(seed=1), Sample(seed=2, uncertainty=Uncertainty.paper()),
               Sample(seed=3, actuator=Actuator(torque_limit=0.3))]
    kw = dict(reference=REF, duration=5.0, dt=DT)
    b = simulate_batch(PLANT, c, samples, **kw)
    for i, s in enumerate(samples):
        m = simulate(PLANT, c, uncertainty=s.uncertainty, actuator=s.actuator, seed=s.seed,
                     **kw).metrics()
        row = b.row(i)
        for key in m:
            assert row[key] == m[key] or (np.isnan(row[key]) and np.isnan(m[key])), key


# --- errors ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("make, match", [
    (lambda: LTIController("pd"), r"^system = 'pd': must be a control\.StateSpace"),
    (lambda: LTIController(control.ss([], [], [], [[1.0, 2.0, 3.0]])),
     r"^system: has 3 input\(s\) and 1 output\(s\); inputs='angle_rate' needs 2"),
    (lambda: LTIController(control.ss([], [], [], [[1.0, 2.0]]), inputs="angle"),
     r"^system: has 2 input\(s\).*inputs='angle' needs 1 input\(s\) \(e\).*pass "
     r"inputs='angle_rate'"),
    (lambda: LTIController(control.ss([], [], [], [[1.0, 2.0], [3.0, 4.0]])),
     r"needs 2 input\(s\) \(\[e, e'\]\) and 1 output"),
    (lambda: LTIController(control.ss([[np.nan]], [[1.0, 0.0]], [[1.0]], [[0.0, 0.0]])),
     r"^system\.A\[0, 0\] = nan: must be finite"),
    (lambda: LTIController(control.ss([[0.5]], [[1.0, 0.0]], [[1.0]], [[0.0, 0.0]], True)),
     r"^system\.dt = True"),
    (lambda: LTIController(_pi_d(), method="euler"), r"^method = 'euler': must be 'zoh' or"),
    (lambda: LTIController(_pi_d(), inputs="rate"), r"^inputs = 'rate': must be"),
    (lambda: LTIController(_pi_d(), anti_windup="yes"), r"^anti_windup = 'yes': must be true"),
])
def test_bad_systems_refused(make, match):
    with pytest.raises(ControllerError, match=match):
        make()


def test_discrete_system_with_another_dt_refused():
    c = LTIController(control.c2d(_pi_d(), 2e-3, "zoh"))
    with pytest.raises(ControllerError, match=r"^system\.dt = 0\.002 s: differs from the run's "
                                              r"dt = 0\.001 s; discretise the controller at dt"):
        simulate(PLANT, c, duration=1.0, dt=1e-3)
    simulate(PLANT, c, duration=1.0, dt=2e-3)           # its own dt runs
