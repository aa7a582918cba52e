"""Performance metrics of a slew (the keys of ``SimResult.metrics()``)."""

from __future__ import annotations

import numpy as np

from ._validate import as_float, as_vector
from .errors import SimulationError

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
    return {k: float(v) for k, v in zip(METRIC_KEYS, out)}
