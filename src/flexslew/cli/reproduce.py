"""``flexslew reproduce``: the paper's simulation study in one command, written up as a report."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce)


def reproduce(
    out: Path = typer.Option(Path("reproduction"), "--out", metavar="DIR",
                             help="Output directory (created)."),
):
    """Run the paper's seven cases (and the rigid-reference and no-D_B diagnostic variants),
    write one figure per
    case in the paper's layout, overlay figures, DIR/metrics.json ({case: metrics}), the
    resolved scenarios (DIR/scenarios/), and DIR/report.html: self-contained, with the table
    "what the paper reports | what we get | holds?" computed from the metrics.

    Example: flexslew reproduce --out reproduction && xdg-open reproduction/report.html
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from flexslew.claims import CLAIMS
    from flexslew.report import diagnostic_scenarios, figure_count, variant_scenarios
    from flexslew.report import reproduce as run
    from flexslew.scenario import PAPER_CASES

    from flexslew._outdir import OutputDir

    OutputDir(out, what="--out").close()    # a bad --out is an error before any run
    console = Console(stderr=True)
    names = list(PAPER_CASES) + list(variant_scenarios()) + list(diagnostic_scenarios())
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TimeElapsedColumn(), console=console) as progress:
        runs = progress.add_task("simulating", total=len(names))
        figs = progress.add_task("drawing", total=figure_count(names))

        def step(stage, item):
            task = runs if stage == "run" else figs
            verb = "simulating" if stage == "run" else "drawing"
            progress.update(task, advance=1, description=f"{verb} {item}")

        rep = run(out, progress=step)
    held = sum(1 for _, v in rep.verdicts if v.holds is True)
    failed = sum(1 for _, v in rep.verdicts if v.holds is False)
    from rich.markup import escape      # the --out path is text, not markup
    Console().print(escape(f"{len(rep.runs)} runs in {rep.seconds:.1f} s: {held} of "
                           f"{len(CLAIMS)} claims hold, {failed} do not, "
                           f"{len(CLAIMS) - held - failed} not checked.\n"
                           f"report: {out / 'report.html'}"))
