"""Reproduce the paper's simulation study (SPEC Sec. 6) and write it up as a self-contained report.

:func:`run_cases` simulates the seven shipped cases (and the rigid-reference variant of SPEC
Sec. 3); :func:`reproduce` writes one figure per case in the paper's layout, the overlay figures,
``metrics.json`` (``{case: metrics}``), each case's resolved scenario, and ``report.html``
(figures embedded as data URIs, no network), whose claims table is
:func:`flexslew.claims.evaluate` of the metrics.
"""

from __future__ import annotations

import base64
import html
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .claims import DIAGNOSED, NAMES, NO_DB, RIGID_VARIANT, evaluate
from .metrics import METRIC_KEYS, RESIDUAL_AFTER
from .scenario import PAPER_CASES, Scenario, load_scenario

__all__ = ["CaseRun", "Reproduction", "run_cases", "reproduce", "render_report", "report",
           "run_scenarios", "METRIC_LABELS",
           "variant_scenarios", "diagnostic_scenarios", "figure_count", "metrics_json",
           "DEFAULT_OUT"]

#: Default output directory of ``flexslew reproduce``.
DEFAULT_OUT = "reproduction"


@dataclass
class CaseRun:
    """One simulated case: its scenario, result and metrics (and, once drawn, its figure)."""

    name: str
    scenario: Scenario
    result: object
    metrics: dict
    seconds: float
    figure_uri: str = ""
    variant_of: str = ""
    diagnostic: bool = False      # run for the claims' reasons only: no figure


@dataclass
class Reproduction:
    """What :func:`reproduce` produced."""

    out: Path
    runs: dict
    verdicts: list
    files: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def metrics(self) -> dict:
        return {k: r.metrics for k, r in self.runs.items()}


def variant_scenarios() -> dict:
    """The extra variants, not shipped cases: ``{name: (base case, changes)}``."""
    return {RIGID_VARIANT: ("vsofc-sc-is", {"reference": {"rigid": True},
                                            "description": "vsofc-sc-is with the rigid-body "
                                            "reference (SPEC Sec. 3 variant)"})}


def diagnostic_scenarios() -> dict:
    """Diagnostic variants (no figure): each input-shaping pair without the input-gain
    uncertainty, so that a failed "IS cuts the residual" claim can say what limits the cut."""
    return {c + NO_DB: (c, {"uncertainty": {"input_gain_amplitude": 0.0},
                            "description": f"{c} without the input-gain uncertainty D_B(t) "
                                           f"(diagnostic)"}) for c in DIAGNOSED}


def run_cases(names=PAPER_CASES, *, variants: bool = True, changes: dict | None = None,
              progress: Callable[[str], None] | None = None) -> dict:
    """Simulate the shipped cases ``names`` (and the variants) in this process.

    ``changes`` (a nested dict, e.g. ``{"duration_s": 10.0}``) is merged into every scenario,
    for quick runs. ``progress(name)`` is called after each case. Returns ``{name: CaseRun}``.
    """
    todo = []
    for n in names:
        sc = load_scenario(n)
        todo.append((n, sc.updated(changes) if changes else sc, ""))
    if variants:
        extra = [(n, b, ch, False) for n, (b, ch) in variant_scenarios().items()]
        extra += [(n, b, ch, True) for n, (b, ch) in diagnostic_scenarios().items()]
        for vname, base, ch, diag in extra:
            if base in names:
                sc = load_scenario(base).updated(ch)
                todo.append((vname, sc.updated(changes) if changes else sc, base, diag))
    todo = [t if len(t) == 4 else t + (False,) for t in todo]
    runs = {}
    for name, sc, base, diag in todo:
        t0 = time.perf_counter()
        result = sc.simulate()
        m = result.metrics()
        runs[name] = CaseRun(name, sc, result, m, time.perf_counter() - t0, variant_of=base,
                             diagnostic=diag)
        if progress:
            progress(name)
    return runs


