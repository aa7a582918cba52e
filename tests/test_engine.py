"""Tests of ``flexslew.engine``: ``simulate`` and ``simulate_batch`` against independent truths.

Truths used: python-control's sampled closed loop (c2d + interconnect + forced_response), the slow
reference path ``flexslew.engine_reference`` (DOP853 at rtol 1e-12, sampled and continuous), the
work-energy theorem, the sliding condition of SPEC Sec. 4, and the error conventions.
"""

import math

import numpy as np
import pytest

from flexslew import (Actuator, ControllerError, Disturbance, DivergenceError,
                      FlexibleSpacecraft, PIDAntiWindup, ReferenceModel, Sample, SimulationError,
                      Uncertainty, VSOFC, simulate, simulate_batch)
from flexslew.engine_reference import simulate_reference

try:
    from flexslew.shaping import paper_shaper
except ImportError:  # pragma: no cover - the stand-in until flexslew.shaping lands
    class _StandIn:
        """ZVDD(3.161, 0.004) * ZV(16.954, 0.004) with the two methods the engine uses."""

        def __init__(self, times, amplitudes):
            self.times, self.amplitudes = np.asarray(times), np.asarray(amplitudes)

        def on_grid(self, dt):
            return _StandIn(np.round(self.times / dt) * dt, self.amplitudes)

        def step(self, t, amplitude=1.0):
            t = np.asarray(t, dtype=float)
            return amplitude * ((t[..., None] >= self.times - 1e-12) @ self.amplitudes)

    def paper_shaper():
        def design(w, z, n):
            K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
            Td = math.pi / (w * math.sqrt(1 - z * z))
            a = np.array([math.comb(n, i) * K ** i for i in range(n + 1)]) / (1 + K) ** n
            return np.arange(n + 1) * Td, a
        t1, a1 = design(3.161, 0.004, 3)
        t2, a2 = design(16.954, 0.004, 1)
        return _StandIn(np.add.outer(t1, t2).ravel(), np.multiply.outer(a1, a2).ravel())

PLANT = FlexibleSpacecraft.paper()
NO_DIST = Disturbance.none()
BIG = Actuator(torque_limit=1e6)          # no saturation in practice
# Gains pinned here (the package defaults are tuned elsewhere): these saturate the +-0.5 N m wheel
# on the 60 deg slew, and the VSOFC switching gain k = 0.02 rad/s^2 keeps k / b_hat below the limit.
VS = dict(lam=0.6, lam0=1.0, delta_bar=0.004, eta=0.004, delta_B=0.6, sigma=0.5, beta=20.0)
PID_GAINS = dict(kp=1.6, ki=0.02, kd=11.0, tracking_time=2.0)
REF = ReferenceModel(bandwidth=0.3, damping=1.0)


