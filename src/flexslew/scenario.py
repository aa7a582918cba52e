"""Scenario files: TOML, validated with pydantic, and the run they describe (``RunSpec``).

A scenario is one TOML file (read with :mod:`tomllib`) that names everything a slew needs: the
plant, the nominal design model, the reference, the shaper, the controller, the actuator, the
disturbance, the uncertainty, the sensors, ``dt_s``, ``duration_s`` and ``seed``. Every key is
typed and carries its unit in its name or in its documentation (``flexslew scenarios show NAME
--resolved`` prints them all with their units). An unknown key, a wrong type or an out-of-range
value is a :class:`~flexslew.errors.ScenarioError` naming the file, the key path
(``controller.lamda``) and the reason, with the nearest valid key for a typo.

The paper's seven cases ship as package data (``flexslew/scenarios/*.toml``); they state only
what distinguishes them (controller type, compensator, switching law, shaper): the gains are the
controller dataclasses' defaults, shared across the cases as in the paper.

``RunSpec`` is the stable interface between a scenario and the engine / the campaign.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import tomllib
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from .controllers import VSOFC, PIDAntiWindup
from .controllers import LTIController
from .disturbance import KINDS as DISTURBANCE_KINDS
from .disturbance import Disturbance
from .errors import FlexslewError, ScenarioError
from .model import FlexibleSpacecraft
from .reference import MIN_TARGET, ReferenceModel
from .uncertainty import Uncertainty
from ._validate import _short, control_characters
from .actuator import Actuator, Sensors

__all__ = ["RunSpec", "Scenario", "metric_values", "load_scenario", "list_scenarios",
           "scenario_names",
           "scenario_path", "shipped_text", "dumps_toml", "PAPER_CASES", "DESIGN_MODES"]

#: The paper's cases, in the order of its figures (the tanh variant last).
PAPER_CASES = ("pid-awc", "pid-awc-is", "vsofc", "vsofc-is", "vsofc-sc", "vsofc-sc-is",
               "vsofc-sc-is-tanh")
#: ``shaper.modes`` value: ZVDD on nominal design mode 1, convolved with ZV on each further one.
DESIGN_MODES = "design modes"


@dataclass(frozen=True)
class RunSpec:
    """Everything one simulation needs, as library objects (built from a scenario)."""

    plant: FlexibleSpacecraft
    controller: object
    reference: ReferenceModel = field(default_factory=ReferenceModel)
    shaper: object = None
    actuator: Actuator = field(default_factory=Actuator)
    disturbance: Disturbance = field(default_factory=Disturbance)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    sensors: Sensors = field(default_factory=Sensors)
    duration: float = 60.0
    dt: float = 1e-3
    seed: int = 0
    name: str = ""
    command: object = None             # a flexslew.command.Command; None: the step
    command_mode: str = "auto"         # engine.COMMAND_MODES
    residual_after: float | None = None
    active: object = None              # a flexslew.active.ActiveDamping ([active]); None: none

    def simulate(self):
        from .engine import simulate
        return simulate(self.plant, self.controller, reference=self.reference,
                        shaper=self.shaper, duration=self.duration, dt=self.dt,
                        actuator=self.actuator, disturbance=self.disturbance,
                        uncertainty=self.uncertainty, sensors=self.sensors, seed=self.seed,
                        residual_after=self.residual_after, command=self.command,
                        command_mode=self.command_mode, active=self.active)

    def replace(self, **changes) -> "RunSpec":
        return replace(self, **changes)


def metric_values(result, spec=None) -> dict:
    """Today's ten metrics of ``result`` (measured against the manoeuvre's hold angle: NaN
    settling, overshoot and pointing RMS for a scan that ends at 0) and every registered metric
    the ``[metrics]`` parameters ``spec`` (a ``MetricSpec``; ``Scenario.metric_spec``) or the
    run's command make computable (``MetricSpec.keys``)."""
    from .metrics import METRIC_KEYS, MetricSpec, compute_metrics
    spec = spec if spec is not None else MetricSpec({})
    man = result._manoeuvre()
    hold = 0.0 if man.final is None else float(man.final)
    out = compute_metrics(result.theta, result.torque, result.energy, result.dt, hold,
                          result.actuator.limits, result.residual_after)
    extra = tuple(k for k in spec.keys() if k not in METRIC_KEYS)
    out.update(spec.compute(result, extra))
    return out


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------
def _default(cls, name):
    """The default of a dataclass field: the library's value is the scenario's default."""
    for f in fields(cls):
        if f.name == name:
            return f.default if f.default is not MISSING else f.default_factory()
    raise AttributeError(name)


_REF_TARGET_DEG = round(math.degrees(_default(ReferenceModel, "target")), 10)


class _Section(BaseModel):
    # strict: no "false" -> True, no 1 -> true, no "0.5" -> 0.5, no bool as a number;
    # allow_inf_nan=False: every float of a scenario is finite (TOML has nan and inf literals).
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


#: Smallest vibration tolerance (the EI designs' root finding does not converge below about
#: 1e-8; 1e-6 is a 0.0001 % residual, far below any requirement).
MIN_VTOL = 1e-6
#: Largest slew a scenario may ask for, deg (ten turns; beyond, the angle errors lose their
#: meaning long before they overflow).
MAX_TARGET_DEG = 3600.0
#: TOML 1.0 integers are 64-bit signed; a longer one is refused (not rounded, not wrapped).
INT64 = (-2**63, 2**63 - 1)


FloatOrList = Union[float, list[float]]


class PlantSection(_Section):
    """``[plant]``: the nominal plant (the controller, reference and shaper are designed on it;
    the true plant is this one perturbed by ``[uncertainty]``)."""

    model: Literal["paper", "appendage", "explicit"] = Field(
        "paper", description='"paper": the paper\'s 5 frequencies with the project\'s J and '
        'couplings (docs/model.md); "appendage": assumed modes of the SPEC Sec. 1 hub + two '
        'uniform beams (the alternative reading); "explicit": J, coupling, frequencies below')
    n_modes: int | None = Field(None, ge=1, le=20, description="elastic modes simulated; "
                                "unset: the number of frequencies given (model = "
                                '"explicit"), else 5 (the paper\'s)')
    damping: FloatOrList = Field(0.004, description="modal damping ratio(s) in [0, 1), "
                                 "one for all modes or one per mode")
    J: float | None = Field(None, gt=0, description='total inertia, kg m^2 (model = "explicit")')
    coupling: list[float] | None = Field(None, description="rigid-elastic couplings delta, "
                                         'sqrt(kg) m (model = "explicit")')
    frequencies: list[float] | None = Field(None, description="constrained (cantilever) "
                                            'frequencies, rad/s (model = "explicit")')


class NominalSection(_Section):
    """``[nominal]``: the design model, the leading modes of the nominal plant."""

    design_modes: int = Field(2, ge=1, le=20, description="modes 1..n of the nominal plant "
                              "the designs see: the reference model's modes (unless "
                              "reference.n_modes is set) and the 'design modes' shaper; "
                              "unset: 2, or every mode of a plant with fewer")


class ReferenceSection(_Section):
    """``[reference]``: the reference model (SPEC Sec. 3)."""

    target_deg: float = Field(_REF_TARGET_DEG, ge=-MAX_TARGET_DEG, le=MAX_TARGET_DEG,
                              description="slew angle, deg (paper: 60), non-zero, at most "
                              "ten turns either way")
    bandwidth: float = Field(_default(ReferenceModel, "bandwidth"), gt=0,
                             description="natural frequency of the reference law, rad/s")
    damping: float = Field(_default(ReferenceModel, "damping"), gt=0,
                           description="damping ratio of the reference law")
    n_modes: int | None = Field(None, ge=0, le=20, description="flexible modes kept in the "
                                "reference; unset: nominal.design_modes")
    rigid: bool = Field(_default(ReferenceModel, "rigid"), description="rigid-body reference "
                        "J theta_m'' = T_m instead of the flexible one (SPEC Sec. 3)")
    kp: float | None = Field(None, gt=0, description="explicit law gain, N m/rad "
                             "(overrides bandwidth)")
    kd: float | None = Field(None, gt=0, description="explicit law gain, N m s/rad "
                             "(overrides damping)")


class ShaperSection(_Section):
    """``[shaper]``: the input shaper(s) applied to the step command (SPEC Sec. 2)."""

    modes: list[str] | Literal["design modes", "none"] = Field(
        "none", description='"TYPE:OMEGA[:ZETA]" strings (OMEGA in rad/s), convolved; '
        '"design modes": ZVDD on nominal mode 1 * ZV on mode 2 (the paper\'s); "none"')
    vtol: float = Field(0.05, ge=MIN_VTOL, lt=1, description="vibration tolerance of the EI "
                        "and robust designs, in [1e-6, 1)")
    freq_error: float = Field(0.1, ge=0, lt=1, description='relative frequency error the '
                              '"robust:OMEGA[:ZETA]" designs must cover, in [0, 1)')
    design_frequencies: Literal["constrained", "unconstrained", "closed-loop"] = Field(
        "constrained", description='frequencies "design modes" uses: "constrained" (the '
        "plant's cantilever frequencies, the paper's reading), \"unconstrained\" (free-free, "
        'plant.unconstrained_modes()) or "closed-loop" (the elastic poles of the nominal '
        "plant under the reference law kp, kd)")


def _pid_field(name, desc, **kw):
    return Field(_default(PIDAntiWindup, name), description=desc, **kw)


def _vs_field(name, desc, **kw):
    return Field(_default(VSOFC, name), description=desc, **kw)


_TUNE_DOC = ("derive the gains not given here (and reference.bandwidth, if not given) from "
             "the plant, the actuator, the slew and the disturbance bound: flexslew.tuning.tune "
             "(docs/scenarios.md)")


class PIDSection(_Section):
    """``[controller]`` with ``type = "pid"``: PID + back-calculation anti-windup (Sec. 4.1)."""

    type: Literal["pid"]
    tune: bool = Field(False, description=_TUNE_DOC)
    kp: float = _pid_field("kp", "proportional gain, N m/rad", ge=0)
    ki: float = _pid_field("ki", "integral gain, N m/(rad s)", ge=0)
    kd: float = _pid_field("kd", "derivative gain on the measured rate, N m s/rad", ge=0)
    tracking_time: float = _pid_field("tracking_time", "anti-windup time constant, s", gt=0)
    anti_windup: bool = _pid_field("anti_windup", "back-calculation on (false: plain PID)")

    def build(self):
        return PIDAntiWindup(**self.model_dump(exclude={"type", "tune"}))