def _figure_jobs(runs: dict) -> list:
    """(file stem, title, draw()) of every figure of the report, in report order."""
    from .plotting import plot_overlay, plot_result

    jobs = []
    for name, run in runs.items():
        if run.diagnostic:
            continue
        title = f"{name}: {run.scenario.description}"
        jobs.append((name, title, lambda run=run, title=title: plot_result(run.result,
                                                                             title=title)))
    cases = {n: runs[n].result for n in runs if n in PAPER_CASES}
    if cases:
        jobs.append(("overlay-energy", "Vibration energy of every case (log scale)",
                     lambda: plot_overlay(cases, "energy",
                                          title="Vibration energy E(t), all cases (log scale)")))
        jobs.append(("overlay-pointing", "Pointing error of every case (log scale)",
                     lambda: plot_overlay(cases, "error", title="Pointing error |θ - target| "
                                          "[deg], all cases (log scale)")))
        smooth = [n for n in cases if _is_smooth(runs[n].scenario)]
        switching = [n for n in cases if n not in smooth]
        panels = [(p, ls) for p, ls in (("smooth laws (PID, tanh)", smooth),
                                        ("sgn switching laws", switching)) if ls]
        jobs.append(("overlay-torque", "Applied torque of every case",
                     lambda: plot_overlay(cases, "torque", panels=panels,
                                          title="Applied torque, all cases")))
    if RIGID_VARIANT in runs and "vsofc-sc-is" in runs:
        pair = {"vsofc-sc-is (flexible reference)": runs["vsofc-sc-is"].result,
                f"{RIGID_VARIANT} (rigid reference)": runs[RIGID_VARIANT].result}
        jobs.append(("overlay-reference", "Flexible against rigid reference (SPEC Sec. 3)",
                     lambda: plot_overlay(pair, "energy", title="Energy: flexible vs rigid "
                                          "reference, VSOFC+SC+IS (SPEC Sec. 3)")))
    return jobs


_JOBS: list = []   # the figure jobs, inherited by forked drawing processes


def _draw_job(args):
    i, dpi = args
    from ._html import figure_to_data_uri
    fig = _JOBS[i][2]()
    uri = figure_to_data_uri(fig, dpi=dpi)
    fig.clear()
    return uri


def _write_runs(od, sub, runs, jobs, dpi, workers, progress):
    """Write each run's resolved scenario (``sub``), its figures (the same PNG bytes as the page
    embeds) and ``metrics.json`` (``od``); return ``(files, figures)``, the figures that belong
    to no single run (overlays) as ``(stem, title, uri)``."""
    from .plotting import DEFAULT_DPI
    files = [sub.write_text(f"{n}.toml", r.scenario.resolved_toml()) for n, r in runs.items()]
    figures = []
    for (stem, title, _), uri in zip(jobs, _render(jobs, dpi or DEFAULT_DPI, workers,
                                                    progress)):
        files.append(od.write_bytes(f"{stem}.png", base64.b64decode(uri.split(",", 1)[1])))
        if stem in runs:
            runs[stem].figure_uri = uri
        else:
            figures.append((stem, title, uri))
    files.append(od.write_text("metrics.json",
                               metrics_json({k: r.metrics for k, r in runs.items()})))
    return files, figures


def _render(jobs, dpi, workers, progress):
    """Draw every figure (as a PNG data URI), in order; in forked processes when possible."""
    import multiprocessing as mp
    import os

    global _JOBS
    n = len(jobs)
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    import sys
    # fork only on Linux (macOS frameworks are not fork-safe); elsewhere draw in this process
    can_fork = sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()
    from . import plotting  # noqa: F401  (import Matplotlib once, before forking)
    from matplotlib.backends import backend_agg  # noqa: F401
    _JOBS = jobs
    try:
        pool = None
        if workers > 1 and n > 1 and can_fork:
            try:
                pool = mp.get_context("fork").Pool(min(workers, n))
            except OSError:          # no processes allowed here: draw in this process
                pool = None
        if pool is not None:
            with pool:
                uris = []
                for i, uri in enumerate(pool.imap(_draw_job, [(i, dpi) for i in range(n)])):
                    uris.append(uri)
                    if progress:
                        progress("figure", jobs[i][0])
                return uris
        uris = []
        for i in range(n):
            uris.append(_draw_job((i, dpi)))
            if progress:
                progress("figure", jobs[i][0])
        return uris
    finally:
        _JOBS = []


def _is_smooth(sc: Scenario) -> bool:
    c = sc.controller
    return c.type == "pid" or getattr(c, "switching", "") == "tanh"


def figure_count(runs_or_names) -> int:
    """How many figures :func:`reproduce` draws for these cases (for a progress display)."""
    names = list(runs_or_names)
    n = len([x for x in names if not x.endswith(NO_DB)])
    extra = 3 if any(x in PAPER_CASES for x in names) else 0
    extra += 1 if (RIGID_VARIANT in names and "vsofc-sc-is" in names) else 0
    return n + extra


