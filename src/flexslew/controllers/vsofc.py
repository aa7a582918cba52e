"""Variable-structure output-feedback controller (VSOFC), paper Secs. 3.2-3.3, SPEC Sec. 4."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ControllerError
from .base import MAX_AMPLIFICATION, Controller, Signals, choice, flag, hold, param, register


#: the kernel's switching codes (_kernels.SW_SIGN, SW_TANH, SW_SAT)
_SWITCH = {"sign": 0.0, "tanh": 1.0, "sat": 2.0}


@register
@dataclass(frozen=True)
class VSOFC(Controller):
    """Sliding-mode output feedback on the hub angle and rate only.

    Output error ``e = theta - theta_m``, ``e' = theta' - theta_m'``; switching function
    ``S = e' + lam e`` (Eq. 23); bounding filter ``w' = -lam0 w + a |S| + d_star`` (Lemma 1,
    Eq. 28); switching gain ``k = (H w + Pi |S| + delta_bar + eta) / (1 - delta_B)``
    (Eqs. 30, 39). Without compensator (Eq. 30): ``u_c = T_m - k sw(S) / b_hat``. With the
    saturation compensator (Eqs. 41-42): ``u_c = T_m - (k sw(S - gamma) + sigma gamma) / b_hat``,
    ``T = sat(u_c)``, ``gamma' = -sigma gamma + b_hat (T - u_c)``, ``gamma(0) = 0``, so that
    ``d/dt (S - gamma) = f - k sw(S - gamma)`` whatever the saturation does. ``sw`` is
    ``sign``, ``tanh(beta .)`` (Eqs. 45-46) or the boundary-layer saturation ``sat(. / phi)``
    (``sat(v) = max(-1, min(1, v))``: linear inside ``|z| <= phi``, sign outside). ``T_m`` is
    the reference model's torque, fed forward when ``feedforward`` (the ``u_m`` term of Eq. 41b
    and the ``u_r`` of Eq. 10).

    Parameters
    ----------
    lam : float, default 0.6
        Sliding slope lambda > 0 (the reduced-order sliding pole, Eqs. 25-26), 1/s.
    lam0 : float, default 1.0
        Bounding-filter pole lambda_0 > 0 (Eq. 28), 1/s.
    a : float, default 0.0
        Bounding-filter gain on ``|S|`` (Eq. 28), >= 0.
    d_star : float, default 0.0
        Bounding-filter constant input d* (Eq. 28), >= 0.
    H : float, default 0.0
        Gain on the bound ``w`` (Eq. 30), >= 0.
    Pi : float, default 0.0
        Gain on ``|S|`` (Eq. 30), >= 0, 1/s.
    delta_bar : float, default 0.0046
        Bound on the lumped perturbation ``R`` (Eq. 30), rad/s^2: ``b_hat * d_max`` with the
        paper's "maximum absolute" disturbance d_max = 0.1 N m (Eq. 48) through the nominal
        input gain; see docs/reproduction.md for the 3-sigma alternative and what it does.
    eta : float, default 0.004
        Reaching margin eta > 0 (Eq. 30), rad/s^2.
    delta_B : float, default 0.6
        Known bound on the input-gain uncertainty, 0 <= delta_B < 1 (Eq. 39).
    switching : {"sign", "tanh", "sat"}, default "sign"
        The switching function of Eq. 30/41b, its smooth version (Eq. 46), or the boundary
        layer ``sat(. / phi)``.
    beta : float, default 20.0
        Slope of ``tanh(beta .)`` (Eq. 45), s/rad; used when ``switching == "tanh"``.
    compensator : bool, default False
        Add the saturation compensator state gamma (Eqs. 41-42).
    sigma : float, default 0.5
        Compensator pole sigma > 0 (Eq. 41c), 1/s.
    w0 : float, default 0.0
        Initial bound ``w(0) >= 0``.
    feedforward : bool, default True
        Feed the reference torque forward (Eq. 10's ``u_r``, Eq. 41b's ``u_m``).
    phi : float, default 0.05
        Boundary-layer width phi > 0 of ``sat(. / phi)``, rad/s (the units of ``S``); used when
        ``switching == "sat"``. The default has the small-signal slope of ``tanh(20 .)``.

    Defaults are the gains of ``docs/reproduction.md``, shared by every VSOFC case.

    Protocol (controllers/base.py): kind ``"vsofc"``; two states ``[w, gamma]``, initially
    ``[w0, 0]``; recorded channels ``S``, ``gamma`` and ``w``.
    """

    lam: float = 0.6
    lam0: float = 1.0
    a: float = 0.0
    d_star: float = 0.0
    H: float = 0.0
    Pi: float = 0.0
    delta_bar: float = 0.0046
    eta: float = 0.004
    delta_B: float = 0.6
    switching: str = "sign"
    beta: float = 20.0
    compensator: bool = False
    sigma: float = 0.5
    w0: float = 0.0
    feedforward: bool = True
    phi: float = 0.05

    kind = "vsofc"
    code = 1  # engine controller code
    n_states = 2
    channels = ("S", "gamma", "w")

    def __post_init__(self):
        pos = {"lam": "the sliding slope lambda must be > 0 (Eq. 25: a stable sliding pole)",
               "lam0": "the bounding-filter pole lambda_0 must be > 0 (Lemma 1)",
               "sigma": "the compensator pole sigma must be > 0 (Eq. 41c)",
               "eta": "the reaching margin eta must be > 0 (Eq. 30)",
               "beta": "the tanh slope beta must be > 0 (Eq. 45)",
               "phi": "the boundary-layer width phi must be > 0"}
        for name, hint in pos.items():
            object.__setattr__(self, name, param(name, getattr(self, name), positive=True,
                                                 hint=hint))
        for name in ("a", "d_star", "H", "Pi", "delta_bar", "w0"):
            object.__setattr__(self, name, param(name, getattr(self, name), nonnegative=True,
                                                 hint="Theorem 1 needs non-negative bounds"))
        dB = param("delta_B", self.delta_B, nonnegative=True)
        if not dB < 1.0:
            raise ControllerError(f"delta_B = {dB}: must satisfy 0 <= delta_B < 1 (Eq. 39 "
                                  f"divides by 1 - delta_B); the paper's 'delta_B = 1' is read "
                                  f"as a bound below 1, see docs/reproduction.md")
        if 1.0 - dB < 1.0 / MAX_AMPLIFICATION:
            raise ControllerError(f"delta_B = {dB!r}: must be <= 1 - {1 / MAX_AMPLIFICATION:g} "
                                  f"(Eq. 39 amplifies the switching gain by 1 / (1 - delta_B) "
                                  f"= {1 / (1 - dB):.3g}, beyond {MAX_AMPLIFICATION:g} the "
                                  f"rounding of delta_B itself decides the gain); use a "
                                  f"smaller delta_B")
        object.__setattr__(self, "delta_B", dB)
        object.__setattr__(self, "switching", choice("switching", self.switching,
                                                     ("sign", "tanh", "sat")))
        for name in ("compensator", "feedforward"):
            object.__setattr__(self, name, flag(name, getattr(self, name)))

    @property
    def name(self) -> str:
        s = "VSOFC"
        if self.compensator:
            s += " + SC"
        if self.switching != "sign":
            s += f" ({self.switching})"
        return s

    def gain(self, w: float = 0.0, S: float = 0.0) -> float:
        """Switching gain ``k(t)`` of Eqs. 30 and 39."""
        return (self.H * w + self.Pi * abs(S) + self.delta_bar + self.eta) / (1.0 - self.delta_B)

    def initial_state(self) -> np.ndarray:
        return np.array([self.w0, 0.0])

    def _s(self, signals: Signals):
        e = signals.y[0] - signals.theta_m
        return (signals.y[1] - signals.theta_m_rate) + self.lam * e

    def output(self, x, signals: Signals, b_hat: float, dt: float):
        """``u_c`` of Eq. 30 (Eq. 41b with the compensator); records ``(S, gamma, w)``."""
        w, gam = x[0], x[1]
        S = self._s(signals)
        kg = (self.H * w + self.Pi * abs(S) + (self.delta_bar + self.eta)) * (
            1.0 / (1.0 - self.delta_B))
        z = S - gam if self.compensator else S
        if self.switching == "tanh":
            from .._kernels import _tanh      # the compiled law's own tanh, its Python source
            sw = _tanh.py_func(self.beta * z)
        elif self.switching == "sat":
            v = (1.0 / self.phi) * z
            sw = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
        else:
            sw = 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)
        ff = 1.0 if self.feedforward else 0.0
        uc = ff * signals.T_m - (1.0 / b_hat) * (
            kg * sw + (self.sigma * gam if self.compensator else 0.0))
        return uc, (S, gam, w)

    def update(self, x, signals: Signals, b_hat: float, u_c: float, T: float, dt: float):
        """``w`` (Eq. 28) and ``gamma`` (Eq. 41c) one sample on, their inputs held."""
        ew, cw = hold(self.lam0, dt)
        w = ew * x[0] + cw * (self.a * abs(self._s(signals)) + self.d_star)
        gam = x[1]
        if self.compensator:
            es, cs = hold(self.sigma, dt)
            gam = es * gam + cs * b_hat * (T - u_c)
        return np.array([w, gam])

    def as_array(self, b_hat: float, dt: float | None = None) -> np.ndarray:
        """Parameters in the order the engine reads them."""
        return np.array([self.lam, self.lam0, self.a, self.d_star, self.H, self.Pi,
                         self.delta_bar + self.eta, 1.0 / (1.0 - self.delta_B),
                         _SWITCH[self.switching],
                         1.0 / self.phi if self.switching == "sat" else self.beta,
                         1.0 if self.compensator else 0.0, self.sigma, self.w0,
                         1.0 if self.feedforward else 0.0, 1.0 / b_hat, b_hat])
