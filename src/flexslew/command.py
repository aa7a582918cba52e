"""Commands: what the spacecraft is asked to do (see docs/manoeuvres.md).

A :class:`Command` gives the commanded hub angle, rate and acceleration at any time,
``sample(t) -> (theta, rate, accel)`` in rad, rad/s, rad/s^2, exactly (closed form or the stated
interpolant), vectorised over ``t``. Before ``t = 0`` every command holds its ``initial`` angle;
after ``end_time`` it holds its ``final`` angle with zero rate and acceleration. Every piece is
right-continuous: at a breakpoint the value of the piece that starts there is returned.

Types: :class:`Step` (today's behaviour, meant for the reference model), :class:`Profile` (from
samples, a CSV file or a callable), the sized rest-to-rest profiles :class:`SCurve`,
:class:`Versine`, :class:`Cycloidal`, :class:`BangBang`, the zero-net scans :class:`SineScan`,
:class:`RasterScan`, and :func:`shaped` (any command convolved with a Shaper).

Errors: invalid parameters, arrays and callables raise :class:`~flexslew.errors.SimulationError`;
a CSV file that cannot be read or validated raises :class:`~flexslew.errors.ScenarioError`
naming the file, the row and the column.
"""

from __future__ import annotations

import csv
import io
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._validate import as_float, as_int
from .errors import ScenarioError, SimulationError
from .shaping import Shaper
from .shaping._core import TIME_TOL

#: the smallest slew angle, rad (1 nrad, 0.2 milliarcseconds: below any attitude step). The
#: step metrics divide by the slew: a 1e-300 rad one reported an overshoot of 7.7e300 %; a
#: ReferenceModel refuses a smaller target, and a command ending closer to 0 holds at 0
MIN_TARGET = 1e-9

__all__ = [
    "Command", "Step", "Profile", "SCurve", "Versine", "Cycloidal", "BangBang",
    "SineScan", "RasterScan", "Shaped", "shaped",
    "required_torque", "torque_ratio", "torque_warning", "DEFAULT_MARGIN", "TorqueWarning",
]

#: Share of the torque limit a sized profile may use (``a_max = margin * u_max / J``); the rest
#: is left to the feedback loop (disturbances, modal reaction, model error).
DEFAULT_MARGIN = 0.8
_E = SimulationError


class TorqueWarning(UserWarning):
    """A command asks for more torque than the actuator has (issued before the run)."""


