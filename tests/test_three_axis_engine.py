"""The three-axis engine: reductions to the single-axis engine, invariants, a second method.

Truths: the single-axis engine (exact modal ZOH) for slews about a principal axis; conservation
of inertial angular momentum and energy (THREE_AXIS.md, "Invariants"); scipy's DOP853 at
rtol = atol = 1e-12 on an independent right-hand side written from the equations.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexslew import (VSOFC, Disturbance, FlexibleSpacecraft, PIDAntiWindup, ReferenceModel,
                      SimulationError, paper_shaper, simulate)
from flexslew.three_axis import (PID3, VSOFC3, BodyTorque, EigenAxisSlew, FlexibleSpacecraft3,
                                 WheelCluster, simulate3)
from flexslew.three_axis.quaternion import angle, qconj, qmul

J = np.array([[60.0, 2.0, -1.5], [2.0, 45.0, 1.0], [-1.5, 1.0, 38.0]])
D = np.array([[2.0, 0.5, 1.2], [0.4, 1.5, -0.3], [0.2, -0.1, 0.6]])
TUMBLE = dict(omega0=[0.05, -0.08, 0.12], eta0=[0.05, -0.03, 0.01],
              eta_rate0=[0.02, 0.05, -0.1], wheel_momentum0=[0.5, -0.3, 0.2, 0.1])


def hub_angle_z(q):
    return 2.0 * np.arctan2(q[:, 3], q[:, 0])


@pytest.mark.parametrize("law, ref, shaped", [
    (PIDAntiWindup(), ReferenceModel(), False),
    (PIDAntiWindup(), ReferenceModel(), True),
    (VSOFC(), ReferenceModel(), True),
    (VSOFC(switching="tanh", compensator=True), ReferenceModel(rigid=True), True),
    (VSOFC(compensator=True), ReferenceModel(), False),
])
@pytest.mark.parametrize("axis", ["z", "x"])
def test_principal_axis_slew_reproduces_single_axis_engine(law, ref, shaped, axis):
    # truth: flexslew.simulate (exact modal ZOH) on the paper plant, the same gains, shaper and
    # reference; Delta on the slew axis only, a direct body torque limited to 0.5 N m
    p1 = FlexibleSpacecraft.paper()
    p3 = FlexibleSpacecraft3.from_single_axis(p1, axis, (40.0, 35.0))
    sh = paper_shaper() if shaped else None
    r1 = simulate(p1, law, reference=ref, shaper=sh, disturbance=Disturbance.none(),
                  duration=20.0, dt=1e-3)
    ctrl = PID3(law) if isinstance(law, PIDAntiWindup) else VSOFC3(law)
    e = np.eye(3)[{"x": 0, "z": 2}[axis]]
    r3 = simulate3(p3, ctrl, EigenAxisSlew(e, ref.target, shaper=sh, reference=ref),
                   actuator=BodyTorque(0.5), duration=20.0, dt=1e-3)
    i = {"x": 1, "z": 3}[axis]
    th = 2.0 * np.arctan2(r3.q[:, i], r3.q[:, 0])
    assert np.abs(th - r1.theta).max() < 1e-9
    assert np.abs(r3.eta - r1.q).max() < 1e-9
    assert np.abs(r3.torque @ e - r1.torque).max() < 1e-9
    assert r1.torque.max() == pytest.approx(0.5)       # the limit acted: the test covers it


def _tumble(renormalise=True, duration=600.0):
    p = FlexibleSpacecraft3(J, D, [1.2, 3.5, 11.0], 0.0)
    wh = WheelCluster.pyramid(spin_inertia=0.05, torque_limit=0.2)
    return simulate3(p, None, actuator=wh, duration=duration, dt=0.01, substeps=1,
                     renormalise=renormalise, **TUMBLE)


def test_torque_free_tumble_conserves_momentum_energy_and_unit_norm():
    # truth: tau_ext = 0, u = 0, Z = 0 -> inertial H and the energy are constant
    r = _tumble()
    H = r.inertial_momentum()
    E = r.total_energy()
    assert np.abs(r.vibration_energy()).max() > 1e-3          # modes excited
    assert np.abs(r.omega).max() > 0.1                        # a real tumble
    assert np.abs(H - H[0]).max() / np.linalg.norm(H[0]) < 1e-10
    assert np.abs(E - E[0]).max() / E[0] < 1e-9
    assert np.abs(np.linalg.norm(r.q, axis=1) - 1.0).max() < 1e-12


def test_quaternion_drift_without_renormalisation_is_small():
    r = _tumble(renormalise=False)
    assert np.abs(np.linalg.norm(r.q, axis=1) - 1.0).max() < 1e-10


def test_internal_wheel_torques_conserve_inertial_momentum():
    # truth: wheel motor torques and friction are internal; a closed-loop slew on wheels with
    # no external torque keeps R(q) H_B constant (here H_B(0) != 0: wheels spinning)
    p = FlexibleSpacecraft3(J, D, [1.2, 3.5, 11.0], 0.01)
    wh = WheelCluster.pyramid(spin_inertia=0.05, torque_limit=0.05, momentum_limit=1.0,
                              viscous=1e-4, coulomb=1e-3)
    r = simulate3(p, PID3(PIDAntiWindup(kp=2.0, ki=0.0, kd=20.0)),
                  EigenAxisSlew([1.0, 1.0, 0.5], 0.5), actuator=wh, duration=60.0, dt=0.01,
                  wheel_momentum0=[0.3, -0.2, 0.1, 0.4])
    H = r.inertial_momentum()
    assert r.saturated.any() and np.abs(r.wheel_torque).max() > 0.01
    assert np.abs(H - H[0]).max() / np.linalg.norm(H[0]) < 1e-10


def _reference_rhs(plant, wheels, tau):
    """The equations of THREE_AXIS.md written directly (M solved at every call)."""
    N = plant.n_modes
    Dm, w, z = plant.participation, plant.frequencies, plant.damping
    G, Js = wheels.axes, wheels.spin_inertia
    Jw = plant.J - (G * Js) @ G.T
    M = np.block([[Jw, Dm.T], [Dm, np.eye(N)]])

    def f(t, y):
        q, om, eta, etad, h = y[:4], y[4:7], y[7:7 + N], y[7 + N:7 + 2 * N], y[7 + 2 * N:]
        Om = h / Js - G.T @ om
        u = -(wheels.viscous * Om + wheels.coulomb * np.tanh(Om / wheels.coulomb_speed))
        H = Jw @ om + Dm.T @ etad + G @ h
        acc = np.linalg.solve(M, np.concatenate([-np.cross(om, H) - G @ u + tau,
                                                 -2 * z * w * etad - w ** 2 * eta]))
        return np.concatenate([0.5 * qmul(q, np.r_[0.0, om]), acc[:3], etad, acc[3:], u])
    return f


def test_engine_matches_dop853_on_held_torques():
    # truth: DOP853 (rtol = atol = 1e-12) on each interval of constant torque; 5 modes up to
    # 153 rad/s, friction on, wheels spinning. Lawson-RK4 at h = 2.5 ms: measured 5e-11 rad
    Dm = np.vstack([D, [[0.1, 0.05, 0.3], [0.05, 0.1, -0.08]]])
    p = FlexibleSpacecraft3(J, Dm, [1.2, 3.5, 11.0, 47.0, 153.0], 0.005)
    wh = WheelCluster.pyramid(spin_inertia=0.05, viscous=1e-4, coulomb=2e-3)
    ic = dict(TUMBLE, eta0=[0.05, -0.03, 0.01, 0.002, 0.001],
              eta_rate0=[0.02, 0.05, -0.1, 0.03, -0.02])
    levels = np.random.default_rng(1).uniform(-0.5, 0.5, (4, 3))
    y = np.concatenate([[1.0, 0, 0, 0], ic["omega0"], ic["eta0"], ic["eta_rate0"],
                        ic["wheel_momentum0"]])
    Y = [y]
    for lv in levels:
        s = solve_ivp(_reference_rhs(p, wh, lv), (0.0, 1.0), Y[-1], method="DOP853",
                      rtol=1e-12, atol=1e-12, t_eval=[0.5, 1.0])
        Y.extend(s.y.T)
    Y = np.array(Y)
    dt = 0.01
    dist = np.vstack([np.repeat(levels, 100, axis=0), levels[-1:]])
    r = simulate3(p, None, actuator=wh, duration=4.0, dt=dt, substeps=4, disturbance=dist,
                  **ic)
    k = np.arange(0, 401, 50)
    assert angle(qmul(qconj(Y[:, :4]), r.q[k])).max() < 1e-9
    assert np.abs(Y[:, 4:7] - r.omega[k]).max() < 1e-10
    assert np.abs(Y[:, 7:12] - r.eta[k]).max() < 1e-10
    assert np.abs(Y[:, 17:] - r.wheel_momentum[k]).max() < 1e-10


def test_rigid_spacecraft_with_wheels_is_the_delta_zero_case():
    # truth: with Delta = 0 the modal coordinates never move and the rigid motion equals the
    # same run with the modes removed (N = 0): Schaub & Junkins' rigid body with wheels
    wh = WheelCluster.orthogonal(spin_inertia=0.05)
    a = simulate3(FlexibleSpacecraft3(J, np.zeros((2, 3)), [1.0, 2.0]), None, actuator=wh,
                  duration=20.0, dt=0.01, omega0=[0.1, -0.05, 0.2], eta0=[0.01, 0.0],
                  wheel_momentum0=[0.2, 0.1, -0.3])
    b = simulate3(FlexibleSpacecraft3(J, np.zeros((0, 3)), []), None, actuator=wh,
                  duration=20.0, dt=0.01, omega0=[0.1, -0.05, 0.2],
                  wheel_momentum0=[0.2, 0.1, -0.3])
    assert np.abs(a.q - b.q).max() < 1e-13
    assert np.abs(a.omega - b.omega).max() < 1e-13


@pytest.mark.parametrize("kw, words", [
    (dict(substeps=0), ["substeps", ">= 1"]),
    (dict(dt=0.0), ["dt", "> 0"]),
    (dict(duration=1.0005), ["multiple of dt"]),
    (dict(q0=[1.0, 1.0, 0.0, 0.0]), ["q0", "unit quaternion"]),
    (dict(disturbance=np.zeros((5, 3))), ["disturbance", "shape"]),
    # found by a red-team pass: these gave raw tracebacks, or were read as numbers
    (dict(disturbance="x"), ["disturbance", "N m"]),
    (dict(disturbance={"x": 1}), ["disturbance", "N m"]),
    (dict(disturbance=[True, False, False]), ["disturbance", "real numbers"]),
    (dict(disturbance=["0.1", "0", "0"]), ["disturbance", "real numbers"]),
    (dict(disturbance=[1 + 0j, 0, 0]), ["disturbance", "real numbers"]),
    (dict(disturbance=Disturbance.paper()), ["disturbance", "single-axis"]),
    (dict(renormalise="yes"), ["renormalise", "boolean"]),
    (dict(omega0=[1.0, 2.0]), ["omega0", "expected 3"]),
])
def test_bad_settings_are_refused(kw, words):
    p = FlexibleSpacecraft3(J, D, [1.2, 3.5, 11.0])
    args = dict(duration=1.0, dt=0.001)
    args.update(kw)
    with pytest.raises(SimulationError) as ei:
        simulate3(p, None, **args)
    for w in words:
        assert w in str(ei.value)


def test_wheel_spin_inertia_beyond_J_is_refused():
    p = FlexibleSpacecraft3(np.diag([1.0, 1.0, 1.0]), np.zeros((0, 3)), [])
    with pytest.raises(SimulationError, match="spin inertia"):
        simulate3(p, None, actuator=WheelCluster.orthogonal(spin_inertia=2.0), duration=1.0,
                  dt=0.1)


@pytest.mark.parametrize("scale", [1e-4, 2e-3, 0.02, 0.1, 0.3, 4.0, 60.0])
def test_pade13_expm_equals_scipy(scale):
    # truth: scipy.linalg.expm (the engine uses its own Pade-13 for speed only)
    from scipy.linalg import expm

    from flexslew.three_axis.simulate import expm_pade
    A = np.random.default_rng(3).normal(size=(20, 20)) * scale
    E0 = expm(A)
    assert np.abs(expm_pade(A) - E0).max() <= 1e-13 * np.abs(E0).max()
    np.testing.assert_allclose(expm_pade(np.zeros((4, 4))), np.eye(4), rtol=0, atol=1e-15)
