"""The metrics-only block loop computes the energy ``E = |R xi|^2`` only where it can move a
peak-energy metric (``_kernels._energy_needed``, issue 13).

Truths: the inequality behind the skip, ``fl(E) <= bnd * ENERGY_SLACK + ENERGY_FLOOR`` with
``bnd = sum_i (w_i xi_i)^2``, checked against the energy pass itself (``energy_series``, the
arithmetic of both loops) on states built to make the bound tight (diagonal and rank-one
factors, equal states), to underflow and to overflow, with entries of mixed magnitudes; the
decision's handling of NaN, inf, a zero peak and the residual window's first sample. End to
end: the metrics accumulated in the loop (skipping) equal, bit for bit, ``metrics_batch`` over
the same block loop's recorded series (an ``E`` at every step), with the residual window
anywhere from the first sample to beyond the run, in full and padded blocks, and for a sample
whose energy decays, then grows through its old peak and overflows while theta stays finite
(the divergence status). These fail with the window's threshold taken as the run's peak, with
``k <= i0`` for ``k < i0``, and (tests/test_engine_block.py too) with the slack set to 0.5. A
replay of the decision on a recorded run shows that the skip is not dead code.
"""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from flexslew import (Actuator, Disturbance, FlexibleSpacecraft, PIDAntiWindup, ReferenceModel,
                      Sample, Uncertainty, VSOFC)
from flexslew import _kernels as K
from flexslew.engine import _run
from flexslew.metrics import METRIC_KEYS
from flexslew.shaping import paper_shaper

PLANT = FlexibleSpacecraft.paper()
REF = ReferenceModel(bandwidth=0.3, damping=1.0)
# the laws of tests/test_engine_block.py and test_engine.py (their compiled copies are shared)
VS = dict(lam=0.6, lam0=1.0, delta_bar=0.004, eta=0.004, delta_B=0.6, sigma=0.5, beta=20.0)
LAWS = {"vsofc_tanh_sc": VSOFC(**VS, switching="tanh", compensator=True, H=0.1, w0=0.05),
        "pid": PIDAntiWindup()}


def _weights(R, r0):
    n = R.shape[0]
    c, w = np.empty(n), np.empty(n)
    K._energy_weights.py_func(R, r0, 0, c, w)
    return list(w[r0:])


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


@settings(max_examples=300, deadline=None)
@given(n=st.integers(min_value=1, max_value=16), r0=st.integers(min_value=0, max_value=16),
       rexp=st.lists(st.integers(min_value=-330, max_value=308), min_size=256, max_size=256),
       xexp=st.lists(st.integers(min_value=-330, max_value=308), min_size=16, max_size=16),
       special=st.sampled_from([None, math.inf, -math.inf, math.nan, 0.0, -0.0]),
       seed=st.integers(min_value=0, max_value=2 ** 32 - 1))
def test_the_bound_holds_for_entries_of_any_magnitude(n, r0, rexp, xexp, special, seed):
    # each entry its own power of ten (subnormal to near overflow), r0 up to n (no energy),
    # one special value in R or xi: the bound holds, or the step is needed
    rng = np.random.default_rng(seed)
    r0 = min(r0, n)
    e = np.array(rexp[:n * n], dtype=float).reshape(n, n)
    with np.errstate(over="ignore", under="ignore"):
        R = np.triu(rng.standard_normal((n, n)) * 10.0 ** e)
        xi = rng.standard_normal(n) * 10.0 ** np.array(xexp[:n], dtype=float)
    R[:r0] = 0.0
    if special is not None:
        if rng.integers(2) and r0 < n:
            i = int(rng.integers(r0, n))
            R[i, int(rng.integers(i, n))] = special
        else:
            xi[int(rng.integers(n))] = special
    R = R[:, :, None].copy()
    with np.errstate(all="ignore"):
        bnd = _bound(_weights(R, r0), xi, r0)
        E = _energy(R, r0, xi)
    if K._energy_needed.py_func(bnd, 1e308, 1e308, 0, 1) == 0:
        assert math.isfinite(E) and E <= bnd * K.ENERGY_SLACK + K.ENERGY_FLOOR


def _samples(B):
    # dispersed plants, limits and disturbances (as tests/test_engine_block.py's)
    return [Sample(seed=i, actuator=Actuator(torque_limit=0.3 + 0.02 * i),
                   uncertainty=Uncertainty(frequency_scale=0.9 + 0.02 * (i % 10),
                                           input_gain=0.05 * (i % 3)),
                   disturbance=Disturbance.paper() if i % 3 else Disturbance.none())
            for i in range(B)]


