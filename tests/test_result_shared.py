"""SimResult's series shared with the engine's caches (result.SharedSeries, issue 13): copied on
the first read, so that no run's caller can change another run's series."""

import dataclasses
import pickle

import numpy as np

from flexslew import VSOFC, FlexibleSpacecraft, simulate
from flexslew import _cache
from flexslew.result import SharedSeries
from flexslew.shaping import paper_shaper

PLANT = FlexibleSpacecraft.paper()
SHARED = ("t", "theta_ref", "theta_ref_rate", "torque_ref", "command")


def _run():
    return simulate(PLANT, VSOFC(compensator=True), shaper=paper_shaper(), duration=4.0)


def test_each_result_owns_its_copy():
    # the truth: two runs with the same inputs hit the same cache entry; each result's series
    # is its own writable array, and writing into one leaves the other equal to a run made
    # with every cache off
    a, b = _run(), _run()
    with _cache.disabled():
        fresh = _run()
    for name in SHARED:
        assert isinstance(a.__dict__[name], SharedSeries)    # not copied before a read
        va, vb = getattr(a, name), getattr(b, name)
        assert va.flags.writeable and not np.shares_memory(va, vb)
        va[:] = -1.0
        assert np.array_equal(getattr(b, name), getattr(fresh, name))
        assert getattr(a, name) is va                       # one copy, kept
    # a third run after the writes reads the cache's arrays unchanged
    c = _run()
    for name in SHARED:
        assert np.array_equal(getattr(c, name), getattr(fresh, name))


def test_unread_series_survive_pickle_replace_and_equality():
    # pickling, dataclasses.replace and == before any read give the same series as reading
    a = _run()
    b = pickle.loads(pickle.dumps(a))
    c = dataclasses.replace(a, seed=a.seed)
    assert a == b and a == c
    for name in SHARED:
        assert np.array_equal(getattr(b, name), getattr(a, name))
        assert np.array_equal(getattr(c, name), getattr(a, name))


def test_metrics_do_not_copy_the_shared_series():
    # the metrics read theta, torque and energy only: the shared series stay uncopied
    a = _run()
    m = a.metrics()
    assert np.isfinite(m["peak_energy"])
    assert all(isinstance(a.__dict__[n], SharedSeries) for n in SHARED)
