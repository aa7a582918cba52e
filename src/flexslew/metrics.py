"""Performance metrics of a run: the registry :data:`METRICS` (see docs/metrics.md).

Today's ten keys (:data:`METRIC_KEYS`, the keys of ``SimResult.metrics()``) keep their meaning
for a step and are computed by the compiled ``metrics_kernel`` (:func:`compute_metrics`). The
registry adds metrics a mission sets (tracking error, time to hold an absolute pointing
tolerance, pointing error and jitter over a window, peak torque rate), each a :class:`Metric`:
its key (unit in the name), the series it needs, its parameters (unit, default), a one-line
definition for the docs table, and a NumPy function of one run's series. A user adds one with
:func:`register_metric`; :func:`get_metric` finds one by key (nearest key suggested).

Windows. A window ``[a, b]`` holds the samples with ``a <= t_k <= b`` (a bound within 1e-9 of a
sample period of a sample counts as on it); ``b = inf`` means the run's last sample. A window
that is empty, starts after the run or ends after the run (a finite ``b`` beyond the last
sample) is not measured: the metric is NaN, never a value over another window.
"""

from __future__ import annotations

import difflib
import math
import re
import types
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ._validate import _short, as_float, as_vector
from .errors import FlexslewError, ScenarioError, SimulationError

__all__ = [
    "METRIC_KEYS", "RESIDUAL_AFTER", "STEP_RELATIVE", "compute_metrics",
    "check_residual_after",
    "Param", "Metric", "METRICS", "register_metric", "get_metric", "evaluate",
    "run_inputs", "window_mask", "MetricSpec", "parse_metrics_table", "SERIES_NAMES",
]

#: The metric keys, in order. Units are in the names.
METRIC_KEYS = (
    "settling_time_s",      # last entry into the 2 % band of the slew (NaN: never settles)
    "overshoot_pct",        # max excursion beyond the target, % of the slew
    "final_error_deg",      # |theta(end) - target|
    "peak_torque_Nm",       # max |T| applied
    "saturation_fraction",  # share of samples with T at a limit
    "chattering_index",     # total variation of the applied torque per second, N m/s
    "control_effort_Nms",   # integral of |T| dt
    "peak_energy",          # max E, E = q'^T q' + q^T K_qq q over all modes
    "residual_energy",      # max E for t >= residual_after (default 30 s; NaN: after the run)
    "pointing_rms_deg",     # RMS of theta - target after settling
)

#: Start of the "residual" window, s (the paper: "almost no vibration after 30 s").
RESIDUAL_AFTER = 30.0

#: The step metrics measured relative to the slew angle: NaN when the hold angle is 0 (a scan
#: or a zero-net manoeuvre has no 2 % band; use the registry's absolute hold metrics).
STEP_RELATIVE = ("settling_time_s", "overshoot_pct", "pointing_rms_deg")


def check_residual_after(residual_after, duration=None, dt=None) -> float:
    """Validate the start of the residual window, s, and return it as the metrics kernel needs it.

    ``residual_after`` must be a finite number ``>= 0``. A window that starts after the run
    ends (``residual_after > duration``) holds no sample: ``residual_energy`` is then NaN
    ("not measured"), never the peak of the whole run. Decided in issue 9: an error would refuse
    every run shorter than the default 30 s window, and NaN is what every other metric reports
    when there is nothing to measure. Given ``duration`` and ``dt``, a start beyond the run is
    returned as ``duration + dt`` so that the kernel's sample index stays in range (a 1e300 s
    start would overflow it).
    """
    r = as_float("residual_after", residual_after, error=SimulationError, nonnegative=True,
                 hint="the start of the residual-vibration window in s")
    if duration is not None and dt is not None and r > duration:
        r = float(duration) + float(dt)
    return r


