"""The closed-loop engine: ``simulate`` (one run) and ``simulate_batch`` (many, one compiled call).

Digital controller sampled at ``dt`` with zero-order hold; the true plant between samples
integrated exactly (matrix exponential, in block-diagonal modal form, see ``discretise.py``).
The loop itself is compiled (``_kernels.closed_loop``); a single run is a batch of one.
What does not change between runs with the same plant, shaper, reference and ``dt`` (the ZOH,
the on-grid shaper, the shaped command and reference trajectory) is kept in small bounded
caches keyed on those values (``_cache.py``); ``SimResult.q``/``q_rate`` are built on first read.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ._cache import LRU, plant_key, reference_key, shaper_key
from ._validate import _short, as_float, as_int
from .actuator import Actuator, Sensors
from .controllers import REGISTRY, Signals, kinds
from .discretise import cached_modal_zoh, cached_zoh_data, cached_zoh_stack
from .disturbance import Disturbance
from .errors import ControllerError, DivergenceError, ShaperError, ShortRunWarning, SimulationError
from .metrics import METRIC_KEYS, RESIDUAL_AFTER, STEP_RELATIVE
from .model import FlexibleSpacecraft
from .reference import ReferenceModel
from .result import EnergySeries, PhysicalSeries, SharedSeries, SimResult
from .uncertainty import Uncertainty, true_plant_stack

__all__ = ["simulate", "simulate_batch", "Sample", "BatchResult", "steps_for", "COMMAND_MODES"]

#: How a command becomes the reference the loop follows (``command_mode``):
#: ``"reference_model"``: the sampled command is the reference model's input (as a step is);
#: ``"direct"``: the command itself is the reference, ``theta_m = theta_d``,
#: ``theta_m' = theta_d'`` and the torque feedforward ``T_m = J theta_d''`` (J the nominal
#: plant's total inertia); ``"auto"`` (the default): ``"reference_model"`` for a command that
#: needs it (a step: its rate is an impulse), ``"direct"`` for every other command.
COMMAND_MODES = ("auto", "reference_model", "direct")


#: Most samples one run may have (20 float64 series of this length are about 3 GB).
MAX_STEPS = 20_000_000


def steps_for(duration: float, dt: float) -> int:
    """Number of samples in ``duration``; refuse a duration that is not a multiple of ``dt``."""
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    duration = as_float("duration", duration, error=SimulationError, positive=True,
                        hint="the simulated time in s")
    ratio = duration / dt                      # inf for a subnormal dt: refused just below
    steps = int(round(ratio)) if math.isfinite(ratio) else MAX_STEPS + 1
    if steps > MAX_STEPS:
        raise SimulationError(f"duration = {duration} s at dt = {dt} s is {ratio:.3g} samples: more "
                              f"than the {MAX_STEPS} a run may hold in memory (about 20 series "
                              f"of float64 each); shorten the duration or use a coarser dt")
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise SimulationError(f"duration = {duration} s is not a multiple of dt = {dt} s; "
                              f"choose duration = {max(steps, 1) * dt:g} s or another dt")
    return steps


def _check_controller(controller):
    """A controller of a registered class (controllers.REGISTRY), not a subclass of one."""
    cls = type(controller)
    if REGISTRY.get(getattr(cls, "kind", None)) is not cls:
        raise SimulationError(f"controller = {_short(controller)}: must be a registered "
                              f"controller ({', '.join(kinds())}: flexslew."
                              f"{', flexslew.'.join(c.__name__ for c in REGISTRY.values())}); "
                              f"a new kind is added with flexslew.controllers.register")


#: Seeds are non-negative and below 2**63: NumPy's SeedSequence takes any non-negative integer,
#: but a seed is stored with the result and in campaign tables as an int64.
SEED_LIMIT = 2 ** 63


def check_seed(seed, name: str = "seed") -> int:
    """``seed`` as an int in ``[0, 2**63)``, or a ``SimulationError`` naming it."""
    return as_int(name, seed, error=SimulationError, lo=0, hi=SEED_LIMIT - 1,
                  hint="a seed is an integer 0 <= seed < 2**63 (NumPy's default_rng)")


#: The parts of a run, the class each must be, and how to get a default.
_PARTS = {"uncertainty": Uncertainty, "actuator": Actuator, "disturbance": Disturbance,
          "sensors": Sensors}


def _check_part(name: str, value):
    cls = _PARTS[name]
    if not isinstance(value, cls):
        raise SimulationError(f"{name} = {_short(value)}: must be a flexslew.{cls.__name__} "
                              f"(or None for the default {cls.__name__}())")
    return value


def _check_shaper(shaper):
    from .shaping import Shaper

    if shaper is not None and not isinstance(shaper, Shaper):
        fix = (f"build one with flexslew.shaping.parse({shaper!r})" if isinstance(shaper, str)
               else "build one with flexslew.shaping.parse('TYPE:OMEGA[:ZETA]') or a design "
                    "function such as flexslew.shaping.zvd(omega, zeta)")
        raise SimulationError(f"shaper = {_short(shaper)}: must be a flexslew.shaping.Shaper or "
                              f"None (unshaped); {fix}")


def _check_residual_after(residual_after, duration: float) -> float:
    """The residual-energy window start: ``None`` is RESIDUAL_AFTER, or no window (NaN) for a
    run shorter than that; a value given must lie within the run."""
    if residual_after is None:
        return RESIDUAL_AFTER
    x = as_float("residual_after", residual_after, error=SimulationError, nonnegative=True,
                 hint="the start of the residual-vibration window in s")
    if x > duration:
        raise SimulationError(f"residual_after = {x} s: must be <= duration = {duration} s "
                              f"(the window starts inside the run); pass a smaller "
                              f"residual_after or a longer duration")
    return x


@dataclass(frozen=True)
class Sample:
    """What varies between the runs of a batch (one Monte Carlo sample).

    Each field must be an instance of its class (``None`` is read as the default); ``seed`` an
    integer ``0 <= seed < 2**63``. ``command`` (a ``flexslew.command.Command``) and
    ``command_mode``: this sample's own manoeuvre (a campaign dispersing the slew angle), which
    replaces ``simulate_batch``'s ``command``; None: the batch's. Samples with the same command
    run in one compiled call.
    """

    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    actuator: Actuator = field(default_factory=Actuator)
    disturbance: Disturbance = field(default_factory=Disturbance)
    sensors: Sensors = field(default_factory=Sensors)
    seed: int = 0
    command: object = None
    command_mode: str = "auto"

    def __post_init__(self):
        for name, cls in _PARTS.items():
            v = getattr(self, name)
            object.__setattr__(self, name, cls() if v is None else _check_part(name, v))
        object.__setattr__(self, "seed", check_seed(self.seed))
        if self.command is not None or self.command_mode != "auto":
            _check_command(self.command, self.command_mode)


@dataclass
class BatchResult:
    """Metrics of each run of a batch: ``metrics[key]`` is an array over samples."""

    metrics: dict
    status: np.ndarray          # -1 ok, else the sample index where the state diverged
    errors: list                # None or a message per sample

    def row(self, i: int) -> dict:
        return {k: float(v[i]) for k, v in self.metrics.items()}


def _shaped_command(shaper, target: float, steps: int, dt: float) -> np.ndarray:
    """The shaped step held over each sample: ``target * sum_k A_k H(t - t_k)`` on the grid.

    The shaper is first realised on the grid (``shaper.on_grid(dt)``, zero residual at its
    design modes); impulse ``k`` then acts from sample ``round(t_k / dt)`` on.
    """
    if shaper is None:
        return np.full(steps + 1, float(target))
    grid = shaper.on_grid(dt)
    idx = np.unique(np.clip(np.asarray(grid.sample_indices(dt)), 0, steps + 1))
    # the command is piecewise constant between impulse samples: evaluate the shaper's own
    # exact step at those samples only and hold each level until the next impulse
    levels = np.asarray(grid.step(idx[idx <= steps] * dt, target), dtype=float)
    r = np.zeros(steps + 1)
    bounds = np.append(idx[idx <= steps], steps + 1)
    for lvl, a, b in zip(levels, bounds[:-1], bounds[1:]):
        r[a:b] = lvl
    return r


#: Shaped commands with their reference trajectories, kept between runs: (plant, reference,
#: shaper, steps, dt) -> the four arrays. Entries of more than REF_CACHE_STEPS samples are not
#: kept (four float64 series each: at most 4 x 16 MB).
_REF_CACHE = LRU(4, "reference")
REF_CACHE_STEPS = 500_000
#: The time grids ``arange(steps + 1) * dt`` of recent runs (the result gets a copy).
_TIMES = LRU(4, "times")


def _command_key(cmd):
    """The exact values a command computes with (its class and fields, arrays as bytes, a
    shaper by :func:`shaper_key`), or None (not cacheable: an unknown field type)."""
    from dataclasses import fields as dc_fields, is_dataclass

    from .command import Command
    from .shaping import Shaper

    if isinstance(cmd, Shaper):
        return shaper_key(cmd)
    if not (isinstance(cmd, Command) and is_dataclass(cmd)):
        return None
    out = [type(cmd)]
    for f in dc_fields(cmd):
        if f.name.startswith("_"):
            continue
        v = getattr(cmd, f.name)
        if v is None or isinstance(v, (bool, int, str)):
            k = (type(v).__name__, v)
        elif isinstance(v, float):
            k = ("float", np.float64(v).tobytes())
        elif isinstance(v, np.ndarray):
            k = ("array", v.dtype.str, v.shape, np.ascontiguousarray(v).tobytes())
        else:
            k = _command_key(v)
            if k is None:
                return None
        out.append((f.name, k))
    return tuple(out)


def _check_command(command, command_mode):
    """``(command, mode)`` validated: ``mode`` resolved to "reference_model" or "direct"."""
    from .command import Command

    if not (isinstance(command_mode, str) and command_mode in COMMAND_MODES):
        raise SimulationError(f"command_mode = {_short(command_mode)}: must be one of "
                              f"{', '.join(map(repr, COMMAND_MODES))} (\"reference_model\": the "
                              f"command drives the reference model; \"direct\": the command is "
                              f"the reference, with torque feedforward J theta_d'')")
    if command is None:
        if command_mode == "direct":
            raise SimulationError("command_mode = 'direct' without a command: the default "
                                  "command is a step, whose rate is an impulse; give a smooth "
                                  "command (flexslew.command.SCurve, ...) or command_mode='auto'")
        return None, "reference_model"
    if not isinstance(command, Command):
        raise SimulationError(f"command = {_short(command)}: must be a flexslew.command.Command "
                              f"(Step, SCurve, BangBang, Versine, Cycloidal, SineScan, "
                              f"RasterScan, Profile, shaped(...)) or None (a step to "
                              f"reference.target)")
    x0 = float(command.initial)
    if x0 != 0.0:
        raise SimulationError(f"command: starts at theta = {x0!r} rad (command.initial), but "
                              f"the plant starts at rest at theta = 0; give a command that "
                              f"starts at 0 (start=0.0)")
    if command.needs_reference:
        if command_mode == "direct":
            raise SimulationError(f"command_mode = 'direct' with {type(command).__name__}: a "
                                  f"step's rate is an impulse, it cannot be the reference "
                                  f"itself; use command_mode='reference_model' (or 'auto') or "
                                  f"a smooth profile such as SCurve.from_torque(...)")
        return command, "reference_model"
    return command, ("direct" if command_mode == "auto" else command_mode)


#: Shaped commands of recent runs, by the exact values of command and shaper: their peaks
#: (a dense search, tens of ms for a shaped S-curve, cached on the object) are computed once,
#: not on every run's torque check.
_MANOEUVRES = LRU(8, "manoeuvre")


def _manoeuvre(command, shaper, reference):
    """The Command a run executes: ``command`` (or the default step) shaped by ``shaper``."""
    from .command import Step, shaped

    cmd = Step(reference.target) if command is None else command
    if shaper is None:
        return cmd
    ck, sk = _command_key(cmd), shaper_key(shaper)
    return _MANOEUVRES.get(None if ck is None or sk is None else (ck, sk),
                           lambda: shaped(cmd, shaper))


def _command_arrays(nominal, reference, shaper, steps, dt, command, mode) -> dict:
    """The four arrays of a run with an explicit command (see :func:`_reference_arrays`)."""
    from .command import Step

    if type(command) is Step:       # today's shaped step (the shaper realised on the grid)
        rs = _shaped_command(shaper, command.target, steps, dt)
        th = rt = ac = None
    else:
        th, rt, ac = _manoeuvre(command, shaper, reference).on_grid(steps, dt)
        rs = np.ascontiguousarray(th, dtype=float)
    for name, a in (("theta_d", th), ("rate_d", rt), ("accel_d", ac)):
        if a is not None and not np.all(np.isfinite(a)):
            raise SimulationError(f"command: its sampled {name} is not finite; check the "
                                  f"command's parameters")
    if mode == "reference_model":
        ref = reference.trajectory(nominal, rs, dt)
    else:
        with np.errstate(all="ignore"):
            Tm = nominal.J * np.asarray(ac, dtype=float)
        ref = {"theta_m": rs, "theta_m_rate": np.ascontiguousarray(rt, dtype=float),
               "T_m": np.ascontiguousarray(Tm)}
    ref["r_s"] = rs
    return ref


def _reference_arrays(nominal, reference, shaper, steps: int, dt: float, command=None,
                      command_mode: str = "reference_model") -> dict:
    """``theta_m``, ``theta_m_rate``, ``T_m`` and the shaped command ``r_s`` of a run.

    ``command`` None: the step to ``reference.target`` shaped by ``shaper`` (today's run, bit
    for bit). Else the command (shaped by ``shaper``) sampled on the grid, through the
    reference model or used directly (``command_mode``, already resolved).

    The arrays may be shared with other runs (the cache): the kernel only reads them, and
    :func:`simulate` hands copies to its result.
    """
    key = None
    if steps <= REF_CACHE_STEPS:
        parts = (plant_key(nominal), reference_key(reference),
                 ("unshaped",) if shaper is None else shaper_key(shaper),
                 ("step",) if command is None else _command_key(command))
        if all(k is not None for k in parts):
            key = (*parts, command_mode, steps, np.float64(dt).tobytes())

    def make():
        if command is not None:
            return _command_arrays(nominal, reference, shaper, steps, dt, command, command_mode)
        rs = _shaped_command(shaper, reference.target, steps, dt)
        ref = reference.trajectory(nominal, rs, dt)
        ref["r_s"] = rs
        return ref
    return _REF_CACHE.get(key, make)


def _torque_check(command, shaper, reference, nominal, limits, stacklevel):
    """Warn (``TorqueWarning``) before the run if the command asks for more torque than the
    tightest actuator limit of the run (``limits``: (u_min, u_max) pairs)."""
    from .command import TorqueWarning, torque_warning

    if command is None or command.needs_reference:
        return
    u = min(min(-lo, hi) for lo, hi in limits)
    if not (math.isfinite(u) and u > 0):
        return
    msg = torque_warning(_manoeuvre(command, shaper, reference), nominal.J, u)
    if msg is not None:
        warnings.warn(msg, TorqueWarning, stacklevel=stacklevel)


def _prepare_common(nominal, controller, reference, shaper, duration, dt, command=None,
                    command_mode="reference_model"):
    if not isinstance(nominal, FlexibleSpacecraft):
        raise SimulationError(f"plant = {_short(nominal)}: must be a FlexibleSpacecraft")
    _check_controller(controller)
    steps = steps_for(duration, dt)
    dt = float(dt)
    reference = ReferenceModel() if reference is None else reference
    if not isinstance(reference, ReferenceModel):
        raise SimulationError(f"reference = {_short(reference)}: must be a "
                              f"flexslew.ReferenceModel or None (the paper's default)")
    _check_shaper(shaper)
    if shaper is not None:
        try:                    # a run shorter than the shaped command: said, not refused
            shaper.check_fits(steps * dt, dt=dt)   # (short diagnostic runs are legitimate)
        except ShaperError as exc:
            warnings.warn(f"{exc}", ShortRunWarning, stacklevel=4)
    if command is not None:     # a manoeuvre still under way when the run ends: said
        end = float(_manoeuvre(command, shaper, reference).end_time)
        if not end <= steps * dt:
            warnings.warn(f"command: the manoeuvre ends at t = {end:.6g} s, after the run's "
                          f"{steps * dt:.6g} s; the metrics after the manoeuvre's end are NaN "
                          f"and the final error is the command's, not the loop's; lengthen "
                          f"duration or size the command faster", ShortRunWarning,
                          stacklevel=4)
    ref = _reference_arrays(nominal, reference, shaper, steps, dt, command, command_mode)
    b_hat = nominal.nominal_input_gain()
    cp = np.ascontiguousarray(controller.as_array(b_hat, dt), dtype=float)
    return steps, reference, ref, cp


def _run(nominal, controller, samples: Sequence[Sample], *, reference, shaper, duration, dt,
         record_xi: bool, command=None, command_mode="reference_model", active=None,
         record: str = "all", metrics=None, defer_energy=False):
    """Set up and run one compiled call for ``samples``.

    ``record``: ``"all"`` (every series) or ``"metrics"`` (a batch that reads only theta, T
    and E: theta', T_c and the channels are (1, B) stand-ins the batch loop does not write;
    a single-run loop, B = 1 with ``record_xi``, and a Python controller, whose callback
    writes its channels, record everything). Internal: the callers pass a literal.
    ``metrics = residual_after`` with ``record="metrics"``: where the block loop runs the
    batch (``_kernels.block_loop``), today's ten metrics (against ``_hold(command,
    reference)``) are accumulated in the loop and nothing is recorded; returned as
    ``r["metrics"]`` (B, 10), else ``None``. ``defer_energy`` (a single run): the energy
    pass may be left for the first read (``_kernels.closed_loop(energy=False)``);
    ``r["energy_filled"]`` says whether ``E`` was computed."""
    if record not in ("all", "metrics"):
        raise SimulationError(f"record = {_short(record)}: must be 'all' or 'metrics'")
    steps, reference, ref, cp = _prepare_common(nominal, controller, reference, shaper,
                                                duration, dt, command, command_mode)
    if active is not None:
        from .active.run import check_active
        check_active(active, nominal, controller)
    dt = float(dt)
    B = len(samples)
    nb = nominal.n_modes + 1
    # a batch (no appendage loop) needs only its true plants' matrices: as data, not objects
    data = (true_plant_stack(nominal, [s.uncertainty for s in samples])
            if B > 1 and active is None else None)
    if data is None:
        plants = [s.uncertainty.true_plant(nominal) for s in samples]
        if any(p.n_modes != nominal.n_modes for p in plants):
            raise SimulationError("every true plant of a batch must have the nominal's mode "
                                  "count")
    else:
        plants = None
    lag = {s.actuator.lag for s in samples}
    rate = {s.actuator.rate_limit for s in samples}
    if len(lag) > 1 or len(rate) > 1:
        raise SimulationError("actuator lag and rate_limit must be the same in every sample of "
                              "a batch; split the batch")
    lag, rate = lag.pop(), rate.pop()
    Phi = np.empty((nb, 4, B))
    Gam = np.empty((2 * nb, B))
    Cth = np.empty((2 * nb, B))
    Crt = np.empty((2 * nb, B))
    Q = np.empty((2 * nb, 2 * nb, B))
    # shared, read-only: copied into the batch arrays (a batch's misses computed together)
    if data is not None:
        zohs = cached_zoh_data(
            data["keys"], lambda js: tuple(data[f][js] for f in ("M", "C", "K", "K_qq", "J")),
            dt, lambda: [cached_modal_zoh(p, dt)
                         for p in [s.uncertainty.true_plant(nominal) for s in samples]])
    else:
        zohs = [cached_modal_zoh(plants[0], dt)] if B == 1 else cached_zoh_stack(plants, dt)
    for j, z in enumerate(zohs):
        Phi[:, :, j], Gam[:, j], Cth[:, j], Crt[:, j], Q[:, :, j] = z.Phi, z.Gam, z.Cth, z.Crt, z.Q
    umin = np.array([s.actuator.limits[0] for s in samples])
    umax = np.array([s.actuator.limits[1] for s in samples])
    db0 = np.array([s.uncertainty.input_gain for s in samples])
    dbamp = np.array([s.uncertainty.input_gain_amplitude for s in samples])
    wdb = {s.uncertainty.input_gain_frequency for s in samples
           if s.uncertainty.input_gain_amplitude}
    if len(wdb) > 1:
        raise SimulationError("input_gain_frequency must be the same in every sample of a batch")
    wdb = wdb.pop() if wdb else 0.0
    if wdb * dt >= math.pi:
        raise SimulationError(f"uncertainty.input_gain_frequency = {wdb!r} rad/s: at or above "
                              f"the Nyquist frequency pi / dt = {math.pi / dt:.6g} rad/s of the "
                              f"sampled run (D_B's sinusoid would be aliased, not simulated); "
                              f"give a lower frequency or a smaller dt")
    # sin(0 k dt) = 0 exactly: no D_B(t) term in any sample needs no sines
    sinDB = np.sin(wdb * np.arange(steps + 1) * dt) if wdb else np.zeros(steps + 1)
    has_noise = any(s.sensors.noisy for s in samples)
    nshape = (B, steps + 1) if has_noise else (B, 1)
    noise_th = np.zeros(nshape)
    noise_rt = np.zeros(nshape)
    from ._draws import gaussian_columns, gaussian_fill
    rngs = [np.random.default_rng(s.seed) for s in samples]
    # the kernel reads time-major (steps + 1, B) arrays: a Gaussian disturbance held one
    # sample is drawn straight into its column (NumPy's draws, compiled); any other is its
    # sequence() copied in; each sample's noise is drawn after its disturbance, as before
    dist = np.empty((steps + 1, B))
    direct = [_draws_every_sample(s.disturbance, steps + 1, dt) for s in samples]
    gaussian_columns(rngs, [s.disturbance.amplitude for s in samples], dist,
                     [j for j in range(B) if direct[j]])
    # the drawn columns whose sum is finite hold only finite draws: one contiguous pass over
    # the time-major array (0.036 ms a sample against 0.07 for each strided column checked on
    # its own); the others are checked exactly, at their place in the samples' order (a
    # finite column whose sum overflows passes that check; the sums of the columns filled
    # below are not consulted)
    if any(direct):
        with np.errstate(all="ignore"):
            finite = np.isfinite(dist.sum(axis=0))
    row = None
    for j, s in enumerate(samples):
        if direct[j]:
            if not finite[j]:
                s.disturbance._check_drawn(dist[:, j])
        else:
            row = np.empty(steps + 1) if row is None else row
            dist[:, j] = s.disturbance.sequence(steps + 1, dt, rngs[j], out=row)
        if has_noise and s.sensors.noisy:
            gaussian_fill(rngs[j], noise_th[j], s.sensors.theta_noise)
            gaussian_fill(rngs[j], noise_rt[j], s.sensors.rate_noise)
    noise_th = np.ascontiguousarray(noise_th.T)
    noise_rt = np.ascontiguousarray(noise_rt.T)
    from . import _kernels
    lean = (record == "metrics" and not (B == 1 and record_xi)
            and controller.code != _kernels.PYTHON)
    ml = 1 if lean else steps + 1      # rows of theta', T_c and the channels
    fused = (lean and metrics is not None and active is None
             and _kernels.block_loop(int(controller.code), B, record_xi))
    mf = 1 if fused else steps + 1     # rows of theta, T and E
    outs = [np.empty((m, B)) for m in (mf, ml, ml, mf, mf)]
    mout = np.empty((B, len(METRIC_KEYS))) if fused else None
    names = tuple(controller.channels)
    # the recorded channels, by name (Controller rule 7): one (steps + 1, B) slab each
    out_ch = np.full((max(len(names), 3), ml, B), np.nan)
    out_xi = np.empty((steps + 1, 2 * nb, B) if record_xi else (1, 2 * nb, B))
    status = np.full(B, -1, dtype=np.int64)
    io = None
    if active is not None:             # the appendage loop: its noise drawn after the hub's
        from .active.run import io_arrays
        io = io_arrays(active, plants, zohs, dt, steps, rngs)
    lag_keep = math.exp(-dt / lag) if lag > 0 else 0.0
    py = None
    if controller.code == _kernels.PYTHON:       # called back from the compiled loop
        py = _PythonRun(controller, B, float(nominal.nominal_input_gain()), dt, out_ch)
        cp[0] = py.slot
        _kernels.PY_RUNS[py.slot] = py
    try:
        filled = _kernels.closed_loop(
            steps, dt, Phi, Gam, Cth, Crt, Q, np.zeros((2 * nb, B)),
            ref["r_s"], ref["theta_m"], ref["theta_m_rate"], ref["T_m"], sinDB,
            int(controller.code), cp, umin, umax, lag_keep, rate * dt,
            db0, dbamp, dist, noise_th, noise_rt, has_noise,
            *outs[:4], (out_ch[0], out_ch[1], out_ch[2]), outs[4], out_xi,
            record_xi, status,
            user=controller.user_law() if controller.code == _kernels.NUMBA else None, io=io,
            metrics=(_hold(command, reference), float(metrics), mout) if fused else None,
            energy=not defer_energy)
    finally:
        if py is not None:
            _kernels.PY_RUNS.pop(py.slot, None)
    channels = {name: out_ch[i] for i, name in enumerate(names)}
    # the series of SimResult.S and .gamma (the channels of those names; else NaN and 0)
    compat = [channels[n] if n in channels else np.broadcast_to(fill, (ml, B))
              for n, fill in (("S", math.nan), ("gamma", 0.0))]
    return dict(steps=steps, reference=reference, ref=ref, plants=plants, zohs=zohs,
                outs=outs[:4] + compat + outs[4:], channels=channels, out_xi=out_xi, Q=Q,
                energy_filled=filled,
                status=status, dist=dist, umin=umin, umax=umax, metrics=mout,
                active=None if io is None else dict(u=io[-2], y=io[-1]),
                py_errors=py.errors if py is not None else [None] * B)


def _draws_every_sample(disturbance, steps, dt) -> bool:
    """``disturbance.draws_every_sample``; False for a disturbance whose ``sequence`` raises
    (it then raises in the run's own order, sample by sample)."""
    try:
        return disturbance.draws_every_sample(steps, dt)
    except SimulationError:
        return False


_SLOTS = itertools.count(1)


class _PythonRun:
    """The state of a Python controller over the samples of one compiled run.

    The kernel calls :meth:`output` then :meth:`update` for each sample ``s`` at each step.
    A bad return value or an exception stops that sample (NaN command, so the loop marks it
    diverged) and keeps the message; the engine raises it as a ``ControllerError``.
    """

    def __init__(self, controller, B: int, b_hat: float, dt: float, out_ch: np.ndarray):
        self.c, self.b_hat, self.dt = controller, b_hat, dt
        self.out_ch = out_ch          # (n_channels, steps + 1, B): output() records into it
        self.slot = next(_SLOTS)
        x0 = np.asarray(controller.initial_state(), dtype=float)
        n = controller.n_states
        self.x = [x0.copy() for _ in range(B)]
        self.sig = [None] * B
        self.k = [0] * B
        self.errors = [None] * B
        self.nch = len(controller.channels)
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            self.errors = [f"{type(controller).__name__}.initial_state() = {_short(x0)}: must "
                           f"be {n} finite numbers (n_states = {n})"] * B

    def _fail(self, s, what, got, need):
        if self.errors[s] is None:
            self.errors[s] = (f"{type(self.c).__name__}.{what} at t = {self.k[s] * self.dt:.6g} "
                              f"s (sample {self.k[s]}) returned {_short(got)}: {need}")
        return math.nan

    def output(self, s, y_th, y_rt, rs, thm, thdm, Tm):
        if self.errors[s] is not None:
            return math.nan
        sig = Signals(np.array([y_th, y_rt]), rs, thm, thdm, Tm)
        self.sig[s] = sig
        need = (f"must be (u_c, recorded): a finite real torque and a tuple of "
                f"{self.nch} finite values (channels {self.c.channels})")
        try:
            out = self.c.output(self.x[s].copy(), sig, self.b_hat, self.dt)
        except Exception as exc:   # the user's code: reported with its own message
            return self._fail(s, "output", exc, f"raised {type(exc).__name__}: {exc}")
        try:
            uc, rec = out
            uc = float(uc)
            rec = tuple(float(v) for v in rec)
        except (TypeError, ValueError):
            return self._fail(s, "output", out, need)
        if isinstance(out[0], (bool, np.bool_)) or len(rec) != self.nch or not (
                math.isfinite(uc) and all(math.isfinite(v) for v in rec)):
            return self._fail(s, "output", out, need)
        k = self.k[s]
        for i, v in enumerate(rec):
            self.out_ch[i, k, s] = v
        return uc

    def update(self, s, uc, T):
        if self.errors[s] is not None:
            return
        n = self.c.n_states
        try:
            xn = self.c.update(self.x[s].copy(), self.sig[s], self.b_hat, uc, T, self.dt)
        except Exception as exc:
            self._fail(s, "update", exc, f"raised {type(exc).__name__}: {exc}")
            return
        try:
            xn = np.asarray(xn, dtype=float)
        except (TypeError, ValueError):
            self._fail(s, "update", xn, f"must be the next state, {n} finite numbers")
            return
        if xn.shape != (n,) or not np.all(np.isfinite(xn)):
            self._fail(s, "update", xn, f"must be the next state, {n} finite numbers")
            return
        self.x[s] = xn
        self.k[s] += 1


def simulate(plant: FlexibleSpacecraft, controller, *, reference: ReferenceModel | None = None,
             shaper=None, duration: float = 60.0, dt: float = 1e-3,
             actuator: Actuator | None = None, disturbance: Disturbance | None = None,
             uncertainty: Uncertainty | None = None, sensors: Sensors | None = None,
             seed: int = 0, residual_after: float | None = None, command=None,
             command_mode: str = "auto", active=None) -> SimResult:
    """Simulate one slew of the flexible spacecraft under ``controller``.

    Parameters
    ----------
    plant : FlexibleSpacecraft
        The *nominal* plant: the controller, reference and shaper are designed on it. The true
        plant is ``uncertainty.true_plant(plant)`` (the nominal one when ``uncertainty`` is None).
    controller : a registered controller (PIDAntiWindup, VSOFC: controllers.REGISTRY)
    reference : ReferenceModel, optional
        Default: the paper's (nominal modes 1-2 under a PD law, step to 60 deg).
    shaper : flexslew.shaping.Shaper, optional
        Shapes the step; realised on the sample grid (``shaper.on_grid(dt)``). None: unshaped.
    duration, dt : float
        Simulated time and controller sample period, s (``duration`` a multiple of ``dt``).
    actuator : Actuator, optional
        Default ``Actuator()``: +-0.5 N m, no lag, no rate limit.
    disturbance : Disturbance, optional
        Default ``Disturbance()``: none (``Disturbance.paper()`` is Eq. 48's 0.1 N(0,1) N m).
    uncertainty : Uncertainty, optional
        Default none: the true plant is the nominal one, ``D_B = 0``.
    sensors : Sensors, optional
        Default perfect.
    seed : int, default 0
        Seed of every random draw of the run (disturbance, sensor noise), ``0 <= seed < 2**63``;
        stored in the result.
    residual_after : float, optional
        Start of the residual-vibration window, s, within ``[0, duration]``. Default: 30 s
        (``metrics.RESIDUAL_AFTER``); a run shorter than that then has no window (its
        ``residual_energy`` is NaN).
    command : flexslew.command.Command, optional
        What the spacecraft is asked to do (docs/manoeuvres.md), sampled on the grid at
        ``t_k = k dt``; it must start at 0 (the plant starts at rest there). None: today's step
        to ``reference.target``. A ``shaper`` shapes it (``shaped(command, shaper)``; a
        ``Step`` is shaped exactly as today). Before the run, a ``TorqueWarning`` says by how
        much the command asks for more than the actuator's torque limit.
    command_mode : {"auto", "reference_model", "direct"}, default "auto"
        How the command becomes the reference the loop follows (:data:`COMMAND_MODES`):
        through the reference model (its input), or directly (``theta_m = theta_d``,
        ``theta_m' = theta_d'``, feedforward ``T_m = J theta_d''``). "auto": the reference
        model for a step (its rate is an impulse: "direct" is refused for it), direct for
        every other command. The PID law reads the command ``r_s`` only (no rate or torque
        feedforward); the VSOFC and LTI laws follow ``theta_m``, ``theta_m'`` and ``T_m``.

    With a command, ``result.manoeuvre`` is the (shaped) command and ``result.reference`` has
    ``target`` = the command's final angle (unchanged for a command that ends at 0, such as a
    scan: a reference model cannot target 0); the step metrics measure against
    ``result.hold``, the command's final angle (0 for a scan).
    active : flexslew.active.ActiveDamping, optional
        Appendage actuators, sensors and their law (PPF, velocity feedback), run beside the
        hub controller; ``SimResult.appendage_command`` / ``appendage_output`` record them.

    Every argument is checked: a wrong type or value (``actuator=0``, ``shaper="zv:3"``,
    ``seed=-1``) raises a ``SimulationError`` naming it, never a silent default.

    Returns
    -------
    SimResult

    Raises
    ------
    SimulationError
        Bad ``dt``/``duration`` or another argument; ``DivergenceError`` if the state becomes
        non-finite.
    ControllerError
        An ``LTIController`` whose discrete ``dt`` differs from ``dt``; a ``PythonController``
        whose ``output``/``update`` raised or returned a bad value (the method and time named).
    """
    sample = Sample(uncertainty=uncertainty, actuator=actuator, disturbance=disturbance,
                    sensors=sensors, seed=seed)      # checks each part and the seed
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    residual_after = _check_residual_after(
        residual_after, as_float("duration", duration, error=SimulationError, positive=True,
                                 hint="the simulated time in s"))
    command, mode = _check_command(command, command_mode)
    _check_shaper(shaper)
    _torque_check(command, shaper, reference, plant, [sample.actuator.limits], stacklevel=3)
    r = _run(plant, controller, [sample], reference=reference, shaper=shaper,
             duration=duration, dt=dt, record_xi=True, command=command, command_mode=mode,
             active=active, defer_energy=True)
    steps = r["steps"]
    if r["py_errors"][0] is not None:
        raise ControllerError(r["py_errors"][0])
    if r["status"][0] >= 0:
        k = int(r["status"][0])
        x = (r["zohs"][0].T @ r["out_xi"][max(k - 1, 0), :, 0])
        raise DivergenceError(
            f"the simulation diverged at t = {k * dt:.6g} s (sample {k}): the state became "
            f"non-finite; last finite state [theta, q..., theta', q'...] = "
            f"{np.array2string(x, precision=4)}; check the gains, dt and the plant")
    n1 = plant.n_modes + 1
    # q, q_rate: computed from the recorded modal states when first read (SimResult)
    Tx = r["zohs"][0].T
    rows = np.r_[1:n1, n1 + 1:2 * n1]
    phys = PhysicalSeries(np.ascontiguousarray(r["out_xi"][:, :, 0]),
                          np.ascontiguousarray(Tx[rows].T), n1 - 1)
    th, rt, Tc, T, S, g, E = (np.array(o[:, 0]) if i in (4, 5) else o[:, 0]
                              for i, o in enumerate(r["outs"]))
    if not r["energy_filled"]:         # computed on first read (no E can be non-finite)
        E = EnergySeries(r["out_xi"], r["Q"])
    t = _TIMES.get((steps, np.float64(dt).tobytes()) if steps <= REF_CACHE_STEPS else None,
                   lambda: np.arange(steps + 1) * dt)
    # the time grid and the reference arrays may be shared with other runs (the caches): the
    # result copies each on its first read (SharedSeries), a metrics-only caller never does
    ref = r["ref"]
    return SimResult(
        t=SharedSeries(t), theta=th, theta_rate=rt, q=phys, q_rate=phys,
        torque_command=Tc, torque=T, S=S, gamma=g, energy=E,
        theta_ref=SharedSeries(ref["theta_m"]), theta_ref_rate=SharedSeries(ref["theta_m_rate"]),
        torque_ref=SharedSeries(ref["T_m"]), command=SharedSeries(ref["r_s"]),
        disturbance=r["dist"][:, 0],
        plant=plant, true_plant=r["plants"][0], controller=controller,
        reference=_result_reference(r["reference"], command), shaper=shaper,
        actuator=sample.actuator,
        disturbance_model=sample.disturbance, uncertainty=sample.uncertainty,
        sensors=sample.sensors, dt=float(dt), duration=float(duration), seed=sample.seed,
        residual_after=float(residual_after),
        manoeuvre=_manoeuvre(command, shaper, r["reference"]),
        channels={n: v[:, 0] for n, v in r["channels"].items()}, active=active,
        appendage_command=None if active is None else r["active"]["u"][:, :, 0],
        appendage_output=None if active is None else r["active"]["y"][:, :, 0])


def _hold(command, reference) -> float:
    """The angle the step metrics measure against: the command's (``Command.hold``: its
    final angle, 0 for one that never ends), or ``reference.target`` without a command."""
    return reference.target if command is None else command.hold


def _result_reference(reference, command):
    """The run's reference with ``target`` = the hold angle (a zero hold cannot be a
    ReferenceModel target: the reference is then returned unchanged)."""
    import dataclasses

    hold = _hold(command, reference)
    if command is None or hold == 0.0 or hold == reference.target:
        return reference
    return dataclasses.replace(reference, target=hold)


def simulate_batch(plant: FlexibleSpacecraft, controller, samples: Sequence[Sample], *,
                   reference: ReferenceModel | None = None, shaper=None,
                   duration: float = 60.0, dt: float = 1e-3,
                   residual_after: float | None = None, command=None,
                   command_mode: str = "auto", metrics: Sequence[str] | None = None,
                   metric_params=None, active=None) -> BatchResult:
    """Run many samples (true plants, actuators, disturbances, seeds) in one compiled call.

    Every sample gives exactly the metrics that ``simulate`` gives for the same inputs (the
    same arithmetic in the same order). A diverged sample gets NaN metrics and an error text.
    ``residual_after``, ``command`` and ``command_mode`` as in :func:`simulate`; ``samples`` a
    non-empty sequence of ``Sample``.

    ``metrics``: registered metric keys (``flexslew.metrics.METRICS``, a user-registered one
    too) computed for each sample besides today's ten (``METRIC_KEYS``, always computed);
    ``metric_params``: their parameters (a mapping or a ``MetricSpec``, e.g.
    ``{"tolerance_deg": 0.01}``; ``end_time_s`` and ``hold_deg`` default to the manoeuvre's,
    ``residual_after_s`` to ``residual_after``). A parameter no registered metric declares is
    refused (a typo); one the asked metrics do not take is ignored, its value still checked.
    """
    from .metrics import MetricSpec, check_parameter, get_metric, parameter_names

    if isinstance(samples, (Sample, str, bytes)) or not hasattr(samples, "__iter__"):
        raise SimulationError(f"samples = {_short(samples)}: must be a sequence of "
                              f"flexslew.Sample; wrap one sample in a list")
    samples = list(samples)
    if not samples:
        raise SimulationError("samples: empty; pass at least one Sample")
    for i, s in enumerate(samples):
        if not isinstance(s, Sample):
            raise SimulationError(f"samples[{i}] = {_short(s)}: must be a flexslew.Sample")
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    residual_after = _check_residual_after(
        residual_after, as_float("duration", duration, error=SimulationError, positive=True,
                                 hint="the simulated time in s"))
    command, mode = _check_command(command, command_mode)
    if metrics is None:
        metrics = ()
    if isinstance(metrics, str) or not isinstance(metrics, (list, tuple)):
        raise SimulationError(f"metrics = {_short(metrics)}: must be a list of registered "
                              f"metric keys, e.g. ['tracking_rms_deg', 'hold_entry_time_s']")
    for k in metrics:
        try:
            get_metric(k)
        except Exception as exc:
            raise SimulationError(str(exc)) from None
    extra = tuple(dict.fromkeys(k for k in metrics if k not in METRIC_KEYS))
    if isinstance(metric_params, MetricSpec):
        metric_params = dict(metric_params.params)
    elif metric_params is None:
        metric_params = {}
    elif not hasattr(metric_params, "items"):
        raise SimulationError(f"metric_params = {_short(metric_params)}: must map metric "
                              f"parameter names to values, e.g. {{'tolerance_deg': 0.01}}")
    metric_params = dict(metric_params)
    for name, value in metric_params.items():
        if name not in parameter_names():
            raise SimulationError(f"metric_params: {_short(name)} is not a parameter of any "
                                  f"registered metric (known: {', '.join(parameter_names())})")
        check_parameter(name, value, where="metric_params.")   # a value checked, used or not
    _check_shaper(shaper)
    # samples with a command of their own (Sample.command: a dispersed slew angle) run in one
    # compiled call per distinct command; the others share the batch's command
    groups: dict = {}
    for j, smp in enumerate(samples):
        if smp.command is None:
            key = ("batch",)
        else:
            ck = _command_key(smp.command)
            key = ("own", ck if ck is not None else id(smp.command), smp.command_mode)
        groups.setdefault(key, []).append(j)
    B = len(samples)
    vals = np.full((B, len(METRIC_KEYS)), np.nan)
    xvals = np.full((B, len(extra)), np.nan)
    status = np.full(B, -1, dtype=np.int64)
    errors = [None] * B
    checked = [(key, idx, *((command, mode) if key == ("batch",) else
                            _check_command(samples[idx[0]].command,
                                           samples[idx[0]].command_mode)))
               for key, idx in groups.items()]
    for key, idx, cmd, md in checked:
        _torque_check(cmd, shaper, reference, plant, [samples[j].actuator.limits for j in idx],
                      stacklevel=3)
    for key, idx, cmd, md in checked:
        _batch_group(plant, controller, [samples[j] for j in idx], idx, reference=reference,
                     shaper=shaper, duration=duration, dt=dt, residual_after=residual_after,
                     command=cmd, mode=md, extra=extra, metric_params=metric_params,
                     vals=vals, xvals=xvals, status=status, errors=errors, active=active)
    out_metrics = {k: vals[:, i].copy() for i, k in enumerate(METRIC_KEYS)}
    out_metrics.update({k: xvals[:, i].copy() for i, k in enumerate(extra)})
    return BatchResult(metrics=out_metrics, status=status, errors=errors)


def _batch_group(plant, controller, samples, idx, *, reference, shaper, duration, dt,
                 residual_after, command, mode, extra, metric_params, vals, xvals, status,
                 errors, active=None):
    """One compiled call for the samples ``idx`` of a batch (one command): their rows of
    ``vals`` (today's ten), ``xvals`` (``extra``), ``status`` and ``errors``, in place."""
    from ._kernels import metrics_batch
    from .metrics import METRICS

    # the series the asked metrics read: none of theta', T_c and the channels (S, gamma) ->
    # the loop records only theta, T and E (the reference and disturbance series are inputs)
    needed = {n for k in extra for n in METRICS[k].needs}
    lean = not needed & {"theta_rate", "torque_command", "S", "gamma"}
    # a batch of one takes the single-run loop (it records the modal states for the energy
    # pass): the same arithmetic either way, faster than the phase form for one sample
    # with no extra metric, a block-loop batch accumulates today's ten in the loop and
    # records nothing (_run, metrics=)
    r = _run(plant, controller, samples, reference=reference, shaper=shaper,
             duration=duration, dt=dt, record_xi=len(samples) == 1, command=command,
             command_mode=mode, active=active, record="metrics" if lean else "all",
             metrics=None if extra else residual_after)
    target = _hold(command, r["reference"])      # the reference as _run checked it
    # else today's ten metrics of every sample in one pass over the kernel's time-major
    # (steps + 1, B) series, the samples in the inner (contiguous) axis: the same compiled
    # formulas as a single run's (metrics_kernel is metrics_batch on one column) and as the
    # block loop's
    B = len(samples)
    allm = r["metrics"]
    if allm is None:
        allm = np.empty((B, len(METRIC_KEYS)))
        metrics_batch(r["outs"][0], r["outs"][3], r["outs"][6], 0, B, float(dt), target,
                      r["umin"], r["umax"], float(residual_after), allm)
    if extra:
        from .metrics import evaluate

        man = _manoeuvre(command, shaper, r["reference"])
        t = np.arange(r["steps"] + 1) * float(dt)
        ref = r["ref"]
        names = ("theta", "theta_rate", "torque_command", "torque", "S", "gamma", "energy")
        # the extra metrics read each sample's series as one contiguous row (_sample_rows)
        rows = {n: _sample_rows(r["outs"][i]) for i, n in enumerate(names) if n in needed}
        if "disturbance" in needed:
            rows["disturbance"] = _sample_rows(r["dist"])
        defaults = {"residual_after_s": float(residual_after)}
    for j, g in enumerate(idx):
        k = int(r["status"][j])
        status[g] = k
        if r["py_errors"][j] is not None:
            errors[g] = r["py_errors"][j]
            continue
        if k >= 0:
            errors[g] = f"diverged at t = {k * dt:.6g} s (sample {k})"
            continue
        vals[g] = allm[j]
        if target == 0.0:        # no slew: the step metrics relative to it are not defined
            vals[g, [METRIC_KEYS.index(m) for m in STEP_RELATIVE]] = np.nan
        if extra:
            series = {n: a[j] for n, a in rows.items()}
            series.update(t=t, theta_ref=ref["theta_m"], theta_ref_rate=ref["theta_m_rate"],
                          torque_ref=ref["T_m"], command=ref["r_s"], dt=float(dt),
                          target=target, limits=(float(r["umin"][j]), float(r["umax"][j])))
            got = evaluate(extra, series, metric_params, command=man, defaults=defaults,
                           strict=False)
            xvals[g] = [got[m] for m in extra]


#: Rows (time steps) per block of :func:`_sample_rows`' transpose: 128 rows of a batch of 32
#: are 32 kB, in the L1/L2 cache while they are scattered into the sample-major copy.
_ROWS_BLOCK = 128


def _sample_rows(a: np.ndarray) -> np.ndarray:
    """``(B, m)`` C-ordered copy of a time-major ``(m, B)`` series (row ``j``: sample ``j``'s
    series, contiguous); for ``B = 1`` a view. A blocked transpose: NumPy's plain transposed
    copy walks one of the two arrays with a large stride, measured 3x slower here."""
    m, B = a.shape
    if B == 1:
        return a.reshape(1, m)
    out = np.empty((B, m))
    for k0 in range(0, m, _ROWS_BLOCK):
        out[:, k0:k0 + _ROWS_BLOCK] = a[k0:k0 + _ROWS_BLOCK].T
    return out
