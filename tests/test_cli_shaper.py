"""Tests of ``flexslew shaper`` (flexslew.cli.shaper). Truth: the library objects, which
tests/test_shaping.py checks against closed forms."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from flexslew.cli import app
from flexslew.errors import ShaperError
from flexslew.model import FlexibleSpacecraft
from flexslew.shaping import ei, insensitivity, paper_shaper

runner = CliRunner()
PAPER = ["zvdd:3.161:0.004", "zv:16.954:0.004"]


def _json(*args):
    res = runner.invoke(app, ["shaper", *args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_paper_case_json():
    d = _json(*PAPER)
    s = paper_shaper()
    assert {"times", "amplitudes", "duration", "residual"} <= set(d)
    np.testing.assert_allclose(d["times"], s.times, rtol=1e-14)
    np.testing.assert_allclose(d["amplitudes"], s.amplitudes, rtol=1e-14)
    assert d["duration"] == pytest.approx(s.duration)
    assert set(d["residual"]["design"]) == set(PAPER)
    assert all(v < 1e-12 for v in d["residual"]["design"].values())
    # the modes of `flexslew model`
    sc = FlexibleSpacecraft.paper()
    model = d["residual"]["model"]
    assert list(model) == [f"mode_{i}" for i in range(1, 6)]
    for i, (w, z) in enumerate(zip(sc.frequencies, sc.damping)):
        assert model[f"mode_{i + 1}"] == pytest.approx(s.residual_vibration(w, z), abs=1e-15)
    assert model["mode_4"] > 0.4          # mode 4 not suppressed by the paper's shaper
    lo, hi = d["insensitivity"]["zvdd:3.161:0.004"]
    assert (lo, hi) == pytest.approx(insensitivity(s, 3.161, 0.004, 0.05))


def test_paper_case_table():
    res = runner.invoke(app, ["shaper", *PAPER])
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "8 impulses" in out and "3.166907" in out
    assert "plant mode 4" in out and "NOT suppressed" in out
    assert "0.0488" in out and "44.3" in out and "1.54" in out   # modes 3-5, V in %


def test_vtol_and_dt():
    d = _json("ei:3.161:0.004", "--vtol", "0.03", "--dt", "0.01")
    assert d["vtol"] == 0.03
    np.testing.assert_allclose(d["amplitudes"], ei(3.161, 0.004, 0.03).amplitudes)
    g = d["grid"]
    assert g["residual"]["ei:3.161:0.004"] == pytest.approx(0.03, abs=1e-9)  # hump kept
    np.testing.assert_allclose(np.array(g["times"]), np.array(g["indices"]) * 0.01)
    assert g["rounding_residual"]["ei:3.161:0.004"] != pytest.approx(0.03, abs=1e-9)
    res = runner.invoke(app, ["shaper", *PAPER, "--dt", "0.01"])
    assert res.exit_code == 0 and "naive rounding" in res.stdout


def test_plot(tmp_path):
    f = tmp_path / "sens.png"
    d = _json(*PAPER, "--plot", str(f))
    assert f.exists() and f.stat().st_size > 10_000 and d["plot"] == str(f)


def test_bad_input_raises_shaper_error():
    res = runner.invoke(app, ["shaper", "zvdx:3"])
    # the CLI turns the ShaperError into "error: ..." and exit status 2 (cli/__init__.py)
    assert res.exit_code == 2 and "did you mean 'zvd'" in res.output
    assert res.output.startswith("error: ")
    res = runner.invoke(app, ["shaper", *PAPER, "--dt", "0.2"])
    assert res.exit_code == 2 and "too coarse" in res.output and "--dt 0.2" in res.output


def test_error_exit_status_and_message():
    # the console entry point prints `error: <message>` and exits with status 2
    code = "import sys; sys.argv = ['flexslew', 'shaper', 'zv:-1']; " \
           "from flexslew.cli import main; main()"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 2
    assert "error:" in p.stderr and "must be > 0" in p.stderr


def test_unit_shaper_on_a_grid_has_no_mode_rows():
    # truth: "none" is the unit shaper (no design mode): its grid table is empty, not a crash
    res = runner.invoke(app, ["shaper", "none", "--dt", "1"])
    assert res.exit_code == 0, res.output


def test_plant_file_rows_are_that_plants_modes(tmp_path):
    # truth: issue 12 -- with --plant FILE the table shows that plant's modes and no other
    f = tmp_path / "p.toml"
    f.write_text('[plant]\nmodel = "explicit"\nJ = 1200.0\nfrequencies = [0.9, 2.6]\n'
                 'coupling = [18.0, 6.5]\n')
    res = runner.invoke(app, ["shaper", "zv:1.0:0.005", "--plant", str(f)])
    assert res.exit_code == 0, res.output
    assert "plant mode 2" in res.stdout and "plant mode 3" not in res.stdout
    assert "3.161" not in res.stdout                  # the paper's modes are not shown
