"""Issue 15: ``flexslew campaign FILE`` on a three-axis file (kind = "three-axis") runs
``flexslew.three_axis.campaign.campaign3``; options that do not apply are refused by name."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from flexslew.three_axis.campaign import CAMPAIGN_FILE, Dispersions3, campaign3
from flexslew.three_axis.scenario import load
from flexslew.three_axis.simulate import METRIC_KEYS3

CASE = "skew60-vsofc-sc-tanh-zvd"
REQ = "final_pointing_error_rad <= 2e-3"


def _cli(args):
    from flexslew.cli import app
    return CliRunner().invoke(app, args)


def test_three_axis_campaign_equals_campaign3(tmp_path):
    # truth: campaign3 called directly with the same run, samples, seed, dispersions and
    # requirements gives the same table (rows independent of the thread count)
    out = tmp_path / "c3"
    r = _cli(["campaign", CASE, "--samples", "3", "--seed", "2", "--workers", "2", "--out",
              str(out), "--disperse", "inertia=0.1", "--disperse", "misalignment_rad=0.005",
              "--require", REQ, "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["kind"] == "three-axis" and s["samples"] == 3 and s["seed"] == 2
    assert s["requirements"] == {"final_pointing_error_rad": 2e-3}
    assert s["dispersions"]["inertia"] == 0.1 and s["dispersions"]["misalignment_rad"] == 0.005
    got = pq.read_table(out / CAMPAIGN_FILE)
    want = campaign3(load(CASE), samples=3, seed=2, workers=1,
                     dispersions=Dispersions3(inertia=0.1, misalignment_rad=0.005),
                     requirements={"final_pointing_error_rad": 2e-3})
    for k in ("sample", "J_scale_x", "misalignment_rad_1", *METRIC_KEYS3, "pass"):
        a = np.asarray(got.column(k).to_pylist())
        b = np.asarray(want.column(k).to_pylist())
        assert a.tobytes() == b.tobytes(), k
    assert s["passed"] == int(np.sum(want.column("pass").to_pylist()))
    v = np.asarray(want.column("final_pointing_error_rad").to_pylist())
    assert s["metrics"]["final_pointing_error_rad"]["max"] == float(v.max())
    assert json.loads((out / "campaign3.json").read_text())["samples"] == 3
    # the summary table without --json
    r2 = _cli(["campaign", CASE, "--samples", "2", "--out", str(tmp_path / "t"),
               "--disperse", "frequency=0.1"])
    assert r2.exit_code == 0, r2.output
    assert "passed 2 of 2" in r2.stdout and "final_pointing_error" in r2.stdout
    # an --out that already holds one is refused (no silent overwrite)
    r3 = _cli(["campaign", CASE, "--samples", "2", "--out", str(out)])
    assert r3.exit_code == 2 and "already holds a three-axis campaign" in r3.output


@pytest.mark.parametrize("args, option", [
    (["--scheduler", "local"], "--scheduler"),
    (["--resume"], "--resume"),
    (["--compare", "skew60-pid-awc"], "--compare"),
    (["--chunk-size", "4"], "--chunk-size"),
    (["--duration", "5"], "--duration"),
])
def test_options_that_do_not_apply_are_refused_by_name(tmp_path, args, option):
    out = tmp_path / "x"
    r = _cli(["campaign", CASE, "--samples", "2", "--out", str(out), *args])
    assert r.exit_code == 2
    assert f"error: {option}: does not apply to a three-axis campaign" in r.output
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--disperse", "inertai=0.1"], "did you mean 'inertia'"),
    (["--disperse", "inertia=2"], "inertia = 2.0: must be in [0, 0.9]"),
    (["--disperse", "inertia=x"], "'x' is not a number"),
    (["--require", "final_error <= 1"], "did you mean 'final_pointing_error_rad'"),
    (["--require", "final_pointing_error_rad >= 1"], "must read 'METRIC <= NUMBER'"),
    (["--samples", "2000000"], "at most 1,000,000 samples"),
])
def test_bad_three_axis_options_are_clear_errors(tmp_path, args, message):
    out = tmp_path / "x"
    r = _cli(["campaign", CASE, "--samples", "2", "--out", str(out), *args])
    assert r.exit_code == 2 and "error:" in r.output
    assert message in r.output.replace("\n", " ") or message in r.output
    assert not out.exists()


def test_three_axis_options_on_a_single_axis_file_are_refused(tmp_path):
    r = _cli(["campaign", "vsofc-sc-is", "--samples", "2", "--out", str(tmp_path / "s"),
              "--require", REQ])
    assert r.exit_code == 2
    assert "--require: applies to three-axis scenarios" in r.output


def test_an_interrupted_three_axis_campaign_says_what_is_lost(tmp_path, monkeypatch):
    # found by a red-team pass: Ctrl-C ended a three-axis campaign with status 130 and no word
    # (it keeps no partial results: one table in memory, no --resume); now it says so
    import flexslew.three_axis.campaign as c3

    def interrupted(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(c3, "campaign3", interrupted)
    out = tmp_path / "c3"
    r = _cli(["campaign", CASE, "--samples", "3", "--out", str(out), "--disperse",
              "inertia=0.1"])
    assert r.exit_code == 130
    assert "interrupted: a three-axis campaign keeps no partial results" in r.output
    assert not (out / CAMPAIGN_FILE).exists()
