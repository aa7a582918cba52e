"""The three-axis plant: validation messages, construction from modal data and single-axis."""

import numpy as np
import pytest

from flexslew import FlexibleSpacecraft, ModelError
from flexslew.three_axis import FlexibleSpacecraft3

J0 = np.diag([40.0, 35.0, 30.0])


def test_from_single_axis_embeds_the_paper_plant():
    # truth: the definition, J = diag with J on the axis, Delta = coupling in that column
    p1 = FlexibleSpacecraft.paper()
    p3 = FlexibleSpacecraft3.from_single_axis(p1, "y", (40.0, 35.0))
    np.testing.assert_array_equal(np.diag(p3.J), [40.0, p1.J, 35.0])
    np.testing.assert_array_equal(p3.participation[:, 1], p1.coupling)
    assert np.all(p3.participation[:, [0, 2]] == 0)
    np.testing.assert_allclose(p3.frequencies, p1.frequencies, rtol=1e-15)
    # projected back along the axis: the same single-axis input gain 1/(J - d^T d)
    back = p3.along([0.0, 1.0, 0.0])
    assert back.nominal_input_gain() == pytest.approx(p1.nominal_input_gain(), rel=1e-14)
    # effective inertia J - Delta^T Delta: on the axis, 1/b_hat
    assert p3.effective_inertia()[1, 1] == pytest.approx(1.0 / p1.nominal_input_gain(),
                                                         rel=1e-13)


@pytest.mark.parametrize("kw, words", [
    (dict(J=np.diag([1.0, 1.0, -1.0])), ["J", "positive definite", "-1"]),
    (dict(J=np.diag([1.0, 1.0, 3.0])), ["J", "triangle inequality"]),
    (dict(J=[[40.0, 1.0, 0], [0, 35.0, 0], [0, 0, 30.0]]), ["J", "symmetric", "J[0, 1]"]),
    (dict(J=np.eye(2)), ["J", "shape", "(3, 3)"]),
    (dict(participation=[[0.0, 0.0, 6.0]]), ["mass matrix", "-6", "increase J"]),
    (dict(participation=[[0.0, 0.0]]), ["participation", "(N, 3)"]),
    (dict(participation=[[0.0, np.nan, 0.0]]), ["participation[0, 1]", "finite"]),
    (dict(frequencies=[-1.0]), ["frequencies[0] = -1.0", "> 0"]),
    (dict(frequencies=[1.0, 2.0]), ["frequencies", "expected 1"]),
    (dict(damping=[1.5]), ["damping[0] = 1.5", "[0, 1)", "percentage"]),
])
def test_bad_input_names_field_value_and_fix(kw, words):
    args = dict(J=J0, participation=[[0.0, 0.0, 2.0]], frequencies=[3.0], damping=0.01)
    args.update(kw)
    with pytest.raises(ModelError) as ei:
        FlexibleSpacecraft3(args["J"], args["participation"], args["frequencies"],
                            args["damping"])
    for w in words:
        assert w in str(ei.value)


def test_mass_matrix_condition_is_exactly_schur_positivity():
    # truth: [[J, D^T], [D, I]] > 0 iff J - s^2 D^T D > 0, whose edge s* solves the generalised
    # eigenproblem D^T D v = mu J v, s*^2 = 1/mu_max (scipy.linalg.eigh, a second method)
    from scipy.linalg import eigh
    D = np.array([[1.0, 2.0, 0.5], [0.3, -0.4, 1.0]])
    s_star = 1.0 / np.sqrt(eigh(D.T @ D, J0, eigvals_only=True)[-1])
    ok = FlexibleSpacecraft3(J0, 0.999 * s_star * D, [1.0, 2.0])
    assert np.linalg.eigvalsh(ok.M)[0] > 0
    with pytest.raises(ModelError, match="not positive definite"):
        FlexibleSpacecraft3(J0, 1.001 * s_star * D, [1.0, 2.0])


def test_modal_data_from_toml_csv_and_mapping_agree(tmp_path):
    D = [[0.1, 0.2, 2.0], [1.5, 0.0, -0.3]]
    w, z = [1.5, 4.0], [0.005, 0.01]
    toml = tmp_path / "m.toml"
    toml.write_text("[plant]\nJ = [[40.0, 0, 0], [0, 35.0, 0], [0, 0, 30.0]]\n"
                    f"participation = {D}\nfrequencies = {w}\ndamping = {z}\n")
    csvf = tmp_path / "m.csv"
    csvf.write_text("frequency_rad_s,damping,delta_x,delta_y,delta_z\n"
                    + "\n".join(f"{w[i]},{z[i]},{D[i][0]},{D[i][1]},{D[i][2]}" for i in range(2)))
    a = FlexibleSpacecraft3.from_modal_data(None, toml)
    b = FlexibleSpacecraft3.from_modal_data(J0, csvf)
    c = FlexibleSpacecraft3.from_modal_data(J0, dict(participation=D, frequencies=w, damping=z))
    for p in (a, b):
        np.testing.assert_array_equal(p.participation, c.participation)
        np.testing.assert_array_equal(p.frequencies, c.frequencies)
        np.testing.assert_array_equal(p.damping, c.damping)
        np.testing.assert_array_equal(p.J, c.J)


@pytest.mark.parametrize("name, text, words", [
    ("a.toml", "participation = [[0, 0, 1]]\n", ["J is missing"]),
    ("b.toml", "J = 3\nparticipation = [[0, 0, 1]]\nfrequencies = [1.0]\nbogus = 1\n",
     ["unknown key 'bogus'"]),
    ("c.toml", "J = [[1", ["not valid TOML"]),
    ("d.csv", "frequency_rad_s,damping,delta_x\n1,0,0\n", ["header", "delta_z"]),
    ("e.csv", "frequency_rad_s,damping,delta_x,delta_y,delta_z\n1,0,0,x,0\n",
     ["row 2", "not all numbers"]),
    ("f.txt", "", ["unknown format"]),
])
def test_modal_data_file_errors(tmp_path, name, text, words):
    f = tmp_path / name
    f.write_text(text)
    J = None if name.endswith(".toml") else J0
    with pytest.raises(ModelError) as ei:
        FlexibleSpacecraft3.from_modal_data(J, f)
    for w in words:
        assert w in str(ei.value)


def test_from_single_axis_errors():
    p1 = FlexibleSpacecraft.paper()
    with pytest.raises(ModelError, match="axis = 'w'"):
        FlexibleSpacecraft3.from_single_axis(p1, "w", (40.0, 35.0))
    with pytest.raises(ModelError, match="other_inertias"):
        FlexibleSpacecraft3.from_single_axis(p1, "z")
    with pytest.raises(ModelError, match="other_inertias\\[1\\] = -1.0"):
        FlexibleSpacecraft3.from_single_axis(p1, "z", (40.0, -1.0))
