"""Property-based tests of flexslew.shaping over every row of SHAPERS (hypothesis).

The Klipper lesson: a shaper table needs property tests, so a typo in one row cannot hide.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from ei_shape import ei_defects
from flexslew.shaping import SHAPERS, Shaper, residual_phasor
from flexslew.shaping._core import TIME_TOL

NAMES = sorted(SHAPERS)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VTOL = 0.05
#: Duration / (periods * T_d) of the EI family's exact damped solutions, measured over the
#: supported (zeta, vtol) range, every design of the promised shape (docs/make_ei_study.py,
#: 31 x 13 grid per row: ei 0.9657-1.0000, ei2 0.9724-1.0000, ei3 0.9696-1.0000; a 16 x 8
#: grid reached 0.9653 for ei). Damping only ever shortens them. The bound keeps 1.5 % of
#: margin below the smallest and none above 1 (the degenerate ei3 root with two nulls merged
#: was 9.8 % LONGER: ei3(1, 0.08) gave 1.098).
EI_RATIO = (0.95, 1.0 + 1e-9)

omegas = st.floats(0.05, 300.0)


@st.composite
def designs(draw, zeta_cap=0.6):
    """(name, omega, zeta) with zeta inside the row's supported range."""
    name = draw(st.sampled_from(NAMES))
    lo, hi = SHAPERS[name].zeta_range
    zeta = draw(st.floats(lo, min(hi, zeta_cap), exclude_max=hi >= 1.0))
    return name, draw(omegas), zeta


def _design(name, omega, zeta):
    return SHAPERS[name](omega, zeta, VTOL)


@FAST
@given(designs())
def test_sequence_invariants(d):
    # amplitudes sum to 1, non-negative for positive rows, times sorted from 0, impulse count
    # and duration as the table says: exactly periods * T_d for the closed forms, within
    # EI_RATIO of it for the EI family (their exact damped solutions are slightly shorter)
    name, omega, zeta = d
    row = SHAPERS[name]
    s = _design(name, omega, zeta)
    assert abs(s.amplitudes.sum() - 1.0) < 1e-12
    if row.positive:
        assert np.all(s.amplitudes >= 0)
    assert s.times[0] == 0.0 and np.all(np.diff(s.times) > 0)
    assert s.n_impulses == row.impulses
    Td = 2 * math.pi / (omega * math.sqrt(1 - zeta * zeta))
    ratio = s.duration / (row.periods * Td)
    if row.uses_vtol:
        assert EI_RATIO[0] <= ratio <= EI_RATIO[1]
    else:
        assert abs(ratio - 1) < 1e-12
    assert s.modes == ((omega, zeta),)


EI_NAMES = [n for n in NAMES if SHAPERS[n].uses_vtol]


@st.composite
def ei_designs(draw):
    """(name, zeta, vtol) of an EI row anywhere in its supported range (vtol log-uniform)."""
    name = draw(st.sampled_from(EI_NAMES))
    d = SHAPERS[name]
    zeta = draw(st.floats(0.0, d.zeta_range[1]))
    vtol = 10 ** draw(st.floats(math.log10(d.vtol_min), math.log10(d.vtol_max)))
    return name, zeta, min(max(vtol, d.vtol_min), d.vtol_max)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ei_designs())
def test_ei_family_has_promised_shape(d):
    # humps at vtol, exact nulls between and outside them, the middle hump (null for ei2) at
    # the design frequency, positive amplitudes (tests/ei_shape.py, from the sensitivity curve
    # alone), and the measured duration bound
    name, zeta, vtol = d
    s = SHAPERS[name](1.0, zeta, vtol)
    assert ei_defects(s, name, zeta, vtol) == []
    Td = 2 * math.pi / math.sqrt(1 - zeta * zeta)
    assert EI_RATIO[0] <= s.duration / (SHAPERS[name].periods * Td) <= EI_RATIO[1]


@FAST
@given(designs())
def test_residual_at_design_mode(d):
    # zero-type rows: V <= 1e-10 at the design mode; EI humps: V equals vtol
    name, omega, zeta = d
    s = _design(name, omega, zeta)
    v = s.residual_vibration(omega, zeta)
    if SHAPERS[name].zero_at_design:
        assert v <= 1e-10
    else:
        assert abs(v - VTOL) <= 1e-10


@FAST
@given(designs())
def test_positive_shapers_never_amplify(d):
    # |sum A_k e^{...}| <= sum A_k e^{-zeta w (t_N - t_k)} <= 1 for A_k >= 0 (triangle inequality)
    name, omega, zeta = d
    s = _design(name, omega, zeta)
    w = omega * np.linspace(0.0, 6.0, 601)
    assert np.all(s.residual_vibration(w, zeta) <= 1.0 + 1e-12)


