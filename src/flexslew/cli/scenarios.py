"""``flexslew scenarios``: list the shipped scenarios (single- and three-axis);
``flexslew scenarios show NAME``."""

from __future__ import annotations

import typer

scenarios_app = typer.Typer(help="List the shipped scenarios, or print one to copy and edit.",
                            invoke_without_command=True, no_args_is_help=False,
                            rich_markup_mode=None)

#: The ``kind`` column of the listing.
SINGLE, THREE = "single-axis", "three-axis"


def register(app: typer.Typer) -> None:
    app.add_typer(scenarios_app, name="scenarios")


def shipped() -> list[tuple[str, str, str]]:
    """``[(name, kind, one-line description)]``: the paper's single-axis cases, then the
    three-axis ones (``flexslew/scenarios3``)."""
    from flexslew.scenario import list_scenarios
    from flexslew.three_axis.scenario import scenario3_descriptions

    return ([(n, SINGLE, d) for n, d in list_scenarios()]
            + [(n, THREE, d) for n, d in scenario3_descriptions()])


@scenarios_app.callback()
def scenarios(ctx: typer.Context):
    """List the shipped scenarios (the paper's cases and the three-axis slews), one line each.

    Example: flexslew scenarios; flexslew scenarios show vsofc-sc-is > my.toml
    """
    if ctx.invoked_subcommand is not None:
        return
    from rich.console import Console
    from rich.table import Table

    t = Table(title="Shipped scenarios (flexslew simulate NAME; flexslew scenarios show NAME)")
    t.add_column("name", no_wrap=True)
    t.add_column("kind", no_wrap=True)
    t.add_column("description")
    for name, kind, desc in shipped():
        t.add_row(name, kind, desc)
    Console().print(t)


def _kind(name: str) -> str:
    """The kind of the shipped scenario ``name``, or a ScenarioError with the nearest name."""
    import difflib

    from flexslew._validate import _short
    from flexslew.errors import ScenarioError
    from flexslew.scenario import scenario_names
    from flexslew.three_axis.scenario import scenario3_names

    single, three = scenario_names(), scenario3_names()
    if name in single:
        return SINGLE
    if name in three:
        return THREE
    near = difflib.get_close_matches(str(name), single + three, n=1)
    hint = f"did you mean {near[0]!r}? " if near else ""
    raise ScenarioError(f"scenario {_short(name)}: no such shipped scenario; {hint}list them "
                        f"with `flexslew scenarios` (shipped: {', '.join(single + three)})")


@scenarios_app.command("show")
def show(
    name: str = typer.Argument(..., help="A shipped scenario name (single- or three-axis)."),
    resolved: bool = typer.Option(False, "--resolved", help="Print every key with its default "
                                                            "filled in and its unit, instead of "
                                                            "the file as shipped (three-axis: "
                                                            "modal data inlined)."),
):
    """Print a shipped scenario file, to copy and edit (`> my.toml`, then
    `flexslew simulate my.toml`).

    Example: flexslew scenarios show vsofc-sc-is-tanh --resolved
    """
    if _kind(name) == THREE:
        from flexslew.three_axis.scenario import load, shipped3_text
        typer.echo(load(name).resolved_toml() if resolved else shipped3_text(name), nl=False)
        return
    from flexslew.scenario import load_scenario, shipped_text

    if resolved:
        typer.echo(load_scenario(name).resolved_toml(), nl=False)
    else:
        typer.echo(shipped_text(name), nl=False)
