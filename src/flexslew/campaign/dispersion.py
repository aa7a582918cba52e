"""Dispersions: which parameters of a run vary between the samples of a campaign, and how.

A dispersion table maps parameter names to distributions::

    {"stiffness_scale.1": {"dist": "uniform", "low": 0.6, "high": 1.4},
     "J_scale": {"dist": "truncnormal", "mean": 1.0, "std": 0.05, "low": 0.9, "high": 1.1}}

Every sample draws its values from its own random streams, ``default_rng(SeedSequence(
[campaign_seed, index, crc32(name)]))`` (one stream per sample and parameter), so a sample's
draws do not depend on the chunking, on where it ran, or on which other parameters are dispersed.
The seed of the sample's disturbance and sensor noise is ``sample_seed(campaign_seed, index)``.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace

import numpy as np

from ..errors import CampaignError, FlexslewError

__all__ = ["Uniform", "Normal", "TruncNormal", "Choice", "Dispersion", "PARAMETERS",
           "parse_dispersions", "default_dispersions", "sample_seed", "draw_values",
           "apply_values", "check_draws"]


# --- distributions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Uniform:
    low: float
    high: float
    dist = "uniform"

    def draw(self, rng):
        return float(rng.uniform(self.low, self.high))

    def support(self):
        return self.low, self.high

    def to_dict(self):
        return {"dist": "uniform", "low": self.low, "high": self.high}


@dataclass(frozen=True)
class Normal:
    mean: float
    std: float
    dist = "normal"

    def draw(self, rng):
        return float(self.mean + self.std * rng.standard_normal())

    def support(self):
        return -math.inf, math.inf

    def to_dict(self):
        return {"dist": "normal", "mean": self.mean, "std": self.std}


@dataclass(frozen=True)
class TruncNormal:
    """Normal(mean, std) conditioned on [low, high], drawn by inverting the CDF (one uniform)."""

    mean: float
    std: float
    low: float
    high: float
    dist = "truncnormal"

    def draw(self, rng):
        from scipy.special import ndtr, ndtri
        a = ndtr((self.low - self.mean) / self.std)
        b = ndtr((self.high - self.mean) / self.std)
        x = self.mean + self.std * float(ndtri(a + rng.random() * (b - a)))
        return min(max(x, self.low), self.high)

    def support(self):
        return self.low, self.high

    def to_dict(self):
        return {"dist": "truncnormal", "mean": self.mean, "std": self.std, "low": self.low,
                "high": self.high}


@dataclass(frozen=True)
class Choice:
    values: tuple
    dist = "choice"

    def draw(self, rng):
        return float(self.values[int(rng.integers(len(self.values)))])

    def support(self):
        return min(self.values), max(self.values)

    def to_dict(self):
        return {"dist": "choice", "values": list(self.values)}


_DIST_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
              "truncnormal": ("mean", "std", "low", "high"), "choice": ("values",)}


def _number(where, key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CampaignError(f"{where}: {key} = {v!r}: must be a finite number")
    return float(v)


def parse_distribution(where: str, spec) -> object:
    """A distribution from its table ``{dist = "uniform", low = ..., high = ...}``."""
    if not isinstance(spec, dict) or "dist" not in spec:
        raise CampaignError(f"{where} = {spec!r}: must be a table with a 'dist' key, e.g. "
                            f"{{dist = \"uniform\", low = 0.9, high = 1.1}}")
    kind = spec["dist"]
    if kind not in _DIST_KEYS:
        raise CampaignError(f"{where}: dist = {kind!r}: must be one of {sorted(_DIST_KEYS)}")
    need = _DIST_KEYS[kind]
    extra = sorted(set(spec) - set(need) - {"dist"})
    missing = [k for k in need if k not in spec]
    if missing or extra:
        raise CampaignError(f"{where}: a {kind!r} distribution takes exactly {list(need)}"
                            + (f"; missing {missing}" if missing else "")
                            + (f"; unknown {extra}" if extra else ""))
    if kind == "choice":
        vals = spec["values"]
        if not isinstance(vals, (list, tuple)) or not vals:
            raise CampaignError(f"{where}: values = {vals!r}: must be a non-empty list of numbers")
        return Choice(tuple(_number(where, "values[]", v) for v in vals))
    p = {k: _number(where, k, spec[k]) for k in need}
    if "std" in p and not p["std"] > 0:
        raise CampaignError(f"{where}: std = {p['std']}: must be > 0 (use a choice of one value "
                            f"for a fixed parameter)")
    if "low" in p and not p["low"] < p["high"]:
        raise CampaignError(f"{where}: low = {p['low']}, high = {p['high']}: the bounds are "
                            f"reversed or equal; low must be < high")
    if kind == "uniform":
        return Uniform(p["low"], p["high"])
    if kind == "normal":
        return Normal(p["mean"], p["std"])
    from scipy.special import ndtr
    mass = ndtr((p["high"] - p["mean"]) / p["std"]) - ndtr((p["low"] - p["mean"]) / p["std"])
    if not mass > 1e-9:
        raise CampaignError(f"{where}: [low, high] = [{p['low']}, {p['high']}] holds a "
                            f"probability of {mass:.3g} of Normal({p['mean']}, {p['std']}): "
                            f"move the mean into the bounds or widen them")
    return TruncNormal(p["mean"], p["std"], p["low"], p["high"])


# --- parameters ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Param:
    """A dispersible parameter: ``family`` (per mode when ``per_mode``), its domain, its doc."""

    family: str
    per_mode: bool
    lo: float            # domain: lo < v (open) or lo <= v (closed_lo)
    hi: float
    closed_lo: bool
    doc: str


PARAMETERS = {
    "frequency_scale": Param("frequency", True, 0.0, math.inf, False,
                             "true / nominal constrained frequency omega_i (all modes, or .i)"),
    "stiffness_scale": Param("frequency", True, 0.0, math.inf, False,
                             "true / nominal omega_i^2 (Eq. 47's quantity); frequency scale = "
                             "sqrt(value)"),
    "frequencies": Param("frequency", True, 0.0, math.inf, False,
                         "true omega_i in rad/s (per mode only: frequencies.i)"),
    "damping_scale": Param("damping", True, 0.0, math.inf, True,
                           "true / nominal damping ratio (all modes, or .i)"),
    "coupling_scale": Param("coupling", True, 0.0, math.inf, False,
                            "true / nominal rigid-elastic coupling delta_i (all modes, or .i)"),
    "J_scale": Param("J", False, 0.0, math.inf, False, "true / nominal total inertia J"),
    "input_gain": Param("input_gain", False, -1.0, 1.0, False,
                        "constant part of D_B (Eq. 18: B = B_m (1 + D_B))"),
    "input_gain_amplitude": Param("input_gain_amplitude", False, 0.0, 1.0, True,
                                  "amplitude of the sinusoidal part of D_B"),
    "torque_limit_Nm": Param("torque_limit", False, 0.0, math.inf, False,
                             "actuator torque limit, N m"),
    "disturbance_amplitude_Nm": Param("disturbance_amplitude", False, 0.0, math.inf, True,
                                      "disturbance amplitude d_max (Eq. 48), N m"),
    "theta_noise_rad": Param("theta_noise", False, 0.0, math.inf, True,
                             "hub-angle sensor noise standard deviation, rad"),
    "rate_noise_rad_s": Param("rate_noise", False, 0.0, math.inf, True,
                              "hub-rate sensor noise standard deviation, rad/s"),
    "command_angle_deg": Param("command_angle", False, -3600.0, 3600.0, False,
                               "slew angle of the command, deg (a step, or a rest-to-rest "
                               "profile kept within its limits or duration); also the "
                               "reference's target"),
    "command_amplitude_deg": Param("command_amplitude", False, 0.0, 3600.0, False,
                                   "amplitude of a sine_scan or raster_scan command, deg"),
}

#: ``disturbance_seed`` is not drawn from a distribution: "per-sample" (default) or "fixed".
SEED_MODES = ("per-sample", "fixed")


@dataclass(frozen=True)
class Dispersion:
    """The parsed dispersion table: ``items`` = ((name, distribution), ...) sorted by name."""

    items: tuple
    disturbance_seed: str = "per-sample"

    @property
    def names(self) -> tuple:
        return tuple(n for n, _ in self.items)

    def to_dict(self) -> dict:
        d = {n: dist.to_dict() for n, dist in self.items}
        d["disturbance_seed"] = self.disturbance_seed
        return d


def _split(name: str):
    base, _, idx = name.partition(".")
    return base, idx


def _flatten(table: dict, prefix: str = "") -> dict:
    """TOML turns ``frequency_scale.1 = {...}`` into nested tables: flatten them back."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "dist" not in v and v and all(
                isinstance(x, dict) for x in v.values()):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_dispersions(table: dict | None, n_modes: int, *, where: str = "campaign.dispersions"
                      ) -> Dispersion:
    """Validate a dispersion table against a plant of ``n_modes`` modes (no draw yet)."""
    if table is None:
        table = {}
    if not isinstance(table, dict):
        raise CampaignError(f"{where} = {table!r}: must be a table of parameter = distribution")
    table = _flatten(table)
    seed_mode = table.pop("disturbance_seed", "per-sample")
    if seed_mode not in SEED_MODES:
        raise CampaignError(f"{where}.disturbance_seed = {seed_mode!r}: must be one of "
                            f"{SEED_MODES} ('per-sample': each sample its own seed, derived "
                            f"from the campaign seed and its index)")
    items = []
    per_mode_owner: dict = {}   # (family, mode) -> name
    for name in sorted(table):
        base, idx = _split(name)
        at = f"{where}.{name}"
        if base not in PARAMETERS:
            raise CampaignError(f"{at}: unknown parameter {base!r}; known: "
                                f"{', '.join(sorted(PARAMETERS) + ['disturbance_seed'])}")
        par = PARAMETERS[base]
        if idx:
            if not par.per_mode:
                raise CampaignError(f"{at}: {base} is not per mode; write {base} without "
                                    f"'.{idx}'")
            if not idx.isdigit() or not 1 <= int(idx) <= n_modes:
                raise CampaignError(f"{at}: mode index {idx!r} must be an integer in "
                                    f"1..{n_modes} (the plant's modes, numbered from 1)")
            modes = [int(idx)]
        else:
            if base == "frequencies":
                raise CampaignError(f"{at}: absolute frequencies are per mode; write "
                                    f"frequencies.1, frequencies.2, ... (rad/s)")
            modes = list(range(1, n_modes + 1)) if par.per_mode else [0]
        for m in modes:
            key = (par.family, m)
            if key in per_mode_owner:
                what = f"mode {m}'s {par.family}" if m else par.family
                raise CampaignError(f"{at}: {what} is already dispersed by "
                                    f"{per_mode_owner[key]!r}; keep one of them")
            per_mode_owner[key] = name
        dist = parse_distribution(at, table[name])
        lo, hi = dist.support()
        ok_lo = lo >= par.lo if par.closed_lo else lo > par.lo
        if base == "input_gain":
            ok_lo, ok_hi = lo > -1.0, hi < 1.0
        else:
            ok_hi = hi <= par.hi if par.hi == math.inf else hi < par.hi
        if not (ok_lo and ok_hi) and dist.dist != "normal":
            rng_txt = (f"[{par.lo}, {par.hi})" if par.closed_lo else f"({par.lo}, {par.hi})")
            raise CampaignError(f"{at}: draws can reach [{lo:g}, {hi:g}], outside the "
                                f"parameter's domain {rng_txt} ({par.doc}); narrow the bounds")
        items.append((name, dist))
    return Dispersion(items=tuple(items), disturbance_seed=seed_mode)


