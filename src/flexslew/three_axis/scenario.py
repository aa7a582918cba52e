"""Three-axis scenario files: TOML, validated with pydantic, and the run they describe (``Run3``).

A three-axis scenario is recognised by its top-level ``kind = "three-axis"``
(:func:`is_three_axis`). Sections: ``[plant]`` (``J``, ``participation`` ``Delta`` (N x 3),
``frequencies``, ``damping``; or ``modal_data``, a ``.csv``/``.toml`` file next to the scenario),
``[wheels]`` (a preset or ``G``, spin inertia, limits, friction, allocation) or ``[body_torque]``,
``[slew]`` (eigen-axis, angle, shaper, ``[slew.reference]``), ``[command]`` (the eigen-axis
angle as a :mod:`flexslew.command` profile: the single-axis ``[command]`` section, parsed by
:class:`flexslew.scenario.CommandSection` itself), ``[controller]`` (``type =
"pid3"`` or ``"vsofc3"`` and the single-axis gains), ``[disturbance]``; top-level ``dt_s``,
``duration_s``, ``substeps``, ``seed``, ``tolerance_rad``, ``residual_after_s``.

As in :mod:`flexslew.scenario`: every key typed, an unknown key refused with the nearest valid
one, every error a :class:`~flexslew.errors.ScenarioError` naming the file and the key path.
A modal-data path is resolved relative to the scenario file and must stay inside its directory
(no absolute path, no ``..``, no symbolic link leading out): a scenario received from someone
else reads nothing else. :meth:`Run3.resolved_toml` writes every value (the modal data inlined),
and loading it repeats the run bit for bit.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .._validate import _short, control_characters
from ..controllers import VSOFC, PIDAntiWindup
from ..errors import FlexslewError, ScenarioError
from ..reference import ReferenceModel
from ..scenario import CommandSection

__all__ = ["Run3", "Scenario3", "load", "run_file", "is_three_axis", "scenario3_names",
           "scenario3_path", "scenario3_descriptions", "shipped3_text", "KIND", "Disturbance3"]

#: The top-level ``kind`` that marks a three-axis scenario.
KIND = "three-axis"
#: Largest scenario or modal-data file read, bytes.
MAX_BYTES = 1 << 20
#: Most samples a three-axis scenario may ask for (each recorded sample holds ~30 floats).
MAX_STEPS3 = 2_000_000
#: Bounds that keep every product of the engine finite (physically generous).
MAX_INERTIA = 1e9          # kg m^2
MAX_TORQUE = 1e4           # N m
MAX_MOMENTUM = 1e6         # N m s
MAX_FREQUENCY = 1e5        # rad/s
MAX_PARTICIPATION = 1e5    # sqrt(kg) m
MAX_GAIN = 1e100           # controller parameters (as the single-axis controllers)
MIN_SPIN_INERTIA = 1e-9    # kg m^2 (a small CubeSat wheel has about 1e-6)

FloatOrList = Union[float, list[float]]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class BeamSection(_Section):
    """``[[plant.beams]]``: one beam clamped to the hub (``three_axis.beams.Beam``)."""

    root_m: list[float] = Field(description="clamping point, m, body frame, from the hub's "
                                "centre of mass")
    axis: list[float] = Field(description="direction from root to tip (body frame)")
    normal: list[float] = Field(description="bending direction, perpendicular to axis")
    length_m: float = Field(gt=0, le=1e4, description="beam length, m")
    mass_per_length_kg_m: float = Field(gt=0, le=1e6, description="linear density, kg/m")
    EI_Nm2: float = Field(gt=0, le=1e15, description="bending stiffness along normal, N m^2")
    EI_inplane_Nm2: float | None = Field(None, gt=0, le=1e15, description="bending stiffness "
                                         "along axis x normal, N m^2 (unset: rigid)")
    tip_mass_kg: float = Field(0.0, ge=0, le=1e6, description="tip mass, kg")


class PlantSection(_Section):
    """``[plant]``: total inertia, participation matrix and modes (or a modal-data file)."""

    J: list[list[float]] | None = Field(None, description="inertia tensor (3 x 3, rows), kg m^2, "
                                        "about the centre of mass, wheels included")
    participation: list[list[float]] | None = Field(
        None, description="rotational participation Delta (N x 3: one row per mode), sqrt(kg) m")
    frequencies: list[float] | None = Field(None, description="constrained frequencies, rad/s")
    damping: FloatOrList | None = Field(None, description="damping ratio(s) in [0, 1), one for "
                                        "all modes or one per mode (default 0)")
    modal_data: str | None = Field(None, description="a .csv or .toml modal-data file, relative "
                                   "to this scenario and inside its directory (gives "
                                   "participation, frequencies, damping)")
    beams: list[BeamSection] | None = Field(
        None, description="[[plant.beams]]: solar-array beams by assumed modes (instead of J and "
        "the modal data; with J_hub and hub_mass_kg)")
    J_hub: list[list[float]] | None = Field(None, description="with beams: the hub's inertia "
                                            "(3 x 3), kg m^2, about its centre of mass, wheels "
                                            "included")
    hub_mass_kg: float | None = Field(None, gt=0, le=1e9, description="with beams: hub mass, kg")
    n_functions: int | None = Field(None, ge=1, le=60, description="with beams: admissible "
                                    "functions per bending direction (default 8)")
    basis: Literal["cantilever", "polynomial"] | None = Field(
        None, description='with beams: "cantilever" (default) or "polynomial" functions')
    n_modes: int | None = Field(None, ge=1, le=1000, description="with beams: modes kept "
                                "(default all)")
    eliminate_translation: bool | None = Field(
        None, description="with beams: eliminate the hub translation (default true)")


#: ``[plant]`` keys that only a ``[[plant.beams]]`` plant takes.
_BEAM_PLANT_KEYS = ("J_hub", "hub_mass_kg", "n_functions", "basis", "n_modes",
                    "eliminate_translation")


class WheelsSection(_Section):
    """``[wheels]``: a reaction-wheel cluster."""

    preset: Literal["pyramid", "orthogonal", "custom"] = Field(
        "pyramid", description='"pyramid" (four wheels), "orthogonal" (three), "custom" (G)')
    cant_deg: float | None = Field(None, gt=0, lt=90, description="pyramid cant angle from the "
                                   "plane normal to pyramid_axis, deg (default 35.26: equal "
                                   "capacity on three axes)")
    pyramid_axis: Literal["x", "y", "z"] = Field("z", description="the pyramid's axis")
    G: list[list[float]] | None = Field(None, description='spin axes as columns (3 x n_w), '
                                        'preset = "custom"')
    spin_inertia_kgm2: FloatOrList = Field(0.05, description="wheel spin inertia, kg m^2")
    torque_limit_Nm: FloatOrList = Field(0.2, description="motor torque limit per wheel, N m")
    momentum_limit_Nms: FloatOrList | None = Field(None, description="spin momentum limit per "
                                                   "wheel, N m s (unset: none)")
    viscous_Nms: FloatOrList = Field(0.0, description="viscous friction, N m s/rad")
    coulomb_Nm: FloatOrList = Field(0.0, description="Coulomb friction level, N m")
    coulomb_speed_rad_s: float = Field(0.05, gt=0, le=1e6, description="width of the smooth "
                                       "(tanh) Coulomb law, rad/s")
    allocation: Literal["scale", "clip"] = Field("scale", description='"scale" keeps the torque '
                                                 'direction, "clip" clips each wheel')


class BodyTorqueSection(_Section):
    """``[body_torque]``: a direct body torque (thrusters) instead of wheels."""

    limit_Nm: FloatOrList = Field(0.5, description="per-axis limit, N m (one or three values)")
    allocation: Literal["scale", "clip"] = Field("scale", description='"scale" or "clip"')


def _ref_default(name):
    return ReferenceModel.__dataclass_fields__[name].default


class ReferenceSection(_Section):
    """``[slew.reference]``: the reference model along the eigen-axis (VSOFC only)."""

    bandwidth: float = Field(_ref_default("bandwidth"), gt=0, le=1e3,
                             description="natural frequency of the reference law, rad/s")
    damping: float = Field(_ref_default("damping"), gt=0, le=1e3,
                           description="damping ratio of the reference law")
    n_modes: int = Field(_ref_default("n_modes"), ge=0, le=20,
                         description="flexible modes kept in the reference")
    rigid: bool = Field(_ref_default("rigid"), description="rigid-body reference")
    kp: float | None = Field(None, gt=0, le=MAX_GAIN, description="explicit law gain, N m/rad")
    kd: float | None = Field(None, gt=0, le=MAX_GAIN, description="explicit law gain, N m s/rad")


class SlewSection(_Section):
    """``[slew]``: an eigen-axis rest-to-rest slew."""

    axis: list[float] = Field(description="eigen-axis, body components at the start")
    angle_deg: float | None = Field(None, ge=-180, le=180, description="slew angle, deg, "
                                    "non-zero (with [command]: unset, or the command's)")
    initial: list[float] = Field([1.0, 0.0, 0.0, 0.0], description="initial attitude "
                                 "quaternion, scalar first")
    shaper: list[str] | Literal["none"] = Field("none", description='"TYPE:OMEGA[:ZETA]" '
                                                'strings (rad/s), convolved; or "none"')
    vtol: float = Field(0.05, ge=1e-6, lt=1, description="vibration tolerance of EI designs")
    reference: ReferenceSection = Field(default_factory=ReferenceSection)


def _g(cls, name):
    return cls.__dataclass_fields__[name].default


class PID3Section(_Section):
    """``[controller]`` ``type = "pid3"``: PID + back-calculation anti-windup per axis."""

    type: Literal["pid3"]
    kp: float = Field(_g(PIDAntiWindup, "kp"), ge=0, le=MAX_GAIN, description="N m/rad")
    ki: float = Field(_g(PIDAntiWindup, "ki"), ge=0, le=MAX_GAIN, description="N m/(rad s)")
    kd: float = Field(_g(PIDAntiWindup, "kd"), ge=0, le=MAX_GAIN, description="N m s/rad")
    tracking_time: float = Field(_g(PIDAntiWindup, "tracking_time"), ge=1e-100, le=MAX_GAIN,
                                 description="anti-windup time constant, s")
    anti_windup: bool = Field(_g(PIDAntiWindup, "anti_windup"), description="back-calculation")
    error: Literal["rotation_vector", "quaternion"] = Field(
        "rotation_vector", description="attitude error: rotation vector or 2 q_e,v")

    def build(self):
        from .controllers import PID3
        return PID3(PIDAntiWindup(**self.model_dump(exclude={"type", "error"})),
                    error=self.error)


class VSOFC3Section(_Section):
    """``[controller]`` ``type = "vsofc3"``: the VSOFC (+ compensator) per axis."""

    type: Literal["vsofc3"]
    lam: float = Field(_g(VSOFC, "lam"), gt=0, le=MAX_GAIN, description="sliding slope, 1/s")
    lam0: float = Field(_g(VSOFC, "lam0"), gt=0, le=MAX_GAIN, description="bounding pole, 1/s")
    a: float = Field(_g(VSOFC, "a"), ge=0, le=MAX_GAIN, description="bounding gain on |S|")
    d_star: float = Field(_g(VSOFC, "d_star"), ge=0, le=MAX_GAIN, description="bounding input")
    H: float = Field(_g(VSOFC, "H"), ge=0, le=MAX_GAIN, description="gain on the bound w")
    Pi: float = Field(_g(VSOFC, "Pi"), ge=0, le=MAX_GAIN, description="gain on |S|, 1/s")
    delta_bar: float = Field(_g(VSOFC, "delta_bar"), ge=0, le=MAX_GAIN,
                             description="perturbation bound, rad/s^2")
    eta: float = Field(_g(VSOFC, "eta"), gt=0, le=MAX_GAIN, description="reaching margin")
    delta_B: float = Field(_g(VSOFC, "delta_B"), ge=0, le=1 - 1e-6,
                           description="input-gain uncertainty bound, in [0, 1 - 1e-6]")
    switching: Literal["sign", "tanh"] = Field(_g(VSOFC, "switching"),
                                               description='"sign" or "tanh"')
    beta: float = Field(_g(VSOFC, "beta"), gt=0, le=MAX_GAIN, description="tanh slope, s/rad")
    compensator: bool = Field(_g(VSOFC, "compensator"), description="saturation compensator")
    sigma: float = Field(_g(VSOFC, "sigma"), gt=0, le=MAX_GAIN, description="compensator "
                         "pole, 1/s")
    w0: float = Field(_g(VSOFC, "w0"), ge=0, le=MAX_GAIN, description="initial bound w(0)")
    feedforward: bool = Field(_g(VSOFC, "feedforward"), description="reference torque fed "
                              "forward")
    error: Literal["rotation_vector", "quaternion"] = Field(
        "rotation_vector", description="attitude error: rotation vector or 2 q_e,v")
    switching_form: Literal["axis", "unit"] = Field(
        "axis", description='"axis": sw(S_i) per axis; "unit": on S/|S|, gain on |S|')

    def build(self):
        from .controllers import VSOFC3
        return VSOFC3(VSOFC(**self.model_dump(exclude={"type", "error", "switching_form"})),
                      error=self.error, switching=self.switching_form)


ControllerSection = Annotated[Union[PID3Section, VSOFC3Section], Field(discriminator="type")]
_CONTROLLERS = {"pid3": PID3Section, "vsofc3": VSOFC3Section}


class DisturbanceSection(_Section):
    """``[disturbance]``: an external body torque."""

    kind: Literal["none", "constant", "gaussian"] = Field(
        "none", description='"constant": torque_Nm; "gaussian": amplitude_Nm N(0,1) per axis, '
        'each draw held hold_s, seeded by seed; "none"')
    torque_Nm: list[float] = Field([0.0, 0.0, 0.0], description="constant torque (body), N m")
    amplitude_Nm: float = Field(0.0, ge=0, le=MAX_TORQUE, description="std of the gaussian "
                                "torque per axis, N m")
    hold_s: float | None = Field(None, gt=0, description="hold of each gaussian draw, s "
                                 "(unset: one sample)")


class Scenario3(_Section):
    """One validated three-axis scenario; :func:`load` gives it, ``build()`` the ``Run3``."""

    kind: Literal["three-axis"] = Field(description='"three-axis" (marks the file)')
    description: str = Field("", description="one line")
    dt_s: float = Field(1e-3, gt=0, le=10.0, description="controller sample period, s")
    duration_s: float = Field(60.0, gt=0, description="simulated time, s (a multiple of dt_s)")
    substeps: int = Field(1, ge=1, le=1000, description="Lawson-RK4 sub-steps per sample")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="seed of every random draw")
    tolerance_rad: float = Field(1e-3, gt=0, le=math.pi, description="pointing tolerance of "
                                 "the settling time, rad")
    residual_after_s: float = Field(30.0, ge=0, description="residual-energy window start, s")
    plant: PlantSection
    wheels: WheelsSection | None = None
    body_torque: BodyTorqueSection | None = None
    slew: SlewSection
    command: CommandSection | None = Field(None, description="the eigen-axis angle as a "
                                           "command (unset: the step to slew.angle_deg)")
    controller: ControllerSection
    disturbance: DisturbanceSection = Field(default_factory=DisturbanceSection)


_TABLES = {"plant": PlantSection, "wheels": WheelsSection, "body_torque": BodyTorqueSection,
           "slew": SlewSection, "command": CommandSection, "controller": None,
           "disturbance": DisturbanceSection}


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Disturbance3:
    """An external body torque: ``none``, ``constant`` or held ``gaussian`` draws."""

    kind: str = "none"
    torque: tuple = (0.0, 0.0, 0.0)
    amplitude: float = 0.0
    hold: float | None = None

    def series(self, steps: int, dt: float, seed: int):
        """``(steps + 1, 3)`` N m, or None; the gaussian draws come from ``default_rng(seed)``
        (an int or a ``numpy.random.SeedSequence``)."""
        if self.kind == "none":
            return None
        if self.kind == "constant":
            return np.tile(np.asarray(self.torque, float), (steps + 1, 1))
        n_hold = max(1, int(round((self.hold or dt) / dt)))
        blocks = -(-(steps + 1) // n_hold)
        draws = np.random.default_rng(seed).standard_normal((blocks, 3)) * self.amplitude
        return np.ascontiguousarray(np.repeat(draws, n_hold, axis=0)[:steps + 1])


@dataclass(frozen=True)
class Run3:
    """Everything one three-axis run needs, as library objects (built from a scenario)."""

    plant: object
    controller: object
    slew: object
    actuator: object
    duration: float = 60.0
    dt: float = 1e-3
    substeps: int = 1
    seed: int = 0
    disturbance: Disturbance3 = field(default_factory=Disturbance3)
    tolerance: float = 1e-3
    residual_after: float = 30.0
    name: str = ""
    source: str = "<dict>"
    scenario: object = None

    def simulate(self, **overrides):
        """Run it (:func:`flexslew.three_axis.simulate3`); keyword overrides for the engine."""
        from ..engine import steps_for
        from .simulate import simulate3
        steps = steps_for(self.duration, self.dt)
        kw = dict(actuator=self.actuator, duration=self.duration, dt=self.dt,
                  substeps=self.substeps,
                  disturbance=self.disturbance.series(steps, self.dt, self.seed))
        kw.update(overrides)
        return simulate3(self.plant, self.controller, self.slew, **kw)

    def metrics(self, result=None) -> dict:
        result = self.simulate() if result is None else result
        return result.metrics(tolerance=self.tolerance, residual_after=self.residual_after)

    def replace(self, **changes) -> "Run3":
        return replace(self, **changes)

    def resolved_toml(self, profile_file: str | None = None) -> str:
        """The scenario with every value written (modal data inlined): loading it repeats the
        run exactly. A ``[command]`` profile keeps its ``file`` (relative to where the resolved
        file is loaded from), or ``profile_file`` instead (the caller writes
        ``run.slew.command.csv_text()`` there: the same samples, bit for bit)."""
        if self.scenario is None:
            raise ScenarioError("resolved_toml: this run was not built from a scenario")
        return _resolved_toml(self, profile_file)


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------
class _KeyProblem(Exception):
    pass


def _error(source, problems) -> ScenarioError:
    lines = [f"{source}: {p}{' ' if r.startswith('= ') else ': '}{r}" for p, r in problems]
    return ScenarioError("\n".join(lines))


class _keyed:
    """Library errors (and arithmetic ones) inside the block become a problem at ``path``; a
    message opening with a library argument in ``names`` is re-keyed to the scenario's key."""

    def __init__(self, path, names=None):
        self.path, self.names = path, names or {}

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if isinstance(exc, (FlexslewError, ArithmeticError)):
            msg = str(exc)
            if isinstance(exc, ArithmeticError) and not isinstance(exc, FlexslewError):
                msg = (f"a value is too large for the arithmetic ({type(exc).__name__}: "
                       f"{exc}); use physically sized values")
            head = msg.split(" ", 1)[0].split("[", 1)[0].rstrip(":")
            if head in self.names:
                raise _KeyProblem(f"{self.path}.{self.names[head]}", msg) from None
            raise _KeyProblem(self.path, msg) from None
        return False


