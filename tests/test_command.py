"""Tests of flexslew.command against closed forms, quadrature and second methods.

Each test names the independent truth it checks. No engine run is needed.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from flexslew.command import (DEFAULT_MARGIN, BangBang, Command, Cycloidal, Profile, RasterScan,
                              SCurve, Shaped, SineScan, Step, Versine, required_torque, shaped,
                              torque_ratio, torque_warning)
from flexslew.errors import ScenarioError, SimulationError
from flexslew.shaping import zv, zvd, zvdd

PROP = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

REST = [BangBang(0.5, 0.01), Versine(0.5, 30.0), Cycloidal(0.5, 30.0),
        SCurve(0.5, 0.02, 0.003, 0.001),     # all limits reached
        SCurve(0.5, 0.004, 0.003, 0.001),    # rate reached before accel
        SCurve(0.5, 1.0, 0.003, 0.001),      # accel reached, rate not
        SCurve(0.01, 0.02, 0.003, 0.001),    # neither reached
        SCurve(0.5, 0.02, 0.003, math.inf),  # bang-coast-bang
        SCurve(-0.7, 0.02, 0.003, 0.001, start=0.2)]


def _smooth_accel(cmd):
    """Accel continuous and zero at both ends: cycloidal, jerk-limited S-curve, scans."""
    return (isinstance(cmd, (Cycloidal, SineScan, RasterScan))
            or (isinstance(cmd, SCurve) and math.isfinite(cmd.max_jerk)))

SCANS = [SineScan(0.1, 0.05, cycles=3), SineScan(-0.08, 0.3, center=0.1, duration=100.0, ramp=30.0),
         RasterScan(0.1, 0.01, 20.0, passes=4), RasterScan(0.05, 0.02, 5.0, center=-0.1, passes=3),
         RasterScan(0.05, 0.01, 20.0, passes=3)]   # first sweep of zero length
ALL = REST + SCANS


def _s(cmd, t):
    return [np.asarray(x, dtype=float) for x in cmd.sample(np.asarray(t, dtype=float))]


def _interior(cmd, n=400):
    """Times inside [0, end] at least 1e-3 of the span away from every breakpoint."""
    T = cmd.end_time
    t = np.linspace(0.0, T, n)[1:-1]
    b = np.asarray(cmd.breakpoints)
    return t[np.min(np.abs(t[:, None] - b[None, :]), axis=1) > 1e-3 * T]


# ------------------------------------------------------------------------------ rest to rest
@pytest.mark.parametrize("cmd", REST, ids=repr)
def test_rest_to_rest_endpoints(cmd):
    # closed form: theta(0) = start, theta(T) = start + angle, at rest at both ends
    T, eps = cmd.end_time, 1e-9 * cmd.end_time
    th, r, a = _s(cmd, [-1.0, 0.0, T - eps, T, T + 5.0])
    assert th[0] == th[1] == cmd.initial == cmd.start
    assert th[3] == th[4] == cmd.final == cmd.start + cmd.angle
    assert abs(th[2] - cmd.final) <= 1e-12 * abs(cmd.angle)
    assert r[0] == r[1] == r[3] == r[4] == 0.0
    assert abs(r[2]) <= 1e-8 * cmd.peak_rate
    assert a[0] == a[3] == a[4] == 0.0
    if _smooth_accel(cmd):
        assert a[1] == 0.0 and abs(a[2]) <= 1e-6 * cmd.peak_accel


@pytest.mark.parametrize("cmd", REST, ids=repr)
def test_rest_to_rest_integrals(cmd):
    # quadrature (scipy.integrate.quad over the pieces): int accel = rate, int rate = theta
    T = cmd.end_time
    pts = [p for p in cmd.breakpoints if 0 < p < T]
    for tq in (0.3 * T, 0.5 * T, 0.77 * T, T):
        iv = quad(lambda x: _s(cmd, x)[2], 0.0, tq, points=[p for p in pts if p < tq] or None,
                  epsabs=1e-14, epsrel=1e-13, limit=200)[0]
        it = quad(lambda x: _s(cmd, x)[1], 0.0, tq, points=[p for p in pts if p < tq] or None,
                  epsabs=1e-14, epsrel=1e-13, limit=200)[0]
        th, r, _ = _s(cmd, tq - 1e-12 * T)
        assert iv == pytest.approx(float(r), abs=1e-10 * cmd.peak_rate)
        assert it == pytest.approx(float(th) - cmd.start, abs=1e-10 * abs(cmd.angle))
    assert it == pytest.approx(cmd.angle, rel=1e-10)


@pytest.mark.parametrize("cmd", ALL, ids=repr)
def test_continuity(cmd):
    # central finite differences (h = 1e-5 T, truncation ~ h^2 theta''' / 6) of theta against
    # rate and of rate against accel, away from breakpoints; at breakpoints theta and rate are
    # continuous (and accel too where the type promises it) to O(h)
    T = cmd.end_time
    h = 1e-5 * T
    t = _interior(cmd)
    th_p, r_p, a_p = _s(cmd, t + h)
    th_m, r_m, a_m = _s(cmd, t - h)
    _, r, a = _s(cmd, t)
    assert np.max(np.abs((th_p - th_m) / (2 * h) - r)) <= 1e-6 * cmd.peak_rate
    assert np.max(np.abs((r_p - r_m) / (2 * h) - a)) <= 1e-6 * cmd.peak_accel
    b = np.asarray(cmd.breakpoints)
    d = 1e-9 * T
    lo, hi = _s(cmd, b - d), _s(cmd, b + d)
    assert np.max(np.abs(lo[0] - hi[0])) <= 4 * d * cmd.peak_rate + 1e-15
    assert np.max(np.abs(lo[1] - hi[1])) <= 4 * d * cmd.peak_accel + 1e-15
    if _smooth_accel(cmd):
        jerk = cmd.peak_accel / T * 1e3          # generous bound on |jerk|
        assert np.max(np.abs(lo[2] - hi[2])) <= 4 * d * jerk


def test_bang_bang_minimum_time():
    # T = 2 sqrt(|A|/a); the user case: 30 deg, 0.2 N m, 1200 kg m^2 -> about 112 s
    A, u, J = math.radians(30), 0.2, 1200.0
    bb = BangBang.from_torque(A, u, J, margin=1.0)
    assert bb.end_time == pytest.approx(2 * math.sqrt(A * J / u), rel=1e-15)
    assert 112.0 < bb.end_time < 112.2
    bb8 = BangBang.from_torque(-A, u, J)
    assert bb8.max_accel == pytest.approx(DEFAULT_MARGIN * u / J, rel=1e-15)
    assert bb8.end_time == pytest.approx(2 * math.sqrt(A / bb8.max_accel), rel=1e-15)
    assert bb8.peak_rate == pytest.approx(math.sqrt(A * bb8.max_accel), rel=1e-15)
    assert BangBang.for_duration(A, 50.0).end_time == pytest.approx(50.0, rel=1e-14)


def test_scurve_segments_hand_derived():
    # segment durations derived by hand (docs/manoeuvres.md):
    # all limits: Tj = a/j = 3, hold = v/a - Tj = 11/3, coast = A/v - (Tj + v/a) = 46/3
    assert SCurve(0.5, 0.02, 0.003, 0.001).segments == pytest.approx(
        (3, 11 / 3, 3, 46 / 3, 3, 11 / 3, 3), rel=1e-13)
    # v j = 4e-6 < a^2 = 9e-6: rate reached first, Tj = sqrt(v/j) = 2, no hold, coast 125 - 4
    assert SCurve(0.5, 0.004, 0.003, 0.001).segments == pytest.approx(
        (2, 0, 2, 121, 2, 0, 2), rel=1e-13, abs=1e-12)
    # rate not reached, A = 0.5 >= 2 a^3/j^2 = 0.054: Tj = 3, Ta^2 - 3 Ta - A/a = 0
    Ta = 1.5 + math.sqrt(2.25 + 0.5 / 0.003)
    assert SCurve(0.5, 1.0, 0.003, 0.001).segments == pytest.approx(
        (3, Ta - 6, 3, 0, 3, Ta - 6, 3), rel=1e-13, abs=1e-12)
    # neither: A = 0.01 < 0.054: 2 j Tj^3 = A, Tj = 5^(1/3)
    Tj = 5 ** (1 / 3)
    c = SCurve(0.01, 0.02, 0.003, 0.001)
    assert c.segments == pytest.approx((Tj, 0, Tj, 0, Tj, 0, Tj), rel=1e-13, abs=1e-12)
    assert c.peak_accel == pytest.approx(0.001 * Tj, rel=1e-13)
    # no jerk limit: bang-coast-bang, accel v/a = 20/3, coast A/v - v/a = 25 - 20/3
    assert SCurve(0.5, 0.02, 0.003, math.inf).segments == pytest.approx(
        (0, 20 / 3, 0, 25 - 20 / 3, 0, 20 / 3, 0), rel=1e-13, abs=1e-12)


def test_scurve_without_rate_and_jerk_limits_is_bang_bang():
    # second method: the S-curve with v = j = inf is the bang-bang closed form
    s, b = SCurve(-0.3, math.inf, 0.002, math.inf), BangBang(-0.3, 0.002)
    assert s.end_time == pytest.approx(b.end_time, rel=1e-15)
    t = np.linspace(-1, b.end_time + 1, 1001)
    for x, y in zip(_s(s, t), _s(b, t)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-14)


def test_timed_closed_forms():
    # the written-out formulas and their peaks: versine pi A/(2T), pi^2 A/(2T^2); cycloidal
    # 2A/T, 2 pi A/T^2
    A, T = 0.4, 20.0
    t = np.linspace(0, T, 201)[:-1]
    v, c = Versine(A, T), Cycloidal(A, T)
    np.testing.assert_allclose(_s(v, t)[0], A / 2 * (1 - np.cos(np.pi * t / T)), atol=1e-15)
    np.testing.assert_allclose(_s(c, t)[0], A * (t / T - np.sin(2 * np.pi * t / T) / (2 * np.pi)),
                               atol=1e-15)
    assert (v.peak_rate, v.peak_accel) == pytest.approx((math.pi * A / (2 * T),
                                                         math.pi ** 2 * A / (2 * T ** 2)))
    assert (c.peak_rate, c.peak_accel) == pytest.approx((2 * A / T, 2 * math.pi * A / T ** 2))
    # the dense sample never exceeds the stated peaks
    for cmd in (v, c):
        _, r, a = _s(cmd, np.linspace(0, T, 100001))
        assert np.max(np.abs(r)) <= cmd.peak_rate * (1 + 1e-12)
        assert np.max(np.abs(a)) <= cmd.peak_accel * (1 + 1e-12)


@pytest.mark.parametrize("cmd", REST, ids=repr)
def test_negative_angle_mirrors(cmd):
    # mirror: (theta - start) of the slew by -A is minus that of the slew by +A; rate and
    # accel change sign exactly
    kw = {k: getattr(cmd, k) for k in cmd.__dataclass_fields__}
    kw["angle"] = -kw["angle"]
    neg = type(cmd)(**kw)
    t = np.linspace(-1, cmd.end_time + 1, 777)
    p, n = _s(cmd, t), _s(neg, t)
    np.testing.assert_allclose(n[0] - cmd.start, -(p[0] - cmd.start), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(n[1], -p[1])
    np.testing.assert_array_equal(n[2], -p[2])


@pytest.mark.parametrize("cmd", [BangBang(0.0, 0.1), Versine(0.0, 0.0), Cycloidal(0.0, 5.0),
                                 SCurve(0.0, 1, 1, 1), BangBang.from_torque(0.0, 0.2, 1200),
                                 Versine.from_limits(0.0, 1.0), SCurve.for_duration(0.0, 3.0),
                                 BangBang.for_duration(0.0, 3.0), SineScan(0.0, 1.0, cycles=2)],
                         ids=repr)
def test_zero_angle_is_a_valid_hold(cmd):
    th, r, a = _s(cmd, np.linspace(-1, 10, 50))
    assert np.all(th == cmd.initial) and not r.any() and not a.any()
    assert cmd.peak_rate == 0.0 and cmd.peak_accel == 0.0


def test_sizing_from_torque_and_duration():
    A, u, J = math.radians(30), 0.2, 1200.0
    a = DEFAULT_MARGIN * u / J
    for cls in (Versine, Cycloidal):
        c = cls.from_torque(A, u, J)
        assert c.peak_accel == pytest.approx(a, rel=1e-14)
        assert required_torque(c, J) == pytest.approx(DEFAULT_MARGIN * u, rel=1e-14)
        assert cls.for_duration(A, 77.0).end_time == 77.0
        r = cls.from_torque(A, u, J, max_rate=1e-3)       # rate limit binds here
        assert r.peak_rate == pytest.approx(1e-3, rel=1e-14) and r.peak_accel < a
    s = SCurve.from_torque(A, u, J, max_rate=2e-3, max_jerk=1e-5)
    assert s.peak_accel <= a * (1 + 1e-12) and s.peak_rate <= 2e-3 * (1 + 1e-12)
    d = SCurve.for_duration(A, 150.0, accel_fraction=0.25, jerk_fraction=0.5)
    assert d.end_time == pytest.approx(150.0, rel=1e-13)
    assert d.segments == pytest.approx((9.375, 18.75, 9.375, 75, 9.375, 18.75, 9.375), rel=1e-12)


# ------------------------------------------------------------------------------ hypothesis
limits = st.floats(1e-4, 1e2)
angles = st.floats(-10.0, 10.0).filter(lambda x: x == 0 or abs(x) > 1e-6)


def _dense_max(cmd):
    t = np.concatenate([np.linspace(0, cmd.end_time, 4001), np.asarray(cmd.breakpoints)])
    _, r, a = _s(cmd, t)
    return np.max(np.abs(r)), np.max(np.abs(a))


@PROP
@given(A=angles, v=limits | st.just(math.inf), a=limits, j=limits | st.just(math.inf))
def test_scurve_sizing_property(A, v, a, j):
    # the limits are never exceeded (1e-12 relative), the end angle is reached (1e-12 relative)
    c = SCurve(A, v, a, j)
    assert min(c.segments) >= 0
    rmax, amax = _dense_max(c)
    for got in (c.peak_rate, rmax):
        assert got <= v * (1 + 1e-12)
    for got in (c.peak_accel, amax):
        assert got <= a * (1 + 1e-12)
    assert c.peak_jerk <= j * (1 + 1e-12)
    assert rmax <= c.peak_rate * (1 + 1e-12) and amax <= c.peak_accel * (1 + 1e-12)
    th = _s(c, [c.end_time / 2, c.end_time * (1 - 1e-15), c.end_time])[0]
    assert abs(th[2] - A) <= 1e-12 * abs(A) and abs(th[1] - A) <= 1e-12 * abs(A) + 1e-300
    assert abs(th[0] - A / 2) <= 1e-12 * abs(A)
    # minimum time: one limit binds (peak within 1e-12 of a limit) unless the angle is 0
    if A != 0:
        near = [c.peak_rate / v, c.peak_accel / a]
        assert max(near) >= 1 - 1e-12 or c.segments[1] == 0


@PROP
@given(A=angles, a=limits, v=limits | st.just(math.inf),
       cls=st.sampled_from([Versine, Cycloidal, BangBang]))
def test_timed_sizing_property(A, a, v, cls):
    c = cls.from_limits(A, a) if cls is BangBang else cls.from_limits(A, a, max_rate=v)
    rmax, amax = _dense_max(c)
    assert max(c.peak_accel, amax) <= a * (1 + 1e-12)
    if cls is not BangBang:
        assert max(c.peak_rate, rmax) <= v * (1 + 1e-12)
    assert abs(_s(c, c.end_time)[0] - A) <= 1e-12 * abs(A)


@PROP
@given(A=angles.filter(bool), T=st.floats(1e-2, 1e4), f=st.floats(0.05, 0.5),
       g=st.floats(0.05, 1.0))
def test_scurve_for_duration_property(A, T, f, g):
    c = SCurve.for_duration(A, T, accel_fraction=f, jerk_fraction=g)
    assert c.end_time == pytest.approx(T, rel=1e-12)
    assert abs(_s(c, T)[0] - A) <= 1e-12 * abs(A)


# ------------------------------------------------------------------------------ step, shaping
def test_step_is_todays_behaviour():
    s = Step(0.5)
    th, r, a = _s(s, [-1e-9, 0.0, 3.0])
    assert th.tolist() == [0.0, 0.5, 0.5] and not r.any() and not a.any()
    assert s.needs_reference and s.peak_accel == math.inf and s.end_time == 0.0
    assert torque_warning(s, 1200.0, 0.2) is None
    assert Step.from_deg(30).target == math.radians(30)


@pytest.mark.parametrize("shaper", [zv(3.16), zvd(0.9, 0.005), zvdd(2.6, 0.01) * zv(7.1, 0.01)],
                         ids=["zv", "zvd", "zvdd*zv"])
@pytest.mark.parametrize("dt", [0.01, 0.0123])
def test_shaped_step_equals_shaper_step(shaper, dt):
    # the identity the engine relies on: bit for bit on the grid and off it
    target = math.radians(30)
    s = shaped(Step(target), shaper)
    th, r, a = s.on_grid(int(12 / dt), dt)
    t = np.arange(int(12 / dt) + 1) * dt
    np.testing.assert_array_equal(th, shaper.step(t, target))
    tr = np.random.default_rng(7).uniform(-1, 12, 500)
    np.testing.assert_array_equal(_s(s, tr)[0], shaper.step(tr, target))
    assert not r.any() and not a.any()
    assert s.end_time == shaper.duration and s.needs_reference
    moved = shaped(Step(target, start=-0.25), shaper)
    np.testing.assert_array_equal(_s(moved, tr)[0], -0.25 + shaper.step(tr, target + 0.25))


@pytest.mark.parametrize("cmd", [BangBang(0.5, 0.01), SCurve(-0.5, 0.02, 0.003, 0.001),
                                 SineScan(0.1, 0.5, cycles=3), RasterScan(0.1, 0.01, 20.0)],
                         ids=repr)
def test_shaped_is_the_convolution(cmd):
    # second method: the sum over impulses written out, with theta(t < 0) = initial
    sh = zvd(0.9, 0.005) * zv(2.6, 0.005)
    s = cmd.shaped(sh)
    t = np.linspace(-1, s.end_time + 2, 2003)
    want = [np.zeros_like(t) for _ in range(3)]
    for tk, ak in zip(sh.times, sh.amplitudes):
        for w, x in zip(want, _s(cmd, t - tk)):
            w += ak * x
    for got, w in zip(_s(s, t), want):
        np.testing.assert_allclose(got, w, rtol=0, atol=1e-14)
    assert s.end_time == pytest.approx(cmd.end_time + sh.duration, rel=1e-15)
    assert s.final == cmd.final
    # shaping never raises the peaks (a convex combination of shifted copies, amplitudes > 0)
    assert s.peak_accel <= cmd.peak_accel * (1 + 1e-9)
    _, r, a = _s(s, np.linspace(0, s.end_time, 200001))
    assert s.peak_rate >= np.max(np.abs(r)) * (1 - 1e-12)
    assert s.peak_accel >= np.max(np.abs(a)) * (1 - 1e-12)
    assert s.peak_rate <= np.max(np.abs(r)) * (1 + 1e-6)


# ------------------------------------------------------------------------------ scans
def test_sine_scan():
    A, w, c = 0.1, 0.05, 0.2
    s = SineScan(A, w, center=c, cycles=4)
    P = 2 * math.pi / w
    assert s.end_time == pytest.approx(4 * P, rel=1e-15)
    # steady part: exactly c + A sin(w t); zero net, at rest at both ends
    t = np.linspace(P, 3 * P, 101)
    np.testing.assert_allclose(_s(s, t)[0], c + A * np.sin(w * t), rtol=0, atol=1e-15)
    th, r, a = _s(s, [0.0, s.end_time * (1 - 1e-12), s.end_time])
    assert th[0] == th[2] == c == s.final == s.initial
    assert abs(r[0]) < 1e-15 and abs(r[1]) < 1e-9 * A * w and abs(a[0]) < 1e-15
    # peaks: polished numerical maximum vs a 2e6-point brute force (sampling error ~1e-11)
    _, rb, ab = _s(s, np.linspace(0, s.end_time, 2_000_001))
    assert s.peak_rate == pytest.approx(np.max(np.abs(rb)), rel=1e-9)
    assert s.peak_accel == pytest.approx(np.max(np.abs(ab)), rel=1e-9)
    assert s.peak_rate >= A * w * (1 - 1e-12)


def test_raster_scan():
    A, w, Tt = 0.1, 0.01, 20.0
    s = RasterScan(A, w, Tt, passes=4)
    t = np.linspace(0, s.end_time, 400001)
    th, r, a = _s(s, t)
    # sweeps at constant rate +-w covering [-A, A]; overshoot at a turn w Tt (1/4 + 1/pi^2)
    assert set(np.unique(np.round(r[np.abs(np.abs(r) - w) < 1e-15] / w))) == {-1.0, 1.0}
    assert np.max(th) == pytest.approx(A + w * Tt * (0.25 + 1 / math.pi ** 2), rel=1e-9)
    assert np.min(th) == pytest.approx(-A - w * Tt * (0.25 + 1 / math.pi ** 2), rel=1e-9)
    assert np.max(np.abs(a)) == pytest.approx(4 * w / Tt, rel=1e-9)
    assert s.peak_accel == 4 * w / Tt and s.peak_rate == w
    # duration by hand: 2 half blends + 3 turns + sweeps (A - w Tt/4) * 2 / w + 2 * (2A/w)
    assert s.end_time == pytest.approx(Tt + 3 * Tt + 2 * (A - w * Tt / 4) / w + 2 * (2 * A / w),
                                       rel=1e-14)
    assert _s(s, s.end_time)[0] == 0.0 and abs(th[-1]) < 1e-12


# ------------------------------------------------------------------------------ profile
def test_hermite_reproduces_cubic_and_quintic():
    # the cubic Hermite is exact for a cubic; the quintic Hermite for a quintic
    t = np.array([0.0, 0.7, 1.5, 3.0, 4.2])
    p3 = np.polynomial.Polynomial([0.1, -0.2, 0.3, -0.05])
    p5 = np.polynomial.Polynomial([0.0, 0.1, -0.2, 0.03, 0.01, -0.002])
    x = np.linspace(0, 4.2, 97)[:-1]
    for p, acc in ((p3, False), (p5, True)):
        prof = Profile(t, p(t), p.deriv()(t), p.deriv(2)(t) if acc else None)
        for got, want in zip(_s(prof, x), (p(x), p.deriv()(x), p.deriv(2)(x))):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # not-a-knot spline reproduces a cubic too; clamped gives zero end rates; holds outside
    sp = Profile(t, p3(t), interpolation="spline-not-a-knot")
    np.testing.assert_allclose(_s(sp, x)[1], p3.deriv()(x), rtol=0, atol=1e-12)
    cl = Profile(t + 1.0, p3(t))
    th, r, a = _s(cl, [0.0, 1.0, 5.2 - 1e-12, 5.2, 9.0])
    assert th[0] == th[1] == p3(0.0) and th[3] == th[4] == p3(4.2)
    assert abs(r[1]) < 1e-15 and abs(r[2]) < 1e-9 and r[3] == r[4] == 0.0
    assert (cl.initial, cl.final, cl.end_time) == (p3(0.0), p3(4.2), 5.2)


def test_profile_peaks_exact():
    # exact piecewise-polynomial maxima vs a dense sample (never below it, within its error)
    t = np.linspace(0, 10, 12)
    th = 0.5 * (1 - np.cos(np.pi * t / 10))
    for prof in (Profile(t, th), Profile(t, th, 0.05 * np.pi * np.sin(np.pi * t / 10))):
        _, r, a = _s(prof, np.linspace(0, 10, 1_000_001)[:-1])
        assert prof.peak_rate >= np.max(np.abs(r)) * (1 - 1e-13)
        assert prof.peak_rate == pytest.approx(np.max(np.abs(r)), rel=1e-9)
        assert prof.peak_accel >= np.max(np.abs(a)) * (1 - 1e-13)
        assert prof.peak_accel == pytest.approx(np.max(np.abs(a)), rel=1e-5)


def test_profile_from_function():
    f = lambda t: 0.3 * np.sin(t) ** 2  # noqa: E731
    p = Profile.from_function(f, 6.0, samples=301)
    q = Profile(np.linspace(0, 6, 301), f(np.linspace(0, 6, 301)))
    x = np.linspace(0, 6, 50)
    np.testing.assert_array_equal(_s(p, x)[0], _s(q, x)[0])
    ps = Profile.from_function(lambda t: 0.3 * math.sin(t) ** 2, 6.0, samples=301,
                               rate=lambda t: 0.3 * math.sin(2 * t), vectorized=False)
    assert ps.interpolation == "hermite"
    np.testing.assert_allclose(_s(ps, x)[0], f(x), atol=1e-6)
    with pytest.raises(SimulationError, match="shape"):
        Profile.from_function(lambda t: 1.0, 5.0)
    with pytest.raises(SimulationError, match=r"f\(t = .*must be finite"):
        Profile.from_function(lambda t: np.where(t > 2, np.nan, t), 5.0)
    with pytest.raises(SimulationError, match="callable"):
        Profile.from_function(3.0, 5.0)


def test_profile_array_errors():
    t = [0.0, 1.0, 2.0]
    cases = [
        (dict(t=[0.0], theta=[1.0]), "at least 2"),
        (dict(t=[0.0, 2.0, 1.0], theta=[0, 1, 2]), r"t\[2\] = 1.0: is before"),
        (dict(t=[0.0, 1.0, 1.0], theta=[0, 1, 1]), r"t\[2\] = 1.0: repeats"),
        (dict(t=[0.0, 1.0, 1.0], theta=[0, 1, 2]), "jump in angle"),
        (dict(t=t, theta=[0, np.nan, 1]), r"theta\[1\] = nan: must be finite"),
        (dict(t=[0, np.inf, 2], theta=[0, 1, 1]), r"t\[1\] = inf"),
        (dict(t=t, theta=[0, 1]), "one per time"),
        (dict(t=[-1.0, 0, 1], theta=[0, 1, 1]), ">= 0 s"),
        (dict(t=t, theta=[0, 1, 1], accel=[0, 0, 0]), "without rate"),
        (dict(t=t, theta=[0, 1, 2], rate=[0.0, 0.0, 0.0]), r"theta\[1\] = 1.0: the angle changes"),
        (dict(t=t, theta=[0, 1, 2], rate=[0.0, 0.49, 0.0]), r"theta\[1\] = 1.0: .* jump in angle"),
        (dict(t=t, theta=[0, 1, 2], interpolation="cubic"), "interpolation"),
        (dict(t=t, theta=[0, 1, 2], rate=[1, 1, 1], interpolation="spline-clamped"), "ignore"),
        (dict(t=t, theta=[0, 1, 2], interpolation="hermite"), "needs the rate"),
        (dict(t=[[0, 1]], theta=[[0, 1]]), "one-dimensional"),
    ]
    for kw, msg in cases:
        with pytest.raises(SimulationError, match=msg):
            Profile(**kw)
    # the jump rule's bound: 2 x the larger end rate x dt (+1e-6 rad) passes, more is refused;
    # jump_factor = inf turns it off
    Profile(t, [0, 1, 2], [1.0, 1.0, 1.0])
    Profile(t, [0, 1, 2], [0.0, 0.5, 0.0])
    Profile(t, [0, 1, 2], [0.0, 0.0, 0.0], jump_factor=math.inf)


# ------------------------------------------------------------------------------ CSV
def test_csv_round_trip(tmp_path):
    t = np.linspace(0, 7, 57)
    th = 0.3 * (1 - np.cos(t))
    for prof in (Profile(t, th), Profile(t, th, 0.3 * np.sin(t)),
                 Profile(t, th, 0.3 * np.sin(t), 0.3 * np.cos(t))):
        p = tmp_path / "p.csv"
        prof.to_csv(p)
        back = Profile.from_csv(p)
        for k in ("t", "theta", "rate", "accel"):
            a, b = getattr(prof, k), getattr(back, k)
            assert (a is None and b is None) or np.array_equal(a, b)
        x = np.linspace(-1, 8, 101)
        for u, v in zip(_s(prof, x), _s(back, x)):
            np.testing.assert_array_equal(u, v)


def test_csv_degrees_comments_blank_lines(tmp_path):
    p = tmp_path / "deg.csv"
    p.write_text("# a comment\nt_s, theta_deg ,rate_deg_s\n\n0,0,0\n1,1,1.5\n2,3,1.5\n",
                 encoding="utf-8")
    prof = Profile.from_csv(p)
    np.testing.assert_array_equal(prof.theta, np.array([0, 1, 3]) * (math.pi / 180))
    np.testing.assert_array_equal(prof.rate, np.array([0, 1.5, 1.5]) * (math.pi / 180))


CSV_ERRORS = [
    ("t_s,theta_rad\n0,0\n2,1\n1,2\n", r"row 4, column t_s: t\[?.*is before|row 4, column t_s"),
    ("t_s,theta_rad\n0,0\n1,1\n1,1\n", "row 4, column t_s = 1.0: repeats"),
    ("t_s,theta_rad\n0,0\n1,1\n1,2\n", "row 4, column t_s = 1.0: repeats .* jump in angle"),
    ("t_s,theta_rad\n0,0\n1,nan\n", "row 3, column theta_rad = nan: must be finite"),
    ("t_s,theta_deg\n0,0\n1,inf\n", "row 3, column theta_deg = inf"),
    ("t_s,theta_rad\n0,0\n", "column t_s: has 1 sample"),
    ("t_s,theta_rad\n", "has 0 sample"),
    ("", "is empty"),
    ("t_s,theta_rad,rate_rad_s\n0,0,0\n1,1,0\n", "row 3, column theta_rad = 1.0: the angle "
                                                 "changes .* jump in angle"),
    ("t_s,theta_rad,colour\n0,0,1\n", "row 1, column 'colour': unknown column"),
    ("t_s,theta_rad,theta_deg\n0,0,0\n", "both give the theta"),
    ("t_s,rate_rad_s\n0,0\n", "no theta_rad or theta_deg column"),
    ("theta_rad\n0\n", "no t_s column"),
    ("t_s,theta_rad\n0,0\n1\n", "row 3: has 1 fields, the header has 2"),
    ("t_s,theta_rad\n0,0\n1,__import__('os')\n", r"row 3, column theta_rad: .* is not a number"),
    ("t_s,theta_rad\n0,0\n1,\"1\"x\n", "row 3: malformed CSV"),
    ("t_s,theta_rad\n0,0\n1,\"1\n", "malformed CSV"),
    ("t_s,theta_rad,accel_rad_s2\n0,0,0\n1,1,0\n", "without rate"),
]


@pytest.mark.parametrize("text,msg", CSV_ERRORS, ids=[m[:30] for _, m in CSV_ERRORS])
def test_csv_errors(tmp_path, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=msg) as exc:
        Profile.from_csv(p)
    assert str(p) in str(exc.value)


def test_csv_not_utf8_and_missing(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes("t_s,theta_rad\n0,0\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"row 3: byte 23 is not UTF-8"):
        Profile.from_csv(p)
    with pytest.raises(ScenarioError, match="cannot read"):
        Profile.from_csv(tmp_path / "nope.csv")


# ------------------------------------------------------------------------------ grid, torque
@pytest.mark.parametrize("cmd", ALL, ids=repr)
def test_on_grid_is_sample_at_k_dt(cmd):
    th, r, a = cmd.on_grid(500, cmd.end_time / 400)
    t = np.arange(501) * (cmd.end_time / 400)
    for x, y in zip((th, r, a), _s(cmd, t)):
        assert x.shape == (501,)
        np.testing.assert_array_equal(x, y)
    assert isinstance(cmd, Command)


def test_on_grid_errors():
    with pytest.raises(SimulationError, match="steps"):
        Step(1.0).on_grid(-1, 0.1)
    with pytest.raises(SimulationError, match="dt"):
        Step(1.0).on_grid(10, 0.0)
    with pytest.raises(SimulationError, match="finite"):
        Step(1.0).sample([0.0, np.nan])


def test_torque_check():
    # required = J max|accel|; the ratio says by how much the actuator falls short
    J, u = 1200.0, 0.2
    fast = BangBang(math.radians(30), 2 * u / J)
    assert required_torque(fast, J) == pytest.approx(2 * u, rel=1e-15)
    assert torque_ratio(fast, J, u) == pytest.approx(2.0, rel=1e-15)
    msg = torque_warning(fast, J, u)
    assert "asks for 0.4 N m" in msg and "has 0.2 N m" in msg and "(2 x)" in msg
    assert torque_warning(BangBang.from_torque(math.radians(30), u, J), J, u) is None
    with pytest.raises(SimulationError, match="J"):
        required_torque(fast, -1.0)


@pytest.mark.parametrize("make,msg", [
    (lambda: Versine(0.5, -1.0), "duration"),
    (lambda: Versine(np.nan, 1.0), "angle"),
    (lambda: BangBang(0.5, 0.0), "max_accel"),
    (lambda: SCurve(0.5, 1.0, math.inf, math.inf), "at least one must be finite"),
    (lambda: SCurve(0.5, -1.0, 1.0, 1.0), "max_rate"),
    (lambda: SCurve.for_duration(0.5, 10.0, accel_fraction=0.7), "accel_fraction"),
    (lambda: BangBang.from_torque(0.5, 0.2, 1200.0, margin=1.5), "margin"),
    (lambda: Versine.from_torque(0.5, 0.2, 0.0), "J"),
    (lambda: SineScan(0.1, 0.05), "exactly one"),
    (lambda: SineScan(0.1, 0.05, cycles=1), "ramp"),
    (lambda: SineScan(0.1, -0.05, cycles=3), "frequency"),
    (lambda: RasterScan(0.01, 0.01, 20.0), "turn_time"),
    (lambda: RasterScan(0.1, 0.01, 20.0, passes=1), "passes"),
    (lambda: Shaped(Step(1.0), "zv"), "shaper"),
])
def test_parameter_errors(make, msg):
    with pytest.raises(SimulationError, match=msg):
        make()


def test_docs_example_runs():
    # the page's example runs as written, and its stated 112.1 s is the closed form
    page = Path(__file__).resolve().parents[1] / "docs" / "manoeuvres.md"
    code = re.search(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), re.S).group(1)
    ns: dict = {}
    exec(code, ns)  # noqa: S102 - our own documentation
    assert ns["bb"].end_time == pytest.approx(112.1, abs=0.05)
    assert ns["theta"].shape == (20001,) and ns["cmd"].end_time > ns["sc"].end_time


def test_shaped_long_profile_peaks_bounded():
    # many knots x impulses: the numerical peak search stays bounded and still finds the peak
    # (a fine versine: peaks within the shaped closed-form bounds, never above the unshaped)
    t = np.linspace(0, 100, 5001)
    v = Versine(0.5, 100.0)
    p = Profile(t, *_s(v, t)[:2])
    s = shaped(p, zvd(0.9, 0.005) * zv(2.6, 0.005))
    assert len(s.breakpoints) > 20000
    assert s.peak_rate <= v.peak_rate * (1 + 1e-6)
    _, r, _ = _s(s, np.linspace(0, s.end_time, 100001))
    assert s.peak_rate >= np.max(np.abs(r)) * (1 - 1e-12)


@pytest.mark.parametrize("t, theta, match", [
    ([0.0, 5e-324, 2.0], [0.0, 1.0, 1.0], r"t\[1\] = 5e-324: only 4.94e-324 s after"),
    ([0.0, 4.35e-274, 2.0], [0.0, 1.0, 1.0], "near-duplicate time stamp"),
    ([0.0, 1.0, 2.0], [0.0, 1e308, -1e308], "interpolant's .* is not finite"),
])
def test_profile_near_duplicate_times_and_overflow(t, theta, match):
    # found by tests/test_fuzz_command_sections.py: scipy raised ValueError, or the sampled
    # profile was not finite; now a SimulationError naming the sample
    with pytest.raises(SimulationError, match=match):
        Profile(np.array(t), np.array(theta))


def test_sizing_beyond_the_float_range_is_a_value_or_a_clear_error():
    # found by the scenario fuzz: a torque limit of 1.8e308 N m sized an S-curve with
    # a = 4.8e306 rad/s^2, and 2 a^3 / j^2 raised OverflowError inside the planner
    from flexslew.errors import SimulationError

    A, j = math.radians(60), math.radians(0.45)
    s = SCurve(A, math.inf, 4.7960865333484044e306, j)
    Tj = (A / (2 * j)) ** (1 / 3)               # the acceleration limit is not reached
    assert s.segments[0] == pytest.approx(Tj, rel=1e-12)
    assert s.peak_accel == pytest.approx(j * Tj, rel=1e-12)
    assert Versine.for_duration(1.0, 1e200).peak_accel == 0.0    # pi^2 A / (2 T^2) underflows
    # found by the scenario fuzz: a cycloidal slew of 1e-300 s sampled NaN (inf * sin 0) at t = 0
    for cls in (Versine, Cycloidal):
        with pytest.raises(SimulationError, match=r"duration = 1e-300 s: too short .* overflows"):
            cls.for_duration(math.radians(1.0), 1e-300)
        c = cls.for_duration(math.radians(1.0), 1e-150)           # the peak 1e298: finite
        assert all(np.all(np.isfinite(a)) for a in c.sample(np.linspace(0.0, 1.0, 5)))
    with pytest.raises(SimulationError, match="max_accel = 0.0: must be > 0"):
        BangBang.for_duration(1.0, 1e200)
