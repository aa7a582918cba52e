"""Linear analysis of the slew loop for linear (or linearisable) controllers.

The loop is broken at the plant input (the commanded torque ``u_c``, m = 1), so the loop
transfer is scalar: ``L = -K G`` with ``G`` the plant (torque in, hub angle and rate out, through
the actuator's lag when it has one) and ``K`` the feedback part of the controller
(``u_c = K y + (reference terms)``, ``y = [theta, theta']``); the closed loop is ``1 / (1 + L)``
(negative feedback). The reference model, the shaper and the feedforward torque act outside the
loop and do not change stability or the margins.

Discrete time (the default) is the loop the engine runs: the plant's exact zero-order hold at the
run's ``dt`` (``discretise.modal_zoh``, the kernel's own plant step), the controller as the kernel
computes it (the command of sample ``k`` from the measurement of sample ``k``, held over the
sample). Continuous time (``continuous=True``) analyses the design without the sampling.

What each controller is, linearised (see docs/analysis.md):

* ``LTIController``: its system, discretised as the run discretises it (``zoh`` or ``tustin``),
  on ``v = [e, e']`` (or ``e``), ``e = theta_m - theta``: ``K = -K_sys``.
* ``PIDAntiWindup`` without saturation: ``u_c = kp (r_s - theta) + I - kd theta'``,
  ``I[k+1] = I[k] + dt ki (r_s - theta[k])`` (forward Euler, as the kernel): the anti-windup term
  ``(T - u_c) / T_t`` is zero while the wheel is not saturated. Continuous: ``I' = ki e``.
* ``VSOFC`` with ``switching = "tanh"``, linearised about ``S = 0``: ``u_c = -(k beta / b_hat)
  (lam (theta - theta_m) + theta' - theta_m')`` with ``k = (H w* + delta_bar + eta) /
  (1 - delta_B)``, ``w* = d_star / lam0``: a PD on the output error, ``kp = k beta lam / b_hat``,
  ``kd = k beta / b_hat``. With the compensator, ``gamma`` is a state that the unsaturated loop
  does not drive (``gamma' = -sigma gamma + b_hat (T - u_c)``, ``T = u_c``): a decoupled pole at
  ``-sigma`` that feeds the command by ``(k beta - sigma) / b_hat``.
* Not linear, refused: the ``sign`` law (infinite gain at ``S = 0``), Python controllers.
  Not analysed for any controller: saturation, the rate limit, the compensator's action in
  saturation, sensor noise, the time-varying input gain ``D_B(t)`` (a constant ``1 + D_B`` is a
  gain change at the loop break: it keeps the loop stable within the gain margins).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._validate import _short, as_float
from .errors import ControllerError, FlexslewError, SimulationError

__all__ = ["Linearisation", "Crossing", "ModeDamping", "Analysis", "linearise", "analyse",
           "analyse_scenario", "plot_analysis"]

#: Points per decade of the frequency grid on which crossings are searched (then refined).
GRID_PER_DECADE = 400

#: Steps of the root-locus continuation that tells which closed-loop pole each mode became.
CONTINUATION_STEPS = 400


def _control():
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise FlexslewError("flexslew.analysis needs python-control: pip install control "
                            "(or pip install flexslew[test])") from None
    return control


@dataclass(frozen=True)
class Linearisation:
    """The feedback part of a controller as a state space ``y = [theta, theta'] -> u_c``.

    ``x[k+1] = A x[k] + B y[k]``, ``u_c[k] = C x[k] + D y[k]`` (``dt > 0``), or
    ``x' = A x + B y`` (``dt == 0``, continuous). ``description`` states the law analysed,
    ``notes`` what is left out.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    description: str
    notes: tuple = ()


@dataclass(frozen=True)
class Crossing:
    """A gain crossover (``|L| = 1``) or phase crossover (``L`` real and negative)."""

    frequency: float        # rad/s
    value: float            # phase margin in degrees (gain crossover) or gain margin factor


@dataclass(frozen=True)
class ModeDamping:
    """One flexible mode: the plant's open-loop pole and the closed-loop pole it became."""

    mode: int
    open_loop_frequency: float      # rad/s (the free-free frequency, damped plant)
    open_loop_damping: float
    closed_loop_frequency: float
    closed_loop_damping: float


@dataclass(frozen=True)
class Analysis:
    """Margins, closed-loop poles and stability of one loop (see :func:`analyse`)."""

    controller: str
    linearisation: Linearisation
    dt: float                        # 0.0: continuous time
    loop: object                     # control.StateSpace: L = -K G, SISO, at the torque input
    poles: np.ndarray                # closed-loop poles: z (discrete) or s (continuous)
    poles_s: np.ndarray              # the same as s = log(z) / dt
    stable: bool
    gain_margin: float               # factor by which the loop gain may rise; inf if never
    gain_margin_frequency: float
    lower_gain_margin: float         # factor (< 1) it may fall to; 0 if never (nan: none)
    lower_gain_margin_frequency: float
    phase_margin_deg: float          # the smallest |phase margin| over the gain crossovers
    phase_margin_frequency: float
    stability_margin: float          # min |1 + L| over frequency (the Nyquist distance to -1)
    stability_margin_frequency: float
    gain_crossings: tuple = ()
    phase_crossings: tuple = ()
    modes: tuple = ()
    notes: tuple = ()
    omega: np.ndarray = field(default=None, repr=False)
    response: np.ndarray = field(default=None, repr=False)

    @property
    def closed_loop(self):
        """``control.feedback(loop, 1)``: the closed loop seen from a torque input at the break."""
        return _control().feedback(self.loop, 1)

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def to_dict(self) -> dict:
        """Plain data (JSON-able through ``cli._common.dumps``; inf and nan become null)."""
        def pole(z, s):
            w = abs(s)
            return {"re": z.real, "im": z.imag, "frequency_rad_s": w,
                    "damping": (-s.real / w) if w > 0 else None}
        return {
            "controller": self.controller,
            "linearisation": self.linearisation.description,
            "time": "continuous" if self.dt == 0 else "discrete",
            "dt_s": self.dt,
            "stable": self.stable,
            "gain_margin": self.gain_margin,
            "gain_margin_dB": self.gain_margin_db,
            "gain_margin_frequency_rad_s": self.gain_margin_frequency,
            "lower_gain_margin": self.lower_gain_margin,
            "lower_gain_margin_frequency_rad_s": self.lower_gain_margin_frequency,
            "phase_margin_deg": self.phase_margin_deg,
            "phase_margin_frequency_rad_s": self.phase_margin_frequency,
            "stability_margin": self.stability_margin,
            "stability_margin_frequency_rad_s": self.stability_margin_frequency,
            "gain_crossings": [{"frequency_rad_s": c.frequency, "phase_margin_deg": c.value}
                               for c in self.gain_crossings],
            "phase_crossings": [{"frequency_rad_s": c.frequency, "gain_margin": c.value}
                                for c in self.phase_crossings],
            "poles": [pole(z, s) for z, s in zip(self.poles, self.poles_s)],
            "modes": [{"mode": m.mode, "open_loop_frequency_rad_s": m.open_loop_frequency,
                       "open_loop_damping": m.open_loop_damping,
                       "closed_loop_frequency_rad_s": m.closed_loop_frequency,
                       "closed_loop_damping": m.closed_loop_damping} for m in self.modes],
            "notes": list(self.notes),
        }


# --------------------------------------------------------------------------------------------
# Linearisation of the controllers
# --------------------------------------------------------------------------------------------
def linearise(controller, plant, *, dt: float, continuous: bool = False) -> Linearisation:
    """The feedback part of ``controller`` (``y = [theta, theta'] -> u_c``) as a state space.

    ``dt`` the run's sample period (the discrete law; also the LTI controller's discretisation).
    Raises ``ControllerError`` for a controller that is not linear and has no linearisation
    (the VSOFC's ``sign`` law, a Python controller, an unknown object).
    """
    from .controllers import VSOFC, LTIController, PIDAntiWindup
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    b_hat = float(plant.nominal_input_gain())
    common = ("saturation and the rate limit are not analysed (the loop is the unsaturated one)",)
    if isinstance(controller, PIDAntiWindup):
        kp, ki, kd = controller.kp, controller.ki, controller.kd
        D = np.array([[-kp, -kd]])
        desc = (f"PID, unsaturated: u_c = kp (r_s - theta) + I - kd theta', kp = {kp:g}, "
                f"ki = {ki:g}, kd = {kd:g} (derivative on the measured rate)")
        notes = common + ("the anti-windup term (T - u_c) / tracking_time is zero while the "
                          "wheel is not saturated: not analysed",)
        if ki == 0.0:
            return Linearisation(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), D,
                                 0.0 if continuous else dt, desc + "; no integral state", notes)
        if continuous:
            return Linearisation(np.zeros((1, 1)), np.array([[-ki, 0.0]]), np.ones((1, 1)), D,
                                 0.0, desc + "; I' = ki e", notes)
        return Linearisation(np.ones((1, 1)), np.array([[-dt * ki, 0.0]]), np.ones((1, 1)), D,
                             dt, desc + "; I[k+1] = I[k] + dt ki e[k] (forward Euler, as the "
                             "kernel)", notes)
    if isinstance(controller, VSOFC):
        if controller.switching != "tanh":
            raise ControllerError(
                f"controller = {controller.name}: switching = {controller.switching!r} has no "
                f"linearisation (sign(S) has infinite gain at S = 0: a relay, not a linear "
                f"law); linear analysis covers switching = 'tanh' (linearised about S = 0), "
                f"PID and LTI controllers; use switching = 'tanh' to analyse its smooth "
                f"version")
        c = controller
        w_star = c.d_star / c.lam0
        k = (c.H * w_star + c.delta_bar + c.eta) / (1.0 - c.delta_B)
        g = k * c.beta / b_hat
        D = np.array([[-g * c.lam, -g]])
        desc = (f"VSOFC tanh law linearised about S = 0: a PD on the output error, "
                f"kp = k beta lam / b_hat = {g * c.lam:.6g} N m/rad, kd = k beta / b_hat = "
                f"{g:.6g} N m s/rad (k = {k:.6g}, beta = {c.beta:g}, b_hat = {b_hat:.6g})")
        notes = common + (
            "the bounding filter w enters as k(w) tanh(beta S): its first-order effect at S = 0 "
            "is zero (tanh(0) = 0; |S| is not differentiable there but appears only multiplied "
            f"by tanh(beta S)); k is taken at w* = d_star / lam0 = {w_star:g}",
            "valid while |beta S| << 1 (the boundary layer |S| < 1 / beta = "
            f"{1 / c.beta:.3g} rad/s); outside it the law saturates at k / b_hat")
        if not c.compensator:
            return Linearisation(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), D,
                                 0.0 if continuous else dt, desc, notes)
        Cg = np.array([[(k * c.beta - c.sigma) / b_hat]])
        Ag = np.array([[-c.sigma]]) if continuous else np.array([[math.exp(-c.sigma * dt)]])
        notes += ("the saturation compensator: gamma' = -sigma gamma + b_hat (T - u_c) is not "
                  "driven while the wheel is not saturated (gamma stays 0): a decoupled "
                  f"closed-loop pole at s = -sigma = {-c.sigma:g}; its action in saturation is "
                  "not analysed",)
        return Linearisation(Ag, np.zeros((1, 2)), Cg, D, 0.0 if continuous else dt,
                             desc + "; with the compensator state gamma", notes)
    if isinstance(controller, LTIController):
        sel = np.eye(2) if controller.inputs == "angle_rate" else np.array([[1.0, 0.0]])
        notes = common
        if continuous:
            ss = controller._ss
            if not (ss.dt == 0 or ss.dt is None):
                raise ControllerError(
                    f"controller = {controller.name}: its system is discrete (dt = {ss.dt!r} "
                    f"s), it has no continuous-time form; analyse it in discrete time (drop "
                    f"--continuous / continuous=True)")
            A, B, C, D = (np.array(getattr(ss, n), dtype=float) for n in "ABCD")
            desc = f"LTI controller {controller.name!r}, as designed (continuous)"
            if controller.method == "tustin":
                notes = notes + ("the run uses its Tustin discretisation; the discrete "
                                 "analysis is the loop the engine runs",)
        else:
            A, B, C, D = controller.discrete(dt)
            desc = (f"LTI controller {controller.name!r}, as the kernel runs it (discretised "
                    f"at dt = {dt:g} s by {controller.method!r} or given discrete)")
        # v = -sel y (e = theta_m - theta): the feedback part is K = -K_sys sel
        return Linearisation(A, -B @ sel, C, -D @ sel, 0.0 if continuous else dt, desc, notes)
    raise ControllerError(
        f"controller = {_short(controller)}: no linearisation known to flexslew.analysis; linear "
        f"analysis covers PIDAntiWindup, VSOFC with switching = 'tanh' and LTIController "
        f"(a python-control system); give the law as an LTIController to analyse it")


