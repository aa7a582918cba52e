"""Parametric uncertainty: the true plant against the nominal one, and the input gain ``D_B``.

Paper Sec. 3.2 (Eqs. 17-18) and Sec. 4 (Eq. 47); the readings of the garbled values are
documented in docs/reproduction.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import _short, as_float, as_int, as_vector
from .errors import ModelError, SimulationError
from .model import FlexibleSpacecraft


def _scale(name, v):
    # already a multiplier (a finite positive float, or a tuple of them, as _scale returns):
    # returned as it is, which is what the checks below return for it
    if type(v) is float and 0.0 < v < math.inf:
        return v
    if (type(v) is tuple and len(v) > 1
            and all(type(x) is float and 0.0 < x < math.inf for x in v)):
        return v
    arr = as_vector(name, v, error=SimulationError,
                    hint="a multiplier of the nominal value, one for all modes or one per mode")
    if arr.size == 0:
        raise SimulationError(f"{name}: is empty; give one multiplier for all modes or one per "
                              f"mode (1.0 for the nominal value)")
    if np.any(arr <= 0):
        i = int(np.flatnonzero(arr <= 0)[0])
        raise SimulationError(f"{name}[{i}] = {arr[i]}: must be > 0 (a multiplier of the "
                              f"nominal value)")
    return tuple(arr.tolist()) if arr.size > 1 else float(arr[0])


@dataclass(frozen=True)
class Uncertainty:
    """How the true plant and actuator differ from the nominal design.

    Parameters
    ----------
    frequency_scale : float or sequence, default 1.0
        True frequency / nominal, per mode or for all (Eq. 47 bounds ``|w^2 - w_m^2|``).
    damping_scale : float or sequence, default 1.0
        True damping / nominal.
    J_scale : float, default 1.0
        True inertia / nominal.
    coupling_scale : float or sequence, default 1.0
        True couplings / nominal.
    input_gain : float, default 0.0
        Constant part of ``D_B`` (Eq. 18: ``B = B_m (1 + D_B)``).
    input_gain_amplitude : float, default 0.0
        Amplitude of the sinusoidal part of ``D_B``: ``D_B(t) = input_gain +
        input_gain_amplitude sin(input_gain_frequency t)`` (paper: ``0.5 sin(4 t)``).
    input_gain_frequency : float, default 4.0
        rad/s.
    """

    frequency_scale: float | tuple = 1.0
    damping_scale: float | tuple = 1.0
    J_scale: float = 1.0
    coupling_scale: float | tuple = 1.0
    input_gain: float = 0.0
    input_gain_amplitude: float = 0.0
    input_gain_frequency: float = 4.0

    def __post_init__(self):
        for n in ("frequency_scale", "damping_scale", "coupling_scale"):
            object.__setattr__(self, n, _scale(n, getattr(self, n)))
        object.__setattr__(self, "J_scale", as_float("J_scale", self.J_scale,
                                                     error=SimulationError, positive=True))
        object.__setattr__(self, "input_gain", as_float("input_gain", self.input_gain,
                                                        error=SimulationError))
        object.__setattr__(self, "input_gain_amplitude",
                           as_float("input_gain_amplitude", self.input_gain_amplitude,
                                    error=SimulationError, nonnegative=True))
        object.__setattr__(self, "input_gain_frequency",
                           as_float("input_gain_frequency", self.input_gain_frequency,
                                    error=SimulationError, nonnegative=True))
        if abs(self.input_gain) + self.input_gain_amplitude >= 1.0:
            raise SimulationError(
                f"input gain uncertainty |D_B| can reach {abs(self.input_gain) + self.input_gain_amplitude}: "
                f"must stay below 1 (the actuator would reverse or vanish)")

    @classmethod
    def paper(cls) -> "Uncertainty":
        """The project's reading of Sec. 4: ``D_B(t) = 0.5 sin(4 t)``, nominal plant values."""
        return cls(input_gain_amplitude=0.5, input_gain_frequency=4.0)

    def true_plant(self, nominal: FlexibleSpacecraft) -> FlexibleSpacecraft:
        """The plant the simulation integrates (nominal values times the scales)."""
        if not isinstance(nominal, FlexibleSpacecraft):
            raise SimulationError(f"nominal = {_short(nominal)}: must be a FlexibleSpacecraft")
        if (self.frequency_scale == 1.0 and self.damping_scale == 1.0 and self.J_scale == 1.0
                and self.coupling_scale == 1.0):
            return nominal
        n = nominal.n_modes
        for name in ("frequency_scale", "damping_scale", "coupling_scale"):
            k = np.size(getattr(self, name))
            if k not in (1, n):
                raise SimulationError(f"{name}: has {k} entries, the plant has {n} modes; give "
                                      f"one multiplier for all modes or one per mode")
        with np.errstate(all="ignore"):
            z = np.asarray(nominal.damping) * np.asarray(self.damping_scale)
        try:
            return nominal.perturbed(frequency_scale=self.frequency_scale, damping=z,
                                     J_scale=self.J_scale, coupling_scale=self.coupling_scale)
        except ModelError as exc:
            raise SimulationError(
                f"uncertainty (frequency_scale = {_short(self.frequency_scale)}, damping_scale = "
                f"{_short(self.damping_scale)}, J_scale = {self.J_scale}, coupling_scale = "
                f"{_short(self.coupling_scale)}) gives an invalid true plant: {exc}") from None

    def input_gain_sequence(self, steps: int, dt: float) -> np.ndarray:
        """``D_B`` at each sample (held over the sample)."""
        steps = as_int("steps", steps, error=SimulationError, lo=0)
        dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
        with np.errstate(all="ignore"):
            arg = self.input_gain_frequency * (np.arange(steps) * dt)
        if not np.all(np.isfinite(arg)):
            raise SimulationError(f"input_gain_frequency = {self.input_gain_frequency} rad/s: "
                                  f"frequency * t overflows over {steps} samples of dt = {dt} s")
        return self.input_gain + self.input_gain_amplitude * np.sin(arg)


