"""Three-axis control: skew-axis slews on wheels against the single-axis engine, metrics
against second computations, controller option errors."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from flexslew import (VSOFC, Actuator, ControllerError, Disturbance, FlexibleSpacecraft,
                      PIDAntiWindup, ReferenceModel, SimulationError, paper_shaper, simulate,
                      zvd)
from flexslew.three_axis import (PID3, VSOFC3, BodyTorque, EigenAxisSlew, FlexibleSpacecraft3,
                                 WheelCluster, simulate3)
from flexslew.three_axis.quaternion import from_axis_angle, qmul, rotation_vector

E_SKEW = np.array([1.0, 2.0, -0.7]) / np.linalg.norm([1.0, 2.0, -0.7])


@pytest.mark.parametrize("law", [PIDAntiWindup(), VSOFC(switching="tanh", compensator=True)])
def test_skew_axis_slew_on_pyramid_wheels_reproduces_single_axis_engine(law):
    # truth: J = j I, Delta = delta e^T and a pyramid of equal wheels at the default cant
    # (G G^T = 4/3 I): omega, J_w omega, Delta^T eta' and G h stay along e, the gyroscopic
    # term vanishes and the slew about the skew axis e is the single-axis one with
    # J_e = j - 4/3 J_s, torque limit 0.3 / max|G^+ e| (scale allocation)
    p1 = FlexibleSpacecraft.paper()
    j, Js = 35.0, 0.05
    p3 = FlexibleSpacecraft3(j * np.eye(3), np.outer(p1.coupling, E_SKEW), p1.frequencies,
                             p1.damping)
    wh = WheelCluster.pyramid(spin_inertia=Js, torque_limit=0.3)
    pe = FlexibleSpacecraft(j - 4.0 / 3.0 * Js, p1.coupling, p1.frequencies, p1.damping)
    lim = 0.3 / np.abs(wh.pinv @ E_SKEW).max()
    r1 = simulate(pe, law, reference=ReferenceModel(), shaper=paper_shaper(),
                  disturbance=Disturbance.none(), actuator=Actuator(lim), duration=20.0,
                  dt=1e-3)
    ctrl = PID3(law) if isinstance(law, PIDAntiWindup) else VSOFC3(law, switching="unit")
    r3 = simulate3(p3, ctrl, EigenAxisSlew(E_SKEW, ReferenceModel().target,
                                           shaper=paper_shaper()),
                   actuator=wh, duration=20.0, dt=1e-3)
    phi = rotation_vector(r3.q)
    th = phi @ E_SKEW
    assert np.abs(th - r1.theta).max() < 1e-9
    assert np.abs(phi - np.outer(th, E_SKEW)).max() < 1e-9        # stays on the eigen-axis
    assert r3.saturated.any()                                        # the limit acted


def _case(ctrl, shaper=None, duration=20.0):
    J = np.array([[42.0, 0.8, -0.5], [0.8, 28.0, 0.3], [-0.5, 0.3, 36.0]])
    D = np.array([[0, 0, 2.83], [1.9, 0, 0], [0, 0, 0.45], [0.35, 0, 0]])
    p = FlexibleSpacecraft3(J, D, [3.161, 2.4, 16.954, 14.0], 0.004)
    wh = WheelCluster.pyramid(spin_inertia=0.05, torque_limit=0.3, momentum_limit=4.0)
    return simulate3(p, ctrl, EigenAxisSlew.degrees([1.0, 1.0, 1.0], 60.0, shaper=shaper),
                     actuator=wh, duration=duration, dt=2e-3)


def test_pointing_error_and_metrics_against_second_computations():
    r = _case(VSOFC3(VSOFC(switching="tanh", compensator=True)), duration=40.0)
    # pointing error: scipy's Rotation (scalar-last quaternions) as the second method
    target = Rotation.from_quat(np.roll(r.slew.final, -1))
    err = (target.inv() * Rotation.from_quat(np.roll(r.q, -1, axis=1))).magnitude()
    np.testing.assert_allclose(r.pointing_error(), err, atol=1e-12)
    tol = 0.05
    m = r.metrics(tolerance=tol, residual_after=10.0)
    above = np.flatnonzero(err > tol)
    assert 0 < above[-1] < err.size - 1
    assert m["settling_time_s"] == pytest.approx((above[-1] + 1) * r.dt, abs=1e-12)
    E = np.sum(r.eta_rate ** 2, 1) + np.sum((r.eta * r.plant.frequencies) ** 2, 1)
    assert m["residual_energy"] == pytest.approx(E[r.t >= 10.0 - 1e-9].max(), rel=1e-12)
    assert m["peak_wheel_torque_Nm"] == pytest.approx(0.3, rel=1e-12)   # limit reached
    sat = np.any(np.abs(r.wheel_torque) >= 0.3 * (1 - 1e-9), axis=1)
    # a torque-limited sample is flagged; flags also count momentum-limited samples
    assert np.all(r.saturated[sat])
    assert m["saturation_fraction"] == pytest.approx(np.mean(r.saturated), abs=0)
    assert m["peak_wheel_momentum_Nms"] == pytest.approx(np.abs(r.wheel_momentum).max())
    # the body torque delivered is -G u
    np.testing.assert_allclose(r.torque, -r.wheel_torque @ r.actuator.axes.T, atol=1e-15)


def test_quaternion_helpers_against_scipy():
    rng = np.random.default_rng(7)
    a = Rotation.random(20, random_state=rng)
    b = Rotation.random(20, random_state=rng)
    qa, qb = np.roll(a.as_quat(), 1, axis=1), np.roll(b.as_quat(), 1, axis=1)
    np.testing.assert_allclose(np.abs(np.sum(np.roll((a * b).as_quat(), 1, axis=1)
                                             * qmul(qa, qb), 1)), 1.0, atol=1e-12)
    rv = rotation_vector(qa)
    np.testing.assert_allclose(rv, a.as_rotvec(), atol=1e-12)
    e = rng.normal(size=3)
    e /= np.linalg.norm(e)
    np.testing.assert_allclose(np.abs(np.sum(np.roll(Rotation.from_rotvec(0.7 * e).as_quat(), 1)
                                             * from_axis_angle(e, 0.7))), 1.0, atol=1e-14)


def test_skew_slew_settles_with_both_laws_and_shaping_cuts_vibration():
    # behaviour of the shipped-case geometry (60 deg about [1,1,1], couplings on x and z,
    # four pyramid wheels): the VSOFC brings the pointing error below 1e-3 rad in 60 s (the
    # default PID does not: its integrator, wound up while the wheels saturate, unwinds at
    # ki = 3e-4 and holds ~0.015 rad; see docs/three_axis.md), and ZVD x ZVD on the two
    # first modes lowers the peak vibration energy under both laws
    sh = zvd(3.161, 0.004).convolve(zvd(2.4, 0.004))
    out = {}
    for name, ctrl in (("pid", PID3()), ("vsofc", VSOFC3(VSOFC(switching="tanh",
                                                                compensator=True)))):
        for s in (None, sh):
            r = _case(ctrl, s, duration=60.0)
            out[name, s is not None] = r.metrics(tolerance=1e-3, residual_after=30.0)
    for s in (False, True):
        m = out["vsofc", s]
        assert m["final_pointing_error_rad"] < 1e-3
        assert math.isfinite(m["settling_time_s"])
    for name in ("pid", "vsofc"):
        assert out[name, True]["peak_energy"] < 0.6 * out[name, False]["peak_energy"]


def test_controller_option_errors():
    with pytest.raises(ControllerError, match="pid = 3"):
        PID3(3)
    with pytest.raises(ControllerError, match="error = 'euler'"):
        PID3(error="euler")
    with pytest.raises(ControllerError, match="switching = 'box'"):
        VSOFC3(switching="box")
    with pytest.raises(ControllerError, match="must be a flexslew.VSOFC"):
        VSOFC3(PIDAntiWindup())


@pytest.mark.parametrize("kw, words", [
    (dict(angle=0.0), ["angle = 0"]),
    (dict(angle=4.0), ["angle = 4.0", "[-pi, pi]", "-2.28319"]),
    (dict(axis=[0.0, 0.0, 0.0]), ["axis", "non-zero"]),
    (dict(initial=[1.0, 0.5, 0.0, 0.0]), ["initial", "unit quaternion"]),
    (dict(reference=3), ["reference = 3", "ReferenceModel"]),
])
def test_slew_errors(kw, words):
    from flexslew import SimulationError
    args = dict(axis=[1.0, 0.0, 0.0], angle=1.0)
    args.update(kw)
    with pytest.raises(SimulationError) as ei:
        EigenAxisSlew(**args)
    for w in words:
        assert w in str(ei.value)


def test_docs_example_runs_and_settles():
    # the example at the top of docs/three_axis.md, executed as written
    import pathlib
    text = (pathlib.Path(__file__).parents[1] / "docs" / "three_axis.md").read_text()
    code = text.split("```python")[1].split("```")[0]
    ns = {}
    exec(compile(code, "docs/three_axis.md", "exec"), ns)
    m = ns["r"].metrics(tolerance=1e-3)
    assert m["final_pointing_error_rad"] < 1e-3
    assert 0.0 < m["saturation_fraction"] < 1.0


def test_batch_rows_equal_single_runs():
    # truth: simulate3 itself; the batch runs the same kernel with the same inputs on threads
    from flexslew.three_axis import simulate3_batch
    J = np.array([[42.0, 0.8, -0.5], [0.8, 28.0, 0.3], [-0.5, 0.3, 36.0]])
    D = np.array([[0, 0, 2.83], [1.9, 0, 0]])
    plants = [FlexibleSpacecraft3(J * s, D, [3.161 * s, 2.4], 0.004) for s in (0.9, 1.0, 1.1)]
    wh = WheelCluster.pyramid(spin_inertia=0.05, torque_limit=0.3)
    ctrl = VSOFC3(VSOFC(switching="tanh", compensator=True))
    slew = EigenAxisSlew.degrees([1.0, 1.0, 1.0], 30.0)
    out = simulate3_batch(plants, ctrl, slew, actuator=wh, duration=10.0, dt=5e-3, workers=2,
                          tolerance=0.01, residual_after=5.0)
    assert out["errors"] == [None, None, None]
    for i, p in enumerate(plants):
        m = simulate3(p, ctrl, slew, actuator=wh, duration=10.0, dt=5e-3).metrics(
            tolerance=0.01, residual_after=5.0)
        for k, v in m.items():
            assert (out["metrics"][k][i] == v) or (math.isnan(v) and
                                                   math.isnan(out["metrics"][k][i])), k
    bad = simulate3_batch(plants[:1], ctrl, slew, actuator=wh, duration=10.0, dt=3e-3)
    assert math.isnan(bad["metrics"]["peak_energy"][0]) and "multiple of dt" in bad["errors"][0]


@pytest.mark.parametrize("kw, match", [
    (dict(plants="ab"), "plants = 'ab': must be a list of FlexibleSpacecraft3"),
    (dict(plants=[1.0]), r"plants\[0\] = 1.0: must be a FlexibleSpacecraft3"),
    (dict(tolerance=-1.0), "tolerance = -1.0: must be > 0"),
    (dict(tolerance="x"), "tolerance = 'x': must be a real number"),
    (dict(residual_after=float("nan")), "residual_after = nan: must be finite"),
    (dict(durration=2.0), "'durration': not an option of simulate3"),
    (dict(actuators=[BodyTorque(0.5)]), "actuator and actuators: both given"),
])
def test_batch_refuses_what_is_wrong_for_every_run(kw, match):
    # found by a red-team pass: these came back as one error row per plant (a string iterated
    # as plants), or as a raw TypeError; a mistake of the call is the call's error
    from flexslew.three_axis import simulate3_batch
    p = FlexibleSpacecraft3(np.diag([42.0, 28.0, 36.0]), [[0.0, 0.0, 2.83]], [3.161], 0.004)
    args = dict(plants=[p], actuator=BodyTorque(0.5), duration=1.0, dt=5e-3)
    args.update(kw)
    plants = args.pop("plants")
    with pytest.raises(SimulationError, match=match):
        simulate3_batch(plants, None, None, **args)
