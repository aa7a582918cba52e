"""The ``flexslew`` command line. One module per command group, each thin: parse, call the
library, print. Heavy imports happen inside the commands so that ``flexslew --version`` is fast.
"""

from __future__ import annotations

import importlib
import os

import typer
from typer.core import TyperGroup


def _passthrough() -> tuple:
    """Click's own control-flow exceptions (usage errors, exit, abort), from Click and from
    the Click that newer Typer versions vendor (``typer._click``): these keep their meaning."""
    out = [typer.Exit, typer.Abort]
    mods = []
    try:
        import click
        mods.append(click)
    except ImportError:  # pragma: no cover - Typer without Click
        pass
    try:
        from typer import _click
        mods.append(_click)
    except ImportError:
        pass
    for m in mods:
        ex = m.exceptions
        out += [getattr(ex, n) for n in ("ClickException", "Exit", "Abort") if hasattr(ex, n)]
    return tuple(out)


_PASSTHROUGH = _passthrough()

class _Root(TyperGroup):
    """The root command: the one place where errors become what the user sees.

    Shared by the console script (:func:`main`) and by ``CliRunner.invoke(app, ...)``, so that
    tests see exactly what users see:

    * a :class:`~flexslew.errors.FlexslewError` (bad input: a scenario, an option, an output
      path) prints ``error: <message>`` on stderr and exits with status 2;
    * any other exception is a bug in flexslew: it prints one line, ``error: internal error
      (TYPE: message); please report it ...``, and exits with status 1 (set
      ``FLEXSLEW_TRACEBACK=1`` to get the traceback instead). The test suites
      (tests/test_fuzz_cli.py) count status 1 as a defect, so the guard hides nothing there.

    Click's own usage errors (unknown option, bad integer) keep Click's message and status 2.
    """

    def invoke(self, ctx):
        from flexslew.errors import FlexslewError
        try:
            return super().invoke(ctx)
        except FlexslewError as exc:
            typer.secho(f"error: {exc}", err=True, fg="red")
            raise typer.Exit(2) from None
        except _PASSTHROUGH:
            raise
        except Exception as exc:
            if os.environ.get("FLEXSLEW_TRACEBACK"):
                raise
            msg = " ".join(str(exc).split())
            msg = msg if len(msg) <= 200 else msg[:197] + "..."
            typer.secho(f"error: internal error ({type(exc).__name__}: {msg}); please report "
                        f"it with the command line (FLEXSLEW_TRACEBACK=1 shows the traceback)",
                        err=True, fg="red")
            raise typer.Exit(1) from None


app = typer.Typer(
    cls=_Root,
    name="flexslew",
    help="Attitude-slew control of flexible spacecraft: input shaping + sliding-mode control.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help text is text: Rich markup would eat "[plant]", "[rad/s]" (read as style tags)
    rich_markup_mode=None,
)

#: Command modules; each defines ``register(app)``.
_COMMAND_MODULES = ("model", "shaper", "simulate", "scenarios", "reproduce", "campaign",
                    "report", "analyse", "explore")


def _version(value: bool):
    if value:
        from flexslew import __version__
        typer.echo(f"flexslew {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")):
    """flexslew: reproduce Hu (2008) and go beyond it."""


for _name in _COMMAND_MODULES:
    try:
        _mod = importlib.import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as _exc:  # a command group not built yet
        if _exc.name != f"{__name__}.{_name}":
            raise
        continue
    _mod.register(app)


def main():  # console-script entry point
    """``flexslew``: errors are handled by the root command (:class:`_Root`); this guard only
    covers what happens before it runs (importing a command module).

    Every command's process ends without the garbage collector walking what it imported
    (NumPy, SciPy, Numba, ...): ``gc.freeze`` is registered with ``atexit`` first, as the
    campaign command already did for itself (``cli/campaign.py``, ``_no_collection_at_exit``,
    which this same hook satisfies); reference counting still frees what it frees, every
    file is closed by then, and the operating system takes back the rest.
    """
    from flexslew.errors import FlexslewError

    from .campaign import _no_collection_at_exit
    _no_collection_at_exit()
    try:
        app()
    except FlexslewError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise SystemExit(2)
