"""Hinged panels as modal data: closed forms for one panel and a point-symmetric pair."""

import math

import numpy as np
import pytest

from flexslew import ModelError
from flexslew.three_axis.panels import HingedPanel, from_hinged_panels

I_S = np.diag([0.67, 2.67, 3.33])
JH = np.diag([80.0, 60.0, 70.0])


def _pair(beta=math.radians(30.0), c=0.48):
    s2 = np.array([math.sin(beta), 0.0, math.cos(beta)])
    mk = lambda y: HingedPanel(8.0, I_S, 1.0, 24.0, c, r_H=[0.0, y, 0.0],  # noqa: E731
                               dcm_HB=np.array([[0, -np.sign(y), 0], s2,
                                                np.cross([0, -np.sign(y), 0], s2)]))
    return [mk(1.0), mk(-1.0)]


def test_one_panel_closed_forms():
    # truth: m_thth = I_22 + m d^2 (hub held) or I_22 + m d^2 - (m d)^2 / M (momentum
    # conserved); Delta = b / sqrt(m_thth), b = m_thth s_2 + m d r_H' x s_3 about the c.o.m.
    p = _pair()[0]
    M = 200.0 + 8.0
    for elim, mth in ((False, 2.67 + 8.0), (True, 2.67 + 8.0 - 64.0 / M)):
        plant, V, com = from_hinged_panels(JH, 200.0, [p], eliminate_translation=elim)
        assert plant.frequencies[0] == pytest.approx(math.sqrt(24.0 / mth), rel=1e-13)
        s1, s2, s3 = p.axes
        b = (2.67 + 8.0) * s2 + 8.0 * np.cross(p.r_H - com, s3)
        np.testing.assert_allclose(np.abs(plant.participation[0]), np.abs(b) / math.sqrt(mth),
                                   rtol=1e-12)
        assert plant.damping[0] == pytest.approx(0.48 / (2.0 * math.sqrt(24.0 * mth)),
                                                 rel=1e-12)
        np.testing.assert_allclose(com, 8.0 * (p.r_H - s1) / M, rtol=1e-14)


def test_point_symmetric_pair_modes():
    # truth: the symmetric mode carries no linear momentum (s_3 opposite) and keeps the
    # cantilever frequency with 2 b / sqrt(2 m_thth) coupling; the antisymmetric one has no
    # rotational coupling and, with the translation eliminated, the reduced-mass frequency
    pans = _pair()
    m_th = 2.67 + 8.0
    M = 216.0
    plant, V, com = from_hinged_panels(JH, 200.0, pans)
    np.testing.assert_allclose(com, 0.0, atol=1e-15)
    w = np.sort(plant.frequencies)
    np.testing.assert_allclose(w, np.sort([math.sqrt(24.0 / m_th),
                                           math.sqrt(24.0 / (m_th - 2 * 64.0 / M))]),
                               rtol=1e-12)
    norms = np.linalg.norm(plant.participation, axis=1)
    sym = int(np.argmax(norms))
    assert plant.frequencies[sym] == pytest.approx(math.sqrt(24.0 / m_th), rel=1e-12)
    assert norms[1 - sym] < 1e-12 * norms[sym]
    s1, s2, s3 = pans[0].axes
    b = m_th * s2 + 8.0 * np.cross(pans[0].r_H, s3)
    np.testing.assert_allclose(np.abs(plant.participation[sym]),
                               np.abs(2 * b) / math.sqrt(2 * m_th), rtol=1e-12)
    assert np.count_nonzero(np.abs(plant.participation[sym]) > 1e-9) == 2   # two body axes
    # J: the hub plus each panel about the common centre of mass (parallel axes)
    r = pans[0].r_H - s1
    Jp = pans[0].dcm_HB.T @ I_S @ pans[0].dcm_HB + 8.0 * (r @ r * np.eye(3) - np.outer(r, r))
    np.testing.assert_allclose(plant.J, JH + 2 * Jp, rtol=1e-14)


def test_panel_errors():
    with pytest.raises(ModelError, match="dcm_HB"):
        HingedPanel(1.0, I_S, 1.0, 1.0, dcm_HB=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ModelError, match="mass = -1.0"):
        HingedPanel(-1.0, I_S, 1.0, 1.0)
    with pytest.raises(ModelError, match="inertia"):
        HingedPanel(1.0, -I_S, 1.0, 1.0)
    a, b = _pair()
    b2 = HingedPanel(b.mass, b.inertia, b.d, b.k, 3.0 * b.c, r_H=b.r_H, dcm_HB=b.dcm_HB)
    with pytest.raises(ModelError, match="not modal"):
        from_hinged_panels(JH, 200.0, [a, b2])
