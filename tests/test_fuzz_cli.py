"""Fuzzing the command line in-process (src/flexslew/cli/).

Truth checked (docs/develop.md, "Errors"): whatever the arguments, ``flexslew`` ends with exit
status 0, or 2 with an error that names what was wrong (the option, the argument or the file),
never with a traceback and never with another status. The arguments are drawn for ``model``,
``shaper``, ``simulate`` and ``scenarios``: known flags with edge values (huge, tiny, negative,
NaN, inf, junk text), junk flags, and output paths that are missing, under a file, in /proc,
an existing file or directory. The runner invokes the app exactly as the console script does
(the error handling lives in the app's root command, shared by ``main()`` and ``CliRunner``).
``reproduce`` runs for a minute, so it is exercised by the targeted tests in
tests/test_cli_errors.py, not here.

Bounded: ``max_examples`` (300) and ``deadline`` (30 s per example) set, and a 300 s timeout;
the file runs in about 20 s.
"""

from __future__ import annotations

import os
from datetime import timedelta
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from flexslew.cli import app

FUZZ = settings(max_examples=300, deadline=timedelta(seconds=30),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

NUMBERS = st.sampled_from(["0", "-1", "1", "2", "5", "6", "100", "1e308", "1e-320", "-0.0",
                           "nan", "inf", "-inf", "0.05", "0.001", "1e-7", "3", "0.9999",
                           "99999999999999999999999", "9" * 5000, "0x10", "1_000", " 1", "1,5",
                           "abc", "", "--", "-", "true"])
JUNK = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
               max_size=12)
GOOD_SPECS = ["zvdd:3.161:0.004", "zv:16.954:0.004", "ei:3:0.004", "zv:3:0"]
SPECS = st.sampled_from(GOOD_SPECS * 6 + ["zvd:1e300:0",
                         "zv:3:1.5", "zv:-3", "zq:3", "zv", "zv:nan", "zv:inf:0", "ei3:0.1:0",
                         "zvd9:3:0", "zvd99:3:0", "mzv:3:0.004", "none", ":::", ""])


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    """A directory with a short scenario, a file, a directory and a planted symlink."""
    d = tmp_path_factory.mktemp("cli")
    (d / "short.toml").write_text('duration_s = 2.0\n[controller]\ntype = "vsofc"\n')
    (d / "bad.toml").write_text('[controller]\ntype = "vsofc"\nlamda = 1\n')
    (d / "afile").write_text("x")
    (d / "adir").mkdir()
    (d / "victim").write_text("sentinel")
    (d / "planted").mkdir()
    os.symlink(d / "victim", d / "planted" / "metrics.json")
    os.symlink(d / "victim", d / "planted" / "figure.png")
    here = os.getcwd()
    os.chdir(d / "adir")          # `simulate X --plot` without --out writes X.png here
    try:
        yield d
    finally:
        os.chdir(here)


def paths(d):
    """Output paths of every kind: new, existing dir, a file, under a file, /proc, planted."""
    return st.sampled_from([str(d / "new" / "out"), str(d / "adir"), str(d / "afile"),
                            str(d / "afile" / "sub"), "/proc/version", "/proc/self/nodir/x",
                            "/proc", str(d / "planted"), str(d / "adir" / "f.png"),
                            str(d / "adir" / "f.svg"), str(d / "adir" / "f.toml"),
                            str(d / "adir" / "noext"), str(d / "afile" / "f.png"),
                            "/proc/f.png", "/sys/f.png", ""])


def scenario_args(d):
    return st.sampled_from([str(d / "short.toml")] * 6 + [str(d / "bad.toml"), str(d / "missing.toml"),
                            str(d / "adir"), str(d / "afile"), "vsofc-sc-tanh", "no/such",
                            "/proc/self/status", "/dev/null", ""])