def compute_metrics(theta, torque, energy, dt: float, target: float, limits,
                    residual_after: float = RESIDUAL_AFTER) -> dict:
    """Metrics of one run from its sampled series (time along axis 0).

    Raises ``SimulationError`` for series of different lengths or non-finite values, a bad
    ``dt``, ``target`` or ``limits``, and a negative or non-finite ``residual_after``
    (:func:`check_residual_after`; a window beyond the run gives ``residual_energy = NaN``).
    """
    from ._kernels import metrics_kernel

    th = as_vector("theta", theta, error=SimulationError)
    T = as_vector("torque", torque, error=SimulationError, length=th.size,
                  hint="one value per sample of theta")
    E = as_vector("energy", energy, error=SimulationError, length=th.size,
                  hint="one value per sample of theta")
    if th.size < 2:
        raise SimulationError(f"theta: has {th.size} samples, a run has at least 2")
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    target = as_float("target", target, error=SimulationError, hint="the slew angle in rad")
    try:
        lo, hi = limits
    except (TypeError, ValueError):
        raise SimulationError(f"limits = {limits!r}: must be a (u_min, u_max) pair, N m") from None
    lo = as_float("limits[0]", lo, error=SimulationError)
    hi = as_float("limits[1]", hi, error=SimulationError)
    residual_after = check_residual_after(residual_after, (th.size - 1) * dt, dt)
    out = np.empty(len(METRIC_KEYS))
    col = lambda a: np.ascontiguousarray(a).reshape(-1, 1)  # noqa: E731
    metrics_kernel(col(th), col(T), col(E), 0, dt, target, lo, hi, residual_after, out)
    res = {k: float(v) for k, v in zip(METRIC_KEYS, out)}
    if target == 0.0:            # no slew: nothing to settle into, no overshoot of it
        res.update({k: math.nan for k in STEP_RELATIVE})
    return res


# ============================================================================ the registry
#: Names a metric may need: the series of ``SimResult`` (arrays, one value per sample) and three
#: run inputs: ``dt`` (the sample period, s), ``target`` (the step's target, rad:
#: ``reference.target``) and ``limits`` (the actuator's ``(u_min, u_max)``, N m).
SERIES_NAMES = ("t", "theta", "theta_rate", "torque_command", "torque", "S", "gamma", "energy",
                "theta_ref", "theta_ref_rate", "torque_ref", "command", "disturbance")
RUN_INPUTS = ("dt", "target", "limits")

_KEY = re.compile(r"[a-z][a-z0-9]*(_[A-Za-z0-9]+)*")


@dataclass(frozen=True)
class Param:
    """A parameter of a metric, in the unit its name ends with.

    ``default``: a number, or None (the user must give it, unless ``from_run`` says where the run
    supplies it: ``end_time_s`` and ``hold_deg`` from the run's command, ``residual_after_s``
    from the run's ``residual_after``). ``minimum``: the lowest value accepted (``strict``: the
    value must exceed it); ``allow_inf``: ``inf`` accepted (a window to the run's end).
    """

    name: str
    unit: str
    doc: str
    default: float | None = None
    from_run: str = ""
    minimum: float = -math.inf
    strict: bool = False
    allow_inf: bool = False

    def check(self, value, *, error=SimulationError, where: str = "") -> float:
        """``value`` as a float within this parameter's range, or ``error`` naming it."""
        name = f"{where}{self.name}"
        hint = f"pass {self.doc} in {self.unit}"
        if isinstance(value, (str, bytes)):
            raise error(f"{name} = {_short(value)}: must be a number, not a string; {hint}")
        if self.allow_inf and not isinstance(value, (bool, np.bool_)):
            try:
                if float(value) == math.inf:
                    return math.inf
            except (TypeError, ValueError, OverflowError):
                pass
        x = as_float(name, value, error=error, hint=hint)
        if x < self.minimum or (self.strict and x == self.minimum):
            op = ">" if self.strict else ">="
            raise error(f"{name} = {x!r}: must be {op} {self.minimum:g} {self.unit}; {hint}")
        return x

    def describe(self) -> str:
        """``name = default unit`` for the docs table."""
        if self.from_run:
            d = f"from the run ({self.from_run})"
        elif self.default is None:
            d = "required"
        elif self.default == math.inf:
            d = "inf (end of run)"
        else:
            d = f"{self.default:g} {self.unit}"
        return f"`{self.name}` = {d}"


