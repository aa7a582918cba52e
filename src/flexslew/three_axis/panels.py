"""Hinged rigid panels (a torsional spring and damper at a hinge) as modal data.

A panel ``i`` of mass ``m``, inertia ``I_S`` about its centre of mass (in its frame S), hinged at
``r_H`` (body frame) with hinge frame ``H`` (``dcm_HB``, rows the hinge axes in B) rotates by
``theta`` about ``h_2``; its centre of mass lies at ``r_H - d s_1`` and moves along ``s_3``
(``s_3 = s_1 x s_2``) when the hinge turns (the convention of Basilisk's
``hingedRigidBodyStateEffector``, so the same panel can be flown in both). Linearised about
``theta = 0``, with ``B`` at the undeformed centre of mass of the whole spacecraft:

    (I_22 + m d^2) theta'' + b^T omega' + m d s_3 . r_B'' + c theta' + k theta = 0,
    b = (I_22 + m d^2) s_2 + m d r_H x s_3.

The hub translation is eliminated through conservation of linear momentum (no external force,
zero initial momentum): ``M r_B' = -sum_i m_i d_i theta_i' s_3,i``, which leaves the rotational
model with the panel mass matrix

    M_thth[i, j] = (I_22,i + m_i d_i^2) delta_ij - m_i d_i m_j d_j (s_3,i . s_3,j) / M

(``M`` the total mass): the panel masses become reduced masses and the panels couple through the
hub. The couplings ``b`` keep their form (the cross terms with the centre-of-mass shift are of
second order in the elastic coordinates and are dropped with them). Mass-normalised modes
``theta = V eta`` of ``K v = omega^2 M_thth v`` give ``Delta = V^T B`` (rows ``b_i``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import _short, as_float, as_vector
from ..errors import ModelError
from .plant import FlexibleSpacecraft3

__all__ = ["HingedPanel", "from_hinged_panels"]


@dataclass(frozen=True, eq=False)
class HingedPanel:
    """One hinged rigid panel (SI units; frames as in the module docstring)."""

    mass: float
    inertia: np.ndarray          # I_S about the panel's centre of mass, in S (3 x 3)
    d: float                     # hinge to centre of mass, m
    k: float                     # torsional stiffness, N m / rad
    c: float = 0.0               # torsional damping, N m s / rad
    r_H: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dcm_HB: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self):
        for n, pos in (("mass", True), ("d", True), ("k", True), ("c", False)):
            object.__setattr__(self, n, as_float(n, getattr(self, n), error=ModelError,
                                                 positive=pos, nonnegative=not pos))
        I = np.asarray(self.inertia, dtype=float)
        if I.shape != (3, 3) or not np.allclose(I, I.T) or np.linalg.eigvalsh(I)[0] < 0:
            raise ModelError(f"inertia = {_short(self.inertia)}: must be a symmetric positive "
                             f"semi-definite 3 x 3 matrix (kg m^2, about the panel's centre "
                             f"of mass, in the panel frame)")
        object.__setattr__(self, "inertia", I)
        object.__setattr__(self, "r_H", as_vector("r_H", self.r_H, error=ModelError, length=3))
        C = np.asarray(self.dcm_HB, dtype=float)
        if C.shape != (3, 3) or not np.allclose(C @ C.T, np.eye(3), atol=1e-10) \
                or np.linalg.det(C) < 0:
            raise ModelError("dcm_HB: must be a proper rotation matrix (3 x 3, orthonormal, "
                             "det +1), rows the hinge axes h_1, h_2, h_3 in the body frame")
        object.__setattr__(self, "dcm_HB", C)

    @property
    def axes(self):
        """``(s_1, s_2, s_3)`` in B at ``theta = 0``."""
        return self.dcm_HB[0], self.dcm_HB[1], self.dcm_HB[2]


def from_hinged_panels(J_hub, hub_mass, panels, *, eliminate_translation: bool = True,
                       name: str = "hub + hinged panels"):
    """The three-axis plant of a rigid hub (centre of mass at the body origin) with panels.

    Parameters
    ----------
    J_hub : array_like (3, 3)
        Hub inertia about its own centre of mass, kg m^2 (wheels included).
    hub_mass : float
        Hub mass, kg (enters only through the centre of mass and the translation elimination).
    panels : sequence of HingedPanel
    eliminate_translation : bool, default True
        Eliminate the hub translation by conservation of linear momentum (module docstring);
        False gives the model with the hub's centre of mass held (cantilever panels, exact only
        for modes that carry no linear momentum).

    Returns
    -------
    (FlexibleSpacecraft3, V, offset)
        The plant (``J`` about the spacecraft's centre of mass), the modal matrix ``V``
        (``theta = V eta``) and the centre-of-mass offset from the hub's, m.
    """
    panels = list(panels)
    if not panels or not all(isinstance(p, HingedPanel) for p in panels):
        raise ModelError("panels: must be a non-empty sequence of HingedPanel")
    Jh = np.asarray(J_hub, dtype=float)
    mh = as_float("hub_mass", hub_mass, error=ModelError, positive=True, hint="kg")
    M = mh + sum(p.mass for p in panels)
    rS = [p.r_H - p.d * p.axes[0] for p in panels]
    c = sum(p.mass * r for p, r in zip(panels, rS)) / M
    J = Jh + mh * (c @ c * np.eye(3) - np.outer(c, c))
    n = len(panels)
    Mth = np.zeros((n, n))
    Bm = np.zeros((n, 3))
    K = np.diag([p.k for p in panels])
    C = np.diag([p.c for p in panels])
    for i, (p, r) in enumerate(zip(panels, rS)):
        s1, s2, s3 = p.axes
        r = r - c
        J = J + p.dcm_HB.T @ p.inertia @ p.dcm_HB + p.mass * (r @ r * np.eye(3) - np.outer(r, r))
        m_ii = p.inertia[1, 1] + p.mass * p.d ** 2
        Mth[i, i] = m_ii
        Bm[i] = m_ii * s2 + p.mass * p.d * np.cross(p.r_H - c, s3)
    if eliminate_translation:
        L = np.array([p.mass * p.d * p.axes[2] for p in panels])      # rows m_i d_i s_3,i
        Mth = Mth - L @ L.T / M
    from scipy.linalg import eigh
    w2, V = eigh(K, Mth)                                # V^T Mth V = I, V^T K V = diag(w2)
    Cm = V.T @ C @ V
    off = np.abs(Cm - np.diag(np.diag(Cm))).max(initial=0.0)
    if off > 1e-9 * max(np.abs(Cm).max(initial=0.0), 1e-300):
        raise ModelError("panels: the hinge damping is not modal (c_i / k_i differ between "
                         "coupled panels); give every panel the same c / k ratio")
    w = np.sqrt(w2)
    zeta = np.diag(Cm) / (2.0 * w)
    plant = FlexibleSpacecraft3(J, V.T @ Bm, w, zeta, name=name)
    return plant, V, c
