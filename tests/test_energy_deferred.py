"""A single run's energy pass deferred to the first read (issue 13; result.EnergySeries).

``simulate`` leaves ``E`` uncomputed only when ``_kernels.energy_bounded`` shows that no
``E_k`` of the run can be non-finite, so where a run is marked diverged does not move. Truths:
the single-run kernel with its energy pass run at once (and the batch of one's metrics) for the
values, bit for bit; the energy pass itself on extreme states for the bound; the batch row for a
run whose energy overflows while its hub angle is still finite.
"""

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexslew import (Actuator, Disturbance, DivergenceError, FlexibleSpacecraft,
                      PIDAntiWindup, Sample, Uncertainty, VSOFC, simulate, simulate_batch)
from flexslew import _kernels as K
from flexslew.engine import _run
from flexslew.result import EnergySeries
from flexslew.shaping import paper_shaper

PLANT = FlexibleSpacecraft.paper()


@pytest.mark.parametrize("law", [PIDAntiWindup(), VSOFC(compensator=True, switching="tanh")],
                         ids=["pid", "vsofc_sc_tanh"])
def test_energy_is_computed_on_first_read_and_equals_the_kernels(law):
    kw = dict(shaper=paper_shaper(), duration=20.0, dt=1e-3)
    s = Sample(seed=5, uncertainty=Uncertainty.paper(), disturbance=Disturbance.paper())
    r = simulate(PLANT, law, seed=5, uncertainty=Uncertainty.paper(),
                 disturbance=Disturbance.paper(), **kw)
    assert isinstance(r.__dict__["energy"], EnergySeries)         # not computed yet
    b = pickle.loads(pickle.dumps(r))                               # travels unread
    c = dataclasses.replace(r, seed=r.seed)
    eager = _run(PLANT, law, [s], reference=r.reference, record_xi=True, **kw)
    assert eager["energy_filled"]                                  # energy pass at once
    E = r.energy
    assert r.energy is E and isinstance(r.__dict__["energy"], np.ndarray)
    assert np.array_equal(E, eager["outs"][6][:, 0])
    one = simulate_batch(PLANT, law, [s], **kw)
    assert np.array_equal(b.energy, E) and np.array_equal(c.energy, E)
    assert r.metrics()["peak_energy"] == one.metrics["peak_energy"][0]


def test_simulate_raises_where_the_energy_overflows_first():
    # E overflows at sample 61 while theta is finite (tests/test_engine.py): energy_bounded
    # refuses to defer, the energy pass runs and marks the batch row's sample
    act = Actuator(torque_limit=1e300)
    two = simulate_batch(PLANT, PIDAntiWindup(kd=1e7), [Sample(actuator=act), Sample()],
                         duration=2.0, dt=1e-3)
    k = int(two.status[0])
    assert k > 0
    with pytest.raises(DivergenceError, match=rf"\(sample {k}\)"):
        simulate(PLANT, PIDAntiWindup(kd=1e7), duration=2.0, dt=1e-3, actuator=act)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(min_value=2, max_value=12), r0=st.integers(min_value=0, max_value=2),
       scale=st.floats(min_value=-3.0, max_value=3.0), mag=st.floats(min_value=0.0,
                                                                     max_value=170.0),
       special=st.sampled_from([None, math.inf, -math.inf, math.nan]),
       seed=st.integers(min_value=0, max_value=2 ** 32 - 1))
def test_bounded_energy_is_finite(n, r0, scale, mag, special, seed):
    # energy_bounded true => every E_k of the energy pass is finite; and states of ordinary
    # size with no non-finite entry are bounded (the pass is deferred in practice)
    rng = np.random.default_rng(seed)
    m = 300
    R = np.triu(rng.standard_normal((n, n)) * 10.0 ** scale)[:, :, None].copy()
    r0 = min(r0, n - 1)
    R[:r0] = 0.0
    xi = (rng.standard_normal((m, n)) * 10.0 ** mag)[:, :, None].copy()
    if special is not None:
        xi[rng.integers(m), rng.integers(n), 0] = special
    status = np.full(1, -1, dtype=np.int64)
    E = np.empty((m, 1))
    K.energy_series(xi, R, r0, E, status.copy())
    bounded = K.energy_bounded(xi, R, r0, status)
    if bounded:
        assert np.all(np.isfinite(E))
    if special is None and mag <= 140.0:
        assert bounded
    if special is not None:
        assert not bounded
