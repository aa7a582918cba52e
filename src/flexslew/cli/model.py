"""``flexslew model``: print the default plant (or its assumed-modes alternative)."""

from __future__ import annotations

import typer

#: Plants the command can print.
PLANTS = ("paper", "appendages")
#: Most admissible functions ``--functions`` takes (the Ritz matrices grow as its square; the
#: frequencies converge long before: docs/model.md).
MAX_FUNCTIONS = 200


def register(app: typer.Typer) -> None:
    app.command("model")(model)


def model(
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    n_modes: int = typer.Option(5, "--modes", min=1,
                                help="Number of elastic modes (paper: 1..5)."),
    plant: str = typer.Option("paper", "--plant",
                              help="paper: the paper's frequencies with the documented J and "
                                   "couplings; appendages: the assumed-modes plant of the "
                                   "same hub and beams (docs/model.md)."),
    n_functions: int = typer.Option(12, "--functions", min=1, max=MAX_FUNCTIONS,
                                    help="Admissible functions for --plant appendages "
                                         f"(1..{MAX_FUNCTIONS})."),
):
    """Print the model: inertia, couplings, constrained and unconstrained frequencies, and the
    rigid-elastic participation of each mode.

    Example: flexslew model --json; flexslew model --plant appendages --modes 5
    """
    from flexslew.model import PAPER_DAMPING, FlexibleSpacecraft

    from ._common import dumps

    if plant not in PLANTS:
        raise typer.BadParameter(f"{plant!r}: choose one of {', '.join(PLANTS)}",
                                 param_hint="--plant")
    from flexslew.errors import ModelError
    if plant == "paper" and n_modes > 5:
        raise ModelError(f"--modes {n_modes}: the paper's plant has 5 modes; choose 1..5 "
                         f"(or --plant appendages for more)")
    if plant == "appendages" and n_modes > n_functions:
        raise ModelError(f"--modes {n_modes}: at most --functions ({n_functions}) modes; "
                         f"raise --functions")
    if plant == "paper":
        sc = FlexibleSpacecraft.paper(n_modes)
        title = "Default model (paper Sec. 4)"
    else:
        from flexslew.appendage import from_appendages, paper_appendage
        sc = from_appendages(*paper_appendage(), n_functions=n_functions, n_modes=n_modes,
                             damping=PAPER_DAMPING)
        title = f"Assumed-modes model ({n_functions} cantilever functions)"
    wu, _ = sc.unconstrained_modes()
    data = {
        "plant": plant,
        "J": sc.J,
        "coupling": sc.coupling,
        "frequencies": sc.frequencies,
        "damping": sc.damping,
        "unconstrained_frequencies": wu,
        "participation": sc.participation(),
        "nominal_input_gain": sc.nominal_input_gain(),
    }
    if json_out:
        typer.echo(dumps(data))
        return
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{title}: J = {sc.J:.4f} kg m², "
                    f"b̂ = {sc.nominal_input_gain():.5f} 1/(kg m²)")
    for col in ("mode", "ω constrained [rad/s]", "ω unconstrained [rad/s]", "ζ",
                "coupling δ [√kg m]", "participation δ²/J"):
        t.add_column(col, justify="right")
    part = sc.participation()
    for i in range(sc.n_modes):
        t.add_row(str(i + 1), f"{sc.frequencies[i]:.4f}", f"{wu[i]:.4f}",
                  f"{sc.damping[i]:.4f}", f"{sc.coupling[i]:.5f}", f"{part[i]:.4f}")
    Console().print(t)