def _unknown(path, key, valid):
    near = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    hint = f"did you mean {near[0]!r}? " if near else ""
    return (path, f"unknown key; {hint}valid keys here: {', '.join(valid)}")


def _unknown_keys(data: dict) -> list:
    out = []
    top = list(Scenario3.model_fields)
    for key, value in data.items():
        if key not in top:
            out.append(_unknown(key, key, top))
            continue
        cls = _TABLES.get(key, False)
        if key == "controller" and isinstance(value, dict):
            t = value.get("type")
            cls = _CONTROLLERS.get(t) if isinstance(t, str) else None
        if not cls or not isinstance(value, dict):
            continue
        valid = list(cls.model_fields)
        for sub, v in value.items():
            if sub not in valid:
                path, reason = _unknown(f"{key}.{sub}", sub, valid)
                if sub in top:
                    reason = (f"unknown key; {sub!r} is a top-level key: move it above the "
                              f"first [table] (in TOML a key belongs to the table above it)")
                out.append((path, reason))
            elif key == "plant" and sub == "beams" and isinstance(v, list):
                bv = list(BeamSection.model_fields)
                out += [_unknown(f"plant.beams[{i}].{k}", k, bv) for i, b in enumerate(v)
                        if isinstance(b, dict) for k in b if k not in bv]
            elif key == "slew" and sub == "reference" and isinstance(v, dict):
                rv = list(ReferenceSection.model_fields)
                out += [_unknown(f"slew.reference.{k}", k, rv) for k in v if k not in rv]
    return out