class VSOFCSection(_Section):
    """``[controller]`` with ``type = "vsofc"``: sliding-mode output feedback (Secs. 3.2-3.3)."""

    type: Literal["vsofc"]
    tune: bool = Field(False, description=_TUNE_DOC)
    lam: float = _vs_field("lam", "sliding slope lambda (Eq. 23), 1/s", gt=0)
    lam0: float = _vs_field("lam0", "bounding-filter pole lambda_0 (Eq. 28), 1/s", gt=0)
    a: float = _vs_field("a", "bounding-filter gain on |S| (Eq. 28)", ge=0)
    d_star: float = _vs_field("d_star", "bounding-filter input d* (Eq. 28)", ge=0)
    H: float = _vs_field("H", "gain on the bound w (Eq. 30)", ge=0)
    Pi: float = _vs_field("Pi", "gain on |S| (Eq. 30), 1/s", ge=0)
    delta_bar: float = _vs_field("delta_bar", "bound on the lumped perturbation (Eq. 30), "
                                 "rad/s^2", ge=0)
    eta: float = _vs_field("eta", "reaching margin (Eq. 30), rad/s^2", gt=0)
    delta_B: float = _vs_field("delta_B", "input-gain uncertainty bound, in [0, 1) (Eq. 39)",
                               ge=0, lt=1)
    switching: Literal["sign", "tanh", "sat"] = _vs_field(
        "switching", '"sign" (Eqs. 30, 41b), "tanh" (chattering reduction, Eqs. 45-46) or '
        '"sat" (boundary layer sat(S/phi), docs/controllers.md)')
    beta: float = _vs_field("beta", "slope of tanh(beta .) (Eq. 45), s/rad", gt=0)
    phi: float = _vs_field("phi", "boundary-layer width of sat(S/phi), rad/s", gt=0)
    compensator: bool = _vs_field("compensator", "saturation compensator gamma (Eqs. 41-42)")
    sigma: float = _vs_field("sigma", "compensator pole (Eq. 41c), 1/s", gt=0)
    w0: float = _vs_field("w0", "initial bound w(0)", ge=0)
    feedforward: bool = _vs_field("feedforward", "feed the reference torque forward "
                                  "(Eq. 10's u_r)")

    def build(self):
        return VSOFC(**self.model_dump(exclude={"type", "tune"}))


Matrix = list[list[float]]


class LTISection(_Section):
    """``[controller]`` with ``type = "lti"``: a linear controller on the hub-angle (and rate)
    error, given as a transfer function (``num``, ``den``) or a state space (``A``, ``B``,
    ``C``, ``D``), continuous time, discretised at ``dt_s`` (``LTIController``)."""

    type: Literal["lti"]
    num: list[float] | list[list[float]] | None = Field(
        None, description="transfer-function numerator, highest power first: one polynomial "
        "(on e) or two (on [e, e'], sharing den)")
    den: list[float] | None = Field(None, description="transfer-function denominator, highest "
                                    "power first")
    A: Matrix | None = Field(None, description="state-space A (n x n); with B, C, D")
    B: Matrix | None = Field(None, description="state-space B (n x inputs)")
    C: Matrix | None = Field(None, description="state-space C (1 x n)")
    D: Matrix | None = Field(None, description="state-space D (1 x inputs); alone: a static "
                             "gain")
    inputs: Literal["angle_rate", "angle"] | None = Field(
        None, description='"angle_rate": v = [e, e\'] (2 inputs), "angle": v = e (1 input); '
        "unset: from the system's inputs")
    discretisation: Literal["zoh", "tustin"] = Field("zoh", description="how the continuous "
                                                     "system is discretised at dt_s")
    feedforward: bool = Field(True, description="add the reference torque T_m")
    anti_windup: bool = Field(False, description="conditional integration while the wheel "
                              "limits the torque")
    label: str = Field("LTI", description="name in legends")

    def system(self):
        """The python-control system of this section; any malformed matrix or polynomial (ragged,
        empty, of mismatched dimensions) is a ScenarioError naming the section."""
        try:
            return self._system()
        except FlexslewError:
            raise
        except (ValueError, TypeError, ArithmeticError) as exc:   # numpy, SciPy, python-control
            raise ScenarioError(f"the system is not valid ({type(exc).__name__}: "
                                f"{str(exc)[:200]}); check the shapes: num/den polynomials, or "
                                f"A (n x n), B (n x inputs), C (1 x n), D (1 x inputs)") from None

    def _system(self):
        from .controllers.lti import _control
        control = _control()
        tf = self.num is not None or self.den is not None
        ss = any(getattr(self, k) is not None for k in "ABCD")
        if tf and ss:
            raise ScenarioError("num/den and A/B/C/D are both given: give a transfer function "
                                "or a state space, not both")
        if tf:
            if self.num is None or self.den is None:
                raise ScenarioError(f"{'den' if self.den is None else 'num'} is missing: a "
                                    f"transfer function needs num and den")
            if not self.den or not any(self.den):
                raise ScenarioError("den = [...]: must have a non-zero coefficient")
            nums = self.num if self.num and isinstance(self.num[0], list) else [self.num]
            if len(nums) not in (1, 2) or not all(nums):
                raise ScenarioError("num: give one polynomial (on e) or two (on [e, e'])")
            def order(c):                  # degree after leading zeros
                c = list(c)
                while c and c[0] == 0:
                    c.pop(0)
                return len(c) - 1
            for i, n in enumerate(nums):
                if order(n) > order(self.den):
                    raise ScenarioError(
                        f"num{'' if len(nums) == 1 else f'[{i}]'} has degree {order(n)} above "
                        f"den's {order(self.den)}: the controller is not proper (a pure "
                        f"derivative cannot be run); use inputs [e, e'] for derivative action "
                        f"or add a pole")
            if len(nums) == 1:
                return control.tf(list(nums[0]), list(self.den))
            # two inputs sharing one denominator: realise the single-input, two-output dual with
            # SciPy's tf2ss and transpose it (python-control's MIMO tf -> ss needs Slycot)
            from scipy.signal import tf2ss
            den = list(self.den)
            while den and den[0] == 0:
                den.pop(0)
            stripped = []
            for n in nums:
                n = list(n)
                while len(n) > 1 and n[0] == 0:
                    n.pop(0)
                stripped.append(n)
            m = len(den)
            padded = [[0.0] * (m - len(n)) + n for n in stripped]
            A, B, C, D = tf2ss(padded, den)
            return control.ss(A.T, C.T, B.T, D.T)
        if not ss:
            raise ScenarioError("the system is missing: give num and den, or A, B, C, D (or D "
                                "alone, a static gain)")
        if self.D is None:
            raise ScenarioError("D is missing: a state space needs D (use zeros)")
        if self.A is None and self.B is None and self.C is None:
            return control.ss([], [], [], np.array(self.D, dtype=float))
        missing = [k for k in "ABC" if getattr(self, k) is None]
        if missing:
            raise ScenarioError(f"{missing[0]} is missing: give A, B, C and D")
        try:
            mats = [np.array(getattr(self, k), dtype=float) for k in "ABCD"]
        except ValueError:
            raise ScenarioError("A, B, C, D: every row of a matrix must have the same length"
                                ) from None
        try:
            return control.ss(*mats)
        except ValueError as exc:
            raise ScenarioError(f"A, B, C, D: inconsistent shapes {[m.shape for m in mats]} "
                                f"({exc}); A n x n, B n x inputs, C 1 x n, D 1 x inputs"
                                ) from None

    def build(self):
        sys_ = self.system()
        inputs = self.inputs or ("angle_rate" if sys_.ninputs == 2 else "angle")
        try:
            return LTIController(sys_, inputs=inputs, method=self.discretisation,
                                 feedforward=self.feedforward, anti_windup=self.anti_windup,
                                 label=self.label)
        except (ValueError, np.linalg.LinAlgError) as exc:
            if isinstance(exc, FlexslewError):
                raise
            raise ScenarioError(f"the system cannot be realised by python-control "
                                f"({' '.join(str(exc).split())}); check num/den or A, B, C, D"
                                ) from None


ControllerSection = Annotated[Union[PIDSection, VSOFCSection, LTISection],
                              Field(discriminator="type")]
#: Hand-written sections of the shipped controllers; any other registered kind gets one made
#: from its dataclass fields (:func:`_controller_sections`).
_BUILTIN_CONTROLLERS = {"pid": PIDSection, "vsofc": VSOFCSection, "lti": LTISection}
_GENERATED: dict = {}


def _generated_section(kind: str, cls):
    """A ``[controller]`` section for a registered controller class from its dataclass fields
    (scalars only: float, int, bool, str), or a reason string when it cannot have one."""
    import typing
    from pydantic import create_model
    if kind in _GENERATED:
        return _GENERATED[kind]
    hints = typing.get_type_hints(cls)
    spec = {"type": (Literal[kind], ...)}
    for f in fields(cls):
        if not f.init:
            continue
        t = hints.get(f.name, Any)
        if t not in (float, int, bool, str):
            out = (f"its parameter {f.name} ({getattr(t, '__name__', t)}) is not a number, "
                   f"a boolean or a string, so it cannot be given in a scenario file; build "
                   f"it in Python")
            _GENERATED[kind] = out
            return out
        if f.default is not MISSING:
            d = f.default
        elif f.default_factory is not MISSING:
            d = f.default_factory()
        else:
            d = ...
        ann = float if t is float else t
        spec[f.name] = (ann, Field(d, description=f"{cls.__name__}.{f.name}"))

    def build(self):
        return cls(**self.model_dump(exclude={"type"}))

    section = create_model(f"{cls.__name__}Section", __base__=_Section, **spec)
    section.build = build
    section.__doc__ = (f'``[controller]`` with ``type = "{kind}"``: {cls.__name__} '
                       f"(registered controller; parameters from its dataclass fields).")
    _GENERATED[kind] = section
    return section


def _controller_sections() -> dict:
    """``{kind: section class or reason}`` for every registered controller."""
    from .controllers import REGISTRY
    out = {}
    for kind, cls in REGISTRY.items():
        out[kind] = _BUILTIN_CONTROLLERS.get(kind) or _generated_section(kind, cls)
    return out


