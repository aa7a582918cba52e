"""The campaign chunk's set-up outside the compiled loop (issue 13): the compiled Gaussian
draws (``_draws.gaussian_fill``) against NumPy's own ``Generator.standard_normal``, bit for bit,
and the generator's state after them."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from flexslew._draws import gaussian_fill
from flexslew.disturbance import Disturbance


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 63 - 1), n=st.integers(0, 5000),
       scale=st.sampled_from([0.1, 1.0, 3.7e-3, 0.0, 1e300, -2.5]))
def test_fill_equals_numpy(seed, n, scale):
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    got = gaussian_fill(a, np.empty(n), scale)
    with np.errstate(over="ignore"):
        want = b.standard_normal(n) * scale
    assert np.array_equal(got, want, equal_nan=True)
    # the generator continues where NumPy's does (the sensor noise draws follow)
    assert a.bit_generator.state == b.bit_generator.state
    assert a.standard_normal() == b.standard_normal()


def test_fill_long_streams_bit_for_bit():
    """Many draws (the ziggurat's rare tail and wedge branches taken thousands of times)."""
    for seed in (0, 1, 12345, 2 ** 62 + 7):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        got = gaussian_fill(a, np.empty(400_000), 1.0)
        want = b.standard_normal(400_000)
        assert got.tobytes() == want.tobytes()
        assert np.max(np.abs(got)) > 4.0       # the tail was reached


@pytest.mark.parametrize("bitgen", [np.random.MT19937, np.random.Philox, np.random.SFC64])
def test_fill_other_bit_generators_fall_back(bitgen):
    a, b = np.random.Generator(bitgen(5)), np.random.Generator(bitgen(5))
    assert np.array_equal(gaussian_fill(a, np.empty(1000), 0.5), b.standard_normal(1000) * 0.5)


@pytest.mark.parametrize("hold", [None, 0.005, 1.0, 100.0])
def test_disturbance_sequence_unchanged(hold):
    """Disturbance.sequence gives NumPy's draws as before (held one sample or several)."""
    d = Disturbance(kind="gaussian", amplitude=0.1, hold=hold)
    steps, dt = 2001, 1e-3
    got = d.sequence(steps, dt, np.random.default_rng(42))
    rng = np.random.default_rng(42)
    per = 1 if hold is None else (max(steps, 1) if hold >= steps * dt else round(hold / dt))
    if per == 1:
        want = rng.standard_normal(steps) * 0.1
    else:
        want = np.repeat(rng.standard_normal(-(-steps // per)) * 0.1, per)[:steps]
    assert got.tobytes() == want.tobytes()