def _show(value) -> str:
    if isinstance(value, (dict, list)):
        try:
            s = json.dumps(value, default=str)
        except (RecursionError, ValueError):
            s = "<nested too deep>"
        return s if len(s) < 60 else s[:57] + "..."
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return _short(value)
    if isinstance(value, str):
        s = json.dumps(value)
        return s if len(s) < 80 else s[:76] + '..."'
    return repr(value)


def _describe(err: dict) -> tuple:
    loc = list(err.get("loc", ()))
    if len(loc) >= 2 and loc[0] == "controller" and loc[1] in _CONTROLLERS:
        del loc[1]
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif isinstance(part, str) and (part in ("float", "str", "int", "bool", "list")
                                        or part.startswith(("list[", "literal[", "function-"))):
            continue
        else:
            path += ("." if path else "") + str(part)
    path = path or "scenario"
    kind, msg, value = err.get("type", ""), err.get("msg", ""), err.get("input")
    if kind == "missing":
        if path == "controller":
            return path, 'missing: give [controller] with type = "pid3" or "vsofc3"'
        if path == "kind":
            return path, f'missing: a three-axis scenario starts with kind = "{KIND}"'
        return path, "missing required key"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        return f"{path}.type", (f"= {_show(err.get('ctx', {}).get('tag', value))}: must be "
                                f"\"pid3\" or \"vsofc3\"")
    shown = _show(value)
    text = msg[0].lower() + msg[1:] if msg else "invalid"
    if kind.endswith("_type") or kind in ("int_from_float", "float_parsing"):
        return path, f"= {shown}: wrong type, {text}"
    return path, f"= {shown}: {text}"


