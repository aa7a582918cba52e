"""Campaign runner, store, report, replay and CLI (flexslew.campaign, flexslew campaign)."""

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from flexslew import (VSOFC, Actuator, CampaignError, FlexibleSpacecraft, PIDAntiWindup,
                      Uncertainty, simulate)
from flexslew.campaign import Campaign, read_results, replay, run_campaign, run_chunk
from flexslew.metrics import METRIC_KEYS
from flexslew.scenario import RunSpec
from campaign_bits import as_bits  # noqa: E402  (tests/campaign_bits.py)

PLANT = FlexibleSpacecraft.paper()
DISP = {"stiffness_scale.1": {"dist": "uniform", "low": 0.6, "high": 1.4},
        "J_scale": {"dist": "truncnormal", "mean": 1.0, "std": 0.05, "low": 0.9, "high": 1.1},
        "disturbance_amplitude_Nm": {"dist": "choice", "values": [0.05, 0.1]}}
REQS = ["final_error_deg <= 50", "peak_energy <= 2e-3"]


def cases(duration=2.0):
    kw = dict(plant=PLANT, uncertainty=Uncertainty.paper(), duration=duration)
    return (("pid", RunSpec(controller=PIDAntiWindup(), **kw)),
            ("vsofc-sc", RunSpec(controller=VSOFC(compensator=True), **kw)))


def campaign(n=12, chunk=5, seed=4, case_list=None, disp=DISP, reqs=REQS):
    return Campaign.from_table(case_list or cases(), {"dispersions": disp, "requirements": reqs},
                               samples=n, chunk_size=chunk, seed=seed)




@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """One uninterrupted campaign (12 samples, 2 cases, chunks of 5) to compare against."""
    out = tmp_path_factory.mktemp("ref") / "c"
    res = run_campaign(campaign(), out, workers=2)
    return out, res


def test_rows_and_files(reference_run):
    out, res = reference_run
    t = pq.read_table(out / "results.parquet")
    # one row per (sample, case), sorted by sample then case order
    assert t.num_rows == 24
    assert t.column("sample").to_pylist() == [i for i in range(12) for _ in range(2)]
    assert t.column("case").to_pylist() == ["pid", "vsofc-sc"] * 12
    for col in ["seed", *DISP, "frequency_error.1", *METRIC_KEYS, "passed", "error"]:
        assert col in t.column_names
    # the same draws for both cases (differences come from the controller)
    rows = t.to_pylist()
    for a, b in zip(rows[0::2], rows[1::2]):
        assert all(a[k] == b[k] for k in ["sample", "seed", *DISP])
    # frequency error follows Eq. 47's reading: omega_1/omega_1m - 1 = sqrt(stiffness) - 1
    np.testing.assert_allclose(t.column("frequency_error.1").to_numpy(),
                               np.sqrt(t.column("stiffness_scale.1").to_numpy()) - 1, rtol=1e-14)
    # the chunk directory holds complete chunk files only, and reads as the same rows
    names = sorted(p.name for p in (out / "results").iterdir())
    assert names == [f"chunk-{k:06d}.parquet" for k in range(3)]
    assert as_bits(read_results(out)) == as_bits(t)
    assert as_bits(pq.read_table(out / "results")) == as_bits(t)
    for f in ("campaign.json", "summary.json", "summary.html", "figures/histograms.png",
              "figures/robustness.png", "figures/passfail.png"):
        assert (out / f).is_file(), f
    html = (out / "summary.html").read_text()
    assert "data:image/png;base64," in html and "http" not in html.split("<body>")[1][:2000]
    # the phases' wall and CPU times (issue 13): the same phases, plain non-negative numbers
    assert set(res.cpu_timings) == set(res.timings)
    for d in (res.timings, res.cpu_timings):
        assert all(isinstance(v, float) and np.isfinite(v) and v >= 0 for v in d.values()), d