def options(pool: dict):
    """Some of the options of ``pool`` (flag: None or a value strategy), in any order."""
    def one(name):
        v = pool[name]
        return st.just([name]) if v is None else v.map(lambda x: [name, x])
    return st.lists(st.sampled_from(sorted(pool)), max_size=3, unique=True).flatmap(
        lambda names: st.tuples(*[one(n) for n in names]) if names else st.just(()))


def command(d):
    model = options({"--json": None, "--modes": NUMBERS, "--plant": st.sampled_from(
        ["paper", "appendages", "appendage", "", "x"]), "--functions": NUMBERS})
    shaper = st.tuples(st.lists(SPECS, min_size=1, max_size=3) | st.just([]), options(
        {"--vtol": NUMBERS, "--dt": NUMBERS, "--json": None, "--plot": paths(d),
         }))
    simulate = st.tuples(st.lists(scenario_args(d), min_size=1, max_size=1) | st.lists(
        scenario_args(d), max_size=2), options(
        {"--out": paths(d), "--json": None, "--plot": None,
         "--format": st.sampled_from(["csv", "parquet", "xml", ""]), "--seed": NUMBERS}))
    scen = st.sampled_from([["scenarios"], ["scenarios", "show"],
                            ["scenarios", "show", "pid-awc"],
                            ["scenarios", "show", "vsofc", "--resolved"],
                            ["scenarios", "show", "nosuch", "--resolved"],
                            ["scenarios", "show", str(d / "short.toml"), "--resolved"],
                            ["scenarios", "show", str(d / "bad.toml"), "--resolved"],
                            ["scenarios", "bogus"], ["--version"], [], ["--bogus"],
                            ["simulate", str(d / "short.toml"), "--bogus"],
                            ["shaper", "zv:3:0", "--bogus", "1"], ["model", "--modes"]])
    flat = lambda opts: [x for o in opts for x in o]  # noqa: E731
    return st.one_of(
        model.map(lambda o: ["model", *flat(o)]),
        shaper.map(lambda t: ["shaper", *t[0], *flat(t[1])]),
        shaper.map(lambda t: ["shaper", *t[0], *flat(t[1])]),
        simulate.map(lambda t: ["simulate", *t[0], *flat(t[1])]),
        simulate.map(lambda t: ["simulate", *t[0], *flat(t[1])]),
        scen, st.lists(JUNK, max_size=3).map(lambda j: ["simulate", *j]),
        st.lists(JUNK, max_size=3).map(lambda j: ["shaper", *j]))


def outcome(args):
    """(exit code, all output, exception) of ``flexslew ARGS`` in this process."""
    r = CliRunner().invoke(app, args)
    text = r.output          # stdout and stderr, as a terminal shows them
    exc = r.exception if not isinstance(r.exception, SystemExit) else None
    return r.exit_code, text, exc


def names_the_problem(text: str, args) -> bool:
    """An error names an option or argument given (or the missing one's name)."""
    words = [a for a in args if a.startswith("-")] + [a for a in args if a]
    words += [repr(a)[1:-1] for a in args if a]
    words += ["SCENARIO", "scenario", "MODE", "NAME", "COMMAND", "No such command", "Missing argument"]
    flat = re.sub(r"\s+", " ", text.replace("│", " "))
    return any(w in text or w in flat for w in words)


@pytest.mark.timeout(300)
@FUZZ
@given(data=st.data())
def test_cli_exits_0_or_2_and_names_the_problem(place, data):
    args = data.draw(command(place))
    code, text, exc = outcome(args)
    assert exc is None, f"flexslew {args!r}: {type(exc).__name__}: {exc}"
    assert "Traceback" not in text, text
    assert code in (0, 2), f"flexslew {args!r}: exit {code}\n{text}"
    if code == 2 and args == []:
        assert "Usage:" in text          # bare `flexslew`: the help, status 2 (Click's)
    elif code == 2:
        assert re.search(r"error", text, re.I), text
        assert names_the_problem(text, args), f"flexslew {args!r}:\n{text}"
    # the planted links are never followed: the victim keeps its content
    assert (place / "victim").read_text() == "sentinel"