# --------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------
def _plant(plant, dt: float, continuous: bool, actuator):
    """``(A, B, C)``: torque command ``u_c`` -> ``[theta, theta']``, with the actuator lag."""
    if continuous:
        A, B, C, _ = plant.state_space()
    else:
        from .discretise import modal_zoh
        z = modal_zoh(plant, dt)           # the kernel's own plant step, block-diagonal
        nb = z.Phi.shape[0]
        A = np.zeros((2 * nb, 2 * nb))
        for b in range(nb):
            A[2 * b:2 * b + 2, 2 * b:2 * b + 2] = z.Phi[b].reshape(2, 2)
        B = z.Gam[:, None].copy()
        C = np.vstack([z.Cth, z.Crt])
    lag = 0.0 if actuator is None else float(actuator.lag)
    if lag > 0.0:                         # T = lag filter of u_c, in series before the plant
        if continuous:
            Aa, Ba, Ca, Da = -1.0 / lag, 1.0 / lag, 1.0, 0.0
        else:                             # the kernel: T_k = a T_{k-1} + (1 - a) u_k
            a = math.exp(-dt / lag)
            Aa, Ba, Ca, Da = a, 1.0 - a, a, 1.0 - a
        n = A.shape[0]
        A2 = np.zeros((n + 1, n + 1))
        A2[:n, :n] = A
        A2[:n, n:] = B * Ca
        A2[n, n] = Aa
        B2 = np.vstack([B * Da, [[Ba]]])
        C2 = np.hstack([C, np.zeros((2, 1))])
        A, B, C = A2, B2, C2
    return A, B, C