def _big_ints(data, path="") -> list:
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        p = f"{path}[{k}]" if isinstance(k, int) else (f"{path}.{k}" if path else str(k))
        if isinstance(v, int) and not isinstance(v, bool) and not -2**63 <= v < 2**63:
            out.append((p, f"= {_short(v)}: outside TOML's 64-bit integer range"))
        elif isinstance(v, (dict, list)):
            out += _big_ints(v, p)
    return out


# --------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------
def _finite_array(path, value, shape=None, *, lo=None, hi=None, positive=False):
    a = np.asarray(value, dtype=float)
    if shape is not None and a.shape != shape:
        raise _KeyProblem(path, f"has shape {a.shape}, expected {shape}")
    bad = np.argwhere(~np.isfinite(a) | ((a <= 0) if positive else False)
                      | ((np.abs(a) > hi) if hi is not None else False))
    if bad.size:
        i = tuple(int(j) for j in bad[0])
        idx = "[" + ", ".join(map(str, i)) + "]" if i else ""
        want = (f"> 0 and <= {hi:g}" if positive else f"within +-{hi:g}") if hi else "finite"
        raise _KeyProblem(f"{path}{idx}", f"= {a[i]!r}: must be {want}")
    return a


def _rectangular(path, rows, ncol=None):
    if not rows:
        raise _KeyProblem(path, "is empty")
    lens = {len(r) for r in rows}
    if len(lens) != 1 or (ncol is not None and lens != {ncol}):
        want = f"{ncol} numbers per row" if ncol else "rows of equal length"
        raise _KeyProblem(path, f"rows have lengths {sorted(lens)}; give {want}")


def _modal_file(base: Path | None, rel: str) -> Path:
    """The modal-data file ``rel``, confined to the scenario's directory ``base``."""
    key = "plant.modal_data"
    if base is None:
        raise _KeyProblem(key, "needs a scenario file to be relative to; inline participation, "
                          "frequencies and damping instead")
    if not rel or "\0" in rel or "\\" in rel:
        raise _KeyProblem(key, f"= {_show(rel)}: not a file name")
    pp = PurePosixPath(rel)
    if pp.is_absolute() or rel.startswith("~"):
        raise _KeyProblem(key, f"= {_show(rel)}: must be relative to the scenario's directory "
                          f"(no absolute path); copy the file next to the scenario")
    if ".." in pp.parts:
        raise _KeyProblem(key, f"= {_show(rel)}: must stay inside the scenario's directory "
                          f"(no '..'); copy the file next to the scenario")
    if pp.suffix.lower() not in (".csv", ".toml"):
        raise _KeyProblem(key, f"= {_show(rel)}: must be a .csv or .toml modal-data file")
    root = Path(os.path.realpath(base))
    target = Path(os.path.realpath(root / rel))
    if os.path.commonpath([root, target]) != str(root):
        raise _KeyProblem(key, f"= {_show(rel)}: leads outside the scenario's directory "
                          f"(a symbolic link?); copy the file next to the scenario")
    try:
        st = target.stat()
    except OSError as exc:
        raise _KeyProblem(key, f"= {_show(rel)}: cannot be read ({exc.strerror or exc}); "
                          f"the path is relative to {root}") from None
    import stat as _stat
    if not _stat.S_ISREG(st.st_mode):
        raise _KeyProblem(key, f"= {_show(rel)}: is not a regular file")
    if st.st_size > MAX_BYTES:
        raise _KeyProblem(key, f"= {_show(rel)}: larger than {MAX_BYTES // 1024} KiB")
    return target


