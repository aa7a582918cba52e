"""``flexslew simulate SCENARIO``: run one scenario, print its metrics, write its files."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)


def simulate(
    scenario: str = typer.Argument(..., metavar="SCENARIO",
                                   help="A shipped scenario name (see `flexslew scenarios`) or a "
                                        "path to a .toml file."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR",
                                       help="Write DIR/timeseries.csv, DIR/metrics.json and "
                                            "DIR/scenario.toml (the resolved scenario: "
                                            "`flexslew simulate DIR/scenario.toml` repeats the "
                                            "run exactly)."),
    json_out: bool = typer.Option(False, "--json", help="Print the metrics as JSON (the keys "
                                                        "of SimResult.metrics(), and with a "
                                                        "[command] or [metrics] table the "
                                                        "mission metrics too)."),
    plot: bool = typer.Option(False, "--plot", help="Also write the figure in the paper's "
                                                    "layout: DIR/figure.png, or SCENARIO.png in "
                                                    "the current directory without --out."),
    fmt: str = typer.Option("csv", "--format", help="Time-series file format: csv or parquet."),
):
    """Simulate one slew and print its metrics.

    Example: flexslew simulate vsofc-sc-is-tanh --out runs/tanh --plot
    """
    from flexslew._outdir import OutputDir
    from flexslew.errors import ScenarioError
    from flexslew.report import metrics_json
    from flexslew.scenario import load_scenario

    if fmt not in ("csv", "parquet"):
        raise ScenarioError(f"--format {fmt!r}: must be 'csv' or 'parquet'")
    from flexslew.three_axis.scenario import is_three_axis
    if is_three_axis(scenario):          # kind = "three-axis": the three-axis engine
        _simulate_three_axis(scenario, out, json_out)
        return
    sc = load_scenario(scenario)
    # the output directory is checked (created, opened) before the run, not after it
    od = OutputDir(out, what="--out") if out is not None else None
    spec = sc.build()
    from flexslew.tuning import check
    before = check(spec)        # for the run's own command, through its command_mode
    for w in before:            # before the run: a configuration that cannot work as intended
        typer.secho(f"warning: {w}", err=True, fg="yellow")
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = spec.simulate()
    for w in caught:            # a short run, ...; the engine's torque check was said above
        if str(w.message) not in before:
            typer.secho(f"warning: {w.message}", err=True, fg="yellow")
    # with a [command] or [metrics]: the ten against the manoeuvre's hold, and the mission
    # metrics the table's parameters make computable (docs/metrics.md)
    metrics = (sc.metric_values(result) if spec.command is not None or sc.metrics
               else result.metrics())
    written = []
    if od is not None:
        written.append(od.write_bytes(f"timeseries.{fmt}", columns_bytes(
            appendage_columns(result, result.to_columns()), fmt)))
        written.append(od.write_text("metrics.json", metrics_json(metrics)))
        if sc.command is not None and sc.command.type == "profile":
            # the profile's samples beside the resolved file, which names them: it repeats
            # the run from DIR alone (the original CSV may not be under DIR)
            written.append(od.write_text("profile.csv", spec.command.csv_text()))
            written.append(od.write_text("scenario.toml",
                                         sc.resolved_toml(profile_file="profile.csv")))
        else:
            written.append(od.write_text("scenario.toml", sc.resolved_toml()))
    if plot:
        from flexslew.plotting import plot_result
        fig = plot_result(result, title=f"{sc.name}: {sc.description}" if sc.description
                          else sc.name)
        if od is not None:
            written.append(od.write_figure("figure.png", fig, dpi=_dpi()))
        else:
            here = OutputDir(".", create=False, what="the current directory")
            written.append(here.write_figure(f"{sc.name or 'scenario'}.png", fig, dpi=_dpi()))
    if json_out:
        typer.echo(metrics_json(metrics), nl=False)
    else:
        print_metrics(sc, metrics)
        if result.appendage_command is not None:
            print_appendage(result)
    if written and not json_out:
        typer.echo("wrote " + ", ".join(str(p) for p in written), err=True)


def _simulate_three_axis(scenario, out, json_out):
    """A three-axis scenario (``kind = "three-axis"``, docs/three_axis.md): its metrics, and with
    ``--out`` its metrics.json, resolved scenario.toml and three_axis.png."""
    from flexslew.cli._common import dumps
    from flexslew.three_axis.scenario import run_file
    metrics = run_file(scenario, out)
    if json_out:
        typer.echo(dumps(metrics))
    else:
        for k, v in metrics.items():
            typer.echo(f"{k:32s} {v:.6g}" if isinstance(v, float) else f"{k:32s} {v}")
    if out is not None and not json_out:
        typer.echo(f"wrote {out}/metrics.json, scenario.toml, three_axis.png", err=True)


def _dpi():
    from flexslew.plotting import DEFAULT_DPI
    return DEFAULT_DPI


def columns_bytes(cols: dict, fmt: str) -> bytes:
    """Columns (equal-length 1-D arrays) as CSV (round-trip precision) or Parquet bytes."""
    import numpy as np
    import pyarrow as pa

    table = pa.table({k: np.asarray(v, dtype=float) for k, v in cols.items()})
    sink = pa.BufferOutputStream()
    if fmt == "parquet":
        import pyarrow.parquet as pq
        pq.write_table(table, sink)
    else:
        import pyarrow.csv as pacsv
        pacsv.write_csv(table, sink)
    return sink.getvalue().to_pybytes()


def write_columns(cols: dict, path: Path) -> None:
    """Columns to ``path`` (CSV, or Parquet for a ``.parquet`` suffix), through OutputDir."""
    from flexslew._outdir import OutputDir
    path = Path(path)
    fmt = "parquet" if path.suffix == ".parquet" else "csv"
    OutputDir(path.parent, what="output").write_bytes(path.name, columns_bytes(cols, fmt))


def print_metrics(sc, metrics: dict) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    # the scenario's own text, shown as text (Rich would read "[...]" in it as markup)
    t = Table(title=escape(sc.name or "scenario"),
              caption=escape(sc.description) if sc.description else None)
    t.add_column("metric")
    t.add_column("value", justify="right")
    for k, v in metrics.items():
        t.add_row(k, "never" if (k == "settling_time_s" and v != v) else f"{v:.6g}")
    Console().print(t)


def appendage_summary(result) -> list[dict]:
    """Per patch pair of an ``[active]`` run: peak |command| against its limit, V, and the
    share of the samples at the limit."""
    import numpy as np

    u = np.asarray(result.appendage_command)
    lim = result.active.io.limits
    return [{"patch": j + 1, "peak_V": float(np.max(np.abs(u[:, j]))), "limit_V": float(lim[j]),
             "at_limit_fraction": float(np.mean(np.abs(u[:, j]) >= lim[j] * (1 - 1e-12)))}
            for j in range(u.shape[1])]


def appendage_columns(result, cols: dict) -> dict:
    """``cols`` plus, for an ``[active]`` run, ``patch_J_V`` (applied command of patch pair J)
    and ``appendage_y_K`` (sensor K: patch J's strain is 2J - 1, its strain rate 2J)."""
    if result.appendage_command is None:
        return cols
    cols = dict(cols)
    for j in range(result.appendage_command.shape[1]):
        cols[f"patch_{j + 1}_V"] = result.appendage_command[:, j]
    for k in range(result.appendage_output.shape[1]):
        cols[f"appendage_y_{k + 1}"] = result.appendage_output[:, k]
    return cols


def print_appendage(result) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape("appendage patch pairs ([active])"))
    for c in ("patch", "peak |V|", "limit V", "peak / limit", "time at limit"):
        t.add_column(c, justify="right")
    for r in appendage_summary(result):
        t.add_row(str(r["patch"]), f"{r['peak_V']:.4g}", f"{r['limit_V']:.4g}",
                  f"{r['peak_V'] / r['limit_V']:.3f}", f"{100 * r['at_limit_fraction']:.2f} %")
    Console().print(t)