@FAST
@given(designs(zeta_cap=0.15), designs(zeta_cap=0.15))
@example(("ei", 129.0, 0.0), ("zv", 129.0, 9.04127675535057e-06))    # impulses merged, below
def test_convolution_cancels_every_mode_of_its_factors(d1, d2):
    # V of a convolution = product of the factors' V, so every factor's zero stays a zero and
    # an EI factor's hump is not raised (the other factor has V <= 1)
    s1, s2 = _design(*d1), _design(*d2)
    c = s1 * s2
    assert abs(c.amplitudes.sum() - 1) < 1e-12 and c.modes == s1.modes + s2.modes
    assert c.duration == s1.duration + s2.duration
    for (name, omega, zeta), own in ((d1, s1), (d2, s2)):
        v = c.residual_vibration(omega, zeta)
        if SHAPERS[name].zero_at_design:
            assert v <= 1e-10
        else:
            assert v <= VTOL + 1e-10
        other = s2 if own is s1 else s1
        # the phases omega t_k carry a rounding error of about eps omega t_k each (an impulse
        # time is rounded to its float): the identity holds to that, times the amplitudes'
        # sum (found by hypothesis: ei3 at 0.05 rad/s times mzv at 211 rad/s, phases to 5e4
        # rad, differed by 1.8e-12)
        phase_tol = 8 * np.finfo(float).eps * omega * c.duration * np.abs(c.amplitudes).sum()
        # and the convolution merges impulses closer than TIME_TOL (s, relative beyond 1 s):
        # moving amplitude A by dt changes the residual by at most A omega dt (found by
        # hypothesis: ei at 129 rad/s, zeta 0, times zv at 129 rad/s, zeta 9e-6, whose times
        # differ from ei's by 1e-12 relative, differed by 1.4e-11)
        merge_tol = omega * TIME_TOL * max(1.0, c.duration) * np.abs(c.amplitudes).sum()
        assert abs(v - own.residual_vibration(omega, zeta)
                   * other.residual_vibration(omega, zeta)) <= 1e-12 + phase_tol + merge_tol


@SLOW
@given(designs(zeta_cap=0.3), st.floats(4.5, 120.0))
@example(("ei", 1.0, 0.28515625), 102.1875)  # 0.1.0 gave -0.0061 (test_shaping.py pins it)
def test_on_grid_keeps_design_residual(d, samples_per_period):
    # the sampled realisation: times are exact k*dt, unit sum, positive stays positive, and the
    # design residual is kept (zero to 1e-9, or the EI hump value to 1e-9)
    name, omega, zeta = d
    s = _design(name, omega, zeta)
    dt = 2 * math.pi / (omega * math.sqrt(1 - zeta * zeta)) / samples_per_period
    g = s.on_grid(dt)
    k = g.sample_indices(dt)
    np.testing.assert_array_equal(g.times, k * dt)
    assert abs(g.amplitudes.sum() - 1) < 1e-12 and g.modes == s.modes
    assert g.is_positive
    target = 0.0 if SHAPERS[name].zero_at_design else VTOL
    assert abs(g.residual_vibration(omega, zeta) - target) <= 1e-9
    # the exact shaped step at the sample times equals the cumulative amplitudes
    t = np.arange(k[-1] + 3) * dt
    expect = np.array([g.amplitudes[k <= i].sum() for i in range(t.size)])
    np.testing.assert_allclose(g.step(t), expect, atol=1e-14)


@FAST
@given(designs(zeta_cap=0.3))
def test_on_grid_keeps_zvdn_derivatives(d):
    # ZV-D^n on the grid still has n vanishing frequency derivatives (Eq. 7) at dt = T_d / 37
    name, omega, zeta = d
    n = {"zv": 0, "zvd": 1, "zvdd": 2, "zvddd": 3}.get(name)
    if n is None:
        return
    dt = 2 * math.pi / (omega * math.sqrt(1 - zeta * zeta)) / 37.3
    g = _design(name, omega, zeta).on_grid(dt)
    for p in range(n + 1):
        assert abs(residual_phasor(g.times, g.amplitudes, omega, zeta, p)) \
            <= 1e-9 * max(1.0, omega * g.duration) ** p


@FAST
@given(st.lists(st.tuples(st.floats(0.0, 10.0), st.floats(0.01, 1.0)), min_size=1,
                max_size=8))
def test_shaper_constructor_normalises(pairs):
    # any positive sequence, normalised and shifted to start at 0, is a valid sorted shaper
    t = np.array([p[0] for p in pairs])
    a = np.array([p[1] for p in pairs])
    s = Shaper(t - t.min(), a / a.sum())
    assert s.times[0] == 0 and np.all(np.diff(s.times) > 0)
    assert abs(s.amplitudes.sum() - 1) < 1e-12
    assert s == Shaper(s.times, s.amplitudes)
    assert s * Shaper.unit() == s