_BEAM_KEYS = {"length": "length_m", "mass_per_length": "mass_per_length_kg_m", "EI": "EI_Nm2",
              "tip_mass": "tip_mass_kg", "root": "root_m", "axis": "axis", "normal": "normal",
              "EI_inplane": "EI_inplane_Nm2"}


def _build_beams(p: PlantSection):
    """``[[plant.beams]]``: ``(J, participation, frequencies, damping)`` by assumed modes."""
    from ..appendage import Appendage
    from .beams import Beam, from_beams
    for k in ("J", "participation", "frequencies", "modal_data"):
        if getattr(p, k) is not None:
            why = ("the total inertia follows from the beams: give the hub's alone as "
                   "plant.J_hub" if k == "J" else "the modes follow from the beams")
            raise _KeyProblem(f"plant.{k}", f"is given with plant.beams; {why}")
    if not p.beams:
        raise _KeyProblem("plant.beams", "is empty; give at least one [[plant.beams]] table")
    for k in ("J_hub", "hub_mass_kg"):
        if getattr(p, k) is None:
            raise _KeyProblem(f"plant.{k}", "missing: plant.beams needs J_hub (the hub's "
                              "inertia, 3 x 3, kg m^2) and hub_mass_kg")
    _rectangular("plant.J_hub", p.J_hub, 3)
    Jh = _finite_array("plant.J_hub", p.J_hub, (3, 3), hi=MAX_INERTIA)
    beams = []
    for i, b in enumerate(p.beams):
        path = f"plant.beams[{i}]"
        for k in ("root_m", "axis", "normal"):
            if len(getattr(b, k)) != 3:
                raise _KeyProblem(f"{path}.{k}", f"has {len(getattr(b, k))} entries, expected "
                                  f"3 (x, y, z)")
        with _keyed(path, _BEAM_KEYS):
            ap = Appendage(b.length_m, b.mass_per_length_kg_m, b.EI_Nm2, tip_mass=b.tip_mass_kg)
            beams.append(Beam(ap, b.root_m, b.axis, b.normal, b.EI_inplane_Nm2))
    opts = {"n_functions": p.n_functions, "basis": p.basis, "n_modes": p.n_modes,
            "eliminate_translation": p.eliminate_translation}
    with _keyed("plant", {"J_hub": "J_hub", "hub_mass": "hub_mass_kg", "n_modes": "n_modes",
                          "damping": "damping", "n_functions": "n_functions"}):
        bm = from_beams(Jh, p.hub_mass_kg, beams, damping=p.damping, name="beams",
                        **{k: v for k, v in opts.items() if v is not None})
    pl = bm.plant
    return pl.J, pl.participation, pl.frequencies, pl.damping


def _build_plant(p: PlantSection, base):
    from .plant import FlexibleSpacecraft3
    if p.beams is None:
        extra = [k for k in _BEAM_PLANT_KEYS if getattr(p, k) is not None]
        if extra:
            raise _KeyProblem(f"plant.{extra[0]}", "applies to a plant of [[plant.beams]] "
                              "only; add the beams or remove it")
    else:
        J, D, w, z = _build_beams(p)
        if np.abs(J).max() > MAX_INERTIA or np.abs(D).max() > MAX_PARTICIPATION:
            raise _KeyProblem("plant.beams", f"give an inertia of {np.abs(J).max():.4g} kg m^2 "
                              f"and couplings up to {np.abs(D).max():.4g} sqrt(kg) m, beyond "
                              f"the bounds {MAX_INERTIA:g} and {MAX_PARTICIPATION:g} of a "
                              f"three-axis run; check the units (m, kg/m)")
        if not w.min() > 0 or w.max() > MAX_FREQUENCY:
            raise _KeyProblem("plant.n_modes", f"the beams' kept modes span {w.min():.4g} .. "
                              f"{w.max():.4g} rad/s; a three-axis run allows (0, "
                              f"{MAX_FREQUENCY:g}] rad/s: keep fewer modes (n_modes) or check "
                              f"EI_Nm2, the lengths and the densities")
        with _keyed("plant", {k: k for k in ("J", "participation", "frequencies", "damping")}):
            return FlexibleSpacecraft3(J, D, w, z, name="beams")
    inline = {k: getattr(p, k) for k in ("participation", "frequencies", "damping")}
    J = None
    if p.J is not None:
        _rectangular("plant.J", p.J, 3)
        J = _finite_array("plant.J", p.J, (3, 3), hi=MAX_INERTIA)
    if p.modal_data is not None:
        given = [k for k, v in inline.items() if v is not None]
        if given:
            raise _KeyProblem(f"plant.{given[0]}", "is given but plant.modal_data also gives "
                              "it; give one or the other")
        path = _modal_file(base, p.modal_data)
        with _keyed("plant.modal_data"):
            src = FlexibleSpacecraft3.from_modal_data(J, path, name=path.stem)
        D, w, z, J = src.participation, src.frequencies, src.damping, src.J
    else:
        if J is None:
            raise _KeyProblem("plant.J", "missing: give the inertia tensor (3 x 3, kg m^2)")
        if p.participation is None or p.frequencies is None:
            k = "participation" if p.participation is None else "frequencies"
            raise _KeyProblem(f"plant.{k}", "missing: give participation (N x 3), frequencies "
                              "(rad/s) and damping, or plant.modal_data (a file); "
                              "participation = [] and frequencies = [] for a rigid body")
        D = np.zeros((0, 3))
        if p.participation:
            _rectangular("plant.participation", p.participation, 3)
            D = np.asarray(p.participation, float)
        w = np.asarray(p.frequencies, float)
        z = p.damping
    D = _finite_array("plant.participation", D, hi=MAX_PARTICIPATION) if np.size(D) else D
    if np.size(w):
        _finite_array("plant.frequencies", w, positive=True, hi=MAX_FREQUENCY)
    ev = np.linalg.eigvalsh(0.5 * (J + J.T))
    if ev[0] > 0 and ev[0] < 1e-9 * ev[-1]:
        raise _KeyProblem("plant.J", f"principal inertias {ev.tolist()} span more than 1e9; "
                          f"check the units (kg m^2)")
    with _keyed("plant", {k: k for k in ("J", "participation", "frequencies", "damping")}):
        return FlexibleSpacecraft3(J, D, w, z, name=str(p.modal_data or "plant"))


