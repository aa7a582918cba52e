"""Campaign summary (``summary.json``), figures, the HTML page, and the replay of one sample."""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import sys

import numpy as np

from ..errors import CampaignError
from ..metrics import METRIC_KEYS
from .requirements import wilson_interval

__all__ = ["summarise", "write_report", "replay", "influence"]

PERCENTILES = (5, 50, 95)
N_WORST = 5
DPI = 90
HIST_METRICS = ("settling_time_s", "residual_energy", "peak_energy", "final_error_deg",
                "overshoot_pct", "chattering_index")


class _Rows:
    """Columns of a results table as NumPy arrays (cached), with per-case views."""

    def __init__(self, table=None, cols=None):
        self._cols = cols if cols is not None else {}
        self._table = table
        self.column_names = table.column_names if table is not None else list(cols)

    def column(self, name):
        if name not in self._cols:
            c = self._table.column(name)
            self._cols[name] = (np.asarray(c.to_pylist(), dtype=object) if name in ("case", "error")
                                else np.asarray(c.to_numpy(zero_copy_only=False)))
        return self._cols[name]

    @property
    def num_rows(self):
        return len(self.column("sample"))

    def filter(self, mask):
        return _Rows(cols={n: self.column(n)[mask] for n in self.column_names})

    def case(self, name):
        cache = self.__dict__.setdefault("_cases", {})
        if name not in cache:
            cache[name] = self.filter(self.column("case") == name)
        return cache[name]


def _rows(table):
    return table if isinstance(table, _Rows) else _Rows(table)


def _col(rows, name):
    return rows.column(name)


def _case_rows(rows, case):
    return rows.case(case)


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _rankdata(a):
    """Average ranks (ties share their mean rank), as scipy.stats.rankdata."""
    a = np.asarray(a, dtype=float)
    order = np.argsort(a, kind="mergesort")
    s = a[order]
    first = np.r_[True, s[1:] != s[:-1]]
    group = np.cumsum(first) - 1
    starts = np.flatnonzero(first)
    ends = np.r_[starts[1:], s.size]
    avg = (starts + ends - 1) / 2.0 + 1.0
    r = np.empty(a.size)
    r[order] = avg[group]
    return r


