"""``flexslew analyse SCENARIO``: margins and closed-loop poles of a scenario's linear loop."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    app.command("analyse")(analyse)


def analyse(
    scenario: str = typer.Argument(..., metavar="SCENARIO",
                                   help="A shipped scenario name (see `flexslew scenarios`) or a "
                                        "path to a .toml file."),
    json_out: bool = typer.Option(False, "--json", help="Print the analysis as JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", metavar="FILE",
                                        help="Write the Bode and Nyquist figure to FILE "
                                             "(.png, .pdf, .svg, ...)."),
    continuous: bool = typer.Option(False, "--continuous",
                                    help="Analyse the continuous-time loop (no sampling) "
                                         "instead of the sampled one the engine runs."),
):
    """Gain and phase margins, closed-loop poles and per-mode damping of the scenario's nominal
    plant under its controller (linear or linearised; the sign law is refused).

    Example: flexslew analyse pid-awc --plot pid-awc-loop.png
    """
    from flexslew.analysis import analyse_scenario, plot_analysis
    from flexslew.plotting import check_image_name

    if plot is not None:               # a bad figure name is refused before the analysis
        check_image_name(plot.name, what=f"--plot {plot}")
    a = analyse_scenario(scenario, continuous=continuous)
    written = None
    if plot is not None:
        plot_analysis(a, plot, title=f"{scenario}: {a.controller}")
        written = plot
    if json_out:
        from ._common import dumps
        d = a.to_dict()
        d["scenario"] = scenario
        typer.echo(dumps(d))
    else:
        _print(scenario, a)
    if written is not None and not json_out:
        typer.echo(f"wrote {written}", err=True)


def _f(x, fmt="{:.6g}", inf="inf"):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return inf
    return fmt.format(x)


def _print(scenario: str, a) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    con = Console()
    kind = "continuous time" if a.dt == 0 else f"discrete time, dt = {a.dt:g} s (exact ZOH)"
    con.print(f"[bold]{escape(scenario)}[/bold]: {escape(a.controller)}, {kind}: "
              f"{'[green]stable[/green]' if a.stable else '[red]UNSTABLE[/red]'}")
    con.print(escape(a.linearisation.description))
    t = Table(title="margins (loop broken at the torque input)")
    t.add_column("margin")
    t.add_column("value", justify="right")
    t.add_column("at rad/s", justify="right")
    gm_db = a.gain_margin_db if math.isfinite(a.gain_margin) else math.inf
    t.add_row("gain margin (x, dB)", f"{_f(a.gain_margin)} ({_f(gm_db, '{:.4g}')} dB)",
              _f(a.gain_margin_frequency))
    t.add_row("lower gain margin (x)", _f(a.lower_gain_margin), _f(a.lower_gain_margin_frequency))
    t.add_row("phase margin (deg)", _f(a.phase_margin_deg), _f(a.phase_margin_frequency))
    t.add_row("min |1 + L|", _f(a.stability_margin), _f(a.stability_margin_frequency))
    con.print(t)
    m = Table(title="flexible modes: open loop -> closed loop")
    for c in ("mode", "omega rad/s", "zeta", "omega CL rad/s", "zeta CL"):
        m.add_column(c, justify="right")
    for md in a.modes:
        m.add_row(str(md.mode), _f(md.open_loop_frequency), _f(md.open_loop_damping, "{:.4g}"),
                  _f(md.closed_loop_frequency), _f(md.closed_loop_damping, "{:.4g}"))
    con.print(m)
    p = Table(title="closed-loop poles (s = log(z) / dt)" if a.dt else "closed-loop poles")
    for c in ("pole", "omega rad/s", "zeta"):
        p.add_column(c, justify="right")
    order = sorted(range(len(a.poles_s)), key=lambda i: (abs(a.poles_s[i]), a.poles_s[i].imag))
    for i in order:
        z, s = a.poles[i], a.poles_s[i]
        if s.imag < -1e-12 * max(abs(s), 1.0):
            continue                          # one of each conjugate pair
        w = abs(s)
        zs = f"{z.real:.10g}" + (f" {z.imag:+.6g}j" if abs(z.imag) > 0 else "")
        p.add_row(zs, _f(w), _f(-s.real / w if w > 0 else math.nan, "{:.4g}"))
    con.print(p)
    for n in a.notes:
        con.print(escape(f"note: {n}"))