@pytest.mark.parametrize("report", [True, False])
def test_report_imports_run_while_the_chunks_run(tmp_path, monkeypatch, report):
    # Truth: the order of the calls. The report's plotting imports are made once, after the
    # first chunks are submitted and before the first chunk file is written (the chunks run on
    # every core, the report afterwards on one), and not at all without a report.
    from flexslew.campaign import runner
    calls = []
    real = runner._preload_report
    monkeypatch.setattr(runner, "_preload_report", lambda: (calls.append("preload"), real()))
    run_campaign(campaign(n=4, chunk=2), tmp_path / "p", workers=1, report=report,
                 on_chunk=lambda k, n: calls.append(f"chunk {k}"))
    assert calls == (["preload", "chunk 0", "chunk 1"] if report else ["chunk 0", "chunk 1"])
    assert (tmp_path / "p" / "figures" / "histograms.png").is_file() == report


def test_rows_match_direct_simulate(reference_run):
    # truth: a second method, one `simulate` call per sample with the stored seed and values
    out, _ = reference_run
    t = pq.read_table(out / "results.parquet").to_pylist()
    c = campaign()
    from flexslew.campaign.dispersion import apply_values
    for row in (t[0], t[7], t[23]):
        run = dict(c.cases)[row["case"]]
        s = apply_values(c.dispersion.names, [row[n] for n in c.dispersion.names], run,
                         row["seed"])
        m = simulate(run.plant, run.controller, duration=run.duration, dt=run.dt,
                     uncertainty=s.uncertainty, actuator=s.actuator, disturbance=s.disturbance,
                     sensors=s.sensors, seed=s.seed).metrics()
        assert all(np.float64(m[k]).tobytes() == np.float64(row[k]).tobytes()
                   for k in METRIC_KEYS)


def test_independent_of_chunking_and_workers(reference_run, tmp_path):
    # truth: each sample's draws come from its own seed: chunk size and thread count
    # cannot change a single bit of the rows
    out, _ = reference_run
    ref = as_bits(pq.read_table(out / "results.parquet"))
    run_campaign(campaign(chunk=3), tmp_path / "a", workers=1, report=False)
    run_campaign(campaign(chunk=12), tmp_path / "b", workers=2, report=False)
    assert as_bits(pq.read_table(tmp_path / "a" / "results.parquet")) == ref
    assert as_bits(pq.read_table(tmp_path / "b" / "results.parquet")) == ref


def test_summary(reference_run):
    # truth: the rows themselves (pass counts, percentiles by numpy, comparison counts)
    out, res = reference_run
    s = json.loads((out / "summary.json").read_text())
    t = pq.read_table(out / "results.parquet").to_pylist()
    for case in ("pid", "vsofc-sc"):
        rows = [r for r in t if r["case"] == case]
        d = s["per_case"][case]
        assert d["passed"] == sum(r["passed"] for r in rows) and d["n"] == 12
        lo, hi = d["pass_rate_ci95"]
        assert lo <= d["pass_rate"] <= hi
        pe = np.array([r["peak_energy"] for r in rows])
        assert d["metrics"]["peak_energy"]["p50"] == pytest.approx(np.percentile(pe, 50))
        assert d["metrics"]["peak_energy"]["max"] == pe.max()
        fails = [w for w in d["worst"] if w["requirement"] == "peak_energy <= 0.002"]
        if fails:
            assert fails[0]["value"] == pe.max()
    c = s["comparison"]
    assert c["both_pass"] + c["only_pid"] + c["only_vsofc-sc"] + c["neither"] == 12
    assert res.summary == s


def test_replay_bit_for_bit(reference_run):
    out, _ = reference_run
    for case in ("pid", "vsofc-sc"):
        r = replay(out, 6, case=case)
        assert r["identical"] is True
        assert r["figure"].is_file()
    with pytest.raises(CampaignError, match="INDEX"):
        replay(out, 12)
    with pytest.raises(CampaignError, match="--case"):
        replay(out, 1, case="nope")


