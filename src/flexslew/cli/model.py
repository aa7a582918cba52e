"""``flexslew model``: print the default plant (or its assumed-modes alternative)."""

from __future__ import annotations

from typing import Optional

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
    n_modes: Optional[int] = typer.Option(None, "--modes", min=1,
                                          help="Number of elastic modes (default: all of the "
                                               "plant's; paper: 1..5)."),
    plant: str = typer.Option("paper", "--plant", metavar="paper|appendages|FILE",
                              help="paper: the paper's frequencies with the documented J and "
                                   "couplings; appendages: the assumed-modes plant of the "
                                   "same hub and beams (docs/model.md); FILE: a scenario or "
                                   "a TOML file with a [plant] table."),
    n_functions: int = typer.Option(12, "--functions", min=1, max=MAX_FUNCTIONS,
                                    help="Admissible functions for --plant appendages "
                                         f"(1..{MAX_FUNCTIONS})."),
):
    """Print the model: inertia, couplings, constrained and unconstrained frequencies, and the
    rigid-elastic participation of each mode.

    Example: flexslew model --json; flexslew model --plant appendages --modes 5
    """
    from ._common import dumps, load_plant

    sc, title, _ = load_plant(plant, n_modes=n_modes, n_functions=n_functions)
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
    from rich.markup import escape   # units in brackets are text, not style tags
    from rich.table import Table

    t = Table(title=escape(f"{title}: J = {sc.J:.4f} kg m², "
                           f"b̂ = {sc.nominal_input_gain():.5f} 1/(kg m²)"))
    for col in ("mode", "ω constrained [rad/s]", "ω unconstrained [rad/s]", "ζ",
                "coupling δ [√kg m]", "participation δ²/J"):
        t.add_column(escape(col), justify="right")
    part = sc.participation()
    for i in range(sc.n_modes):
        t.add_row(str(i + 1), f"{sc.frequencies[i]:.4f}", f"{wu[i]:.4f}",
                  f"{sc.damping[i]:.4f}", f"{sc.coupling[i]:.5f}", f"{part[i]:.4f}")
    Console().print(t)