def _max_err(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


# --- second method: python-control ---------------------------------------------------------------
@pytest.mark.parametrize("shaped", [False, True])
def test_linear_pid_equals_python_control_sampled_loop(shaped):
    # Truth: python-control's own sampled closed loop. The plant discretised by
    # control.c2d(sys, dt, 'zoh'); the PID (forward-Euler integrator, as the engine) as a discrete
    # StateSpace with inputs (r, theta, theta'); interconnected with control.interconnect and
    # simulated with control.forced_response. No saturation (huge limit), so the back-calculation
    # term T - u_c is identically 0 and the loop is linear.
    control = pytest.importorskip("control")
    dt, D = 1e-3, 5.0
    pid = PIDAntiWindup(**PID_GAINS)
    shaper = paper_shaper() if shaped else None
    r = simulate(PLANT, pid, shaper=shaper, duration=D, dt=dt, actuator=BIG,
                 disturbance=NO_DIST)
    A, B, C, Dm = PLANT.state_space()
    P = control.ss(A, B, C, Dm, inputs=["T"], outputs=["theta", "rate"], name="P")
    Pd = control.c2d(P, dt, "zoh")
    K = control.ss([[1.0]], [[dt * pid.ki, -dt * pid.ki, 0.0]], [[1.0]],
                   [[pid.kp, -pid.kp, -pid.kd]], dt, inputs=["r", "theta", "rate"],
                   outputs=["T"], name="K")
    loop = control.interconnect([Pd, K], inplist=["r"], outlist=["theta", "rate", "T"])
    y = control.forced_response(loop, T=r.t, U=r.command).outputs
    assert _max_err(r.theta, y[0]) <= 1e-9
    assert _max_err(r.theta_rate, y[1]) <= 1e-9
    assert _max_err(r.torque, y[2]) <= 1e-9
    assert np.all(r.gamma == 0.0)


# --- second method: the slow reference path ------------------------------------------------------
@pytest.mark.parametrize("controller", [
    VSOFC(**VS, compensator=True, switching="tanh"),
    VSOFC(**VS, switching="tanh", a=0.5, d_star=0.01, H=0.3, Pi=0.05, w0=0.1),
    PIDAntiWindup(**PID_GAINS),
], ids=["vsofc_sc_tanh", "vsofc_bounds_tanh", "pid_awc"])
def test_matches_sampled_reference_path(controller):
    # Truth: the same digital controller written plainly with the dense physical state, the plant
    # and the reference model integrated between samples by DOP853 (rtol 1e-12), with the
    # disturbance and D_B(t_k) held over the sample (engine_reference, mode="sampled").
    kw = dict(reference=REF, shaper=paper_shaper(), duration=3.0, dt=1e-3,
              uncertainty=Uncertainty.paper(), seed=7)
    r = simulate(PLANT, controller, **kw)
    ref = simulate_reference(PLANT, controller, mode="sampled", **kw)
    assert np.array_equal(r.disturbance, ref.disturbance)
    assert np.array_equal(r.command, ref.command)
    assert np.max(np.abs(r.torque)) == pytest.approx(0.5)          # the limit is exercised
    assert _max_err(r.theta, ref.theta) <= 1e-9
    assert _max_err(r.q, ref.q) <= 1e-9
    assert _max_err(r.theta_rate, ref.theta_rate) <= 1e-9
    assert _max_err(r.q_rate, ref.q_rate) <= 1e-9
    assert _max_err(r.torque, ref.torque) <= 1e-9
    assert _max_err(r.theta_ref, ref.theta_ref) <= 1e-9
    assert _max_err(r.energy, ref.energy) <= 1e-9
    if isinstance(controller, VSOFC):
        assert _max_err(r.S, ref.S) <= 1e-9
        assert _max_err(r.gamma, ref.gamma) <= 1e-9


@pytest.mark.parametrize("case", ["unshaped_saturating", "shaped"])
def test_converges_to_continuous_loop_first_order(case):
    # Truth: the continuous-time closed loop (plant + reference + w, gamma, tanh switching, one
    # ODE) by DOP853 at rtol 1e-12. A zero-order-hold digital controller is first-order accurate:
    # the error must shrink as O(dt); fit the slope of log(error) against log(dt).
    # (Cases chosen so the constant of O(dt) is smooth in dt: with the shaper AND saturation
    # exits inside the window, the error still falls inside a C dt envelope but its constant
    # depends on where the impulses fall between samples, and a fitted slope is noisy.)
    c = VSOFC(**VS, compensator=True, switching="tanh")
    if case == "shaped":
        kw = dict(reference=ReferenceModel(bandwidth=0.15, damping=0.9), shaper=paper_shaper(),
                  duration=5.0)
    else:
        kw = dict(reference=REF, duration=12.0)          # saturated 70 % of the time, then exits
    coarse = 4e-3
    dts = [4e-3, 2e-3, 1e-3, 5e-4]
    cont = simulate_reference(PLANT, c, dt=coarse, disturbance=NO_DIST, mode="continuous", **kw)
    e_th, e_q = [], []
    for dt in dts:
        r = simulate(PLANT, c, dt=dt, disturbance=NO_DIST, **kw)
        every = int(round(coarse / dt))
        e_th.append(_max_err(r.theta[::every], cont.theta))
        e_q.append(_max_err(r.q[::every], cont.q))
    for e in (e_th, e_q):
        slope = np.polyfit(np.log(dts), np.log(e), 1)[0]
        assert 0.9 <= slope <= 1.1, (slope, e)
        assert all(a > b for a, b in zip(e, e[1:]))


# --- conservation laws ---------------------------------------------------------------------------
def test_work_energy_theorem_on_undamped_plant():
    # Truth: the work-energy theorem. Without damping, the mechanical energy
    # E_m = 1/2 z'^T M z' + 1/2 z^T K z changes over a sample only by the work of the held
    # generalised force b u_k: E_m[k+1] - E_m[k] = u_k (theta[k+1] - theta[k]) exactly, with
    # u_k = (1 + D_B(t_k)) T_k + d_k. Closed loop: VSOFC + SC (tanh), disturbance, D_B(t).
    plant = FlexibleSpacecraft(PLANT.J, PLANT.coupling, PLANT.frequencies, 0.0)
    unc = Uncertainty.paper()
    dt = 1e-3
    r = simulate(plant, VSOFC(**VS, compensator=True, switching="tanh"), duration=10.0, dt=dt,
                 uncertainty=unc, seed=3)
    z = np.column_stack([r.theta, r.q])
    zd = np.column_stack([r.theta_rate, r.q_rate])
    Em = 0.5 * np.einsum("ki,ij,kj->k", zd, plant.M, zd) + 0.5 * np.einsum(
        "ki,ij,kj->k", z, plant.K, z)
    DB = unc.input_gain + unc.input_gain_amplitude * np.sin(unc.input_gain_frequency * r.t)
    u = (1.0 + DB) * r.torque + r.disturbance
    work = u[:-1] * np.diff(r.theta)
    scale = np.max(Em)
    assert np.max(np.abs(np.diff(Em) - work)) <= 1e-10 * scale
    assert np.max(np.abs((Em - Em[0]) - np.concatenate([[0.0], np.cumsum(work)]))) <= 1e-9 * scale


def test_free_vibration_conserves_energy_after_input_ends():
    # Truth: conservation of mechanical energy with no damping and no input. The compiled loop is
    # started from a displaced state (the kernel's xi0; simulate itself starts at rest) with a
    # zero-gain PID and no disturbance, so the applied torque is exactly 0 for the whole run.
    from flexslew._kernels import closed_loop
    from flexslew.discretise import modal_zoh

    plant = FlexibleSpacecraft(PLANT.J, PLANT.coupling, PLANT.frequencies, 0.0)
    dt, steps = 1e-3, 20000
    z = modal_zoh(plant, dt)
    nb = z.Phi.shape[0]
    x0 = np.zeros(2 * nb)
    x0[1:nb] = 1e-2 * np.arange(1, nb)          # q displaced
    x0[nb] = 0.01                                # hub spinning
    xi0 = np.linalg.solve(z.T, x0)[:, None].copy()
    outs = [np.empty((steps + 1, 1)) for _ in range(4)]     # theta, rate, T_c, T
    outs += [tuple(np.empty((steps + 1, 1)) for _ in range(3)),     # channels (integral)
             np.empty((steps + 1, 1))]                                # E
    out_xi = np.empty((steps + 1, 2 * nb, 1))
    status = np.full(1, -1, dtype=np.int64)
    zero = np.zeros(steps + 1)
    cp = PIDAntiWindup(kp=0.0, ki=0.0, kd=0.0).as_array(plant.nominal_input_gain())
    closed_loop(steps, dt, z.Phi[..., None].copy(), z.Gam[:, None].copy(), z.Cth[:, None].copy(),
                z.Crt[:, None].copy(), z.Q[..., None].copy(), xi0, zero, zero, zero, zero, zero,
                0, cp, np.array([-0.5]), np.array([0.5]), 0.0, 0.0, np.zeros(1), np.zeros(1),
                np.zeros((steps + 1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), False,
                *outs, out_xi, True, status)
    assert status[0] == -1
    assert np.all(outs[3] == 0.0)
    x = out_xi[:, :, 0] @ z.T.T
    n1 = nb
    Em = 0.5 * np.einsum("ki,ij,kj->k", x[:, n1:], plant.M, x[:, n1:]) + 0.5 * np.einsum(
        "ki,ij,kj->k", x[:, :n1], plant.K, x[:, :n1])
    assert np.max(np.abs(Em - Em[0])) <= 1e-11 * Em[0]
    # and the series E of the engine equals q'^T q' + q^T K_qq q of the same state
    q, qd = x[:, 1:n1], x[:, n1 + 1:]
    E = np.einsum("ki,ki->k", qd, qd) + np.einsum("ki,ij,kj->k", q, plant.K_qq, q)
    np.testing.assert_allclose(outs[5][:, 0], E, rtol=1e-12, atol=1e-15)


# --- actuator, compensator, switching ------------------------------------------------------------
@pytest.mark.parametrize("actuator", [Actuator(), Actuator(torque_limit=0.3, u_min=-0.2),
                                      Actuator(rate_limit=0.5), Actuator(lag=0.05)])
@pytest.mark.parametrize("controller", [PIDAntiWindup(**PID_GAINS), VSOFC(**VS),
                                        VSOFC(**VS, compensator=True)],
                         ids=["pid", "vsofc", "vsofc_sc"])
def test_applied_torque_within_limits(actuator, controller):
    # Truth: the definition of sat(u; u_min, u_max) (Eq. 42) and of the rate limit.
    r = simulate(PLANT, controller, reference=REF, duration=20.0, dt=1e-3, actuator=actuator,
                 uncertainty=Uncertainty.paper())
    lo, hi = actuator.limits
    assert r.torque.max() <= hi and r.torque.min() >= lo
    assert r.torque.max() == hi or actuator.lag > 0           # the limit is reached
    if actuator.rate_limit:
        assert np.max(np.abs(np.diff(r.torque))) <= actuator.rate_limit * r.dt * (1 + 1e-12)


def test_sliding_band_shrinks_with_dt():
    # Truth: SPEC Sec. 4, d/dt (S - gamma) = f - k sgn(S - gamma) whatever the saturation does.
    # With k > |f| the sampled loop reaches S - gamma = 0 and then stays in a band of one sample's
    # motion, |S - gamma| <= (k + |f|) dt < 2 k dt: the band is O(dt).
    c = VSOFC(**VS, compensator=True)
    k = c.gain()
    bands = []
    dts = [4e-3, 2e-3, 1e-3]
    for dt in dts:
        r = simulate(PLANT, c, reference=REF, duration=40.0, dt=dt)
        z = np.abs(r.S - r.gamma)
        assert z[:int(10 / dt)].max() > 1e-2                   # not sliding at first (reaching)
        band = z[int(25 / dt):].max()
        assert band <= 2.5 * k * dt
        bands.append(band)
    slope = np.polyfit(np.log(dts), np.log(bands), 1)[0]
    assert 0.8 <= slope <= 1.2, bands


def test_gamma_stays_zero_without_saturation():
    # Truth: gamma' = -sigma gamma + b_hat (T - u_c) with gamma(0) = 0 and T = u_c exactly.
    r = simulate(PLANT, VSOFC(**VS, compensator=True), duration=20.0, dt=1e-3, actuator=BIG)
    assert np.all(r.torque == r.torque_command)
    assert np.all(r.gamma == 0.0)


@pytest.mark.parametrize("compensator", [False, True])
def test_tanh_approaches_sign_as_beta_grows(compensator):
    # Truth: tanh(beta z) -> sgn(z) pointwise as beta -> infinity (Eq. 45); the boundary layer has
    # width ~ 1/beta, so the tanh run approaches the sign run.
    sign = simulate(PLANT, VSOFC(**VS, compensator=compensator), reference=REF, duration=30.0,
                    dt=1e-3)
    errs = []
    for beta in (20.0, 80.0, 320.0, 1280.0):
        c = VSOFC(**{**VS, "beta": beta}, compensator=compensator, switching="tanh")
        r = simulate(PLANT, c, reference=REF, duration=30.0, dt=1e-3)
        errs.append(_max_err(r.theta, sign.theta))
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 8


# --- randomness, batches -------------------------------------------------------------------------
def test_seed_reproducible_and_distinct():
    # Truth: the randomness convention (docs/develop.md): default_rng(seed), stored with the result.
    c = VSOFC(**VS, compensator=True, switching="tanh")
    dist = Disturbance.paper()
    a = simulate(PLANT, c, duration=5.0, dt=1e-3, seed=11, disturbance=dist)
    b = simulate(PLANT, c, duration=5.0, dt=1e-3, seed=11, disturbance=dist)
    d = simulate(PLANT, c, duration=5.0, dt=1e-3, seed=12, disturbance=dist)
    assert a == b and a.seed == 11
    assert np.array_equal(a.disturbance,
                          0.1 * np.random.default_rng(11).standard_normal(a.t.size))
    assert not np.array_equal(a.disturbance, d.disturbance)
    assert not np.array_equal(a.theta, d.theta)


def test_batch_rows_equal_simulate_bit_for_bit():
    # Truth: simulate() on each sample alone (the same arithmetic in the same order).
    c = VSOFC(**VS, compensator=True, switching="tanh")
    samples = [
        Sample(seed=1),
        Sample(seed=2, uncertainty=Uncertainty(frequency_scale=0.8, input_gain=0.1)),
        Sample(seed=3, uncertainty=Uncertainty.paper(), actuator=Actuator(torque_limit=0.4)),
        Sample(seed=4, disturbance=NO_DIST, uncertainty=Uncertainty(J_scale=1.2,
                                                                    damping_scale=2.0)),
    ]
    kw = dict(reference=REF, shaper=paper_shaper(), duration=40.0, dt=1e-3)
    batch = simulate_batch(PLANT, c, samples, **kw)
    assert np.all(batch.status == -1)
    for i, s in enumerate(samples):
        one = simulate(PLANT, c, uncertainty=s.uncertainty, actuator=s.actuator,
                       disturbance=s.disturbance, sensors=s.sensors, seed=s.seed, **kw)
        m = one.metrics()
        row = batch.row(i)
        assert row.keys() == m.keys()
        for key in m:
            assert row[key] == m[key] or (math.isnan(row[key]) and math.isnan(m[key])), key


# --- errors, not tracebacks ----------------------------------------------------------------------
@pytest.mark.parametrize("kw, match", [
    (dict(dt=0.0), r"dt = 0\.0: must be > 0"),
    (dict(dt=-1e-3), r"dt = -0\.001: must be > 0"),
    (dict(dt=float("nan")), r"dt = nan: must be finite"),
    (dict(dt=0.05), r"too coarse for mode 5"),
    (dict(duration=1.0005), r"duration = 1\.0005 s is not a multiple of dt"),
    (dict(duration=0.0), r"duration = 0\.0: must be > 0"),
])
def test_bad_settings_raise_simulation_error(kw, match):
    args = dict(duration=1.0, dt=1e-3)
    args.update(kw)
    with pytest.raises(SimulationError, match=match):
        simulate(PLANT, PIDAntiWindup(**PID_GAINS), **args)


@pytest.mark.parametrize("controller", [
    PIDAntiWindup(kd=1e7),                                    # discrete rate loop gain >> 2
    VSOFC(**{**VS, "beta": 1e3}, switching="tanh", Pi=1e9),       # absurd switching gain
], ids=["pid_kd", "vsofc_pi"])
def test_divergence_error_gives_time_and_state(controller):
    # Truth: |1 - b_hat kd dt| > 1 makes the sampled rate loop unstable; the state overflows.
    with pytest.raises(DivergenceError, match=r"diverged at t = [0-9.]+ s \(sample \d+\).*"
                                               r"\[theta, q\.\.\., theta', q'\.\.\.\] = \["):
        simulate(PLANT, controller, duration=2.0, dt=1e-3, actuator=Actuator(torque_limit=1e300))


def test_batch_reports_divergence_per_sample():
    samples = [Sample(actuator=Actuator(torque_limit=1e300)), Sample()]
    b = simulate_batch(PLANT, PIDAntiWindup(kd=1e7), samples, duration=2.0, dt=1e-3)
    assert b.status[0] >= 0 and b.status[1] == -1
    assert "diverged at t =" in b.errors[0] and b.errors[1] is None
    assert math.isnan(b.metrics["peak_energy"][0]) and math.isfinite(b.metrics["peak_energy"][1])


def test_single_run_divergence_sample_equals_batch_row():
    # Truth: the batch loop, which checks theta, theta' and E inside the loop. A batch of one
    # takes the single-run loop, whose energy pass (energy_series, in time blocks) marks this
    # divergence (E overflows while theta is still finite, sample 61): the same sample and
    # message as the same plant's row of a batch of two.
    s = Sample(actuator=Actuator(torque_limit=1e300))
    one = simulate_batch(PLANT, PIDAntiWindup(kd=1e7), [s], duration=2.0, dt=1e-3)
    two = simulate_batch(PLANT, PIDAntiWindup(kd=1e7), [s, Sample()], duration=2.0, dt=1e-3)
    assert one.status[0] > 0 and one.status[0] == two.status[0]
    assert one.errors[0] == two.errors[0]


@pytest.mark.parametrize("make", [
    lambda: VSOFC(lam=0.0), lambda: VSOFC(lam=-1.0), lambda: VSOFC(delta_B=1.0),
    lambda: VSOFC(delta_B=1.5), lambda: VSOFC(sigma=0.0), lambda: VSOFC(sigma=-0.5),
])
def test_paper_conditions_violated_raise_controller_error(make):
    # Truth: Eq. 25 (lam > 0), Eq. 39 (0 <= delta_B < 1), Eq. 41c (sigma > 0).
    with pytest.raises(ControllerError):
        make()


def test_wrong_objects_are_refused():
    with pytest.raises(SimulationError, match="controller"):
        simulate(PLANT, object(), duration=1.0, dt=1e-3)
    with pytest.raises(SimulationError, match="plant"):
        simulate("plant", PIDAntiWindup(**PID_GAINS), duration=1.0, dt=1e-3)
    with pytest.raises(SimulationError, match="reference"):
        simulate(PLANT, PIDAntiWindup(**PID_GAINS), reference=1.0, duration=1.0, dt=1e-3)
    with pytest.raises(SimulationError, match="samples"):
        simulate_batch(PLANT, PIDAntiWindup(**PID_GAINS), [], duration=1.0, dt=1e-3)


def test_rigid_reference_matches_sampled_reference_path():
    # Truth: engine_reference (mode="sampled") with the rigid reference J theta_m'' = T_m.
    kw = dict(reference=ReferenceModel(rigid=True), duration=2.0, dt=2e-3, seed=5)
    c = VSOFC(**VS, compensator=True, switching="tanh")
    r = simulate(PLANT, c, **kw)
    ref = simulate_reference(PLANT, c, mode="sampled", **kw)
    assert _max_err(r.theta, ref.theta) <= 1e-9
    assert _max_err(r.theta_ref, ref.theta_ref) <= 1e-9
    assert _max_err(r.q, ref.q) <= 1e-9


# --- every controller, every actuator option: a single run is its batch row, bit for bit ------
_MATRIX_CONTROLLERS = {
    "pid_awc": PIDAntiWindup(**PID_GAINS),
    "pid_plain": PIDAntiWindup(**PID_GAINS, anti_windup=False),
    **{f"vsofc_{sw}_{'sc' if comp else 'nosc'}_{'ff' if ff else 'noff'}":
       VSOFC(**VS, switching=sw, compensator=comp, feedforward=ff, a=0.2, d_star=0.01, H=0.1,
             w0=0.05)
       for sw in ("sign", "tanh") for comp in (False, True) for ff in (False, True)},
}
try:                                     # LTI controllers need python-control (a test extra)
    import control as _control
    from flexslew.controllers import LTIController, lead_lag, pd_notch

    _MATRIX_CONTROLLERS.update({
        "lti_pd_notch": pd_notch(PLANT),
        "lti_lead_lag_aw": lead_lag(PLANT, anti_windup=True),
        "lti_pi_d_aw_noff": LTIController(_control.ss([[0.0]], [[0.02, 0.0]], [[1.0]],
                                                      [[1.6, 11.0]]),
                                          anti_windup=True, feedforward=False),
    })
except ImportError:  # pragma: no cover
    pass
_MATRIX_ACTUATORS = {
    "saturation": Actuator(),
    "asymmetric": Actuator(torque_limit=0.3, u_min=-0.2),
    "rate_limit": Actuator(rate_limit=0.8),
    "lag": Actuator(lag=0.05),
    "rate_and_lag": Actuator(rate_limit=0.8, lag=0.05),
}


@pytest.mark.parametrize("actuator", list(_MATRIX_ACTUATORS), ids=list(_MATRIX_ACTUATORS))
@pytest.mark.parametrize("controller", list(_MATRIX_CONTROLLERS), ids=list(_MATRIX_CONTROLLERS))
def test_single_run_is_its_batch_row_for_every_option(controller, actuator):
    # Truth: the two loop forms call the same inlined law, actuator and plant step
    # (_kernels._control/_actuate/_update/_block_next), so every series of a single run equals its
    # row of a batch bit for bit; the batch mixes sensor noise and D_B(t) on and off.
    from flexslew.engine import _run
    from flexslew.actuator import Sensors

    c, act = _MATRIX_CONTROLLERS[controller], _MATRIX_ACTUATORS[actuator]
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
        one = _run(PLANT, c, [s], record_xi=False, **kw)      # B = 1 without record: batch form
        rec = simulate(PLANT, c, uncertainty=s.uncertainty, actuator=s.actuator,
                       sensors=s.sensors, seed=s.seed, **kw)   # the single-run form
        series = dict(theta=rec.theta, theta_rate=rec.theta_rate, torque_command=rec.torque_command,
                      torque=rec.torque, S=rec.S, gamma=rec.gamma, energy=rec.energy)
        for (name, single), b, o in zip(series.items(), batch["outs"], one["outs"]):
            assert np.array_equal(single, b[:, j], equal_nan=True), (name, j)
            assert np.array_equal(single, o[:, 0], equal_nan=True), (name, j)
        # every recorded channel, by name (VSOFC S, gamma, w; PID integral; ...)
        assert list(rec.channels) == list(batch["channels"]) == list(c.channels)
        for name, single in rec.channels.items():
            assert np.all(np.isfinite(single)), name
            assert np.array_equal(single, batch["channels"][name][:, j]), (name, j)
            assert np.array_equal(single, one["channels"][name][:, 0]), (name, j)
        saturated |= bool(np.any(rec.torque != rec.torque_command))
    assert saturated                              # the actuator option is exercised


@pytest.mark.parametrize("controller", list(_MATRIX_CONTROLLERS), ids=list(_MATRIX_CONTROLLERS))
def test_metrics_only_batch_records_the_same_theta_torque_energy(controller):
    # Truth: the same batch recorded in full (record="all"). The metrics-only form
    # (simulate_batch without extra series) skips theta', T_c and the channels; the series it
    # keeps, the status and the metrics over them are the full run's bit for bit, and the
    # batch metrics pass (metrics_batch over all columns at once) equals metrics_kernel per
    # column (the form compute_metrics uses).
    from flexslew import _kernels
    from flexslew.actuator import Sensors
    from flexslew.engine import _run
    from flexslew.metrics import METRIC_KEYS

    c = _MATRIX_CONTROLLERS[controller]
    act = Actuator(rate_limit=0.8)
    samples = [Sample(seed=1, actuator=act),
               Sample(seed=2, actuator=act, sensors=Sensors(theta_noise=1e-4, rate_noise=1e-4)),
               Sample(seed=3, actuator=act, uncertainty=Uncertainty.paper())]
    kw = dict(reference=REF, shaper=paper_shaper(), duration=3.0, dt=1e-3, record_xi=False)
    full = _run(PLANT, c, samples, record="all", **kw)
    lean = _run(PLANT, c, samples, record="metrics", **kw)
    assert np.array_equal(full["status"], lean["status"])
    assert np.all(full["status"] == -1)
    for i, name in ((0, "theta"), (3, "torque"), (6, "energy")):
        assert lean["outs"][i].shape == full["outs"][i].shape == (3001, 3), name
        assert np.array_equal(full["outs"][i], lean["outs"][i]), name
    if c.code != _kernels.PYTHON:          # a Python law's callback writes its channels
        assert lean["outs"][1].shape == (1, 3)    # theta' not recorded
    th, T, E = (lean["outs"][i] for i in (0, 3, 6))
    allm = np.empty((3, len(METRIC_KEYS)))
    _kernels.metrics_batch(th, T, E, 0, 3, 1e-3, math.radians(60.0), lean["umin"],
                           lean["umax"], 1.5, allm)
    part = np.empty((2, len(METRIC_KEYS)))
    _kernels.metrics_batch(th, T, E, 1, 3, 1e-3, math.radians(60.0), lean["umin"][1:],
                           lean["umax"][1:], 1.5, part)
    one = np.empty(len(METRIC_KEYS))
    for j in range(3):
        _kernels.metrics_kernel(np.ascontiguousarray(th[:, j:j + 1]),
                                np.ascontiguousarray(T[:, j:j + 1]),
                                np.ascontiguousarray(E[:, j:j + 1]), 0, 1e-3,
                                math.radians(60.0), float(lean["umin"][j]),
                                float(lean["umax"][j]), 1.5, one)
        assert np.array_equal(one, allm[j], equal_nan=True), j
        assert np.isfinite(one[1:9]).all(), j    # settle and the rms may be NaN in 3 s
        if j:
            assert np.array_equal(one, part[j - 1], equal_nan=True), j


def test_batch_with_an_extra_metric_reading_theta_rate_records_it():
    # Truth: simulate(). An extra metric that reads theta' makes the batch record in full
    # (theta' is not recorded by the metrics-only form); the ten metrics are the same with
    # and without it (test_batch_reports_divergence_per_sample covers a diverged sample).
    import flexslew.metrics as fm

    c = PIDAntiWindup(**PID_GAINS)
    samples = [Sample(seed=1), Sample(seed=2, uncertainty=Uncertainty(input_gain=0.3))]
    kw = dict(reference=REF, shaper=paper_shaper(), duration=8.0, dt=1e-3)
    m = fm.register_metric(fm.Metric(
        key="peak_rate_deg_s", unit="deg_s", needs=("theta_rate",), params=(),
        formula="max |theta'|", window="whole run",
        function=lambda s, p: float(np.degrees(np.max(np.abs(s["theta_rate"]))))))
    try:
        lean = simulate_batch(PLANT, c, samples, **kw)
        full = simulate_batch(PLANT, c, samples, metrics=[m.key], **kw)
    finally:
        fm._METRICS.pop(m.key)
    for k in lean.metrics:
        assert np.array_equal(lean.metrics[k], full.metrics[k], equal_nan=True), k
    for j, s in enumerate(samples):
        one = simulate(PLANT, c, uncertainty=s.uncertainty, seed=s.seed, **kw)
        assert full.metrics[m.key][j] == float(np.degrees(np.max(np.abs(one.theta_rate))))


def test_run_refuses_an_unknown_record_mode():
    from flexslew.engine import _run

    with pytest.raises(SimulationError, match="record = 'xi'"):
        _run(PLANT, PIDAntiWindup(**PID_GAINS), [Sample(seed=1)], reference=REF, shaper=None,
             duration=1.0, dt=1e-3, record_xi=False, record="xi")