class ActuatorSection(_Section):
    """``[actuator]``: the torque actuator (paper Sec. 4: saturated at 0.5 N m)."""

    torque_limit_Nm: float = Field(_default(Actuator, "torque_limit"), gt=0,
                                   description="symmetric torque limit, N m")
    u_min_Nm: float | None = Field(None, lt=0, description="lower limit, N m; unset: "
                                   "-torque_limit_Nm")
    lag_s: float = Field(_default(Actuator, "lag"), ge=0,
                         description="first-order wheel time constant, s (0: none)")
    rate_limit_Nm_s: float = Field(_default(Actuator, "rate_limit"), ge=0,
                                   description="torque rate limit, N m/s (0: none)")

    def build(self):
        return Actuator(torque_limit=self.torque_limit_Nm, u_min=self.u_min_Nm,
                        lag=self.lag_s, rate_limit=self.rate_limit_Nm_s)


class DisturbanceSection(_Section):
    """``[disturbance]``: the disturbance torque (paper Eq. 48: 0.1 N(0,1) N m, seeded)."""

    kind: Literal["gaussian", "none", "constant", "sinusoid"] = Field(
        _default(Disturbance, "kind"), description="gaussian: amplitude N(0,1) i.i.d., "
        "held hold_s; constant; sinusoid; none")
    amplitude_Nm: float = Field(_default(Disturbance, "amplitude"), ge=0,
                                description="d_max of Eq. 48 (std of the gaussian), N m")
    hold_s: float | None = Field(None, gt=0, description="hold period of each gaussian draw, "
                                 "s; unset: one controller sample")
    frequency_rad_s: float = Field(_default(Disturbance, "frequency"), ge=0,
                                   description="sinusoid frequency, rad/s")
    phase_rad: float = Field(_default(Disturbance, "phase"), description="sinusoid phase, rad")

    def build(self):
        return Disturbance(kind=self.kind, amplitude=self.amplitude_Nm, hold=self.hold_s,
                           frequency=self.frequency_rad_s, phase=self.phase_rad)


assert set(DISTURBANCE_KINDS) == {"gaussian", "none", "constant", "sinusoid"}


class UncertaintySection(_Section):
    """``[uncertainty]``: true plant against nominal, input gain D_B(t) (Eqs. 17-18, 47).

    Defaults: the library's ``Uncertainty()``, none (``D_B = 0``, true plant = nominal). The
    paper's cases state the project's reading of the paper, ``D_B(t) = 0.5 sin(4 t)``, in their
    files (docs/reproduction.md).
    """

    frequency_scale: FloatOrList = Field(1.0, description="true / nominal frequency, one for "
                                         "all modes or one per mode (Eq. 47)")
    damping_scale: FloatOrList = Field(1.0, description="true / nominal damping ratio")
    J_scale: float = Field(1.0, gt=0, description="true / nominal inertia")
    coupling_scale: FloatOrList = Field(1.0, description="true / nominal couplings")
    input_gain: float = Field(_default(Uncertainty, "input_gain"), gt=-1, lt=1,
                              description="constant part of D_B (Eq. 18: B = B_m (1 + D_B))")
    input_gain_amplitude: float = Field(_default(Uncertainty, "input_gain_amplitude"), ge=0, lt=1,
                                        description="amplitude of the sinusoidal part of D_B")
    input_gain_frequency_rad_s: float = Field(_default(Uncertainty, "input_gain_frequency"), ge=0,
                                              description="frequency of D_B's sinusoid, rad/s")

    def build(self):
        return Uncertainty(frequency_scale=self.frequency_scale,
                           damping_scale=self.damping_scale, J_scale=self.J_scale,
                           coupling_scale=self.coupling_scale, input_gain=self.input_gain,
                           input_gain_amplitude=self.input_gain_amplitude,
                           input_gain_frequency=self.input_gain_frequency_rad_s)


class SensorsSection(_Section):
    """``[sensors]``: hub angle and rate measurement noise (paper: perfect)."""

    theta_noise_rad: float = Field(0.0, ge=0, description="angle noise std per sample, rad")
    rate_noise_rad_s: float = Field(0.0, ge=0, description="rate noise std per sample, rad/s")

    def build(self):
        return Sensors(theta_noise=self.theta_noise_rad, rate_noise=self.rate_noise_rad_s)


#: ``[command]`` types -> (the keys each takes besides type and mode, the required ones).
_SIZING = ("duration_s", "max_accel_deg_s2", "torque_Nm", "margin")
COMMAND_TYPES = {
    "step": (("angle_deg",), ("angle_deg",)),
    "scurve": (("angle_deg", "max_rate_deg_s", "max_jerk_deg_s3") + _SIZING, ("angle_deg",)),
    "bangbang": (("angle_deg",) + _SIZING, ("angle_deg",)),
    "versine": (("angle_deg", "max_rate_deg_s") + _SIZING, ("angle_deg",)),
    "cycloidal": (("angle_deg", "max_rate_deg_s") + _SIZING, ("angle_deg",)),
    "sine_scan": (("amplitude_deg", "frequency_rad_s", "cycles", "duration_s", "ramp_s"),
                  ("amplitude_deg", "frequency_rad_s")),
    "raster_scan": (("amplitude_deg", "rate_deg_s", "turn_time_s", "passes"),
                    ("amplitude_deg", "rate_deg_s", "turn_time_s")),
    "profile": (("file", "interpolation"), ("file",)),
}
#: Largest profile file read, bytes.
MAX_PROFILE_BYTES = 16 << 20


class CommandSection(_Section):
    """``[command]``: the manoeuvre, what the spacecraft is asked to do (docs/manoeuvres.md).

    Unset: the step to ``reference.target_deg``. Angles in degrees; the plant starts at rest at
    0, so every command starts there (scans are about the initial attitude)."""

    type: Literal["step", "scurve", "bangbang", "versine", "cycloidal", "sine_scan",
                  "raster_scan", "profile"] = Field(
        description='"step" (through the reference model), the rest-to-rest profiles '
        '"scurve" (jerk-limited bang-coast-bang), "bangbang" (minimum time), "versine", '
        '"cycloidal", the zero-net "sine_scan" and "raster_scan", or "profile" (a CSV file)')
    mode: Literal["auto", "reference_model", "direct"] = Field(
        "auto", description='"reference_model": the command drives the reference model; '
        '"direct": it is the reference itself, with torque feedforward J theta_d\'\'; "auto": '
        'the reference model for a step, direct otherwise')
    angle_deg: float | None = Field(None, ge=-MAX_TARGET_DEG, le=MAX_TARGET_DEG,
                                    description="slew angle, deg (rest-to-rest types and step)")
    duration_s: float | None = Field(None, gt=0, description="manoeuvre time, s: sizes a "
                                     "rest-to-rest profile (instead of the limits) or a "
                                     "sine_scan's length (instead of cycles)")
    max_rate_deg_s: float | None = Field(None, gt=0, description="rate limit, deg/s (unset: "
                                         "none)")
    max_accel_deg_s2: float | None = Field(None, gt=0, description="acceleration limit, "
                                           "deg/s^2 (unset: margin * torque_Nm / J)")
    max_jerk_deg_s3: float | None = Field(None, gt=0, description="jerk limit of the scurve, "
                                          "deg/s^3 (unset: none, bang-coast-bang)")
    torque_Nm: float | None = Field(None, gt=0, description="torque the profile is sized for, "
                                    "N m (unset: the actuator's limit)")
    margin: float | None = Field(None, gt=0, le=1, description="share of torque_Nm the "
                                 "profile may use, (0, 1] (unset: 0.8)")
    amplitude_deg: float | None = Field(None, gt=0, le=MAX_TARGET_DEG,
                                        description="scan amplitude, deg")
    frequency_rad_s: float | None = Field(None, gt=0, description="sine_scan frequency, "
                                          "rad/s")
    cycles: float | None = Field(None, gt=0, description="sine_scan length in periods "
                                 "(unset with no duration_s: 1)")
    ramp_s: float | None = Field(None, gt=0, description="sine_scan envelope rise and fall, "
                                 "s (unset: one period)")
    rate_deg_s: float | None = Field(None, gt=0, description="raster_scan sweep rate, deg/s")
    turn_time_s: float | None = Field(None, gt=0, description="raster_scan turnaround time, s")
    passes: int | None = Field(None, ge=2, le=10_000, description="raster_scan sweeps (>= 2)")
    file: str | None = Field(None, min_length=1, max_length=4096, description="profile CSV "
                             "file (docs/manoeuvres.md), relative to the scenario file and "
                             "inside its directory tree")
    interpolation: Literal["hermite", "spline-clamped", "spline-not-a-knot",
                           "spline-natural"] | None = Field(
        None, description="profile interpolation (unset: hermite with a rate column, else "
        "spline-clamped)")

    def build(self, plant: FlexibleSpacecraft, torque_limit: float, base_dir: Path | None):
        """The Command (SI inside: degrees converted here), or _KeyProblem naming the key."""
        from . import command as C

        allowed, required = COMMAND_TYPES[self.type]
        given = {k for k in type(self).model_fields
                 if k not in ("type", "mode") and getattr(self, k) is not None}
        for k in sorted(given - set(allowed)):
            raise _KeyProblem(f"command.{k}", f"= {_show(getattr(self, k))}: a "
                              f"{json.dumps(self.type)} command does not take it; its keys: "
                              f"{', '.join(allowed)}")
        for k in required:
            if k not in given:
                raise _KeyProblem(f"command.{k}", f"missing: a {json.dumps(self.type)} command "
                                  f"needs {', '.join(required)}")
        rad = math.radians
        if self.type == "profile":
            return _read_profile(self.file, self.interpolation, base_dir)
        if self.type == "sine_scan":
            if self.cycles is not None and self.duration_s is not None:
                raise _KeyProblem("command.cycles", "and command.duration_s both given: give "
                                  "one (the scan's length)")
            cycles = 1.0 if self.cycles is None and self.duration_s is None else self.cycles
            with _keyed("command", "sine_scan: "):
                return C.SineScan(rad(self.amplitude_deg), self.frequency_rad_s,
                                  cycles=cycles, duration=self.duration_s, ramp=self.ramp_s)
        if self.type == "raster_scan":
            with _keyed("command", "raster_scan: "):
                return C.RasterScan(rad(self.amplitude_deg), rad(self.rate_deg_s),
                                    self.turn_time_s, passes=2 if self.passes is None
                                    else self.passes)
        A = rad(self.angle_deg)
        if self.type == "step":
            return C.Step(A)
        cls = {"scurve": C.SCurve, "bangbang": C.BangBang, "versine": C.Versine,
               "cycloidal": C.Cycloidal}[self.type]
        limits = [k for k in ("max_rate_deg_s", "max_accel_deg_s2", "max_jerk_deg_s3",
                              "torque_Nm", "margin") if k in given]
        if self.duration_s is not None:
            if limits:
                raise _KeyProblem(f"command.{limits[0]}", f"and command.duration_s both given: "
                                  f"a profile is sized by its duration or by its limits, not "
                                  f"both; remove one")
            with _keyed("command.duration_s"):
                return cls.for_duration(A, self.duration_s)
        extra = {}
        if self.max_rate_deg_s is not None:
            extra["max_rate"] = rad(self.max_rate_deg_s)
        if self.max_jerk_deg_s3 is not None:
            extra["max_jerk"] = rad(self.max_jerk_deg_s3)
        with _keyed("command"):
            if self.max_accel_deg_s2 is not None:
                for k in ("torque_Nm", "margin"):
                    if k in given:
                        raise _KeyProblem(f"command.{k}", "and command.max_accel_deg_s2 both "
                                          "given: the acceleration limit is max_accel_deg_s2, "
                                          "or margin * torque_Nm / J; give one")
                return cls.from_limits(A, rad(self.max_accel_deg_s2), **extra)
            u = torque_limit if self.torque_Nm is None else self.torque_Nm
            m = C.DEFAULT_MARGIN if self.margin is None else self.margin
            return cls.from_torque(A, u, plant.J, margin=m, **extra)