def _spearman(x, y):
    rankdata = _rankdata
    if x.size < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan
    rx, ry = rankdata(x), rankdata(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = math.sqrt(float(rx @ rx) * float(ry @ ry))
    return float(rx @ ry) / den if den > 0 else math.nan


def _failing_requirement(rows, reqs):
    """The requirement that fails most often among those whose exceedance varies (a constant
    one, e.g. a metric that is NaN in every run, cannot rank the dispersions)."""
    ranked = sorted(reqs, key=lambda r: -int(np.sum(~r.check(_col(rows, r.metric)))))
    for r in ranked:
        if np.unique(r.badness(_col(rows, r.metric))).size > 1:
            return r
    return None


def influence(rows, names, reqs) -> dict:
    """|Spearman| rank correlation of each dispersed value with the most-failing requirement's
    exceedance (NaN metric = worst); sorted, largest first."""
    req = _failing_requirement(rows, reqs)
    if req is None or not names:
        return {}
    bad = req.badness(_col(rows, req.metric))
    out = {n: _spearman(_col(rows, n), bad) for n in names}
    return dict(sorted(out.items(), key=lambda kv: -abs(kv[1]) if math.isfinite(kv[1]) else 1))


def summarise(table, campaign) -> dict:
    table = _rows(table)
    names = list(campaign.dispersion.names)
    reqs = list(campaign.requirements)
    per_case = {}
    for case in campaign.case_names:
        rows = _case_rows(table, case)
        n = rows.num_rows
        passed = _col(rows, "passed").astype(bool)
        errors = list(rows.column("error"))
        samples = _col(rows, "sample")
        k = int(passed.sum())
        lo, hi = wilson_interval(k, n)
        metrics = {}
        for key in campaign.metric_keys:
            v = _col(rows, key)
            fin = v[np.isfinite(v)]
            d = {f"p{p}": (_num(np.percentile(fin, p)) if fin.size else None)
                 for p in PERCENTILES}
            d["max"] = _num(fin.max()) if fin.size else None
            d["nan"] = int(v.size - fin.size)
            metrics[key] = d
        rq = {}
        worst = []
        for r in reqs:
            ok = r.check(_col(rows, r.metric))
            rl, rh = wilson_interval(int(ok.sum()), n)
            rq[str(r)] = {"pass_rate": _num(ok.mean()) if n else None,
                          "pass_rate_ci95": [_num(rl), _num(rh)]}
            bad = r.badness(_col(rows, r.metric))
            for j in np.argsort(-bad, kind="stable")[:N_WORST]:
                if ok[j]:
                    break
                worst.append({"sample": int(samples[j]), "requirement": str(r),
                              "value": _num(_col(rows, r.metric)[j]), "error": errors[j]})
        for j in np.flatnonzero([e is not None for e in errors])[:N_WORST]:
            if not any(w["sample"] == int(samples[j]) for w in worst):
                worst.append({"sample": int(samples[j]), "requirement": None, "value": None,
                              "error": errors[j]})
        per_case[case] = {
            "n": n, "passed": k, "pass_rate": _num(k / n) if n else None,
            "pass_rate_ci95": [_num(lo), _num(hi)],
            "errors": int(sum(e is not None for e in errors)),
            "requirements": rq, "metrics": metrics, "worst": worst,
            "influence": {kk: _num(v) for kk, v in influence(rows, names, reqs).items()},
        }
    out = {"samples": campaign.samples, "seed": campaign.seed,
           "cases": list(campaign.case_names), "requirements": [str(r) for r in reqs],
           "dispersions": campaign.dispersion.to_dict(), "per_case": per_case}
    if len(campaign.case_names) >= 2:
        a, b = campaign.case_names[:2]
        pa_ = _col(_case_rows(table, a), "passed").astype(bool)
        pb_ = _col(_case_rows(table, b), "passed").astype(bool)
        out["comparison"] = {
            "cases": [a, b], "same_samples": True,
            "both_pass": int(np.sum(pa_ & pb_)), f"only_{a}": int(np.sum(pa_ & ~pb_)),
            f"only_{b}": int(np.sum(~pa_ & pb_)), "neither": int(np.sum(~pa_ & ~pb_)),
            "pass_rate_difference": _num(pb_.mean() - pa_.mean()),
        }
    return out


# --- figures ---------------------------------------------------------------------------------

def _plt():
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    return plt


def preload() -> None:
    """Import the plotting stack now (``run_campaign`` calls it while the chunks run)."""
    _plt()


def fig_histograms(table, campaign):
    table = _rows(table)
    plt = _plt()
    keys = [r.metric for r in campaign.requirements]
    keys += [k for k in HIST_METRICS if k not in keys]
    keys = keys[:6]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, key in zip(axes.flat, keys):
        allv = _col(table, key)
        fin = allv[np.isfinite(allv)]
        logx = key.endswith("energy") and fin.size and fin.min() > 0
        if fin.size:
            bins = (np.geomspace(fin.min(), fin.max() * 1.0001 + 1e-300, 30) if logx
                    else np.linspace(fin.min(), fin.max() + 1e-12, 30))
        else:
            bins = 10
        for case in campaign.case_names:
            v = _col(_case_rows(table, case), key)
            v = v[np.isfinite(v)]
            nan = int(np.sum(~np.isfinite(_col(_case_rows(table, case), key))))
            counts, edges = np.histogram(v, bins=bins)
            ax.stairs(counts, edges, fill=True, alpha=0.55, label=f"{case} ({nan} NaN)")
        for r in campaign.requirements:
            if r.metric == key:
                ax.axvline(r.threshold, color="k", ls="--", lw=1)
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel("samples")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(keys):]:
        ax.set_visible(False)
    fig.suptitle(f"Metric distributions over {campaign.samples} dispersed samples")
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.09, top=0.92, wspace=0.25, hspace=0.35)
    return fig