def default_dispersions(n_modes: int = 5) -> Dispersion:
    """The paper's uncertainty bound (Eq. 47): ``|w_i^2 - w_im^2| <= 0.4 w_im^2``, i = 1, 2.

    Read as ``w_i^2`` uniform in ``[0.6, 1.4] w_im^2``, i.e. ``stiffness_scale.i ~ U(0.6, 1.4)``
    (frequency scale ``sqrt(stiffness_scale.i)`` in [0.775, 1.183]); everything else as the
    scenario has it, and a per-sample disturbance seed.
    """
    table = {f"stiffness_scale.{i}": {"dist": "uniform", "low": 0.6, "high": 1.4}
             for i in range(1, min(2, n_modes) + 1)}
    return parse_dispersions(table, n_modes)


# --- seeds and draws -------------------------------------------------------------------------

def sample_seed(campaign_seed: int, index: int) -> int:
    """The seed of sample ``index``'s disturbance and noise draws (a 63-bit integer)."""
    ss = np.random.SeedSequence([int(campaign_seed), int(index)])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _name_key(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def draw_values(dispersion: Dispersion, campaign_seed: int, indices) -> np.ndarray:
    """Draws of every dispersed parameter for the given sample indices: shape (n, n_params).

    Value ``[k, j]`` comes from ``default_rng(SeedSequence([campaign_seed, indices[k],
    crc32(name_j)]))``: a stream of its own per sample and parameter.
    """
    indices = np.asarray(indices, dtype=np.int64)
    out = np.empty((indices.size, len(dispersion.items)))
    keys = [_name_key(n) for n in dispersion.names]
    for k, i in enumerate(indices.tolist()):
        for j, (_, dist) in enumerate(dispersion.items):
            rng = np.random.default_rng(np.random.SeedSequence([int(campaign_seed), i, keys[j]]))
            out[k, j] = dist.draw(rng)
    return out


def sample_seeds(dispersion: Dispersion, campaign_seed: int, indices, fixed_seed: int):
    if dispersion.disturbance_seed == "fixed":
        return np.full(len(indices), int(fixed_seed), dtype=np.int64)
    return np.array([sample_seed(campaign_seed, i) for i in indices], dtype=np.int64)


# --- applying draws to a run ----------------------------------------------------------------

def _per_mode(base, n):
    arr = np.atleast_1d(np.asarray(base, dtype=float))
    return np.full(n, float(arr[0])) if arr.size == 1 else arr.astype(float).copy()


_NOMINAL: dict = {}


def _nominal_frequencies(plant) -> np.ndarray:
    """``plant.frequencies``, computed once per plant object (the property checks modality)."""
    hit = _NOMINAL.get(id(plant))
    if hit is None or hit[0] is not plant:
        if len(_NOMINAL) > 64:
            _NOMINAL.clear()
        hit = _NOMINAL[id(plant)] = (plant, np.asarray(plant.frequencies, dtype=float))
    return hit[1]


def effective(names, values, run) -> dict:
    """The true-plant scales and the actuator/disturbance/sensor values of one sample."""
    n = run.plant.n_modes
    u = run.uncertainty
    w = _per_mode(u.frequency_scale, n)
    z = _per_mode(u.damping_scale, n)
    c = _per_mode(u.coupling_scale, n)
    out = {"J": u.J_scale, "input_gain": u.input_gain, "command_angle": None,
           "command_amplitude": None,
           "input_gain_amplitude": u.input_gain_amplitude,
           "torque_limit": run.actuator.torque_limit,
           "disturbance_amplitude": run.disturbance.amplitude,
           "theta_noise": run.sensors.theta_noise, "rate_noise": run.sensors.rate_noise}
    nominal_w = _nominal_frequencies(run.plant)
    for name, v in zip(names, values):
        base, idx = _split(name)
        sl = slice(int(idx) - 1, int(idx)) if idx else slice(None)
        if base == "frequency_scale":
            w[sl] = v
        elif base == "stiffness_scale":
            w[sl] = math.sqrt(v) if v > 0 else math.nan
        elif base == "frequencies":
            w[sl] = v / nominal_w[sl]
        elif base == "damping_scale":
            z[sl] = v
        elif base == "coupling_scale":
            c[sl] = v
        else:
            out[PARAMETERS[base].family] = float(v)
    out.update(frequency_scale=w, damping_scale=z, coupling_scale=c)
    return out


def _tuple_or_scalar(a):
    return float(a[0]) if a.size == 1 else tuple(float(x) for x in a)


def apply_values(names, values, run, seed: int, *, e: dict | None = None):
    """The ``engine.Sample`` of one sample of ``run`` (a RunSpec) with these draws."""
    from ..engine import Sample

    e = effective(names, values, run) if e is None else e
    touched = {PARAMETERS[_split(nm)[0]].family for nm in names}
    unc = run.uncertainty
    if touched & {"frequency", "damping", "coupling", "J", "input_gain", "input_gain_amplitude"}:
        unc = replace(unc, frequency_scale=_tuple_or_scalar(e["frequency_scale"]),
                      damping_scale=_tuple_or_scalar(e["damping_scale"]),
                      coupling_scale=_tuple_or_scalar(e["coupling_scale"]),
                      J_scale=e["J"], input_gain=e["input_gain"],
                      input_gain_amplitude=e["input_gain_amplitude"])
    act = run.actuator
    if "torque_limit" in touched:
        act = replace(act, torque_limit=e["torque_limit"])
    dist = run.disturbance
    if "disturbance_amplitude" in touched:
        dist = replace(dist, amplitude=e["disturbance_amplitude"])
    sens = run.sensors
    if touched & {"theta_noise", "rate_noise"}:
        sens = replace(sens, theta_noise=e["theta_noise"], rate_noise=e["rate_noise"])
    cmd = getattr(run, "command", None)
    mode = getattr(run, "command_mode", "auto")
    if "command_angle" in touched:
        cmd = command_with(cmd, run, angle=math.radians(e["command_angle"]))
    if "command_amplitude" in touched:
        cmd = command_with(cmd, run, amplitude=math.radians(e["command_amplitude"]))
    # the run's command travels with each sample (simulate_batch runs one call per command)
    return Sample(uncertainty=unc, actuator=act, disturbance=dist, sensors=sens, seed=int(seed),
                  command=cmd, command_mode=mode if cmd is not None else "auto")


def command_with(cmd, run, **change):
    """``cmd`` (the run's command; None: the step to ``run.reference.target``) with its
    ``angle`` (a step's target) or ``amplitude`` replaced, through its own constructor (which
    validates it); a shaped command is changed inside. A command without that parameter is a
    CampaignError naming it."""
    from ..command import Shaped, Step

    if cmd is None:
        cmd = Step(run.reference.target)
    if isinstance(cmd, Shaped):
        return Shaped(command_with(cmd.command, run, **change), cmd.shaper)
    (name, value), = change.items()
    field = "target" if isinstance(cmd, Step) and name == "angle" else name
    if not hasattr(cmd, field):
        raise CampaignError(f"command_{name}_deg: the case's command is a "
                            f"{type(cmd).__name__}, which has no {name}; disperse "
                            f"command_angle_deg for a step or a rest-to-rest profile, "
                            f"command_amplitude_deg for a scan")
    return replace(cmd, **{field: value})


def frequency_errors(names, values, run) -> np.ndarray:
    """Relative frequency error ``omega_i / omega_im - 1`` of every mode of one sample."""
    return effective(names, values, run)["frequency_scale"] - 1.0


def check_draws(dispersion: Dispersion, values: np.ndarray, indices, run, *,
                name: str = "") -> None:
    """Refuse, before any work, draws that make a run invalid (with the sample and the fix).

    Checks every sample's true plant in one vectorised pass (frequencies > 0, damping in [0, 1),
    J > delta^T delta so that M is positive definite, the fastest unconstrained mode below the
    Nyquist limit of dt) and builds each sample's parameter objects (their own validation).
    """
    names = dispersion.names
    if not names:
        return
    plant, dt = run.plant, run.dt
    n = plant.n_modes
    nominal = (_nominal_frequencies(plant), np.asarray(plant.damping), np.asarray(plant.coupling),
               plant.J)
    B = len(indices)
    W = np.empty((B, n))
    Z = np.empty((B, n))
    C = np.empty((B, n))
    Js = np.empty(B)

    def fail(k, what):
        vals = ", ".join(f"{nm} = {values[k, j]:.6g}" for j, nm in enumerate(names))
        raise CampaignError(f"dispersion{' of ' + name if name else ''}: sample {indices[k]} "
                            f"draws {vals}: {what}; narrow or truncate the distributions "
                            f"(truncnormal) so that every draw gives a valid run")

    for k in range(B):
        e = effective(names, values[k], run)
        W[k], Z[k], C[k], Js[k] = (e["frequency_scale"], e["damping_scale"],
                                   e["coupling_scale"], e["J"])
        try:
            apply_values(names, values[k], run, 0, e=e)
        except FlexslewError as exc:
            fail(k, str(exc))
        wdb = run.uncertainty.input_gain_frequency
        if e["input_gain_amplitude"] and wdb * dt >= np.pi:     # the engine would refuse it
            fail(k, f"D_B's sinusoid (amplitude {e['input_gain_amplitude']:.4g}) at {wdb:.4g} "
                    f"rad/s is above the Nyquist limit pi/dt = {np.pi / dt:.4g} rad/s of "
                    f"dt = {dt} s")
    omega = W * nominal[0]
    zeta = Z * nominal[1]
    delta = C * nominal[2]
    J = Js * nominal[3]
    for k in np.flatnonzero(~(np.all(omega > 0, axis=1) & np.all(np.isfinite(omega), axis=1))):
        fail(k, "a modal frequency is not > 0")
    for k in np.flatnonzero(~np.all((zeta >= 0) & (zeta < 1), axis=1)):
        fail(k, f"a damping ratio leaves [0, 1): {np.array2string(zeta[k], precision=4)}")
    for k in np.flatnonzero(~(J > np.sum(delta ** 2, axis=1) * (1 + 1e-12))):
        fail(k, f"J = {J[k]:.6g} kg m^2 does not exceed delta^T delta = "
                f"{np.sum(delta[k] ** 2):.6g}: the mass matrix is not positive definite")
    if n:
        M = np.zeros((B, n + 1, n + 1))
        M[:, 0, 0] = J
        M[:, 0, 1:] = delta
        M[:, 1:, 0] = delta
        M[:, 1:, 1:] = np.eye(n)
        K = np.zeros((B, n + 1, n + 1))
        K[:, np.arange(1, n + 1), np.arange(1, n + 1)] = omega ** 2
        ev = np.linalg.eigvals(np.linalg.solve(M, K)).real
        wmax = np.sqrt(np.clip(ev.max(axis=1), 0, None))
        for k in np.flatnonzero(wmax * dt >= np.pi):
            fail(k, f"the fastest unconstrained mode, {wmax[k]:.4g} rad/s, is above the "
                    f"Nyquist limit pi/dt = {np.pi / dt:.4g} rad/s of dt = {dt} s")
