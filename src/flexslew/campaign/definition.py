"""What a campaign is: cases (named runs), dispersions, requirements, seed, size, chunking."""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .._validate import _short, as_int
from ..errors import CampaignError
from ..scenario import RunSpec
from .dispersion import (Dispersion, check_draws, default_dispersions, draw_values,
                         parse_dispersions, sample_seeds)
from .requirements import Requirement, parse_requirements

__all__ = ["Campaign", "CaseRun", "CAMPAIGN_KEYS", "DEFAULT_SAMPLES", "DEFAULT_CHUNK_SIZE",
           "describe_run", "check_metric_params", "with_metric_params", "metric_params_of"]

#: Keys of a scenario's ``[campaign]`` table.
CAMPAIGN_KEYS = ("seed", "samples", "chunk_size", "requirements", "dispersions")
DEFAULT_SAMPLES = 1000
DEFAULT_CHUNK_SIZE = 32


#: Limits of the campaign's integers (checked where they enter: table, command line, manifest).
MAX_SAMPLES = 10 ** 10
MAX_CHUNK_SIZE = 100_000
MAX_SEED = 2 ** 63 - 1
_HINTS = {"seed": "the campaign seed is an integer in [0, 2^63)",
          "samples": f"give a sample count in 1..{MAX_SAMPLES:,} (each row of the results "
                     f"takes about 200 bytes of memory per case: 10^10 samples would need "
                     f"2 TB)",
          "chunk_size": f"give samples per chunk in 1..{MAX_CHUNK_SIZE:,} (a chunk is one "
                        f"batch call held in a worker's memory)"}
_LIMITS = {"seed": (0, MAX_SEED), "samples": (1, MAX_SAMPLES), "chunk_size": (1, MAX_CHUNK_SIZE)}


def _int(name, v, lo=None):
    lo, hi = _LIMITS[name]
    if isinstance(v, (float, np.floating)) and not isinstance(v, bool):
        raise CampaignError(f"campaign {name} = {_short(v)}: must be an integer, not a float; "
                            f"{_HINTS[name]}")
    return as_int(f"campaign {name}", v, error=CampaignError, lo=lo, hi=hi, hint=_HINTS[name])


