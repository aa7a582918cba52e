"""The three-axis closed-loop engine: ``simulate3`` (one run) and its result ``Result3``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._validate import _not_numbers, _short, as_bool, as_float, as_int, as_vector
from ..engine import steps_for
from ..errors import DivergenceError, SimulationError
from .controllers import PID3, VSOFC3
from .plant import FlexibleSpacecraft3
from .quaternion import angle as q_angle, qconj, qmul, to_matrix
from .slew import EigenAxisSlew
from .wheels import BodyTorque, WheelCluster

__all__ = ["simulate3", "simulate3_batch", "Result3", "linear_system", "propagators",
           "expm_pade", "METRIC_KEYS3"]

#: Most sub-steps per controller sample.
MAX_SUBSTEPS = 1000

METRIC_KEYS3 = ("settling_time_s", "final_pointing_error_rad", "peak_pointing_error_rad",
                "residual_energy", "peak_energy", "peak_wheel_torque_Nm",
                "peak_wheel_momentum_Nms", "saturation_fraction", "peak_body_torque_Nm")


def linear_system(plant: FlexibleSpacecraft3, actuator) -> tuple:
    """``(A, Bn, Jw)``: the linear part ``x' = A x + Bn c`` for ``x = [omega, eta, eta', h]``
    and channels ``c = [body torque (3), wheel torque (n_w)]``, and ``J_w``.

    From ``[[J_w, Delta^T], [Delta, I]] [omega'; eta''] = [tau; -2 Z Omega eta' - Omega^2 eta]``,
    ``h' = u``.
    """
    N = plant.n_modes
    nw = actuator.n_wheels
    Jw = plant.J - (actuator.spin_axis_inertia if nw else 0.0)
    n = 3 + 2 * N + nw
    M = np.eye(3 + N)
    M[:3, :3] = Jw
    M[:3, 3:] = plant.participation.T
    M[3:, :3] = plant.participation
    Minv = np.linalg.inv(M)
    iv = np.r_[0:3, 3 + N:3 + 2 * N]
    w = plant.frequencies
    z = plant.damping
    A = np.zeros((n, n))
    A[np.ix_(iv, np.r_[3:3 + N])] = Minv[:, 3:] @ np.diag(-(w ** 2))
    A[np.ix_(iv, np.r_[3 + N:3 + 2 * N])] = Minv[:, 3:] @ np.diag(-2.0 * z * w)
    A[np.r_[3:3 + N], np.r_[3 + N:3 + 2 * N]] = 1.0
    Bn = np.zeros((n, 3 + nw))
    Bn[iv, :3] = Minv[:, :3]
    if nw:
        Bn[3 + 2 * N:, 3:] = np.eye(nw)
    return A, Bn, Jw


#: Degrees and 1-norm bounds of the diagonal Pade approximants of exp (Higham 2005, Table 2.3).
_PADE = ((3, 1.495585217958292e-2), (5, 2.539398330063230e-1), (7, 9.504178996162932e-1),
         (9, 2.097847961257068e0), (13, 5.371920351148152e0))


def _pade_coefficients(m: int) -> list:
    f = math.factorial
    return [f(2 * m - j) * f(m) / (f(2 * m) * f(j) * f(m - j)) for j in range(m + 1)]


def expm_pade(A) -> np.ndarray:
    """``exp(A)`` by scaling and squaring with diagonal Pade approximants (Higham 2005): the
    lowest degree m in (3, 5, 7, 9, 13) whose bound holds, else degree 13 after scaling.

    Used instead of ``scipy.linalg.expm`` for speed only: on the 2-core machine of this project,
    under load, SciPy's expm of a 28 x 28 matrix took 13 ms (its bundled, threaded BLAS), this
    one about 0.06 ms; ``tests/test_three_axis_engine.py`` compares the two.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    nrm = float(np.abs(A).sum(axis=0).max(initial=0.0))
    s = 0
    for m, theta in _PADE:
        if nrm <= theta:
            break
    else:
        m = 13
        s = max(0, int(math.ceil(math.log2(nrm / _PADE[-1][1]))))
        A = A / 2.0 ** s
    b = _pade_coefficients(m)
    eye = np.eye(n)
    A2 = A @ A
    if m == 13:
        A4 = A2 @ A2
        A6 = A4 @ A2
        U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4
                 + b[3] * A2 + b[1] * eye)
        V = (A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2
             + b[0] * eye)
    else:
        P = eye
        Uacc = b[1] * eye
        Vacc = b[0] * eye
        for k in range(1, m // 2 + 1):
            P = P @ A2
            Uacc = Uacc + b[2 * k + 1] * P
            Vacc = Vacc + b[2 * k] * P
        U = A @ Uacc
        V = Vacc
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


def propagators(A, Bn, h: float) -> dict:
    """Exact propagators of ``x' = A x + Bn c`` (c held) over ``h/2`` and ``h``.

    ``[E2, G2] = exp([[A, Bn], [0, 0]] h/2)``; then ``E = E2 E2`` and ``G = G2 + E2 G2``
    (the semigroup property, exact).
    """
    n, nc = Bn.shape
    aug = np.zeros((n + nc, n + nc))
    aug[:n, :n] = A * (0.5 * h)
    aug[:n, n:] = Bn * (0.5 * h)
    X = expm_pade(aug)
    E2, G2 = X[:n, :n], X[:n, n:]
    out = {"E2": np.ascontiguousarray(E2), "G2": np.ascontiguousarray(G2),
           "E": np.ascontiguousarray(E2 @ E2), "G": np.ascontiguousarray(G2 + E2 @ G2)}
    out["EB"] = np.ascontiguousarray(out["E"] @ Bn)
    out["E2B"] = np.ascontiguousarray(E2 @ Bn)
    out["Bn"] = np.ascontiguousarray(Bn)
    return out


def _w(a) -> np.ndarray:
    """A writable, C-contiguous float copy: the kernels are compiled for one array type only
    (a read-only array would make Numba compile a second specialisation)."""
    return np.array(a, dtype=float, order="C", copy=True)


def _vec(name, v, n, default=0.0):
    if v is None:
        return np.full(n, default)
    return as_vector(name, v, error=SimulationError, length=n)


@dataclass
class Result3:
    """Sampled series of one three-axis run (time along axis 0)."""

    t: np.ndarray
    q: np.ndarray               # (steps+1, 4)
    omega: np.ndarray           # (steps+1, 3) rad/s, body
    eta: np.ndarray             # (steps+1, N)
    eta_rate: np.ndarray        # (steps+1, N)
    wheel_momentum: np.ndarray  # (steps+1, n_w) N m s (absolute spin momentum h)
    wheel_speed: np.ndarray     # (steps+1, n_w) rad/s relative to the body
    torque_command: np.ndarray  # (steps+1, 3) N m, the law's u_c
    torque: np.ndarray          # (steps+1, 3) N m on the body from the actuator (no friction)
    wheel_torque: np.ndarray    # (steps+1, n_w) N m motor torques
    saturated: np.ndarray       # (steps+1,) bool: a limit acted at that sample
    S: np.ndarray               # (steps+1, 3) VSOFC switching function (NaN for the PID)
    q_ref: np.ndarray
    command: np.ndarray         # r_s, the (shaped) angle along e
    theta_ref: np.ndarray       # reference angle along e
    plant: FlexibleSpacecraft3
    actuator: object
    controller: object
    slew: object
    dt: float
    substeps: int
    Jw: np.ndarray

    # --- invariants ---------------------------------------------------------------------
    def body_momentum(self) -> np.ndarray:
        """``J_w omega + Delta^T eta' + G h`` in B."""
        H = self.omega @ self.Jw.T + self.eta_rate @ self.plant.participation
        if self.wheel_momentum.shape[1]:
            H = H + self.wheel_momentum @ self.actuator.axes.T
        return H

    def inertial_momentum(self) -> np.ndarray:
        """``R(q) H_B``, the angular momentum in N."""
        return np.einsum("kij,kj->ki", to_matrix(self.q), self.body_momentum())

    def total_energy(self) -> np.ndarray:
        w, D = self.plant.frequencies, self.plant.participation
        E = (0.5 * np.einsum("ki,ij,kj->k", self.omega, self.Jw, self.omega)
             + np.einsum("ki,ki->k", self.omega, self.eta_rate @ D)
             + 0.5 * np.sum(self.eta_rate ** 2, 1) + 0.5 * np.sum((self.eta * w) ** 2, 1))
        if self.wheel_momentum.shape[1]:
            E = E + 0.5 * np.sum(self.wheel_momentum ** 2 / self.actuator.spin_inertia, 1)
        return E

    def vibration_energy(self) -> np.ndarray:
        """``E = eta'^T eta' + eta^T Omega^2 eta`` (the paper's)."""
        return (np.sum(self.eta_rate ** 2, 1)
                + np.sum((self.eta * self.plant.frequencies) ** 2, 1))

    def pointing_error(self) -> np.ndarray:
        """Eigen-axis pointing error: the angle between the attitude and the target, rad."""
        return q_angle(qmul(qconj(self.slew_final()), self.q))

    def metrics(self, *, tolerance: float = 1e-3, residual_after: float = 30.0) -> dict:
        """Metrics; settling is the first time after which the pointing error stays below
        ``tolerance`` (rad, absolute; NaN if never).

        Computed by the compiled ``_kernels3.metrics3`` (it holds no GIL, so a campaign's
        threads overlap here too) with the formulas of :meth:`pointing_error` and
        :meth:`vibration_energy`; tests compare the two.
        """
        from ._kernels3 import metrics3
        tolerance, residual_after = _metric_args(tolerance, residual_after)
        out = np.empty(len(METRIC_KEYS3))
        i0 = int(math.ceil(residual_after / self.dt - 1e-9))
        c = np.ascontiguousarray
        metrics3(c(self.q), c(self.eta), c(self.eta_rate), c(self.wheel_momentum),
                 c(self.plant.frequencies, dtype=float), c(self.slew_final(), dtype=float),
                 c(self.wheel_torque), c(self.saturated), c(self.torque), float(tolerance),
                 i0, float(self.dt), out)
        return {k: float(v) for k, v in zip(METRIC_KEYS3, out)}

    def slew_final(self) -> np.ndarray:
        """The target attitude: the slew's final quaternion (without a slew, the initial
        attitude, which the run holds)."""
        return self.slew.final if self.slew is not None else self.q[0].copy()


def _metric_args(tolerance, residual_after) -> tuple:
    """``(tolerance, residual_after)`` of :meth:`Result3.metrics` checked (a batch checks them
    once for every run)."""
    return (as_float("tolerance", tolerance, error=SimulationError, positive=True,
                     hint="the pointing tolerance in rad"),
            as_float("residual_after", residual_after, error=SimulationError, nonnegative=True,
                     hint="the start of the residual window, s"))


def _torque_check(slew, nominal, actuator):
    """Warn (``flexslew.command.TorqueWarning``) before the run if a direct command asks for
    more rigid-body torque ``|J_w e| max|phi''|`` than the actuator delivers along ``J_w e``."""
    if slew.command is None or slew.mode != "direct":
        return
    import warnings

    from ..command import TorqueWarning, torque_warning
    from .wheels import torque_capacity
    Jw = nominal.J - (actuator.spin_axis_inertia if actuator.n_wheels else 0.0)
    v = Jw @ slew.axis
    cap = torque_capacity(actuator, v)
    if math.isfinite(cap) and cap > 0:
        try:
            msg = torque_warning(slew.manoeuvre, float(np.linalg.norm(v)), cap)
        except ArithmeticError as exc:
            raise SimulationError(f"command: its peak acceleration overflows ({exc}); give "
                                  f"physically sized parameters") from None
        if msg is not None:
            warnings.warn(f"{msg} (along J_w e, the rigid-body torque of the eigen-axis "
                          f"slew)", TorqueWarning, stacklevel=3)


def _end_check(slew, run_end: float):
    """Warn (``ShortRunWarning``) if the slew's command is still under way when the run ends,
    as the single-axis engine does."""
    if slew.command is None:
        return
    import warnings

    from ..errors import ShortRunWarning
    end = float(slew.manoeuvre.end_time)
    if not end <= run_end:
        warnings.warn(f"command: the manoeuvre ends at t = {end:.6g} s, after the run's "
                      f"{run_end:.6g} s; the metrics after the manoeuvre's end are NaN and the "
                      f"final error is the command's, not the loop's; lengthen duration or "
                      f"size the command faster", ShortRunWarning, stacklevel=3)


def simulate3(plant: FlexibleSpacecraft3, controller, slew: EigenAxisSlew | None = None, *,
              actuator=None, duration: float = 60.0, dt: float = 1e-3, substeps: int = 1,
              omega0=None, eta0=None, eta_rate0=None, wheel_momentum0=None, q0=None,
              disturbance=None, renormalise: bool = True, nominal=None,
              trajectories: dict | None = None) -> Result3:
    """Simulate a three-axis slew (or a free motion) of the flexible spacecraft.

    Parameters
    ----------
    plant : FlexibleSpacecraft3
    controller : PID3, VSOFC3 or None
        None: no control torque (free motion; wheels hold their momentum, friction acts).
    slew : EigenAxisSlew, optional
        The manoeuvre (a step or a command of the eigen-axis angle); None holds the initial
        attitude ``q0``. On wheels, a direct command's gyroscopic feed-forward uses the inertial
        momentum of the initial state (``omega0``, ``eta_rate0``, ``wheel_momentum0``).
    actuator : WheelCluster or BodyTorque, default BodyTorque()
    duration, dt : float
        Simulated time and controller sample period (zero-order hold), s.
    substeps : int, default 1
        Lawson-RK4 sub-steps per sample (see docs/three_axis.md for the accuracy study).
    omega0, eta0, eta_rate0, wheel_momentum0 : array_like, optional
        Initial body rate (rad/s), modal coordinates and rates, wheel momenta (N m s).
    q0 : array_like (4,), optional
        Initial attitude (default the slew's ``initial``, else identity).
    disturbance : array_like (3,) or (steps + 1, 3), optional
        External body torque, N m, held over each sample.
    renormalise : bool, default True
        Renormalise ``q`` after every sub-step.
    nominal : FlexibleSpacecraft3, optional
        The plant the controller and the reference model are designed on (the VSOFC's
        ``J_eff = J_w - Delta^T Delta`` and the reference along the eigen-axis, with the wheels'
        ``allocation_axes`` if set); default ``plant`` (perfect knowledge). A Monte Carlo sample flies a dispersed ``plant`` with
        the nominal design.
    trajectories : dict, optional
        The slew's reference, precomputed by ``slew.trajectories(nominal, controller.code,
        steps, dt, wheels=actuator)`` (a campaign computes it once for all samples); default
        computed here.
    """
    from ._kernels3 import closed_loop3, structure

    if not isinstance(plant, FlexibleSpacecraft3):
        raise SimulationError(f"plant = {_short(plant)}: must be a FlexibleSpacecraft3")
    if controller is not None and not isinstance(controller, (PID3, VSOFC3)):
        raise SimulationError(f"controller = {_short(controller)}: must be a PID3, VSOFC3 "
                              f"or None")
    actuator = BodyTorque() if actuator is None else actuator
    if not isinstance(actuator, (BodyTorque, WheelCluster)):
        raise SimulationError(f"actuator = {_short(actuator)}: must be a WheelCluster or "
                              f"BodyTorque")
    if slew is not None and not isinstance(slew, EigenAxisSlew):
        raise SimulationError(f"slew = {_short(slew)}: must be an EigenAxisSlew or None")
    steps = steps_for(duration, dt)
    dt = float(dt)
    m = as_int("substeps", substeps, error=SimulationError, lo=1, hi=MAX_SUBSTEPS,
               hint="Lawson-RK4 sub-steps per controller sample")
    renorm = as_bool("renormalise", renormalise, error=SimulationError)
    N = plant.n_modes
    nw = actuator.n_wheels
    A, Bn, Jw = linear_system(plant, actuator)
    if nominal is None:
        nominal = plant
    elif not isinstance(nominal, FlexibleSpacecraft3):
        raise SimulationError(f"nominal = {_short(nominal)}: must be a FlexibleSpacecraft3")
    design_act = actuator            # the wheels as the design knows them: the nominal axes
    if nw and actuator.allocation_axes is not None:
        design_act = dataclasses.replace(actuator, axes=actuator.allocation_axes,
                                         allocation_axes=None)
    Jw_nom = nominal.J - (design_act.spin_axis_inertia if nw else 0.0)
    Jeff = Jw_nom - nominal.participation.T @ nominal.participation
    if not (np.linalg.eigvalsh(Jw - plant.participation.T @ plant.participation)[0] > 0
            and np.linalg.eigvalsh(Jeff)[0] > 0):
        raise SimulationError("actuator: the wheels' spin inertia G diag(J_s) G^T leaves "
                              "J_w - Delta^T Delta not positive definite; J must include the "
                              "wheels (their spin inertia is part of the spacecraft's J)")
    P = propagators(A, Bn, dt / m)
    if q0 is None:
        q0 = slew.initial if slew is not None else np.array([1.0, 0.0, 0.0, 0.0])
    q = as_vector("q0", q0, error=SimulationError, length=4).copy()
    if not abs(np.linalg.norm(q) - 1.0) < 1e-6:
        raise SimulationError(f"q0 = {q.tolist()}: must be a unit quaternion; normalise it")
    q /= np.linalg.norm(q)
    x = np.concatenate([_vec("omega0", omega0, 3), _vec("eta0", eta0, N),
                        _vec("eta_rate0", eta_rate0, N), _vec("wheel_momentum0",
                                                             wheel_momentum0, nw)])
    code = 0 if controller is None else controller.code
    if trajectories is not None:
        if not isinstance(trajectories, Mapping):
            raise SimulationError(f"trajectories = {_short(trajectories)}: must be the mapping "
                                  f"slew.trajectories(...) returns")
        ref = trajectories
        bad = [k for k, shp in (("r_s", (steps + 1,)), ("theta_ref", (steps + 1,)),
                                ("q_ref", (steps + 1, 4)), ("omega_ref", (steps + 1, 3)),
                                ("torque_ref", (steps + 1, 3)))
               if np.shape(ref.get(k)) != shp]
        if bad:
            raise SimulationError(f"trajectories[{bad[0]!r}]: missing or of the wrong shape "
                                  f"for {steps} steps; compute it with slew.trajectories(...)")
    elif slew is not None:
        _torque_check(slew, nominal, design_act)
        _end_check(slew, steps * dt)
        H_N = None
        if slew.command is not None and nw:       # the direct command's gyroscopic term
            H_N = to_matrix(q) @ (Jw_nom @ x[:3] + plant.participation.T @ x[3 + N:3 + 2 * N]
                                  + design_act.axes @ x[3 + 2 * N:])
        ref = slew.trajectories(nominal, code, steps, dt, wheels=design_act, momentum=H_N)
    else:
        ref = {"r_s": np.zeros(steps + 1), "theta_ref": np.zeros(steps + 1),
               "q_ref": np.tile(q, (steps + 1, 1)), "omega_ref": np.zeros((steps + 1, 3)),
               "torque_ref": np.zeros((steps + 1, 3))}
    if controller is None:
        cp = np.zeros(16)
        err_mode, unit_sw = 0, False
    else:
        cp = controller.as_array()
        err_mode = 0 if controller.error == "rotation_vector" else 1
        unit_sw = getattr(controller, "switching", "axis") == "unit"
    if disturbance is None:
        dist = np.zeros((steps + 1, 3))
    else:
        want = (f"must be a body torque in N m, real numbers of shape (3,) (constant) or "
                f"({steps + 1}, 3) (one row per sample; a flexslew.Disturbance is the "
                f"single-axis engine's)")
        if _not_numbers(disturbance):
            raise SimulationError(f"disturbance = {_short(disturbance)}: {want}")
        try:
            d = np.asarray(disturbance, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise SimulationError(f"disturbance = {_short(disturbance)}: {want}") from None
        if d.shape == (3,):
            d = np.tile(d, (steps + 1, 1))
        if d.shape != (steps + 1, 3) or not np.all(np.isfinite(d)):
            raise SimulationError(f"disturbance: has shape {d.shape}, expected (3,) or "
                                  f"({steps + 1}, 3) finite N m")
        dist = np.ascontiguousarray(d)
    wheels = isinstance(actuator, WheelCluster)
    Gw = np.ascontiguousarray(actuator.axes) if wheels else np.zeros((3, 0))
    z0 = np.zeros(0)
    Js = actuator.spin_inertia if wheels else z0
    visc = actuator.viscous if wheels else z0
    coul = actuator.coulomb if wheels else z0
    cspeed = actuator.coulomb_speed if wheels else 1.0
    Gp = np.ascontiguousarray(actuator.pinv) if wheels else np.zeros((0, 3))
    umax = actuator.torque_limit if wheels else z0
    hmax = actuator.momentum_limit if wheels else z0
    lim = actuator.limit if not wheels else np.full(3, np.inf)
    alloc = 0 if actuator.allocation == "scale" else 1
    n = x.size
    out_q = np.empty((steps + 1, 4))
    out_x = np.empty((steps + 1, n))
    out_tc = np.empty((steps + 1, 3))
    out_tb = np.empty((steps + 1, 3))
    out_u = np.zeros((steps + 1, nw))
    out_sat = np.zeros(steps + 1, dtype=np.int64)
    out_S = np.empty((steps + 1, 3))
    status = np.full(1, -1, dtype=np.int64)
    Dt = np.ascontiguousarray(plant.participation.T)
    friction = bool(wheels and (np.any(visc != 0.0) or np.any(coul != 0.0)))
    (lo, hi), nk, nr, held = structure(P, N, nw, friction)
    closed_loop3(steps, dt, m, *(_w(P[k]) for k in ("E", "E2", "EB", "E2B", "Bn", "G", "G2")),
                 lo, hi, nk, nr, bool(held), N, nw, _w(Jw), _w(Dt), _w(Gw), _w(Js), _w(visc), _w(coul), float(cspeed),
                 bool(wheels), alloc, _w(lim), _w(Gp), _w(umax), _w(hmax),
                 int(code), _w(cp), _w(Jeff), _w(np.linalg.inv(Jeff)), int(err_mode),
                 bool(unit_sw), _w(ref["q_ref"]), _w(ref["omega_ref"]), _w(ref["torque_ref"]),
                 _w(dist), bool(renorm), x, q, out_q, out_x, out_tc, out_tb, out_u, out_sat,
                 out_S, status)
    if status[0] >= 0:
        k = int(status[0])
        raise DivergenceError(f"the three-axis simulation diverged at t = {k * dt:.6g} s "
                              f"(sample {k}): the state became non-finite; check the gains, dt, "
                              f"substeps and the plant")
    om = out_x[:, :3]
    hw = out_x[:, 3 + 2 * N:]
    speed = (hw / Js - om @ Gw) if wheels else np.zeros((steps + 1, 0))
    return Result3(t=np.arange(steps + 1) * dt, q=out_q, omega=om, eta=out_x[:, 3:3 + N],
                   eta_rate=out_x[:, 3 + N:3 + 2 * N], wheel_momentum=hw, wheel_speed=speed,
                   torque_command=out_tc, torque=out_tb, wheel_torque=out_u,
                   saturated=out_sat.astype(bool), S=out_S, q_ref=ref["q_ref"],
                   command=ref["r_s"], theta_ref=ref["theta_ref"], plant=plant,
                   actuator=actuator, controller=controller, slew=slew, dt=dt, substeps=m,
                   Jw=Jw)


def simulate3_batch(plants, controller, slew, *, actuators=None, workers: int | None = None,
                    tolerance: float = 1e-3, residual_after: float = 30.0, **options) -> dict:
    """Many runs (one per plant, and actuator if given) on a thread pool; metrics only.

    Each run is exactly :func:`simulate3` with the same arguments (the compiled loop releases
    the GIL, so the threads use the cores): a row equals its single run bit for bit. Returns
    ``{"metrics": {key: array}, "errors": [None or message]}``; a run that fails (divergence,
    invalid input) gets NaN metrics and its message.
    """
    from concurrent.futures import ThreadPoolExecutor

    import inspect

    from ..errors import FlexslewError
    # what is wrong for every run is refused here, not reported once per row
    if isinstance(plants, (str, bytes, FlexibleSpacecraft3)) or not hasattr(plants, "__iter__"):
        raise SimulationError(f"plants = {_short(plants)}: must be a list of "
                              f"FlexibleSpacecraft3 (one run each)")
    plants = list(plants)
    if not plants:
        raise SimulationError("plants: empty; pass at least one FlexibleSpacecraft3")
    for i, p in enumerate(plants):
        if not isinstance(p, FlexibleSpacecraft3):
            raise SimulationError(f"plants[{i}] = {_short(p)}: must be a FlexibleSpacecraft3")
    known = set(inspect.signature(simulate3).parameters) - {"plant", "controller", "slew"}
    for name in options:
        if name not in known:
            raise SimulationError(f"{name!r}: not an option of simulate3 (options: "
                                  f"{', '.join(sorted(known))})")
    tolerance, residual_after = _metric_args(tolerance, residual_after)
    if actuators is None:
        actuators = [options.pop("actuator", None)] * len(plants)
    elif "actuator" in options:
        raise SimulationError("actuator and actuators: both given; pass one actuator for every "
                              "run (actuator=) or one per plant (actuators=)")
    else:
        actuators = list(actuators)
        if len(actuators) != len(plants):
            raise SimulationError(f"actuators: has {len(actuators)} entries, plants has "
                                  f"{len(plants)}; give one actuator per plant or none")
    workers = as_int("workers", 2 if workers is None else workers, error=SimulationError,
                     lo=1, hi=256)

    def one(i):
        try:
            r = simulate3(plants[i], controller, slew, actuator=actuators[i], **options)
            return r.metrics(tolerance=tolerance, residual_after=residual_after), None
        except FlexslewError as exc:
            return None, str(exc)

    with ThreadPoolExecutor(max_workers=workers) as ex:
        res = list(ex.map(one, range(len(plants))))
    metrics = {k: np.full(len(plants), np.nan) for k in METRIC_KEYS3}
    errors = []
    for i, (m, err) in enumerate(res):
        errors.append(err)
        if m is not None:
            for k in METRIC_KEYS3:
                metrics[k][i] = m[k]
    return {"metrics": metrics, "errors": errors}
