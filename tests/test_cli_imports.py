"""Start-up cost of the command line: a command imports only what it uses (issue 13).

Truth: ``sys.modules`` of a fresh interpreter after the command ran (each command in its own
subprocess, so nothing imported by the test process or another test can leak in). Speed itself
is measured in benchmarks/, never asserted here; what is asserted is which libraries a command
loads, so that a top-level import added somewhere cannot silently bring back their cost.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import flexslew

SRC = Path(flexslew.__file__).resolve().parent.parent

#: Libraries that cost 0.1-0.5 s each to import and that only some commands use.
NUMERIC = {"numpy", "scipy", "numba", "llvmlite"}
HEAVY = {"dask", "distributed", "pyarrow", "matplotlib", "bokeh", "pandas", "tornado",
         "control", "PIL"}

PROBE = r"""
import json, sys
argv = json.loads(sys.argv[1])
if argv is None:
    import flexslew
else:
    sys.argv = ["flexslew", *argv]
    from flexslew.cli import main
    try:
        main()
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
sys.stdout.flush()
print("\nMODULES " + json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


def _modules(argv, tmp_path) -> set:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])]))
    p = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv)], env=env,
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("MODULES ")][-1]
    return set(json.loads(line[len("MODULES "):]))


@pytest.mark.parametrize("argv", [None, ["--help"], ["--version"]],
                         ids=["import flexslew", "--help", "--version"])
def test_package_and_help_import_no_numerical_library(argv, tmp_path):
    # the public names are loaded on first use (flexslew/__init__.py, PEP 562)
    got = _modules(argv, tmp_path)
    assert not got & (NUMERIC | HEAVY), sorted(got & (NUMERIC | HEAVY))


@pytest.mark.parametrize("argv", [["campaign", "--help"], ["simulate", "--help"],
                                  ["scenarios"]])
def test_help_of_a_command_imports_nothing_heavy(argv, tmp_path):
    got = _modules(argv, tmp_path)
    assert not got & ({"numba"} | HEAVY), sorted(got & ({"numba"} | HEAVY))


def test_simulate_imports_no_campaign_report_or_plot_library(tmp_path):
    # `flexslew simulate` (metrics on stdout) needs the engine (numba, scipy) but neither
    # Dask, Parquet (pyarrow, and pandas through it), matplotlib nor bokeh
    got = _modules(["simulate", "vsofc-sc-is", "--json"], tmp_path)
    assert {"numba", "numpy"} <= got           # the probe did run the engine
    assert not got & HEAVY, sorted(got & HEAVY)


def test_public_names_resolve_to_their_defining_objects():
    # Truth: each name's own module. Lazy loading must give the very same objects.
    import importlib
    for name in flexslew.__all__:
        if name == "__version__":
            continue
        obj = getattr(flexslew, name)
        mod = importlib.import_module(f"flexslew.{flexslew._LAZY[name]}")
        assert obj is getattr(mod, name), name
    ns = {}
    exec("from flexslew import *", ns)
    assert set(flexslew.__all__) <= set(ns)
    assert set(flexslew.__all__) <= set(dir(flexslew))
    assert flexslew.engine is importlib.import_module("flexslew.engine")   # a submodule
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        flexslew.no_such_name  # noqa: B018
    from flexslew import simulate, FlexibleSpacecraft  # noqa: F401  (the usual spelling)


def test_three_axis_kind_check_loads_no_three_axis_engine(tmp_path):
    # the campaign command first asks whether the file is a three-axis scenario; that must not
    # load the three-axis engine, controllers and builders (flexslew/three_axis/__init__.py,
    # PEP 562). Truth: sys.modules of a fresh interpreter.
    code = ("import json, sys\n"
            "from flexslew.three_axis.scenario import is_three_axis\n"
            "print(json.dumps([is_three_axis('vsofc-sc-is'), "
            "is_three_axis('skew60-vsofc-sc-scurve'), sorted(m for m in sys.modules "
            "if m.startswith('flexslew.three_axis.'))]))\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])]))
    p = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    single, three, loaded = json.loads(p.stdout.splitlines()[-1])
    assert (single, three) == (False, True)
    assert loaded == ["flexslew.three_axis.scenario"], loaded


def test_three_axis_public_names_resolve_to_their_defining_objects():
    import importlib

    import flexslew.three_axis as t3
    for name in t3.__all__:
        mod = importlib.import_module(f"flexslew.three_axis.{t3._LAZY[name]}")
        assert getattr(t3, name) is getattr(mod, name), name
    assert set(t3.__all__) == set(t3._LAZY)
    ns = {}
    exec("from flexslew.three_axis import *", ns)
    assert set(t3.__all__) <= set(ns)
    assert t3.campaign is importlib.import_module("flexslew.three_axis.campaign")
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        t3.no_such_name  # noqa: B018