def _read_profile(file: str, interpolation, base_dir: Path | None):
    """``Profile.from_csv`` of ``file`` resolved against the scenario's directory, refused if
    it leaves that directory tree (``..``, an absolute path, a symlink pointing out)."""
    from .command import Profile

    base = Path.cwd() if base_dir is None else Path(base_dir)
    rel = Path(file)
    if rel.is_absolute() or "\0" in file:
        raise _KeyProblem("command.file", f"= {_show(file)}: must be a path relative to the "
                          f"scenario file's directory ({base}); copy the CSV next to it")
    try:
        root = base.resolve(strict=True)
        full = (root / rel).resolve(strict=True)
    except (OSError, RuntimeError) as exc:
        raise _KeyProblem("command.file", f"= {_show(file)}: cannot be read from {base} "
                          f"({getattr(exc, 'strerror', None) or exc}); give an existing CSV "
                          f"file relative to the scenario file") from None
    if not full.is_relative_to(root):
        raise _KeyProblem("command.file", f"= {_show(file)}: resolves to {full}, outside the "
                          f"scenario's directory tree {root} (a '..' or a symbolic link "
                          f"pointing out); a scenario may only read files beside or below it")
    if not full.is_file():
        raise _KeyProblem("command.file", f"= {_show(file)}: {full} is not a regular file")
    if full.stat().st_size > MAX_PROFILE_BYTES:
        raise _KeyProblem("command.file", f"= {_show(file)}: larger than "
                          f"{MAX_PROFILE_BYTES >> 20} MiB; is this the right file?")
    try:
        return Profile.from_csv(full, interpolation=interpolation)
    except FlexslewError as exc:
        raise _KeyProblem("command.file", f"= {_show(file)}: {exc}") from None


_SECTIONS = {"plant": PlantSection, "nominal": NominalSection, "reference": ReferenceSection,
             "shaper": ShaperSection, "controller": None, "actuator": ActuatorSection,
             "disturbance": DisturbanceSection, "uncertainty": UncertaintySection,
             "sensors": SensorsSection, "command": CommandSection}


