"""The block loop (``_kernels._loop_block``): a metrics-only batch of a built-in law, run in
blocks of ``BLOCK`` samples with the whole step vectorised.

Truth: the phase loop (``_kernels._loop_batch``) on the same arguments, itself checked against
single runs in test_engine.py; every recorded number, and the divergence status, must be equal
bit for bit (each sample's operations are the same, in the same order).
"""
import math

import numpy as np
import pytest

from flexslew import (Actuator, Disturbance, FlexibleSpacecraft, PIDAntiWindup, ReferenceModel,
                      Sample, Uncertainty, VSOFC, simulate, simulate_batch)
from flexslew import _kernels
from flexslew.actuator import Sensors
from flexslew.controllers import SuperTwisting
from flexslew.engine import _run
from flexslew.metrics import METRIC_KEYS
from flexslew.shaping import paper_shaper

PLANT = FlexibleSpacecraft.paper()
VS = dict(lam=0.6, lam0=1.0, delta_bar=0.004, eta=0.004, delta_B=0.6, sigma=0.5, beta=20.0)
REF = ReferenceModel(bandwidth=0.3, damping=1.0)

# the laws and variants the block loop runs that test_engine.py's metrics-only matrix (PID,
# VSOFC sign and tanh with and without the compensator, against full recording by the phase
# loop) does not: the saturation law and the super-twisting law (each compiled copy costs
# seconds of the suite: the saturation law is run with its compensator only, the compensator
# being a plain argument of the one copy whose off path the matrix's laws take); tanh with the
# compensator again here with every input varied
LAWS = {
    **{f"vsofc_{sw}_{'sc' if comp else 'nosc'}": VSOFC(**VS, switching=sw, compensator=comp,
                                                       H=0.1, w0=0.05)
       for sw, comp in (("sat", True), ("tanh", True))},
    "sta_sc": SuperTwisting(compensator=True),
    "sta_nosc": SuperTwisting(compensator=False),
}


def _samples(B, actuator):
    # dispersed plants, limits, noise and D_B(t): every input the block loop packs differs
    # between samples (11 samples: one full block and a padded one)
    return [Sample(seed=i, actuator=actuator(i),
                   uncertainty=Uncertainty(frequency_scale=0.9 + 0.02 * i,
                                           input_gain=0.05 * (i % 3),
                                           input_gain_amplitude=0.3 if i % 2 else 0.0),
                   sensors=Sensors(theta_noise=1e-4, rate_noise=1e-4) if i % 4 == 1
                   else Sensors(),
                   disturbance=Disturbance.paper() if i % 3 else Disturbance.none())
            for i in range(B)]


def _both(plant, controller, samples, monkeypatch, **kw):
    kw = dict(reference=REF, shaper=paper_shaper(), duration=4.0, dt=1e-3, record_xi=False,
              record="metrics", **kw)
    block = _run(plant, controller, samples, **kw)
    with monkeypatch.context() as m:
        m.setattr(_kernels, "_BLOCK_LAWS", {})          # every batch takes the phase loop
        phase = _run(plant, controller, samples, **kw)
    return block, phase


def _fused_equals_metrics_pass(plant, controller, samples, phase, residual_after):
    # Truth: metrics_batch over the phase loop's recorded series. The block loop with the
    # metrics accumulated in the loop records nothing and gives the same ten, bit for bit.
    target = REF.target
    fused = _run(plant, controller, samples, reference=REF, shaper=paper_shaper(),
                 duration=4.0, dt=1e-3, record_xi=False, record="metrics",
                 metrics=residual_after)
    assert fused["metrics"] is not None
    assert fused["outs"][0].shape == (1, len(samples))     # theta not recorded
    want = np.empty((len(samples), len(METRIC_KEYS)))
    _kernels.metrics_batch(phase["outs"][0], phase["outs"][3], phase["outs"][6], 0,
                           len(samples), 1e-3, target, phase["umin"], phase["umax"],
                           residual_after, want)
    assert np.array_equal(fused["status"], phase["status"])
    assert np.array_equal(fused["metrics"], want, equal_nan=True)
    return want