def test_interrupted_then_resumed_equals_uninterrupted(reference_run, tmp_path):
    # truth: the reference (uninterrupted) campaign; nothing lost or duplicated
    ref_out, _ = reference_run
    out = tmp_path / "c"
    seen = []

    def stop(k, done):
        assert (out / "campaign.json").is_file()           # the manifest is written first
        seen.append(k)
        if len(seen) == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign(), out, workers=1, on_chunk=stop)
    assert not (out / "results.parquet").exists()
    # a half-written chunk of a killed process is a temp file: ignored and removed on resume
    (out / "results" / ".chunk-000002.parquet.999.deadbeef.tmp").write_bytes(b"partial")
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(campaign(), out)
    with pytest.raises(CampaignError, match="seed"):
        run_campaign(campaign(seed=5), out, resume=True)
    res = run_campaign(campaign(), out, resume=True, workers=2)
    assert res.chunks_reused == 1 and res.chunks_run == 2
    assert as_bits(pq.read_table(out / "results.parquet")) == \
        as_bits(pq.read_table(ref_out / "results.parquet"))
    again = run_campaign(campaign(), out, resume=True)         # complete: nothing to run
    assert again.chunks_run == 0


def test_errors_are_rows_not_dropped(tmp_path):
    # truth: an unbounded actuator with huge gains diverges (status from the engine), and an
    # invalid sample handed straight to run_chunk raises in its own construction: both rows
    # are kept with their message, NaN metrics and passed = False
    run = RunSpec(plant=PLANT, controller=PIDAntiWindup(kp=1e9, kd=1e9), duration=1.0,
                  actuator=Actuator(torque_limit=1e300))
    camp = Campaign.from_table(
        [("wild", run)], {"dispersions": {"torque_limit_Nm": {"dist": "choice",
                                                              "values": [0.5, 1e300]}},
                          "requirements": ["final_error_deg <= 90"]}, samples=8, chunk_size=3)
    res = run_campaign(camp, tmp_path / "w", workers=2)
    t = pq.read_table(tmp_path / "w" / "results.parquet").to_pylist()
    assert len(t) == 8
    for r in t:
        if r["torque_limit_Nm"] > 1e10:
            assert "diverged" in r["error"] and not r["passed"]
            assert all(np.isnan(r[k]) for k in METRIC_KEYS)
        else:
            assert r["error"] is None and r["passed"]
    assert res.summary["per_case"]["wild"]["errors"] == sum(r["error"] is not None for r in t)
    cols = run_chunk(cases(1.0)[:1], ["input_gain"], [[0.0], [0.7]], [1, 2], [0, 1],
                     ["final_error_deg <= 90"])
    assert cols["error"][0] is None and "D_B" in cols["error"][1]
    assert cols["passed"].tolist() == [True, False]
    assert np.isnan(cols["settling_time_s"][1])


# --- CLI ----------------------------------------------------------------------------------------

def _cli(args):
    from flexslew.cli import app
    return CliRunner().invoke(app, args)