def check_count(option: str, text, lo: int, hi: int, hint: str = "") -> int:
    """A command-line integer (given as text) in ``[lo, hi]``, or a CampaignError naming it."""
    if isinstance(text, int) and not isinstance(text, bool):
        return as_int(option, text, error=CampaignError, lo=lo, hi=hi, hint=hint)
    t = str(text).strip().replace("_", "")
    if not t.isdigit():
        raise CampaignError(f"{option} = {_short(str(text))}: must be a whole number written "
                            f"with digits (no sign, point or exponent), in {lo}..{hi:,}"
                            + (f"; {hint}" if hint else ""))
    if len(t.lstrip("0")) > len(str(hi)):
        raise CampaignError(f"{option}: a number of {len(t.lstrip('0'))} digits: must be <= "
                            f"{hi:,}" + (f"; {hint}" if hint else ""))
    return as_int(option, int(t), error=CampaignError, lo=lo, hi=hi, hint=hint)


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of the flexslew package's Python sources: results are bit-for-bit reproducible
    for one code state, so the manifest (and every worker's chunk) records it."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        if "__pycache__" in p.parts:
            continue
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def check_metric_params(params, *, where: str = "metric_params") -> tuple:
    """A case's metric parameters (its scenario's ``[metrics]`` values: ``tolerance_deg``,
    ``window_start_s``, ...) as sorted ``(name, float)`` pairs, each checked against the
    registered metric that declares it (``flexslew.metrics.parse_metrics_table``: known name,
    a number in the parameter's range). ``residual_after_s`` is refused here: it is the run's
    ``residual_after``. A value equal to its declared default (``window_end_s = inf``) is
    dropped: it measures the same thing, and the manifest stays plain JSON."""
    from ..metrics import _param_decl, parse_metrics_table

    if isinstance(params, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in params):
        names = [p[0] for p in params]
        if len(set(names)) != len(names):
            raise CampaignError(f"{where}: a parameter is given twice in {names}")
        params = dict(params)
    if params is None:
        params = {}
    if not isinstance(params, dict):
        from collections.abc import Mapping
        if not isinstance(params, Mapping):
            raise CampaignError(f"{where} = {_short(params)}: must be a table of metric "
                                f"parameters, e.g. {{tolerance_deg = 0.01}}")
        params = dict(params)
    if "residual_after_s" in params:
        raise CampaignError(f"{where}.residual_after_s: the residual window is the run's "
                            f"residual_after (set it there; a scenario's [metrics] "
                            f"residual_after_s becomes it)")
    spec = parse_metrics_table(params, where=where, error=CampaignError)
    out = {}
    for name, value in spec.params.items():
        decl = _param_decl(name)
        if decl is not None and decl.default is not None and value == decl.default:
            continue
        out[name] = float(value)
    return tuple(sorted(out.items()))


def metric_params_of(run) -> dict:
    """The metric parameters a case's run carries (``CaseRun.metric_params``; none for a plain
    RunSpec), as a dict."""
    return dict(getattr(run, "metric_params", ()) or ())


def _check_cases(cases, names: bool = True) -> tuple:
    """``cases`` as a tuple of ``(name, RunSpec)`` pairs, or a CampaignError naming the entry
    at fault (``names``: the name must already be text; ``from_table`` converts it)."""
    if isinstance(cases, (str, bytes)) or not hasattr(cases, "__iter__"):
        raise CampaignError(f"campaign cases = {_short(cases)}: must be a sequence of "
                            f"(name, RunSpec) pairs")
    cases = tuple(cases)
    for i, c in enumerate(cases):
        if not (isinstance(c, (tuple, list)) and len(c) == 2 and isinstance(c[1], RunSpec)
                and (isinstance(c[0], str) or not names)):
            raise CampaignError(f"campaign cases[{i}] = {_short(c)}: must be a (name, RunSpec) "
                                f"pair, e.g. ('mine', run); load_cases gives them")
    return tuple(tuple(c) for c in cases)


@dataclass(frozen=True)
class CaseRun(RunSpec):
    """A campaign case's run: a :class:`flexslew.scenario.RunSpec` plus the metric parameters
    of its scenario's ``[metrics]`` table (``tolerance_deg`` of ``hold_entry_time_s``,
    ``window_start_s`` of the hold-window metrics, ...), which the runner passes to
    ``simulate_batch(metric_params=...)``, the manifest stores (part of the campaign id) and
    replay uses. ``metric_params``: sorted ``(name, value)`` pairs (a dict is accepted), checked
    by :func:`check_metric_params`."""

    metric_params: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "metric_params", check_metric_params(
            self.metric_params, where=f"case {self.name!r} metric_params" if self.name
            else "metric_params"))


def with_metric_params(run, params):
    """``run`` (a RunSpec) carrying the metric parameters ``params`` (a mapping): a
    :class:`CaseRun`, or the plain RunSpec back when there are none."""
    pairs = check_metric_params(params)
    base = {f.name: getattr(run, f.name) for f in fields(RunSpec)}
    if not pairs:
        return RunSpec(**base) if type(run) is not RunSpec else run
    return CaseRun(**base, metric_params=pairs)


def describe_run(run) -> dict:
    """A plain-data, exact description of a RunSpec (for the manifest: what was run)."""
    d = {}
    for f in ("plant", "controller", "reference", "shaper", "actuator", "disturbance",
              "uncertainty", "sensors", "duration", "dt", "seed", "name", "command",
              "command_mode", "residual_after", "metric_params"):
        v = getattr(run, f, None)
        if f == "metric_params":
            if v:
                d[f] = dict(v)
            continue
        if hasattr(v, "to_dict"):
            v = v.to_dict()
        elif not isinstance(v, (int, float, str, type(None))):
            v = repr(v)
        d[f] = v
    return d