class Scenario(_Section):
    """One validated scenario. Load with :func:`load_scenario`; run with ``build().simulate()``.

    Top-level keys: ``description``, ``dt_s``, ``duration_s``, ``seed``; sections ``[plant]``,
    ``[nominal]``, ``[reference]``, ``[shaper]``, ``[controller]`` (required, with ``type``),
    ``[actuator]``, ``[disturbance]``, ``[uncertainty]``, ``[sensors]``, ``[command]`` (the
    manoeuvre; unset: the step), ``[metrics]`` (metric parameters) and an optional raw
    ``[campaign]`` table (validated by :mod:`flexslew.campaign`, passed through here).
    """

    description: str = Field("", description="one line, shown by `flexslew scenarios`")
    dt_s: float = Field(1e-3, gt=0, description="controller sample period, s (paper: 1 kHz)")
    duration_s: float = Field(60.0, gt=0, description="simulated time, s (a multiple of dt_s)")
    seed: int = Field(0, ge=0, le=INT64[1], description="seed of every random draw "
                      "(disturbance, noise), 0 .. 2^63 - 1")
    plant: PlantSection = Field(default_factory=PlantSection)
    nominal: NominalSection = Field(default_factory=NominalSection)
    reference: ReferenceSection = Field(default_factory=ReferenceSection)
    shaper: ShaperSection = Field(default_factory=ShaperSection)
    controller: ControllerSection
    actuator: ActuatorSection = Field(default_factory=ActuatorSection)
    disturbance: DisturbanceSection = Field(default_factory=DisturbanceSection)
    uncertainty: UncertaintySection = Field(default_factory=UncertaintySection)
    sensors: SensorsSection = Field(default_factory=SensorsSection)
    command: CommandSection | None = Field(None, description="the manoeuvre (unset: the step "
                                           "to reference.target_deg)")
    metrics: dict[str, Any] | None = Field(None, description="metric parameters: "
                                           "tolerance_deg, window_start_s, window_end_s, "
                                           "residual_after_s, ... (docs/metrics.md)")
    campaign: dict[str, Any] | None = Field(None, description="raw campaign table, validated "
                                            "by flexslew.campaign")
    active: dict[str, Any] | None = Field(None, description="appendage patches and their law, "
                                          "validated by flexslew.active.scenario")

    _name: str = PrivateAttr("")
    _source: str = PrivateAttr("<dict>")
    _plant: Any = PrivateAttr(None)
    _shaper: Any = PrivateAttr(None)
    _command: Any = PrivateAttr(None)
    _metrics: Any = PrivateAttr(None)
    _base_dir: Any = PrivateAttr(None)
    _derived: frozenset = PrivateAttr(frozenset())
    _active: Any = PrivateAttr(None)

    # -- identity ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The case name (the file's stem)."""
        return self._name

    @property
    def source(self) -> str:
        """The file the scenario was read from (``<dict>`` when built from data)."""
        return self._source

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, *, source: str = "<dict>", name: str = "",
                  base_dir=None) -> "Scenario":
        """Validate plain data (a parsed TOML document); errors are ``ScenarioError``.

        ``base_dir``: the directory a ``[command]`` profile ``file`` is read from (and must stay
        in); default the directory of ``source`` if it is a file, else the current directory.
        """
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: a scenario must be a TOML table, got "
                                f"{type(data).__name__}")
        if data.get("kind") == "three-axis":
            raise ScenarioError(f"{source}: a three-axis scenario (kind = \"three-axis\"); "
                                f"{_SINGLE_AXIS_ONLY}")
        problems = control_characters(data) or _unknown_keys(data) or _big_ints(data)
        derived = frozenset()
        if not problems:
            got = _command_angle(data)
            if isinstance(got, tuple):
                data, derived = got
            else:
                problems = got
        if not problems:
            problems = _tuned(data, source)
            if isinstance(problems, tuple):
                (data, more), problems = problems, []
                derived = derived | more
        if not problems:
            try:
                sc = _scenario_model(cls).model_validate(data)
            except ValidationError as exc:
                seen = {}
                for e in exc.errors():     # a union reports each alternative: keep the first
                    path, reason = _describe(e)
                    seen.setdefault(path, reason)
                problems = list(seen.items())
        if problems:
            raise _error(source, problems)
        sc._source, sc._name = str(source), name or Path(str(source)).stem
        sc._derived = derived
        if base_dir is None:
            try:
                src = Path(str(source))
                base_dir = src.parent if src.is_file() else None
            except (OSError, ValueError):
                base_dir = None
        sc._base_dir = base_dir
        sc._check()
        return sc

    def updated(self, changes: dict) -> "Scenario":
        """A new scenario with ``changes`` (nested dict, e.g. ``{"reference": {"rigid": True}}``)
        merged into this one's resolved data, validated again."""
        data = self.to_data()
        for sec, key in self._derived:       # derived by tune = true: derived again
            data.get(sec, {}).pop(key, None)
        data = _merge(data, changes)
        return Scenario.from_dict(data, source=self.source, name=self.name,
                                  base_dir=self._base_dir)

    def _check(self):
        """Cross-key checks and the library constructors' own validation, with key paths.

        Everything a run builds from the scenario is built (or dry-run on a few samples) here,
        so that a value the library cannot use is refused at load with its key path, not in
        the middle of a run: the plant and the true plant are discretised at ``dt_s``, the
        shaper is realised on the grid, the reference law is evaluated, the disturbance's hold
        is checked against the grid.
        """
        src = self.source
        with _section(src, "plant", _PLANT_KEYS):
            plant = _build_plant(self.plant)
        n = plant.n_modes
        if self.nominal.design_modes > n:
            if "design_modes" in self.nominal.model_fields_set:
                raise _error(src, [("nominal.design_modes", f"= {self.nominal.design_modes}: "
                                    f"the plant has only {n} modes; choose 1..{n}")])
            # the default (2) on a plant with fewer modes: all of them (a 1-mode plant needed
            # a [nominal] section for a key it never wrote)
            object.__setattr__(self, "nominal",
                               self.nominal.model_copy(update={"design_modes": n}))
        nref = self.reference_modes
        if nref > n:
            raise _error(src, [("reference.n_modes", f"= {nref}: the plant has only {n} modes; "
                                f"choose 0..{n}")])
        for key in ("frequency_scale", "damping_scale", "coupling_scale"):
            v = getattr(self.uncertainty, key)
            if isinstance(v, list) and len(v) not in (1, n):
                raise _error(src, [(f"uncertainty.{key}", f"has {len(v)} entries; give one "
                                    f"number or one per mode ({n})")])
        dt, duration = float(self.dt_s), float(self.duration_s)
        steps = duration / dt
        from .engine import MAX_STEPS
        if not steps <= MAX_STEPS:
            raise _error(src, [("duration_s", f"= {duration!r} at dt_s = {dt!r} is {steps:.3g} "
                                f"samples: more than the {MAX_STEPS} a run may hold in memory; "
                                f"shorten duration_s or use a coarser dt_s")])
        if not (math.isfinite(steps) and steps >= 0.5
                and abs(round(steps) * dt - duration) <= 1e-9 * max(1.0, duration)):
            k = max(1, round(steps)) if math.isfinite(steps) else 1
            raise _error(src, [("duration_s", f"not a multiple of dt_s = {dt!r} "
                                f"(duration_s = {duration!r}); choose duration_s = {k * dt:g} "
                                f"or another dt_s")])
        from .engine import steps_for
        with _section(src, "duration_s", {}):
            steps = steps_for(duration, dt)
        hold = self.disturbance.hold_s
        if hold is not None:
            if hold > duration * (1 + 1e-9):
                raise _error(src, [("disturbance.hold_s", f"= {hold!r}: longer than the run "
                                    f"(duration_s = {duration!r}); at most duration_s (one "
                                    f"draw for the whole run)")])
            per = round(hold / dt)
            if per < 1 or abs(per * dt - hold) > 1e-9 * max(hold, dt):
                raise _error(src, [("disturbance.hold_s", f"= {hold!r}: must be a positive "
                                    f"multiple of dt_s = {dt!r} (each draw is held a whole "
                                    f"number of samples)")])
        nyquist = math.pi / dt
        # a sinusoid that is there (a default frequency of one with no amplitude is not
        # refused; the engine checks the sinusoids a run or a campaign's sample has)
        for path, w, used in (("uncertainty.input_gain_frequency_rad_s",
                               self.uncertainty.input_gain_frequency_rad_s,
                               self.uncertainty.input_gain_amplitude != 0.0),
                              ("disturbance.frequency_rad_s", self.disturbance.frequency_rad_s,
                               self.disturbance.kind == "sinusoid")):
            if used and w >= nyquist:
                raise _error(src, [(path, f"= {w!r}: at or above the Nyquist frequency "
                                    f"pi / dt_s = {nyquist:.6g} rad/s of the sampled run; a "
                                    f"faster sinusoid is aliased, not simulated: give a lower "
                                    f"frequency or a smaller dt_s")])
        r = self.reference
        if r.bandwidth * dt >= math.pi:
            raise _error(src, [("reference.bandwidth", f"= {r.bandwidth!r}: at or above the "
                                f"Nyquist frequency pi / dt_s = {nyquist:.6g} rad/s; the "
                                f"reference law is sampled at dt_s (paper: 0.15 rad/s)")])
        if r.kp is not None and r.kp / plant.J * dt * dt >= math.pi ** 2:
            raise _error(src, [("reference.kp", f"= {r.kp!r}: sqrt(kp / J) is at or above the "
                                f"Nyquist frequency pi / dt_s = {nyquist:.6g} rad/s")])
        from .discretise import modal_zoh
        for key, names, where, build in (
                ("plant", _PLANT_KEYS, "plant.damping", lambda: plant),
                ("uncertainty", _UNCERTAINTY_KEYS, "uncertainty.damping_scale",
                 lambda: self.uncertainty.build().true_plant(plant))):
            with _section(src, key, names):
                try:
                    modal_zoh(build(), dt)
                except FlexslewError as exc:
                    if "too coarse" in str(exc):      # the sample period, not the plant
                        which = "" if key == "plant" else (" (for the true plant: "
                                                           "[uncertainty] scales the modes)")
                        raise _error(src, [("dt_s", f"= {dt!r}: {exc}{which}")]) from None
                    if "overdamped" not in str(exc):
                        raise
                    raise _error(src, [(where, f"{exc}; coupled to the hub, a damping ratio "
                                        f"close to 1 is overdamped: use one well below 1 "
                                        f"(paper: 0.004)")]) from None
        self._plant = plant
        try:
            gains = None
            if self.shaper.design_frequencies == "closed-loop":
                with _section(src, "reference", _REFERENCE_KEYS):
                    gains = self._reference().gains(plant)
            self._shaper = _build_shaper(self.shaper, plant, self.nominal.design_modes, dt,
                                         gains)
        except _KeyProblem as exc:
            raise _error(src, [exc.args]) from None
        keys = {"actuator": _ACTUATOR_KEYS, "disturbance": _DISTURBANCE_KEYS,
                "uncertainty": _UNCERTAINTY_KEYS, "sensors": _SENSOR_KEYS, "controller": {}}
        for key, names in keys.items():
            with _section(src, key, names):
                getattr(self, key).build()
        self._command = None
        if self.command is not None:
            a = self.actuator
            umax = min(a.torque_limit_Nm, -a.u_min_Nm if a.u_min_Nm is not None
                       else a.torque_limit_Nm)
            try:
                self._command = self.command.build(plant, umax, self._base_dir)
                from .engine import _check_command
                with _keyed("command.mode", f"= {json.dumps(self.command.mode)}: "):
                    _check_command(self._command, self.command.mode)
            except _KeyProblem as exc:
                raise _error(src, [exc.args]) from None
        from .metrics import parse_metrics_table
        try:
            self._metrics = parse_metrics_table(self.metrics, where="metrics")
        except ScenarioError as exc:
            raise ScenarioError(f"{src}: {exc}") from None
        ra = self._metrics.params.get("residual_after_s")
        if ra is not None and ra > duration:
            raise _error(src, [("metrics.residual_after_s", f"= {ra!r}: after the run's end "
                                f"(duration_s = {duration!r}); the residual window starts "
                                f"inside the run: choose at most duration_s")])
        t = self.reference.target_deg
        if t != 0.0 and abs(math.radians(t)) < MIN_TARGET:
            key = ("command.angle_deg" if ("reference", "target_deg") in self._derived
                   else "reference.target_deg")           # the key the user wrote
            raise _error(src, [(key, f"= {t!r}: below "
                                f"{math.degrees(MIN_TARGET):.3g} deg, too small a slew for its "
                                f"step metrics (the overshoot and the 2 % settling band are "
                                f"relative to it); give a larger slew angle")])
        with _section(src, "reference", _REFERENCE_KEYS):
            ref = self._reference()
            tr = ref.trajectory(plant, np.ones(3), dt)
            kp, kd = ref.gains(plant)
            bad = [k for k, v in (("kp", kp), ("kd", kd)) if not math.isfinite(v)]
            bad += [k for k, v in tr.items() if not np.all(np.isfinite(v))]
            if bad:
                raise ScenarioError(f"the reference law is not finite ({', '.join(bad)}): "
                                    f"bandwidth, damping, kp or kd is too large for dt_s = "
                                    f"{dt!r}; use a reference slower than the sample rate")
        if self.active is not None:          # [active]: flexslew/active/scenario.py
            from .active.scenario import parse_active
            self._active = parse_active(self.active, plant=plant, plant_model=self.plant.model,
                                        controller=self.controller.build(), dt=dt, source=src)

    # -- library objects --------------------------------------------------------------------
    @property
    def reference_modes(self) -> int:
        r = self.reference.n_modes
        return self.nominal.design_modes if r is None else r

    def _reference(self) -> ReferenceModel:
        r = self.reference
        return ReferenceModel.degrees(r.target_deg, bandwidth=r.bandwidth, damping=r.damping,
                                      n_modes=self.reference_modes, rigid=r.rigid, kp=r.kp,
                                      kd=r.kd)

    def build(self) -> RunSpec:
        """The run this scenario describes, as library objects."""
        if self._plant is None:        # constructed directly, not through from_dict
            self._check()
        ra = self._metrics.params.get("residual_after_s") if self._metrics else None
        return RunSpec(plant=self._plant, controller=self.controller.build(),
                       reference=self._reference(), shaper=self._shaper,
                       actuator=self.actuator.build(), disturbance=self.disturbance.build(),
                       uncertainty=self.uncertainty.build(), sensors=self.sensors.build(),
                       duration=float(self.duration_s), dt=float(self.dt_s),
                       seed=int(self.seed), name=self.name, command=self._command,
                       command_mode=self.command.mode if self.command is not None else "auto",
                       residual_after=ra,
                       active=None if self._active is None else self._active.damping)

    @property
    def metric_spec(self):
        """The validated ``[metrics]`` table (a ``MetricSpec``; empty without one)."""
        if self._metrics is None:
            self._check()
        return self._metrics

    def metric_values(self, result) -> dict:
        """:func:`metric_values` of ``result`` with this scenario's ``[metrics]``."""
        return metric_values(result, self.metric_spec)

    def simulate(self):
        """``self.build().simulate()``."""
        return self.build().simulate()

    @property
    def shaper_specs(self) -> list[str]:
        """The shaper as ``TYPE:OMEGA:ZETA`` strings (``"design modes"`` resolved)."""
        m = self.shaper.modes
        if m == "none":
            return []
        if m == DESIGN_MODES:
            if self._plant is None:
                self._check()
            gains = (self._reference().gains(self._plant)
                     if self.shaper.design_frequencies == "closed-loop" else None)
            return _design_mode_specs(self._plant, self.nominal.design_modes,
                                      self.shaper.design_frequencies, gains)
        return list(m)

    # -- output -----------------------------------------------------------------------------
    def to_data(self) -> dict:
        """Plain data with every default filled in (``None`` = unset keys left out)."""
        return _drop_none(self.model_dump())

    def resolved_toml(self, *, profile_file: str | None = None) -> str:
        """The scenario as TOML with every default filled in: ``simulate`` on it repeats the run
        exactly. Each key carries its unit/meaning as a comment. ``profile_file``: for a
        ``profile`` command, the file name to write instead of the original (the caller writes
        the profile's samples there, ``Profile.csv_text``, beside the resolved file)."""
        return _resolved_toml(self, profile_file)


_MODELS: dict = {}


def _scenario_model(base):
    """``base`` (``Scenario``), or a subclass of it whose ``[controller]`` union also holds the
    registered controllers that are not built in (a class registered after import)."""
    extra = {k: v for k, v in _controller_sections().items()
             if k not in _BUILTIN_CONTROLLERS and not isinstance(v, str)}
    if not extra or base is not Scenario:
        return base
    key = tuple(sorted(extra))
    if key not in _MODELS:
        from pydantic import create_model
        union = Union[tuple([PIDSection, VSOFCSection, LTISection] + list(extra.values()))]
        _MODELS[key] = create_model("Scenario", __base__=Scenario, controller=(
            Annotated[union, Field(discriminator="type")], ...))
    return _MODELS[key]