def fig_robustness(table, campaign):
    """Residual energy against the relative frequency error of mode 1 (None if not dispersed)."""
    table = _rows(table)
    if "frequency_error.1" not in table.column_names:
        return None
    plt = _plt()
    key = "residual_energy"
    if not np.any(np.isfinite(_col(table, key))):   # runs shorter than the residual window
        key = "peak_energy"
    fig, ax = plt.subplots(figsize=(8, 5))
    for c, case in enumerate(campaign.case_names):
        rows = _case_rows(table, case)
        x = 100 * _col(rows, "frequency_error.1")
        y = _col(rows, key)
        ok = _col(rows, "passed").astype(bool)
        ax.scatter(x[ok], y[ok], s=10, marker="o", color=f"C{c}", alpha=0.7,
                   label=f"{case}: pass")
        ax.scatter(x[~ok], y[~ok], s=18, marker="x", color=f"C{c}", alpha=0.9,
                   label=f"{case}: fail")
    for r in campaign.requirements:
        if r.metric == key:
            ax.axhline(r.threshold, color="k", ls="--", lw=1, label=str(r))
    y = _col(table, key)
    y = y[np.isfinite(y)]
    if y.size and y.min() > 0:
        ax.set_yscale("log")
    ax.set_xlabel("frequency error of mode 1, (omega_1 / omega_1m - 1) [%]")
    ax.set_ylabel("residual energy (t >= 30 s)" if key == "residual_energy"
                  else "peak energy (no residual window: the runs are short)")
    ax.set_title("Robustness: residual vibration against modelling error")
    ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.11, top=0.92)
    return fig


def fig_passfail(table, campaign):
    """Pass/fail over the two most influential dispersions, one panel per case."""
    names = list(campaign.dispersion.names)
    if not names:
        return None
    table = _rows(table)
    plt = _plt()
    C = len(campaign.case_names)
    fig, axes = plt.subplots(1, C, figsize=(6 * C, 5), squeeze=False)
    reqs = list(campaign.requirements)
    for ax, case in zip(axes[0], campaign.case_names):
        rows = _case_rows(table, case)
        ok = _col(rows, "passed").astype(bool)
        inf = list(influence(rows, names, reqs)) or names
        x = _col(rows, inf[0])
        if len(inf) >= 2:
            y, ylab = _col(rows, inf[1]), inf[1]
        else:
            req = _failing_requirement(rows, reqs)
            y, ylab = (_col(rows, req.metric), req.metric) if req else (np.zeros_like(x), "")
        ax.scatter(x[ok], y[ok], s=12, color="tab:green", label=f"pass ({ok.sum()})")
        ax.scatter(x[~ok], y[~ok], s=18, marker="x", color="tab:red",
                   label=f"fail ({(~ok).sum()})")
        ax.set_xlabel(inf[0])
        ax.set_ylabel(ylab)
        ax.set_title(f"{case}: pass rate {ok.mean():.1%}")
        ax.legend(fontsize=8)
    fig.suptitle("Pass/fail over the most influential dispersions (|Spearman| with the "
                 "most-failing requirement)")
    fig.subplots_adjust(left=0.09, right=0.97, bottom=0.11, top=0.85, wspace=0.25)
    return fig


def _fmt(v):
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _png(build, table, campaign):
    """The PNG bytes of ``build(table, campaign)``'s figure, or None when it draws none (one
    render for the file and the page: the layouts are fixed, no tight-bbox pass)."""
    fig = build(table, campaign)
    if fig is None:
        return None
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    _plt().close(fig)
    return buf.getvalue()


