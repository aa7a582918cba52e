"""The metrics-only block loop computes the energy ``E = |R xi|^2`` only where it can move a
peak-energy metric (``_kernels._energy_needed``, issue 13).

Truths: the inequality behind the skip, ``fl(E) <= bnd * ENERGY_SLACK + ENERGY_FLOOR`` with
``bnd = sum_i (w_i xi_i)^2``, checked against the energy pass itself (``energy_series``, the
arithmetic of both loops) on states built to make the bound tight (diagonal and rank-one
factors, equal states), to underflow and to overflow; the decision's handling of NaN, inf, a
zero peak and the residual window's first sample. That a skipped step changes no metric is
tested where the metrics are compared bit for bit with the phase loop's recorded series
(tests/test_engine_block.py); with the slack set to 0.5 there, those tests fail.
"""

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from flexslew import _kernels as K


def _weights(R, r0):
    n = R.shape[0]
    return [K._energy_weight.py_func(R, r0, i, 0) for i in range(r0, n)]


def _bound(D, xi, r0):
    # the loop's sum, in its order (Python floats are IEEE doubles: the same roundings)
    b = 0.0
    for j, w in enumerate(D):
        t = w * float(xi[r0 + j])
        b += t * t
    return b


def _energy(R, r0, xi):
    E = np.empty((1, 1))
    K.energy_series(xi.reshape(1, -1, 1).copy(), R, r0, E, np.full(1, -1, dtype=np.int64))
    return float(E[0, 0])


@settings(max_examples=400, deadline=None)
@given(n=st.integers(min_value=1, max_value=14), r0=st.integers(min_value=0, max_value=3),
       shape=st.sampled_from(["dense", "diagonal", "rank1", "positive"]),
       rscale=st.integers(min_value=-170, max_value=150),
       xscale=st.integers(min_value=-170, max_value=150),
       equal=st.booleans(), seed=st.integers(min_value=0, max_value=2 ** 32 - 1))
@example(n=12, r0=2, shape="rank1", rscale=0, xscale=0, equal=True, seed=0)
@example(n=12, r0=2, shape="diagonal", rscale=-160, xscale=-1, equal=False, seed=1)
@example(n=12, r0=2, shape="positive", rscale=150, xscale=8, equal=True, seed=2)
@example(n=1, r0=0, shape="dense", rscale=18, xscale=-158, equal=False, seed=0)  # xi^2 < 1e-308
def test_the_bound_holds_for_the_computed_energy(n, r0, shape, rscale, xscale, equal, seed):
    rng = np.random.default_rng(seed)
    r0 = min(r0, n - 1)
    if shape == "dense":
        R = np.triu(rng.standard_normal((n, n)))
    elif shape == "diagonal":               # w_i = |R_ii|: the bound is E itself, in reals
        R = np.diag(rng.uniform(0.5, 2.0, n))
    else:                                   # rank one, u v^T >= 0: equal states make it E
        u, v = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
        R = np.triu(np.outer(u, v)) if shape == "positive" else np.triu(np.outer(np.eye(n)[r0], v))
    R = R * 10.0 ** rscale
    R[:r0] = 0.0
    R = R[:, :, None].copy()
    xi = np.full(n, 1.0) if equal else rng.standard_normal(n)
    xi = xi * 10.0 ** xscale
    D = _weights(R, r0)
    bnd = _bound(D, xi, r0)
    E = _energy(R, r0, xi)
    if math.isfinite(bnd * K.ENERGY_SLACK + K.ENERGY_FLOOR):
        assert math.isfinite(E)
        assert E <= bnd * K.ENERGY_SLACK + K.ENERGY_FLOOR
    else:                                   # an overflowing bound never skips
        assert K._energy_needed.py_func(bnd, math.inf, math.inf, 0, 1) == 1


def test_the_bound_is_tight_in_the_tight_cases():
    # the checks above would pass for any bound far above E: the diagonal and rank-one cases
    # reach E up to rounding, so a bound with less slack than the rounding would fail there
    n, r0 = 12, 2
    R = np.zeros((n, n, 1))
    v = np.linspace(0.5, 2.0, n)
    R[r0, r0:, 0] = v[r0:]
    xi = np.full(n, 3.0)
    bnd = _bound(_weights(R, r0), xi, r0)
    E = _energy(R, r0, xi)
    assert abs(bnd - E) <= 1e-14 * E


def test_the_decision():
    need = K._energy_needed.py_func
    i0 = 10
    assert need(1.0, 2.0, math.nan, 3, i0) == 0             # below the peak, before the window
    assert need(2.0, 2.0, math.nan, 3, i0) == 1             # equal: the peak could be E
    assert need(2.0 / K.ENERGY_SLACK * (1 + 1e-12), 2.0, math.nan, 3, i0) == 1   # in the slack
    assert need(1.0, 2.0, math.nan, i0, i0) == 1            # the window's first sample
    assert need(1.0, 2.0, 1.5, i0 + 1, i0) == 0             # below the window's peak
    assert need(1.0, 2.0, 0.5, i0 + 1, i0) == 1             # above it, below the run's
    assert need(0.0, 0.0, math.nan, 0, i0) == 1             # nothing yet: E could be 0
    assert need(1e-300, 1e-300, math.nan, 1, i0) == 1       # below the underflow floor
    for bad in (math.nan, math.inf):
        assert need(bad, math.inf, math.inf, 3, i0) == 1
        assert need(bad, 2.0, 2.0, 3, i0) == 1
