"""The compiled loops' hub angle and rate: formed in the plant step, equal to ``C xi``.

Since issue 13 the loops form ``theta_{k+1}`` and ``theta'_{k+1}`` while they advance the plant
(``_kernels._block_next``): the free response's share ``C Phi xi_k`` does not wait for the law's
torque, which is then added as ``(C Gamma) u_k`` (and ``(C G_a) u_a`` with an appendage loop).
That is ``C xi_{k+1}`` reassociated. Truth: NumPy's product of the rows ``C`` and the recorded
modal states ``xi_k``, within 1e-12 of ``max_k sum_i |C_i xi_k,i|`` (the rounding of either sum
is a few ulps of that scale, about 1e-15 for twelve states; a missing or wrong term is of the
order of the term itself), for the single-run and the batch loop, every law with a compiled
loop, several sample periods, dispersed plants and disturbances.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexslew import (Disturbance, FlexibleSpacecraft, PIDAntiWindup, ReferenceModel, Sample,
                      Uncertainty, VSOFC, simulate)
from flexslew.engine import _run

PLANT = FlexibleSpacecraft.paper()
LAWS = [PIDAntiWindup(), VSOFC(), VSOFC(compensator=True),
        VSOFC(compensator=True, switching="tanh")]


def _worst(out, xi, C):
    """max_k |out_k - C xi_k| / max_k sum_i |C_i xi_k,i|."""
    exact = xi @ C
    scale = float(np.max(np.abs(xi) @ np.abs(C)))
    return float(np.max(np.abs(out - exact))) / scale


def _check(r, B, tol=1e-12):
    th, rt = r["outs"][0], r["outs"][1]
    for j in range(B):
        z = r["zohs"][j]
        xi = r["out_xi"][:, :, j]
        assert _worst(th[:, j], xi, z.Cth) <= tol
        assert _worst(rt[:, j], xi, z.Crt) <= tol


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(law=st.sampled_from(LAWS), dt=st.sampled_from([1e-3, 4e-3, 2e-2]),
       B=st.sampled_from([1, 3]), dispersed=st.booleans(), disturbed=st.booleans(),
       seed=st.integers(min_value=0, max_value=2 ** 32 - 1))
def test_recorded_theta_and_rate_are_C_xi(law, dt, B, dispersed, disturbed, seed):
    samples = [Sample(seed=seed + j,
                      uncertainty=Uncertainty.paper() if dispersed else Uncertainty(),
                      disturbance=Disturbance.paper() if disturbed else Disturbance.none())
               for j in range(B)]
    r = _run(PLANT, law, samples, reference=ReferenceModel(), shaper=None, duration=8.0,
             dt=dt, record_xi=True)
    assert np.all(r["status"] == -1)
    _check(r, B)


def test_the_check_fails_on_an_output_one_term_short():
    # The tolerance is far below one term of the sum: theta with the rigid mode's term of
    # C Gamma u left out (a plausible slip in the reassociated sum, and its smallest term:
    # about dt^2 / 2J of the torque) is refused by a factor of more than 1000.
    r = _run(PLANT, VSOFC(compensator=True, switching="tanh"), [Sample(seed=1)],
             reference=ReferenceModel(), shaper=None, duration=8.0, dt=1e-3, record_xi=True)
    _check(r, 1)
    z = r["zohs"][0]
    u = np.r_[0.0, r["outs"][3][:-1, 0]]              # the torque held over the last sample
    slip = r["outs"][0][:, 0] - z.Cth[0] * z.Gam[0] * u
    assert _worst(slip, r["out_xi"][:, :, 0], z.Cth) > 1e3 * 1e-12


@pytest.mark.parametrize("law", [PIDAntiWindup(), VSOFC(compensator=True, switching="tanh")],
                         ids=["pid", "vsofc_sc_tanh"])
def test_outputs_with_an_appendage_loop_are_C_xi(law):
    # The appendage inputs G_a u_a enter the plant step too: their share (C G_a) u_a is added to
    # theta, theta' after the hub torque's. A PPF law on the paper's patches that acts.
    from flexslew.active import paper_patches, tune_ppf
    pid = PIDAntiWindup()
    act = tune_ppf(PLANT, paper_patches(PLANT), (1, 2), kp=pid.kp, kd=pid.kd)
    r = _run(PLANT, law, [Sample(seed=3, disturbance=Disturbance.paper())],
             reference=ReferenceModel(), shaper=None, duration=8.0, dt=1e-3, record_xi=True,
             active=act)
    assert np.max(np.abs(r["active"]["u"])) > 1e-3          # the patches act
    _check(r, 1)
    # and the public result's series are these
    res = simulate(PLANT, law, duration=8.0, dt=1e-3, seed=3, disturbance=Disturbance.paper(),
                   active=act)
    assert np.array_equal(res.theta, r["outs"][0][:, 0])