#: Draw the first figure (the histograms, about half of the report's drawing) in a forked
#: process while this one draws the others (Linux with 2 or more usable cores; else in turn).
FORK_FIRST_FIGURE = True
#: How long to wait for the forked figure, s, before drawing it here instead.
FORK_TIMEOUT_S = 120.0


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):         # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _figure_pngs(builders, table, campaign) -> list:
    """PNG bytes (or None) of each figure builder, in order, the same bytes however drawn.

    Matplotlib draws in Python holding the GIL, so threads cannot share the work; after the
    run one core is idle. With ``FORK_FIRST_FIGURE`` (on Linux, two usable cores) the
    first figure is drawn by a forked child (it inherits the loaded plotting stack and the
    table; it writes nothing but the PNG bytes to a pipe and leaves with ``os._exit``, so no
    exit handler, buffer or file of this process is touched twice) while this process draws
    the rest. If the child fails, answers short or not within ``FORK_TIMEOUT_S``, the figure
    is drawn here: the report always has every figure.
    """
    table = _rows(table)
    for k in table.column_names:              # the columns the figures read, decoded once
        table.column(k)
    _plt()
    child = None
    if (FORK_FIRST_FIGURE and len(builders) > 1 and sys.platform.startswith("linux")
            and _usable_cores() >= 2):
        child = _Forked(builders[0], table, campaign)
    try:
        rest = [_png(b, table, campaign) for b in builders[1:]]
        first = child.result() if child is not None else _MISSING
    finally:
        if child is not None:
            child.close()
    if first is _MISSING:
        first = _png(builders[0], table, campaign)
    return [first, *rest]


_MISSING = object()


class _Forked:
    """One figure's PNG drawn in a forked child; ``result()`` is its bytes, None (no
    figure) or ``_MISSING`` (the child failed: draw it in this process)."""

    def __init__(self, build, table, campaign):
        self.pid = None
        import warnings
        r, w = os.pipe()
        try:
            # Python >= 3.12 warns of a fork beside live threads (the run's idle pool); the
            # child takes no lock of theirs: it only draws with Matplotlib and writes its pipe
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                pid = os.fork()
        except OSError:
            os.close(r)
            os.close(w)
            self.fd = None
            return
        if pid == 0:                                  # the child: draw, send, leave
            code = 1
            try:
                os.close(r)
                png = _png(build, table, campaign)
                data = b"N" if png is None else b"P" + png
                out = len(data).to_bytes(8, "little") + data
                while out:
                    out = out[os.write(w, out):]
                code = 0
            except BaseException:                     # noqa: BLE001 - the parent redraws
                pass
            finally:
                os._exit(code)
        os.close(w)
        self.pid, self.fd = pid, r

    def result(self):
        import select
        import time
        if self.fd is None:
            return _MISSING
        deadline = time.monotonic() + FORK_TIMEOUT_S
        got = b""
        need = None
        while need is None or len(got) < need:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                return _MISSING
            b = os.read(self.fd, 1 << 20)
            if not b:
                return _MISSING
            got += b
            if need is None and len(got) >= 8:
                need = 8 + int.from_bytes(got[:8], "little")
        if self._status() != 0:
            return _MISSING
        body = got[8:]
        if body[:1] == b"N" and len(body) == 1:
            return None
        return body[1:] if body[:1] == b"P" else _MISSING

    def _status(self):
        _, status = os.waitpid(self.pid, 0)
        self.pid = None
        return os.waitstatus_to_exitcode(status)

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.pid is not None:                      # not collected: stop and reap it
            import signal
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(self.pid, 0)
            self.pid = None