def _tuned(data: dict, source: str):
    """With ``[controller] tune = true``: ``(data with the derived gains and
    reference.bandwidth, reference.damping filled in where not given, the (section, key) pairs
    derived)``; else ``[]``. ``Scenario.updated`` derives those keys again.
    What is given is kept; the rest comes from :func:`flexslew.tuning.tune` on the validated
    plant, actuator, slew, disturbance and uncertainty."""
    ctrl = data.get("controller")
    if not (isinstance(ctrl, dict) and ctrl.get("tune") is True
            and ctrl.get("type") in ("pid", "vsofc")):
        return []
    try:
        sc = Scenario.model_validate(data)
    except ValidationError:
        return []                      # reported by the caller's validation, with key paths
    with _section(source, "plant", _PLANT_KEYS):
        plant = _build_plant(sc.plant)
    a, d, u = sc.actuator, sc.disturbance, sc.uncertainty
    umax = min(a.torque_limit_Nm, -a.u_min_Nm if a.u_min_Nm is not None else a.torque_limit_Nm)
    dmax = 0.0 if d.kind == "none" else d.amplitude_Nm
    from .tuning import tune
    try:
        t = tune(plant, torque_limit=umax, target=math.radians(sc.reference.target_deg),
                 disturbance_bound=dmax,
                 delta_B=abs(u.input_gain) + u.input_gain_amplitude)
    except FlexslewError as exc:
        raise _error(source, [("controller.tune", f"= true: cannot derive the gains: {exc}")]
                     ) from None
    out = dict(data)
    c = dict(ctrl)
    derived = set()
    for k, v in (t.pid if ctrl["type"] == "pid" else t.vsofc).items():
        if k not in c:
            c[k] = v
            derived.add(("controller", k))
    out["controller"] = c
    ref = dict(data.get("reference") or {})
    for key, law, v in (("bandwidth", "kp", t.bandwidth), ("damping", "kd", t.damping)):
        if law not in ref and key not in ref:
            ref[key] = v
            derived.add(("reference", key))
    out["reference"] = ref
    return out, frozenset(derived)


class _KeyProblem(Exception):
    """(key path, reason) of a problem found after pydantic validation."""


_ANGLE_TYPES = ("step", "scurve", "bangbang", "versine", "cycloidal")


def _command_angle(data: dict):
    """With a ``[command]`` that has an ``angle_deg``: ``(data with reference.target_deg =
    angle_deg, {("reference", "target_deg")})`` -- the slew angle is the command's, and the
    reference (and ``tune``) see it; an explicit, different ``reference.target_deg`` is a
    problem naming both. Else ``(data, frozenset())``; problems as a list."""
    cmd = data.get("command")
    if not (isinstance(cmd, dict) and cmd.get("type") in _ANGLE_TYPES):
        return data, frozenset()
    a = cmd.get("angle_deg")
    if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
        return data, frozenset()          # pydantic reports it
    ref = data.get("reference")
    if ref is not None and not isinstance(ref, dict):
        return data, frozenset()
    ref = dict(ref or {})
    if "target_deg" in ref:
        t = ref["target_deg"]
        if isinstance(t, (int, float)) and not isinstance(t, bool) and t != a:
            return [("reference.target_deg", f"= {_show(t)}: differs from command.angle_deg = "
                     f"{_show(a)}; with a [command] the slew angle is the command's: remove "
                     f"reference.target_deg or give the same angle")]
        return data, frozenset()
    ref["target_deg"] = a
    return {**data, "reference": ref}, frozenset({("reference", "target_deg")})


# The library's argument names -> the scenario's keys, per section: a library error
# "hold = 0.3: must be ..." becomes "disturbance.hold_s = 0.3: must be ...".
_PLANT_KEYS = {"damping": "damping", "J": "J", "coupling": "coupling",
               "frequencies": "frequencies", "n_modes": "n_modes"}
_REFERENCE_KEYS = {"target": "target_deg", "target_deg": "target_deg",
                   "bandwidth": "bandwidth", "damping": "damping", "n_modes": "n_modes",
                   "kp": "kp", "kd": "kd", "rigid": "rigid"}
_ACTUATOR_KEYS = {"torque_limit": "torque_limit_Nm", "u_min": "u_min_Nm", "lag": "lag_s",
                  "rate_limit": "rate_limit_Nm_s"}
_DISTURBANCE_KEYS = {"kind": "kind", "amplitude": "amplitude_Nm", "hold": "hold_s",
                     "frequency": "frequency_rad_s", "phase": "phase_rad"}
_UNCERTAINTY_KEYS = {"frequency_scale": "frequency_scale", "damping_scale": "damping_scale",
                     "damping": "damping_scale", "J_scale": "J_scale",
                     "coupling_scale": "coupling_scale", "input_gain": "input_gain",
                     "input_gain_amplitude": "input_gain_amplitude",
                     "input_gain_frequency": "input_gain_frequency_rad_s"}
_SENSOR_KEYS = {"theta_noise": "theta_noise_rad", "rate_noise": "rate_noise_rad_s"}
_LEAD = re.compile(r"^(?:disturbance )?([A-Za-z_][A-Za-z0-9_]*)(\[\d+\])?(?= =|:| must| is| has)")


class _section:
    """``with _section(src, "actuator", names):`` turns what the library raises while
    building a section into a ``ScenarioError`` naming the file and the key path.

    A ``FlexslewError`` whose message starts with a library argument (``hold = ...``) is
    re-keyed to the scenario's key (``disturbance.hold_s = ...``); any other is reported at
    the section. An arithmetic error (``OverflowError``, ``ZeroDivisionError``,
    ``FloatingPointError``) from values that passed the schema is an input problem too (a
    number too large for the library's arithmetic) and is reported the same way; every other
    exception is a bug and propagates.
    """

    def __init__(self, source, key, names):
        self.source, self.key, self.names = source, key, names

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is None or not isinstance(exc, (FlexslewError, ArithmeticError)):
            return False
        if isinstance(exc, ScenarioError) and str(exc).startswith(f"{self.source}: "):
            return False                               # already keyed
        if isinstance(exc, FlexslewError):
            msg = str(exc)
            m = _LEAD.match(msg)
            if m and m.group(1) in self.names:
                path = f"{self.key}.{self.names[m.group(1)]}{m.group(2) or ''}"
                rest = msg[m.end():]
                if rest.startswith((":", " =")):
                    rest = rest[1:].lstrip() if rest.startswith(":") else rest.lstrip()
                    raise _error(self.source, [(path, rest)]) from None
                msg = self.names[m.group(1)] + (m.group(2) or "") + rest
            raise _error(self.source, [(self.key, msg)]) from None
        raise _error(self.source, [(self.key, f"a value is too large for the arithmetic "
                                    f"({type(exc).__name__}: {exc}); use physically sized "
                                    f"values")]) from None


def _big_ints(data, path="") -> list[tuple[str, str]]:
    """Integers outside TOML's 64-bit range, anywhere (tomllib reads them; TOML 1.0 says a
    parser must refuse what it cannot represent losslessly)."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        p = f"{path}[{k}]" if isinstance(k, int) else (f"{path}.{k}" if path else str(k))
        if isinstance(v, int) and not isinstance(v, bool) and not INT64[0] <= v <= INT64[1]:
            out.append((p, f"= {_short(v)}: outside the 64-bit integer range of TOML "
                           f"(-2^63 .. 2^63 - 1)"))
        elif isinstance(v, (dict, list)):
            out += _big_ints(v, p)
    return out


# --------------------------------------------------------------------------------------------
# Building the plant and the shaper
# --------------------------------------------------------------------------------------------
def plant_modes(p: PlantSection) -> int:
    """``plant.n_modes`` resolved: as given, else the length of the explicit lists, else 5."""
    if p.n_modes is not None:
        return p.n_modes
    if p.model == "explicit":
        for key in ("frequencies", "coupling"):
            v = getattr(p, key)
            if v:
                return min(len(v), 20)
        if isinstance(p.damping, list) and p.damping:
            return len(p.damping)
    return 5


def _build_plant(p: PlantSection) -> FlexibleSpacecraft:
    p = p.model_copy(update={"n_modes": plant_modes(p)})
    explicit = {k: getattr(p, k) for k in ("J", "coupling", "frequencies")}
    if p.model != "explicit":
        given = [k for k, v in explicit.items() if v is not None]
        if given:
            raise ScenarioError(f"{given[0]} is given but model = {p.model!r} derives it; "
                                f"set model = \"explicit\" to give J, coupling and frequencies")
    damping = p.damping
    if p.model == "paper":
        if p.n_modes > 5:
            raise ScenarioError(f"n_modes = {p.n_modes}: the paper gives 5 modes, choose 1..5 "
                                f"(or model = \"appendage\" for more)")
        base = FlexibleSpacecraft.paper(p.n_modes)
        return FlexibleSpacecraft(base.J, base.coupling, base.frequencies, damping,
                                  name="paper")
    if p.model == "appendage":
        from .appendage import from_appendages, paper_appendage
        J_hub, appendage = paper_appendage()
        return from_appendages(J_hub, appendage, n_functions=max(8, p.n_modes),
                               n_modes=p.n_modes, damping=damping, name="appendage")
    missing = [k for k, v in explicit.items() if v is None]
    if missing:
        raise ScenarioError(f"{missing[0]} is required with model = \"explicit\" (give J in "
                            f"kg m^2, coupling in sqrt(kg) m, frequencies in rad/s)")
    if len(p.coupling) != p.n_modes:
        raise ScenarioError(f"coupling has {len(p.coupling)} entries but n_modes = "
                            f"{p.n_modes}; make them agree")
    return FlexibleSpacecraft(p.J, p.coupling, p.frequencies, damping, name="explicit")


def design_frequencies(plant: FlexibleSpacecraft, n: int, which: str = "constrained",
                       gains: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(omega, zeta)`` of the first ``n`` modes the "design modes" shaper is designed on.

    ``"constrained"``: the plant's (cantilever) frequencies and damping, the paper's reading;
    ``"unconstrained"``: the free-free frequencies (``plant.unconstrained_modes()``), with the
    constrained damping ratios; ``"closed-loop"``: the elastic poles ``p`` of the whole nominal
    plant under the reference law ``T = -kp theta - kd theta'`` (``gains = (kp, kd)``),
    ``omega = |p|``, ``zeta = -Re p / |p|``, the ``n`` slowest (the rigid-body pair of the law,
    the most damped oscillatory pole, left out).
    """
    if which == "constrained":
        return plant.frequencies[:n], plant.damping[:n]
    if which == "unconstrained":
        return plant.unconstrained_modes()[0][:n], plant.damping[:n]
    if gains is None:
        raise ScenarioError('design_frequencies = "closed-loop" needs the reference law gains')
    A, B, _, _ = plant.state_space()
    m = plant.n_modes
    K = np.zeros(A.shape[0])
    K[0], K[m + 1] = gains
    poles = np.linalg.eigvals(A - B @ K[None, :])
    el = poles[poles.imag > 1e-9 * np.abs(poles)]
    if el.size > m:                    # the rigid-body pair of an underdamped law: the most
        zr = -el.real / np.abs(el)     # damped one (the law's zeta_r against the modes' few %)
        el = np.delete(el, int(np.argmax(zr)))
    el = el[np.argsort(np.abs(el))]
    if el.size < n:
        raise ScenarioError(f"the reference loop has {el.size} oscillatory elastic poles, "
                            f"fewer than nominal.design_modes = {n}")
    w = np.abs(el[:n])
    return w, -el[:n].real / w