def _closed(Ag, Bg, Cg, lin: Linearisation, g: float) -> np.ndarray:
    """The closed-loop state matrix with the loop gain scaled by ``g`` at the torque input."""
    n, m = Ag.shape[0], lin.A.shape[0]
    A = np.zeros((n + m, n + m))
    A[:n, :n] = Ag + g * (Bg @ lin.D @ Cg)
    A[:n, n:] = g * (Bg @ lin.C)
    A[n:, :n] = lin.B @ Cg
    A[n:, n:] = lin.A
    return A


def _to_s(z: np.ndarray, dt: float) -> np.ndarray:
    if dt == 0:
        return np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(z, dtype=complex)) / dt


def _response(AL, BL, CL, omega, dt):
    """``L(z)`` (or ``L(j omega)``) on ``omega``, by batched solves (chunked)."""
    n = AL.shape[0]
    out = np.empty(omega.size, dtype=complex)
    pts = np.exp(1j * omega * dt) if dt > 0 else 1j * omega
    eye = np.eye(n)
    for i in range(0, omega.size, 2048):
        p = pts[i:i + 2048]
        M = p[:, None, None] * eye - AL
        x = np.linalg.solve(M, np.broadcast_to(BL, (p.size, n, 1)))
        out[i:i + 2048] = (CL @ x)[:, 0, 0]
    return out


