"""Actuator (reaction wheel) and sensors of the loop (paper Sec. 4: torque saturated at 0.5 N m)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._validate import as_float
from .errors import SimulationError


@dataclass(frozen=True)
class Actuator:
    """Torque actuator: saturation ``sat(u; u_min, u_max)`` (Eq. 42), optional lag and rate limit.

    Parameters
    ----------
    torque_limit : float, default 0.5
        Symmetric limit, N m (paper Sec. 4). ``u_min = -torque_limit`` unless ``u_min`` is given.
    u_min : float or None, default None
        Lower limit, N m (negative), for an asymmetric actuator.
    lag : float, default 0.0
        First-order wheel time constant, s; 0 means none.
    rate_limit : float, default 0.0
        Maximum torque rate, N m / s; 0 means none.
    """

    torque_limit: float = 0.5
    u_min: float | None = None
    lag: float = 0.0
    rate_limit: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "torque_limit",
                           as_float("torque_limit", self.torque_limit, error=SimulationError,
                                    positive=True, hint="the wheel's torque limit in N m"))
        if self.u_min is not None:
            lo = as_float("u_min", self.u_min, error=SimulationError)
            if not lo < 0:
                raise SimulationError(f"u_min = {lo}: must be < 0 N m (the lower torque limit)")
            object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "lag", as_float("lag", self.lag, error=SimulationError,
                                                 nonnegative=True, hint="seconds, 0 for none"))
        object.__setattr__(self, "rate_limit",
                           as_float("rate_limit", self.rate_limit, error=SimulationError,
                                    nonnegative=True, hint="N m/s, 0 for none"))

    @property
    def limits(self) -> tuple[float, float]:
        lo = -self.torque_limit if self.u_min is None else self.u_min
        return lo, self.torque_limit


#: Largest angle-noise standard deviation a ``Sensors`` accepts: half a turn, rad.
MAX_THETA_NOISE = math.pi
#: Largest rate-noise standard deviation a ``Sensors`` accepts: one turn per second, rad/s.
MAX_RATE_NOISE = 2.0 * math.pi


@dataclass(frozen=True)
class Sensors:
    """Hub angle and rate sensors: white noise of the given standard deviation per sample.

    Parameters
    ----------
    theta_noise : float, default 0.0
        Standard deviation of the angle noise, rad, in ``[0, pi]``.
    rate_noise : float, default 0.0
        Standard deviation of the rate noise, rad/s, in ``[0, 2 pi]``.

    Notes
    -----
    The bounds are physical, not numerical: an angle sensor whose noise exceeds half a turn
    (``pi`` rad) and a rate sensor whose noise exceeds one turn per second (``2 pi`` rad/s, far
    above any slew rate of a spacecraft) measure nothing, and a larger value is almost surely a
    unit mistake (degrees for radians); they are refused (:data:`MAX_THETA_NOISE`,
    :data:`MAX_RATE_NOISE`).
    """

    theta_noise: float = 0.0
    rate_noise: float = 0.0

    def __post_init__(self):
        for n, hi, unit in (("theta_noise", MAX_THETA_NOISE, "rad"),
                            ("rate_noise", MAX_RATE_NOISE, "rad/s")):
            v = as_float(n, getattr(self, n), error=SimulationError, nonnegative=True,
                         hint=f"the noise standard deviation in {unit}")
            if v > hi:
                raise SimulationError(f"{n} = {v}: must be <= {hi:.6g} {unit} (a noisier sensor "
                                      f"measures nothing); give the standard deviation in "
                                      f"{unit}, not degrees")
            object.__setattr__(self, n, v)

    @property
    def noisy(self) -> bool:
        return self.theta_noise > 0 or self.rate_noise > 0