def reproduce(out=DEFAULT_OUT, *, names=PAPER_CASES, changes: dict | None = None,
              dpi: int | None = None, workers: int | None = None,
              progress: Callable[[str, str], None] | None = None) -> Reproduction:
    """Run the paper's cases and write the figures, ``metrics.json``, the resolved scenarios and
    ``report.html`` into ``out``.

    ``progress(stage, item)`` is called after each simulated case (stage ``"run"``) and each
    figure (``"figure"``). ``changes`` is merged into every scenario (for quick runs).
    ``workers``: processes drawing the figures (default: up to 2, one per core; drawing is
    most of the wall time). The simulations run in this process.
    """
    from ._outdir import OutputDir

    t0 = time.perf_counter()
    # every file goes through OutputDir (no symlink inside ``out`` is followed, writes are
    # atomic, OS errors are OutputError); checked before the runs, not after them
    od = OutputDir(out, what="--out")
    sub = od.subdir("scenarios")
    out = od.path
    runs = run_cases(names, changes=changes,
                     progress=(lambda n: progress("run", n)) if progress else None)
    files, figures = _write_runs(od, sub, runs, _figure_jobs(runs), dpi, workers, progress)
    metrics = {k: r.metrics for k, r in runs.items()}
    verdicts = evaluate(metrics)
    rep = Reproduction(out=out, runs=runs, verdicts=verdicts, files=files)
    rep.seconds = time.perf_counter() - t0
    files.append(od.write_text("report.html", render_report(runs, verdicts, figures,
                                                            seconds=rep.seconds)))
    return rep


def _plain(x):
    """A metric value for JSON: NaN/inf (e.g. "never settles") become null."""
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def metrics_json(metrics: dict) -> str:
    """``{case: metrics}`` (or one metrics dict) as JSON, NaN written as null."""
    if metrics and all(isinstance(v, dict) for v in metrics.values()):
        data = {c: {k: _plain(v) for k, v in m.items()} for c, m in metrics.items()}
    else:
        data = {k: _plain(v) for k, v in metrics.items()}
    return json.dumps(data, indent=2) + "\n"


# --------------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------------
#: Column headings of the metrics, each with its unit (E = q'^T q' + q^T K_qq q, q in sqrt(kg) m).
METRIC_LABELS = {
    "settling_time_s": "settling time [s]", "overshoot_pct": "overshoot [%]",
    "final_error_deg": "final error [deg]", "peak_torque_Nm": "peak torque [N m]",
    "saturation_fraction": "saturated [fraction of samples]",
    "chattering_index": "chattering [N m/s]", "control_effort_Nms": "control effort [N m s]",
    "peak_energy": "peak energy E [J]", "residual_energy": "residual energy E [J]",
    "pointing_rms_deg": "pointing RMS after settling [deg]"}
assert set(METRIC_LABELS) == set(METRIC_KEYS)

_FMT = {"settling_time_s": "{:.2f}", "overshoot_pct": "{:.2f}", "final_error_deg": "{:.3f}",
        "peak_torque_Nm": "{:.3f}", "saturation_fraction": "{:.3f}",
        "chattering_index": "{:.3g}", "control_effort_Nms": "{:.3g}", "peak_energy": "{:.3e}",
        "residual_energy": "{:.3e}", "pointing_rms_deg": "{:.3f}"}


def _fmt(key, v) -> str:
    if v is None or v != v:
        return "never" if key == "settling_time_s" else "n/a"
    return _FMT.get(key, "{:.4g}").format(v)


def _verdict_cell(holds):
    from ._html import Raw
    if holds is True:
        return Raw('<span class="holds">holds</span>')
    if holds is False:
        return Raw('<span class="fails">does not hold</span>')
    return Raw('<span class="na">not checked</span>')


_HOW_TO_READ = """
<p><b>How to read this.</b> Each of the paper's cases (Hu 2008, Sec. 4; SPEC Sec. 6) was simulated
from its scenario file with the same plant, gains, disturbance (0.1&nbsp;N(0,1)&nbsp;N&nbsp;m, seeded)
and input-gain uncertainty D<sub>B</sub>(t)&nbsp;=&nbsp;0.5&nbsp;sin&nbsp;4t; the cases differ only in
controller structure, switching law and shaper. The <i>claims</i> table turns every statement of
the paper into a check computed from the metrics below (the thresholds are the constants of
<code>flexslew.claims</code>): "holds" or "does not hold" is decided by code, never by hand, and a
claim that does not hold in our model is a finding, reported with its numbers. Absolute energies
are not comparable with the paper's figures (SPEC Sec. 1: its E is scaled in a way the text does
not give), so energies are compared by <i>ratios</i>. <i>Peak energy</i> is the maximum of
E&nbsp;=&nbsp;q'<sup>T</sup>q'&nbsp;+&nbsp;q<sup>T</sup>K<sub>qq</sub>q (all five modes) over the run,
<i>residual energy</i> its maximum after t&nbsp;=&nbsp;{after:g}&nbsp;s: input shaping acts mainly on
the second. Each case's figure has the paper's layout: (a) hub angle with the reference, rate,
commanded and applied torque; (b) the first two modal displacements and E(t). The resolved
scenario under each figure repeats the run exactly: <code>flexslew simulate FILE</code>.</p>
"""