def _grid(w_lo, w_hi, centres, zetas):
    decades = math.log10(w_hi / w_lo)
    parts = [np.logspace(math.log10(w_lo), math.log10(w_hi),
                         max(2, int(decades * GRID_PER_DECADE)))]
    offs = np.logspace(-9, -0.5, 120)
    for w, z in zip(centres, zetas):        # dense near each lightly damped pole
        parts.append(w * (1 + offs))
        parts.append(w * (1 - offs))
        parts.append(w * (1 + np.linspace(-20, 20, 81) * max(z, 1e-9)))
    g = np.unique(np.concatenate(parts))
    return g[(g >= w_lo) & (g <= w_hi)]


def _crossings(f, omega, values, accept):
    """Roots of ``f`` between grid points where ``values`` changes sign, refined by brentq."""
    from scipy.optimize import brentq
    out = []
    s = np.sign(values)
    for i in np.flatnonzero(s[:-1] * s[1:] < 0):
        try:
            w = brentq(f, omega[i], omega[i + 1], xtol=1e-14, rtol=1e-13, maxiter=200)
        except (ValueError, RuntimeError):  # pragma: no cover - sign change already checked
            continue
        if accept(w):
            out.append(w)
    return out


def analyse(controller, plant, *, dt: float, continuous: bool = False,
            actuator=None) -> Analysis:
    """Margins, closed-loop poles, per-mode damping and stability of the loop.

    Parameters
    ----------
    controller : PIDAntiWindup, VSOFC (switching 'tanh') or LTIController
    plant : FlexibleSpacecraft
        The plant in the loop (for a scenario: its nominal plant).
    dt : float
        The run's sample period, s: the discrete loop (the plant's exact ZOH), and the LTI
        controller's discretisation.
    continuous : bool, default False
        Analyse the continuous-time loop (no sampling) instead.
    actuator : Actuator, optional
        Its first-order lag, if any, is in the loop; saturation and rate limit are not.

    Returns
    -------
    Analysis
        Margins of ``L = -K G`` at the torque input (upper and lower gain margins as factors,
        phase margin in degrees, each with its frequency in rad/s), the closed-loop poles, the
        damping each flexible mode reaches, and ``stable`` (every pole inside the unit circle,
        or in the open left half-plane).
    """
    from .model import FlexibleSpacecraft
    if not isinstance(plant, FlexibleSpacecraft):
        raise SimulationError(f"plant = {_short(plant)}: must be a FlexibleSpacecraft")
    if not isinstance(continuous, bool):
        raise SimulationError(f"continuous = {_short(continuous)}: must be True or False")
    control = _control()
    lin = linearise(controller, plant, dt=dt, continuous=continuous)
    tdt = lin.dt
    Ag, Bg, Cg = _plant(plant, float(dt), continuous, actuator)
    n, m = Ag.shape[0], lin.A.shape[0]
    # L = -K G: states [x_g, x_k]; its closed loop 1/(1 + L) is _closed(..., 1)
    AL = _closed(Ag, Bg, Cg, lin, 0.0)
    BL = np.vstack([Bg, np.zeros((m, 1))])
    CL = -np.hstack([lin.D @ Cg, lin.C])
    loop = control.ss(AL, BL, CL, np.zeros((1, 1)), tdt)
    Acl = _closed(Ag, Bg, Cg, lin, 1.0)
    poles = np.linalg.eigvals(Acl)
    poles_s = _to_s(poles, tdt)
    stable = bool(np.all(np.abs(poles) < 1.0)) if tdt > 0 else bool(np.all(poles.real < 0))

    # --- flexible modes: continuation of each open-loop elastic pole to the closed loop -----
    from scipy.optimize import linear_sum_assignment
    ev_g = np.linalg.eigvals(Ag)
    cur = np.concatenate([ev_g, np.linalg.eigvals(lin.A)]) if m else ev_g
    s_g = _to_s(ev_g, tdt)
    nm = plant.n_modes
    elastic = np.argsort(-s_g.imag)[:nm]
    elastic = elastic[np.argsort(s_g[elastic].imag)]
    track = np.arange(cur.size)
    for g in np.linspace(0.0, 1.0, CONTINUATION_STEPS + 1)[1:]:
        new = np.linalg.eigvals(_closed(Ag, Bg, Cg, lin, g))
        scale = np.maximum(np.abs(cur), 1e-6 * np.abs(cur).max() + 1e-300)[:, None]
        _, col = linear_sum_assignment(np.abs(cur[:, None] - new[None, :]) / scale)
        cur = new[col]
    modes = []
    for i, j in enumerate(elastic):
        so, sc = s_g[j], _to_s(cur[j:j + 1], tdt)[0]
        if sc.imag < 0:
            sc = sc.conjugate()
        modes.append(ModeDamping(i + 1, abs(so), -so.real / abs(so), abs(sc), -sc.real / abs(sc)))

    # --- margins on a dense grid, crossings refined on the exact response -----------------
    nz = [abs(s) for s in np.concatenate([s_g, poles_s]) if abs(s) > 0 and np.isfinite(abs(s))]
    w_lo = min(1e-3, 1e-2 * min(nz)) if nz else 1e-3
    w_hi = math.pi / tdt if tdt > 0 else 100.0 * max(nz + [1.0])
    cen = [abs(s) for s in s_g[elastic]]
    zet = [max(-s.real / abs(s), 0.0) for s in s_g[elastic]]
    omega = _grid(w_lo, w_hi, cen, zet)
    resp = _response(AL, BL, CL, omega, tdt)

    def L(w):
        return _response(AL, BL, CL, np.array([w]), tdt)[0]

    with np.errstate(divide="ignore"):
        gains = _crossings(lambda w: math.log(abs(L(w))), omega, np.log(np.abs(resp)),
                           lambda w: abs(abs(L(w)) - 1.0) < 1e-6)
    phases = _crossings(lambda w: L(w).imag, omega, resp.imag,
                        lambda w: L(w).real < 0 and abs(L(w).imag) <= 1e-6 * abs(L(w)))
    gain_x = tuple(Crossing(w, _wrap180(math.degrees(np.angle(L(w))) + 180.0)) for w in gains)
    if tdt > 0 and resp[-1].real < 0:           # at Nyquist L(-1) is real: a phase crossover
        phases.append(float(omega[-1]))
    phase_x = tuple(Crossing(w, 1.0 / abs(L(w))) for w in phases)
    up = [c for c in phase_x if c.value > 1.0]
    lo = [c for c in phase_x if c.value < 1.0]
    gm = min(up, key=lambda c: c.value) if up else None
    lgm = max(lo, key=lambda c: c.value) if lo else None
    pm = min(gain_x, key=lambda c: abs(c.value)) if gain_x else None
    d = np.abs(1.0 + resp)
    k = int(np.argmin(d))
    notes = lin.notes + (("the loop is unstable: the margins describe its frequency response, "
                          "not a distance to instability",) if not stable else ())
    if actuator is not None and actuator.lag > 0:
        notes += (f"the actuator lag ({actuator.lag:g} s) is in the loop",)
    return Analysis(
        controller=getattr(controller, "name", type(controller).__name__),
        linearisation=lin, dt=tdt, loop=loop, poles=poles, poles_s=poles_s, stable=stable,
        gain_margin=gm.value if gm else math.inf,
        gain_margin_frequency=gm.frequency if gm else math.nan,
        lower_gain_margin=lgm.value if lgm else math.nan,
        lower_gain_margin_frequency=lgm.frequency if lgm else math.nan,
        phase_margin_deg=pm.value if pm else math.inf,
        phase_margin_frequency=pm.frequency if pm else math.nan,
        stability_margin=float(d[k]), stability_margin_frequency=float(omega[k]),
        gain_crossings=gain_x, phase_crossings=phase_x, modes=tuple(modes), notes=notes,
        omega=omega, response=resp)


