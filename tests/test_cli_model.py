"""Tests of ``flexslew model`` (flexslew.cli.model). Truth: the library's own plant objects,
which tests/test_model.py checks against independent solutions."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from flexslew.appendage import from_appendages, paper_appendage
from flexslew.cli import app
from flexslew.model import FlexibleSpacecraft

runner = CliRunner()


def _json(*args):
    res = runner.invoke(app, ["model", "--json", *args])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_json_keys_and_values():
    d = _json()
    assert {"J", "coupling", "frequencies", "damping", "unconstrained_frequencies"} <= set(d)
    sc = FlexibleSpacecraft.paper()
    assert d["plant"] == "paper" and d["J"] == sc.J
    assert np.allclose(d["coupling"], sc.coupling) and np.allclose(d["frequencies"],
                                                                   sc.frequencies)
    assert np.allclose(d["damping"], 0.004)
    assert np.allclose(d["unconstrained_frequencies"], sc.unconstrained_modes()[0])
    assert np.isclose(d["nominal_input_gain"], sc.nominal_input_gain())
    assert len(d["participation"]) == 5


def test_modes_option():
    d = _json("--modes", "2")
    assert len(d["coupling"]) == len(d["unconstrained_frequencies"]) == 2


def test_appendages_plant():
    d = _json("--plant", "appendages", "--functions", "8")
    sc = from_appendages(*paper_appendage(), n_functions=8, n_modes=5, damping=0.004)
    assert d["plant"] == "appendages"
    assert np.allclose(d["frequencies"], sc.frequencies)
    assert np.allclose(d["unconstrained_frequencies"], sc.unconstrained_modes()[0])


def test_table_output():
    res = runner.invoke(app, ["model"], env={"COLUMNS": "160"})
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "J = 29.9860 kg m²" in out
    sc = FlexibleSpacecraft.paper()
    wu = sc.unconstrained_modes()[0]
    for i in range(5):
        assert f"{sc.frequencies[i]:.4f}" in out and f"{wu[i]:.4f}" in out
        assert f"{sc.coupling[i]:.5f}" in out


@pytest.mark.parametrize("args, hint", [(["--modes", "0"], "--modes"),
                                        (["--plant", "beam"], "--plant"),
                                        (["--functions", "0"], "--functions")])
def test_bad_options_exit_2(args, hint):
    res = runner.invoke(app, ["model", *args])
    assert res.exit_code == 2
    assert hint in res.output


def test_model_error_through_entry_point():
    # The console script prints "error: <message>" and exits 2 for a library error.
    res = subprocess.run([sys.executable, "-c", "from flexslew.cli import main; main()",
                          "model", "--modes", "6"], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.startswith("error: --modes 6")
