"""``flexslew report SCENARIO... --out DIR``: the reproduction's page for anyone's runs."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer


def register(app: typer.Typer) -> None:
    app.command("report")(report)


def report(
    scenarios: List[str] = typer.Argument(..., metavar="SCENARIO...",
                                          help="Shipped scenario names or .toml paths."),
    out: Path = typer.Option(..., "--out", metavar="DIR", help="Output directory (created)."),
):
    """Simulate each scenario and write DIR/report.html (self-contained: metrics table with
    units, one figure per run, energy / pointing-error (log scale) / torque overlays, the
    resolved scenarios), DIR/metrics.json ({name: metrics}), DIR/scenarios/*.toml and the
    figures as PNG.

    Example: flexslew report examples/user-*.toml --out user-report
    """
    from rich.console import Console

    from flexslew._outdir import OutputDir
    from flexslew.report import report as run
    from flexslew.scenario import load_scenario
    from flexslew.tuning import check

    OutputDir(out, what="--out").close()     # a bad --out is an error before any run
    loaded = [load_scenario(s) for s in scenarios]   # every file checked before any run
    for sc in loaded:
        for w in check(sc.build()):
            typer.secho(f"warning: {sc.name}: {w}", err=True, fg="yellow")
    rep = run(loaded, out)
    Console().print(f"{len(rep.runs)} runs in {rep.seconds:.1f} s\nreport: "
                    f"{Path(out) / 'report.html'}")
