"""The kernel's own ``tanh`` (``_kernels._tanh``, inlined into the loops; issue 13).

Truth: mpmath at 200 bits, an independent arbitrary-precision implementation. The error bound
is the method's, not a measured maximum: the Taylor branches round twice on a sum whose small
term is below 0.2 % of the result (<= 0.5 ulp + a few thousandths); the table branch
``T + t S / (1 + T t)`` carries 0.5 ulp from ``T``, at most 2.5 ulps of the correction
``c = t S / (1 + T t)`` (``t``, ``S``, the product, ``1 + T t``, the quotient), which is at most
half the result, and 0.5 ulp from the last sum: 0.5 + 1.25 + 0.5 = 2.25 ulp to first order.
(Measured over 240 000 points: 1.52 ulp at most, at 0.12497. glibc's tanh: 1.17 ulp at most
on the same points, 2.00 ulp at 0.22464065342713768.)
"""

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from flexslew import _kernels as K

BOUND_ULP = 2.25                 # the first-order bound of the table branch (module docstring)
TAYLOR_BOUND_ULP = 0.51          # |x| < 1/16: two roundings on x + x^3 q, |x^3 q| < 0.0014 |x|

_ctx = mpmath.MPContext()
_ctx.prec = 200


@njit
def _vec(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = K._tanh(x[i])
    return out


def _ulp_error(x: float, y: float) -> float:
    """|y - tanh(x)| in units of the last place of the exact tanh(x) (binade of the exact)."""
    exact = _ctx.tanh(_ctx.mpf(x))
    if exact == 0:
        return 0.0 if y == 0 else math.inf
    _, e = _ctx.frexp(exact)
    ulp = _ctx.ldexp(1, max(int(e) - 53, -1074))
    return float(abs(_ctx.mpf(y) - exact) / ulp)


def _grid():
    rng = np.random.default_rng(20261222)
    knots = np.arange(306) / 16.0
    edges = np.array([1 / 16, 2.0 ** -10, 19.1])
    return np.concatenate([
        knots, np.nextafter(knots, -1.0), np.nextafter(knots, 20.0), knots + 1 / 32,
        edges, np.nextafter(edges, 0.0), np.nextafter(edges, 20.0),
        rng.uniform(0.0, 1.0, 4000), rng.uniform(1 / 16, 0.25, 4000),
        rng.uniform(0.0, 19.2, 4000), 10.0 ** rng.uniform(-300, -1, 2000)])


def test_table_holds_the_correctly_rounded_values():
    # Every entry is float(exact): tanh(j/16), sech(j/16)^2, j = 0 .. floor(16 * 19.1).
    n = int(19.1 * 16) + 1
    assert K._TANH_TABLE.shape == (2 * n,)
    for j in range(n):
        b = _ctx.mpf(j) / 16
        assert K._TANH_TABLE[2 * j] == float(_ctx.tanh(b)), j
        assert K._TANH_TABLE[2 * j + 1] == float(_ctx.sech(b) ** 2), j
    # beyond the table the exact value rounds to 1: the branch that returns 1 is exact there
    assert float(_ctx.tanh(_ctx.mpf(19.1))) == 1.0


def test_accuracy_over_a_grid_of_table_knots_edges_and_random_points():
    x = _grid()
    y = _vec(x)
    err = np.array([_ulp_error(float(a), float(b)) for a, b in zip(x, y)])
    assert err.max() <= BOUND_ULP, (x[err.argmax()], err.max())
    small = x < 1 / 16
    assert err[small].max() <= TAYLOR_BOUND_ULP, (x[small][err[small].argmax()], err[small].max())
    # the error measure itself: the correctly rounded value is within 0.5 ulp, its neighbour
    # one ulp further
    for a in x[::400]:
        r = float(_ctx.tanh(_ctx.mpf(float(a))))
        if r not in (0.0, 1.0):
            assert _ulp_error(float(a), r) <= 0.5
            assert 0.5 <= _ulp_error(float(a), float(np.nextafter(r, 2.0))) <= 1.5


def test_special_values():
    for x in (0.0, -0.0, 5e-324, -5e-324, 1e-300):
        y = K._tanh(x)
        assert y == x and math.copysign(1.0, y) == math.copysign(1.0, x)
    assert math.isnan(K._tanh(math.nan))
    for x, y in ((math.inf, 1.0), (-math.inf, -1.0), (1e300, 1.0), (-1e300, -1.0),
                 (19.1, 1.0), (-25.0, -1.0)):
        assert K._tanh(x) == y


def test_odd_bounded_and_monotone_to_one_ulp():
    x = np.linspace(0.0, 20.0, 400_001)
    y = _vec(x)
    assert np.array_equal(_vec(-x), -y)
    assert np.all(np.abs(y) <= 1.0)
    # non-decreasing up to one ulp (the table knots near 1 may step back by one ulp)
    assert np.all(np.diff(y) >= -np.spacing(y[1:]))


def test_python_evaluation_equals_the_compiled_one():
    # VSOFC.output (the controller's Python step) runs _tanh.py_func: the same bits.
    x = np.concatenate([_grid(), -_grid()])
    py = np.array([K._tanh.py_func(float(v)) for v in x])
    assert np.array_equal(py, _vec(x))


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=-40.0, max_value=40.0, allow_nan=False))
def test_hypothesis_accuracy_and_symmetry(x):
    y = K._tanh(x)
    assert _ulp_error(x, y) <= BOUND_ULP
    assert K._tanh(-x) == -y and abs(y) <= 1.0


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_hypothesis_any_double(x):
    y = K._tanh(x)
    if math.isnan(x):
        assert math.isnan(y)
    else:
        assert abs(y) <= 1.0 and math.copysign(1.0, y) == math.copysign(1.0, x)
        assert _ulp_error(x, y) <= BOUND_ULP


@pytest.mark.parametrize("beta", [20.0, 5.0])
def test_loop_switching_value_is_the_kernel_tanh(beta):
    # Truth: the VSOFC's own Python step, whose tanh is _tanh's Python source: replayed on the
    # recorded signals, it gives the compiled loop's command bit for bit. The switching argument
    # visits all three branches (|beta z| < 2^-10, < 1/16, the table), each in >= 1 % of samples.
    from flexslew import FlexibleSpacecraft, ReferenceModel, VSOFC, simulate
    from replay import replay          # tests/replay.py

    c = VSOFC(compensator=True, switching="tanh", beta=beta)
    plant = FlexibleSpacecraft.paper()
    dt = 1e-3
    r = simulate(plant, c, reference=ReferenceModel(bandwidth=0.3, damping=1.0), duration=3.0,
                 dt=dt)
    a = np.abs(beta * (r.S - r.gamma))
    for lo, hi in ((0.0, 2.0 ** -10), (2.0 ** -10, 1 / 16), (1 / 16, 19.1)):
        assert np.mean((a >= lo) & (a < hi)) >= 0.01, (lo, hi)
    uc, _ = replay(c, r, plant.nominal_input_gain(), dt)
    assert np.array_equal(uc, r.torque_command)