def true_plant_stack(nominal: FlexibleSpacecraft, uncertainties) -> dict | None:
    """The true plants of a batch (``u.true_plant(nominal)`` for each ``u``) as data, not
    objects: ``keys`` (each plant's ``_cache.plant_key``) and the stacks ``M, C, K, K_qq, J``
    (``FlexibleSpacecraft.perturbed_stack``; a sample with every scale 1 is the nominal
    plant itself). None when some sample must be built one by one (the caller then calls
    ``true_plant`` for each, which raises that sample's error if it has one).
    """
    from ._cache import plant_key

    if type(nominal) is not FlexibleSpacecraft:
        return None
    n = nominal.n_modes
    B = len(uncertainties)
    unit = np.array([u.frequency_scale == 1.0 and u.damping_scale == 1.0 and u.J_scale == 1.0
                     and u.coupling_scale == 1.0 for u in uncertainties], dtype=bool)
    rows = np.flatnonzero(~unit)
    fs, ds, cs = (np.empty((rows.size, n)) for _ in range(3))
    js = np.empty(rows.size)
    for r, j in enumerate(rows):
        u = uncertainties[j]
        if any(np.size(v) not in (1, n)
               for v in (u.frequency_scale, u.damping_scale, u.coupling_scale)):
            return None
        fs[r], ds[r], cs[r], js[r] = u.frequency_scale, u.damping_scale, u.coupling_scale, u.J_scale
    nom = dict(M=nominal.M, C=nominal.C, K=nominal.K, K_qq=nominal.K_qq, J=nominal.J)
    out = {f: np.empty((B, *np.shape(a))) for f, a in nom.items()}
    keys = [None] * B
    if rows.size:
        with np.errstate(all="ignore"):
            z = nominal._damping[None, :] * ds         # true_plant's damping, per sample
        st = nominal.perturbed_stack(fs, z, js, cs)
        if st is None:
            return None
        for f in nom:
            out[f][rows] = st[f]
        for r, j in enumerate(rows):
            keys[j] = st["keys"][r]
    if unit.any():
        k = plant_key(nominal)
        for f, a in nom.items():
            out[f][unit] = a
        for j in np.flatnonzero(unit):
            keys[j] = k
    out["keys"] = keys
    return out