def _wrap180(x: float) -> float:
    """``x`` in degrees wrapped into ``(-180, 180]``."""
    y = math.fmod(x + 180.0, 360.0)
    if y <= 0:
        y += 360.0
    return y - 180.0


def analyse_scenario(name_or_path, *, continuous: bool = False) -> Analysis:
    """:func:`analyse` of a scenario's nominal plant and controller at its ``dt`` (and with its
    actuator's lag). A scenario that does not load raises its ``ScenarioError``."""
    from .scenario import load_scenario
    spec = load_scenario(name_or_path).build()
    try:
        return analyse(spec.controller, spec.plant, dt=spec.dt, continuous=continuous,
                       actuator=spec.actuator)
    except ControllerError as exc:
        raise ControllerError(f"scenario {spec.name or name_or_path}: [controller]: {exc}"
                              ) from None


# --------------------------------------------------------------------------------------------
# Figure
# --------------------------------------------------------------------------------------------
def plot_analysis(analysis: Analysis, path=None, *, title: str | None = None, dpi: int = 90):
    """Bode (magnitude, phase) and Nyquist (near -1) of the loop, margins marked.

    Written through :class:`flexslew._outdir.OutputDir` when ``path`` is given (the format from
    its suffix). Returns the Matplotlib figure (Agg, no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    a = analysis
    w, r = a.omega, a.response
    fig = Figure(figsize=(11, 6.5))
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 2, width_ratios=(1.4, 1), left=0.07, right=0.98, top=0.9,
                          bottom=0.09, hspace=0.12, wspace=0.22)
    axm = fig.add_subplot(gs[0, 0])
    axp = fig.add_subplot(gs[1, 0], sharex=axm)
    axn = fig.add_subplot(gs[:, 1])
    with np.errstate(divide="ignore"):
        axm.semilogx(w, 20 * np.log10(np.abs(r)), lw=1)
    ph = np.degrees(np.unwrap(np.angle(r)))
    ph -= 360.0 * math.ceil(ph[0] / 360.0)       # the lowest frequency's phase in (-360, 0]
    axp.semilogx(w, ph, lw=1)
    axm.axhline(0.0, color="0.5", lw=0.7, ls="--")
    axp.axhline(-180.0, color="0.5", lw=0.7, ls="--")
    for c in a.gain_crossings:
        axm.axvline(c.frequency, color="tab:green", lw=0.7, alpha=0.7)
    for c in a.phase_crossings:
        axp.axvline(c.frequency, color="tab:red", lw=0.7, alpha=0.7)
    axm.set_ylabel("|L| (dB)")
    axp.set_ylabel("phase of L (deg)")
    axp.set_xlabel("frequency (rad/s)")
    axm.tick_params(labelbottom=False)
    for ax in (axm, axp):
        ax.grid(True, which="both", alpha=0.3)
    axn.plot(r.real, r.imag, lw=1, color="tab:blue", label="L, omega > 0")
    axn.plot(r.real, -r.imag, lw=0.7, color="tab:blue", ls=":", label="omega < 0")
    t = np.linspace(0, 2 * np.pi, 200)
    axn.plot(np.cos(t), np.sin(t), color="0.6", lw=0.6)
    axn.plot([-1], [0], "r+", ms=12, mew=2)
    axn.set_xlim(-3, 1.5)
    axn.set_ylim(-2.5, 2.5)
    axn.set_aspect("equal")
    axn.set_xlabel("Re L")
    axn.set_ylabel("Im L")
    axn.grid(True, alpha=0.3)
    axn.legend(loc="lower right", fontsize=8)
    kind = "continuous" if a.dt == 0 else f"discrete, dt = {a.dt:g} s"
    gm = "inf" if not math.isfinite(a.gain_margin) else f"{a.gain_margin_db:.3g} dB"
    head = title or a.controller
    fig.suptitle(f"{head} ({kind}): {'stable' if a.stable else 'UNSTABLE'}, GM {gm}, "
                 f"PM {a.phase_margin_deg:.3g} deg at {a.phase_margin_frequency:.3g} rad/s",
                 fontsize=10)
    if path is not None:
        from pathlib import Path

        from ._outdir import OutputDir
        from .plotting import check_image_name
        p = Path(path)
        check_image_name(p.name, what=str(p))
        OutputDir(p.parent, what="--plot directory").write_figure(p.name, fig, dpi=dpi)
    return fig
