"""External disturbance torque ``d(t)`` (paper Eq. 48: ``d = d_max N(0, 1)``, d_max = 0.1 N m)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import _short, as_float, as_int
from .errors import SimulationError

KINDS = ("none", "gaussian", "constant", "sinusoid")


@dataclass(frozen=True)
class Disturbance:
    """A disturbance torque on the hub, N m.

    Parameters
    ----------
    kind : {"none", "gaussian", "constant", "sinusoid"}, default "none"
        ``gaussian``: ``amplitude * N(0, 1)``, i.i.d., each draw held for ``hold`` seconds
        (the paper's Eq. 48; the hold period is the project's choice, SPEC Sec. 6).
        ``constant``: ``amplitude``. ``sinusoid``: ``amplitude sin(frequency t + phase)``.
    amplitude : float, default 0.1
        ``d_max`` of Eq. 48 (standard deviation for ``gaussian``), N m; the default is the
        paper's, used when a kind is chosen without an amplitude.
    hold : float or None, default None
        Hold period of each Gaussian draw, s; ``None`` holds over one controller sample. It must
        be a multiple of the sample period, unless it is at least as long as the run: then one
        draw is held throughout.
    frequency : float, default 1.0
        Angular frequency of the sinusoid, rad/s.
    phase : float, default 0.0
        Phase of the sinusoid, rad.

    The default is no disturbance: the paper's ``0.1 N(0, 1)`` N m (Eq. 48) belongs to the
    paper's cases (:meth:`paper`, and ``[disturbance]`` in the shipped case files), not to
    anyone else's spacecraft (issue 12: it was half of a 0.2 N m wheel).
    """

    kind: str = "none"
    amplitude: float = 0.1
    hold: float | None = None
    frequency: float = 1.0
    phase: float = 0.0

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise SimulationError(f"disturbance kind = {_short(self.kind)}: must be one of "
                                  f"{', '.join(map(repr, KINDS))}")
        object.__setattr__(self, "amplitude", as_float("amplitude", self.amplitude,
                                                       error=SimulationError, nonnegative=True))
        if self.hold is not None:
            object.__setattr__(self, "hold", as_float("hold", self.hold, error=SimulationError,
                                                      positive=True, hint="seconds"))
        object.__setattr__(self, "frequency", as_float("frequency", self.frequency,
                                                       error=SimulationError, nonnegative=True))
        object.__setattr__(self, "phase", as_float("phase", self.phase, error=SimulationError))

    @classmethod
    def none(cls) -> "Disturbance":
        return cls(kind="none", amplitude=0.0)

    @classmethod
    def paper(cls) -> "Disturbance":
        """The paper's disturbance, Eq. 48: ``0.1 N(0, 1)`` N m held over one sample."""
        return cls(kind="gaussian", amplitude=0.1)

    def sequence(self, steps: int, dt: float, rng: np.random.Generator | None, *,
                 out: np.ndarray | None = None) -> np.ndarray:
        """Torque at each of ``steps`` samples (held over the sample), N m.

        ``out`` (length ``steps``), if given, receives the values (drawn in place for the
        Gaussian disturbance held one sample) and is returned.
        """
        steps = as_int("steps", steps, error=SimulationError, lo=0)
        dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
        res = np.empty(steps) if out is None else out
        if self.kind == "none" or self.amplitude == 0.0:
            res[:] = 0.0
            return res
        if self.kind == "constant":
            res[:] = self.amplitude
            return res
        if self.kind == "sinusoid":
            if self.frequency * dt >= np.pi:
                raise SimulationError(f"disturbance frequency = {self.frequency!r} rad/s: at or "
                                      f"above the Nyquist frequency pi / dt = "
                                      f"{np.pi / dt:.6g} rad/s of the sampled run (the "
                                      f"sinusoid would be aliased, not simulated); give a "
                                      f"lower frequency or a smaller dt")
            with np.errstate(all="ignore"):
                arg = self.frequency * (np.arange(steps) * dt) + self.phase
            if not np.all(np.isfinite(arg)):
                raise SimulationError(f"disturbance frequency = {self.frequency} rad/s: "
                                      f"frequency * t overflows over {steps} samples of "
                                      f"dt = {dt} s; give the angular frequency in rad/s")
            res[:] = self.amplitude * np.sin(arg)
            return res
        if not isinstance(rng, np.random.Generator):
            raise SimulationError(f"rng = {_short(rng)}: a Gaussian disturbance needs a "
                                  f"numpy.random.Generator (numpy.random.default_rng(seed))")
        per = self._held_samples(steps, dt)
        from ._draws import gaussian_fill     # NumPy's draws, compiled (the same stream)
        if per == 1:
            gaussian_fill(rng, res, self.amplitude)
        else:
            n = -(-steps // per)
            draws = gaussian_fill(rng, np.empty(n), self.amplitude)
            res[:] = np.repeat(draws, per)[:steps]
        self._check_drawn(res)
        return res

    def draws_every_sample(self, steps: int, dt: float) -> bool:
        """True when :meth:`sequence` is ``amplitude * rng.standard_normal(steps)``: a Gaussian
        disturbance held one sample (a batch may draw it straight into its own layout, then
        :meth:`_check_drawn`)."""
        return (self.kind == "gaussian" and self.amplitude != 0.0
                and self._held_samples(steps, dt) == 1)

    def _held_samples(self, steps: int, dt: float) -> int:
        """Samples each Gaussian draw is held (the hold period over ``dt``)."""
        hold = dt if self.hold is None else self.hold
        if hold >= steps * dt:
            return max(steps, 1)         # a hold as long as the run or longer: one draw throughout
        per = max(1, int(round(hold / dt)))
        if abs(per * dt - hold) > 1e-9 * max(hold, dt):
            raise SimulationError(f"disturbance hold = {hold}: must be a multiple of "
                                  f"dt = {dt}")
        return per

    def _check_drawn(self, res) -> None:
        if not np.all(np.isfinite(res)):
            raise SimulationError(f"disturbance amplitude = {self.amplitude} N m: amplitude * "
                                  f"N(0, 1) overflows; give the standard deviation in N m")