def write_report(store, campaign, table) -> dict:
    """summary.json, figures/*.png and summary.html in the campaign directory."""
    from .. import _html

    table = _rows(table)
    summary = summarise(table, campaign)
    store.write_json("summary.json", summary)
    figdir = store.figures()
    figs = [("histograms", "Metric histograms", fig_histograms),
            ("robustness", "Residual energy against the frequency error of mode 1",
             fig_robustness),
            ("passfail", "Pass/fail map", fig_passfail)]
    pngs = _figure_pngs([f for _, _, f in figs], table, campaign)
    parts = []
    rows = []
    for case, s in summary["per_case"].items():
        lo, hi = s["pass_rate_ci95"]
        rows.append([case, s["n"], s["passed"], f"{s['pass_rate']:.1%}",
                     f"[{lo:.1%}, {hi:.1%}]" if lo is not None else "–", s["errors"]])
    parts.append("<h2>Pass rates</h2><p>Requirements: "
                 + html.escape(", ".join(summary["requirements"]) or "none")
                 + f". {campaign.samples} samples, campaign seed {campaign.seed}; every case "
                   f"runs the same draws. Interval: Wilson 95 %.</p>")
    parts.append(_html.table(["case", "samples", "passed", "pass rate", "95 % CI", "errors"],
                             rows))
    if "comparison" in summary:
        c = summary["comparison"]
        parts.append(_html.table(["", "count"],
                                 [[k, v] for k, v in c.items() if isinstance(v, int)
                                  and not isinstance(v, bool)]))
    req_rows = [[case, r, f"{d['pass_rate']:.1%}"]
                for case, s in summary["per_case"].items() for r, d in s["requirements"].items()]
    if req_rows:
        parts.append("<h2>Requirements</h2>" + _html.table(["case", "requirement", "pass rate"],
                                                             req_rows))
    parts.append("<h2>Metrics</h2>")
    for case, s in summary["per_case"].items():
        parts.append(f"<h3>{html.escape(case)}</h3>" + _html.table(
            ["metric", "p5", "p50", "p95", "max", "NaN"],
            [[k, *(_fmt(d[p]) for p in ("p5", "p50", "p95", "max")), d["nan"]]
             for k, d in s["metrics"].items()]))
        if s["worst"]:
            parts.append("<p>Worst cases (replay with <code>flexslew campaign replay DIR "
                         "INDEX</code>):</p>" + _html.table(
                             ["sample", "requirement", "value", "error"],
                             [[w["sample"], w["requirement"] or "–", _fmt(w["value"]),
                               w["error"] or ""] for w in s["worst"]]))
        if s["influence"]:
            parts.append("<p>Influence (Spearman with the most-failing requirement's "
                         "exceedance): " + html.escape(", ".join(
                             f"{k} {_fmt(v)}" for k, v in s["influence"].items())) + "</p>")
    parts.append("<h2>Figures</h2>")
    for (stem, title, _), png in zip(figs, pngs):
        if png is None:
            parts.append(f"<p>{html.escape(title)}: not drawn (nothing dispersed for it).</p>")
            continue
        figdir.write_bytes(f"{stem}.png", png)
        uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        parts.append(f"<h3>{html.escape(title)}</h3><img src=\"{uri}\" "
                     f"alt=\"{html.escape(title)}\">")
    parts.append("<h2>Manifest</h2><pre>" + html.escape(
        json.dumps(store.load_manifest(), indent=2)) + "</pre>")
    page = _html.page(f"Campaign: {' vs '.join(campaign.case_names)}", "".join(parts))
    store.dir.write_text("summary.html", page)
    return summary


# --- replay ----------------------------------------------------------------------------------

