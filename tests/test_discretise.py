"""Tests of ``flexslew.discretise``: the block-diagonal modal ZOH against the dense, direct forms."""

import numpy as np
import pytest
from scipy.linalg import expm

from flexslew import FlexibleSpacecraft, SimulationError
from flexslew.discretise import check_sample_period, dense_zoh, modal_zoh

PLANTS = {
    "paper5": FlexibleSpacecraft.paper(),
    "paper2": FlexibleSpacecraft.paper(2),
    "undamped": FlexibleSpacecraft(10.0, [1.2, 0.4], [2.0, 9.0], 0.0),
    "heavily_damped": FlexibleSpacecraft(5.0, [0.9], [4.0], 0.6),
}


@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize("dt", [1e-3, 7e-3])
def test_modal_zoh_equals_expm_of_augmented_matrix(name, dt):
    # Truth: scipy.linalg.expm of the augmented matrix [[A dt, B dt], [0, 0]] in the physical
    # state (dense_zoh, written independently of the modal decomposition).
    plant = PLANTS[name]
    Phi, Gam = modal_zoh(plant, dt).dense()
    A, B, _, _ = plant.state_space()
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = A * dt
    aug[:n, n] = B[:, 0] * dt
    E = expm(aug)
    np.testing.assert_allclose(Phi, E[:n, :n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(Gam, E[:n, n], rtol=0, atol=1e-12)
    Pd, Gd = dense_zoh(plant, dt)
    np.testing.assert_allclose(Phi, Pd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Gam, Gd, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", PLANTS)
def test_blocks_carry_the_eigenvalues_of_A(name):
    # Truth: the eigenvalues of the continuous A (numpy.linalg.eigvals); each 2x2 block of the
    # modal ZOH must have eigenvalues exp(lambda dt) of one pole pair (the rigid block: 1, 1).
    plant = PLANTS[name]
    dt = 2e-3
    z = modal_zoh(plant, dt)
    A, _, _, _ = plant.state_space()
    lam = np.linalg.eigvals(A)
    expected = np.exp(lam * dt)
    got = np.concatenate([np.linalg.eigvals(b.reshape(2, 2)) for b in z.Phi])
    got, expected = matched(got, expected)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-7)   # rigid pair: defective, ~sqrt(eps)
    # elastic blocks are exp of [[alpha, beta], [-beta, alpha]] dt: compare the logs directly
    el = lam[np.abs(lam) > 1e-6]
    el = np.sort_complex(el[el.imag > 0])
    blk = []
    for b in z.Phi[1:]:
        ev = np.linalg.eigvals(b.reshape(2, 2))
        blk.append(np.log(ev[np.argmax(ev.imag)]) / dt)
    got, el = matched(np.array(blk), el)
    np.testing.assert_allclose(got, el, rtol=1e-10)


def matched(a, b):
    """``a`` and ``b`` reordered so that ``a[i]`` is paired with ``b[i]`` at least total distance
    (an assignment, not a sort: a sort's order flips on real parts of +-1e-15)."""
    from scipy.optimize import linear_sum_assignment
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    i, j = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return a[i], b[j]


def test_matched_pairs_a_set_not_an_order():
    a = np.array([1e-15 + 2j, -1e-15 + 9j, 3.0])
    b = np.array([3.0, -2e-15 + 9j, 2e-15 + 2j])
    x, y = matched(a, b)
    np.testing.assert_allclose(x, y, atol=1e-14)


@pytest.mark.parametrize("name", PLANTS)
def test_energy_form_equals_physical_energy(name):
    # Truth: E = q'^T q' + q^T K_qq q evaluated on the physical state x = T xi (SPEC Sec. 6).
    plant = PLANTS[name]
    z = modal_zoh(plant, 1e-3)
    n1 = plant.n_modes + 1
    rng = np.random.default_rng(1)
    for _ in range(20):
        xi = rng.standard_normal(z.T.shape[1])
        x = z.T @ xi
        q, qd = x[1:n1], x[n1 + 1:]
        E = qd @ qd + q @ plant.K_qq @ q
        assert xi @ z.Q @ xi == pytest.approx(E, rel=1e-12, abs=1e-14)
        # the output rows give theta and theta'
        assert z.Cth @ xi == pytest.approx(x[0], rel=1e-12, abs=1e-14)
        assert z.Crt @ xi == pytest.approx(x[n1], rel=1e-12, abs=1e-14)


def test_too_coarse_dt_names_the_mode():
    # Truth: the Nyquist limit omega dt < pi of the fastest unconstrained mode (153.01 rad/s).
    plant = FlexibleSpacecraft.paper()
    w, _ = plant.unconstrained_modes()
    check_sample_period(plant, 0.99 * np.pi / w.max())
    with pytest.raises(SimulationError, match=r"mode 5 \(153(\.\d+)? rad/s\)"):
        check_sample_period(plant, 1.01 * np.pi / w.max())