@dataclass(frozen=True)
class Metric:
    """One registered metric (a row of :data:`METRICS` and of the table in docs/metrics.md).

    ``key``: snake_case, ending with ``_<unit>`` (today's ten keep their names); ``unit``;
    ``needs``: names from :data:`SERIES_NAMES` and :data:`RUN_INPUTS`; ``params``;
    ``formula``, ``window``: one line each for the docs; ``function(s, p) -> float``: ``s`` maps
    each needed name to its validated array (``dt``, ``target`` floats, ``limits`` a pair), ``p``
    each parameter to its value in its unit; pure NumPy, NaN when there is nothing to measure.
    ``kernel``: computed by the compiled ``metrics_kernel`` (one of :data:`METRIC_KEYS`).
    """

    key: str
    unit: str
    needs: tuple
    params: tuple
    formula: str
    window: str
    function: Callable
    kernel: bool = False

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def __call__(self, series: Mapping, *, command=None, **params) -> float:
        """This metric of one run: ``series`` maps the needed names to values."""
        return evaluate((self.key,), series, params, command=command)[self.key]


_METRICS: dict[str, Metric] = {}
#: The registered metrics by key (read-only view; add with :func:`register_metric`).
METRICS = types.MappingProxyType(_METRICS)


def register_metric(metric: Metric | None = None, /, **fields_) -> Metric:
    """Add a metric to :data:`METRICS` and return it.

    Give a :class:`Metric`, or its fields as keywords (``key, unit, needs, params, formula,
    window, function``). Refused (``FlexslewError``): a key taken, not snake_case or not ending
    with ``_<unit>`` (unit ``1``: dimensionless, no suffix needed), a need that is not a series
    name or run input, a parameter that is not a :class:`Param` or is declared twice, an empty
    definition, a function that is not callable.
    """
    if metric is None:
        try:
            metric = Metric(**fields_)
        except TypeError as exc:
            raise FlexslewError(f"register_metric: {exc}; give key, unit, needs, params, formula, "
                                f"window and function") from None
    elif fields_:
        raise FlexslewError("register_metric: give a Metric or its fields, not both")
    return _register(metric, check_suffix=True)