def _fused_and_every_step(law, samples, residual_after, duration=4.0, dt=1e-3):
    kw = dict(reference=REF, shaper=paper_shaper(), duration=duration, dt=dt,
              record_xi=False, record="metrics")
    fused = _run(PLANT, law, samples, metrics=residual_after, **kw)
    every = _run(PLANT, law, samples, **kw)          # the same loop, E at every step
    assert fused["metrics"] is not None and every["metrics"] is None
    want = np.empty((len(samples), len(METRIC_KEYS)))
    K.metrics_batch(every["outs"][0], every["outs"][3], every["outs"][6], 0, len(samples), dt,
                    REF.target, every["umin"], every["umax"], residual_after, want)
    return fused, every, want


def _bits(a):
    return np.where(np.isnan(a), np.nan, a).view(np.int64)


@pytest.mark.parametrize("law", list(LAWS))
def test_skipped_energies_move_no_metric(law):
    # the window from the first sample (0), the second (1 ms), the middle, the last sample
    # (4.0 s: only that sample in it), beyond the run, and in an 8 s run whose energy peaks
    # before the window (so the window's threshold is its own); 11 samples: a full block and
    # a padded one
    for duration, residual_after in ((4.0, 0.0), (4.0, 1e-3), (4.0, 2.5), (4.0, 3.999),
                                     (4.0, 4.0), (4.0, 4.5), (8.0, 5.0)):
        fused, every, want = _fused_and_every_step(LAWS[law], _samples(11), residual_after,
                                                   duration=duration)
        assert np.array_equal(fused["status"], every["status"])
        assert np.array_equal(_bits(fused["metrics"]), _bits(want)), residual_after
    E = every["outs"][6]
    assert np.sum(E[5000:].max(axis=0) < E.max(axis=0)) >= 6


def test_a_skipping_sample_that_diverges_keeps_its_status(monkeypatch):
    # mode 1 starts large and decays (its peak is at the start, so later steps are skipped);
    # mode 2 starts tiny and grows 1.3x a step until its energy overflows; theta, theta' do not
    # see the modes (their output rows zeroed), so E alone marks the divergence
    real = K.closed_loop

    def crafted(steps, dt, Phi, Gam, Cth, Crt, Q, xi0, *a, **kw):
        Phi[1] *= 0.998
        Phi[2] *= 1.3
        Cth[2:] = 0.0
        Crt[2:] = 0.0
        xi0[2:4] = 1e150
        xi0[4:6] = 1e-50
        return real(steps, dt, Phi, Gam, Cth, Crt, Q, xi0, *a, **kw)

    monkeypatch.setattr(K, "closed_loop", crafted)
    for residual_after in (0.0, 0.5, 4.0):
        fused, every, want = _fused_and_every_step(LAWS["pid"], _samples(9), residual_after)
        st = every["status"]
        assert np.all((st > 100) & (st < 4000)), st       # after a while, before the end
        assert np.all(np.isfinite(every["outs"][0][:st.min()]))
        assert np.array_equal(fused["status"], st)
        assert np.array_equal(_bits(fused["metrics"]), _bits(want)), residual_after


def test_the_skip_is_taken_in_a_real_run():
    # replay the decision on the recorded states of 8 samples (one block): most steps of a
    # 4 s slew need no exact energy (the bound is within a few % of E on this plant)
    samples = _samples(8)
    r = _run(PLANT, LAWS["vsofc_tanh_sc"], samples, reference=REF, shaper=paper_shaper(),
             duration=4.0, dt=1e-3, record_xi=True, record="all")
    X, E = r["out_xi"], r["outs"][6]
    R, r0 = K.energy_factor(r["Q"])
    m, n, B = X.shape
    c, w = np.empty(n), np.empty((n, B))
    for g in range(B):
        K._energy_weights.py_func(R, r0, g, c, w[:, g])
    w = w[r0:]
    bnd = ((w[None, :, :] * X[:, r0:, :]) ** 2).sum(axis=1)
    peak = np.zeros(B)
    skipped = 0
    for k in range(m):
        if all(K._energy_needed.py_func(bnd[k, g], peak[g], math.nan, k, m + 1) == 0
               for g in range(B)):
            skipped += 1
            assert np.all(E[k] < peak)
        peak = np.maximum(peak, E[k])
    assert skipped > 0.5 * m, skipped