def _design_mode_specs(plant: FlexibleSpacecraft, n: int, which: str = "constrained",
                       gains: tuple | None = None) -> list[str]:
    w, z = design_frequencies(plant, n, which, gains)
    specs = [f"zvdd:{float(w[0])!r}:{float(z[0])!r}"]
    specs += [f"zv:{float(w[i])!r}:{float(z[i])!r}" for i in range(1, len(w))]
    return specs


def parse_specs(specs, *, vtol: float, freq_error: float = 0.1):
    """``shaping.parse`` plus ``"robust:OMEGA[:ZETA]"``: the robust design over
    ``OMEGA (1 +- freq_error)`` (``shaping.design_robust``), convolved in order."""
    from .errors import ShaperError
    from .shaping import design_robust, parse
    if isinstance(specs, str):
        specs = [specs]
    out = None
    for spec in specs:
        if isinstance(spec, str) and spec.strip().lower().startswith("robust:"):
            parts = spec.strip().split(":")
            if not 2 <= len(parts) <= 3:
                raise ShaperError(f"shaper spec {spec!r}: expected robust:OMEGA[:ZETA] "
                                  f"(OMEGA in rad/s)")
            from ._validate import as_float
            w = as_float(f"OMEGA in {spec!r}", parts[1], error=ShaperError, positive=True, text=True,
                         hint="give the mode frequency in rad/s")
            z = as_float(f"ZETA in {spec!r}", parts[2], error=ShaperError, text=True,
                         hint="give the damping ratio") if len(parts) == 3 else 0.0
            sh = design_robust(w, z, freq_error=freq_error, vtol=vtol).shaper
        else:
            sh = parse(spec, vtol=vtol)
        out = sh if out is None else out * sh
    if out is None:
        raise ShaperError("shaper spec: empty list; give at least one TYPE:OMEGA[:ZETA]")
    return out


def _build_shaper(s: ShaperSection, plant: FlexibleSpacecraft, design_modes: int,
                  dt: float | None = None, gains: tuple | None = None):
    """The shaper, designed and (with ``dt``) realised on the sample grid once, so that a
    shaper the run cannot realise is refused at load with its key path."""
    def parse(spec, vtol):
        return parse_specs(spec, vtol=vtol, freq_error=s.freq_error)
    if s.modes == "none":
        return None
    if s.modes == DESIGN_MODES:
        with _keyed("shaper.modes"):
            sh = parse(_design_mode_specs(plant, design_modes, s.design_frequencies, gains),
                       vtol=s.vtol)
            if dt is not None:
                sh.on_grid(dt)
        return sh
    if not s.modes:
        raise _KeyProblem("shaper.modes", 'is an empty list; give "TYPE:OMEGA[:ZETA]" strings, '
                          '"design modes" or "none"')
    for i, spec in enumerate(s.modes):
        with _keyed(f"shaper.modes[{i}]"):
            f = parse(spec, vtol=s.vtol)
            if dt is not None:
                f.on_grid(dt)
    with _keyed("shaper.modes"):
        sh = parse(list(s.modes), vtol=s.vtol)
        if dt is not None:
            sh.on_grid(dt)
    return sh


class _keyed:
    """Turn a library error (or an arithmetic one) inside the block into ``_KeyProblem``."""

    def __init__(self, path, prefix=""):
        self.path, self.prefix = path, prefix

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if isinstance(exc, FlexslewError):
            raise _KeyProblem(self.path, self.prefix + str(exc)) from None
        if isinstance(exc, ArithmeticError):
            raise _KeyProblem(self.path, f"{self.prefix}a value is too large for the "
                              f"arithmetic ({type(exc).__name__}: {exc})") from None
        return False


# --------------------------------------------------------------------------------------------
# Errors: file, key path, reason, nearest key
# --------------------------------------------------------------------------------------------
def _error(source, problems) -> ScenarioError:
    lines = [f"{source}: {path}{' ' if reason.startswith('= ') else ': '}{reason}"
             for path, reason in problems]
    return ScenarioError("\n".join(lines) if len(lines) > 1 else lines[0])


def _keys_of(model) -> list[str]:
    return list(model.model_fields)


def _unknown(path: str, key: str, valid: list[str]) -> tuple[str, str]:
    near = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    hint = f"did you mean {near[0]!r}? " if near else ""
    return (path, f"unknown key; {hint}valid keys here: {', '.join(valid)}")


def _unknown_keys(data: dict) -> list[tuple[str, str]]:
    """Unknown keys anywhere in the document, with the nearest valid one (before pydantic, so
    that a typo is reported as a typo and not as a missing or mistyped field)."""
    out = []
    top = _keys_of(Scenario)
    for key, value in data.items():
        if key not in top:
            out.append(_unknown(key, key, top))
            continue
        if key == "controller":
            if not isinstance(value, dict):
                continue
            t = value.get("type")
            if isinstance(t, str):
                secs = _controller_sections()
                if t not in secs:
                    from .controllers import get
                    try:
                        get(t)
                    except FlexslewError as exc:
                        out.append(("controller.type", f"= {json.dumps(t)}: "
                                    + str(exc).split(": ", 1)[1]))
                    continue
                if isinstance(secs[t], str):
                    out.append(("controller.type", f"= {json.dumps(t)}: {secs[t]}"))
                    continue
            cls = _controller_sections().get(t) if isinstance(t, str) else None
            if cls is None:
                continue  # pydantic reports the missing/invalid type
        else:
            cls = _SECTIONS.get(key)
        if cls is None or not isinstance(value, dict):
            continue
        valid = _keys_of(cls)
        for sub in value:
            if sub not in valid:
                path, reason = _unknown(f"{key}.{sub}", sub, valid)
                if sub in top:
                    reason = (f"unknown key; {sub!r} is a top-level key: move it above the first "
                              f"[table] (in TOML a key belongs to the table above it)")
                out.append((path, reason))
    modes = data.get("shaper", {}).get("modes") if isinstance(data.get("shaper"), dict) else None
    if isinstance(modes, str) and modes not in (DESIGN_MODES, "none"):
        near = difflib.get_close_matches(modes, [DESIGN_MODES, "none"], n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        out.append(("shaper.modes", f"= {json.dumps(modes)}: {hint}must be \"design modes\", "
                    f"\"none\" or a list of \"TYPE:OMEGA[:ZETA]\" strings, e.g. "
                    f"[\"zvdd:3.161:0.004\", \"zv:16.954:0.004\"]"))
    return out


_TAG = re.compile(r"[\[\]'(]|^(str|int|float|bool|list|dict|none)$|^function-")


def _describe(err: dict) -> tuple[str, str]:
    loc = list(err.get("loc", ()))
    if len(loc) >= 2 and loc[0] == "controller" and loc[1] in _controller_sections():
        del loc[1]
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif isinstance(part, str) and _TAG.search(part):
            continue
        else:
            path += ("." if path else "") + str(part)
    path = path or "scenario"
    kind = err.get("type", "")
    msg = err.get("msg", "")
    value = err.get("input", None)
    if kind == "missing":
        if path == "controller":
            return path, ('missing: a scenario must say its controller, e.g. [controller] '
                          'type = "vsofc" (or "pid")')
        if path == "controller.type":
            return path, (f"missing: give type = one of "
                          f"{', '.join(repr(k) for k in sorted(_controller_sections()))}")
        return path, "missing required key"
    if kind == "union_tag_invalid" or kind == "union_tag_not_found":
        return f"{path}.type", (f"= {json.dumps(err.get('ctx', {}).get('tag', value))}: must be "
                                f"one of {', '.join(repr(k) for k in sorted(_controller_sections()))}")
    shown = _show(value)
    if kind.endswith("_type") or kind in ("int_from_float", "float_parsing"):
        return path, f"= {shown}: wrong type, {msg[0].lower() + msg[1:]}"
    return path, f"= {shown}: {msg[0].lower() + msg[1:]}" if msg else f"= {shown}: invalid"


def _show(value) -> str:
    if isinstance(value, (dict, list)):
        try:
            s = json.dumps(value, default=str)
        except (RecursionError, ValueError):
            s = f"<a {'table' if isinstance(value, dict) else 'array'} nested too deep>"
        return s if len(s) < 60 else s[:57] + "..."
    if isinstance(value, int) and not isinstance(value, bool):
        return _short(value)
    if isinstance(value, str):
        s = json.dumps(value)
        return s if len(s) < 80 else s[:76] + '..."'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _drop_none(d):
    if isinstance(d, dict):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_drop_none(v) for v in d]
    return d


def _merge(base: dict, changes: dict) -> dict:
    out = dict(base)
    for k, v in changes.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "campaign":
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


# --------------------------------------------------------------------------------------------
# Loading and listing
# --------------------------------------------------------------------------------------------
def _scenario_dir():
    from importlib.resources import files
    return files("flexslew") / "scenarios"


def scenario_names() -> list[str]:
    """The shipped scenarios: the paper's cases in figure order, then any others by name."""
    names = sorted(p.name[:-5] for p in _scenario_dir().iterdir() if p.name.endswith(".toml"))
    return [n for n in PAPER_CASES if n in names] + [n for n in names if n not in PAPER_CASES]


#: what the single-axis loader says of a three-axis scenario
_SINGLE_AXIS_ONLY = ("this takes single-axis scenarios: load it with "
                     "flexslew.three_axis.scenario.load, or run it with flexslew simulate or "
                     "flexslew campaign")


