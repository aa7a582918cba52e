"""Eigen-axis rest-to-rest slews: the paper's shaped command and reference model along ``e``.

The angle ``Phi`` about the fixed unit axis ``e`` (body frame at the start) is commanded as a
(shaped) step ``r_s(t)`` on the sample grid, exactly as the single-axis engine does. The PID
tracks the command attitude ``q_0 (x) exp(r_s e / 2)`` with zero reference rate (the paper's
Figs. 3 and 5); the VSOFC follows the reference model's ``theta_m`` along ``e`` (the single-axis
:class:`flexslew.ReferenceModel` on ``plant.along(e)``, rigid or flexible), with rate
``theta_m' e`` and feed-forward torque ``T_m e``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import _short, as_float, as_vector
from ..errors import SimulationError
from ..reference import ReferenceModel
from .quaternion import from_axis_angle, qmul

__all__ = ["EigenAxisSlew", "shaped_step"]


def shaped_step(shaper, target: float, steps: int, dt: float) -> np.ndarray:
    """The (shaped) step held over each sample, realised on the grid (``shaper.on_grid``)."""
    if shaper is None:
        return np.full(steps + 1, float(target))
    grid = shaper.on_grid(dt)
    idx = np.unique(np.clip(np.asarray(grid.sample_indices(dt)), 0, steps + 1))
    idx = idx[idx <= steps]
    levels = np.asarray(grid.step(idx * dt, target), dtype=float)
    r = np.zeros(steps + 1)
    bounds = np.append(idx, steps + 1)
    for lvl, a, b in zip(np.atleast_1d(levels), bounds[:-1], bounds[1:]):
        r[a:b] = lvl
    return r


@dataclass(frozen=True, eq=False)
class EigenAxisSlew:
    """A rest-to-rest rotation by ``angle`` (rad) about the unit ``axis`` from ``initial``.

    Parameters
    ----------
    axis : array_like (3,)
        Eigen-axis in body components at the start (normalised).
    angle : float
        Slew angle, rad (non-zero).
    initial : array_like (4,), default identity
        Initial attitude quaternion (scalar first, normalised).
    shaper : flexslew.shaping.Shaper or None
        Shapes the step (realised on the sample grid).
    reference : flexslew.ReferenceModel, optional
        Reference-model options (bandwidth, damping, n_modes, rigid); its ``target`` is
        replaced by ``angle``. Default: the paper's (flexible, modes 1-2).
    """

    axis: np.ndarray
    angle: float
    initial: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    shaper: object = None
    reference: ReferenceModel = field(default_factory=ReferenceModel)

    def __post_init__(self):
        e = as_vector("axis", self.axis, error=SimulationError, length=3)
        if not np.linalg.norm(e) > 0:
            raise SimulationError(f"axis = {e.tolist()}: must be a non-zero 3-vector")
        object.__setattr__(self, "axis", e / np.linalg.norm(e))
        a = as_float("angle", self.angle, error=SimulationError, hint="the slew angle in rad")
        if a == 0.0:
            raise SimulationError("angle = 0: a slew needs a non-zero angle (rad)")
        if abs(a) > math.pi:
            raise SimulationError(f"angle = {a}: must be within [-pi, pi] rad (the attitude "
                                  f"error takes the shortest way); slew by "
                                  f"{math.remainder(a, 2 * math.pi):.6g} rad instead, or in "
                                  f"two steps")
        object.__setattr__(self, "angle", a)
        q0 = as_vector("initial", self.initial, error=SimulationError, length=4,
                       hint="a quaternion, scalar first")
        nq = np.linalg.norm(q0)
        if not abs(nq - 1.0) < 1e-6:
            raise SimulationError(f"initial = {q0.tolist()}: must be a unit quaternion (|q| = "
                                  f"{nq:.6g}); normalise it")
        object.__setattr__(self, "initial", q0 / nq)
        if not isinstance(self.reference, ReferenceModel):
            raise SimulationError(f"reference = {_short(self.reference)}: must be a "
                                  f"flexslew.ReferenceModel")

    @classmethod
    def degrees(cls, axis, angle_deg: float, **kw) -> "EigenAxisSlew":
        return cls(axis, math.radians(as_float("angle_deg", angle_deg, error=SimulationError)),
                   **kw)

    @property
    def final(self) -> np.ndarray:
        """The target attitude ``q_0 (x) exp(Phi e / 2)``."""
        return qmul(self.initial, from_axis_angle(self.axis, self.angle))

    def trajectories(self, plant, code: int, steps: int, dt: float, wheels=None) -> dict:
        """Per-sample reference for a controller ``code`` (0 PID, 1 VSOFC); the reference
        model runs on ``plant.along(axis, wheels=wheels)``."""
        rs = shaped_step(self.shaper, self.angle, steps, dt)
        if code == 0:
            th = rs
            rate = np.zeros(steps + 1)
            Tm = np.zeros(steps + 1)
        else:
            ref = dataclasses.replace(self.reference, target=self.angle)
            tr = ref.trajectory(plant.along(self.axis, wheels=wheels), rs, dt)
            th, rate, Tm = tr["theta_m"], tr["theta_m_rate"], tr["T_m"]
        e = self.axis
        qref = qmul(self.initial, from_axis_angle(e, th))
        return {"r_s": rs, "theta_ref": th, "q_ref": np.ascontiguousarray(qref),
                "omega_ref": np.ascontiguousarray(rate[:, None] * e),
                "torque_ref": np.ascontiguousarray(Tm[:, None] * e)}