@pytest.mark.parametrize("name", list(LAWS), ids=list(LAWS))
def test_block_loop_equals_phase_loop_bit_for_bit(name, monkeypatch):
    c = LAWS[name]
    assert c.code in _kernels._BLOCK_LAWS
    # (the rate limit and the lag are one per batch; the limits differ)
    act = lambda i: Actuator(torque_limit=0.3 + 0.02 * i, rate_limit=0.8, lag=0.01)  # noqa: E731
    block, phase = _both(PLANT, c, _samples(11, act), monkeypatch)
    assert np.array_equal(block["status"], phase["status"])
    assert np.all(block["status"] == -1)
    for i, series in ((0, "theta"), (3, "torque"), (6, "energy")):
        assert block["outs"][i].shape == (4001, 11), series
        assert np.array_equal(block["outs"][i], phase["outs"][i]), series
    # the run is not trivial: the torque reaches a limit somewhere and every slew moves
    assert np.any(np.abs(block["outs"][3]) >= 0.29)
    assert np.all(np.abs(block["outs"][0][-1]) > 0.01)
    m = _fused_equals_metrics_pass(PLANT, c, _samples(11, act), phase, residual_after=1.5)
    assert np.all(np.isfinite(m[:, [1, 2, 3, 4, 5, 6, 7, 8]]))   # residual window inside


def test_block_loop_other_mode_counts_and_one_sample(monkeypatch):
    # n is compiled in as a constant: a 2-mode plant (n = 6) and a 1-sample-per-block batch
    c = LAWS["vsofc_tanh_sc"]
    act = lambda i: Actuator(torque_limit=0.5)  # noqa: E731
    for plant, B in ((PLANT.truncated(2), 3), (PLANT, 2)):
        block, phase = _both(plant, c, _samples(B, act), monkeypatch)
        for i in (0, 3, 6):
            assert np.array_equal(block["outs"][i], phase["outs"][i])
        assert np.array_equal(block["status"], phase["status"])
        _fused_equals_metrics_pass(plant, c, _samples(B, act), phase, residual_after=5.0)


def test_block_loop_marks_divergence_per_sample(monkeypatch):
    # the rate loop is unstable (|1 - b_hat kd dt| > 1); only the unlimited wheel lets it grow
    # past every bound: its status is the first sample at which theta, theta' or E is not
    # finite, the same in both loops; the limited samples run through
    c = PIDAntiWindup(kd=1e7)
    samples = [Sample(seed=1), Sample(seed=2, actuator=Actuator(torque_limit=1e300)),
               Sample(seed=3)]
    block, phase = _both(PLANT, c, samples, monkeypatch)
    assert block["status"][1] >= 0
    assert np.array_equal(block["status"], phase["status"])
    assert block["status"][0] == block["status"][2] == -1
    for i in (0, 3, 6):
        ok = np.isfinite(phase["outs"][i])
        assert np.array_equal(np.isfinite(block["outs"][i]), ok)
        assert np.array_equal(block["outs"][i][ok], phase["outs"][i][ok])


def test_block_loop_is_the_campaign_path_and_equals_single_runs():
    # Truth: simulate() on each sample alone. simulate_batch without extra series records
    # metrics only, which takes the block loop; its metrics equal the single runs'.
    c = VSOFC(**VS, switching="sign", compensator=True)
    samples = _samples(9, lambda i: Actuator(torque_limit=0.4 + 0.01 * i))
    kw = dict(reference=REF, shaper=paper_shaper(), duration=6.0, dt=1e-3)
    calls = []
    real = _kernels._block_entry

    def spy(*a):
        calls.append(a[1])
        return real(*a)
    _kernels._block_entry, saved = spy, _kernels._block_entry
    try:
        batch = simulate_batch(PLANT, c, samples, **kw)
    finally:
        _kernels._block_entry = saved
    assert calls and calls[0][:2] == (12, 2)            # n = 12 states, energy from row 2
    for i, s in enumerate(samples):
        m = simulate(PLANT, c, uncertainty=s.uncertainty, actuator=s.actuator,
                     disturbance=s.disturbance, sensors=s.sensors, seed=s.seed, **kw).metrics()
        row = batch.row(i)
        for key in m:
            assert row[key] == m[key] or (math.isnan(row[key]) and math.isnan(m[key])), key