def scenario_path(name: str):
    """The shipped file of ``name`` (a ``Traversable``), or ``ScenarioError`` with suggestions."""
    names = scenario_names()
    if name not in names:
        from .three_axis.scenario import scenario3_names
        if name in scenario3_names():
            raise ScenarioError(f"scenario {_short(name)}: a shipped three-axis scenario; "
                                f"{_SINGLE_AXIS_ONLY} (single-axis: {', '.join(names)})")
        near = difflib.get_close_matches(name, names, n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ScenarioError(f"scenario {_short(name)}: no such shipped scenario and no such file; "
                            f"{hint}shipped: {', '.join(names)} (or give a path to a .toml file)")
    return _scenario_dir() / f"{name}.toml"


_LONG_INT = re.compile(r"[0-9_]{4000,}")
_KEY_OF_LINE = re.compile(r"^\s*\[*\s*([^=\]]+?)\s*(?:=|\])")


def _where(text: str, pos: int | None) -> str:
    """`` (line N: key ...)`` of the line holding ``pos`` (for parser errors with no key)."""
    if pos is None:
        return ""
    start = text.rfind("\n", 0, pos) + 1
    line = text[start:text.find("\n", pos) if "\n" in text[pos:] else len(text)]
    m = _KEY_OF_LINE.match(line)
    key = f", key {m.group(1).strip().strip(chr(34) + chr(39))[:60]} =" if m else ""
    return f" (line {text.count(chr(10), 0, start) + 1}{key})"


def _deepest(text: str) -> int | None:
    """Position of the first array/table opened 100 levels deep (a rough scan)."""
    depth = 0
    for i, ch in enumerate(text):
        if ch in "[{":
            depth += 1
            if depth > 100:
                return i
        elif ch in "]}":
            depth -= 1
        elif ch == "\n":
            depth = 0 if depth < 0 else depth
    return None


def _read_toml(text: str, source: str) -> dict:
    """Parse TOML; every failure of the parser is a ``ScenarioError`` naming the file."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: not valid TOML for flexslew{_where(text, _deepest(text))}"
                            f": arrays or tables nested too deeply; a scenario needs at most "
                            f"two levels") from None
    except ValueError as exc:        # an integer longer than Python converts (4300 digits)
        m = _LONG_INT.search(text)
        raise ScenarioError(f"{source}: not valid TOML for flexslew"
                            f"{_where(text, m.start() if m else None)}: an integer literal "
                            f"is thousands of digits long ({exc}); TOML integers are 64-bit "
                            f"(-2^63 .. 2^63 - 1)") from None


def _decode(data: bytes, source: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ScenarioError(f"{source}: not UTF-8 text: byte {data[exc.start]:#04x} at offset "
                            f"{exc.start} (line {line}); TOML files are UTF-8, save it as "
                            f"UTF-8") from None


def load_scenario(name_or_path) -> Scenario:
    """Load and validate a scenario: a shipped name (``"vsofc-sc-is"``) or a path to a TOML file.

    Raises
    ------
    ScenarioError
        The file is missing, unreadable, not UTF-8, not TOML, or does not validate; the message
        names the file, the key path and the reason.
    """
    text = str(name_or_path)
    if not text or "\0" in text:
        raise ScenarioError(f"scenario {text!r}: not a file name; give a shipped name "
                            f"({', '.join(scenario_names())}) or a path to a .toml file")
    try:
        p = Path(text).expanduser()
    except RuntimeError:                 # "~user" with no such user / no home directory
        raise ScenarioError(f"scenario {_short(text)}: the home directory of "
                            f"{_short(text.split('/')[0])} cannot be determined (no such "
                            f"user?); give the path without ~") from None
    try:
        is_file = p.is_file()
        exists = is_file or p.exists()
    except OSError as exc:               # a name too long, a loop of links, ...
        raise ScenarioError(f"{_short(text)}: cannot read the scenario file: "
                            f"{exc.strerror or exc}") from None
    if is_file:
        try:
            with open(p, "rb") as fh:
                data = fh.read(_MAX_BYTES + 1)
        except OSError as exc:
            raise ScenarioError(f"{p}: cannot read the scenario file: {exc.strerror or exc}"
                                ) from None
        if len(data) > _MAX_BYTES:
            raise ScenarioError(f"{p}: larger than {_MAX_BYTES // 1024} KiB; a scenario file "
                                f"is a few hundred bytes of TOML: is this the right file?")
        return Scenario.from_dict(_read_toml(_decode(data, str(p)), str(p)), source=str(p),
                                  name=p.stem)
    if exists:
        shown = str(p) if str(p) == text else f"{_short(text)} ({p})"
        raise ScenarioError(f"{shown}: is not a regular file (a directory?); give a .toml "
                            f"file")
    if p.suffix == ".toml" or len(p.parts) > 1:
        raise ScenarioError(f"{_short(text)}: no such scenario file; give an existing .toml "
                            f"path or a shipped name ({', '.join(scenario_names())})")
    f = scenario_path(text)
    source = f"{name_or_path} (shipped: flexslew/scenarios/{name_or_path}.toml)"
    return Scenario.from_dict(_read_toml(f.read_text(encoding="utf-8"), source),
                              source=source, name=str(name_or_path),
                              base_dir=Path(str(f)).parent)


#: Largest scenario file read (a scenario is a few hundred bytes; this refuses /dev/zero).
_MAX_BYTES = 1 << 20


def shipped_text(name: str) -> str:
    """The shipped file of ``name``, verbatim (with its comments)."""
    return scenario_path(name).read_text(encoding="utf-8")


def list_scenarios() -> list[tuple[str, str]]:
    """``[(name, one-line description)]`` of the shipped scenarios."""
    out = []
    for n in scenario_names():
        data = _read_toml(scenario_path(n).read_text(encoding="utf-8"), n)
        lines = str(data.get("description", "")).strip().splitlines()
        out.append((n, lines[0].strip() if lines else ""))
    return out


# --------------------------------------------------------------------------------------------
# Writing TOML (a small writer: the resolved scenario and the raw campaign table)
# --------------------------------------------------------------------------------------------
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE.match(k) else _toml_str(k)


def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (list, tuple)):
        if any(isinstance(x, dict) for x in v):
            return "[" + ", ".join(_inline_table(x) if isinstance(x, dict) else _toml_value(x)
                                   for x in v) + "]"
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return _inline_table(v)
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _inline_table(d: dict) -> str:
    return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d.items()
                           if v is not None) + "}"


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps_toml(data: dict, *, comments: dict | None = None, _path: tuple = ()) -> str:
    """Write nested plain data as TOML (tables, arrays of tables, scalars, arrays).

    ``comments`` maps a dotted key path to a trailing comment (``"[path]"`` to a comment above
    a table's header). ``None`` values are left out (TOML has no null).
    """
    comments = comments or {}
    dotted = ".".join(_path)
    lines = []
    for k, v in data.items():
        if v is None or isinstance(v, dict) or _is_table_array(v):
            continue
        c = comments.get(f"{dotted}.{k}" if dotted else k)
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}" + (f"  # {c}" if c else ""))
    for k, v in data.items():
        path = _path + (str(k),)
        head = ".".join(_toml_key(p) for p in path)
        if isinstance(v, dict):
            c = comments.get(f"[{'.'.join(path)}]")
            lines += [""] + ([f"# {c}"] if c else []) + [f"[{head}]"]
            body = dumps_toml(v, comments=comments, _path=path)
            if body:
                lines.append(body)
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{head}]]"]
                body = dumps_toml(item, comments=comments, _path=path)
                if body:
                    lines.append(body)
    return "\n".join(lines).strip("\n")


def _field_comments(model_cls, prefix: str, comments: dict):
    for k, f in model_cls.model_fields.items():
        if f.description:
            comments[f"{prefix}{k}"] = f.description


_TABLE_DOC = {
    "plant": "the nominal plant; the true plant is it perturbed by [uncertainty]",
    "nominal": "the design model: the leading modes of the nominal plant",
    "reference": "the reference model (SPEC Sec. 3)",
    "shaper": "input shaper(s) on the step command (SPEC Sec. 2)",
    "controller": "the feedback law and its parameters (defaults: the library's dataclasses)",
    "actuator": "torque actuator (paper Sec. 4: +-0.5 N m)",
    "disturbance": "disturbance torque (paper Eq. 48: 0.1 N(0,1) N m, seeded)",
    "uncertainty": "true plant against nominal, input gain D_B(t) (Eqs. 17-18, 47)",
    "sensors": "hub angle and rate measurement noise (paper: perfect)",
    "command": "the manoeuvre (docs/manoeuvres.md); angles in deg",
}


def _resolved_toml(sc: Scenario, profile_file: str | None = None) -> str:
    if sc._plant is None:
        sc._check()
    data = sc.model_dump()
    if profile_file is not None and sc.command is not None and sc.command.type == "profile":
        data["command"]["file"] = str(profile_file)
        data["command"]["interpolation"] = sc._command.interpolation
    data["reference"]["n_modes"] = sc.reference_modes
    data["plant"]["n_modes"] = sc._plant.n_modes
    comments: dict = {}
    _field_comments(Scenario, "", comments)
    for key, cls in _SECTIONS.items():
        cls = type(sc.controller) if key == "controller" else cls
        if key == "command" and sc.command is None:
            continue
        _field_comments(cls, f"{key}.", comments)
        comments[f"[{key}]"] = _TABLE_DOC[key]
    if sc.metrics is not None:
        comments["[metrics]"] = "metric parameters (docs/metrics.md)"
    comments.pop("campaign", None)
    if sc._active is not None:                # [active] with its defaults filled in
        from .active.scenario import comments as active_comments
        data["active"] = sc._active.data
        comments.update(active_comments())
        if sc._active.note:
            comments["[active]"] += "; " + sc._active.note
    unset = []
    for key in ("plant", "reference", "actuator", "disturbance"):
        for k, v in data[key].items():
            if v is None:
                unset.append(f"{key}.{k}")
    if sc.plant.model != "explicit":
        p = sc._plant
        comments["plant.model"] = (f'"paper", "appendage" or "explicit"; derived: '
                                   f"J = {p.J:.6g} kg m^2, frequencies = "
                                   f"{[round(float(w), 4) for w in p.frequencies]} rad/s")
    if sc.shaper.modes == DESIGN_MODES:
        comments["shaper.modes"] = f"resolved: {sc.shaper_specs}"
    header = [f"# Resolved scenario {sc.name!r} (from {sc.source}).",
              "# Every key is filled in: `flexslew simulate` on this file repeats the run exactly.",
              "# Unset optional keys: " + (", ".join(unset) if unset else "none") + "."]
    data = _drop_none(data)
    campaign = data.pop("campaign", None)
    body = dumps_toml(data, comments=comments)
    if campaign is not None:
        body += "\n\n" + dumps_toml({"campaign": campaign})
    return "\n".join(header) + "\n\n" + body + "\n"