def _fallback_figure(res, title):
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(res.t, np.degrees(res.theta), label="theta")
    ax[0].plot(res.t, np.degrees(res.theta_ref), "--", label="theta_m")
    ax[0].set_ylabel("deg")
    ax[0].legend()
    ax[1].plot(res.t, res.torque)
    ax[1].set_ylabel("torque [N m]")
    ax[2].semilogy(res.t, np.maximum(res.energy, 1e-16))
    ax[2].set_ylabel("E")
    ax[2].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def replay(out, index: int, *, case: str | None = None, figure: bool = True) -> dict:
    """Re-simulate sample ``index`` of the campaign in ``out`` with ``simulate``.

    Returns ``{"result": SimResult, "metrics": ..., "row": ..., "identical": bool,
    "figure": path or None, "case": ..., "unchecked": why or None, "unreadable": bool}``;
    ``identical`` is the bit-for-bit comparison of the re-simulated metrics with the stored
    row, None when there is no row to compare with, and ``unchecked`` then says why (the
    sample's chunk has not run, or, ``unreadable``, the stored results cannot be read:
    damaged, edited, missing).
    """
    from ..engine import simulate
    from .dispersion import apply_values
    from .store import Store, read_results

    store = Store(out, create=False, what="DIR")
    campaign = store.load_campaign()
    from .._validate import as_int
    index = as_int("INDEX", index, error=CampaignError)
    if not 0 <= index < campaign.samples:
        raise CampaignError(f"INDEX = {index}: must be in 0..{campaign.samples - 1} (the "
                            f"campaign's sample indices)")
    case = campaign.case_names[0] if case is None else case
    runs = dict(campaign.cases)
    if case not in runs:
        raise CampaignError(f"--case {case!r}: not in this campaign; choose one of "
                            f"{list(runs)}")
    run = runs[case]
    values, seeds = campaign.draws([index])
    s = apply_values(campaign.dispersion.names, values[0], run, int(seeds[0]))
    row = unchecked = None
    unreadable = False
    try:
        t = read_results(out)
        hit = [r for r in t.filter(np.asarray(t.column("sample")) == index).to_pylist()
               if r["case"] == case]
        row = hit[0] if hit else None
        if row is None:
            unchecked = (f"no stored row for sample {index} of case {case!r} (its chunk has "
                         f"not run)")
    except CampaignError as exc:
        row, unchecked = None, f"the stored results cannot be read: {exc}"
        unreadable = True
    err = None
    keys = campaign.metric_keys
    try:
        # the sample's own command (a dispersed angle) and the case's residual window, as
        # the campaign ran it; the ten measured against the manoeuvre's hold angle, as the
        # batch engine measures them (flexslew.scenario.metric_values)
        res = simulate(run.plant, run.controller, reference=run.reference, shaper=run.shaper,
                       duration=run.duration, dt=run.dt, actuator=s.actuator,
                       disturbance=s.disturbance, uncertainty=s.uncertainty, sensors=s.sensors,
                       seed=s.seed, residual_after=getattr(run, "residual_after", None),
                       command=s.command, command_mode=s.command_mode,
                       active=getattr(run, "active", None))
        from ..metrics import MetricSpec
        from ..scenario import metric_values
        from .definition import metric_params_of
        metrics = metric_values(res)
        extra = tuple(k for k in keys if k not in METRIC_KEYS)
        if extra:      # with the case's metric parameters, as the runner computed them
            metrics.update(MetricSpec(metric_params_of(run)).compute(res, extra))
        metrics = {k: metrics[k] for k in keys}
    except Exception as exc:
        res, metrics, err = None, {k: math.nan for k in keys}, f"{type(exc).__name__}: {exc}"
    identical = None
    if row is not None:
        identical = all(np.float64(metrics[k]).tobytes() == np.float64(row[k]).tobytes()
                        for k in keys)
    path = None
    if figure and res is not None:
        title = f"{case}, sample {index} (seed {s.seed})"
        try:
            from ..plotting import plot_result
        except ImportError:
            fig = _fallback_figure(res, title)
        else:
            fig = plot_result(res, title=title)
            fig = fig[0] if isinstance(fig, tuple) else fig
        name = f"replay-{index:06d}-{case}.png"
        if "/" in name or "\\" in name or "\0" in name:
            name = f"replay-{index:06d}-case{campaign.case_names.index(case)}.png"
        with store.dir.lock("flexslew campaign replay"):
            path = store.figures().write_figure(name, fig, dpi=110)
        _plt().close(fig)
    return {"result": res, "metrics": metrics, "row": row, "identical": identical,
            "unchecked": unchecked, "unreadable": unreadable, "figure": path, "case": case,
            "error": err, "seed": s.seed,
            "values": dict(zip(campaign.dispersion.names, values[0].tolist()))}
