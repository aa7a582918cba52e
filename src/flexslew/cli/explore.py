"""``flexslew explore [SCENARIO]``: the live explorer, a local web page (docs/explore.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

DEFAULT_SCENARIO = "vsofc-sc-is"


def register(app: typer.Typer) -> None:
    app.command("explore")(explore)


def explore(
    scenario: str = typer.Argument(DEFAULT_SCENARIO, metavar="SCENARIO",
                                   help="A shipped scenario name or a .toml path: the initial "
                                        f"values of every control (default {DEFAULT_SCENARIO})."),
    port: int = typer.Option(0, "--port", help="TCP port (0: a free one, printed)."),
    host: str = typer.Option("127.0.0.1", "--host",
                             help="Address to listen on. Anything but a loopback address lets "
                                  "other machines use the explorer (and write scenario files "
                                  "into --out): only when asked, with a warning."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR",
                                       help="Where 'save as scenario TOML' writes (default: the "
                                            "directory you started in)."),
    no_browser: bool = typer.Option(False, "--no-browser",
                                    help="Do not open a browser; just print the address."),
):
    """Explore a design live in the browser: move a slider, see the slew re-simulated.

    Example: flexslew explore vsofc-sc-is-tanh --port 5006
    """
    from flexslew.explore.server import ExplorerServer, default_out, is_loopback
    from flexslew.scenario import load_scenario

    sc = load_scenario(scenario)
    if not is_loopback(host):
        typer.secho(f"warning: --host {host} is not a loopback address: anyone who can reach "
                    f"this machine on that address can drive the explorer and save scenario "
                    f"files into {out or default_out()}", err=True, fg="yellow")
    server = ExplorerServer(sc, out if out is not None else default_out(), host=host, port=port)
    typer.echo(f"flexslew explore: preparing {sc.name} ...", err=True)
    server.warm_up()

    def ready(s):
        typer.echo(f"flexslew explore: serving {sc.name} at {s.url} (Ctrl+C to stop); saving "
                   f"into {s.out.path}")
        if not no_browser:
            import webbrowser
            webbrowser.open(s.url)

    server.run(on_ready=ready)


def main():
    """Run this command alone (``python -m flexslew.explore``), as the CLI would."""
    from flexslew.errors import FlexslewError
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    register(app)
    try:
        app()
    except FlexslewError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise SystemExit(2)


if __name__ == "__main__":
    main()
