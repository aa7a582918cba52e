"""Tests of flexslew.shaping against closed forms, published values and second methods."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from flexslew.errors import FlexslewError, ShaperError
from flexslew.shaping import (SHAPERS, Shaper, design_robust, design_robust_modes, ei, ei2, ei3,
                              insensitivity, mzv, paper_shaper, parse, residual_phasor,
                              sensitivity, zv, zvd, zvdd, zvddd, zvdn)

ROOT = Path(__file__).resolve().parents[1]
PAPER_W = (3.161, 16.954, 47.233, 94.557, 153.003)
Z = 0.004


def _hand_residual(times, amps, omega, zeta):
    """SPEC §2 formula written out term by term (independent of residual_phasor)."""
    wd = omega * math.sqrt(1 - zeta ** 2)
    c = sum(a * math.exp(zeta * omega * t) * math.cos(wd * t) for t, a in zip(times, amps))
    s = sum(a * math.exp(zeta * omega * t) * math.sin(wd * t) for t, a in zip(times, amps))
    return math.exp(-zeta * omega * times[-1]) * math.hypot(c, s)


# ---------------------------------------------------------------- closed forms (ZV-D^n)
def test_zv_undamped_closed_form():
    # ZV at zeta = 0: A = [1/2, 1/2] at t = [0, pi/omega]
    s = zv(2.0)
    np.testing.assert_allclose(s.amplitudes, [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(s.times, [0.0, math.pi / 2.0], atol=1e-15)


def test_zvd_and_zvdd_undamped_closed_form():
    # binomial amplitudes: ZVD [1, 2, 1]/4, ZVDD [1, 3, 3, 1]/8, half a period apart
    np.testing.assert_allclose(zvd(1.0).amplitudes, [0.25, 0.5, 0.25], atol=1e-15)
    np.testing.assert_allclose(zvdd(1.0).amplitudes, np.array([1, 3, 3, 1]) / 8, atol=1e-15)
    np.testing.assert_allclose(zvdd(1.0).times, math.pi * np.arange(4), atol=1e-14)


def test_zv_damped_closed_form():
    # Singer & Seering (1990): A = [1, K] / (1 + K), K = exp(-zeta pi / sqrt(1 - zeta^2)),
    # t_2 = pi / omega_d
    w, z = 5.0, 0.1
    K = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    s = zv(w, z)
    np.testing.assert_allclose(s.amplitudes, [1 / (1 + K), K / (1 + K)], rtol=1e-14)
    np.testing.assert_allclose(s.times[1], math.pi / (w * math.sqrt(1 - z * z)), rtol=1e-14)


def test_zvdn_aliases_and_impulse_count():
    # zvdn(n) has n + 2 impulses: n = 0, 1, 2 are ZV, ZVD, ZVDD
    for n, f in enumerate((zv, zvd, zvdd)):
        assert zvdn(3.0, 0.02, n) == f(3.0, 0.02)
    assert all(zvdn(1.0, 0.0, n).n_impulses == n + 2 for n in range(8))


@pytest.mark.parametrize("n", range(6))
def test_zvdn_undamped_sensitivity_is_cos_power(n):
    # undamped ZV-D^n: V(r) = |cos(pi r / 2)|^(n + 1), exponent = impulses - 1
    w = 2.5
    r = np.linspace(0.0, 3.0, 301)
    got = zvdn(w, 0.0, n).residual_vibration(w * r)
    np.testing.assert_allclose(got, np.abs(np.cos(np.pi * r / 2)) ** (n + 1), atol=1e-13)


@pytest.mark.parametrize("n", range(5))
@pytest.mark.parametrize("zeta", [0.0, 0.004, 0.1, 0.4])
def test_zvdn_derivative_constraints_eq7(n, zeta):
    # paper Eq. 7: sum_i A_i t_i^p e^{zeta w t_i} {sin, cos}(w_d t_i) = 0 for p = 0..N-2
    # (written out directly); the phasor's omega-derivatives of order 0..n vanish and the
    # (n+1)-th does not
    w = 3.161
    s = zvdn(w, zeta, n)
    wd = w * math.sqrt(1 - zeta ** 2)
    t, a = s.times, s.amplitudes
    for p in range(n + 1):
        scale = np.sum(a * t ** p * np.exp(zeta * w * t))
        assert abs(np.sum(a * t ** p * np.exp(zeta * w * t) * np.sin(wd * t))) < 1e-12 * scale
        assert abs(np.sum(a * t ** p * np.exp(zeta * w * t) * np.cos(wd * t))) < 1e-12 * scale
        assert abs(residual_phasor(t, a, w, zeta, p)) < 1e-12 * max(1, s.duration) ** p
    assert abs(residual_phasor(t, a, w, zeta, n + 1)) > 1e-6


def test_zvdn_residual_scales_with_order():
    # a zero of order n+1: V(w(1+e)) / V(w(1+e/2)) -> 2^(n+1)
    w, z = 4.0, 0.05
    for n in range(4):
        s = zvdn(w, z, n)
        ratio = s.residual_vibration(w * 1.002, z) / s.residual_vibration(w * 1.001, z)
        assert ratio == pytest.approx(2 ** (n + 1), rel=2e-2)


def test_residual_matches_hand_formula():
    # SPEC §2 formula term by term (second method) for a damped convolved shaper
    s = zvdd(3.161, Z) * ei(16.954, Z)
    for w in (1.0, 3.161, 10.0, 16.954, 47.233):
        assert s.residual_vibration(w, Z) == pytest.approx(
            _hand_residual(s.times, s.amplitudes, w, Z), abs=1e-14)


# ---------------------------------------------------------------- MZV
def test_mzv_published_values():
    # Klipper shaper_defs.py MZV (undamped): A = [1 - 1/sqrt2, sqrt2 - 1, 1 - 1/sqrt2] at
    # [0, 3T/8, 3T/4]; the phasors at 0, 135, 270 deg cancel (a vector diagram, Singhose 1994)
    w = 2.0
    s = mzv(w)
    T = 2 * math.pi / w
    np.testing.assert_allclose(s.amplitudes, [1 - 2 ** -0.5, 2 ** 0.5 - 1, 1 - 2 ** -0.5],
                               atol=1e-15)
    np.testing.assert_allclose(s.times, [0, 3 * T / 8, 3 * T / 4], atol=1e-14)
    for z in (0.0, 0.05, 0.3, 0.7):
        assert mzv(w, z).residual_vibration(w, z) < 1e-14


# ---------------------------------------------------------------- EI family
def test_ei_undamped_closed_form():
    # undamped EI: [(1+V)/4, (1-V)/2, (1+V)/4] at [0, T/2, T] (Singhose, Seering & Singer 1994)
    for v in (0.01, 0.05, 0.2):
        s = ei(1.0, 0.0, v)
        np.testing.assert_allclose(s.amplitudes, [(1 + v) / 4, (1 - v) / 2, (1 + v) / 4],
                                   atol=1e-12)
        np.testing.assert_allclose(s.times, [0, math.pi, 2 * math.pi], atol=1e-10)


def test_ei2_undamped_closed_form():
    # Singhose, Porter, Tuttle & Singer (1997): X = (V^2 (sqrt(1-V^2) + 1))^(1/3),
    # A1 = A4 = (3X^2 + 2X + 3V^2) / (16X), A2 = A3 = 1/2 - A1, t = [0, T/2, T, 3T/2]
    for v in (0.02, 0.05, 0.2):
        X = (v * v * (math.sqrt(1 - v * v) + 1)) ** (1 / 3)
        a1 = (3 * X * X + 2 * X + 3 * v * v) / (16 * X)
        s = ei2(1.0, 0.0, v)
        np.testing.assert_allclose(s.amplitudes, [a1, 0.5 - a1, 0.5 - a1, a1], atol=1e-12)
        np.testing.assert_allclose(s.times, math.pi * np.arange(4), atol=1e-10)


def test_ei3_undamped_closed_form():
    # Singhose et al. (1997): A1 = A5 = (1 + 3V + 2 sqrt(2V(V+1))) / 16, A2 = A4 = (1-V)/4,
    # A3 = 1 - 2(A1 + A2), t_i = i T / 2
    for v in (0.02, 0.05, 0.1):
        a1 = (1 + 3 * v + 2 * math.sqrt(2 * v * (v + 1))) / 16
        a2 = (1 - v) / 4
        s = ei3(1.0, 0.0, v)
        np.testing.assert_allclose(s.amplitudes, [a1, a2, 1 - 2 * (a1 + a2), a2, a1],
                                   atol=1e-12)
        np.testing.assert_allclose(s.times, math.pi * np.arange(5), atol=1e-10)


def _humps_and_nulls(s, w, z):
    r = np.linspace(0.3, 1.7, 140001)
    v = s.residual_vibration(w * r, z)
    i = np.arange(1, r.size - 1)
    humps = v[i][(v[i] > v[i - 1]) & (v[i] >= v[i + 1])]
    nulls = v[i][(v[i] < v[i - 1]) & (v[i] <= v[i + 1])]
    return humps, nulls


@pytest.mark.parametrize("design,nh,zetas", [(ei, 1, (0.0, 0.004, 0.1, 0.3)),
                                             (ei2, 2, (0.0, 0.004, 0.1, 0.15)),
                                             (ei3, 3, (0.0, 0.004, 0.1, 0.15))])
def test_ei_family_humps_equal_vtol(design, nh, zetas):
    # the defining constraints, checked on a dense grid (second method): every hump of V
    # equals vtol and the nulls are zero
    w, v = 7.0, 0.05
    for z in zetas:
        s = design(w, z, v)
        humps, nulls = _humps_and_nulls(s, w, z)
        assert humps.size == nh
        np.testing.assert_allclose(humps, v, rtol=1e-6)
        assert np.all(nulls < 1e-4)  # grid-limited; exact zeros are solved to 1e-12


def test_ei_damped_matches_published_curve_fit():
    # Published EI curve fit (Singhose et al.; reproduced in W. Singhose, "Command shaping for
    # flexible systems: a review of the first 50 years", Int. J. Precis. Eng. Manuf. 10 (2009)),
    # valid for 0 <= zeta <= 0.3. The fit normalises t3 = T_d, which moves its hump slightly
    # below the design frequency; our exact solve keeps the hump AT the design frequency, so
    # the two agree after rescaling time to t3 (amplitudes and t2/t3 to fit accuracy), and our
    # t3 / T_d equals the frequency ratio at which the fitted shaper peaks.
    v = 0.05
    for z in (0.0, 0.05, 0.1, 0.2, 0.3):
        a1 = 0.24968 + 0.24961 * v + 0.80008 * z + 1.23328 * v * z + 0.49599 * z ** 2 \
            + 3.17316 * v * z ** 2
        a3 = 0.25149 + 0.21474 * v - 0.83249 * z + 1.41498 * v * z + 0.85181 * z ** 2 \
            - 4.90094 * v * z ** 2
        t2 = (0.49990 + 0.46159 * v * z + 4.26169 * v * z ** 2 + 1.75601 * v * z ** 3
              + 8.57843 * v * v * z - 108.644 * v * v * z ** 2 + 336.989 * v * v * z ** 3)
        s = ei(1.0, z, v)
        Td = 2 * math.pi / math.sqrt(1 - z * z)
        np.testing.assert_allclose(s.amplitudes, [a1, 1 - a1 - a3, a3], atol=3e-3)
        np.testing.assert_allclose(s.times / s.duration, [0, t2, 1.0], atol=2e-3)
        fit = Shaper([0, t2 * Td, Td], np.array([a1, 1 - a1 - a3, a3]) / (1 + 0 * a1))
        r = np.linspace(0.9, 1.1, 20001)
        peak = r[np.argmax(fit.residual_vibration(r, z))]
        assert s.duration / Td == pytest.approx(peak, abs=2e-3)


def test_ei_constraint_residuals_are_tiny():
    # the solved constraint equations themselves (real/imag at nulls, value/slope at humps)
    from flexslew.shaping._designs import _ei_equations, _ei_solve
    for kind, z in (("ei", 0.2), ("ei2", 0.1), ("ei3", 0.1)):
        x = np.array(_ei_solve(kind, z, 0.05))
        assert np.max(np.abs(_ei_equations(x, kind, z, 0.05))) < 1e-11


@pytest.mark.parametrize("kind,zeta,vtol", [
    ("ei3", 0.08, 0.05),    # was a double null at r = 1.316 and a side "hump" at 1.114
    ("ei3", 0.13, 0.001), ("ei3", 0.08, 0.0072), ("ei3", 0.14, 0.0518), ("ei3", 0.15, 0.1),
    ("ei", 0.3, 0.2), ("ei2", 0.15, 0.2), ("ei", 0.0, 1e-5), ("ei2", 0.15, 1e-5),
    ("ei3", 0.15, 1e-5)])
def test_ei_family_proper_where_it_was_degenerate(kind, zeta, vtol):
    # (zeta, vtol) where the former solver (one jump from the undamped closed form to zeta)
    # accepted a wrong root of the same equations, plus the corners of the supported range
    from ei_shape import ei_defects
    s = SHAPERS[kind](1.0, zeta, vtol)
    assert ei_defects(s, kind, zeta, vtol) == []
    Td = 2 * math.pi / math.sqrt(1 - zeta * zeta)
    assert 0.95 <= s.duration / (SHAPERS[kind].periods * Td) <= 1 + 1e-9


def test_ei_shape_check_rejects_the_degenerate_root():
    # the predicate itself fails on the degenerate ei3 root the former solver returned at
    # zeta = 0.08 (a root of the same equations: nulls 3 and 4 merged at r = 1.3159)
    from ei_shape import ei_defects
    from scipy.optimize import root
    from flexslew.shaping._designs import _ei_equations, _ei_start, _ei_unpack
    x = root(_ei_equations, _ei_start("ei3", 0.05), args=("ei3", 0.08, 0.05), method="hybr",
             options={"xtol": 1e-14}).x
    assert np.max(np.abs(_ei_equations(x, "ei3", 0.08, 0.05))) < 1e-11
    A, tau, f = _ei_unpack(x, 5)
    bad = ei_defects(Shaper(tau, A / A.sum(), modes=[(1.0, 0.08)]), "ei3", 0.08, 0.05)
    assert any("not a null" in b for b in bad)
    # and on shapers of another shape: ZVDDD has no humps at vtol, ei2 is not ei3
    assert ei_defects(zvddd(1.0, 0.08), "ei3", 0.08, 0.05)
    assert ei_defects(ei2(1.0, 0.08), "ei3", 0.08, 0.05)
    assert ei_defects(ei3(1.0, 0.08, 0.03), "ei3", 0.08, 0.05)
    assert ei_defects(ei3(1.0, 0.08), "ei3", 0.08, 0.05) == []


def test_ei_solution_independent_of_call_history():
    # continuation runs along a fixed zeta grid, so the result depends on (zeta, vtol) only
    from flexslew.shaping._designs import _ei_solve
    _ei_solve.cache_clear()
    a = ei3(1.0, 0.08)
    _ei_solve.cache_clear()
    ei3(1.0, 0.15), ei3(1.0, 0.031)
    assert ei3(1.0, 0.08) == a


def test_ei_limits_refused():
    with pytest.raises(ShaperError, match=r"zeta = 0.31.*\[0, 0.3\]"):
        ei(1.0, 0.31)
    with pytest.raises(ShaperError, match=r"ei3 supports damping"):
        ei3(1.0, 0.2)
    with pytest.raises(ShaperError, match=r"vtol = 0.15.*\(0, 0.1\]"):
        ei3(1.0, 0.0, 0.15)
    with pytest.raises(ShaperError, match=r"vtol = 5.0: must be in \(0, 1\)"):
        ei(1.0, 0.0, 5.0)
    with pytest.raises(ShaperError, match=r"vtol = 1e-06: ei3 supports vtol in \[1e-05, 0.1\]"
                                          r".*use zvddd"):
        ei3(1.0, 0.05, 1e-6)
    assert not SHAPERS["ei2"].supports(0.0, 1e-6) and SHAPERS["ei2"].supports(0.0, 1e-5)
    assert SHAPERS["zvd"].supports(0.0, 1e-6)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("omega,zeta,match", [
    (float("nan"), 0.0, "omega = nan: must be finite"),
    (0.0, 0.0, "omega = 0.0: must be > 0"),
    (-3.0, 0.0, "omega = -3.0: must be > 0"),
    (1.0, 1.0, r"zeta = 1.0: must be in \[0, 1\)"),
    (1.0, -0.1, r"zeta = -0.1"),
    (1.0, float("nan"), "zeta = nan: must be finite"),
    ("abc", 0.0, "omega = 'abc': must be a real number"),
])
def test_designs_refuse_bad_modes(omega, zeta, match):
    for d in SHAPERS.values():
        with pytest.raises(ShaperError, match=match):
            d(omega, zeta)


def test_errors_are_value_errors():
    assert issubclass(ShaperError, FlexslewError) and issubclass(ShaperError, ValueError)


def test_zvdn_bad_n():
    for n in (-1, 1.5, True):
        with pytest.raises(ShaperError, match="n = "):
            zvdn(1.0, 0.0, n)


# ---------------------------------------------------------------- Shaper value type
def test_shaper_sorts_merges_and_freezes():
    s = Shaper([0.5, 0.0, 0.5, 0.2], [0.25, 0.25, 0.25, 0.25])
    np.testing.assert_array_equal(s.times, [0.0, 0.2, 0.5])
    np.testing.assert_allclose(s.amplitudes, [0.25, 0.25, 0.5])
    with pytest.raises(ValueError):
        s.times[0] = 1.0
    with pytest.raises(ValueError):
        s.amplitudes[0] = 1.0


@pytest.mark.parametrize("t,a,match", [
    ([0.1, 0.2], [0.5, 0.5], r"times\[0\] = 0.1"),
    ([0.0, 0.2], [0.5, 0.4], "sum to 0.9"),
    ([0.0, 0.2], [0.5], "has 1 entries, expected 2"),
    ([0.0, np.nan], [0.5, 0.5], r"times\[1\] = nan"),
    ([], [], "is empty"),
])
def test_shaper_refuses_bad_sequences(t, a, match):
    with pytest.raises(ShaperError, match=match):
        Shaper(t, a)


def test_shaper_equality_repr_dict():
    s = zvd(2.0, 0.01)
    other = Shaper(s.times + 1e-12, s.amplitudes, label="x")
    assert s == other and hash(s) == hash(other)
    assert s != zvd(2.1, 0.01) and s != zv(2.0, 0.01)
    assert "zvd" in repr(s) and "3 impulses" in repr(s)
    d = s.to_dict()
    assert set(d) >= {"times", "amplitudes", "duration", "modes", "label"}
    assert Shaper.from_dict(d) == s and Shaper.from_dict(d).modes == s.modes


def test_convolution_algebra():
    # times add, amplitudes multiply, coincident impulses merge; the identity is Shaper.unit()
    a, b = zv(1.0), zv(1.0)
    c = a * b
    assert c == zvd(1.0)  # ZV * ZV = ZVD at the same frequency (binomial identity)
    assert c.modes == ((1.0, 0.0), (1.0, 0.0))
    assert a * Shaper.unit() == a and Shaper.unit() * a == a
    x, y = zvdd(3.161, Z), zv(16.954, Z)
    assert x * y == y * x == x.convolve(y)
    assert (x * y).n_impulses == 8


def test_convolution_residual_is_product():
    # V of a convolution is the product of the factors' V (the phasors multiply)
    x, y = ei(3.0, 0.02), mzv(11.0, 0.02)
    w = np.linspace(0.5, 20, 300)
    np.testing.assert_allclose((x * y).residual_vibration(w, 0.02),
                               x.residual_vibration(w, 0.02) * y.residual_vibration(w, 0.02),
                               atol=1e-14)


def test_step_ramp_apply():
    s = paper_shaper()
    # step: H(0) = 1 so the impulse at t_k acts from t_k on
    assert s.step(0.0) == pytest.approx(s.amplitudes[0])
    assert s.step(s.times[3]) == pytest.approx(s.amplitudes[:4].sum())
    assert s.step(s.duration + 1.0, amplitude=2.0) == pytest.approx(2.0)
    # ramp: slope * sum A_k (t - t_k)_+ ; long after, r(t) - slope * (t - sum A_k t_k)
    t = s.duration + 5.0
    assert s.ramp(t, 2.0) == pytest.approx(2.0 * (t - np.dot(s.amplitudes, s.times)))
    # apply on a grid realisation reproduces the exact step at the samples (second method)
    dt = 0.01
    g = s.on_grid(dt)
    tt = np.arange(500) * dt
    r = np.ones_like(tt)
    r[0] = 0.0
    np.testing.assert_allclose(g.apply(np.where(tt >= 0, 1.0, 0.0), tt), np.ones_like(tt))
    step_cmd = (tt >= dt).astype(float)   # unit step at the first sample after 0
    shaped = g.apply(step_cmd, tt)
    expect = g.step(tt - dt)
    np.testing.assert_allclose(shaped, expect, atol=1e-12)
    # two-column input is shaped column by column
    two = g.apply(np.column_stack([step_cmd, 2 * step_cmd]), tt)
    np.testing.assert_allclose(two[:, 1], 2 * expect, atol=1e-12)


# ---------------------------------------------------------------- registry and parse
def test_registry_rows_are_consistent():
    for name, d in SHAPERS.items():
        s = d(1.0, 0.0)
        assert d.name == name and s.label == name
        assert s.n_impulses == d.impulses
        assert s.duration == pytest.approx(d.periods * 2 * math.pi, rel=1e-9)
        assert d.reference
    durations = [d.periods for d in SHAPERS.values()]
    assert durations == sorted(durations)


def test_parse():
    assert parse("zvdd:3.161:0.004") == zvdd(3.161, 0.004)
    assert parse("zv:2") == zv(2.0)
    assert parse("ZVD4:1") == zvdn(1.0, 0.0, 4)
    assert parse("2hump_ei:1:0.01") == ei2(1.0, 0.01)
    assert parse("ei:1", vtol=0.1) == ei(1.0, 0.0, 0.1)
    assert paper_shaper() == zvdd(3.161, 0.004) * zv(16.954, 0.004)
    assert parse("none") == Shaper.unit()


@pytest.mark.parametrize("spec,match", [
    ("zvdx:3", "unknown type 'zvdx'; did you mean 'zvd'"),
    ("ie:3", "did you mean 'ei'"),
    ("zv:abc", "OMEGA in 'zv:abc' = 'abc': must be a real number"),
    ("zv:-1", "must be > 0"),
    ("zv:1:2", r"zeta = 2.0: must be in \[0, 1\)"),
    ("zv", "expected TYPE:OMEGA"),
    ([], "empty list"),
])
def test_parse_errors(spec, match):
    with pytest.raises(ShaperError, match=match):
        parse(spec)


# ---------------------------------------------------------------- analysis
def test_insensitivity_closed_forms():
    # undamped ZV: |cos(pi r/2)| = V  ->  r = 2 arccos(V)/pi... band edges 1 -+ (1 - 2 acos/pi)
    v = 0.05
    for n in range(4):
        lo, hi = insensitivity(zvdn(2.0, 0.0, n), 2.0, 0.0, v)
        edge = 2 * math.acos(v ** (1 / (n + 1))) / math.pi
        assert lo == pytest.approx(2.0 * edge, rel=1e-12)
        assert hi == pytest.approx(2.0 * (2 - edge), rel=1e-12)
    # undamped EI: V(r) = |(1-V)/2 + (1+V)/2 cos(pi r)| = V at the edges -> cos(pi r) = -1+... :
    # (1-V)/2 + (1+V)/2 c = V  ->  c = (3V - 1)/(1 + V) on the outer side
    lo, hi = insensitivity(ei(1.0, 0.0, v), 1.0, 0.0, v)
    c = (3 * v - 1) / (1 + v)
    assert lo == pytest.approx(math.acos(c) / math.pi, rel=1e-10)
    assert hi == pytest.approx(2 - math.acos(c) / math.pi, rel=1e-10)
    # literature (Singhose 1994, 2009): insensitivity at 5 %: ZV 0.06, ZVD 0.29, EI 0.40
    for f, width in ((zv, 0.064), (zvd, 0.287), (ei, 0.399)):
        lo, hi = insensitivity(f(1.0), 1.0, 0.0, 0.05)
        assert hi - lo == pytest.approx(width, abs=2e-3)


def test_insensitivity_refuses_unsuppressed_mode():
    with pytest.raises(ShaperError, match="no band"):
        insensitivity(zv(1.0), 1.3, 0.0, 0.05)


def test_sensitivity_curve():
    s = zvd(2.0)
    w = np.linspace(0.5, 4, 50)
    np.testing.assert_allclose(sensitivity(s, w, 0.0), np.cos(np.pi * w / 4) ** 2, atol=1e-14)


def test_design_robust_picks_shortest_sufficient():
    # ZV suffices for a tiny error; ZVD/EI for +-10 %; 2-hump EI for +-35 % (5 %)
    r = design_robust(3.161, Z, 0.01, 0.05)
    assert r.choice == "zv" and r.shaper == zv(3.161, Z)
    r = design_robust(3.161, Z, 0.1, 0.05)
    assert r.choice == "zvd" and "ei" in r.reason and "zv (" in r.reason
    r = design_robust(3.161, Z, 0.2, 0.05)
    assert r.choice == "ei" and "zvd" in r.reason and "too sensitive" in r.reason
    r = design_robust(3.161, Z, 0.35, 0.05)
    assert r.choice == "ei2"
    # the choice really stays under vtol over the band (dense grid, second method)
    w = np.linspace(3.161 * 0.65, 3.161 * 1.35, 20001)
    assert r.shaper.residual_vibration(w, Z).max() <= 0.05 * (1 + 1e-8)
    names = [c.name for c in r.candidates]
    assert names == list(SHAPERS)


def test_design_robust_refuses_impossible():
    with pytest.raises(ShaperError, match="no shaper in SHAPERS.*the best"):
        design_robust(1.0, 0.0, 0.8, 0.01)
    with pytest.raises(ShaperError, match="freq_error = 20.0"):
        design_robust(1.0, 0.0, 20.0, 0.05)


def test_design_robust_modes_convolves():
    r = design_robust_modes([(3.161, Z), (16.954, Z)], 0.1, 0.05)
    assert r.choice == "zvd*zvd" and len(r.parts) == 2
    assert r.shaper == zvd(3.161, Z) * zvd(16.954, Z)
    r = design_robust_modes([(3.161, Z), (16.954, Z)], [0.01, 0.2], 0.05)
    assert r.choice == "zv*ei" and "mode 2" in r.reason


# ---------------------------------------------------------------- sampled realisation
def test_on_grid_paper_shaper():
    s = paper_shaper()
    for dt in (0.05, 0.01, 0.001):
        g = s.on_grid(dt)
        k = g.sample_indices(dt)
        np.testing.assert_array_equal(g.times, k * dt)         # exactly k * dt
        np.testing.assert_allclose(g.times / dt, k, atol=1e-9)
        assert g.modes == s.modes and g.is_positive
        for w in (3.161, 16.954):
            assert g.residual_vibration(w, Z) < 1e-12
        # derivative constraints of the ZVDD factor kept on the grid
        for p in (1, 2):
            assert abs(residual_phasor(g.times, g.amplitudes, 3.161, Z, p)) < 1e-9
    # naive rounding leaves residual vibration; the realisation does not
    naive = s.rounding_residual(0.01)
    assert naive[(16.954, Z)] > 0.02 and naive[(3.161, Z)] > 1e-3


def test_on_grid_keeps_ei_hump():
    s = ei(5.0, 0.05)
    g = s.on_grid(0.013)
    assert g.residual_vibration(5.0, 0.05) == pytest.approx(0.05, abs=1e-9)


# A hypothesis draw of test_on_grid_keeps_design_residual: the split puts the EI's last impulse
# (at 100.017 samples) mostly on sample 100 and 0.2 % of it on 101; the exact solve then needs
# -0.0061 at sample 101, and the non-negative QP on the widened samples emptied the last
# sample (ending the sequence earlier moves the hump value), so 0.1.0 returned the signed
# solution. Now the widened samples up to the end are used: positive, hump value and slope kept.
EI_GRID_CASE = (1.0, 0.28515625, 2 * math.pi / math.sqrt(1 - 0.28515625 ** 2) / 102.1875)


def test_on_grid_positive_ei_stays_positive():
    omega, zeta, dt = EI_GRID_CASE
    s = ei(omega, zeta, 0.05)
    g = s.on_grid(dt)
    assert g.is_positive and np.all(g.amplitudes > 0)
    np.testing.assert_array_equal(g.times, g.sample_indices(dt) * dt)
    assert abs(g.amplitudes.sum() - 1) < 1e-12 and g.modes == s.modes
    assert g.residual_vibration(omega, zeta) == pytest.approx(0.05, abs=1e-9)
    # still the hump: zero slope of V in omega at the design frequency (central difference,
    # V'' ~ 1e-1 per (rad/s)^2 for this shaper, so h = 1e-4 leaves ~1e-9 of truncation)
    h = 1e-4
    slope = (g.residual_vibration(omega + h, zeta) - g.residual_vibration(omega - h, zeta)) / (2 * h)
    assert abs(slope) < 1e-6


def test_on_grid_refuses_a_signed_realisation(monkeypatch):
    # if no non-negative exact realisation is found, a positive shaper is refused (naming dt),
    # never returned with a negative amplitude
    from flexslew.shaping import _grid
    monkeypatch.setattr(_grid, "_nonneg_polish", lambda *a: None)
    omega, zeta, dt = EI_GRID_CASE
    with pytest.raises(ShaperError, match=rf"dt = {dt:g} s: .*positive.*negative amplitude"
                                          r".*smaller"):
        _grid._realise(ei(omega, zeta, 0.05), dt)


def test_on_grid_refuses_coarse_dt():
    with pytest.raises(ShaperError, match=r"dt = 0.1 s: too coarse.*omega = 16.954"):
        paper_shaper().on_grid(0.1)
    with pytest.raises(ShaperError, match="dt = -1.0: must be > 0"):
        zv(1.0).on_grid(-1.0)


def test_on_grid_unit_and_on_grid_shaper():
    assert Shaper.unit().on_grid(0.01) == Shaper.unit()
    g = zvd(np.pi, 0.0).on_grid(0.25)   # impulses already on the grid: unchanged
    assert g == zvd(np.pi, 0.0)


# ---------------------------------------------------------------- the paper's case
def test_paper_shaper_residuals_at_higher_modes():
    # modes 1-2 cancelled; mode 3 strongly reduced, mode 4 NOT suppressed (44 %), mode 5 1.5 %
    s = paper_shaper()
    v = [s.residual_vibration(w, Z) for w in PAPER_W]
    assert v[0] < 1e-12 and v[1] < 1e-12
    assert v[2] == pytest.approx(4.884e-4, rel=1e-3)
    assert v[3] == pytest.approx(0.44275, rel=1e-4)
    assert v[4] == pytest.approx(0.015371, rel=1e-3)


# ---------------------------------------------------------------- docs generated by code
def test_docs_table_is_current():
    path = ROOT / "docs" / "make_shaping_figures.py"
    spec = importlib.util.spec_from_file_location("make_shaping_figures", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (ROOT / "docs" / "shaping.md").read_text()
    assert mod.band_table() in text
