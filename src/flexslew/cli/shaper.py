"""``flexslew shaper``: design, analyse and realise an input shaper."""

from __future__ import annotations

from typing import List, Optional

import typer


def register(app: typer.Typer) -> None:
    app.command("shaper")(shaper)


def shaper(
    modes: Optional[List[str]] = typer.Argument(
        None, metavar="MODE...", help="TYPE:OMEGA[:ZETA], OMEGA in rad/s, e.g. "
        "zvdd:3.161:0.004, or robust:OMEGA[:ZETA] (the shortest design covering OMEGA "
        "(1 +- --freq-error)). Several are convolved. Omitted: the shaper of the --plant "
        "scenario file."),
    plant: str = typer.Option("paper", "--plant", metavar="paper|appendages|FILE",
                              help="The plant whose modes the residual table shows: paper, "
                                   "appendages, or a scenario / [plant]-only TOML file."),
    freq_error: float = typer.Option(0.1, "--freq-error", help="Relative frequency error the "
                                     "robust:OMEGA designs must cover (0 <= e < 1)."),
    vtol: float = typer.Option(0.05, "--vtol",
                               help="Vibration tolerance (ratio, 0 < vtol < 1): EI designs and "
                                    "the insensitivity band."),
    dt: Optional[float] = typer.Option(None, "--dt", help="Controller sample period, s: also "
                                       "print the on-grid realisation and what naive rounding "
                                       "leaves."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
    plot: Optional[str] = typer.Option(None, "--plot", metavar="FILE",
                                       help="Write the frequency-domain figure of the "
                                            "convolved shaper: V [%] over absolute frequency "
                                            "(rad/s), each design mode's band V <= vtol and "
                                            "the plant's modes marked."),
):
    """Print the convolved impulses, the duration, the residual vibration at each given mode
    and at the modes of `flexslew model`, and the insensitivity band at each given mode.

    Example (the paper's shaper): flexslew shaper zvdd:3.161:0.004 zv:16.954:0.004
    """
    from flexslew.errors import ShaperError
    from flexslew.scenario import parse_specs
    from flexslew.shaping import insensitivity

    from ._common import dumps, load_plant

    def parse(spec, vtol):
        return parse_specs(spec, vtol=vtol, freq_error=freq_error)

    plot_dir = None
    if plot is not None:     # the figure's path is checked before the work, not after it
        plot_dir, plot_name = _plot_target(plot)
    from flexslew.scenario import MIN_VTOL
    if not MIN_VTOL <= vtol < 1.0:
        raise ShaperError(f"--vtol = {vtol}: must satisfy 0 < vtol < 1 (a residual-vibration "
                          f"ratio; 0.05 is 5 %), at least {MIN_VTOL:g}")
    if not 0.0 <= freq_error < 1.0:
        raise ShaperError(f"--freq-error = {freq_error}: must be in [0, 1) (a relative "
                          f"frequency error; 0.1 is +-10 %)")
    sc, plant_title, scen = load_plant(plant)
    if not modes:
        specs = scen.shaper_specs if scen is not None else []
        if not specs:
            raise ShaperError("MODE...: give at least one TYPE:OMEGA[:ZETA] (or --plant a "
                              "scenario file whose [shaper] has modes)")
        modes = specs
    factors = []
    for m in modes:
        try:
            factors.append(parse(m, vtol=vtol))
        except ShaperError as exc:
            if repr(m) in str(exc) or m in str(exc):
                raise
            raise ShaperError(f"MODE {m!r}: {exc}") from None
    keys = [_key(m) for m in modes]
    sh = parse(modes, vtol=vtol)

    design = {}
    bands = {}
    for key, f in zip(keys, factors):
        for om, ze in f.modes:
            design[key] = sh.residual_vibration(om, ze)
            try:
                bands[key] = insensitivity(sh, om, ze, vtol)
            except ShaperError:
                bands[key] = (float("nan"), float("nan"))
    model = {f"mode_{i + 1}": sh.residual_vibration(om, ze)
             for i, (om, ze) in enumerate(zip(sc.frequencies, sc.damping))}
    wu = sc.unconstrained_modes()[0]
    free = {f"mode_{i + 1}": sh.residual_vibration(om, ze)
            for i, (om, ze) in enumerate(zip(wu, sc.damping))}
    data = {"modes": keys, "vtol": vtol, "plant": plant, "label": sh.label, "times": sh.times,
            "amplitudes": sh.amplitudes, "duration": sh.duration,
            "residual": {"design": design, "model": model, "model_unconstrained": free},
            "insensitivity": {k: list(v) for k, v in bands.items()}}
    grid = None
    if dt is not None:
        if not (dt == dt and 0.0 < dt < float("inf")):
            raise ShaperError(f"--dt {dt}: must be a positive, finite sample period in s "
                              f"(e.g. 0.001)")
        from flexslew.engine import MAX_STEPS
        if sh.duration / dt > MAX_STEPS:
            raise ShaperError(f"--dt {dt}: the shaper lasts {sh.duration / dt:.3g} samples at "
                              f"this period, more than a run may hold ({MAX_STEPS}); give a "
                              f"realistic sample period in s (e.g. 0.001)")
        try:
            g = sh.on_grid(dt)
        except ShaperError as exc:
            raise ShaperError(f"--dt {dt}: {exc}") from None
        grid = {"dt": dt, "indices": g.sample_indices(dt), "times": g.times,
                "amplitudes": g.amplitudes, "duration": g.duration,
                "residual": {k: g.residual_vibration(om, ze)
                             for k, f in zip(keys, factors) for om, ze in f.modes},
                "rounding_residual": {k: sh.rounded(dt).residual_vibration(om, ze)
                                      for k, f in zip(keys, factors) for om, ze in f.modes},
                "residual_model": {f"mode_{i + 1}": g.residual_vibration(om, ze)
                                   for i, (om, ze) in enumerate(zip(sc.frequencies,
                                                                    sc.damping))}}
        data["grid"] = grid
    if plot_dir is not None:
        from flexslew.errors import OutputError
        from flexslew.plotting import plot_shaper_frequency
        fig = plot_shaper_frequency(
            sh, bands={k: bands[k] for k in keys if k in bands},
            modes=[(f"mode {i + 1}", om, ze) for i, (om, ze) in
                   enumerate(zip(sc.frequencies, sc.damping))],
            free=[(f"free-free {i + 1}", om, ze) for i, (om, ze) in
                  enumerate(zip(wu, sc.damping))],
            vtol=vtol, title=f"{' * '.join(keys)} on {plant_title}")
        try:
            plot_dir.write_figure(plot_name, fig)
        except OutputError as exc:
            raise OutputError(f"--plot {plot}: {exc}") from None
        data["plot"] = plot

    if json_out:
        typer.echo(dumps(data))
        return

    from rich.console import Console
    from rich.markup import escape   # units in brackets are text, not style tags
    from rich.table import Table

    con = Console()
    if not con.is_terminal:
        con = Console(width=120)
    def sec(x):         # fixed point for a shaper's seconds; a 1e300 s one in e-notation
        return f"{x:.6f}" if abs(x) < 1e6 else f"{x:.6g}"

    con.print(f"shaper {' * '.join(keys)}: {sh.n_impulses} impulses, "
              f"duration {sec(sh.duration)} s")
    t = Table(title="Impulses")
    for col in ("k", "t [s]", "A"):
        t.add_column(escape(col), justify="right")
    for i, (ti, ai) in enumerate(zip(sh.times, sh.amplitudes)):
        t.add_row(str(i), sec(ti), f"{ai:.6f}")
    con.print(t)

    r = Table(title=f"Residual vibration V (vtol = {100 * vtol:g} %)")
    for col in ("mode", "ω [rad/s]", "ζ", "V [%]", "band V ≤ vtol [rad/s]", "width/ω [%]",
                "note"):
        r.add_column(escape(col), justify="right")
    for key, f in zip(keys, factors):
        for om, ze in f.modes:
            lo, hi = bands[key]
            r.add_row(key, f"{om:.4f}", f"{ze:g}", f"{100 * design[key]:.3g}",
                      f"{lo:.4f} – {hi:.4f}", f"{100 * (hi - lo) / om:.2f}", "design mode")
    for i, (om, ze) in enumerate(zip(sc.frequencies, sc.damping)):
        v = model[f"mode_{i + 1}"]
        r.add_row(f"plant mode {i + 1}", f"{om:.4f}", f"{ze:g}", f"{100 * v:.3g}", "", "",
                  "constrained: " + ("suppressed" if v <= vtol else "NOT suppressed"))
    for i, (om, ze) in enumerate(zip(wu, sc.damping)):
        v = free[f"mode_{i + 1}"]
        r.add_row(f"plant mode {i + 1}", f"{om:.4f}", f"{ze:g}", f"{100 * v:.3g}", "", "",
                  "free-free: " + ("suppressed" if v <= vtol else "NOT suppressed"))
    r.caption = (f"plant: {plant_title}; constrained = cantilever frequencies, free-free = "
                 f"unconstrained (what an unconstrained hub rings at)")
    con.print(r)
    if grid is not None:
        gt = Table(title=f"On the grid dt = {dt:g} s: {len(grid['times'])} impulses, duration "
                         f"{grid['duration']:.6f} s")
        for col in ("sample", "t [s]", "A"):
            gt.add_column(escape(col), justify="right")
        for k, ti, ai in zip(grid["indices"], grid["times"], grid["amplitudes"]):
            gt.add_row(str(int(k)), f"{ti:.6f}", f"{ai:.6f}")
        con.print(gt)
        rt = Table(title="Residual at the design modes on the grid")
        for col in ("mode", "on_grid V [%]", "naive rounding V [%]"):
            rt.add_column(escape(col), justify="right")
        for k in grid["residual"]:         # factors with a mode ("none" has none)
            rt.add_row(k, f"{100 * grid['residual'][k]:.3g}",
                       f"{100 * grid['rounding_residual'][k]:.3g}")
        con.print(rt)
    if plot:
        con.print(f"sensitivity figure written to {plot}")


def _plot_target(plot: str):
    """(OutputDir of the figure's directory, file name) for ``--plot FILE``, or OutputError:
    no file name, an unknown image format, a directory that cannot be created or written."""
    import os
    from pathlib import Path

    from flexslew._outdir import OutputDir
    from flexslew.errors import OutputError
    from flexslew.plotting import check_image_name

    p = Path(os.path.expanduser(plot)) if plot else Path()
    if not plot or plot.endswith(("/", os.sep)) or p.name in ("", ".", ".."):
        raise OutputError(f"--plot {plot!r}: give a file name, e.g. --plot sensitivity.png")
    try:
        is_dir = p.is_dir()
    except OSError as exc:
        raise OutputError(f"--plot {plot}: {exc.strerror or exc}; choose another path") from None
    if is_dir:
        raise OutputError(f"--plot {plot}: is a directory; give a file name, e.g. "
                          f"--plot {p / 'sensitivity.png'}")
    check_image_name(p.name, what=f"--plot {plot}")
    # the directory the user named is resolved (their own links are theirs to follow); the
    # file itself is written with OutputDir, which never writes through a link
    return OutputDir(Path(os.path.realpath(p.parent)), what="--plot directory"), p.name


def _key(spec: str) -> str:
    return spec.strip().lower()
