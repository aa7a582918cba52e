"""Tests of FlexibleSpacecraft (flexslew.model, paper Eqs. 2-4).

Independent truths: the secular equation of the unconstrained problem, the closed form for one
mode, conservation of energy, an exact matrix-exponential solution, and the assumed-modes
builder for the default constants.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

from flexslew import FlexibleSpacecraft, ModelError
from flexslew.model import PAPER_COUPLING, PAPER_DAMPING, PAPER_FREQUENCIES, PAPER_J

ROOT = Path(__file__).resolve().parents[1]


def secular_roots(J, delta, omega):
    """Unconstrained frequencies of modal data, independently of any eigen-solver.

    With ``M_qq = I``, ``K_qq = diag(omega^2)``, ``det(K - lam M) = 0`` reduces (Schur
    complement on the hub row) to ``J + lam sum_i delta_i^2 / (omega_i^2 - lam) = 0``: one root
    in each interval between consecutive ``omega_i^2`` (sorted) and one above the last.
    """
    order = np.argsort(omega)
    w2, d2 = np.asarray(omega)[order] ** 2, np.asarray(delta)[order] ** 2

    def g(lam):
        return J + lam * np.sum(d2 / (w2 - lam))

    hi = w2[-1] * 2
    while g(hi) <= 0:
        hi *= 2
    edges = list(w2) + [hi]
    out = []
    for lo, up in zip(edges[:-1], edges[1:]):
        eps = 1e-12 * up
        out.append(brentq(g, lo + eps, up - eps, xtol=1e-14, rtol=1e-15, maxiter=500))
    return np.sqrt(out)


def _separated(omega, gap=1e-6):
    """Frequencies at least ``gap`` apart, relatively: the secular equation's brackets (one
    root between consecutive omega_i^2, found by brentq inside them) need an interval wider
    than their margin (found by hypothesis: 2.0 and 2 - 7.4e-13 left an empty bracket)."""
    w = np.sort(omega)
    return bool(np.all(np.diff(w) >= gap * w[1:]))


plants = st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.lists(st.floats(0.5, 300.0), min_size=n, max_size=n, unique=True).filter(_separated),
    st.lists(st.floats(0.01, 3.0), min_size=n, max_size=n),
    st.floats(1.05, 20.0)))


def _same(a, b):
    """Equal up to rounding (sqrt(omega^2) need not give omega back bit for bit)."""
    return (a.n_modes == b.n_modes and np.isclose(a.J, b.J, rtol=1e-15)
            and all(np.allclose(x, y, rtol=1e-14, atol=0) for x, y in
                    [(a.coupling, b.coupling), (a.M_qq, b.M_qq), (a.C_qq, b.C_qq),
                     (a.K_qq, b.K_qq)]))


def _plant(spec):
    omega, delta, margin = spec
    delta = np.asarray(delta)
    return FlexibleSpacecraft(margin * float(delta @ delta), delta, omega)


# --- eigenstructure -----------------------------------------------------------------------------
def test_the_plant_strategy_refuses_near_repeated_frequencies():
    # the filter refuses the pair hypothesis found (which the secular-equation truth cannot
    # bracket: those plants are not covered by test_state_matrix_eigenvalues) and keeps an
    # ordinary spread
    assert not _separated([2.0, 1.9999999999992597])
    assert _separated([0.5, 2.0, 300.0])


@settings(max_examples=40, deadline=None)
@given(plants)
def test_state_matrix_eigenvalues(spec):
    # Truth: the secular equation. Undamped: eig(A) = {0, 0} U {+-j omega_u}.
    sc = _plant(spec)
    wu = secular_roots(sc.J, sc.coupling, sc.frequencies)
    ev = np.linalg.eigvals(sc.state_space()[0])
    ev = ev[np.argsort(np.abs(ev))]
    scale = float(np.max(wu))
    assert np.all(np.abs(ev[:2]) < 1e-6 * scale)           # the rigid mode's double zero
    assert np.allclose(ev[2:].real, 0.0, atol=1e-9 * scale)
    assert np.allclose(np.sort(ev[2:].imag[ev[2:].imag > 0]), wu, rtol=1e-8)
    assert np.allclose(np.sort(ev[2:].imag[ev[2:].imag < 0]), -wu[::-1], rtol=1e-8)
    # unconstrained_modes() solves inverted (M_s q = omega^-2 K q): mode 1 to rounding, mode i
    # to rounding times (omega_i / omega_1)^2 and the conditioning J / (J - delta^T delta).
    w, V = sc.unconstrained_modes()
    kappa = sc.J / (sc.J - sc.coupling @ sc.coupling)
    tol = 1e-13 + 8 * np.finfo(float).eps * kappa * (wu / wu[0]) ** 2
    assert np.all(np.abs(w / wu - 1) <= tol)
    assert np.allclose(V.T @ sc.M @ V, np.eye(sc.n_modes), atol=1e-9)
    assert np.allclose(V.T @ sc.K @ V, np.diag(w ** 2), rtol=1e-8, atol=1e-8 * scale ** 2)


def test_one_mode_closed_form():
    # Truth: with one mode, omega_u = omega sqrt(J / (J - delta^2)), b_hat = 1 / (J - delta^2).
    sc = FlexibleSpacecraft(3.0, [1.2], [5.0], 0.0)
    assert np.isclose(sc.unconstrained_modes()[0][0], 5 * np.sqrt(3 / (3 - 1.44)), rtol=1e-14)
    assert np.isclose(sc.nominal_input_gain(), 1 / (3 - 1.44), rtol=1e-14)
    A, B, C, D = sc.state_space()
    assert np.isclose(B[2, 0], 1 / (3 - 1.44)) and np.isclose(B[3, 0], -1.2 / (3 - 1.44))


def test_damping_enters_as_two_zeta_omega():
    # Truth: an immovable hub leaves s^2 + 2 zeta omega s + omega^2 per mode.
    sc = FlexibleSpacecraft(1e12, [0.5, 0.2], [3.0, 17.0], [0.05, 0.2])
    ev = np.linalg.eigvals(sc.state_space()[0])
    ev = np.sort_complex(ev[ev.imag > 1e-6])
    ev = ev[np.argsort(ev.imag)]
    w, z = np.array([3.0, 17.0]), np.array([0.05, 0.2])
    assert np.allclose(ev, -z * w + 1j * w * np.sqrt(1 - z ** 2), rtol=1e-9)


# --- dynamics -----------------------------------------------------------------------------------
def test_free_response_conserves_energy():
    # Truth: undamped, d/dt (1/2 z'^T M z' + 1/2 z^T K z) = 0, to integrator precision.
    sc = FlexibleSpacecraft.paper().perturbed(damping=0.0)
    A = sc.state_space()[0]
    n1 = sc.n_modes + 1
    x0 = np.random.default_rng(7).normal(size=2 * n1) * np.r_[np.ones(n1), 10 * np.ones(n1)]

    def energy(x):
        z, zd = x[:n1], x[n1:]
        return 0.5 * zd @ sc.M @ zd + 0.5 * z @ sc.K @ z

    sol = solve_ivp(lambda t, x: A @ x, (0.0, 5.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=False, t_eval=np.linspace(0, 5, 51))
    E = np.array([energy(x) for x in sol.y.T])
    assert sol.success
    assert np.max(np.abs(E / E[0] - 1)) < 1e-9
    # with damping the energy may only decrease (dE/dt = -z'^T C z')
    Ad = FlexibleSpacecraft.paper().state_space()[0]
    sol = solve_ivp(lambda t, x: Ad @ x, (0.0, 5.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-12, t_eval=np.linspace(0, 5, 51))
    Ed = np.array([energy(x) for x in sol.y.T])
    assert np.all(np.diff(Ed) < 1e-9 * Ed[0]) and Ed[-1] < 0.99 * Ed[0]


def test_forced_response_matches_matrix_exponential():
    # Truth: a piecewise-linear torque u(t) = sum_k c_k (t - t_k)_+ with breakpoints on the
    # grid (which python-control's linear interpolation represents exactly). Each unit ramp
    # response is exp([[A, B, 0], [0, 0, 1], [0, 0, 0]] t) applied to e_last, evaluated at
    # each output time directly (no time stepping).
    control = pytest.importorskip("control")
    sc = FlexibleSpacecraft.paper()
    A, B, C, _ = sc.state_space()
    nx = A.shape[0]
    knots = np.array([0.0, 1.0, 4.0, 5.0, 8.0, 9.0])
    values = np.array([0.0, 0.5, 0.5, -0.5, -0.5, 0.0])
    slopes = np.diff(values) / np.diff(knots)
    kinks = np.r_[slopes[0], np.diff(slopes), -slopes[-1]]     # slope changes at the knots
    T = np.linspace(0.0, 12.0, 1201)
    U = np.interp(T, knots, values)
    resp = control.forced_response(sc.to_control(), T, U)

    Z = np.zeros((nx + 2, nx + 2))
    Z[:nx, :nx], Z[:nx, nx] = A, B[:, 0]
    Z[nx, nx + 1] = 1.0

    def ramp(t):
        return expm(Z * t)[:nx, nx + 1] if t > 0 else np.zeros(nx)

    check = np.arange(0, 1201, 25)
    exact = np.array([sum(c * ramp(T[i] - tk) for c, tk in zip(kinks, knots)) for i in check])
    y = exact @ C.T
    assert np.allclose(resp.outputs[:, check].T, y, rtol=1e-9, atol=1e-12 * np.abs(y).max())


def test_to_control_matches_state_space():
    control = pytest.importorskip("control")
    sc = FlexibleSpacecraft.paper(3)
    sys_ = sc.to_control()
    A, B, C, D = sc.state_space()
    assert np.array_equal(sys_.A, A) and np.array_equal(sys_.B, B)
    assert sys_.input_labels == ["T"] and sys_.output_labels == ["theta", "theta_rate"]
    assert isinstance(sys_, control.StateSpace)


# --- the default parameter set ----------------------------------------------------------------
def test_paper_values():
    sc = FlexibleSpacecraft.paper()
    assert sc.J == PAPER_J and np.array_equal(sc.coupling, PAPER_COUPLING)
    assert np.allclose(sc.frequencies, PAPER_FREQUENCIES) and np.allclose(sc.damping, 0.004)
    assert sc.is_modal and sc.n_modes == 5 and sc.name == "paper"
    assert FlexibleSpacecraft.paper(2) == sc.truncated(2)
    # Truth: the secular equation; these are the numbers docs/model.md states.
    wu = secular_roots(sc.J, sc.coupling, sc.frequencies)
    assert np.allclose(sc.unconstrained_modes()[0], wu, rtol=1e-12)
    assert np.allclose(wu, [3.694, 17.03, 47.26, 94.57, 153.01], rtol=3e-4)
    # participation: the modes carry less than the whole inertia (M positive definite)
    assert 0 < sc.participation().sum() < 1
    assert np.isclose(sc.nominal_input_gain(), 1 / (PAPER_J - np.sum(np.square(PAPER_COUPLING))))


def test_paper_constants_come_from_the_assumed_modes_builder():
    # Truth: the builder (flexslew.appendage) on the SPEC 1 derivation set; its unconstrained
    # frequencies fit the paper's five numbers within 2 %.
    from flexslew.appendage import from_appendages, paper_appendage
    built = from_appendages(*paper_appendage(), n_functions=8, n_modes=5, damping=PAPER_DAMPING)
    assert np.isclose(built.J, PAPER_J, rtol=1e-4)
    assert np.allclose(built.coupling, PAPER_COUPLING, rtol=1e-4)
    wu = built.unconstrained_modes()[0]
    assert np.all(np.abs(wu / np.array(PAPER_FREQUENCIES) - 1) < 0.02)
    assert np.allclose(wu, [3.161, 17.03, 47.50, 93.03, 153.77], rtol=3e-4)


@pytest.mark.parametrize("n", [0, 6, -1])
def test_paper_n_modes(n):
    with pytest.raises(ModelError, match="n_modes"):
        FlexibleSpacecraft.paper(n)


# --- derived models and value semantics -------------------------------------------------------
def test_truncated_and_rigid():
    sc = FlexibleSpacecraft.paper()
    t2 = sc.truncated(2)
    assert t2.n_modes == 2 and np.array_equal(t2.coupling, sc.coupling[:2]) and t2.is_modal
    assert np.allclose(t2.frequencies, sc.frequencies[:2])
    rigid = sc.truncated(0)
    assert rigid.n_modes == 0 and rigid.unconstrained_modes()[0].size == 0
    A, B, _, _ = rigid.state_space()
    assert np.allclose(A, [[0, 1], [0, 0]]) and np.isclose(B[1, 0], 1 / sc.J)
    assert FlexibleSpacecraft(2.0, []).n_modes == 0
    with pytest.raises(ModelError, match="n_modes"):
        sc.truncated(6)


def test_perturbed():
    sc = FlexibleSpacecraft.paper()
    p = sc.perturbed(frequency_scale=[1.1, 0.9, 1, 1, 1], J_scale=1.2, damping=0.01)
    assert np.allclose(p.frequencies[:2], [1.1 * 3.161, 0.9 * 16.954])
    assert np.isclose(p.J, 1.2 * sc.J) and np.allclose(p.damping, 0.01)
    assert np.array_equal(p.coupling, sc.coupling)
    assert _same(sc.perturbed(), sc)
    with pytest.raises(ModelError, match="frequencies"):
        sc.perturbed(frequency_scale=-1.0)
    with pytest.raises(ModelError, match="modal"):
        FlexibleSpacecraft(3.0, [1.0, 0.5], K_qq=[[4.0, 1.0], [1.0, 9.0]]).perturbed()


def test_matrix_form_and_to_dict():
    # Truth: a general (non-modal) M_qq, K_qq gives the generalised eigenvalues.
    Mqq = np.array([[1.0, 0.2], [0.2, 0.5]])
    Kqq = np.array([[4.0, 1.0], [1.0, 9.0]])
    sc = FlexibleSpacecraft(3.0, [0.4, 0.3], M_qq=Mqq, K_qq=Kqq, C_qq=0.01 * Kqq)
    assert not sc.is_modal
    lam = np.roots(np.polyfit([0, 1, 2], [np.linalg.det(Kqq - x * Mqq) for x in (0, 1, 2)], 2))
    assert np.allclose(sc.frequencies, np.sqrt(np.sort(lam)))
    d = sc.to_dict()
    assert set(d) == {"J", "coupling", "M_qq", "C_qq", "K_qq"}
    assert FlexibleSpacecraft(**d) == sc
    m = FlexibleSpacecraft.paper().to_dict()
    assert set(m) == {"J", "coupling", "frequencies", "damping"}
    assert _same(FlexibleSpacecraft(**m), FlexibleSpacecraft.paper())
    json.dumps(m)


def test_value_semantics():
    a, b = FlexibleSpacecraft.paper(), FlexibleSpacecraft.paper()
    assert a == b and hash(a) == hash(b) and a != a.truncated(4)
    assert "J=29.986" in repr(a) and "3.161" in repr(a)
    with pytest.raises(ValueError):
        a.M[0, 0] = 1.0                                   # frozen arrays
    with pytest.raises(ValueError):
        a.coupling[0] = 1.0


# --- validation: each bad input names its field --------------------------------------------
GOOD = dict(J=30.0, coupling=[2.0, 0.5], frequencies=[3.0, 17.0], damping=0.01)


@pytest.mark.parametrize("change, match", [
    (dict(J=np.nan), r"^J = nan: must be finite"),
    (dict(J=np.inf), r"^J = inf"),
    (dict(J=-1.0), r"^J = -1.0: must be > 0"),
    (dict(J="heavy"), r"^J = 'heavy'"),
    (dict(coupling=[2.0, np.nan]), r"^coupling\[1\] = nan"),
    (dict(frequencies=[3.0, np.inf]), r"^frequencies\[1\] = inf"),
    (dict(frequencies=[3.0, 0.0]), r"^frequencies\[1\] = 0.0: must be > 0"),
    (dict(frequencies=[-3.0, 17.0]), r"^frequencies\[0\] = -3.0"),
    (dict(frequencies=[3.0]), r"^frequencies: has 1 entries, expected 2"),
    (dict(damping=1.0), r"^damping\[0\] = 1.0: must be in \[0, 1\).*not a percentage"),
    (dict(damping=[0.01, -0.1]), r"^damping\[1\] = -0.1"),
    (dict(damping=[0.01, np.nan]), r"^damping\[1\] = nan"),
    (dict(damping=[0.1, 0.1, 0.1]), r"^damping: has 3 entries, expected 1 or 2"),
    (dict(J=4.0), r"^J = 4.0: the mass matrix M is not positive definite.*4.25"),
    (dict(J=4.25), r"^J = 4.25: the mass matrix M is not positive definite"),
    (dict(coupling=[[2.0, 0.5]]), r"^coupling: must be one-dimensional"),
])
def test_modal_validation(change, match):
    with pytest.raises(ModelError, match=match):
        FlexibleSpacecraft(**{**GOOD, **change})


K2 = [[4.0, 1.0], [1.0, 9.0]]


@pytest.mark.parametrize("kwargs, match", [
    (dict(K_qq=[[4.0, 1.0], [0.0, 9.0]]), r"^K_qq: must be symmetric"),
    (dict(K_qq=K2, M_qq=[[1.0, 0.1], [0.0, 1.0]]), r"^M_qq: must be symmetric"),
    (dict(K_qq=K2, C_qq=[[0.1, 0.0], [0.05, 0.1]]), r"^C_qq: must be symmetric"),
    (dict(K_qq=[[4.0, np.nan], [np.nan, 9.0]]), r"^K_qq\[0, 1\] = nan: must be finite"),
    (dict(K_qq=[[4.0, 0.0, 0.0]]), r"^K_qq: has shape \(1, 3\), expected \(2, 2\)"),
    (dict(K_qq=[[4.0, 7.0], [7.0, 9.0]]), r"^K_qq: must be positive definite"),
    (dict(K_qq=K2, M_qq=[[1.0, 2.0], [2.0, 1.0]]), r"^M_qq: must be positive definite"),
    (dict(K_qq=K2, C_qq=[[-0.1, 0.0], [0.0, 0.1]]), r"^C_qq: must be positive semi-definite"),
    # a small indefinite C_qq (found by a red-team pass: an absolute floor let it through,
    # giving a negative damping ratio)
    (dict(K_qq=K2, C_qq=[[-9e-13, 0.0], [0.0, 1e-12]]),
     r"^C_qq: must be positive semi-definite .*smallest eigenvalue is -9e-13"),
    (dict(K_qq=K2, M_qq=np.diag([1.0, 0.005])), r"^J = 30.0: the mass matrix M is not posit"),
    (dict(K_qq=K2, damping=0.01), r"damping ratios need frequencies"),
    (dict(), r"frequencies or K_qq is required"),
    (dict(K_qq=K2, frequencies=[3.0, 17.0]), r"frequencies and K_qq/M_qq were both given"),
    (dict(frequencies=[3.0, 17.0], C_qq=np.eye(2)), r"frequencies and C_qq were both given"),
])
def test_matrix_validation(kwargs, match):
    with pytest.raises(ModelError, match=match):
        FlexibleSpacecraft(30.0, [2.0, 0.5], **kwargs)


def test_errors_are_value_errors():
    with pytest.raises(ValueError):
        FlexibleSpacecraft(-1.0, [1.0], [1.0])


# --- docs ----------------------------------------------------------------------------------
def test_docs_tables_are_current():
    # Truth: docs/model.md quotes the output of docs/make_model_tables.py: the same text, every
    # number to one unit in the last digit shown (tests/doctables.py).
    from doctables import assert_quoted
    out = subprocess.run([sys.executable, str(ROOT / "docs" / "make_model_tables.py")],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    doc = (ROOT / "docs" / "model.md").read_text()
    assert out.strip()
    assert_quoted(out, doc, "docs/model.md", "docs/make_model_tables.py")


def test_docs_table_check_catches_a_stale_figure():
    # The comparison must fail on a figure off by more than one unit in its last digit, and
    # pass on one that only rounds differently.
    from doctables import assert_quoted
    page = "| a | b |\n|---|---|\n| 1.2345 | 2.0e-03 |"
    assert_quoted("| a | b |\n|---|---|\n| 1.2346 | 2.1e-03 |", page, "p", "s")
    with pytest.raises(AssertionError, match="stale"):
        assert_quoted("| a | b |\n|---|---|\n| 1.2348 | 2.0e-03 |", page, "p", "s")
    with pytest.raises(AssertionError, match="stale"):
        assert_quoted("| a | c |\n|---|---|\n| 1.2345 | 2.0e-03 |", page, "p", "s")


def test_docstring_examples_run():
    import doctest

    import flexslew.appendage
    import flexslew.model
    for mod in (flexslew.model, flexslew.appendage):
        assert doctest.testmod(mod).failed == 0
