"""The :class:`Shaper` value type and the one residual-vibration function (SPEC §2)."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_float, as_vector
from ..errors import ShaperError

__all__ = ["Shaper", "residual_phasor", "check_mode", "damped_factor"]

#: Absolute time tolerance (s) under which two impulses are one impulse.
TIME_TOL = 1e-12
#: Tolerance of Shaper equality and of the unit-sum check.
EQ_TOL = 1e-9


def damped_factor(zeta: float) -> float:
    """``sqrt(1 - zeta^2)`` written ``sqrt((1 - zeta)(1 + zeta))``: exact to rounding up to
    ``zeta`` one ulp below 1, where ``1 - zeta * zeta`` loses every digit to cancellation."""
    return math.sqrt((1.0 - zeta) * (1.0 + zeta))


def check_mode(omega, zeta, *, name: str = "omega", zname: str = "zeta") -> tuple[float, float]:
    """Validate one design mode ``(omega, zeta)`` and return it as floats.

    Raises :class:`~flexslew.errors.ShaperError` naming the field: NaN, ``omega <= 0``,
    ``zeta`` outside ``[0, 1)``.
    """
    omega = as_float(name, omega, error=ShaperError, positive=True,
                     hint="pass the mode's natural frequency in rad/s")
    zeta = as_float(zname, zeta, error=ShaperError,
                    hint="pass a damping ratio in [0, 1)")
    if not 0.0 <= zeta < 1.0:
        raise ShaperError(f"{zname} = {zeta}: must be in [0, 1) (an underdamped mode); "
                          "pass a damping ratio, not a percentage")
    return omega, zeta


def residual_phasor(times, amplitudes, omega, zeta=0.0, order: int = 0):
    """Complex residual of an impulse sequence, or its ``order``-th derivative in ``omega``.

    The single residual function of :mod:`flexslew.shaping`; everything else (the residual
    vibration, the EI constraint equations, the grid realisation) calls it.

    Parameters
    ----------
    times, amplitudes : ndarray, shape (N,)
        Impulse times (s, sorted) and amplitudes.
    omega : float or array_like
        Natural frequency (rad/s); vectorised.
    zeta : float, default: 0.0
        Damping ratio in [0, 1).
    order : int, default: 0
        Derivative order with respect to ``omega``.

    Returns
    -------
    complex or ndarray of complex
        ``w(omega) = sum_i A_i exp(a omega (t_i - t_N))`` with ``a = zeta + j sqrt(1 - zeta^2)``,
        or ``d^order w / d omega^order = sum_i A_i (a (t_i - t_N))^order exp(...)``.

    Notes
    -----
    ``|w|`` is the percentage residual vibration of SPEC §2 (the paper's Eqs. 6-7):

    .. math::

        V = e^{-\\zeta\\omega t_N}\\sqrt{\\Big(\\sum A_i e^{\\zeta\\omega t_i}\\cos\\omega_d t_i\\Big)^2
            + \\Big(\\sum A_i e^{\\zeta\\omega t_i}\\sin\\omega_d t_i\\Big)^2}

    since ``a omega = zeta omega + j omega_d``. Writing the exponent relative to ``t_N`` keeps
    every term bounded (``Re <= 0``). The derivative constraints of Eq. 7 (``t_i^p`` weights) are
    ``d^p w / d omega^p = 0``.
    """
    t = np.asarray(times, dtype=float)
    amp = np.asarray(amplitudes, dtype=float)
    om = np.asarray(omega, dtype=float)
    a = complex(zeta, damped_factor(zeta))
    tau = t - t[-1]
    terms = amp * np.exp(a * om[..., None] * tau)
    if order:
        terms = terms * (a * tau) ** order
    out = terms.sum(axis=-1)
    return complex(out) if out.ndim == 0 else out


def _fmt(a, digits=6) -> str:
    return "[" + ", ".join(f"{x:.{digits}g}" for x in a) + "]"


def _freeze(a) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


class Shaper:
    """An input shaper: a unit-gain sequence of impulses ``sum_k A_k delta(t - t_k)``.

    Immutable value type. Times are sorted and start at 0, coincident impulses are merged,
    the amplitudes sum to 1 (the shaped command reaches the same final value).

    Parameters
    ----------
    times : array_like, shape (N,)
        Impulse times in s, >= 0; the earliest must be 0. Sorted on construction.
    amplitudes : array_like, shape (N,)
        Impulse amplitudes; must sum to 1.
    modes : sequence of (omega, zeta), keyword-only, default: ()
        The design modes (rad/s, ratio) the sequence was built for. Convolution concatenates
        them; :meth:`on_grid` keeps the residual vibration zero at them.
    label : str, keyword-only, default: ""
        A short name for reports (``"zvdd"``, ``"zvdd*zv"``).

    Notes
    -----
    A shaped command is ``r_s(t) = sum_k A_k r(t - t_k)`` (SPEC §2); several modes are handled by
    convolving sequences (the paper's Eq. 9), :meth:`convolve` or ``*``.

    Examples
    --------
    >>> from flexslew.shaping import zv
    >>> s = zv(3.161)
    >>> s.amplitudes.tolist()
    [0.5, 0.5]
    >>> round(s.duration, 6)
    0.99386
    """

    __slots__ = ("_times", "_amplitudes", "_modes", "_label")

    def __init__(self, times, amplitudes, *, modes=(), label: str = ""):
        t = as_vector("times", times, error=ShaperError)
        a = as_vector("amplitudes", amplitudes, error=ShaperError, length=t.size,
                      hint="one amplitude per impulse time")
        if t.size == 0:
            raise ShaperError("times: is empty; a shaper needs at least one impulse "
                              "(Shaper.unit() is the identity)")
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]
        if t[0] < -TIME_TOL or abs(t[0]) > TIME_TOL:
            raise ShaperError(f"times[0] = {float(t[0])!r}: the earliest impulse must be at 0 s; "
                              "subtract times.min() (a pure delay is not part of a shaper)")
        t[0] = 0.0
        # merge coincident impulses
        keep_t, keep_a = [t[0]], [a[0]]
        for ti, ai in zip(t[1:], a[1:]):
            if ti - keep_t[-1] <= TIME_TOL * max(1.0, ti):
                keep_a[-1] += ai
            else:
                keep_t.append(ti)
                keep_a.append(ai)
        t, a = np.array(keep_t), np.array(keep_a)
        total = float(a.sum())
        if abs(total - 1.0) > EQ_TOL:
            raise ShaperError(f"amplitudes: sum to {total!r}, must sum to 1 so that the shaped "
                              "command reaches the commanded value; divide them by their sum")
        if isinstance(modes, (str, bytes, dict)) or not hasattr(modes, "__iter__"):
            raise ShaperError(f"modes = {modes!r}: must be a sequence of (omega, zeta) pairs")
        if not isinstance(label, str):
            raise ShaperError(f"label = {label!r}: must be a string")
        ms = []
        for i, m in enumerate(modes):
            try:
                om, ze = m
            except (TypeError, ValueError):
                raise ShaperError(f"modes[{i}] = {m!r}: must be an (omega, zeta) pair") from None
            ms.append(check_mode(om, ze, name=f"modes[{i}].omega", zname=f"modes[{i}].zeta"))
        self._times = _freeze(t)
        self._amplitudes = _freeze(a)
        self._modes = tuple(ms)
        self._label = str(label)

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def unit(cls) -> "Shaper":
        """The identity: one impulse of 1 at 0 ("no shaping")."""
        return cls([0.0], [1.0], label="none")

    @classmethod
    def from_dict(cls, data: dict) -> "Shaper":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(data["times"], data["amplitudes"],
                       modes=[tuple(m) for m in data.get("modes", ())],
                       label=data.get("label", ""))
        except KeyError as exc:
            raise ShaperError(f"shaper dict: missing key {exc.args[0]!r}; expected 'times' "
                              "and 'amplitudes'") from None

    # -- properties -------------------------------------------------------------------------
    @property
    def times(self) -> np.ndarray:
        """Impulse times, s (read-only, sorted, first at 0)."""
        return self._times

    @property
    def amplitudes(self) -> np.ndarray:
        """Impulse amplitudes (read-only, sum 1)."""
        return self._amplitudes

    @property
    def modes(self) -> tuple:
        """Design modes ``((omega, zeta), ...)``, rad/s and ratio."""
        return self._modes

    @property
    def label(self) -> str:
        return self._label

    @property
    def duration(self) -> float:
        """Time of the last impulse, s: the delay the shaper adds to a command."""
        return float(self._times[-1])

    @property
    def n_impulses(self) -> int:
        return int(self._times.size)

    @property
    def is_positive(self) -> bool:
        """True when every amplitude is >= 0 (then ``V <= 1`` at every frequency)."""
        return bool(np.all(self._amplitudes >= 0.0))

    def __len__(self) -> int:
        return self.n_impulses

    def check_fits(self, duration, *, dt=None) -> float:
        """Refuse a run too short for this shaper: raise unless the whole shaped command is
        issued within ``duration`` (s).

        The shaped step reaches its final value only at the last impulse, :attr:`duration`;
        a run that ends earlier commands only part of the slew (``sum A_k`` over the impulses
        issued so far) and its metrics describe a different manoeuvre. With ``dt`` the check
        uses the sample at which the last impulse acts on the grid, ``round(t_N / dt)``
        (:meth:`on_grid` may move it by a sample), against the run's last sample.

        Returns
        -------
        float
            The time the last impulse acts, s.

        Raises
        ------
        ShaperError
            When ``duration`` is shorter than that time; the message gives both and the fix.
        """
        duration = as_float("duration", duration, error=ShaperError, positive=True,
                            hint="the simulated time in s")
        last = self.duration
        if dt is not None:
            dt = as_float("dt", dt, error=ShaperError, positive=True,
                          hint="the controller sample period in s")
            last = float(np.rint(last / dt)) * dt
            ok = round(last / dt) <= round(duration / dt)
        else:
            ok = last <= duration * (1.0 + 1e-12)
        if not ok:
            raise ShaperError(
                f"duration = {duration:g} s: the shaper {self._label or ''} issues its last "
                f"impulse at {last:.6g} s, after the run ends, so only part of the slew would "
                f"be commanded; simulate at least {last:.6g} s (plus the settling time) or use "
                f"a shorter shaper")
        return last

    # -- value semantics --------------------------------------------------------------------
    def __eq__(self, other):
        if not isinstance(other, Shaper):
            return NotImplemented
        if self.n_impulses != other.n_impulses:
            return False
        scale = max(1.0, self.duration, other.duration)
        return bool(np.allclose(self._times, other._times, rtol=0.0, atol=EQ_TOL * scale)
                    and np.allclose(self._amplitudes, other._amplitudes, rtol=0.0, atol=EQ_TOL))

    def __hash__(self):  # consistent with tolerant equality: equal shapers have equal length
        return hash(("Shaper", self.n_impulses))

    def __repr__(self):
        name = self._label or "shaper"
        modes = ", ".join(f"({om:.6g} rad/s, {ze:.4g})" for om, ze in self._modes)
        return (f"Shaper({name!r}: {self.n_impulses} impulses over {self.duration:.6g} s, "
                f"times={_fmt(self._times)} s, amplitudes={_fmt(self._amplitudes)}"
                + (f", modes=[{modes}]" if modes else "") + ")")

    def to_dict(self) -> dict:
        """Plain-data form: ``times``, ``amplitudes``, ``duration``, ``modes``, ``label``."""
        return {"label": self._label, "times": self._times.tolist(),
                "amplitudes": self._amplitudes.tolist(), "duration": self.duration,
                "modes": [list(m) for m in self._modes]}

    # -- algebra ----------------------------------------------------------------------------
    def convolve(self, other: "Shaper") -> "Shaper":
        """Convolve two shapers: times add, amplitudes multiply, coincident impulses merge.

        Notes
        -----
        The paper's Eq. 9 (multi-mode shaping). The residual of the product is the product of
        the residuals, so the result keeps every zero of both factors.
        """
        if not isinstance(other, Shaper):
            raise ShaperError(f"convolve: expected a Shaper, got {type(other).__name__}")
        t = (self._times[:, None] + other._times[None, :]).ravel()
        a = (self._amplitudes[:, None] * other._amplitudes[None, :]).ravel()
        labels = [x for x in (self._label, other._label) if x and x != "none"]
        return Shaper(t, a, modes=self._modes + other._modes, label="*".join(labels) or "none")

    def __mul__(self, other):
        if not isinstance(other, Shaper):
            return NotImplemented
        return self.convolve(other)

    # -- residual vibration -----------------------------------------------------------------
    def residual_vibration(self, omega, zeta=0.0):
        """Percentage residual vibration ``V(omega, zeta)`` relative to one unit impulse.

        Parameters
        ----------
        omega : float or array_like
            Natural frequency, rad/s (vectorised).
        zeta : float, default: 0.0
            Damping ratio in [0, 1).

        Returns
        -------
        float or ndarray
            ``V`` in [0, 1] for a positive shaper; same shape as ``omega``.

        Notes
        -----
        SPEC §2, from the paper's Eq. 6; computed by :func:`residual_phasor`.
        """
        zeta = check_mode(1.0, zeta)[1]
        if isinstance(omega, (bool, np.bool_, str, bytes)) or omega is None:
            raise ShaperError(f"omega = {omega!r}: must be a frequency in rad/s (a number or "
                              "an array of numbers)")
        try:
            om = np.asarray(omega, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ShaperError(f"omega = {omega!r}: must be a frequency in rad/s") from None
        if not np.all(np.isfinite(om)):
            raise ShaperError("omega: must be finite (rad/s)")
        if np.any(om < 0):
            raise ShaperError(f"omega = {float(om[om < 0].flat[0])}: must be >= 0 rad/s (the "
                              "residual vibration is defined for non-negative frequencies)")
        v = np.abs(residual_phasor(self._times, self._amplitudes, om, zeta))
        return float(v) if np.ndim(v) == 0 else v

    # -- shaping a command ------------------------------------------------------------------
    def apply(self, r, t):
        """Shape a sampled command: ``r_s(t) = sum_k A_k r(t - t_k)``.

        Parameters
        ----------
        r : array_like, shape (n,) or (n, m)
            Command samples, time along the first axis.
        t : array_like, shape (n,)
            Sample times, s, increasing.

        Returns
        -------
        ndarray, same shape as ``r``
            The shaped command. ``r`` is linearly interpolated between samples and held at
            ``r[0]`` before ``t[0]`` (and at ``r[-1]`` after ``t[-1]``); impulses on the sample
            grid therefore shift the samples exactly.
        """
        t = as_vector("t", t, error=ShaperError)
        r = np.asarray(r, dtype=float)
        if r.shape[:1] != t.shape:
            raise ShaperError(f"r: has {r.shape[0] if r.ndim else 0} samples along its first "
                              f"axis, t has {t.size}; time runs along the first axis")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ShaperError("t: must be strictly increasing")
        flat = r.reshape(t.size, -1)
        out = np.zeros_like(flat)
        for tk, ak in zip(self._times, self._amplitudes):
            for j in range(flat.shape[1]):
                out[:, j] += ak * np.interp(t - tk, t, flat[:, j])
        return out.reshape(r.shape)

    def step(self, t, amplitude=1.0):
        """Exact shaped step ``amplitude * sum_k A_k H(t - t_k)`` with ``H(0) = 1``.

        The impulse at ``t_k`` acts from ``t_k`` on; a sample within 1e-12 s (relative) of
        ``t_k`` counts as at ``t_k``, so ``t = k * dt`` matches :meth:`on_grid` times exactly.
        """
        tt = np.asarray(t, dtype=float)
        tk = self._times - TIME_TOL * np.maximum(1.0, self._times)
        h = (tt[..., None] >= tk).astype(float)
        out = float(amplitude) * (h @ self._amplitudes)
        return float(out) if np.ndim(out) == 0 else out

    def ramp(self, t, slope=1.0):
        """Exact shaped ramp ``slope * sum_k A_k max(t - t_k, 0)``."""
        tt = np.asarray(t, dtype=float)
        out = float(slope) * (np.maximum(tt[..., None] - self._times, 0.0) @ self._amplitudes)
        return float(out) if np.ndim(out) == 0 else out

    # -- sampled realisation ----------------------------------------------------------------
    def sample_indices(self, dt) -> np.ndarray:
        """Integer sample indices ``round(t_k / dt)`` of the impulses (exact after
        :meth:`on_grid`)."""
        dt = as_float("dt", dt, error=ShaperError, positive=True,
                      hint="pass the controller sample period in s")
        return np.rint(self._times / dt).astype(np.int64)

    def rounded(self, dt) -> "Shaper":
        """The naive realisation: every impulse time rounded to the nearest multiple of
        ``dt`` (amplitudes unchanged, coincident impulses merged)."""
        idx = self.sample_indices(dt)
        return Shaper(idx * float(dt), self._amplitudes, modes=self._modes,
                      label=f"{self._label}~round")

    def rounding_residual(self, dt) -> dict:
        """Residual vibration that naive rounding to the grid leaves at each design mode.

        Returns
        -------
        dict
            ``{(omega, zeta): V}`` for every mode in :attr:`modes`.
        """
        s = self.rounded(dt)
        return {m: s.residual_vibration(m[0], m[1]) for m in self._modes}

    def on_grid(self, dt) -> "Shaper":
        """Realise the shaper at sample period ``dt`` keeping zero vibration at its modes.

        Every impulse is split between its two neighbouring samples, then the amplitudes on
        those samples are re-solved (minimum change, non-negative where possible) so that the
        constraint equations of the original hold on the grid: zero residual (and as many zero
        derivatives as the original has, Eq. 7) at each design mode, zero residual at the nulls
        of EI-type factors, unit sum.

        Parameters
        ----------
        dt : float
            Controller sample period, s.

        Returns
        -------
        Shaper
            Times are exact multiples ``k * dt``; same :attr:`modes`.

        Raises
        ------
        ShaperError
            ``dt`` too coarse: a design mode has fewer than 4 samples per damped period
            (``omega_d dt >= pi / 2``), or the constraints cannot be met on the grid.
        """
        from ._grid import realise_on_grid
        return realise_on_grid(self, dt)