def _register(m: Metric, *, check_suffix: bool) -> Metric:
    if not isinstance(m, Metric):
        raise FlexslewError(f"register_metric({_short(m)}): must be a flexslew.metrics.Metric")
    if not (isinstance(m.key, str) and _KEY.fullmatch(m.key)):
        raise FlexslewError(f"metric key = {_short(m.key)}: must be snake_case (letters, digits, "
                            f"underscores), e.g. 'hold_error_rms_deg'")
    if m.key in _METRICS:
        raise FlexslewError(f"metric key = {m.key!r}: already registered; choose another key")
    if not (isinstance(m.unit, str) and m.unit):
        raise FlexslewError(f"metric {m.key!r}: unit = {_short(m.unit)}: must be a unit text "
                            f"such as 's', 'deg', 'Nm' ('1' for dimensionless)")
    if check_suffix and m.unit != "1" and not m.key.endswith("_" + m.unit):
        raise FlexslewError(f"metric key = {m.key!r}: must end with '_{m.unit}' (its unit in "
                            f"the name), e.g. '{m.key}_{m.unit}'")
    if not isinstance(m.needs, tuple) or not m.needs:
        raise FlexslewError(f"metric {m.key!r}: needs = {_short(m.needs)}: must be a non-empty "
                            f"tuple of series names")
    for n in m.needs:
        if n not in SERIES_NAMES + RUN_INPUTS:
            near = difflib.get_close_matches(str(n), SERIES_NAMES + RUN_INPUTS, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise FlexslewError(f"metric {m.key!r}: needs {_short(n)}: not a series of SimResult "
                                f"nor a run input (known: {', '.join(SERIES_NAMES + RUN_INPUTS)})"
                                f"{hint}")
    if not isinstance(m.params, tuple) or not all(isinstance(p, Param) for p in m.params):
        raise FlexslewError(f"metric {m.key!r}: params = {_short(m.params)}: must be a tuple of "
                            f"flexslew.metrics.Param")
    names = [p.name for p in m.params]
    if len(set(names)) != len(names):
        raise FlexslewError(f"metric {m.key!r}: a parameter is declared twice in {names}")
    for p in m.params:
        other = _param_decl(p.name)
        if other is not None and (other.unit, other.from_run) != (p.unit, p.from_run):
            raise FlexslewError(f"metric {m.key!r}: parameter {p.name!r} is declared by another "
                                f"metric with unit {other.unit!r}; a shared name must mean the "
                                f"same thing (same unit and source)")
    for what in ("formula", "window"):
        if not (isinstance(getattr(m, what), str) and getattr(m, what).strip()):
            raise FlexslewError(f"metric {m.key!r}: {what} must be a one-line text for the docs")
    if not callable(m.function):
        raise FlexslewError(f"metric {m.key!r}: function = {_short(m.function)}: must be "
                            f"callable as function(series, params) -> float")
    _METRICS[m.key] = m
    return m


def _param_decl(name: str) -> Param | None:
    for m in _METRICS.values():
        for p in m.params:
            if p.name == name:
                return p
    return None


def get_metric(key) -> Metric:
    """The registered metric ``key``, or a ``FlexslewError`` naming the nearest key."""
    if isinstance(key, str) and key in _METRICS:
        return _METRICS[key]
    hint = ""
    if isinstance(key, str):
        near = difflib.get_close_matches(key.lower(), list(_METRICS), n=1, cutoff=0.5)
        hint = f"; did you mean {near[0]!r}?" if near else ""
    raise FlexslewError(f"metric {_short(key)}: not a registered metric{hint} (registered: "
                        f"{', '.join(_METRICS)}; add one with flexslew.metrics.register_metric)")


def parameter_names() -> tuple:
    """Every parameter name a registered metric declares (the keys of a ``[metrics]`` table)."""
    seen = {}
    for m in _METRICS.values():
        for p in m.params:
            seen.setdefault(p.name, p)
    return tuple(seen)


def check_parameter(name: str, value, *, error=SimulationError, where: str = "") -> float:
    """``value`` checked as every registered metric that declares parameter ``name`` checks it
    (its type and range: :meth:`Param.check`), whether or not a metric asked for takes it."""
    out = None
    for m in _METRICS.values():
        for p in m.params:
            if p.name == name:
                out = p.check(value, error=error, where=where)
    return out


# ============================================================================ evaluation
def run_inputs(command) -> dict:
    """``{"end_time_s": ..., "hold_deg": ...}`` from a :class:`flexslew.command.Command`
    (``end_time``, ``final``; no ``hold_deg`` if the command never comes to a hold)."""
    from .command import Command

    if not isinstance(command, Command):
        raise SimulationError(f"command = {_short(command)}: must be a flexslew.command.Command "
                              f"(or give end_time_s and hold_deg as numbers)")
    out = {"end_time_s": float(command.end_time)}
    if command.final is not None:
        out["hold_deg"] = math.degrees(float(command.final))
    return out


def window_mask(t: np.ndarray, start: float, end: float) -> np.ndarray | None:
    """Samples of ``t`` in ``[start, end]`` (see the module docstring), or None when the window is
    not measured (empty, or reaching beyond the run)."""
    n = t.size
    if n == 0:
        return None
    step = (t[-1] - t[0]) / (n - 1) if n > 1 else 1.0
    tol = 1e-9 * step
    if end != math.inf and end > t[-1] + tol:
        return None
    mask = (t >= start - tol) & (t <= end + tol)
    return mask if mask.any() else None


def _series(name, value, n):
    if name == "limits":
        try:
            lo, hi = value
        except (TypeError, ValueError):
            raise SimulationError(f"limits = {_short(value)}: must be a (u_min, u_max) pair, "
                                  f"N m") from None
        return (as_float("limits[0]", lo, error=SimulationError),
                as_float("limits[1]", hi, error=SimulationError))
    if name == "dt":
        return as_float("dt", value, error=SimulationError, positive=True,
                        hint="the sample period in s")
    if name == "target":
        return as_float("target", value, error=SimulationError, hint="the slew angle in rad")
    return as_vector(name, value, error=SimulationError, length=n,
                     hint="one value per sample of the run")


def evaluate(keys, series: Mapping, params: Mapping | None = None, *, command=None,
             defaults: Mapping | None = None, strict: bool = True,
             error=SimulationError) -> dict:
    """The metrics ``keys`` (registered keys, in that order) of one run.

    ``series`` maps each needed name (:data:`SERIES_NAMES`, :data:`RUN_INPUTS`) to its values;
    ``params`` the metrics' parameters in their units; ``command`` (a Command) supplies
    ``end_time_s`` and ``hold_deg`` when they are not given; ``defaults`` (the run's values,
    e.g. ``residual_after_s``) fill what is still missing. ``strict``: a parameter no requested
    metric takes is an error (a typo), else ignored. Raises ``error`` (a FlexslewError) naming
    the metric, the parameter or the series at fault.
    """
    if isinstance(keys, str):
        keys = (keys,)
    keys = tuple(keys)
    if not isinstance(series, Mapping):
        raise error(f"series = {_short(series)}: must map series names (t, theta, ...) to their "
                    f"values, e.g. {{'t': t, 'theta': theta}}")
    ms = [get_metric(k) for k in keys]
    if len(set(keys)) != len(keys):
        raise error(f"metrics {list(keys)}: a key is asked for twice")
    params = dict(params or {})
    declared = {p.name for m in ms for p in m.params}
    if strict:
        for name in params:
            if name not in declared:
                users = [m.key for m in _METRICS.values() if any(p.name == name for p in m.params)]
                near = difflib.get_close_matches(str(name), sorted(declared) or parameter_names(),
                                                 n=1)
                guess = f"; did you mean {near[0]!r}?" if near else ""
                hint = (f"it is a parameter of {', '.join(users)}" if users else
                        f"not a parameter of any metric{guess}")
                raise error(f"metric parameter {_short(name)} = {_short(params[name])}: none of "
                            f"the metrics asked for ({', '.join(keys)}) takes it; {hint}")
    if command is not None:
        for k, v in run_inputs(command).items():
            params.setdefault(k, v)
    for k, v in (defaults or {}).items():
        params.setdefault(k, v)
    # series: validated once, each to the length of the first array needed
    need = [n for m in ms for n in m.needs]
    n0 = None
    s = {}
    for name in dict.fromkeys(need):
        if name not in series:
            who = [m.key for m in ms if name in m.needs]
            raise error(f"series {name!r}: missing; {', '.join(who)} needs it")
        if name in RUN_INPUTS:
            s[name] = _series(name, series[name], None)
        else:
            v = _series(name, series[name], n0)
            n0 = v.size if n0 is None else n0
            s[name] = v
    out = {}
    kernel_cache = {}
    for m in ms:
        p = {}
        for d in m.params:
            if d.name in params:
                p[d.name] = d.check(params[d.name], error=error, where="")
            elif d.default is not None and not d.from_run:
                p[d.name] = d.default
            else:
                src = (f"it comes from the run ({d.from_run}); pass {d.name}=... or a command"
                       if d.from_run else f"pass {d.name}=... ({d.doc}, {d.unit})")
                raise error(f"metric {m.key!r}: parameter {d.name} not given: {src}")
        if p.get("window_end_s", math.inf) < p.get("window_start_s", 0.0):
            raise error(f"metric {m.key!r}: window_end_s = {p['window_end_s']!r}: must be >= "
                        f"window_start_s = {p['window_start_s']!r} s (the window [start, end])")
        if m.kernel:
            ra = p.get("residual_after_s", RESIDUAL_AFTER)
            if ra not in kernel_cache:
                kernel_cache[ra] = compute_metrics(s["theta"], s["torque"], s["energy"], s["dt"],
                                                   s["target"], s["limits"], ra)
            out[m.key] = kernel_cache[ra][m.key]
        else:
            out[m.key] = float(m.function({k: s[k] for k in m.needs}, p))
    return out


# ============================================================================ definitions
_END = Param("end_time_s", "s", "the manoeuvre's end time", from_run="the command's end_time",
             minimum=0.0, allow_inf=True)
_HOLD = Param("hold_deg", "deg", "the hold angle after the manoeuvre",
              from_run="the command's final angle")
_TOL = Param("tolerance_deg", "deg", "the absolute pointing tolerance about the hold angle",
             minimum=0.0, strict=True)
_W0 = Param("window_start_s", "s", "the start of the pointing window", minimum=0.0)
_W1 = Param("window_end_s", "s", "the end of the pointing window (inf: the run's end)",
            default=math.inf, minimum=0.0, allow_inf=True)
_RES = Param("residual_after_s", "s", "the start of the residual-vibration window",
             from_run="the run's residual_after, default 30 s", minimum=0.0)


def _kernel_only(s, p):  # never called: evaluate() computes kernel metrics in one kernel call
    raise AssertionError("kernel metrics are computed by compute_metrics")


_K = ("theta", "torque", "energy", "dt", "target", "limits")
for _key, _unit, _formula, _window in (
    ("settling_time_s", "s", "t_{k+1}, k the last sample with |θ − θ_f| > 0.02·|θ_f| "
     "(θ_f = the hold angle: the command's final angle, reference.target for the default "
     "step; 0 if none); NaN if the last sample is outside, or θ_f = 0 (a scan)", "whole run"),
    ("overshoot_pct", "%", "max(0, (max sgn(θ_f)·θ − |θ_f|) / |θ_f|) · 100; NaN if θ_f = 0",
     "whole run"),
    ("final_error_deg", "deg", "|θ(t_N) − θ_f|", "last sample"),
    ("peak_torque_Nm", "N m", "max |T|, T the applied torque", "whole run"),
    ("saturation_fraction", "1", "share of samples with T ≥ u_max(1 − 1e-9) or "
     "T ≤ u_min(1 − 1e-9)", "whole run"),
    ("chattering_index", "N m/s", "Σ |T_{k+1} − T_k| / (N·dt)", "whole run"),
    ("control_effort_Nms", "N m s", "Σ_{k<N} |T_k|·dt", "whole run"),
    ("peak_energy", "E", "max E, E = q'ᵀq' + qᵀK_qq q (all modes of the true plant)",
     "whole run"),
    ("residual_energy", "E", "max E (NaN: no sample in the window)",
     "t ≥ residual_after_s"),
    ("pointing_rms_deg", "deg", "√(mean (θ − θ_f)²); NaN if never settled or θ_f = 0",
     "from settling_time_s to the end"),
):
    _register(Metric(_key, _unit, _K, (_RES,) if _key == "residual_energy" else (),
                     _formula + " (compiled kernel)", _window,
                     _kernel_only, kernel=True), check_suffix=False)


def _err_window(s, p, ref, start, end, deg=True):
    mask = window_mask(s["t"], start, end)
    if mask is None:
        return None
    e = s["theta"][mask] - (s[ref][mask] if isinstance(ref, str) else ref)
    return np.degrees(e) if deg else e


def _rms(e):
    return math.nan if e is None else float(np.sqrt(np.mean(np.square(e))))


def _amax(e):
    return math.nan if e is None else float(np.max(np.abs(e)))


def _tracking(ref, stat):
    def f(s, p):
        return stat(_err_window(s, p, ref, 0.0, p["end_time_s"]))
    return f


def _hold_err(s, p):
    return _err_window(s, p, math.radians(p["hold_deg"]), p["window_start_s"], p["window_end_s"])


def _hold_rms(s, p):
    return _rms(_hold_err(s, p))


def _hold_max(s, p):
    return _amax(_hold_err(s, p))


def _jitter(s, p):
    mask = window_mask(s["t"], p["window_start_s"], p["window_end_s"])
    if mask is None:
        return math.nan
    th = np.degrees(s["theta"][mask])
    return float(th.max() - th.min())


def _hold_entry(s, p):
    t, end = s["t"], p["end_time_s"]
    if end == math.inf:
        return math.nan
    mask = window_mask(t, end, math.inf)
    if mask is None:
        return math.nan
    idx = np.flatnonzero(mask)
    out = np.abs(np.degrees(s["theta"][idx] - math.radians(p["hold_deg"]))) > p["tolerance_deg"]
    if out[-1]:
        return math.nan
    k = idx[np.flatnonzero(out)[-1] + 1] if out.any() else idx[0]
    return max(0.0, float(t[k] - end))


def _torque_rate(s, p):
    t, T = s["t"], s["torque"]
    if t.size < 2:
        return math.nan
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise SimulationError("t: must increase strictly (the torque rate divides by Δt)")
    return float(np.max(np.abs(np.diff(T)) / dt))


_MAN = "[0, end_time_s] (NaN if the manoeuvre ends after the run)"
_WIN = "[window_start_s, window_end_s]"
for _m in (
    Metric("tracking_rms_deg", "deg", ("t", "theta", "theta_ref"), (_END,),
           "√(mean (θ − θ_ref)²), θ_ref the reference the loop follows (θ_m)", _MAN,
           _tracking("theta_ref", _rms)),
    Metric("tracking_max_deg", "deg", ("t", "theta", "theta_ref"), (_END,),
           "max |θ − θ_ref|", _MAN, _tracking("theta_ref", _amax)),
    Metric("command_error_rms_deg", "deg", ("t", "theta", "command"), (_END,),
           "√(mean (θ − r_s)²), r_s the (shaped) command series (includes the lag of the "
           "reference model)", _MAN, _tracking("command", _rms)),
    Metric("command_error_max_deg", "deg", ("t", "theta", "command"), (_END,),
           "max |θ − r_s|", _MAN, _tracking("command", _amax)),
    Metric("hold_entry_time_s", "s", ("t", "theta"), (_TOL, _END, _HOLD),
           "t_k − end_time_s, t_k the first sample ≥ end_time_s from which "
           "|θ − θ_hold| ≤ tolerance_deg to the run's end; NaN if the last sample is outside",
           "[end_time_s, end of run] (NaN if end_time_s is after the run or inf)", _hold_entry),
    Metric("hold_error_rms_deg", "deg", ("t", "theta"), (_W0, _W1, _HOLD),
           "√(mean (θ − θ_hold)²)", _WIN, _hold_rms),
    Metric("hold_error_max_deg", "deg", ("t", "theta"), (_W0, _W1, _HOLD),
           "max |θ − θ_hold|", _WIN, _hold_max),
    Metric("hold_jitter_pp_deg", "deg", ("t", "theta"), (_W0, _W1),
           "max θ − min θ (peak to peak)", _WIN, _jitter),
    Metric("peak_torque_rate_Nm_s", "Nm_s", ("t", "torque"), (),
           "max |T_{k+1} − T_k| / (t_{k+1} − t_k), T the applied torque", "whole run",
           _torque_rate),
):
    _register(_m, check_suffix=True)
del _m, _key, _unit, _formula, _window


# ============================================================================ [metrics] table
@dataclass(frozen=True)
class MetricSpec:
    """The validated parameters of a ``[metrics]`` table (:func:`parse_metrics_table`)."""

    params: Mapping = field(default_factory=dict)

    def keys(self) -> tuple:
        """:data:`METRIC_KEYS` and every other registered metric whose parameters are all given
        here or come from the run."""
        extra = [m.key for m in _METRICS.values() if m.key not in METRIC_KEYS and all(
            p.name in self.params or p.from_run or p.default is not None for p in m.params)]
        return METRIC_KEYS + tuple(extra)

    def compute(self, result, keys=None, *, command=None) -> dict:
        """``result.metrics(*keys)`` with these parameters (default keys: :meth:`keys`); a
        parameter the chosen metrics do not take is ignored."""
        return result._metrics(tuple(self.keys() if keys is None else keys), self.params,
                               command=command, strict=False)


def parse_metrics_table(table, *, where: str = "[metrics]", error=ScenarioError) -> MetricSpec:
    """Validate a ``[metrics]`` table (``{name: value}``, names from the registered metrics'
    parameters: ``tolerance_deg``, ``window_start_s``, ``window_end_s``, ``residual_after_s``,
    ``end_time_s``, ``hold_deg``, and any a user-registered metric declares) into a
    :class:`MetricSpec`. Raises ``error`` naming ``where.key``, the value, the constraint and the
    fix; an unknown key names the nearest one."""
    if table is None:
        return MetricSpec(types.MappingProxyType({}))
    if not isinstance(table, Mapping):
        raise error(f"{where} = {_short(table)}: must be a table of metric parameters, e.g. "
                    f"tolerance_deg = 0.01")
    known = parameter_names()
    out = {}
    for name, value in table.items():
        decl = _param_decl(name) if isinstance(name, str) else None
        if decl is None:
            near = difflib.get_close_matches(str(name), known, n=1, cutoff=0.5)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise error(f"{where}.{name}: unknown metric parameter; {hint}known: "
                        f"{', '.join(known)}")
        out[name] = decl.check(value, error=error, where=f"{where}.")
    if out.get("window_end_s", math.inf) < out.get("window_start_s", 0.0):
        raise error(f"{where}.window_end_s = {out['window_end_s']!r}: must be >= "
                    f"window_start_s = {out['window_start_s']!r} s")
    return MetricSpec(types.MappingProxyType(out))