def test_cli_default_command_compare_and_replay(tmp_path):
    out = tmp_path / "cmp"
    r = _cli(["campaign", "pid-awc-is", "--compare", "pid-awc-is,vsofc-sc-is", "--samples", "4",
              "--chunk-size", "3", "--duration", "2", "--seed", "9", "--out", str(out),
              "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["cases"] == ["pid-awc-is", "vsofc-sc-is"] and s["samples"] == 4
    assert set(s["cpu_timings_s"]) == set(s["timings_s"])
    assert set(s["per_case"]) == {"pid-awc-is", "vsofc-sc-is"}
    # the same with the explicit subcommand name
    r2 = _cli(["campaign", "run", "pid-awc-is", "--compare", "vsofc-sc-is", "--samples", "4",
               "--chunk-size", "3", "--duration", "2", "--seed", "9", "--out",
               str(tmp_path / "cmp2"), "--json"])
    assert r2.exit_code == 0, r2.output
    assert as_bits(pq.read_table(out / "results.parquet")) == \
        as_bits(pq.read_table(tmp_path / "cmp2" / "results.parquet"))
    r3 = _cli(["campaign", "replay", str(out), "3", "--case", "vsofc-sc-is", "--json"])
    assert r3.exit_code == 0, r3.output
    assert json.loads(r3.stdout)["identical_to_row"] is True
    r4 = _cli(["campaign", "replay", str(out), "2"])
    assert r4.exit_code == 0 and "identical to the stored row: True" in r4.stdout


def test_cli_default_dispersion_is_eq47(tmp_path):
    r = _cli(["campaign", "vsofc-sc-is", "--samples", "3", "--duration", "1", "--out",
              str(tmp_path / "d"), "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "d" / "campaign.json").read_text())
    assert m["dispersions"] == {"stiffness_scale.1": {"dist": "uniform", "low": 0.6,
                                                      "high": 1.4},
                                "stiffness_scale.2": {"dist": "uniform", "low": 0.6,
                                                      "high": 1.4},
                                "disturbance_seed": "per-sample"}
    assert m["requirements"] == ["settling_time_s <= 40", "residual_energy <= 0.001"]


def test_cli_scenario_campaign_table_and_bad_dispersion(tmp_path):
    from flexslew.scenario import shipped_text
    good = shipped_text("vsofc-sc-is") + (
        '\n[campaign]\nseed = 3\nsamples = 5\nrequirements = ["final_error_deg <= 70"]\n'
        '[campaign.dispersions]\nfrequency_scale.1 = {dist = "uniform", low = 0.9, high = 1.1}\n'
        'torque_limit_Nm = {dist = "choice", values = [0.4, 0.5]}\n')
    f = tmp_path / "mine.toml"
    f.write_text(good)
    r = _cli(["campaign", str(f), "--duration", "1", "--out", str(tmp_path / "g"), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["samples"] == 5 and s["seed"] == 3 and s["cases"] == ["mine"]
    assert s["per_case"]["mine"]["passed"] == 5
    bad = f.with_name("bad.toml")
    bad.write_text(good.replace("low = 0.9, high = 1.1", "low = 1.1, high = 0.9"))
    p = subprocess.run([sys.executable, "-c", "from flexslew.cli import main; main()",
                        "campaign", str(bad), "--out", str(tmp_path / "b")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "error:" in p.stderr and "reversed" in p.stderr and "frequency_scale.1" in p.stderr
    assert not (tmp_path / "b").exists()


def test_worker_with_other_code_is_refused(tmp_path, monkeypatch):
    # truth: rows are reproducible for one code state only; a chunk computed by other code
    # (its sources' sha256 differs) must not be written
    import flexslew.campaign.runner as runner
    real = runner.run_chunk

    def other_code(*a):
        cols = real(*a)
        cols[runner.CODE_KEY] = "0" * 64
        return cols

    monkeypatch.setattr(runner, "run_chunk", other_code)
    with pytest.raises(CampaignError, match="other flexslew code"):
        run_campaign(campaign(n=3), tmp_path / "x", report=False)
    assert not any((tmp_path / "x" / "results").glob("chunk-*.parquet"))
    m = json.loads((tmp_path / "x" / "campaign.json").read_text())
    from flexslew.campaign.definition import code_fingerprint
    assert m["code_sha256"] == code_fingerprint()


def test_lti_controller_campaign_compared_with_vsofc_and_replayed(tmp_path):
    # Truth: a python-control PD + notch given in a scenario file (examples/pd-notch-is.toml)
    # runs in a campaign beside the VSOFC on the same samples; its manifest stores the state
    # space as data (no pickle) and replay rebuilds the controller and repeats a row bit for bit;
    # every row equals a direct simulate of the same draw (via replay's check).
    from pathlib import Path
    ex = Path(__file__).resolve().parents[1] / "examples" / "pd-notch-is.toml"
    out = tmp_path / "lti"
    r = _cli(["campaign", str(ex), "--compare", "vsofc-sc-is", "--samples", "4",
              "--chunk-size", "2", "--duration", "4", "--seed", "3", "--out", str(out),
              "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert set(s["per_case"]) == {"pd-notch-is", "vsofc-sc-is"}
    manifest = json.loads((out / "campaign.json").read_text())
    ctrl = [c["run"]["controller"] for c in manifest["cases"]]
    assert {c["type"] for c in ctrl} == {"LTIController", "VSOFC"}
    for i in (0, 3):
        r2 = _cli(["campaign", "replay", str(out), str(i), "--case", "pd-notch-is", "--json"])
        assert r2.exit_code == 0, r2.output
        assert json.loads(r2.stdout)["identical_to_row"] is True


# --- the first chunks start before validate (issue 13) ---------------------------------------

def test_early_chunks_run_before_validate_and_give_the_same_rows(tmp_path, monkeypatch,
                                                                  reference_run):
    # truth: run_chunk is a pure function of its arguments, so chunks started before the full
    # check of the draws give the rows of the reference campaign bit for bit; the order of
    # the submissions shows that two chunks per worker thread did start first (here all 3)
    import flexslew.campaign.definition as definition
    import flexslew.campaign.runner as runner
    calls = []
    real_submit, real_validate = runner._Threads.submit, definition.Campaign.validate

    def submit(self, k, fn, *a):
        calls.append(("chunk", k))
        return real_submit(self, k, fn, *a)

    def validate(self, **kw):
        calls.append(("validate", None))
        return real_validate(self, **kw)

    monkeypatch.setattr(runner._Threads, "submit", submit)
    monkeypatch.setattr(definition.Campaign, "validate", validate)
    run_campaign(campaign(), tmp_path / "e", workers=2)
    assert calls == [("chunk", 0), ("chunk", 1), ("chunk", 2), ("validate", None)]
    ref_out, _ = reference_run
    assert as_bits(pq.read_table(tmp_path / "e" / "results.parquet")) == \
        as_bits(pq.read_table(ref_out / "results.parquet"))


def test_no_early_chunk_on_an_invalid_first_draw(tmp_path, monkeypatch):
    # truth: a first chunk with a draw validate refuses (coupling 1.5-2.5x: the mass matrix is
    # not positive definite) is never run: validate reports it as before, nothing is written
    import flexslew.campaign.runner as runner
    ran = []
    monkeypatch.setattr(runner, "run_chunk", lambda *a: ran.append(a))
    bad = {"coupling_scale": {"dist": "uniform", "low": 1.5, "high": 2.5}}
    with pytest.raises(CampaignError, match="sample .*not positive definite"):
        run_campaign(campaign(disp=bad), tmp_path / "bad", workers=2)
    assert ran == [] and not (tmp_path / "bad").exists()


def test_early_chunks_dropped_when_the_directory_is_refused(tmp_path, monkeypatch):
    # truth: the early chunks run before the directory is made; a directory that holds
    # another campaign is still refused, and none of the early rows reaches it
    out = tmp_path / "other"
    run_campaign(campaign(n=3, chunk=3, seed=9), out, workers=1, report=False)
    before = sorted(p.name for p in (out / "results").iterdir())
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(campaign(), out, workers=2)
    assert sorted(p.name for p in (out / "results").iterdir()) == before


# --- the report's first figure drawn in a forked process (issue 13) ---------------------------

def _report_files(out):
    names = ("figures/histograms.png", "figures/robustness.png", "figures/passfail.png",
             "summary.html", "summary.json")
    return {n: (out / n).read_bytes() for n in names}


def _write_report_again(out):
    from flexslew.campaign.manifest import campaign_from_manifest
    from flexslew.campaign.report import write_report
    from flexslew.campaign.store import Store
    camp = campaign_from_manifest(json.loads((out / "campaign.json").read_text()), "test")
    write_report(Store(out, create=False), camp, pq.read_table(out / "results.parquet"))
    return _report_files(out)


@pytest.fixture
def report_copy(reference_run, tmp_path):
    import shutil
    out = tmp_path / "r"
    shutil.copytree(reference_run[0], out)
    return out


def test_forked_figure_gives_the_same_files(report_copy, monkeypatch):
    # truth: the serial path (every figure drawn in this process, as before) is the
    # reference; drawn with the first figure in a forked child, every figure and the page
    # are the same bytes, and a child was indeed forked
    import os

    import flexslew.campaign.report as report
    if not sys.platform.startswith("linux") or report._usable_cores() < 2:
        pytest.skip("the forked path needs Linux and 2 usable cores")
    monkeypatch.setattr(report, "FORK_FIRST_FIGURE", False)
    serial = _write_report_again(report_copy)
    forks = []
    real_fork = os.fork

    def fork():
        pid = real_fork()
        if pid:
            forks.append(pid)
        return pid

    monkeypatch.setattr(report, "FORK_FIRST_FIGURE", True)
    monkeypatch.setattr(os, "fork", fork)
    assert _write_report_again(report_copy) == serial
    assert len(forks) == 1
    with pytest.raises(ChildProcessError):           # reaped: no zombie left
        os.waitpid(forks[0], os.WNOHANG)


@pytest.mark.parametrize("failure", ["raises", "exits", "hangs"])
def test_forked_figure_falls_back_to_this_process(report_copy, monkeypatch, failure):
    # truth: whatever the child does wrong (an exception, a bare exit, no answer within the
    # timeout), the figure is drawn here and the files are those of the serial path
    import os
    import time

    import flexslew.campaign.report as report
    if not sys.platform.startswith("linux") or report._usable_cores() < 2:
        pytest.skip("the forked path needs Linux and 2 usable cores")
    monkeypatch.setattr(report, "FORK_FIRST_FIGURE", False)
    serial = _write_report_again(report_copy)
    parent = os.getpid()
    real = report.fig_histograms

    def flaky(table, campaign):
        if os.getpid() != parent:
            if failure == "raises":
                raise RuntimeError("child only")
            if failure == "exits":
                os._exit(0)
            time.sleep(60)
        return real(table, campaign)

    monkeypatch.setattr(report, "fig_histograms", flaky)
    monkeypatch.setattr(report, "FORK_FIRST_FIGURE", True)
    monkeypatch.setattr(report, "FORK_TIMEOUT_S", 2.0)
    t = time.monotonic()
    assert _write_report_again(report_copy) == serial
    assert time.monotonic() - t < 30


def test_early_chunks_are_counted_and_timed(reference_run):
    # truth: the reference run (12 samples, chunks of 5, 2 workers: all 3 chunks start early)
    # ran 3 chunks; its run from the first chunk includes the run loop, and has a CPU twin
    _, res = reference_run
    assert res.chunks_run == 3 and res.chunks_reused == 0
    assert res.timings["run_from_first_chunk"] >= res.timings["run"] > 0
    assert set(res.cpu_timings) == set(res.timings)


@pytest.mark.parametrize("bad, match", [
    ("pid", r"campaign cases = 'pid': must be a sequence of \(name, RunSpec\) pairs"),
    ((RunSpec(controller=PIDAntiWindup(), plant=PLANT),), r"cases\[0\] = .*must be a \(name"),
    ((("pid", "not a run"),), r"cases\[0\] = .*must be a \(name, RunSpec\) pair"),
])
def test_cases_must_be_name_run_pairs(bad, match):
    # found by a red-team pass: a bare RunSpec gave a raw TypeError from the unpacking
    with pytest.raises(CampaignError, match=match):
        Campaign.from_table(bad, {"dispersions": DISP, "requirements": REQS}, samples=2,
                            chunk_size=2, seed=1)


def test_a_requirement_that_cannot_pass_is_said_before_the_run(tmp_path):
    # found by a red-team pass: a 10 s run with the default 30 s residual window failed
    # 'residual_energy <= ...' in every sample (NaN), silently
    kw = dict(plant=PLANT, controller=PIDAntiWindup(), duration=2.0)
    short = (("short", RunSpec(**kw)), ("inside", RunSpec(**kw, residual_after=1.0)))
    camp = Campaign.from_table(short, {"dispersions": DISP,
                                       "requirements": ["residual_energy <= 1e-3"]},
                               samples=2, chunk_size=2, seed=1)
    said = []
    res = run_campaign(camp, tmp_path / "c", log=said.append, report=False)
    assert len(said) == 1 and "'short'" in said[0] and "30 s, after the run's 2 s" in said[0]
    t = pq.read_table(tmp_path / "c" / "results.parquet").to_pylist()
    assert all(np.isnan(r["residual_energy"]) and not r["passed"] for r in t
               if r["case"] == "short")
    assert all(np.isfinite(r["residual_energy"]) for r in t if r["case"] == "inside")
    assert res is not None


def test_replay_says_why_it_could_not_check_the_row(reference_run, tmp_path):
    # found by a red-team pass: an edited results.parquet gave "identical to the stored row:
    # None" and status 0, the reason (its checksum) dropped
    import shutil

    import pyarrow as pa

    out = tmp_path / "c"
    shutil.copytree(reference_run[0], out)
    t = pq.read_table(out / "results.parquet")
    cols = {n: t.column(n).to_pylist() for n in t.schema.names}
    cols["final_error_deg"][1] = 0.0
    pq.write_table(pa.table(cols, schema=t.schema), out / "results.parquet")
    r = replay(out, 0, figure=False)
    assert r["identical"] is None and r["unreadable"]
    assert "cannot be read" in r["unchecked"] and "SHA-256" in r["unchecked"]
    cli = _cli(["campaign", "replay", str(out), "0"])
    assert cli.exit_code == 1
    assert "not checked against a stored row: the stored results cannot be read" in cli.output
    ok = replay(reference_run[0], 0, figure=False)
    assert ok["identical"] is True and ok["unchecked"] is None and not ok["unreadable"]


@pytest.mark.parametrize("key, value, match", [
    ("samples", 0, r"\[campaign\] samples = 0: must be >= 1"),
    ("samples", True, r"\[campaign\] samples = True: must be an integer"),
    ("chunk_size", 0, r"\[campaign\] chunk_size = 0: must be >= 1"),
    ("seed", -3, r"\[campaign\] seed = -3: must be >= 0"),
])
def test_the_files_campaign_values_are_checked_when_options_override_them(key, value, match):
    # found by a red-team pass: these passed silently under --samples/--seed/--chunk-size
    table = {"dispersions": DISP, "requirements": REQS, key: value}
    with pytest.raises(CampaignError, match=match):
        Campaign.from_table(cases(), table, samples=4, chunk_size=2, seed=1)


def test_a_dispersed_d_b_amplitude_with_an_aliased_sinusoid_is_refused_before_the_run(tmp_path):
    # found by a review: with amplitude 0 in the file, the scenario no longer refuses D_B's
    # frequency; a campaign drawing the amplitude must then refuse it before any work
    from flexslew import Uncertainty
    run = RunSpec(controller=PIDAntiWindup(), plant=FlexibleSpacecraft.paper(1), duration=2.0,
                  dt=0.01, uncertainty=Uncertainty(input_gain_frequency=400.0))
    disp = {"input_gain_amplitude": {"dist": "uniform", "low": 0.1, "high": 0.3}}
    camp = Campaign.from_table((("c", run),), {"dispersions": disp, "requirements": REQS},
                               samples=2, chunk_size=2, seed=1)
    with pytest.raises(CampaignError, match=r"sample 0 .*D_B's sinusoid .* 400 rad/s is above "
                                            r"the Nyquist limit"):
        camp.validate()
