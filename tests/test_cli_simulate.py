"""``flexslew simulate`` and ``flexslew scenarios`` (src/flexslew/cli/simulate.py, scenarios.py)."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from flexslew.cli import app
from flexslew.metrics import METRIC_KEYS
from flexslew.scenario import PAPER_CASES, load_scenario, shipped_text

runner = CliRunner()
FLEXSLEW = Path(sys.executable).with_name("flexslew")


def invoke(*args):
    r = runner.invoke(app, list(args), catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r


def test_simulate_writes_files_and_json(tmp_path):
    # truth: the JSON keys are the metrics() keys; the CSV columns are to_columns()
    out = tmp_path / "run"
    r = invoke("simulate", "vsofc-sc-is", "--out", str(out), "--json")
    metrics = json.loads(r.stdout)
    assert tuple(metrics) == METRIC_KEYS
    assert json.loads((out / "metrics.json").read_text()) == metrics
    table = pacsv.read_csv(out / "timeseries.csv")
    result = load_scenario("vsofc-sc-is").simulate()
    cols = result.to_columns()
    assert table.column_names == list(cols)
    assert table.num_rows == result.t.size
    # CSV keeps full precision: the columns are the series, bit for bit
    for k in ("t", "theta", "torque", "energy", "q_1"):
        assert np.array_equal(table[k].to_numpy(), cols[k]), k


def test_resolved_scenario_reproduces_metrics_exactly(tmp_path):
    # truth: the resolved file fixes every input, so the second run is the same run
    a, b = tmp_path / "a", tmp_path / "b"
    invoke("simulate", "pid-awc-is", "--out", str(a), "--json")
    invoke("simulate", str(a / "scenario.toml"), "--out", str(b), "--json")
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    assert tomllib.loads((a / "scenario.toml").read_text()) == \
        tomllib.loads((b / "scenario.toml").read_text())


def test_simulate_table_plot_and_parquet(tmp_path, monkeypatch):
    p = tmp_path / "short.toml"
    p.write_text('duration_s = 5.0\n[controller]\ntype = "vsofc"\nswitching = "tanh"\n')
    out = tmp_path / "o"
    r = invoke("simulate", str(p), "--out", str(out), "--plot", "--format", "parquet")
    assert "settling_time_s" in r.stdout and "peak_energy" in r.stdout
    assert (out / "figure.png").stat().st_size > 1000
    t = pq.read_table(out / "timeseries.parquet")
    assert t.num_rows == 5001
    monkeypatch.chdir(tmp_path)
    invoke("simulate", str(p), "--plot")
    assert (tmp_path / "short.png").exists()


def test_bad_scenario_exits_2_with_the_message(tmp_path):
    # truth: docs/develop.md, "The CLI prints `error: <message>` and exits with status 2"
    p = tmp_path / "bad.toml"
    p.write_text('[controller]\ntype = "vsofc"\nlamda = 0.5\n')
    r = subprocess.run([str(FLEXSLEW), "simulate", str(p)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith("error: ")
    assert str(p) in r.stderr and "controller.lamda" in r.stderr and "'lam'" in r.stderr
    assert "Traceback" not in r.stderr


def test_scenarios_lists_every_case():
    r = invoke("scenarios")
    for name in PAPER_CASES:
        assert name in r.stdout


@pytest.mark.parametrize("name", ["pid-awc", "vsofc-sc-is-tanh"])
def test_scenarios_show_prints_the_file(name, tmp_path):
    r = invoke("scenarios", "show", name)
    assert r.stdout == shipped_text(name)
    p = tmp_path / "copy.toml"              # copy, edit, run: the user's workflow
    p.write_text(r.stdout.replace("seed = 0", "seed = 5"))
    assert load_scenario(p).seed == 5
    r = invoke("scenarios", "show", name, "--resolved")
    data = tomllib.loads(r.stdout)
    assert data["controller"]["type"] in ("pid", "vsofc") and "dt_s" in data


def test_show_unknown_name_suggests():
    r = subprocess.run([str(FLEXSLEW), "scenarios", "show", "vsofc-sc-tanh"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "did you mean" in r.stderr


def test_simulate_dispatches_a_three_axis_file(tmp_path):
    # Truth: `flexslew simulate` on a kind = "three-axis" file gives the three-axis loader's own
    # metrics (flexslew.three_axis.scenario.run_file), and writes its files under --out.
    import json

    from typer.testing import CliRunner

    from flexslew.cli import app
    from flexslew.three_axis.scenario import load
    res = CliRunner().invoke(app, ["simulate", "skew60-vsofc-sc-tanh", "--json",
                                   "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    run = load("skew60-vsofc-sc-tanh")
    want = run.metrics(run.simulate())
    assert got["final_pointing_error_rad"] == want["final_pointing_error_rad"]
    assert {"metrics.json", "scenario.toml", "three_axis.png"} <= {
        p.name for p in (tmp_path / "o").iterdir()}