_WHEEL_KEYS = {"spin_inertia": "spin_inertia_kgm2", "torque_limit": "torque_limit_Nm",
               "momentum_limit": "momentum_limit_Nms", "viscous": "viscous_Nms",
               "coulomb": "coulomb_Nm", "coulomb_speed": "coulomb_speed_rad_s", "axes": "G",
               "cant": "cant_deg"}

_PER_WHEEL_BOUNDS = {"spin_inertia_kgm2": MAX_INERTIA, "torque_limit_Nm": MAX_TORQUE,
                     "momentum_limit_Nms": MAX_MOMENTUM, "viscous_Nms": MAX_TORQUE,
                     "coulomb_Nm": MAX_TORQUE}


def _build_actuator(sc: Scenario3):
    from .wheels import BodyTorque, WheelCluster
    if (sc.wheels is None) == (sc.body_torque is None):
        which = "both are given" if sc.wheels is not None else "neither is given"
        raise _KeyProblem("wheels", f"{which}: give exactly one of [wheels] (a reaction-wheel "
                          f"cluster) and [body_torque] (a direct torque)")
    if sc.body_torque is not None:
        b = sc.body_torque
        _finite_array("body_torque.limit_Nm", b.limit_Nm, positive=True, hi=MAX_TORQUE)
        with _keyed("body_torque", {"limit": "limit_Nm"}):
            return BodyTorque(b.limit_Nm, allocation=b.allocation)
    w = sc.wheels
    kw = {}
    for lib, key in _WHEEL_KEYS.items():
        v = getattr(w, key)
        if key in _PER_WHEEL_BOUNDS and v is not None:
            _finite_array(f"wheels.{key}", v, hi=_PER_WHEEL_BOUNDS[key])
        if lib not in ("axes", "cant") and v is not None:
            kw[lib] = v
    kw["allocation"] = w.allocation
    js = np.atleast_1d(np.asarray(w.spin_inertia_kgm2, float))
    if js.size and np.all(js > 0) and js.min() < MIN_SPIN_INERTIA:
        i = int(np.argmin(js))
        raise _KeyProblem(f"wheels.spin_inertia_kgm2{f'[{i}]' if js.size > 1 else ''}",
                          f"= {js[i]!r}: must be >= {MIN_SPIN_INERTIA:g} kg m^2 (the wheel "
                          f"speed h / J_s must stay finite); check the units")
    if w.preset != "custom" and w.G is not None:
        raise _KeyProblem("wheels.G", f'is given but preset = "{w.preset}"; set preset = '
                          f'"custom" to give the spin axes')
    if w.preset != "pyramid" and w.cant_deg is not None:
        raise _KeyProblem("wheels.cant_deg", f'applies to preset = "pyramid" only, not '
                          f'"{w.preset}"')
    with _keyed("wheels", _WHEEL_KEYS):
        if w.preset == "pyramid":
            cant = math.atan(1 / math.sqrt(2)) if w.cant_deg is None else math.radians(w.cant_deg)
            return WheelCluster.pyramid(cant, axis=w.pyramid_axis, **kw)
        if w.preset == "orthogonal":
            return WheelCluster.orthogonal(**kw)
        if w.G is None:
            raise _KeyProblem("wheels.G", 'missing: preset = "custom" needs G (3 x n_w, spin '
                              'axes as columns)')
        if len(w.G) != 3:
            raise _KeyProblem("wheels.G", f"has {len(w.G)} rows, expected 3 (x, y, z; spin "
                              f"axes as columns)")
        _rectangular("wheels.G", w.G)
        G = _finite_array("wheels.G", w.G, hi=1e6)
        return WheelCluster(G, **kw)


def _build_command(c: CommandSection, plant, actuator, e, base):
    """The ``[command]`` as a :class:`flexslew.command.Command`, built by the single-axis
    ``CommandSection.build`` (called, not copied). A profile sized from a torque
    (``torque_Nm``/``margin``, or the actuator's limit) is sized on the rigid torque vector
    ``J_w e phi''``: inertia ``|J_w e|``, torque the actuator's capacity along ``J_w e``."""
    from .. import scenario as S
    from ..model import FlexibleSpacecraft
    from .wheels import torque_capacity
    if c.type == "profile" and base is None:
        raise _KeyProblem("command.file", "needs a scenario file to be relative to; load the "
                          "scenario from a file next to the CSV")
    if c.angle_deg is not None and abs(c.angle_deg) > 180.0:
        raise _KeyProblem("command.angle_deg", f"= {c.angle_deg!r}: must be within [-180, 180] "
                          f"deg (an eigen-axis slew takes the shortest way); slew in two steps")
    u = e / np.linalg.norm(e)
    nw = actuator.n_wheels
    Jw = plant.J - (actuator.spin_axis_inertia if nw else 0.0)
    v = Jw @ u
    along = plant.along(u, wheels=actuator if nw else None)
    with _keyed("command"):
        sizing = FlexibleSpacecraft(float(np.linalg.norm(v)), along.coupling,
                                    along.frequencies, along.damping)
        try:
            return c.build(sizing, torque_capacity(actuator, v), base)
        except S._KeyProblem as kp:
            raise _KeyProblem(*kp.args) from None


