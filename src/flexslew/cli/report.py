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
    said = set()
    for sc in loaded:
        for w in check(sc.build()):
            said.add(str(w))
            typer.secho(f"warning: {sc.name}: {w}", err=True, fg="yellow")
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rep = run(loaded, out)
    seen = set()
    for w in caught:    # a short run, ...; the engine's torque check was said above
        msg = str(w.message)
        if msg not in said and msg not in seen:
            seen.add(msg)
            typer.secho(f"warning: {msg}", err=True, fg="yellow")
    from rich.markup import escape      # the --out path is text, not markup
    Console().print(escape(f"{len(rep.runs)} runs in {rep.seconds:.1f} s\nreport: "
                           f"{Path(out) / 'report.html'}"))
