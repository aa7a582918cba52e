"""``SimResult``: the time series of one run, the inputs that made it, its metrics and plot."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .metrics import METRIC_KEYS, compute_metrics, evaluate


class PhysicalSeries:
    """The physical modal series ``q``, ``q_rate`` of a run, not yet computed: ``x = T xi``
    from the recorded modal states ``xi`` (``(steps + 1, 2 nb)``) and ``Tt`` (the rows of the
    modal transformation for ``q`` and ``q'``, transposed). :class:`SimResult` computes each on
    its first read (``_kernels.modal_to_physical``, the engine's own arithmetic)."""

    __slots__ = ("xi", "Tt", "n")

    def __init__(self, xi: np.ndarray, Tt: np.ndarray, n: int):
        self.xi, self.Tt, self.n = xi, Tt, int(n)

    def compute(self, which: str) -> np.ndarray:
        """``q`` or ``q_rate`` alone (each column is its own sum over the modal states, so
        either half equals the same columns of the whole product bit for bit)."""
        from ._kernels import modal_to_physical

        cols = self.Tt[:, :self.n] if which == "q" else self.Tt[:, self.n:]
        return modal_to_physical(self.xi, np.ascontiguousarray(cols))


class EnergySeries:
    """The energy series ``E`` of a run, not yet computed: ``E_k = xi_k^T Q xi_k`` from the
    recorded modal states ``xi`` (``(steps + 1, 2 nb, 1)``) and the run's form ``Q``
    (``(2 nb, 2 nb, 1)``). The engine defers it only when no ``E_k`` can be non-finite
    (``_kernels.energy_bounded``: the run's divergence check is unchanged); :class:`SimResult`
    computes it on first read, bit for bit the series the kernel would have filled
    (``_kernels.energy_of``)."""

    __slots__ = ("xi", "Q")

    def __init__(self, xi: np.ndarray, Q: np.ndarray):
        self.xi, self.Q = xi, Q

    def compute(self, which: str) -> np.ndarray:
        from ._kernels import energy_of

        return energy_of(self.xi, self.Q)


class SharedSeries:
    """A series the run shares with the engine's caches (the time grid, the reference
    trajectory and the shaped command of runs with the same plant, reference, shaper and
    ``dt``: ``engine._reference_arrays``), not yet copied. :class:`SimResult` gives its own
    copy on the first read, so a run whose caller reads only the metrics does not copy them,
    and no caller can change what another run reads."""

    __slots__ = ("array",)

    def __init__(self, array: np.ndarray):
        self.array = array

    def compute(self, which: str) -> np.ndarray:
        return self.array.copy()


class Channels(Mapping):
    """The recorded channels of a run: a read-only, picklable mapping name -> series, in the
    order the controller names them (``controller.channels``)."""

    __slots__ = ("_d",)

    def __init__(self, data=()):
        object.__setattr__(self, "_d", dict(data))

    def __getitem__(self, name):
        return self._d[name]

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def __setattr__(self, name, value):
        raise AttributeError("SimResult.channels is read-only")

    def __getstate__(self):
        return self._d

    def __setstate__(self, d):
        object.__setattr__(self, "_d", dict(d))

    def __repr__(self):
        return f"Channels({', '.join(self._d)})"


_DEFERRED = (PhysicalSeries, EnergySeries, SharedSeries)


class _Lazy:
    """A data descriptor for the fields the engine may fill lazily (``q``, ``q_rate``, the
    energy, the time grid, the reference and the command): the value given to the constructor
    is kept; a :class:`PhysicalSeries`, :class:`EnergySeries` or :class:`SharedSeries` is
    replaced by its array on the first read."""

    def __init__(self, name: str):
        self.name = name

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        d = obj.__dict__
        v = d[self.name]
        if isinstance(v, _DEFERRED):    # only the series read
            v = d[self.name] = v.compute(self.name)
        return v

    def __set__(self, obj, value):     # only the dataclass __init__ (frozen otherwise)
        obj.__dict__[self.name] = value


@dataclass(frozen=True, eq=False)
class SimResult:
    """Time series (time along axis 0) of a simulated slew, and everything that produced it.

    Series: ``t`` (s), ``theta``, ``theta_rate`` (rad, rad/s), ``q``, ``q_rate``
    (``(steps + 1, n_modes)``; computed from the recorded modal states on first read),
    ``torque_command``, ``torque`` (applied, N m), ``S`` (switching
    function; NaN for PID), ``gamma`` (compensator state), ``energy`` (``E = q'^T q' + q^T K_qq q``
    over all modes of the true plant; a ``simulate`` run computes it on first read), the
    reference (``theta_ref``, ``theta_ref_rate``, ``torque_ref``), the (shaped) ``command`` and
    the ``disturbance`` torque. ``t``, the
    reference and ``command`` of a ``simulate`` run are the result's own copies, made on
    first read from the engine's caches (:class:`SharedSeries`).

    ``channels``: the controller's recorded channels by name (a read-only mapping name ->
    series, in the order of ``controller.channels``: VSOFC ``S``, ``gamma``, ``w``; PID
    ``integral``; super-twisting ``S``, ``gamma``, ``v``; a user controller its own). ``S`` and
    ``gamma`` are the channels of those names (NaN and 0 when the controller has none).

    ``active``: the appendage damping (``flexslew.active.ActiveDamping``) if the run had one;
    ``appendage_command`` ``(steps + 1, m)`` its applied (limited) actuator commands and
    ``appendage_output`` ``(steps + 1, p)`` its sensor outputs (noise included), else None.

    ``manoeuvre``: the :class:`flexslew.command.Command` the run executed, if the engine gives
    it; None means a step to ``reference.target`` shaped by ``shaper`` (today's runs). The
    metrics take the manoeuvre's end time and hold angle from it.
    """

    t: np.ndarray
    theta: np.ndarray
    theta_rate: np.ndarray
    q: np.ndarray
    q_rate: np.ndarray
    torque_command: np.ndarray
    torque: np.ndarray
    S: np.ndarray
    gamma: np.ndarray
    energy: np.ndarray
    theta_ref: np.ndarray
    theta_ref_rate: np.ndarray
    torque_ref: np.ndarray
    command: np.ndarray
    disturbance: np.ndarray
    plant: Any
    true_plant: Any
    controller: Any
    reference: Any
    shaper: Any
    actuator: Any
    disturbance_model: Any
    uncertainty: Any
    sensors: Any
    dt: float
    duration: float
    seed: int
    residual_after: float = 30.0
    manoeuvre: Any = None
    channels: Any = None
    active: Any = None
    appendage_command: Any = None
    appendage_output: Any = None

    def __post_init__(self):
        object.__setattr__(self, "channels", Channels(self.channels or {}))

    SERIES = ("t", "theta", "theta_rate", "torque_command", "torque", "S", "gamma", "energy",
              "theta_ref", "theta_ref_rate", "torque_ref", "command", "disturbance")

    def metrics(self, *keys, command=None, **params) -> dict:
        """The run's metrics: ``keys`` (registered keys, ``flexslew.metrics.METRICS``) with their
        parameters (``tolerance_deg=0.01``, ``window_start_s=...``, ``residual_after_s=...``).

        No keys: today's ten (``METRIC_KEYS``), with their values (``residual_after_s``, if
        given, moves the residual window). ``end_time_s`` and ``hold_deg`` default to the
        manoeuvre's (``command``, else :attr:`manoeuvre`, else a step to ``reference.target``
        shaped by ``shaper``: end time = the shaper's duration, hold = the target). A parameter
        none of the asked metrics takes raises ``SimulationError`` naming it (a typo).
        """
        if not keys and command is None and not params:
            return compute_metrics(self.theta, self.torque, self.energy, self.dt,
                                   self._hold(), self.actuator.limits, self.residual_after)
        return self._metrics(keys or METRIC_KEYS, params, command=command, strict=True)

    @property
    def hold(self) -> float:
        """The angle (rad) the step metrics (final error, overshoot, settling) measure against:
        the run's :attr:`manoeuvre`'s (``Command.hold``: its final angle, 0 for a scan), else
        ``reference.target``; as ``simulate_batch`` measures the same run."""
        return self._hold()

    def _hold(self, command=None) -> float:
        """:attr:`hold`, or that of ``command`` when one is given to :meth:`metrics`."""
        cmd = command if command is not None else self.manoeuvre
        return self.reference.target if cmd is None else cmd.hold

    def _metrics(self, keys, params, *, command=None, strict=True) -> dict:
        from .metrics import get_metric, run_inputs

        needed = {n for k in keys for n in get_metric(k).needs}
        if command is not None:
            run_inputs(command)         # not a Command: refused here, naming it
        series = {n: getattr(self, n) for n in needed & set(self.SERIES)}
        series.update(dt=self.dt, target=self._hold(command), limits=self.actuator.limits)
        run = {"residual_after_s": self.residual_after}
        if command is None:
            run.update(run_inputs(self._manoeuvre()))
        return evaluate(tuple(keys), series, params, command=command, defaults=run,
                        strict=strict)

    def _manoeuvre(self):
        """The Command the run executed (:attr:`manoeuvre`, or the shaped step of today)."""
        from .command import Step, shaped

        if self.manoeuvre is not None:
            return self.manoeuvre
        step = Step(self.reference.target)
        return shaped(step, self.shaper) if self.shaper is not None else step

    def plot(self, path=None, *, title: str | None = None):
        """The paper's two-panel figure (angle, rate, torque | modal displacements, energy)."""
        from .plotting import plot_result
        return plot_result(self, path=path, title=title)

    def to_columns(self) -> dict:
        """Plain columns for a table (CSV/Parquet): series plus ``q_i``, ``q_rate_i``."""
        cols = {name: getattr(self, name) for name in self.SERIES}
        for i in range(self.q.shape[1]):
            cols[f"q_{i + 1}"] = self.q[:, i]
            cols[f"q_rate_{i + 1}"] = self.q_rate[:, i]
        return cols

    def __repr__(self):
        return (f"SimResult({getattr(self.controller, 'name', self.controller)}, "
                f"steps={self.t.size - 1}, dt={self.dt}, seed={self.seed})")

    def __eq__(self, other):  # bit-for-bit equality of the series
        if not isinstance(other, SimResult):
            return NotImplemented
        if list(self.channels) != list(other.channels) or not all(
                np.array_equal(v, other.channels[k], equal_nan=True)
                for k, v in self.channels.items()):
            return False
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name), equal_nan=True)
                   for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray))


# lazy fields: the engine passes a PhysicalSeries (q, q_rate), an EnergySeries (energy) or a
# SharedSeries (the time grid, the reference, the command); any caller may pass arrays
for _name in ("q", "q_rate", "energy", "t", "theta_ref", "theta_ref_rate", "torque_ref",
              "command"):
    setattr(SimResult, _name, _Lazy(_name))
del _name