def _build_slew(s: SlewSection, dt: float, command=None, mode: str = "auto"):
    from ..shaping import parse
    from .slew import EigenAxisSlew
    if len(s.axis) != 3:
        raise _KeyProblem("slew.axis", f"has {len(s.axis)} entries, expected 3 (x, y, z)")
    e = _finite_array("slew.axis", s.axis, hi=1e6)
    if not np.linalg.norm(e) > 1e-9:
        raise _KeyProblem("slew.axis", f"= {s.axis}: must be a non-zero direction")
    if len(s.initial) != 4:
        raise _KeyProblem("slew.initial", f"has {len(s.initial)} entries, expected 4 "
                          f"(a quaternion, scalar first)")
    if command is None and s.angle_deg is None:
        raise _KeyProblem("slew.angle_deg", "missing: give the slew angle in deg (or a "
                          "[command])")
    if command is not None and s.angle_deg is not None and not (
            command.final is not None
            and abs(math.radians(s.angle_deg) - command.final) <= 1e-12 * max(1.0, abs(
                command.final))):
        fin = "none" if command.final is None else f"{math.degrees(command.final):.12g} deg"
        raise _KeyProblem("slew.angle_deg", f"= {s.angle_deg!r}: differs from the [command]'s "
                          f"final angle ({fin}); with a [command] the slew angle is the "
                          f"command's: remove slew.angle_deg or give the same angle")
    if s.angle_deg == 0:
        raise _KeyProblem("slew.angle_deg", "= 0: a slew needs a non-zero angle")
    shaper = None
    if s.shaper != "none":
        if not s.shaper:
            raise _KeyProblem("slew.shaper", 'is an empty list; give "TYPE:OMEGA[:ZETA]" '
                              'strings or "none"')
        for i, spec in enumerate(s.shaper):
            with _keyed(f"slew.shaper[{i}]"):
                parse(spec, vtol=s.vtol).on_grid(dt)
        with _keyed("slew.shaper"):
            shaper = parse(list(s.shaper), vtol=s.vtol)
            shaper.on_grid(dt)
    r = s.reference
    with _keyed("slew.reference"):
        ref = ReferenceModel(bandwidth=r.bandwidth, damping=r.damping, n_modes=r.n_modes,
                             rigid=r.rigid, kp=r.kp, kd=r.kd)
    if command is not None:
        with _keyed("command", {"command_mode": "mode", "angle": "angle_deg"}):
            return EigenAxisSlew(e, None, initial=s.initial, shaper=shaper, reference=ref,
                                 command=command, command_mode=mode)
    with _keyed("slew", {"axis": "axis", "angle": "angle_deg", "initial": "initial"}):
        return EigenAxisSlew(e, math.radians(s.angle_deg), initial=s.initial, shaper=shaper,
                             reference=ref)


def _build(sc: Scenario3, source: str, name: str, base) -> Run3:
    from ..engine import steps_for
    with _keyed("duration_s", {"duration": "duration_s", "dt": "dt_s"}):
        steps = steps_for(sc.duration_s, sc.dt_s)
    if steps > MAX_STEPS3:
        raise _KeyProblem("duration_s", f"= {sc.duration_s!r}: {steps} samples at dt_s = "
                          f"{sc.dt_s!r}, more than the {MAX_STEPS3} a three-axis run may hold; "
                          f"shorten it or use a coarser dt_s")
    if sc.residual_after_s > sc.duration_s:
        raise _KeyProblem("residual_after_s", f"= {sc.residual_after_s!r}: must be <= "
                          f"duration_s = {sc.duration_s!r}")
    plant = _build_plant(sc.plant, base)
    actuator = _build_actuator(sc)
    with _keyed("wheels"):
        # the engine's own check, at load and before the command is sized on J_w: the wheels'
        # spin inertia must leave J_w - D^T D > 0
        Jw = plant.J - (actuator.spin_axis_inertia if actuator.n_wheels else 0.0)
        D = plant.participation
        if not np.linalg.eigvalsh(Jw - D.T @ D)[0] > 0:
            raise _KeyProblem("wheels.spin_inertia_kgm2", "the wheels' spin inertia G diag(J_s) "
                              "G^T leaves J_w - Delta^T Delta not positive definite; plant.J "
                              "must include the wheels (reduce the spin inertia or check J)")
    command = None
    if sc.command is not None:
        if len(sc.slew.axis) != 3:
            raise _KeyProblem("slew.axis", f"has {len(sc.slew.axis)} entries, expected 3 "
                              f"(x, y, z)")
        e = _finite_array("slew.axis", sc.slew.axis, hi=1e6)
        if not np.linalg.norm(e) > 1e-9:
            raise _KeyProblem("slew.axis", f"= {sc.slew.axis}: must be a non-zero direction")
        command = _build_command(sc.command, plant, actuator, e, base)
    slew = _build_slew(sc.slew, sc.dt_s, command,
                       sc.command.mode if sc.command is not None else "auto")
    if command is not None:         # sampled at load: a bad command is the file's error
        with _keyed("command"):
            slew.sampled_command(steps, sc.dt_s)
    with _keyed("controller"):
        controller = sc.controller.build()
    d = sc.disturbance
    if len(d.torque_Nm) != 3:
        raise _KeyProblem("disturbance.torque_Nm", f"has {len(d.torque_Nm)} entries, "
                          f"expected 3 (body x, y, z)")
    _finite_array("disturbance.torque_Nm", d.torque_Nm, hi=MAX_TORQUE)
    if d.kind != "constant" and any(d.torque_Nm):
        raise _KeyProblem("disturbance.torque_Nm", f'is set but kind = "{d.kind}"; set kind = '
                          f'"constant" to apply it')
    if d.kind != "gaussian" and (d.amplitude_Nm or d.hold_s is not None):
        k = "amplitude_Nm" if d.amplitude_Nm else "hold_s"
        raise _KeyProblem(f"disturbance.{k}", f'is set but kind = "{d.kind}"; set kind = '
                          f'"gaussian" to apply it')
    if d.hold_s is not None and d.hold_s < sc.dt_s:
        raise _KeyProblem("disturbance.hold_s", f"= {d.hold_s!r}: must be >= dt_s = "
                          f"{sc.dt_s!r} (a draw is held over whole samples)")
    dist = Disturbance3(kind=d.kind, torque=tuple(d.torque_Nm), amplitude=d.amplitude_Nm,
                        hold=d.hold_s)
    run = Run3(plant=plant, controller=controller, slew=slew, actuator=actuator,
               duration=sc.duration_s, dt=sc.dt_s, substeps=sc.substeps, seed=sc.seed,
               disturbance=dist, tolerance=sc.tolerance_rad,
               residual_after=sc.residual_after_s, name=name, source=source, scenario=sc)
    return run