_EXTRA_STYLE = ("<style>table.claims td,table.claims th{text-align:left;vertical-align:top}"
                ".wide{overflow-x:auto;max-width:100%} .na{color:#777} figure{margin:1em 0}"
                "figcaption{font-size:0.9em;color:#555}"
                "table.metrics{font-size:0.8em;width:100%}"
                "table.metrics th{white-space:normal;vertical-align:bottom;max-width:7em}"
                "table.metrics td{white-space:nowrap} img{max-width:100%}</style>")


_HOW_TO_READ_ANY = """
<p><b>How to read this.</b> Each scenario was simulated from its file; the resolved scenario under
each figure repeats the run exactly (<code>flexslew simulate FILE</code>). <i>Peak energy</i> is
the maximum of E&nbsp;=&nbsp;q'<sup>T</sup>q'&nbsp;+&nbsp;q<sup>T</sup>K<sub>qq</sub>q (all modes,
J) over the run, <i>residual energy</i> its maximum after t&nbsp;=&nbsp;{after:g}&nbsp;s. Each
figure: (a) hub angle with the reference, rate, commanded and applied torque (a chattering torque
is drawn as its band, min..max per bin, with its mean); (b) the first two modal displacements and
E(t).</p>
"""


def render_report(runs: dict, verdicts: list | None, figures: list, *, seconds: float = 0.0,
                  title: str = "flexslew: reproduction of Hu (2008), Sec. 4") -> str:
    """The report's HTML (self-contained): claims (when ``verdicts`` is given: the paper's
    reproduction), metrics with their units, energies, figures, resolved scenarios."""
    from . import __version__
    from ._html import page, table

    if verdicts is None:
        body = [_EXTRA_STYLE, _HOW_TO_READ_ANY.format(after=RESIDUAL_AFTER)]
    else:
        body = [_EXTRA_STYLE, _HOW_TO_READ.format(after=RESIDUAL_AFTER)]
        n_hold = sum(1 for _, v in verdicts if v.holds is True)
        n_fail = sum(1 for _, v in verdicts if v.holds is False)
        n_na = sum(1 for _, v in verdicts if v.holds is None)
        body.append(f"<h2 id=\"claims\">The paper's claims</h2><p>{n_hold} hold, {n_fail} do "
                    f"not hold, {n_na} cannot be checked from the metrics.</p>")
        rows = [(c.source, c.paper, v.got, _verdict_cell(v.holds), v.reason)
                for c, v in verdicts]
        body.append(table(["where", "what the paper reports", "what we get", "holds?",
                           "reason"], rows, cls="claims"))

    body.append("<h2 id=\"metrics\">Metrics</h2>")
    cols = ["case"] + [METRIC_LABELS[k] for k in METRIC_KEYS]
    mrows = []
    for name, run in runs.items():
        mrows.append([NAMES.get(name, name) + f" ({name})"]
                     + [_fmt(k, run.metrics.get(k)) for k in METRIC_KEYS])
    body.append('<div class="wide">' + table(cols, mrows, cls="metrics") + "</div>")
    body.append(f"<p>Settling: last entry into the 2&nbsp;% band of the slew (\"never\": it does "
                f"not stay in it). Chattering index: total variation of the applied torque per "
                f"second. Residual energy: after {RESIDUAL_AFTER:g}&nbsp;s.</p>")

    body.append("<h2 id=\"energy\">Peak and residual energy</h2>")
    erows = []
    for name in runs:
        m = runs[name].metrics
        pk, rs = m.get("peak_energy"), m.get("residual_energy")
        frac = (rs / pk) if (pk and pk == pk and rs == rs) else float("nan")
        erows.append([NAMES.get(name, name), _fmt("peak_energy", pk),
                      _fmt("residual_energy", rs), "n/a" if frac != frac else f"{frac:.3g}"])
    body.append(table(["case", "peak energy E, whole run [J]",
                       f"residual energy E, t >= {RESIDUAL_AFTER:g} s [J]",
                       "residual / peak [-]"],
                      erows, cls="energy"))

    body.append("<h2 id=\"overlays\">The cases compared</h2>")
    for stem, title, uri in figures:
        body.append(f"<figure><img src=\"{uri}\" alt=\"{html.escape(title)}\">"
                    f"<figcaption>{html.escape(title)}</figcaption></figure>")

    body.append("<h2 id=\"cases\">Each case</h2>")
    for name, run in runs.items():
        sc = run.scenario
        note = (f" A variant of <code>{html.escape(run.variant_of)}</code>, not one of the seven."
                if run.variant_of else "")
        body.append(f"<h3 id=\"case-{html.escape(name)}\">{html.escape(name)}</h3>"
                    f"<p>{html.escape(sc.description)}.{note} Simulated in "
                    f"{run.seconds:.2f}&nbsp;s.</p>")
        if run.diagnostic:
            body.append("<p>A diagnostic run (no figure): its metrics are in the table above and "
                        "in the claims' reasons.</p>")
        if run.figure_uri:
            body.append(f"<img src=\"{run.figure_uri}\" alt=\"{html.escape(name)} figure\">")
        body.append(f"<details><summary>scenario of {html.escape(name)} (resolved)</summary>"
                    f"<pre>{html.escape(sc.resolved_toml())}</pre></details>")

    body.append(f"<hr><p class=\"foot\">flexslew {html.escape(__version__)}, Python "
                f"{html.escape(platform.python_version())}; {len(runs)} runs and report in "
                f"{seconds:.1f}&nbsp;s.</p>")
    return page(title, "".join(body))