@dataclass(frozen=True)
class Campaign:
    """A Monte Carlo campaign over one or more cases on the same dispersed samples.

    Parameters
    ----------
    cases : tuple of (name, RunSpec)
        The runs to disperse; with several (``--compare``), every case gets the same draws.
    dispersion : Dispersion
        See ``flexslew.campaign.dispersion``; default the paper's bound (Eq. 47).
    requirements : tuple of Requirement
    seed : int
        Campaign seed: sample ``i`` draws from ``SeedSequence([seed, i, ...])``.
    samples, chunk_size : int
    """

    cases: tuple
    dispersion: Dispersion
    requirements: tuple
    seed: int = 0
    samples: int = DEFAULT_SAMPLES
    chunk_size: int = DEFAULT_CHUNK_SIZE

    def __post_init__(self):
        object.__setattr__(self, "cases", _check_cases(self.cases))
        if not self.cases:
            raise CampaignError("campaign: no case; give a scenario")
        names = [n for n, _ in self.cases]
        if len(set(names)) != len(names):
            raise CampaignError(f"campaign cases {names}: a case appears twice")
        n0 = self.cases[0][1].plant.n_modes
        for n, r in self.cases:
            if r.plant.n_modes != n0:
                raise CampaignError(f"case {n!r} has {r.plant.n_modes} modes, {names[0]!r} has "
                                    f"{n0}: compared cases must share the plant")
        object.__setattr__(self, "seed", _int("seed", self.seed))
        object.__setattr__(self, "samples", _int("samples", self.samples))
        object.__setattr__(self, "chunk_size", _int("chunk_size", self.chunk_size))
        reqs = tuple(self.requirements)
        if not all(isinstance(r, Requirement) for r in reqs):
            raise CampaignError("campaign requirements: must be Requirement objects (use "
                                "parse_requirements on their text)")
        from .requirements import check_campaign_metrics
        from .runner import frequency_modes
        names = self.dispersion.names
        check_campaign_metrics(reqs, {"case", "sample", "seed", "passed", "error", *names,
                                      *(f"frequency_error.{m}"
                                        for m in frequency_modes(names, n0))},
                               params=[(n, metric_params_of(r)) for n, r in self.cases])
        object.__setattr__(self, "requirements", reqs)

    @property
    def metric_keys(self) -> tuple:
        """The metric columns of the rows: today's ten (``METRIC_KEYS``), then the registered
        metrics the requirements name beyond them (``requirements.extra_metrics``)."""
        from ..metrics import METRIC_KEYS
        from .requirements import extra_metrics
        return tuple(METRIC_KEYS) + extra_metrics(self.requirements)

    @classmethod
    def from_table(cls, cases, table: dict | None = None, *, samples=None, seed=None,
                   chunk_size=None) -> "Campaign":
        """Build from a scenario's raw ``[campaign]`` table (None: the shipped defaults).

        Explicit ``samples``/``seed``/``chunk_size`` (the command line) override the table.
        """
        cases = tuple((str(n), r) for n, r in _check_cases(cases, names=False))
        table = {} if table is None else table
        if not isinstance(table, dict):
            raise CampaignError(f"[campaign] = {table!r}: must be a table")
        unknown = sorted(set(table) - set(CAMPAIGN_KEYS))
        if unknown:
            raise CampaignError(f"[campaign]: unknown key(s) {unknown}; known: "
                                f"{', '.join(CAMPAIGN_KEYS)} (dispersions go in "
                                f"[campaign.dispersions])")
        n_modes = cases[0][1].plant.n_modes if cases else 0
        if "dispersions" in table:
            disp = parse_dispersions(table["dispersions"], n_modes)
        else:
            disp = default_dispersions(n_modes)
        reqs = parse_requirements(table.get("requirements"))
        for key in ("seed", "samples", "chunk_size"):
            if key in table:      # the file's value is checked even when an option overrides it
                try:
                    _int(key, table[key])
                except CampaignError as exc:
                    raise CampaignError(f"[campaign] {str(exc).removeprefix('campaign ')}"
                                        ) from None
        pick = (lambda key, given, default: given if given is not None
                else table.get(key, default))
        return cls(cases=cases, dispersion=disp, requirements=reqs,
                   seed=pick("seed", seed, 0), samples=pick("samples", samples, DEFAULT_SAMPLES),
                   chunk_size=pick("chunk_size", chunk_size, DEFAULT_CHUNK_SIZE))

    # --- derived --------------------------------------------------------------------------
    @property
    def case_names(self) -> tuple:
        return tuple(n for n, _ in self.cases)

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.samples / self.chunk_size)

    def chunk_range(self, k: int) -> range:
        return range(k * self.chunk_size, min((k + 1) * self.chunk_size, self.samples))

    def draws(self, indices):
        """``(values (n, n_params), seeds (n,))`` of the given samples (pure function of them)."""
        values = draw_values(self.dispersion, self.seed, indices)
        seeds = sample_seeds(self.dispersion, self.seed, indices, self.cases[0][1].seed)
        return values, seeds

    def requirement_warnings(self) -> list:
        """What makes a requirement fail in every sample of a case whatever the runs do: the
        residual window (``residual_energy``) starting after the case's run ends, so that the
        metric is NaN (and a NaN fails). Said before the campaign runs (``run_campaign``'s
        ``log``)."""
        from ..metrics import RESIDUAL_AFTER

        out = []
        for r in self.requirements:
            if r.metric != "residual_energy":
                continue
            for name, run in self.cases:
                ra = RESIDUAL_AFTER if run.residual_after is None else run.residual_after
                if ra > run.duration:
                    out.append(f"warning: requirement '{r}' cannot pass in case {name!r}: its "
                               f"residual window starts at {ra:g} s, after the run's "
                               f"{run.duration:g} s, so residual_energy is NaN in every sample "
                               f"(a NaN fails); lengthen the run, or start the window inside "
                               f"it ([metrics] residual_after_s in the scenario)")
        return out

    def validate(self, *, block: int = 4096, progress=None, keep: bool = True):
        """Draw every sample and refuse invalid draws for any case.

        Works in blocks of ``block`` samples (memory stays bounded) and calls ``progress(n)``
        after each block. Returns the draws ``(values, seeds)`` when ``keep``, else None.
        """
        runs = self._checked_runs()
        vals, sds = [], []
        for start in range(0, self.samples, block):
            idx = np.arange(start, min(start + block, self.samples))
            values, seeds = self.checked_draws(idx, runs)
            if keep:
                vals.append(values)
                sds.append(seeds)
            if progress is not None:
                progress(idx.size)
        if keep:
            return np.concatenate(vals), np.concatenate(sds)
        return None

    def checked_draws(self, indices, runs=None):
        """``draws(indices)``, refused (CampaignError) as ``validate`` refuses them if any
        sample is invalid for any case: what ``run_campaign`` may start before ``validate``
        has seen every sample."""
        values, seeds = self.draws(indices)
        for name, run in (self._checked_runs() if runs is None else runs):
            check_draws(self.dispersion, values, indices, run, name=name)
        return values, seeds

    def _checked_runs(self) -> list:
        """The cases whose draws are checked: one per distinct plant, dt and dispersed
        objects (the checks depend on those only)."""
        runs = []
        seen = set()
        for name, run in self.cases:
            # the checks depend on the plant, dt and the dispersed objects only
            key = (run.plant, run.dt, run.uncertainty, run.actuator, run.disturbance,
                   run.sensors)
            try:
                if key in seen:
                    continue
                seen.add(key)
            except TypeError:            # an unhashable field: check every case
                pass
            runs.append((name, run))
        return runs

    def manifest(self) -> dict:
        """What defines the campaign's results (``DIR/campaign.json``; ``--resume`` compares):
        plain JSON data that rebuilds this campaign (see ``flexslew.campaign.manifest``)."""
        from .manifest import manifest_of
        return manifest_of(self)

    @property
    def identity(self) -> str:
        """The campaign id: SHA-256 of the manifest (seed, cases, dispersions, requirements,
        samples, chunk size, code fingerprint). Every chunk file carries it."""
        return self.manifest()["campaign_id"]

    def result_columns(self) -> int:
        from .runner import frequency_modes
        names = self.dispersion.names
        return (5 + len(names) + len(frequency_modes(names, self.cases[0][1].plant.n_modes))
                + len(self.metric_keys))

    def memory_estimate(self) -> int:
        """Bytes of the final results table in memory (rows x columns x 8, plus the case and
        error strings): ``results.parquet`` and the report hold it whole."""
        rows = self.samples * len(self.cases)
        return rows * (self.result_columns() * 8 + 16)
