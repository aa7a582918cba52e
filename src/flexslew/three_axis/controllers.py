"""The paper's controllers in three axes, per axis on ``(q_e,v, omega_e)`` (compiled in
``_kernels3.closed_loop3``; these objects only carry and check the parameters).

Error vector ``phi``: the rotation vector of ``q_e = q_ref^-1 (x) q`` (default,
``error="rotation_vector"``: ``phi = 2 atan2(|q_e,v|, q_e0) q_e,v / |q_e,v|``, which is the
single-axis angle error exactly for a rotation about one axis), or ``2 q_e,v``
(``error="quaternion"``, the usual small-angle form). Rate error
``omega_e = omega - R(q_e)^T omega_ref``.

- :class:`PID3`: ``u_c = -kp phi + I - kd omega_e``, ``I' = -ki phi + (T - u_c) / T_t``: the
  single-axis :class:`flexslew.PIDAntiWindup` on each axis (``T`` the body torque delivered).
- :class:`VSOFC3`: ``S = omega_e + lam phi``; ``u_c = T_m - J_eff (k sw(S - gamma) +
  sigma gamma)`` with ``J_eff = J_w - Delta^T Delta`` (the single-axis ``1/b_hat``),
  ``gamma' = -sigma gamma + J_eff^-1 (T - u_c)``, bounding filter ``w'`` per axis. ``sw`` per
  axis (``switching="axis"``) or on the direction ``S/|S|`` (``"unit"``, gain on ``|S|``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import _short
from ..controllers import PIDAntiWindup, VSOFC
from ..errors import ControllerError

__all__ = ["PID3", "VSOFC3", "ERROR_MODES"]

ERROR_MODES = ("rotation_vector", "quaternion")


def _check_error(error):
    if error not in ERROR_MODES:
        raise ControllerError(f"error = {_short(error)}: must be one of {ERROR_MODES}")


@dataclass(frozen=True)
class PID3:
    """PID with back-calculation anti-windup per axis (gains of a :class:`PIDAntiWindup`)."""

    pid: PIDAntiWindup = field(default_factory=PIDAntiWindup)
    error: str = "rotation_vector"

    code = 0

    def __post_init__(self):
        if not isinstance(self.pid, PIDAntiWindup):
            raise ControllerError(f"pid = {_short(self.pid)}: must be a flexslew.PIDAntiWindup")
        _check_error(self.error)

    @property
    def name(self) -> str:
        return f"{self.pid.name} (3-axis)"

    def as_array(self) -> np.ndarray:
        p = self.pid
        return np.array([p.kp, p.ki, p.kd, 1.0 / p.tracking_time if p.anti_windup else 0.0]
                        + [0.0] * 12)


@dataclass(frozen=True)
class VSOFC3:
    """The VSOFC (+ saturation compensator) per axis (parameters of a :class:`VSOFC`)."""

    vsofc: VSOFC = field(default_factory=VSOFC)
    error: str = "rotation_vector"
    switching: str = "axis"

    code = 1

    def __post_init__(self):
        if not isinstance(self.vsofc, VSOFC):
            raise ControllerError(f"vsofc = {_short(self.vsofc)}: must be a flexslew.VSOFC")
        _check_error(self.error)
        if self.switching not in ("axis", "unit"):
            raise ControllerError(f"switching = {_short(self.switching)}: must be 'axis' "
                                  f"(per-axis sw(S_i)) or 'unit' (on S/|S|)")

    @property
    def name(self) -> str:
        return f"{self.vsofc.name} (3-axis, {self.switching})"

    def as_array(self) -> np.ndarray:
        v = self.vsofc
        return np.array([v.lam, v.lam0, v.a, v.d_star, v.H, v.Pi, v.delta_bar + v.eta,
                         1.0 / (1.0 - v.delta_B), 1.0 if v.switching == "tanh" else 0.0, v.beta,
                         1.0 if v.compensator else 0.0, v.sigma, v.w0,
                         1.0 if v.feedforward else 0.0, 0.0, 0.0])
