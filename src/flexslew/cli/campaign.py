"""``flexslew campaign``: Monte Carlo campaigns (run, resume, compare) and ``campaign replay``.

``flexslew campaign SCENARIO ...`` runs a campaign (the group's default command, ``run``);
``flexslew campaign replay DIR INDEX`` re-simulates one sample. A scenario literally named
``replay`` or ``run`` is reached with ``flexslew campaign run NAME``.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup


class _DefaultRunGroup(TyperGroup):
    """A group whose first argument, when it is not a subcommand, goes to ``run``."""

    default = "run"

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = [self.default, *args]
        return super().parse_args(ctx, args)

    def format_usage(self, ctx, formatter):
        formatter.write_usage(ctx.command_path, "SCENARIO --samples N [OPTIONS] | replay DIR "
                                                "INDEX")


campaign_app = typer.Typer(cls=_DefaultRunGroup, no_args_is_help=True, add_completion=False,
                           rich_markup_mode=None,
                           help="Monte Carlo campaigns over dispersed parameters.\n\n"
                                "flexslew campaign vsofc-sc-is --samples 1000\n\n"
                                "flexslew campaign pid-awc-is --compare vsofc-sc-is "
                                "--samples 1000 --out cmp\n\n"
                                "flexslew campaign replay cmp 17")


def register(app: typer.Typer) -> None:
    app.add_typer(campaign_app, name="campaign")


_EXIT_HOOK: list = []


def _no_collection_at_exit() -> None:
    """Let the process end without the garbage collector walking every object it imported.

    At exit the interpreter runs full collections while it tears its modules down; after a
    campaign (NumPy, SciPy, Numba, pyarrow, pandas, matplotlib: some 250 000 objects) that was
    0.4-0.6 s of CPU after the last file was written (benchmarks/README.md). An ``atexit``
    ``gc.freeze()`` (registered once per process, run before the teardown) moves the objects
    out of the collector's reach: reference counting still frees what it frees, and the
    operating system takes the rest back. Every file of the campaign is written and closed
    before (OutputDir), and the standard streams are flushed by the interpreter itself.
    """
    if not _EXIT_HOOK:
        import atexit
        import gc

        atexit.register(gc.freeze)
        _EXIT_HOOK.append(gc.freeze)


@campaign_app.command("run")
def run(
    scenario: str = typer.Argument(..., help="Shipped scenario name or path to a .toml file."),
    samples: str = typer.Option(None, "--samples", "-n",
                                help="Number of samples (default: the [campaign] table's, else "
                                     "1000)."),
    seed: str = typer.Option(None, "--seed", help="Campaign seed (default: the table's, "
                                                         "else 0)."),
    out: str = typer.Option(None, "--out", "-o", help="Campaign directory (default: "
                                                      "campaign-SCENARIO)."),
    scheduler: str = typer.Option(None, "--scheduler",
                                  help="'local' (a Dask LocalCluster) or tcp://host:port (an "
                                       "existing Dask scheduler). Default: threads in this "
                                       "process."),
    workers: str = typer.Option(None, "--workers",
                                help="Threads, or LocalCluster workers (default: the cores)."),
    resume: bool = typer.Option(False, "--resume", help="Finish the campaign in --out: run "
                                                        "only the missing chunks."),
    compare: str = typer.Option(None, "--compare",
                                help="Comma-separated scenarios run on the same samples, e.g. "
                                     "pid-awc-is,vsofc-sc-is."),
    chunk_size: str = typer.Option(None, "--chunk-size",
                                   help="Samples per chunk (one batch call; default: the [campaign] table's, else 32)."),
    duration: float = typer.Option(None, "--duration", help="Override every case's simulated "
                                                            "time, s (quick trials)."),
    json_out: bool = typer.Option(False, "--json", help="Print summary.json to stdout (the "
                                                        "progress bar only on a terminal)."),
    disperse: list[str] = typer.Option(None, "--disperse", metavar="NAME=VALUE",
                                       help="Three-axis files only (kind = \"three-axis\"): a "
                                            "dispersion of flexslew.three_axis.campaign."
                                            "Dispersions3, e.g. inertia=0.1 (repeatable)."),
    require: list[str] = typer.Option(None, "--require", metavar="'METRIC <= BOUND'",
                                      help="Three-axis files only: a requirement, e.g. "
                                           "'final_pointing_error_rad <= 2e-3' (repeatable)."),
):
    """Run a Monte Carlo campaign of SCENARIO over its [campaign] dispersions (default: the
    paper's bound, Eq. 47: omega_i^2 uniform in [0.6, 1.4] omega_im^2 for modes 1, 2).

    Writes DIR/campaign.json, DIR/results/chunk-*.parquet, DIR/results.parquet,
    DIR/summary.json, DIR/summary.html and DIR/figures/ (docs/campaign.md). Exit status 2 with
    an error: line for bad input, or when every run of a case ended in an error.

    A three-axis file (kind = "three-axis") runs flexslew.three_axis.campaign.campaign3 with
    --samples, --seed, --workers, --out and the three-axis options --disperse NAME=VALUE and
    --require 'METRIC <= BOUND' (DIR/campaign3.parquet, DIR/campaign3.json); --scheduler,
    --resume, --compare, --chunk-size and --duration do not apply to it and are refused.

    Example: flexslew campaign vsofc-sc-is --samples 1000 --out mc
    """
    import math
    import sys
    from dataclasses import replace

    _no_collection_at_exit()
    from flexslew.campaign import Campaign, load_cases, run_campaign
    from flexslew.campaign.definition import (MAX_CHUNK_SIZE, MAX_SAMPLES, MAX_SEED,
                                              check_count)
    from flexslew.campaign.runner import MAX_WORKERS, check_scheduler
    from flexslew.errors import CampaignError

    from ._common import dumps

    # every number and address is checked where it enters, before any file is read
    if samples is not None:
        samples = check_count("--samples", samples, 1, MAX_SAMPLES,
                              hint="each result row takes about 200 bytes of memory per case")
    if seed is not None:
        seed = check_count("--seed", seed, 0, MAX_SEED)
    if chunk_size is not None:
        chunk_size = check_count("--chunk-size", chunk_size, 1, MAX_CHUNK_SIZE)
    if workers is not None:
        workers = check_count("--workers", workers, 1, MAX_WORKERS)
    check_scheduler(scheduler)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise CampaignError(f"--duration {duration}: must be a finite number > 0 s")
    from flexslew.three_axis.scenario import is_three_axis
    if is_three_axis(scenario):          # kind = "three-axis": flexslew.three_axis.campaign
        given = {"--scheduler": scheduler, "--resume": resume or None, "--compare": compare,
                 "--chunk-size": chunk_size, "--duration": duration}
        _run_three_axis(scenario, samples=samples, seed=seed, out=out, workers=workers,
                        disperse=disperse or [], require=require or [], json_out=json_out,
                        refused={k: v for k, v in given.items() if v is not None})
        return
    for option, v in (("--disperse", disperse), ("--require", require)):
        if v:
            raise CampaignError(f"{option}: applies to three-axis scenarios (kind = "
                                f"\"three-axis\") only; {scenario} is a single-axis scenario: "
                                f"give its dispersions and requirements in its [campaign] table "
                                f"(docs/campaign.md)")
    names = [scenario]
    if compare:
        names += [c.strip() for c in compare.split(",") if c.strip() and c.strip() != scenario]
    cases, table = load_cases(names)
    if duration is not None:
        from flexslew.engine import steps_for
        for n, r in cases:
            try:
                steps_for(float(duration), r.dt)
            except Exception as exc:
                raise CampaignError(f"--duration {duration}: {exc}") from None
        cases = tuple((n, replace(r, duration=float(duration))) for n, r in cases)
    camp = Campaign.from_table(cases, table, samples=samples, seed=seed, chunk_size=chunk_size)
    out = out or f"campaign-{'-vs-'.join(n for n, _ in cases)}"

    def log(msg):
        typer.secho(msg, err=True, fg="yellow")

    try:
        res = run_campaign(camp, out, scheduler=scheduler, workers=workers, resume=resume,
                           progress=not json_out or sys.stderr.isatty(), log=log)
    except KeyboardInterrupt:
        typer.secho(f"interrupted: the finished chunks are in {out}/results; finish with "
                    f"the same command and --resume", err=True, fg="yellow")
        raise typer.Exit(130)
    s = res.summary
    all_bad = [c for c, d in s["per_case"].items() if d["n"] and d["errors"] == d["n"]]
    n_err = sum(d["errors"] for d in s["per_case"].values())
    n_all = sum(d["n"] for d in s["per_case"].values())
    if json_out:
        typer.echo(dumps({**s, "out": str(res.out), "executor": res.executor,
                          "timings_s": res.timings, "cpu_timings_s": res.cpu_timings}))
    if all_bad:
        first = next(w["error"] for w in s["per_case"][all_bad[0]]["worst"] if w["error"])
        raise CampaignError(
            f"every run of case(s) {', '.join(all_bad)} ended in an error ({n_err} of {n_all} "
            f"runs in all; first: {first}); the rows are in {res.out}/results.parquet; fix "
            f"the scenario or the dispersions (replay one with 'flexslew campaign replay "
            f"{res.out} INDEX')")
    if n_err:
        log(f"warning: {n_err} of {n_all} runs ({n_err / n_all:.1%}) ended in an error (NaN "
            f"metrics, counted as failures); see 'errors' in {res.out}/summary.json")
    if json_out:
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(f"{camp.samples} samples, seed {camp.seed}, {res.executor}: "
                           f"{', '.join(s['requirements'])}"))
    for col in ("case", "pass rate", "95 % CI", "errors", "worst samples"):
        t.add_column(col, justify="right")
    for case, d in s["per_case"].items():
        lo, hi = d["pass_rate_ci95"]
        worst = ", ".join(str(w["sample"]) for w in d["worst"][:5])
        t.add_row(escape(case), f"{d['pass_rate']:.1%}", escape(f"[{lo:.1%}, {hi:.1%}]"),
                  str(d["errors"]), worst or "–")
    con = Console()
    con.print(t)
    con.print(escape(f"{res.out}/summary.html  ({res.chunks_run} chunks run, "
                     f"{res.chunks_reused} reused, {res.timings['total']:.2f} s)"))


#: Why each option of ``flexslew campaign`` does not apply to a three-axis campaign
#: (``flexslew.three_axis.campaign.campaign3``: one in-process thread pool, one table).
#: Most samples of a three-axis campaign (``campaign3``'s limit).
MAX_SAMPLES3 = 1_000_000
_NOT_THREE_AXIS = {
    "--scheduler": "it runs on threads in this process only (no Dask)",
    "--resume": "it has no chunk files to resume from: rerun it",
    "--compare": "it flies one scenario",
    "--chunk-size": "it has no chunks",
    "--duration": "it has no duration override: set duration_s in a copy of the file",
}
def _parse_require(texts) -> dict:
    """``{"METRIC": bound}`` from ``--require 'METRIC <= BOUND'`` texts (campaign3 checks
    metric <= bound only; the metric name and the number are checked by campaign3)."""
    import re

    from flexslew.errors import CampaignError
    pat = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*<=\s*"
                     r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*$")
    out = {}
    for t in texts:
        m = pat.match(t)
        if not m:
            raise CampaignError(f"--require {t[:80]!r}: must read 'METRIC <= NUMBER' (a "
                                f"three-axis requirement is an upper bound), e.g. "
                                f"'final_pointing_error_rad <= 2e-3'")
        from flexslew.three_axis.simulate import METRIC_KEYS3
        if m.group(1) not in METRIC_KEYS3:
            import difflib
            near = difflib.get_close_matches(m.group(1), METRIC_KEYS3, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise CampaignError(f"--require {t[:80]!r}: unknown three-axis metric "
                                f"{m.group(1)!r}; {hint}metrics: {', '.join(METRIC_KEYS3)}")
        if m.group(1) in out:
            raise CampaignError(f"--require {t[:80]!r}: {m.group(1)} is required twice; give "
                                f"one bound per metric")
        out[m.group(1)] = float(m.group(2))
    return out


def _parse_disperse(texts):
    """A ``Dispersions3`` from ``--disperse NAME=VALUE`` texts (its fields; it checks ranges)."""
    import dataclasses

    from flexslew.errors import CampaignError
    from flexslew.three_axis.campaign import Dispersions3
    names = [f.name for f in dataclasses.fields(Dispersions3)]
    kw = {}
    for t in texts:
        name, eq, value = t.partition("=")
        name = name.strip()
        if not eq or name not in names:
            import difflib
            near = difflib.get_close_matches(name, names, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise CampaignError(f"--disperse {t[:80]!r}: must read NAME=VALUE with NAME one of "
                                f"{', '.join(names)}; {hint}(docs/three_axis.md, Campaigns)")
        if name in kw:
            raise CampaignError(f"--disperse {t[:80]!r}: {name} is given twice")
        try:
            kw[name] = float(value)
        except ValueError:
            raise CampaignError(f"--disperse {t[:80]!r}: {value.strip()[:40]!r} is not a "
                                f"number") from None
    return Dispersions3(**kw)


def _run_three_axis(scenario, *, samples, seed, out, workers, disperse, require, json_out,
                    refused):
    """``flexslew campaign FILE`` for a three-axis file: ``campaign3`` with the command line's
    samples, seed, workers, dispersions and requirements; writes DIR/campaign3.parquet and
    DIR/campaign3.json and prints a summary."""
    import sys
    import time

    import numpy as np

    from flexslew._outdir import OutputDir
    from flexslew.errors import CampaignError
    from flexslew.three_axis.campaign import CAMPAIGN_FILE, campaign3
    from flexslew.three_axis.scenario import load
    from flexslew.three_axis.simulate import METRIC_KEYS3

    from ._common import dumps

    for option in refused:
        raise CampaignError(f"{option}: does not apply to a three-axis campaign ({scenario} has "
                            f"kind = \"three-axis\"): {_NOT_THREE_AXIS[option]}; run without "
                            f"{option}")
    disp = _parse_disperse(disperse)
    req = _parse_require(require)
    n = 1000 if samples is None else samples
    if n > MAX_SAMPLES3:
        raise CampaignError(f"--samples {n:,}: a three-axis campaign flies at most "
                            f"{MAX_SAMPLES3:,} samples (one table in memory); split it into "
                            f"runs with different --seed")
    run = load(scenario)
    name = run.name or "three-axis"
    out = out or f"campaign-{name}"
    od = OutputDir(out, what="--out")            # checked (made, opened) before the run
    if od.exists(CAMPAIGN_FILE):
        raise CampaignError(f"--out {out}: already holds a three-axis campaign "
                            f"({CAMPAIGN_FILE}); choose another --out")
    s = 0 if seed is None else seed
    w = 2 if workers is None else workers
    if not any(getattr(disp, f) for f in disp.__dataclass_fields__):
        typer.secho(f"warning: no --disperse given: every sample flies the nominal plant and "
                    f"wheels (only a gaussian disturbance, if the scenario has one, differs); "
                    f"e.g. --disperse inertia=0.1 --disperse misalignment_rad=0.005",
                    err=True, fg="yellow")
    show = not json_out or sys.stderr.isatty()
    t0 = time.perf_counter()
    try:
        with od.lock("flexslew campaign (three-axis)"):
            if show:
                from rich.console import Console
                from rich.markup import escape
                with Console(stderr=True).status(escape(f"three-axis campaign {name}: {n} "
                                                        f"samples on {w} threads ...")):
                    table = campaign3(run, samples=n, seed=s, dispersions=disp,
                                      requirements=req, workers=w, out=out)
            else:
                table = campaign3(run, samples=n, seed=s, dispersions=disp, requirements=req,
                                  workers=w, out=out)
    except KeyboardInterrupt:
        # said, not silent: a three-axis campaign is one table in memory (no chunks on disk,
        # no --resume), so an interrupted one leaves no results
        typer.secho(f"interrupted: a three-axis campaign keeps no partial results (one table "
                    f"in memory, no --resume), so {out} holds none; run it again, or as "
                    f"smaller runs with different --seed", err=True, fg="yellow")
        raise typer.Exit(130)
    wall = time.perf_counter() - t0
    cols = table.to_pydict()
    errors = [e for e in cols["error"] if e is not None]
    passed = int(sum(cols["pass"]))
    metrics = {}
    for k in METRIC_KEYS3:
        v = np.asarray(cols[k], dtype=float)
        f = v[np.isfinite(v)]
        metrics[k] = ({"p5": float(np.percentile(f, 5)), "p50": float(np.percentile(f, 50)),
                       "p95": float(np.percentile(f, 95)), "max": float(f.max())}
                      if f.size else {"p5": None, "p50": None, "p95": None, "max": None})
        metrics[k]["nan"] = int(v.size - f.size)
    summary = {"kind": "three-axis", "scenario": name, "samples": n, "seed": s, "workers": w,
               "dispersions": dict(disp.__dict__), "requirements": req, "passed": passed,
               "pass_rate": passed / n, "errors": len(errors), "metrics": metrics,
               "out": str(out), "files": [CAMPAIGN_FILE, "campaign3.json"], "wall_s": wall}
    if json_out:
        typer.echo(dumps(summary))
    if errors:
        typer.secho(f"warning: {len(errors)} of {n} runs ended in an error (NaN metrics, "
                    f"counted as failures); first: {errors[0]}", err=True, fg="yellow")
        if len(errors) == n:
            raise CampaignError(f"every run of {name} ended in an error (first: {errors[0]}); "
                                f"the rows are in {out}/{CAMPAIGN_FILE}")
    if json_out:
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table
    reqs = ", ".join(f"{k} <= {v:g}" for k, v in req.items()) or "no requirements"
    t = Table(title=escape(f"{name}: {n} samples, seed {s}, {w} threads: {reqs}"))
    for col in ("metric", "p5", "p50", "p95", "max", "NaN"):
        t.add_column(col, justify="right")
    fmt = (lambda x: "–" if x is None else f"{x:.4g}")  # noqa: E731
    for k, d in metrics.items():
        t.add_row(k, fmt(d["p5"]), fmt(d["p50"]), fmt(d["p95"]), fmt(d["max"]), str(d["nan"]))
    con = Console()
    con.print(t)
    con.print(escape(f"passed {passed} of {n} ({passed / n:.1%}), {len(errors)} errors; "
                     f"{out}/{CAMPAIGN_FILE}, {out}/campaign3.json ({wall:.2f} s)"))


@campaign_app.command("replay")
def replay_cmd(
    directory: str = typer.Argument(..., metavar="DIR", help="A campaign directory."),
    index: str = typer.Argument(..., metavar="INDEX", help="Sample index."),
    case: str = typer.Option(None, "--case", help="Which compared case (default: the first)."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
):
    """Re-simulate sample INDEX of the campaign in DIR (with simulate), check it against its
    stored row bit for bit, and write its figure.

    Example: flexslew campaign replay mc 17
    """
    from flexslew.campaign import replay
    from flexslew.campaign.definition import MAX_SAMPLES, check_count

    from ._common import dumps

    index = check_count("INDEX", index, 0, MAX_SAMPLES - 1)
    r = replay(directory, index, case=case)
    data = {"case": r["case"], "sample": index, "seed": r["seed"], "values": r["values"],
            "metrics": r["metrics"], "identical_to_row": r["identical"],
            "unchecked": r["unchecked"], "error": r["error"],
            "figure": str(r["figure"]) if r["figure"] else None}
    if json_out:
        typer.echo(dumps(data))
    else:
        typer.echo(f"{r['case']} sample {index} (seed {r['seed']}): "
                   + ", ".join(f"{k} = {v:.6g}" for k, v in r["values"].items()))
        for k, v in r["metrics"].items():
            typer.echo(f"  {k:22s} {v:.6g}")
        if r["unchecked"]:
            typer.echo(f"not checked against a stored row: {r['unchecked']}")
        else:
            typer.echo(f"identical to the stored row: {r['identical']}")
        if r["error"]:
            typer.echo(f"error: {r['error']}")
        if r["figure"]:
            typer.echo(f"figure: {r['figure']}")
    # not identical, or stored results that cannot be read: the check failed
    if r["identical"] is False or r["unreadable"]:
        raise typer.Exit(1)
