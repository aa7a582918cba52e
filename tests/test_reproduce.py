"""``flexslew reproduce``: the paper's study in one command (src/flexslew/report.py,
src/flexslew/cli/reproduce.py). One full run of the seven cases, shared by the tests here and
the browser test (same session directory)."""

from __future__ import annotations

import html
import json
import re
import tomllib

import pytest
from typer.testing import CliRunner

from flexslew.claims import CLAIMS, DIAGNOSED, NO_DB, RIGID_VARIANT, evaluate
from flexslew.cli import app
from flexslew.metrics import METRIC_KEYS
from flexslew.scenario import PAPER_CASES, load_scenario


def reproduced(tmp_path_factory):
    """Run ``flexslew reproduce --out DIR`` once per test session and return DIR."""
    d = tmp_path_factory.getbasetemp() / "reproduction"
    if not (d / "report.html").exists():
        r = CliRunner().invoke(app, ["reproduce", "--out", str(d)], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        (d / "stdout.txt").write_text(r.stdout)
    return d


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return reproduced(tmp_path_factory)


def test_writes_every_file(out):
    for name in list(PAPER_CASES) + [RIGID_VARIANT]:
        assert (out / f"{name}.png").stat().st_size > 5000, name
        assert (out / "scenarios" / f"{name}.toml").exists()
    for stem in ("overlay-energy", "overlay-torque", "overlay-reference"):
        assert (out / f"{stem}.png").stat().st_size > 5000
    assert "claims hold" in (out / "stdout.txt").read_text()


def test_metrics_json_has_every_case(out):
    # truth: {case: metrics()}, the seven cases plus the SPEC Sec. 3 variant and the no-D_B
    # diagnostics of the input-shaping pairs
    m = json.loads((out / "metrics.json").read_text())
    assert list(m) == list(PAPER_CASES) + [RIGID_VARIANT] + [c + NO_DB for c in DIAGNOSED]
    for case, metrics in m.items():
        assert tuple(metrics) == METRIC_KEYS, case


def test_metrics_equal_a_fresh_run_of_the_scenario(out):
    # truth: the reproduction is the shipped scenario, run once more, with the same numbers
    m = json.loads((out / "metrics.json").read_text())
    fresh = load_scenario("vsofc-sc-is-tanh").simulate().metrics()
    assert m["vsofc-sc-is-tanh"] == pytest.approx(fresh, rel=0, abs=0, nan_ok=True)
    again = load_scenario(out / "scenarios" / f"{RIGID_VARIANT}.toml")
    assert again.reference.rigid and again.build().reference.rigid
    diag = load_scenario(out / "scenarios" / f"vsofc{NO_DB}.toml")
    assert diag.uncertainty.input_gain_amplitude == 0.0
    assert diag.simulate().metrics() == pytest.approx(m[f"vsofc{NO_DB}"], rel=0, abs=0,
                                                      nan_ok=True)


def _claim_rows(text):
    table = re.search(r'<table class="claims">(.*?)</table>', text, re.S).group(1)
    rows = re.findall(r"<tr>(.*?)</tr>", table.split("<tbody>")[1], re.S)
    return [[html.unescape(re.sub(r"<[^>]+>", "", c)) for c in re.findall(r"<td>(.*?)</td>", r,
                                                                           re.S)] for r in rows]


def test_claims_table_is_computed_from_the_metrics(out):
    # truth: re-evaluating the claims on metrics.json gives the report's table, row for row
    text = (out / "report.html").read_text()
    rows = _claim_rows(text)
    assert len(rows) == len(CLAIMS)
    m = json.loads((out / "metrics.json").read_text())
    word = {True: "holds", False: "does not hold", None: "not checked"}
    for row, (claim, verdict) in zip(rows, evaluate(m)):
        assert row[1] == claim.paper
        assert row[2] == verdict.got
        assert row[3] == word[verdict.holds]


def test_report_is_self_contained(out):
    text = (out / "report.html").read_text()
    assert "what the paper reports" in text and "what we get" in text and "holds?" in text
    imgs = re.findall(r'<img src="([^"]+)"', text)
    assert len(imgs) == len(PAPER_CASES) + 1 + 4   # cases, rigid variant, 4 overlays
    assert all(s.startswith("data:image/png;base64,") for s in imgs)
    assert not re.search(r'(src|href)="(https?:)?//', text)
    assert "<script" not in text and "<link" not in text
    # each case's resolved scenario is embedded and is valid TOML
    pres = re.findall(r"<details><summary>scenario of ([^ ]+) \(resolved\)</summary><pre>(.*?)</pre>",
                      text, re.S)
    assert [p[0] for p in pres] == (list(PAPER_CASES) + [RIGID_VARIANT]
                                    + [c + NO_DB for c in DIAGNOSED])
    for _, body in pres:
        tomllib.loads(html.unescape(body))
    assert "How to read this" in text