# ------------------------------------------------------------------------------ protocol
class Command(ABC):
    """What the spacecraft is asked to do: an angle history with its rate and acceleration.

    Subclasses implement :meth:`sample` and the properties :attr:`end_time`, :attr:`initial`,
    :attr:`final`; peaks default to an exact or polished numerical maximum over the breakpoints.
    """

    @abstractmethod
    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta, rate, accel)`` at times ``t`` (s), arrays shaped like ``t``."""

    @property
    @abstractmethod
    def end_time(self) -> float:
        """Time (s) after which the command is constant (the manoeuvre's end)."""

    @property
    @abstractmethod
    def initial(self) -> float:
        """Angle (rad) held before ``t = 0``."""

    @property
    @abstractmethod
    def final(self) -> float | None:
        """Angle (rad) held after :attr:`end_time`; None if the command never ends."""

    @property
    def hold(self) -> float:
        """The angle (rad) the step metrics (final error, overshoot, settling) measure
        against: :attr:`final`, or 0 for a command that never ends (a scan) or ends within
        ``MIN_TARGET`` of 0 (a profile back to 0 ends at -2e-17 after rounding: no slew to
        measure a step against)."""
        f = self.final
        return 0.0 if f is None or abs(f) < MIN_TARGET else float(f)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times (s) where a piece starts or ends (theta, rate or accel may change law)."""
        return (0.0, float(self.end_time))

    @property
    def needs_reference(self) -> bool:
        """True if the command has an impulsive derivative (a step) and must be fed through the
        reference model rather than used directly as the reference."""
        return False

    @property
    def _feature_time(self) -> float:
        """Shortest time scale (s) of variation inside a piece (for numerical peaks)."""
        return math.inf

    @cached_property
    def _peaks(self) -> tuple[float, float]:
        return _numeric_peaks(self)

    @property
    def peak_rate(self) -> float:
        """``max_t |rate(t)|`` in rad/s (inf for a step)."""
        return self._peaks[0]

    @property
    def peak_accel(self) -> float:
        """``max_t |accel(t)|`` in rad/s^2 (inf for a step)."""
        return self._peaks[1]

    def on_grid(self, steps, dt) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The command at ``t_k = k * dt``, ``k = 0..steps``: three arrays of ``steps + 1``."""
        n = as_int("steps", steps, error=_E, lo=0, hint="pass the number of controller steps")
        h = as_float("dt", dt, error=_E, positive=True, hint="pass the sample period in s")
        return self.sample(np.arange(n + 1) * h)

    def shaped(self, shaper: Shaper) -> "Shaped":
        """This command convolved with ``shaper`` (see :func:`shaped`)."""
        return shaped(self, shaper)


def _times(t) -> np.ndarray:
    try:
        tt = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise _E(f"t = {t!r}: must be real times in s") from None
    if not np.all(np.isfinite(tt)):
        raise _E("t: contains NaN or inf; sample the command at finite times in s")
    return tt


def _angle(name, value):
    return as_float(name, value, error=_E, hint="pass an angle in rad (use the *_deg "
                                                "constructor for degrees)")


def _pos(name, value, unit, *, allow_inf=False):
    """A limit > 0 in ``unit``; ``+inf`` (no limit) accepted when ``allow_inf``."""
    if allow_inf and isinstance(value, (int, float, np.floating)) and value == math.inf:
        return math.inf
    return as_float(name, value, error=_E, positive=True, hint=f"pass it in {unit}" +
                    (" (inf for no limit)" if allow_inf else ""))


def _square(x: float) -> float:
    """``x ** 2``, ``inf`` beyond the float range (where ``**`` raises OverflowError)."""
    try:
        return x ** 2
    except OverflowError:
        return math.inf


def _below_cubic(A: float, a: float, j: float) -> bool:
    """``A < 2 a^3 / j^2`` (the S-curve's acceleration limit not reached) for positive finite
    ``A, a, j``, also where the powers leave the float range (then compared in logarithms;
    found by the scenario fuzz: a torque limit of 1.8e308 N m gives a = 4.8e306 rad/s^2)."""
    try:
        return A < 2 * a ** 3 / j ** 2
    except (OverflowError, ZeroDivisionError):
        return math.log(A) + 2 * math.log(j) < math.log(2) + 3 * math.log(a)


def _numeric_peaks(cmd: Command) -> tuple[float, float]:
    """max |rate|, max |accel| over [0, end_time]: dense sample of every piece (64 points per
    piece or per feature time, fewer -- down to 4 -- beyond 3000 pieces, the left limit at each
    piece's end included), the three best samples of each polished by a bounded scalar search
    (``xatol`` 1e-9 of the bracket)."""
    from scipy.optimize import minimize_scalar

    end = float(cmd.end_time)
    if not math.isfinite(end):
        raise _E("the command never ends: its peak rate and acceleration are not defined on "
                 "[0, inf); give it a duration")
    b = np.unique(np.clip(np.asarray(cmd.breakpoints, dtype=float), 0.0, end))
    if b.size < 2 or end == 0.0:
        _, r, a = cmd.sample(np.array([0.0]))
        return float(abs(r[0])), float(abs(a[0]))
    grids, feat = [], cmd._feature_time
    per = int(np.clip(200_000 // (b.size - 1), 4, 64))   # points per piece (or per feature)
    for lo, hi in zip(b[:-1], b[1:]):
        n = per * max(1, min(3000, math.ceil((hi - lo) / feat) if math.isfinite(feat) else 1))
        g = np.linspace(lo, hi, n + 1)[:-1]
        grids.append(np.append(g, hi - 1e-9 * (hi - lo)))
    tt = np.concatenate(grids + [b[-1:]])
    _, r, a = cmd.sample(tt)
    out = []
    for k, vals in ((1, np.abs(r)), (2, np.abs(a))):
        best = float(vals.max())
        for i in np.argsort(vals)[-3:]:
            j = np.searchsorted(b, tt[i], side="right")
            lo = max(tt[max(i - 1, 0)], b[max(j - 1, 0)])
            hi = min(tt[min(i + 1, tt.size - 1)], b[min(j, b.size - 1)])
            if hi - lo <= 0:
                continue
            res = minimize_scalar(lambda x: -abs(float(cmd.sample(np.array([x]))[k][0])),
                                  bounds=(lo, hi), method="bounded",
                                  options={"xatol": 1e-9 * (hi - lo)})
            best = max(best, -float(res.fun))
        out.append(best)
    return out[0], out[1]


# ------------------------------------------------------------------------------ step
@dataclass(frozen=True)
class Step(Command):
    """A step to ``target`` (rad) at ``t = 0``: ``theta = target`` for ``t >= 0`` (``start``
    before), rate and accel 0.

    Its true derivative is an impulse (rate and accel are reported 0, peaks inf), so a step is
    meant to go through the reference model (:attr:`needs_reference` is True): today's behaviour.
    """

    target: float
    start: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "target", _angle("target", self.target))
        object.__setattr__(self, "start", _angle("start", self.start))

    @classmethod
    def from_deg(cls, target_deg, start_deg=0.0) -> "Step":
        """A step given in degrees."""
        return cls(math.radians(_angle("target_deg", target_deg)),
                   math.radians(_angle("start_deg", start_deg)))

    def sample(self, t):
        tt = _times(t)
        theta = np.where(tt >= 0.0, self.target, self.start)
        return theta, np.zeros_like(tt), np.zeros_like(tt)

    end_time = property(lambda self: 0.0)
    initial = property(lambda self: self.start)
    final = property(lambda self: self.target)
    needs_reference = property(lambda self: self.target != self.start)
    breakpoints = property(lambda self: (0.0,))

    @property
    def _peaks(self):
        return (math.inf, math.inf) if self.target != self.start else (0.0, 0.0)


# ------------------------------------------------------------------------------ rest to rest
class _RestToRest(Command):
    """A rest-to-rest slew by ``angle`` from ``start``: the subclass gives the profile of
    ``|angle|`` on ``0 <= tau < T`` (:meth:`_positive`); a negative angle is its mirror."""

    angle: float
    start: float

    def _check(self):
        object.__setattr__(self, "angle", _angle("angle", self.angle))
        object.__setattr__(self, "start", _angle("start", self.start))

    @abstractmethod
    def _positive(self, tau: np.ndarray): ...

    def sample(self, t):
        tt = _times(t)
        T, A, s = self.end_time, abs(self.angle), math.copysign(1.0, self.angle)
        if A == 0.0 or T == 0.0:
            c = np.full_like(tt, self.start + self.angle)
            return np.where(tt >= 0.0, c, self.start), np.zeros_like(tt), np.zeros_like(tt)
        th, r, a = self._positive(np.clip(tt, 0.0, T))
        inside = (tt >= 0.0) & (tt < T)
        theta = self.start + s * np.where(tt >= T, A, np.where(tt < 0.0, 0.0, th))
        return theta, s * np.where(inside, r, 0.0), s * np.where(inside, a, 0.0)

    initial = property(lambda self: self.start)
    final = property(lambda self: self.start + self.angle)

    @classmethod
    def from_torque(cls, angle, torque, J, *, margin=DEFAULT_MARGIN, start=0.0, **limits):
        """Sized with ``max_accel = margin * torque / J`` (torque in N m, J in kg m^2; margin in
        (0, 1], default 0.8 leaves 20 % of the actuator to the feedback loop); other limits
        (``max_rate``, ``max_jerk`` where the type has them) are passed on."""
        u = as_float("torque", torque, error=_E, positive=True, hint="pass the limit in N m")
        j = as_float("J", J, error=_E, positive=True, hint="pass the total inertia in kg m^2")
        m = as_float("margin", margin, error=_E, positive=True)
        if m > 1.0:
            raise _E(f"margin = {m}: must be in (0, 1] (the share of the torque limit the "
                     "profile may use)")
        return cls.from_limits(angle, m * u / j, start=start, **limits)


class _Timed(_RestToRest):
    """A fixed-shape profile of duration T whose peaks scale as ``A / T`` and ``A / T^2``."""

    _KR: float  # peak rate = _KR * A / T
    _KA: float  # peak accel = _KA * A / T^2

    def __post_init__(self):
        self._check()
        object.__setattr__(self, "duration", as_float(
            "duration", self.duration, error=_E, positive=self.angle != 0.0, nonnegative=True,
            hint="pass the manoeuvre time in s"))
        if self.angle != 0.0 and not math.isfinite(self._peaks[1]):
            # found by the scenario fuzz: a 1e-300 s cycloidal slew sampled NaN (inf * 0)
            raise _E(f"duration = {self.duration!r} s: too short for an angle of "
                     f"{abs(self.angle):.6g} rad, the peak acceleration {self._KA:.6g} |angle| / "
                     f"duration^2 overflows; give a longer duration, or use a step")

    end_time = property(lambda self: self.duration)

    @classmethod
    def for_duration(cls, angle, duration, *, start=0.0):
        """The profile that slews by ``angle`` in ``duration`` s."""
        return cls(angle, duration, start)

    @classmethod
    def from_limits(cls, angle, max_accel, *, max_rate=math.inf, start=0.0):
        """The shortest profile of this shape within ``max_accel`` (rad/s^2) and ``max_rate``
        (rad/s): ``T = max(sqrt(K_a |A| / a), K_r |A| / v)``."""
        A = abs(_angle("angle", angle))
        a = _pos("max_accel", max_accel, "rad/s^2")
        v = _pos("max_rate", max_rate, "rad/s", allow_inf=True)
        T = max(math.sqrt(cls._KA * A / a), cls._KR * A / v)
        return cls(angle, T, start)

    @property
    def _peaks(self):
        A, T = abs(self.angle), self.duration
        if A == 0.0:
            return 0.0, 0.0
        T2 = _square(T)           # 0.0 below 1.5e-162 s: the peak is then beyond the float range
        return self._KR * A / T, (self._KA * A / T2 if T2 > 0.0 else math.inf)


@dataclass(frozen=True)
class Versine(_Timed):
    """``theta = A/2 (1 - cos(pi t / T))``: rate zero at both ends, accel ``+-pi^2 A/(2 T^2)``
    jumps at ``t = 0`` and ``t = T`` (a finite jump, no impulse)."""

    angle: float
    duration: float
    start: float = 0.0
    _KR = math.pi / 2
    _KA = math.pi ** 2 / 2

    def _positive(self, tau):
        A, w = abs(self.angle), math.pi / self.duration
        return (0.5 * A * (1 - np.cos(w * tau)), 0.5 * A * w * np.sin(w * tau),
                0.5 * A * w * w * np.cos(w * tau))


@dataclass(frozen=True)
class Cycloidal(_Timed):
    """``theta = A (t/T - sin(2 pi t/T) / (2 pi))``: rate and accel zero at both ends (C2)."""

    angle: float
    duration: float
    start: float = 0.0
    _KR = 2.0
    _KA = 2 * math.pi

    def _positive(self, tau):
        A, T = abs(self.angle), self.duration
        w = 2 * math.pi / T
        return (A * (tau / T - np.sin(w * tau) / (2 * math.pi)), A / T * (1 - np.cos(w * tau)),
                A * w / T * np.sin(w * tau))


@dataclass(frozen=True)
class SCurve(_RestToRest):
    """The minimum-time rest-to-rest profile within rate, accel and jerk limits (7 segments:
    jerk +j, accel hold, jerk -j, coast, jerk -j, accel hold, jerk +j).

    ``max_rate`` and ``max_jerk`` may be inf (no limit); ``max_jerk = inf`` gives the
    bang-coast-bang. When the angle is too small to reach a limit, that segment has zero length:
    see :attr:`segments` and docs/manoeuvres.md for the sizing rule.
    """

    angle: float
    max_rate: float
    max_accel: float
    max_jerk: float
    start: float = 0.0

    def __post_init__(self):
        self._check()
        for name, unit in (("max_rate", "rad/s"), ("max_accel", "rad/s^2"),
                           ("max_jerk", "rad/s^3")):
            object.__setattr__(self, name, _pos(name, getattr(self, name), unit, allow_inf=True))
        if math.isinf(self.max_accel) and math.isinf(self.max_jerk):
            raise _E("max_accel = max_jerk = inf: at least one must be finite (an unbounded "
                     "acceleration is a step: use Step)")

    @classmethod
    def from_limits(cls, angle, max_accel, *, max_rate=math.inf, max_jerk=math.inf, start=0.0):
        """Same as the constructor, keyword limits (used by :meth:`from_torque`)."""
        return cls(angle, max_rate, max_accel, max_jerk, start)

    @classmethod
    def for_duration(cls, angle, duration, *, accel_fraction=1 / 3, jerk_fraction=1 / 2,
                     start=0.0):
        """The S-curve of ``duration`` s whose acceleration phases each last
        ``accel_fraction * duration`` (in (0, 1/2]; 1/2 = no coast) and whose jerk segments each
        last ``jerk_fraction`` of half an acceleration phase (in (0, 1]; 1 = no accel hold)."""
        A = abs(_angle("angle", angle))
        T = as_float("duration", duration, error=_E, positive=True, hint="pass it in s")
        f = as_float("accel_fraction", accel_fraction, error=_E, positive=True)
        g = as_float("jerk_fraction", jerk_fraction, error=_E, positive=True)
        if f > 0.5 or g > 1.0:
            raise _E(f"accel_fraction = {f}, jerk_fraction = {g}: must be in (0, 1/2] and "
                     "(0, 1] (two acceleration phases fit in the duration, two jerk segments "
                     "in an acceleration phase)")
        if A == 0.0:
            return cls(angle, math.inf, 1.0, math.inf, start)
        Ta = f * T
        Tj = g * Ta / 2
        v = A / (T - Ta)
        a = v / (Ta - Tj)
        return cls(angle, v, a, a / Tj, start)

    @cached_property
    def _plan(self):
        """(Tj, Ta, Tv, a_peak, v_peak) for |angle| (s, s, s, rad/s^2, rad/s)."""
        A, v, a, j = abs(self.angle), self.max_rate, self.max_accel, self.max_jerk
        if A == 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        if math.isfinite(v):
            if math.isinf(a) or v * j < a * a:          # rate reached before accel limit
                Tj = math.sqrt(v / j)
                Ta, ap = 2 * Tj, j * Tj
            else:
                Tj = 0.0 if math.isinf(j) else a / j
                Ta, ap = Tj + v / a, a
            Tv = A / v - Ta
            if Tv >= 0.0:
                return Tj, Ta, Tv, ap, ap * (Ta - Tj)
        if math.isinf(j):                                # bang-bang on accel
            Tj, Ta, ap = 0.0, math.sqrt(A / a), a
        elif math.isinf(a) or _below_cubic(A, a, j):     # accel limit not reached
            Tj = (A / (2 * j)) ** (1 / 3)
            Ta, ap = 2 * Tj, j * Tj
        else:                                            # accel limit reached, no coast
            Tj = a / j
            Ta, ap = Tj / 2 + math.sqrt(Tj * Tj / 4 + A / a), a
        return Tj, Ta, 0.0, ap, ap * (Ta - Tj)

    @property
    def segments(self) -> tuple[float, ...]:
        """The seven segment durations (s): jerk, accel hold, jerk, coast, jerk, hold, jerk."""
        Tj, Ta, Tv, _, _ = self._plan
        h = Ta - 2 * Tj
        return (Tj, h, Tj, Tv, Tj, h, Tj)

    @property
    def end_time(self):
        _, Ta, Tv, _, _ = self._plan
        return 2 * Ta + Tv

    @property
    def breakpoints(self):
        return tuple(np.cumsum((0.0,) + self.segments).tolist())

    @property
    def _peaks(self):
        _, _, _, ap, vp = self._plan
        return vp, ap

    @property
    def peak_jerk(self) -> float:
        """max |jerk| in rad/s^3 (0 for a zero angle, inf if max_jerk is inf)."""
        Tj, _, _, ap, _ = self._plan
        return 0.0 if ap == 0.0 else (ap / Tj if Tj > 0 else math.inf)

    def _half(self, tau, left=False):
        """The first half (acceleration phase and half the coast) at 0 <= tau <= T/2; with
        ``left`` the pieces are closed on the right (left limits, for the mirrored half)."""
        Tj, Ta, _, ap, vp = self._plan
        j = ap / Tj if Tj > 0 else 0.0
        u = tau - Tj
        w = Ta - tau
        c = tau - Ta
        lt = np.less_equal if left else np.less
        s1, s2, s3 = lt(tau, Tj), lt(tau, Ta - Tj), lt(tau, Ta)
        # min(., ap): j * w on a jerk segment is <= ap exactly, not after rounding of Ta - tau
        acc = np.minimum(np.select([s1, s2, s3], [j * tau, np.full_like(tau, ap), j * w], 0.0),
                         ap)
        rate = np.select([s1, s2, s3], [j * tau ** 2 / 2, ap * Tj / 2 + ap * u,
                                        vp - j * w ** 2 / 2], vp)
        theta = np.select([s1, s2, s3],
                          [j * tau ** 3 / 6, ap * Tj ** 2 / 6 + ap * Tj / 2 * u + ap * u ** 2 / 2,
                           vp * Ta / 2 - vp * w + j * w ** 3 / 6], vp * Ta / 2 + vp * c)
        return theta, rate, acc

    def _positive(self, tau):
        T = self.end_time
        first = tau < T / 2
        t1, r1, a1 = self._half(tau)
        t2, r2, a2 = self._half(T - tau, left=True)
        return (np.where(first, t1, abs(self.angle) - t2), np.where(first, r1, r2),
                np.where(first, a1, -a2))


@dataclass(frozen=True)
class BangBang(_RestToRest):
    """The minimum-time rest-to-rest slew for a given ``max_accel`` (rad/s^2): accel ``+a`` for
    ``T/2``, then ``-a``; ``T = 2 sqrt(|A| / a)``, peak rate ``sqrt(|A| a)``."""

    angle: float
    max_accel: float
    start: float = 0.0

    def __post_init__(self):
        self._check()
        object.__setattr__(self, "max_accel", _pos("max_accel", self.max_accel, "rad/s^2"))

    @classmethod
    def from_limits(cls, angle, max_accel, *, start=0.0):
        return cls(angle, max_accel, start)

    @classmethod
    def for_duration(cls, angle, duration, *, start=0.0):
        """The bang-bang of ``duration`` s: ``a = 4 |A| / T^2``."""
        A = abs(_angle("angle", angle))
        T = as_float("duration", duration, error=_E, positive=True, hint="pass it in s")
        return cls(angle, 4 * A / _square(T) if A > 0 else 1.0, start)

    @property
    def end_time(self):
        return 2 * math.sqrt(abs(self.angle) / self.max_accel)

    breakpoints = property(lambda self: (0.0, self.end_time / 2, self.end_time))

    @property
    def _peaks(self):
        A = abs(self.angle)
        return (0.0, 0.0) if A == 0.0 else (math.sqrt(A * self.max_accel), self.max_accel)

    def _positive(self, tau):
        a, T, A = self.max_accel, self.end_time, abs(self.angle)
        first = tau < T / 2
        r = T - tau
        return (np.where(first, a * tau ** 2 / 2, A - a * r ** 2 / 2),
                np.where(first, a * tau, a * r), np.where(first, a, -a))


# ------------------------------------------------------------------------------ scans
def _c(s):
    """The cycloidal unit step on [0, 1]: value, first and second derivative in s."""
    w = 2 * math.pi * s
    return s - np.sin(w) / (2 * math.pi), 1 - np.cos(w), 2 * math.pi * np.sin(w)


@dataclass(frozen=True)
class SineScan(Command):
    """``theta = center + amplitude * e(t) * sin(frequency * t)`` on ``[0, D]``, a zero-net scan.

    The envelope ``e`` rises from 0 to 1 over ``ramp`` s as the cycloidal step
    ``c(s) = s - sin(2 pi s)/(2 pi)``, ``s = t/ramp``, holds 1, and falls back over the last
    ``ramp`` s; so the rate and the acceleration are continuous and zero at both ends, and the
    scan ends at rest on ``center``. Give ``cycles`` (``D = cycles * 2 pi / frequency``) or
    ``duration``; ``ramp`` defaults to one period and must be <= D/2.
    """

    amplitude: float
    frequency: float
    center: float = 0.0
    cycles: float | None = None
    duration: float | None = None
    ramp: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _angle("amplitude", self.amplitude))
        object.__setattr__(self, "center", _angle("center", self.center))
        w = as_float("frequency", self.frequency, error=_E, positive=True,
                     hint="pass the angular frequency in rad/s")
        object.__setattr__(self, "frequency", w)
        if (self.cycles is None) == (self.duration is None):
            raise _E(f"cycles = {self.cycles!r}, duration = {self.duration!r}: give exactly one "
                     "(the scan's length in periods or in s)")
        D = (as_float("duration", self.duration, error=_E, positive=True) if self.cycles is None
             else as_float("cycles", self.cycles, error=_E, positive=True) * 2 * math.pi / w)
        R = (2 * math.pi / w if self.ramp is None
             else as_float("ramp", self.ramp, error=_E, positive=True, hint="pass it in s"))
        if 2 * R > D * (1 + 1e-12):
            raise _E(f"ramp = {R:.6g} s: must be <= duration / 2 = {D / 2:.6g} s (the rise and "
                     "the fall of the envelope must fit); lengthen the scan or shorten the ramp")
        object.__setattr__(self, "_D", D)
        object.__setattr__(self, "_R", min(R, D / 2))

    def sample(self, t):
        tt = _times(t)
        D, R, w, A = self._D, self._R, self.frequency, self.amplitude
        up, down = tt < R, tt > D - R
        cu, cu1, cu2 = _c(np.clip(tt / R, 0.0, 1.0))
        cd, cd1, cd2 = _c(np.clip((D - tt) / R, 0.0, 1.0))
        e = np.where(up, cu, np.where(down, cd, 1.0))
        e1 = np.where(up, cu1 / R, np.where(down, -cd1 / R, 0.0))
        e2 = np.where(up, cu2 / R ** 2, np.where(down, cd2 / R ** 2, 0.0))
        s, c = np.sin(w * tt), np.cos(w * tt)
        inside = (tt >= 0.0) & (tt < D)
        theta = self.center + np.where(inside, A * e * s, 0.0)
        rate = np.where(inside, A * (e1 * s + e * w * c), 0.0)
        accel = np.where(inside, A * (e2 * s + 2 * e1 * w * c - e * w * w * s), 0.0)
        return theta, rate, accel

    end_time = property(lambda self: self._D)
    initial = property(lambda self: self.center)
    final = property(lambda self: self.center)
    breakpoints = property(lambda self: (0.0, self._R, self._D - self._R, self._D))
    _feature_time = property(lambda self: 2 * math.pi / self.frequency)


@dataclass(frozen=True)
class RasterScan(Command):
    """Constant-rate sweeps across ``[center - amplitude, center + amplitude]`` joined by smooth
    turnarounds, starting and ending at rest on ``center`` (zero net).

    Every change of rate is the cycloidal blend ``r = r0 + (r1 - r0) c(tau / D)``: a turnaround
    from ``+-rate`` to ``-+rate`` takes ``turn_time`` (it overshoots the edge by
    ``rate * turn_time * (1/4 + 1/pi^2)`` and nets zero angle), the start and the stop
    (0 <-> rate) take ``turn_time / 2``; peak accel ``4 rate / turn_time``, accel continuous.
    There are ``passes >= 2`` constant-rate sweeps: the first goes from the centre (after the
    start blend) to the upper edge, the last from an edge back towards the centre, the
    ``passes - 2`` between are full edge-to-edge sweeps.
    """

    amplitude: float
    rate: float
    turn_time: float
    center: float = 0.0
    passes: int = 2

    def __post_init__(self):
        A = as_float("amplitude", self.amplitude, error=_E, positive=True, hint="pass it in rad")
        w = as_float("rate", self.rate, error=_E, positive=True, hint="pass it in rad/s")
        Tt = as_float("turn_time", self.turn_time, error=_E, positive=True, hint="in s")
        object.__setattr__(self, "center", _angle("center", self.center))
        object.__setattr__(self, "passes", as_int("passes", self.passes, error=_E, lo=2))
        if w * Tt / 4 > A:
            raise _E(f"turn_time = {Tt:.6g} s: the start blend covers rate * turn_time / 4 = "
                     f"{w * Tt / 4:.6g} rad, more than amplitude = {A:.6g} rad; shorten the "
                     "turn or lower the rate")
        for name, v in (("amplitude", A), ("rate", w), ("turn_time", Tt)):
            object.__setattr__(self, name, v)

    @cached_property
    def _pieces(self):
        """[(t0, duration, r0, r1, theta0)]: blends (r0 != r1) and sweeps (r0 == r1)."""
        A, w, Tt, c, n = self.amplitude, self.rate, self.turn_time, self.center, self.passes
        half = w * Tt / 4
        out, t, th = [], 0.0, c
        out.append((t, Tt / 2, 0.0, w, th))
        t, th = t + Tt / 2, c + half
        for k in range(n):
            d = 1.0 if k % 2 == 0 else -1.0
            end = c - d * half if k == n - 1 else c + d * A
            out.append((t, abs(end - th) / w, d * w, d * w, th))
            t, th = t + abs(end - th) / w, end
            if k < n - 1:
                out.append((t, Tt, d * w, -d * w, th))
                t += Tt
        out.append((t, Tt / 2, out[-1][2], 0.0, th))
        return out

    def sample(self, t):
        tt = _times(t)
        p = np.array(self._pieces)                     # columns t0, D, r0, r1, theta0
        k = np.clip(np.searchsorted(p[:, 0], tt, side="right") - 1, 0, len(p) - 1)
        t0, D, r0, r1, th0 = (p[k, c] for c in range(5))
        inside = (tt >= 0.0) & (tt < self.end_time)
        tau = np.where(inside, tt - t0, 0.0)
        s = tau / D
        cs, c1, _ = _c(s)
        big = s * s / 2 + (np.cos(2 * math.pi * s) - 1) / (4 * math.pi ** 2)
        theta = np.where(inside, th0 + r0 * tau + (r1 - r0) * D * big, self.center)
        rate = np.where(inside, r0 + (r1 - r0) * cs, 0.0)
        accel = np.where(inside, (r1 - r0) / D * c1, 0.0)
        return theta, rate, accel

    @property
    def end_time(self):
        t0, D, *_ = self._pieces[-1]
        return t0 + D

    initial = property(lambda self: self.center)
    final = property(lambda self: self.center)
    breakpoints = property(lambda self: tuple(p[0] for p in self._pieces) + (self.end_time,))
    _peaks = property(lambda self: (self.rate, 4 * self.rate / self.turn_time))


# ------------------------------------------------------------------------------ profile
_INTERP = ("hermite", "spline-clamped", "spline-not-a-knot", "spline-natural")
_COLUMNS = {"t_s": ("t", 1.0), "theta_rad": ("theta", 1.0), "theta_deg": ("theta", math.pi / 180),
            "rate_rad_s": ("rate", 1.0), "rate_deg_s": ("rate", math.pi / 180),
            "accel_rad_s2": ("accel", 1.0), "accel_deg_s2": ("accel", math.pi / 180)}


def _default_where(col, i=None):
    return col if i is None else f"{col}[{i}]"


#: Shortest interval between two profile samples, relative to the profile's span (a shorter
#: one is a near-duplicate time stamp: its interpolant's derivatives overflow).
MIN_INTERVAL = 1e-9


def _check_samples(t, theta, rate, accel, *, error, where, jump_factor, jump_atol):
    """Validate sample arrays; ``where(col, i)`` names sample ``i`` of a column in messages,
    ``where(col)`` the column."""
    arrs = {"t": t, "theta": theta, "rate": rate, "accel": accel}
    out = {}
    for k, v in arrs.items():
        if v is None:
            out[k] = None
            continue
        try:
            a = np.array(v, dtype=float).reshape(-1) if np.ndim(v) <= 1 else None
        except (TypeError, ValueError):
            raise error(f"{where(k)}: must be real numbers") from None
        if a is None:
            raise error(f"{where(k)}: must be one-dimensional, got shape {np.shape(v)}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise error(f"{where(k, int(bad[0]))} = {a[bad[0]]}: must be finite (no NaN or inf)")
        out[k] = a
    t = out["t"]
    if t.size < 2:
        raise error(f"{where('t')}: has {t.size} sample(s); a profile needs at "
                    "least 2 (for a constant angle use Step with target = start)")
    for k in ("theta", "rate", "accel"):
        if out[k] is not None and out[k].size != t.size:
            raise error(f"{where(k)}: has {out[k].size} samples, t has {t.size}; one per time")
    if t[0] < 0:
        raise error(f"{where('t', 0)} = {t[0]}: must be >= 0 s (the command starts at t = 0)")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        th = out["theta"]
        if dt[i - 1] == 0 and th[i] != th[i - 1]:
            raise error(f"{where('t', i)} = {t[i]}: repeats the previous time with a different "
                        f"angle ({th[i - 1]} -> {th[i]} rad), a jump in angle; a profile must be "
                        "continuous (spread the change over time, or use Step)")
        what = "repeats" if dt[i - 1] == 0 else "is before"
        raise error(f"{where('t', i)} = {t[i]}: {what} the previous time {t[i - 1]}; times must "
                    "increase strictly (sort the samples, drop duplicates)")
    short = np.flatnonzero(dt < MIN_INTERVAL * (t[-1] - t[0]))
    if short.size:
        i = int(short[0]) + 1
        raise error(f"{where('t', i)} = {t[i]}: only {dt[i - 1]:.3g} s after the previous time "
                    f"{t[i - 1]}, less than {MIN_INTERVAL:g} of the profile's span "
                    f"({t[-1] - t[0]:.6g} s): a near-duplicate time stamp (a jump in angle if "
                    "the angle changes there); drop or merge the sample")
    if out["accel"] is not None and out["rate"] is None:
        raise error(f"{where('accel')}: given without rate; the Hermite interpolant needs the "
                    "rate too (give both, or neither and let the spline derive them)")
    if out["rate"] is not None and math.isfinite(jump_factor):
        th, r = out["theta"], out["rate"]
        inc = np.abs(np.diff(th))
        bound = jump_factor * np.maximum(np.abs(r[:-1]), np.abs(r[1:])) * dt + jump_atol
        bad = np.flatnonzero(inc > bound)
        if bad.size:
            i = int(bad[0]) + 1
            raise error(f"{where('theta', i)} = {th[i]}: the angle changes by {inc[i - 1]:.6g} "
                        f"rad in {dt[i - 1]:.6g} s, more than {jump_factor:g} x the largest rate "
                        f"at the interval's ends allows ({bound[i - 1]:.6g} rad with "
                        f"{jump_atol:g} rad slack): a jump in angle; check the units of the rate "
                        "column or sample more finely")
    return out


def _ppoly_absmax(pp) -> float:
    """Exact max |p| of a piecewise polynomial over its breakpoints (one-sided limits
    included): piece ends from the coefficients, interior extrema from the derivative's roots."""
    c, x = pp.c, pp.x
    h = np.diff(x)
    right = c[0].copy()
    for row in c[1:]:
        right = right * h + row
    cand = [np.abs(c[-1]), np.abs(right)]
    if c.shape[0] > 1:
        roots = pp.derivative().roots(discontinuity=False, extrapolate=False)
        roots = roots[np.isfinite(roots)]
        if roots.size:
            cand.append(np.abs(pp(roots)))
    return float(max(np.max(v) for v in cand))


@dataclass(frozen=True, eq=False)
class Profile(Command):
    """A command from samples ``t`` (s, increasing, t[0] >= 0), ``theta`` (rad), optionally
    ``rate`` (rad/s) and ``accel`` (rad/s^2).

    Interpolation: ``"hermite"`` (the default when ``rate`` is given) is the piecewise-cubic
    Hermite through theta and rate, or the piecewise-quintic Hermite through theta, rate and accel
    when ``accel`` is given too; ``"spline-clamped"`` (the default otherwise) is the C2 cubic spline
    with zero rate at both ends (``scipy.interpolate.CubicSpline(bc_type="clamped")``: a
    rest-to-rest profile), ``"spline-not-a-knot"`` and ``"spline-natural"`` the same with those
    end conditions. The rate and accel are the interpolant's derivatives. Before ``t[0]`` the
    command holds ``theta[0]``, from ``t[-1]`` on it holds ``theta[-1]`` (rate and accel 0).

    A jump in angle is refused: a repeated time stamp (with a different angle), and, when the
    rate is given, an increment larger than the rates at the interval's ends allow,
    ``|theta[i] - theta[i-1]| > jump_factor * max(|rate[i-1]|, |rate[i]|) * dt + jump_atol``
    (defaults 2 and 1e-6 rad; ``jump_factor=inf`` turns the check off). Without a rate column
    any increment is a (fast) move: its cost shows in :attr:`peak_accel` and the torque check.
    """

    t: np.ndarray
    theta: np.ndarray
    rate: np.ndarray | None = None
    accel: np.ndarray | None = None
    interpolation: str | None = None
    jump_factor: float = 2.0
    jump_atol: float = 1e-6
    _where: object = field(default=_default_where, repr=False)
    _error: type = field(default=SimulationError, repr=False)

    def __post_init__(self):
        err = self._error
        jf = (math.inf if self.jump_factor == math.inf else
              as_float("jump_factor", self.jump_factor, error=err, positive=True))
        at = as_float("jump_atol", self.jump_atol, error=err, nonnegative=True)
        arrs = _check_samples(self.t, self.theta, self.rate, self.accel, error=err,
                              where=self._where, jump_factor=jf, jump_atol=at)
        interp = self.interpolation
        if interp is None:
            interp = "hermite" if arrs["rate"] is not None else "spline-clamped"
        if interp not in _INTERP:
            raise err(f"interpolation = {interp!r}: must be one of {', '.join(_INTERP)}")
        if interp == "hermite" and arrs["rate"] is None:
            raise err("interpolation = 'hermite': needs the rate samples; give rate, or use "
                      "a spline")
        if interp != "hermite" and arrs["rate"] is not None:
            raise err(f"interpolation = {interp!r}: the spline derives the rate itself and "
                      "would ignore the given rate; use 'hermite' or drop the rate")
        for k, v in arrs.items():
            if v is not None:
                v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "interpolation", interp)
        from scipy.interpolate import BPoly, CubicHermiteSpline, CubicSpline, PPoly
        t, th, r, a = arrs["t"], arrs["theta"], arrs["rate"], arrs["accel"]
        bad = None
        with np.errstate(all="ignore"):
            try:
                if interp == "hermite" and a is not None:
                    pp = PPoly.from_bernstein_basis(BPoly.from_derivatives(
                        t, np.stack([th, r, a], axis=1), extrapolate=False))
                elif interp == "hermite":
                    pp = CubicHermiteSpline(t, th, r, extrapolate=False)
                else:
                    pp = CubicSpline(t, th, bc_type=interp.removeprefix("spline-"),
                                     extrapolate=False)
                d1, d2 = pp.derivative(), pp.derivative(2)
            except (ValueError, FloatingPointError, ZeroDivisionError):
                bad = "angle"          # scipy refuses a non-finite slope of the data
        for what, q in (() if bad else (("angle", pp), ("rate", d1), ("acceleration", d2))):
            if not np.all(np.isfinite(q.c)):
                bad = what
                break
        if bad is not None:
            raise err(f"{self._where('theta')}: the interpolant's {bad} is not finite "
                      f"(values too large for the time steps); give angles in rad or deg "
                      f"of a physical size")
        object.__setattr__(self, "_pp", pp)
        object.__setattr__(self, "_d1", d1)
        object.__setattr__(self, "_d2", d2)

    def sample(self, t):
        tt = _times(t)
        t0, t1 = self.t[0], self.t[-1]
        inside = (tt >= t0) & (tt < t1)
        x = np.clip(tt, t0, t1)
        theta = np.where(inside, self._pp(x), np.where(tt < t0, self.theta[0], self.theta[-1]))
        return theta, np.where(inside, self._d1(x), 0.0), np.where(inside, self._d2(x), 0.0)

    end_time = property(lambda self: float(self.t[-1]))
    initial = property(lambda self: float(self.theta[0]))
    final = property(lambda self: float(self.theta[-1]))
    breakpoints = property(lambda self: tuple(self.t.tolist()))

    @cached_property
    def _peaks(self):
        return _ppoly_absmax(self._d1), _ppoly_absmax(self._d2)

    @classmethod
    def from_csv(cls, path, *, interpolation=None, jump_factor=2.0, jump_atol=1e-6) -> "Profile":
        """Read a profile from a UTF-8 CSV file with a header row.

        Columns: ``t_s``; exactly one of ``theta_rad``, ``theta_deg``; optionally one of
        ``rate_rad_s``/``rate_deg_s`` and one of ``accel_rad_s2``/``accel_deg_s2``. Blank lines
        and lines starting with ``#`` are skipped. Values are parsed as plain numbers
        (``float``), never evaluated. Errors: :class:`~flexslew.errors.ScenarioError` naming
        the file, the row (the line number in the file) and the column.
        """
        name = str(path)
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
        except OSError as exc:
            raise ScenarioError(f"{name}: cannot read the profile ({exc.strerror or exc}); "
                                "check the path") from None
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = raw[:exc.start].count(b"\n") + 1
            raise ScenarioError(f"{name}: row {line}: byte {exc.start} is not UTF-8; save the "
                                "file as UTF-8 text") from None
        rows, lines = [], []
        reader = csv.reader(io.StringIO(text, newline=""), strict=True)
        try:
            for rec in reader:
                if not rec or all(not c.strip() for c in rec) or rec[0].lstrip().startswith("#"):
                    continue
                rows.append([c.strip() for c in rec])
                lines.append(reader.line_num)
        except csv.Error as exc:
            raise ScenarioError(f"{name}: row {reader.line_num}: malformed CSV ({exc})") from None
        if not rows:
            raise ScenarioError(f"{name}: is empty; expected a header row (t_s, theta_rad or "
                                "theta_deg, ...) and at least 2 samples")
        header, body, body_lines = rows[0], rows[1:], lines[1:]
        kinds = {}
        for col in header:
            if col not in _COLUMNS:
                raise ScenarioError(f"{name}: row {lines[0]}, column {col!r}: unknown column; "
                                    f"allowed: {', '.join(_COLUMNS)}")
            kind = _COLUMNS[col][0]
            if kind in kinds:
                raise ScenarioError(f"{name}: row {lines[0]}: columns {kinds[kind]!r} and "
                                    f"{col!r} both give the {kind}; keep one")
            kinds[kind] = col
        for need in ("t", "theta"):
            if need not in kinds:
                want = "t_s" if need == "t" else "theta_rad or theta_deg"
                raise ScenarioError(f"{name}: row {lines[0]}: no {want} column; the header must "
                                    f"name it")
        data = {k: np.empty(len(body)) for k in kinds}
        for i, (rec, ln) in enumerate(zip(body, body_lines)):
            if len(rec) != len(header):
                raise ScenarioError(f"{name}: row {ln}: has {len(rec)} fields, the header has "
                                    f"{len(header)}")
            for col, cell in zip(header, rec):
                try:
                    x = float(cell)
                except ValueError:
                    raise ScenarioError(f"{name}: row {ln}, column {col}: {cell[:40]!r} is not "
                                        "a number") from None
                data[_COLUMNS[col][0]][i] = x * _COLUMNS[col][1]

        def where(col, i=None):
            c = kinds.get(col, col)
            return (f"{name}: row {body_lines[i]}, column {c}" if i is not None
                    and i < len(body_lines) else f"{name}: column {c}")

        return cls(data["t"], data["theta"], data.get("rate"), data.get("accel"),
                   interpolation=interpolation, jump_factor=jump_factor, jump_atol=jump_atol,
                   _where=where, _error=ScenarioError)

    def csv_text(self) -> str:
        """The CSV text :meth:`to_csv` writes."""
        cols = [("t_s", self.t), ("theta_rad", self.theta)]
        cols += [(n, v) for n, v in (("rate_rad_s", self.rate), ("accel_rad_s2", self.accel))
                 if v is not None]
        lines = [",".join(n for n, _ in cols)]
        lines += [",".join(repr(float(v[i])) for _, v in cols) for i in range(self.t.size)]
        return "\n".join(lines) + "\n"

    def to_csv(self, path) -> None:
        """Write ``t_s, theta_rad[, rate_rad_s[, accel_rad_s2]]`` (``repr`` precision: a round
        trip through :meth:`from_csv` gives the same samples bit for bit)."""
        with open(path, "w", encoding="utf-8", newline="") as fh:
            fh.write(self.csv_text())

    @classmethod
    def from_function(cls, f, t_end, *, samples=1001, rate=None, accel=None,
                      vectorized=True, interpolation=None) -> "Profile":
        """Sample the callable ``f(t) -> theta`` (rad) at ``samples`` equally spaced times on
        ``[0, t_end]`` and interpolate (optional callables ``rate``, ``accel`` are sampled too).

        ``f`` is called once with the array of times (``vectorized=False``: once per time).
        """
        T = as_float("t_end", t_end, error=_E, positive=True, hint="pass it in s")
        n = as_int("samples", samples, error=_E, lo=2)
        tt = np.linspace(0.0, T, n)

        def call(name, g):
            if g is None:
                return None
            if not callable(g):
                raise _E(f"{name} = {g!r}: must be a callable of time")
            v = g(tt) if vectorized else [g(float(x)) for x in tt]
            try:
                v = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise _E(f"{name}: returned {type(v).__name__}, not real numbers") from None
            if v.shape != tt.shape:
                raise _E(f"{name}: returned shape {v.shape} for {n} times; it must return one "
                         "value per time (pass vectorized=False for a scalar function)")
            return v

        return cls(tt, call("f", f), call("rate", rate), call("accel", accel),
                   interpolation=interpolation,
                   _where=lambda col, i=None: (
                       ("f" if col == "theta" else col) if i is None else
                       f"{'f' if col == 'theta' else col}(t = {float(tt[min(i, n - 1)])!r})"))


# ------------------------------------------------------------------------------ shaping
@dataclass(frozen=True, eq=False)
class Shaped(Command):
    """``command`` convolved with ``shaper``: ``x_s(t) = x0 + sum_k A_k (x(t - t_k) - x0)`` for
    theta (``x0`` = the initial angle, held before t = 0) and ``sum_k A_k x(t - t_k)`` for rate
    and accel. An impulse within ``TIME_TOL`` of a sample counts as at it, as in ``Shaper.step``;
    a shaped :class:`Step` is computed by ``Shaper.step`` itself (identical bits)."""

    command: Command
    shaper: Shaper

    def __post_init__(self):
        if not isinstance(self.command, Command):
            raise _E(f"command = {self.command!r}: must be a flexslew.command.Command")
        if not isinstance(self.shaper, Shaper):
            raise _E(f"shaper = {self.shaper!r}: must be a flexslew.shaping.Shaper")

    def sample(self, t):
        tt = _times(t)
        cmd, sh = self.command, self.shaper
        if isinstance(cmd, Step):
            h = np.asarray(sh.step(tt, cmd.target - cmd.start), dtype=float)
            theta = h if cmd.start == 0.0 else cmd.start + h
            return theta, np.zeros_like(tt), np.zeros_like(tt)
        tk = sh.times
        tau = tt[..., None] - tk
        tau = np.where((tt[..., None] >= tk - TIME_TOL * np.maximum(1.0, tk)) & (tau < 0),
                       0.0, tau)
        th, r, a = cmd.sample(tau)
        x0 = cmd.initial
        return x0 + (th - x0) @ sh.amplitudes, r @ sh.amplitudes, a @ sh.amplitudes

    end_time = property(lambda self: self.command.end_time + self.shaper.duration)
    initial = property(lambda self: self.command.initial)
    final = property(lambda self: self.command.final)
    needs_reference = property(lambda self: self.command.needs_reference)
    _feature_time = property(lambda self: self.command._feature_time)

    @property
    def breakpoints(self):
        b = np.add.outer(np.asarray(self.command.breakpoints, dtype=float), self.shaper.times)
        return tuple(np.unique(b).tolist())

    @cached_property
    def _peaks(self):
        if self.command.needs_reference:
            return self.command._peaks
        return _numeric_peaks(self)


def shaped(command: Command, shaper: Shaper) -> Shaped:
    """``command`` convolved with the impulse sequence of ``shaper`` (see :class:`Shaped`);
    ``end_time`` grows by ``shaper.duration``."""
    return Shaped(command, shaper)


# ------------------------------------------------------------------------------ torque
def required_torque(command: Command, J) -> float:
    """The rigid-body torque (N m) the command asks for: ``J * max|accel|`` (J in kg m^2)."""
    j = as_float("J", J, error=_E, positive=True, hint="pass the total inertia in kg m^2")
    return j * command.peak_accel


def torque_ratio(command: Command, J, torque_limit) -> float:
    """``required_torque / torque_limit``: > 1 means the actuator falls short by that factor."""
    u = as_float("torque_limit", torque_limit, error=_E, positive=True, hint="pass it in N m")
    return required_torque(command, J) / u


def torque_warning(command: Command, J, torque_limit) -> str | None:
    """A warning text if the command asks for more torque than ``torque_limit``, else None.

    None for a command that goes through the reference model (a step): what the actuator is
    asked for then is the reference model's output, not the command's.
    """
    if command.needs_reference:
        return None
    ratio = torque_ratio(command, J, torque_limit)
    if ratio <= 1.0 + 1e-9:      # a profile sized to the limit (margin 1) is not short of it
        return None
    return (f"the command asks for {required_torque(command, J):.4g} N m, the actuator has "
            f"{float(torque_limit):.4g} N m ({ratio:.3g} x); lengthen the manoeuvre or size it "
            "with from_torque(angle, torque, J)")
