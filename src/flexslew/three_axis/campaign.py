"""Three-axis Monte Carlo campaigns: dispersed plants and wheels flown with the nominal design.

``campaign3(run, samples=, seed=, dispersions=, requirements=)`` flies ``samples`` copies of a
:class:`~flexslew.three_axis.scenario.Run3`, each with its own draws, and returns a pyarrow
table (one row per sample: the draws, the metrics, the requirement verdicts, the error of a run
that failed). Sample ``i`` draws from ``numpy.random.default_rng(SeedSequence([seed, i]))``:
its row is the same whatever the number of samples, workers or their order, and the campaign
seed is stored in every row and in the table's metadata.

Dispersions (:class:`Dispersions3`, half-widths of uniform draws unless said):

- ``inertia``: ``J -> S J S`` with ``S = diag(1 + U(-a, a))`` (stays symmetric positive
  definite; principal inertias and products of inertia move together);
- ``frequency``: each mode's frequency times ``1 + U(-b, b)``;
- ``participation``: each row of ``Delta`` times ``1 + U(-c, c)``;
- ``wheel_torque``, ``wheel_momentum``: each wheel's torque / momentum limit times
  ``1 + U(-d, d)``;
- ``misalignment_rad``: each spin axis tilted by a rotation vector perpendicular to it with
  independent N(0, sigma^2) components (the allocation keeps inverting the nominal axes).

A gaussian disturbance of the run is drawn per sample from ``SeedSequence([seed, i, 1])`` (a
constant one is shared). The controller, the reference model and the shaper stay designed on
the nominal plant
(``simulate3(..., nominal=)``); the reference trajectory is computed once and shared.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .._validate import _short, as_float, as_int
from ..errors import CampaignError, FlexslewError
from .simulate import METRIC_KEYS3

__all__ = ["Dispersions3", "campaign3", "sample3", "CAMPAIGN_FILE"]

CAMPAIGN_FILE = "campaign3.parquet"


@dataclass(frozen=True)
class Dispersions3:
    """Half-widths of the uniform dispersions (relative) and the misalignment std (rad)."""

    inertia: float = 0.0
    frequency: float = 0.0
    participation: float = 0.0
    wheel_torque: float = 0.0
    wheel_momentum: float = 0.0
    misalignment_rad: float = 0.0

    def __post_init__(self):
        for name in ("inertia", "frequency", "participation", "wheel_torque",
                     "wheel_momentum"):
            v = as_float(name, getattr(self, name), error=CampaignError, nonnegative=True,
                         hint="a relative half-width in [0, 0.9]")
            if v > 0.9:
                raise CampaignError(f"{name} = {v}: must be in [0, 0.9] (a relative half-width;"
                                    f" 0.1 is +-10 %)")
            object.__setattr__(self, name, v)
        s = as_float("misalignment_rad", self.misalignment_rad, error=CampaignError,
                     nonnegative=True, hint="std of the spin-axis tilt, rad")
        if s > 0.5:
            raise CampaignError(f"misalignment_rad = {s}: must be in [0, 0.5] rad (a std of "
                                f"the spin-axis tilt; pass radians, not degrees)")
        object.__setattr__(self, "misalignment_rad", s)


def _tilt(axis, rv):
    """``axis`` rotated by the rotation vector ``rv`` (Rodrigues)."""
    th = float(np.linalg.norm(rv))
    if th == 0.0:
        return axis.copy()
    k = rv / th
    return (axis * math.cos(th) + np.cross(k, axis) * math.sin(th)
            + k * (k @ axis) * (1.0 - math.cos(th)))


def sample3(run, dispersions: Dispersions3, seed: int, index: int) -> tuple:
    """``(plant, actuator, draws)`` of sample ``index``: from ``SeedSequence([seed, index])``.

    The draws are taken in a fixed order and always all of them (a zero half-width multiplies
    by one), so a sample's values do not depend on which dispersions are switched on.
    """
    from .plant import FlexibleSpacecraft3
    from .wheels import WheelCluster
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))
    p = run.plant
    d = dispersions
    N = p.n_modes
    s_J = 1.0 + d.inertia * rng.uniform(-1.0, 1.0, 3)
    s_w = 1.0 + d.frequency * rng.uniform(-1.0, 1.0, N)
    s_D = 1.0 + d.participation * rng.uniform(-1.0, 1.0, N)
    act = run.actuator
    nw = act.n_wheels
    s_u = 1.0 + d.wheel_torque * rng.uniform(-1.0, 1.0, nw)
    s_h = 1.0 + d.wheel_momentum * rng.uniform(-1.0, 1.0, nw)
    tilt = d.misalignment_rad * rng.standard_normal((nw, 3))
    J = (s_J[:, None] * p.J) * s_J[None, :]
    plant = FlexibleSpacecraft3(J, p.participation * s_D[:, None], p.frequencies * s_w,
                                p.damping, name=f"{p.name} #{index}")
    draws = {f"J_scale_{a}": s_J[i] for i, a in enumerate("xyz")}
    draws.update({f"frequency_scale_{i + 1}": s_w[i] for i in range(N)})
    draws.update({f"participation_scale_{i + 1}": s_D[i] for i in range(N)})
    if isinstance(act, WheelCluster):
        G = act.axes
        Gt = np.empty_like(G)
        ang = np.empty(nw)
        for i in range(nw):
            g = G[:, i]
            rv = tilt[i] - g * (g @ tilt[i])          # perpendicular to the axis
            Gt[:, i] = _tilt(g, rv)
            ang[i] = float(np.linalg.norm(rv))
        actuator = replace(act, axes=Gt, torque_limit=act.torque_limit * s_u,
                           momentum_limit=act.momentum_limit * s_h,
                           allocation_axes=G if act.allocation_axes is None
                           else act.allocation_axes)
        draws.update({f"torque_limit_scale_{i + 1}": s_u[i] for i in range(nw)})
        draws.update({f"momentum_limit_scale_{i + 1}": s_h[i] for i in range(nw)})
        draws.update({f"misalignment_rad_{i + 1}": ang[i] for i in range(nw)})
    else:
        actuator = act
    return plant, actuator, {k: float(v) for k, v in draws.items()}


def _requirements(requirements) -> dict:
    out = {}
    for k, v in dict(requirements or {}).items():
        if k not in METRIC_KEYS3:
            import difflib
            near = difflib.get_close_matches(str(k), METRIC_KEYS3, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise CampaignError(f"requirements: unknown metric {_short(k)}; {hint}metrics: "
                                f"{', '.join(METRIC_KEYS3)}")
        out[k] = as_float(f"requirements[{k!r}]", v, error=CampaignError,
                          hint="the largest acceptable value of the metric")
    return out


def campaign3(run, *, samples: int, seed: int, dispersions: Dispersions3 | None = None,
              requirements: dict | None = None, workers: int = 2, dt: float | None = None,
              substeps: int | None = None, out=None):
    """Fly ``samples`` dispersed copies of ``run`` (a :class:`Run3`); a pyarrow table.

    Parameters
    ----------
    run : Run3
        The nominal run (``flexslew.three_axis.scenario.load``).
    samples, seed : int
        Number of samples (1 .. 1e6) and the campaign seed (recorded in every row).
    dispersions : Dispersions3
    requirements : {metric: upper bound}
        Each metric must be <= its bound (a NaN metric, e.g. never settled, fails); columns
        ``req_<metric>`` and ``pass``.
    workers : int
        Threads (the compiled loop releases the GIL).
    dt, substeps : optional
        Override the run's controller period and sub-steps (a campaign may fly coarser; see
        docs/three_axis.md for the accuracy of each choice).
    out : path, optional
        Write the table to ``out/campaign3.parquet`` and ``out/campaign3.json`` (summary)
        through :class:`flexslew._outdir.OutputDir`.

    Returns
    -------
    pyarrow.Table
        Metadata ``flexslew.seed``, ``flexslew.samples``, ``flexslew.wall_s``,
        ``flexslew.dispersions``, ``flexslew.requirements``.
    """
    import json
    from concurrent.futures import ThreadPoolExecutor

    import pyarrow as pa

    from ..engine import steps_for
    from .scenario import Run3
    from .simulate import simulate3

    if not isinstance(run, Run3):
        raise CampaignError(f"run = {_short(run)}: must be a Run3 "
                            f"(flexslew.three_axis.scenario.load)")
    n = as_int("samples", samples, error=CampaignError, lo=1, hi=1_000_000)
    seed = as_int("seed", seed, error=CampaignError, lo=0, hi=2**63 - 1)
    workers = as_int("workers", workers, error=CampaignError, lo=1, hi=256)
    disp = Dispersions3() if dispersions is None else dispersions
    if not isinstance(disp, Dispersions3):
        raise CampaignError(f"dispersions = {_short(disp)}: must be a Dispersions3")
    req = _requirements(requirements)
    if dt is not None or substeps is not None:
        try:
            run = run.replace(dt=run.dt if dt is None else float(dt),
                              substeps=run.substeps if substeps is None else substeps)
            steps_for(run.duration, run.dt)
        except (FlexslewError, TypeError, ValueError) as exc:
            raise CampaignError(f"dt = {dt!r}: {exc}") from None
    steps = steps_for(run.duration, run.dt)
    code = 0 if run.controller is None else run.controller.code
    traj = run.slew.trajectories(run.plant, code, steps, run.dt, wheels=run.actuator)
    per_sample = run.disturbance.kind == "gaussian"
    shared = None if per_sample else run.disturbance.series(steps, run.dt, run.seed)
    t0 = time.perf_counter()

    def one(i):
        try:
            plant, act, draws = sample3(run, disp, seed, i)
        except FlexslewError as exc:
            return {}, None, f"sample: {exc}"
        dist = (run.disturbance.series(steps, run.dt, np.random.SeedSequence([seed, i, 1]))
                if per_sample else shared)
        try:
            r = simulate3(plant, run.controller, run.slew, actuator=act, duration=run.duration,
                          dt=run.dt, substeps=run.substeps, disturbance=dist,
                          nominal=run.plant, trajectories=traj)
            return draws, r.metrics(tolerance=run.tolerance,
                                    residual_after=run.residual_after), None
        except FlexslewError as exc:
            return draws, None, str(exc)

    with ThreadPoolExecutor(max_workers=workers) as ex:
        res = list(ex.map(one, range(n)))
    wall = time.perf_counter() - t0
    draw_keys = list(next((d for d, _, _ in res if d), {}))
    cols = {"sample": np.arange(n, dtype=np.int64), "seed": np.full(n, seed, dtype=np.int64)}
    for k in draw_keys:
        cols[k] = np.array([d.get(k, math.nan) for d, _, _ in res])
    for k in METRIC_KEYS3:
        cols[k] = np.array([m[k] if m is not None else math.nan for _, m, _ in res])
    ok = np.ones(n, dtype=bool)
    for k, bound in req.items():
        with np.errstate(invalid="ignore"):
            v = cols[k] <= bound
        cols[f"req_{k}"] = v
        ok &= v
    cols["pass"] = ok & np.array([e is None for _, _, e in res])
    cols["error"] = [e for _, _, e in res]
    meta = {"flexslew.seed": str(seed), "flexslew.samples": str(n),
            "flexslew.wall_s": repr(wall), "flexslew.workers": str(workers),
            "flexslew.scenario": run.name, "flexslew.dt": repr(run.dt),
            "flexslew.substeps": str(run.substeps),
            "flexslew.dispersions": json.dumps(disp.__dict__),
            "flexslew.requirements": json.dumps(req)}
    table = pa.table({k: pa.array(v) for k, v in cols.items()}).replace_schema_metadata(meta)
    if out is not None:
        from .._outdir import OutputDir
        d = OutputDir(out)
        d.write_parquet(CAMPAIGN_FILE, table)
        summary = {"scenario": run.name, "samples": n, "seed": seed, "wall_s": wall,
                   "workers": workers, "dt": run.dt, "substeps": run.substeps,
                   "dispersions": disp.__dict__, "requirements": req,
                   "pass_fraction": float(np.mean(cols["pass"])),
                   "failed_runs": int(sum(e is not None for _, _, e in res))}
        d.write_text("campaign3.json", json.dumps(summary, indent=2) + "\n")
    return table