def from_dict(data, *, source: str = "<dict>", name: str = "", base=None) -> Run3:
    """Validate plain data (a parsed TOML document) and build the run; ``base`` is the
    directory a ``plant.modal_data`` path is relative to (None: not allowed)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a TOML table")
    if data.get("kind") != KIND:
        raise _error(source, [("kind", f"= {_show(data.get('kind'))}: a three-axis scenario "
                               f"needs kind = \"{KIND}\" at the top" if "kind" in data else
                               f'missing: a three-axis scenario starts with kind = "{KIND}"')])
    problems = control_characters(data) or _unknown_keys(data) or _big_ints(data)
    if problems:
        raise _error(source, problems)
    try:
        sc = Scenario3.model_validate(data)
    except ValidationError as exc:
        seen = {}
        for e in exc.errors(include_url=False):
            p, r = _describe(e)
            seen.setdefault(p, r)
        raise _error(source, list(seen.items())) from None
    try:
        return _build(sc, source, name, base)
    except _KeyProblem as kp:
        raise _error(source, [kp.args]) from None


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------
def _dir():
    from importlib.resources import files
    return files("flexslew") / "scenarios3"


def scenario3_names() -> list:
    """The shipped three-axis scenarios (``flexslew/scenarios3/*.toml``)."""
    return sorted(p.name[:-5] for p in _dir().iterdir() if p.name.endswith(".toml"))


def shipped3_text(name: str) -> str:
    """The shipped three-axis file ``name``, verbatim (with its comments)."""
    return scenario3_path(name).read_text(encoding="utf-8")


def scenario3_descriptions() -> list:
    """``[(name, one-line description)]`` of the shipped three-axis scenarios."""
    out = []
    for n in scenario3_names():
        try:
            d = tomllib.loads(shipped3_text(n)).get("description", "")
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
            d = "(unreadable)"
        lines = str(d).strip().splitlines()
        out.append((n, lines[0].strip() if lines else ""))
    return out


def scenario3_path(name: str) -> Path:
    names = scenario3_names()
    if name not in names:
        near = difflib.get_close_matches(str(name), names, n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ScenarioError(f"three-axis scenario {_short(name)}: no such shipped scenario and "
                            f"no such file; {hint}shipped: {', '.join(names)}")
    return Path(str(_dir() / f"{name}.toml"))


def _read(name_or_path) -> tuple:
    """``(data, source, name, base directory)``."""
    text = str(name_or_path)
    if not text or "\0" in text:
        raise ScenarioError(f"scenario {text!r}: not a file name")
    p = Path(text).expanduser()
    try:
        is_file = p.is_file()
        exists = is_file or p.exists()
    except OSError as exc:
        raise ScenarioError(f"{_short(text)}: cannot read the scenario file: "
                            f"{exc.strerror or exc}") from None
    if not is_file:
        if exists:
            raise ScenarioError(f"{p}: is not a regular file; give a .toml file")
        if p.suffix == ".toml" or len(p.parts) > 1:
            raise ScenarioError(f"{_short(text)}: no such scenario file")
        p = scenario3_path(text)
        source = f"{text} (shipped: flexslew/scenarios3/{text}.toml)"
    else:
        source = str(p)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the scenario file: {exc.strerror or exc}"
                            ) from None
    if len(raw) > MAX_BYTES:
        raise ScenarioError(f"{p}: larger than {MAX_BYTES // 1024} KiB; not a scenario file")
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{source}: not UTF-8 text (byte offset {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    except (RecursionError, ValueError) as exc:
        raise ScenarioError(f"{source}: not valid TOML for flexslew ({type(exc).__name__}: "
                            f"nested too deeply or an integer thousands of digits long)"
                            ) from None
    return doc, source, p.stem, p.parent


def is_three_axis(name_or_path) -> bool:
    """True if the file (or shipped name) is a three-axis scenario: top-level ``kind =
    "three-axis"``. A file that cannot be read or parsed is not (the caller's loader reports
    it)."""
    try:
        doc = _read(name_or_path)[0]
    except ScenarioError:
        return False
    return doc.get("kind") == KIND


def load(name_or_path) -> Run3:
    """Load and validate a three-axis scenario (a shipped name or a path) into a :class:`Run3`.

    Raises
    ------
    ScenarioError
        Missing, unreadable, not UTF-8, not TOML, or not valid; the message names the file,
        the key path and the reason.
    """
    doc, source, name, base = _read(name_or_path)
    return from_dict(doc, source=source, name=name, base=base)


def run_file(path, out=None) -> dict:
    """Load, simulate and return the metrics (the ``flexslew simulate`` entry point for a
    three-axis file). With ``out`` (a directory), write ``metrics.json``, ``scenario.toml``
    (resolved) and ``three_axis.png`` there through :class:`flexslew._outdir.OutputDir`, and
    for a ``[command]`` profile its samples as ``command_profile.csv`` (which the resolved
    file reads)."""
    run = load(path)
    r = run.simulate()
    m = run.metrics(r)
    m = {"scenario": run.name, **m}
    if out is not None:
        from .._outdir import OutputDir
        from .plots import plot3
        d = OutputDir(out)
        d.write_text("metrics.json", json.dumps(
            {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
             for k, v in m.items()}, indent=2) + "\n")
        prof = None
        if run.scenario.command is not None and run.scenario.command.type == "profile":
            prof = "command_profile.csv"
            d.write_text(prof, run.slew.command.csv_text())
        d.write_text("scenario.toml", run.resolved_toml(prof))
        d.write_figure("three_axis.png", plot3(r, title=run.name), dpi=110)
    return m


# --------------------------------------------------------------------------------------------
# Resolved TOML
# --------------------------------------------------------------------------------------------
def _resolved_toml(run: Run3, profile_file: str | None = None) -> str:
    from ..scenario import dumps_toml
    sc = run.scenario
    data = sc.model_dump()
    if data.get("command") is None:
        data.pop("command", None)
    elif sc.command.type == "profile":
        data["command"]["interpolation"] = run.slew.command.interpolation
        if profile_file is not None:
            data["command"]["file"] = str(profile_file)
    p = run.plant
    data["plant"] = {"J": p.J.tolist(), "participation": p.participation.tolist(),
                     "frequencies": p.frequencies.tolist(), "damping": p.damping.tolist()}
    for k in ("wheels", "body_torque"):
        if data[k] is None:
            del data[k]
    if "wheels" in data and data["wheels"]["preset"] != "pyramid":
        data["wheels"].pop("cant_deg", None)

    def drop_none(d):
        if isinstance(d, dict):
            return {k: drop_none(v) for k, v in d.items() if v is not None}
        return d

    comments = {}
    for key, cls in (("", Scenario3), ("plant.", PlantSection), ("wheels.", WheelsSection),
                     ("body_torque.", BodyTorqueSection), ("slew.", SlewSection),
                     ("slew.reference.", ReferenceSection), ("command.", CommandSection),
                     ("controller.", type(sc.controller)), ("disturbance.", DisturbanceSection)):
        for k, f in cls.model_fields.items():
            if f.description:
                comments[key + k] = f.description
    src = f" (modal data from {sc.plant.modal_data})" if sc.plant.modal_data else (
        f" (modal data from {len(sc.plant.beams)} beams by assumed modes)" if sc.plant.beams
        else "")
    head = [f"# Resolved three-axis scenario {run.name!r} from {run.source}{src}.",
            "# Every value is written: loading this file repeats the run exactly."]
    return "\n".join(head) + "\n\n" + dumps_toml(drop_none(data), comments=comments) + "\n"