# --------------------------------------------------------------------------------------------
# Reports for anyone's scenarios
# --------------------------------------------------------------------------------------------
def run_scenarios(scenarios, *, progress: Callable[[str], None] | None = None) -> dict:
    """Load (shipped names or paths) and simulate ``scenarios``: ``{name: CaseRun}``, names
    the files' stems (a repeated stem gets ``-2``, ``-3``, ...)."""
    loaded = [s if isinstance(s, Scenario) else load_scenario(s) for s in scenarios]
    runs = {}
    reserved = {"overlay-energy", "overlay-pointing", "overlay-torque", "metrics", "report"}
    for sc in loaded:
        name, k = sc.name or "scenario", 2
        while name in runs or name in reserved:
            name, k = f"{sc.name}-{k}", k + 1
        t0 = time.perf_counter()
        result = sc.simulate()
        runs[name] = CaseRun(name, sc, result, result.metrics(), time.perf_counter() - t0)
        if progress:
            progress(name)
    return runs


def _generic_jobs(runs: dict) -> list:
    from .plotting import plot_overlay, plot_result
    jobs = []
    for name, run in runs.items():
        title = f"{name}: {run.scenario.description}" if run.scenario.description else name
        jobs.append((name, title, lambda run=run, title=title: plot_result(run.result,
                                                                             title=title)))
    if runs:
        res = {n: r.result for n, r in runs.items()}
        jobs.append(("overlay-energy", "Vibration energy of every run (log scale)",
                     lambda: plot_overlay(res, "energy", title="Vibration energy E(t) [J], "
                                          "all runs (log scale)")))
        jobs.append(("overlay-pointing", "Pointing error of every run (log scale)",
                     lambda: plot_overlay(res, "error", title="Pointing error |θ - target| "
                                          "[deg], all runs (log scale)")))
        jobs.append(("overlay-torque", "Applied torque of every run",
                     lambda: plot_overlay(res, "torque", title="Applied torque [N m], all "
                                          "runs")))
    return jobs


def report(scenarios, out, *, dpi: int | None = None, workers: int | None = None,
           progress: Callable[[str, str], None] | None = None) -> Reproduction:
    """Simulate ``scenarios`` and write the reproduction's page for them into ``out``: one
    figure per run, the energy, pointing-error (log scale) and torque overlays,
    ``metrics.json`` (``{name: metrics}``), the resolved scenarios (``scenarios/``) and
    ``report.html`` (self-contained)."""
    from ._outdir import OutputDir

    t0 = time.perf_counter()
    od = OutputDir(out, what="--out")
    sub = od.subdir("scenarios")
    runs = run_scenarios(scenarios, progress=(lambda n: progress("run", n)) if progress
                         else None)
    files, figures = _write_runs(od, sub, runs, _generic_jobs(runs), dpi, workers, progress)
    rep = Reproduction(out=od.path, runs=runs, verdicts=[], files=files)
    rep.seconds = time.perf_counter() - t0
    files.append(od.write_text("report.html", render_report(
        runs, None, figures, seconds=rep.seconds,
        title=f"flexslew report: {', '.join(runs)}")))
    return rep
