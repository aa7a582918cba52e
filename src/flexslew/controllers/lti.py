"""Any linear controller from python-control, run inside the compiled loop (issue 10).

``LTIController(system)`` takes a ``control.StateSpace`` or ``control.TransferFunction`` on the
hub-angle and -rate error and runs it as a discrete state space in the kernel (controller code
``LTI``). Shipped designs: :func:`pd_notch`, :func:`lead_lag`, :func:`lqr_rigid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import _short
from ..errors import ControllerError
from .base import MAX_PARAM, Controller, Signals, choice, flag, register

__all__ = ["LTIController", "pd_notch", "lead_lag", "lqr_rigid"]

#: Most controller states the kernel runs (a larger design is a model-reduction question).
MAX_STATES = 64

#: Relative agreement a discrete system's ``dt`` must have with the run's.
DT_RTOL = 1e-9


def _control():
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise ControllerError("LTIController needs python-control: pip install control "
                              "(or pip install flexslew[test])") from None
    return control


@register
@dataclass(frozen=True, eq=False)
class LTIController(Controller):
    """A linear time-invariant controller on the hub-angle (and rate) error.

    ``e = theta_m - theta`` and ``e' = theta_m' - theta'`` (measured, with the sensor noise),
    against the reference model; the command is ``u_c = y_K + T_m`` with feedforward, where
    ``y_K`` is the system's output. The system is run discretely at the run's ``dt``:
    ``x[k+1] = A_d x[k] + B_d v[k]``, ``y_K[k] = C_d x[k] + D_d v[k]``, ``x[0] = 0``.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        One output (the torque, N m). Continuous (``dt = 0``): discretised at the run's ``dt``
        by ``method``. Discrete: its ``dt`` must equal the run's (``ControllerError``
        otherwise). Inputs: see ``inputs``.
    inputs : {"angle_rate", "angle"}, default "angle_rate"
        ``"angle_rate"``: two inputs ``v = [e, e']`` (a PD acts on both); ``"angle"``: one
        input ``v = e`` (a lead-lag makes its own derivative action).
    method : {"zoh", "tustin"}, default "zoh"
        How a continuous system is discretised (``control.c2d``): zero-order hold on its
        input, or the bilinear (Tustin) map, which keeps a notch's frequency better.
    feedforward : bool, default True
        Add the reference model's torque ``T_m`` to the command.
    anti_windup : bool, default False
        Conditional integration: while the wheel limits the torque (``T != u_c``) the state is
        held whenever its step would move the command further past the limit,
        ``(u_c - T) C_d (x[k+1] - x[k]) > 0``. Chosen over back-calculation because it needs
        no gain per state (a general state space has no identified integrator to feed
        ``T - u_c`` back into) and leaves a stable filter (a notch) untouched outside
        saturation.
    label : str, default "LTI"
        Name in legends.

    Protocol (controllers/base.py): kind ``"lti"``; the system's states (zero at ``t = 0``); no
    recorded channels.
    """

    system: object
    inputs: str = "angle_rate"
    method: str = "zoh"
    feedforward: bool = True
    anti_windup: bool = False
    label: str = "LTI"

    kind = "lti"
    code = 2
    channels = ()

    def __post_init__(self):
        control = _control()
        object.__setattr__(self, "inputs", choice("inputs", self.inputs, ("angle_rate", "angle")))
        object.__setattr__(self, "method", choice("method", self.method, ("zoh", "tustin")))
        object.__setattr__(self, "feedforward", flag("feedforward", self.feedforward))
        object.__setattr__(self, "anti_windup", flag("anti_windup", self.anti_windup))
        if not isinstance(self.label, str):
            raise ControllerError(f"label = {_short(self.label)}: must be a string")
        sys_ = self.system
        if not isinstance(sys_, (control.StateSpace, control.TransferFunction)):
            raise ControllerError(f"system = {_short(sys_)}: must be a control.StateSpace or "
                                  f"control.TransferFunction (python-control)")
        ni = 2 if self.inputs == "angle_rate" else 1
        if sys_.ninputs != ni or sys_.noutputs != 1:
            want = "[e, e']" if ni == 2 else "e"
            raise ControllerError(
                f"system: has {sys_.ninputs} input(s) and {sys_.noutputs} output(s); "
                f"inputs={self.inputs!r} needs {ni} input(s) ({want}) and 1 output (the "
                f"torque); pass inputs={'angle' if ni == 2 else 'angle_rate'!r} or reshape "
                f"the system")
        ss = control.ss(sys_)
        if ss.nstates > MAX_STATES:
            raise ControllerError(f"system: has {ss.nstates} states, more than {MAX_STATES}; "
                                  f"reduce the model (control.balred)")
        for name in "ABCD":
            M = np.asarray(getattr(ss, name), dtype=float)
            bad = ~np.isfinite(M) | (np.abs(M) > MAX_PARAM)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                raise ControllerError(f"system.{name}[{i}, {j}] = {float(M[i, j])!r}: must be "
                                      f"finite and within +-{MAX_PARAM:g}")
        if ss.dt is True:
            raise ControllerError("system.dt = True (discrete, period unspecified): give the "
                                  "sample period, e.g. control.ss(A, B, C, D, dt) with the "
                                  "run's dt, or a continuous system")
        object.__setattr__(self, "_ss", ss)
        object.__setattr__(self, "_cache", {})

    @property
    def name(self) -> str:
        return self.label

    @property
    def n_states(self) -> int:
        return int(self._ss.nstates)

    def discrete(self, dt: float):
        """``(A_d, B_d, C_d, D_d)`` at the sample period ``dt``."""
        dt = float(dt)
        if dt in self._cache:
            return self._cache[dt]
        ss = self._ss
        if ss.dt == 0 or ss.dt is None:
            if ss.nstates == 0:
                d = ss
            else:
                d = _control().c2d(ss, dt, method=self.method)
        else:
            if abs(float(ss.dt) - dt) > DT_RTOL * dt:
                raise ControllerError(f"system.dt = {ss.dt!r} s: differs from the run's dt = "
                                      f"{dt!r} s; discretise the controller at dt or pass the "
                                      f"continuous system (method='zoh' or 'tustin')")
            d = ss
        mats = tuple(np.array(getattr(d, n), dtype=float) for n in "ABCD")
        if not all(np.all(np.isfinite(M)) for M in mats):
            raise ControllerError(f"system: its discretisation at dt = {dt} s is not finite")
        self._cache[dt] = mats
        return mats

    def parameters(self) -> dict:
        return {n: getattr(self, n) for n in ("system", "inputs", "method", "feedforward",
                                              "anti_windup", "label")}

    def _v(self, signals: Signals):
        e = signals.theta_m - signals.y[0]
        ed = signals.theta_m_rate - signals.y[1]
        return e, ed

    def output(self, x, signals: Signals, b_hat: float, dt: float):
        """``u_c = C_d x + D_d v (+ T_m)``, summed in the kernel's order."""
        A, B, C, D = self.discrete(dt)
        e, ed = self._v(signals)
        u = 0.0
        for j in range(A.shape[0]):
            u += C[0, j] * x[j]
        u += D[0, 0] * e
        if D.shape[1] == 2:
            u += D[0, 1] * ed
        return u + (1.0 if self.feedforward else 0.0) * signals.T_m, ()

    def update(self, x, signals: Signals, b_hat: float, u_c: float, T: float, dt: float):
        """``x <- A_d x + B_d v``, held under conditional integration (see ``anti_windup``)."""
        A, B, C, D = self.discrete(dt)
        e, ed = self._v(signals)
        n = A.shape[0]
        xn = np.empty(n)
        du = 0.0
        for i in range(n):
            acc = B[i, 0] * e
            if B.shape[1] == 2:
                acc += B[i, 1] * ed
            for j in range(n):
                acc += A[i, j] * x[j]
            xn[i] = acc
            du += C[0, i] * (acc - x[i])
        if self.anti_windup and T != u_c and (u_c - T) * du > 0.0:
            return np.array(x, dtype=float)
        return xn

    def as_array(self, b_hat: float, dt: float | None = None) -> np.ndarray:
        """``[nc, ni, ff, aw, 0 x 12, A_d (row-major), B_d (row-major), C_d, D_d]``."""
        if dt is None:
            raise ControllerError("LTIController.as_array needs dt (the run's sample period)")
        A, B, C, D = self.discrete(dt)
        head = np.zeros(16)
        head[:4] = [A.shape[0], B.shape[1], 1.0 if self.feedforward else 0.0,
                    1.0 if self.anti_windup else 0.0]
        return np.concatenate([head, A.ravel(), B.ravel(), C.ravel(), D.ravel()])


# --- shipped designs -------------------------------------------------------------------------
def pd_notch(plant, *, kp: float = 0.675, kd: float = 8.1, zeta_zero: float = 0.0,
             zeta_pole: float = 0.7, method: str = "tustin", **options) -> LTIController:
    """PD on ``[e, e']`` in series with a notch at the first unconstrained (free-free) mode.

    ``u = N(s) (kp e + kd e')``, ``N(s) = (s^2 + 2 zeta_zero w1 s + w1^2) /
    (s^2 + 2 zeta_pole w1 s + w1^2)``, ``w1 = plant.unconstrained_modes()[0][0]`` (the first
    elastic pole of theta/T: 3.69 rad/s for the paper's plant). Default gains: the PID's
    (``J omega_r^2`` and ``2 zeta_r omega_r J``). Tustin keeps the notch frequency to
    ``O((w1 dt)^2)``.
    """
    control = _control()
    w1 = float(plant.unconstrained_modes()[0][0])
    N = control.tf([1.0, 2 * zeta_zero * w1, w1 * w1], [1.0, 2 * zeta_pole * w1, w1 * w1])
    K = control.tf2ss(N) * control.ss([], [], [], [[kp, kd]])
    return LTIController(K, inputs="angle_rate", method=method,
                         label=options.pop("label", "PD + notch"), **options)


def lead_lag(plant, *, crossover: float = 0.15, lag_ratio: float = 10.0,
             method: str = "zoh", **options) -> LTIController:
    """Lead-lag on the angle error ``e`` alone, crossover ``omega_c`` on the rigid body.

    Lead ``(s + omega_c/3) / (s + 3 omega_c)`` (53 deg of phase lead at ``omega_c``), lag
    ``(s + omega_c/lag_ratio) / (s + omega_c/lag_ratio^2)`` (more low-frequency gain, about
    -5 deg at ``omega_c``), gain so that ``|C(j omega_c)| = J omega_c^2`` (unit loop gain on
    ``1 / (J s^2)``).
    """
    control = _control()
    wc = float(crossover)
    if not (math.isfinite(wc) and wc > 0):
        raise ControllerError(f"crossover = {crossover!r}: must be > 0 rad/s")
    zl = wc / lag_ratio
    C = (control.tf([1.0, wc / 3.0], [1.0, 3.0 * wc])
         * control.tf([1.0, zl], [1.0, zl / lag_ratio]))
    mag = float(abs(C(1j * wc)))
    C = C * (plant.J * wc * wc / mag)
    return LTIController(C, inputs="angle", method=method,
                         label=options.pop("label", "lead-lag"), **options)


def lqr_rigid(plant, *, Q=((0.675 ** 2, 0.0), (0.0, 0.0)), R=1.0, **options) -> LTIController:
    """State feedback ``u = K [e, e']`` from ``control.lqr`` on the rigid body.

    Error dynamics with the reference torque fed forward: ``e'' = -u / J`` for
    ``e = theta_m - theta``, i.e. ``A = [[0, 1], [0, 0]]``, ``B = [[0], [-1/J]]``; ``K`` minimises
    ``int e^T Q e + R u^2 dt``. The default ``Q`` gives ``kp = 0.675`` N m/rad (the PID's) and
    ``kd = sqrt(2 J kp)``.
    """
    control = _control()
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [-1.0 / plant.J]])
    K, _, _ = control.lqr(A, B, np.asarray(Q, dtype=float), np.atleast_2d(float(R)))
    D = -np.asarray(K, dtype=float)           # the optimal input u = -K e: a static gain -K
    return LTIController(control.ss([], [], [], D), inputs="angle_rate",
                         label=options.pop("label", "LQR (rigid)"), **options)
