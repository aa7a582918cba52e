"""The reference model (paper Sec. 3.2, Eqs. 10-16; SPEC Sec. 3).

The nominal system truncated to its design modes, under the linear law
``T_m = kp (r_s - theta_m) - kd theta_m'``, driven by the shaped (or unshaped) step ``r_s`` to the
target angle. The feedback loop makes the plant follow ``theta_m``. A rigid-body reference
(``J theta_m'' = T_m``) is an option.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import as_bool, as_float, as_int, as_vector
from .command import MIN_TARGET
from .errors import SimulationError
from .model import FlexibleSpacecraft


#: Largest per-sample drift from rest on the target (relative to the slew) that the sampled
#: reference may show; see :meth:`ReferenceModel.trajectory`.
REST_TOL = 1e-6


@dataclass(frozen=True)
class ReferenceModel:
    """Parameters of the reference model.

    Parameters
    ----------
    target : float, default radians(60)
        Slew angle, rad (the paper's 60 deg manoeuvre).
    bandwidth : float, default 0.15
        Natural frequency ``omega_r`` of the reference's rigid-body law, rad/s:
        ``kp = J omega_r^2``.
    damping : float, default 0.9
        Damping ratio ``zeta_r`` of the law: ``kd = 2 zeta_r omega_r J``.
    n_modes : int, default 2
        Design modes kept in the reference (the paper's modes 1-2); a plant with fewer modes
        keeps all of its own (``design_model``).
    rigid : bool, default False
        Use the rigid-body reference ``J theta_m'' = T_m`` instead of the flexible one.
    kp, kd : float or None
        Explicit gains (N m/rad, N m s/rad), overriding ``bandwidth``/``damping``.

    Defaults are documented in docs/reproduction.md.
    """

    target: float = math.radians(60.0)
    bandwidth: float = 0.15
    damping: float = 0.9
    n_modes: int = 2
    rigid: bool = False
    kp: float | None = None
    kd: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "target", as_float("target", self.target,
                                                    error=SimulationError,
                                                    hint="the slew angle in rad"))
        if self.target == 0.0:
            raise SimulationError("target = 0: a slew needs a non-zero angle (the settling band "
                                  "is 2 % of it); give a non-zero slew angle")
        if abs(self.target) < MIN_TARGET:
            raise SimulationError(f"target = {self.target!r} rad: below {MIN_TARGET:g} rad "
                                  f"({math.degrees(MIN_TARGET):.3g} deg), too small a slew for "
                                  f"its step metrics (the overshoot and the 2 % settling band "
                                  f"are relative to it); give a larger slew angle")
        object.__setattr__(self, "bandwidth", as_float("bandwidth", self.bandwidth,
                                                       error=SimulationError, positive=True,
                                                       hint="rad/s"))
        object.__setattr__(self, "damping", as_float("damping", self.damping,
                                                     error=SimulationError, positive=True,
                                                     hint="the damping ratio of the law"))
        object.__setattr__(self, "n_modes", as_int("reference n_modes", self.n_modes,
                                                   error=SimulationError, lo=0,
                                                   hint="the design modes kept, e.g. 2"))
        object.__setattr__(self, "rigid", as_bool("rigid", self.rigid, error=SimulationError,
                                                  hint="True for the rigid-body reference"))
        for n in ("kp", "kd"):
            v = getattr(self, n)
            if v is not None:
                object.__setattr__(self, n, as_float(n, v, error=SimulationError, positive=True))

    @classmethod
    def degrees(cls, target_deg: float, **kw) -> "ReferenceModel":
        """The reference for a slew of ``target_deg`` degrees."""
        return cls(target=math.radians(as_float("target_deg", target_deg,
                                                error=SimulationError)), **kw)

    def design_model(self, nominal: FlexibleSpacecraft) -> FlexibleSpacecraft | None:
        """The model the reference integrates (``None`` for the rigid reference)."""
        if self.rigid:
            return None
        return nominal.truncated(min(self.n_modes, nominal.n_modes))

    def gains(self, nominal: FlexibleSpacecraft) -> tuple[float, float]:
        """``(kp, kd)`` of the reference law for this nominal plant."""
        J = nominal.J
        kp = self.kp if self.kp is not None else J * (self.bandwidth * self.bandwidth)
        kd = self.kd if self.kd is not None else 2.0 * self.damping * self.bandwidth * J
        # what the values become after arithmetic: J omega_r^2 can overflow or underflow to 0
        for gain, v, src in (("kp", kp, "kp = J bandwidth^2"),
                             ("kd", kd, "kd = 2 damping bandwidth J")):
            if not (math.isfinite(v) and v > 0):
                raise SimulationError(
                    f"reference {src} = {v} for J = {J:.6g} kg m^2: the gain leaves the "
                    f"floating-point range (bandwidth = {self.bandwidth}, damping = "
                    f"{self.damping}); give the bandwidth in rad/s of a realistic size, or "
                    f"explicit kp, kd")
        return kp, kd

    def trajectory(self, nominal: FlexibleSpacecraft, r_s: np.ndarray, dt: float) -> dict:
        """Sampled reference response to the held command ``r_s`` (length steps + 1).

        Returns a dict of arrays ``theta_m``, ``theta_m_rate``, ``T_m`` (all length steps + 1).
        The command is held over each sample, so the ZOH discretisation is exact.
        """
        from scipy.linalg import expm

        if not isinstance(nominal, FlexibleSpacecraft):
            raise SimulationError(f"nominal = {nominal!r}: must be a FlexibleSpacecraft")
        dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
        r_s = as_vector("r_s", r_s, error=SimulationError, hint="the held command, rad")
        kp, kd = self.gains(nominal)
        model = self.design_model(nominal)
        if model is None:
            A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0 / nominal.J]])
            i_th, i_rt = 0, 1
        else:
            A, B, _, _ = model.state_space()
            i_th, i_rt = 0, model.n_modes + 1
        n = A.shape[0]
        Kfb = np.zeros(n)
        Kfb[i_th], Kfb[i_rt] = kp, kd
        Acl = A - B @ Kfb[None, :]
        Bcl = B[:, 0] * kp
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = Acl * dt
        aug[:n, n] = Bcl * dt
        with np.errstate(all="ignore"):
            ok = np.all(np.isfinite(aug))
            E = expm(aug) if ok else aug
        Phi, Gam = E[:n, :n], E[:n, n]
        if not (ok and np.all(np.isfinite(Phi)) and np.all(np.isfinite(Gam))):
            raise SimulationError(
                f"dt = {dt} s: the reference model's sampled form (the ZOH of its closed loop) "
                f"is not finite for kp = {kp:.6g}, kd = {kd:.6g} (bandwidth = {self.bandwidth}, "
                f"damping = {self.damping}); reduce dt, the bandwidth or the gains")
        # An independent check of the sampled law: at rest on the target (theta = r, all else
        # 0) the continuous reference stays there, so Phi x* + Gam r = x* exactly. A stiff law
        # (omega_r dt >> 1) breaks this in the matrix exponential long before it overflows.
        rest = Phi[:, i_th] + Gam
        rest[i_th] -= 1.0
        drift = float(np.max(np.abs(rest)))
        if not drift <= REST_TOL:
            raise SimulationError(
                f"reference model: the sampled law does not hold the target at rest (error "
                f"{drift:.3g} of the slew per sample, tolerance {REST_TOL:g}) for kp = {kp:.6g}, "
                f"kd = {kd:.6g} at dt = {dt} s (bandwidth = {self.bandwidth}, damping = "
                f"{self.damping}): the law is too stiff for the sample period; reduce the "
                f"bandwidth or the gains, or dt")
        from ._kernels import lti_states
        x = lti_states(np.ascontiguousarray(Phi), np.ascontiguousarray(Gam),
                       np.ascontiguousarray(r_s, dtype=float))
        th, rt = x[:, i_th].copy(), x[:, i_rt].copy()
        with np.errstate(all="ignore"):
            Tm = kp * (r_s - th) - kd * rt
        if not (np.all(np.isfinite(th)) and np.all(np.isfinite(rt)) and np.all(np.isfinite(Tm))):
            raise SimulationError(
                f"reference model: the trajectory is not finite (kp = {kp:.6g}, kd = {kd:.6g}, "
                f"bandwidth = {self.bandwidth}, damping = {self.damping}, target = "
                f"{self.target}); reduce the bandwidth or the gains")
        return {"theta_m": th, "theta_m_rate": rt, "T_m": Tm}
