"""The explorer in a real browser: headless Debian Chromium driven by Playwright.

The server runs in this process on a free loopback port and is stopped by the fixture's
finaliser; the browser is closed by its own. Skips only when no Chromium binary exists.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexslew.explore import ExplorerServer
from flexslew.explore.browser import (ARGS, READY, RUN_INFO, chromium, model_text,
                                      series_table, source_data)
from flexslew.scenario import load_scenario

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("explore-out")


@pytest.fixture(scope="module")
def server(out_dir):
    if chromium() is None:
        pytest.skip("no chromium binary (apt-get install chromium); .ci/run installs it")
    srv = ExplorerServer(load_scenario("vsofc-sc-is"), out_dir)
    srv.warm_up()
    srv.start()
    yield srv
    srv.stop()
    assert srv._thread is None or not srv._thread.is_alive()


@pytest.fixture(scope="module")
def browser(server):
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium(), args=ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, server):
    pg = browser.new_page(viewport={"width": 1500, "height": 1100})
    problems = []
    pg.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
          if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    pg.goto(server.url, wait_until="load")
    pg.wait_for_function(READY, timeout=60_000)
    pg.problems = problems
    yield pg
    pg.close()


def _seq(page) -> int:
    return page.evaluate(RUN_INFO)["seq"]


def _wait_run_after(page, seq, timeout=60_000):
    page.wait_for_function(
        f"() => JSON.parse(Bokeh.documents[0].get_model_by_name('run_info').tags[0]).seq > {seq}",
        timeout=timeout)
    return page.evaluate(RUN_INFO)


_FIGURE_VIEWS = ("() => [...Bokeh.index.query((v) => v.model.type === 'Figure')]"
                 ".map((v) => v.model.name)")


def _status(page) -> str:
    return model_text(page, "status")


def test_moving_a_slider_redraws_and_updates_the_metrics(page):
    before = series_table(page, "B", "angle")
    metrics0 = model_text(page, "metrics")
    info0 = page.evaluate(RUN_INFO)
    assert info0["seq"] == 1 and len(before["x"]) > 100
    # a real key press on the slider's handle (keyboard support of the slider)
    handle = page.locator(".fs-s-vsofc-lam .noUi-handle")
    handle.focus()
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    # the slider's own value after the presses; wait for the run of that value (runs of
    # intermediate values may be drawn before it, or dropped by the coalescing)
    lam = page.evaluate("() => Bokeh.documents[0].get_model_by_name('vsofc.lam').value")
    page.wait_for_function(
        "(v) => JSON.parse(Bokeh.documents[0].get_model_by_name('run_info').tags[0])"
        ".design['vsofc.lam'] === v", arg=lam, timeout=60_000)
    info = page.evaluate(RUN_INFO)
    assert lam > info0["design"]["vsofc.lam"]
    after = series_table(page, "B", "angle")
    metrics1 = model_text(page, "metrics")
    assert page.evaluate(RUN_INFO)["seq"] == info["seq"]     # nothing newer arrived meanwhile
    # truth: the server's own run of that design, from the library
    from flexslew.explore import ExplorerState
    st = ExplorerState(load_scenario("vsofc-sc-is"))
    d = st.initial_design()
    d["vsofc.lam"] = lam
    want = st.run(d).metrics
    for k, v in want.items():
        got = info["metrics"][k]
        assert (got is None and math.isnan(v)) or got == v, k
    assert metrics1 != metrics0
    assert f"{want['settling_time_s']:.6g}" in metrics1
    # the plotted data changed
    assert not np.array_equal(np.asarray(after["theta"]), np.asarray(before["theta"]))
    # the typed field follows the slider
    assert float(page.locator(".fs-t-vsofc-lam input").input_value()) == lam
    assert page.problems == [], page.problems


def _theta(page):
    return np.asarray(series_table(page, "B", "angle")["theta"])


def test_plotted_data_changes_and_keeps_the_peaks(page, server):
    theta0 = _theta(page)
    seq = _seq(page)
    page.evaluate("() => { Bokeh.documents[0].get_model_by_name('target_deg').value = 30 }")
    info = _wait_run_after(page, seq)
    assert info["design"]["target_deg"] == 30
    theta1 = _theta(page)
    # truth: the slew now ends near 30 deg instead of 60 deg (the plotted series itself)
    assert abs(theta0[-1] - 60) < 1 and abs(theta1[-1] - 30) < 1
    # and the plotted series holds the run's exact peak (min/max decimation keeps it)
    st = server.state
    d = st.initial_design()
    d["target_deg"] = 30.0
    r = st.run(d).result
    assert np.max(theta1) == np.max(np.degrees(r.theta))
    assert np.min(theta1) == np.min(np.degrees(r.theta))
    assert page.problems == [], page.problems


def test_bad_typed_values_give_a_message_not_a_traceback(page):
    seq = _seq(page)
    field = page.locator(".fs-t-vsofc-lam input")
    for text, why in [("abc", "must be a real number"), ("-1", "controller"),
                      ("__import__('os').system('x')", "must be a real number")]:
        field.fill(text)
        field.press("Enter")
        page.wait_for_function("(w) => Bokeh.documents[0].get_model_by_name('status').text"
                               ".includes(w)", arg=why, timeout=30_000)
        status = _status(page)
        assert "not applied" in status and "Traceback" not in status
    t = page.locator(".fs-t-torque-limit-Nm input")
    t.fill("0")
    t.press("Enter")
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('status').text"
                           ".includes('actuator.torque_limit_Nm')", timeout=30_000)
    assert _seq(page) == seq                  # nothing was simulated
    # a valid value beyond the slider's range widens the range and runs
    field.fill("3.5")
    field.press("Enter")
    info = _wait_run_after(page, seq)
    assert info["design"]["vsofc.lam"] == 3.5
    assert page.evaluate("() => Bokeh.documents[0].get_model_by_name('vsofc.lam').end") >= 3.5
    assert page.problems == [], page.problems


def test_saved_scenario_reproduces_the_page(page, out_dir):
    seq = _seq(page)
    page.evaluate("() => { Bokeh.documents[0].get_model_by_name('freq_err_1').value = 15 }")
    info = _wait_run_after(page, seq)
    name = page.locator(".bk-input-group:has-text('scenario file name') input")
    name.fill("../../outside/my design")
    page.locator("button:has-text('save as scenario TOML')").click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('save_msg').tags.length"
                           " > 0", timeout=30_000)
    path = page.evaluate("() => Bokeh.documents[0].get_model_by_name('save_msg').tags[0]")
    assert path == str(out_dir / "outside-my-design.toml")
    # truth: `flexslew simulate FILE --json` (the command line) gives the page's metrics
    from typer.testing import CliRunner

    from flexslew.cli import app
    res = CliRunner().invoke(app, ["simulate", path, "--json"])
    assert res.exit_code == 0, res.output
    cli = json.loads(res.stdout)
    for k, v in info["metrics"].items():
        assert cli[k] == v, k                   # both JSON of the same float: exact
    shown = model_text(page, "metrics")
    for k, v in cli.items():                  # the table shows 6 significant digits
        if v is not None:
            assert f'data-key="{k}">{v:.6g}<' in shown, k
    assert page.problems == [], page.problems


#: JS: the count of A's drawn hub-angle samples (the finite ones: the source is NaN-padded;
#: none when the source is not in the page) OP 0
_A_DRAWN = ("() => { const s = Bokeh.documents[0].get_model_by_name('A.series');"
            " const d = s === null ? new Map() : s.data;"
            " const v = (d instanceof Map ? d.get('angle_theta') : d.angle_theta) || [];"
            " return Array.from(v).filter(Number.isFinite).length OP 0 }")


#: JS: how many lines of the hub-angle plot draw design A (none while nothing is pinned)
_A_LINES = ("() => Bokeh.documents[0].get_model_by_name('plot_angle').renderers.filter("
            "r => r.data_source !== undefined && r.data_source.name === 'A.series').length")


def test_pin_and_campaign(page):
    assert page.evaluate(_A_DRAWN.replace("OP", "=="))        # nothing of A in the page
    assert page.evaluate(_A_LINES) == 0
    page.locator("button:has-text('pin current as A')").click()
    page.wait_for_function(_A_DRAWN.replace("OP", ">"), timeout=30_000)
    assert page.evaluate(_A_LINES) == 1
    info = page.evaluate(RUN_INFO)
    v = info["metrics"]["settling_time_s"]
    cell = f'class="a" data-key="settling_time_s">{v:.6g}<'       # A = the current run
    page.wait_for_function("(c) => Bokeh.documents[0].get_model_by_name('metrics').text"
                           ".includes(c)", arg=cell, timeout=30_000)
    page.locator("button:has-text('clear A')").click()
    page.wait_for_function("(c) => !Bokeh.documents[0].get_model_by_name('metrics').text"
                           ".includes(c)", arg=cell, timeout=30_000)
    page.wait_for_function(_A_DRAWN.replace("OP", "=="), timeout=30_000)
    assert page.evaluate(_A_LINES) == 0
    page.locator("button:has-text('pin current as A')").click()       # and once more
    page.wait_for_function(_A_DRAWN.replace("OP", ">"), timeout=30_000)
    assert page.evaluate(_A_LINES) == 1
    page.locator("button:has-text('clear A')").click()
    page.wait_for_function(_A_DRAWN.replace("OP", "=="), timeout=30_000)
    samples = page.locator(".bk-input-group:has-text('samples') input")
    samples.fill("lots")
    page.locator("button:has-text('run a small campaign')").click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('campaign_msg').text"
                           ".includes('not run')", timeout=30_000)
    samples.fill("8")
    page.locator("button:has-text('run a small campaign')").click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('campaign_msg').text"
                           ".includes('pass rate')", timeout=120_000)
    res = json.loads(page.evaluate(
        "() => Bokeh.documents[0].get_model_by_name('campaign_msg').tags[0]"))
    assert res["samples"] == 8 and 0 <= res["passed"] <= 8
    text = model_text(page, "campaign_msg")
    assert f"({res['passed']}/8;" in text and f"{100 * res['pass_rate']:.1f} %" in text
    assert page.problems == [], page.problems


def test_zooming_in_redraws_the_window_at_full_resolution(page, server):
    full = series_table(page, "B", "angle")
    assert len(full["x"]) <= 4 * 2 * 520 + 2            # decimated: not the 60 001 samples
    page.evaluate("() => { const r = Bokeh.documents[0].get_model_by_name('x_range');"
                  " r.setv({start: 10, end: 12}) }")
    page.wait_for_function(
        "() => { const d = Bokeh.documents[0].get_model_by_name('B.series').data;"
        " const x = d instanceof Map ? d.get('angle_x') : d.angle_x;"
        " const n = Array.from(x).filter(Number.isFinite).length;"
        # start and end are two changes: the window (10, 60) may be drawn before (10, 12)
        " return x[0] > 9 && x[0] < 10 && x[n - 1] > 12 && x[n - 1] < 13 }",
        timeout=30_000)
    zoom = series_table(page, "B", "angle")
    # truth: 2 s at 1 kHz is 2001 samples, fewer than 4 per pixel column: every one of them,
    # plus the neighbour on each side, equal to the run's own samples
    r = server.state.initial_output().result
    i = np.flatnonzero((r.t >= 10) & (r.t <= 12))
    idx = np.r_[i[0] - 1, i, i[-1] + 1]
    assert np.array_equal(np.asarray(zoom["x"]), r.t[idx])
    assert np.array_equal(np.asarray(zoom["theta"]), np.degrees(r.theta)[idx])
    assert page.problems == [], page.problems


def test_a_gain_change_sends_only_the_time_plots(page, server):
    # truth: the sensitivity curve depends on the shaper only, so moving a gain leaves it as
    # the page holds it (not sent again), while a new shaper sends it; the typed field follows
    page.get_by_text("shaper sensitivity", exact=True).click()     # B.sens is in the page
    page.wait_for_function(f"() => ({_FIGURE_VIEWS})().includes('plot_sensitivity')",
                           timeout=30_000)
    seq = _seq(page)
    page.evaluate("() => { Bokeh.documents[0].get_model_by_name('vsofc.lam').value = 0.61 }")
    info = _wait_run_after(page, seq)
    session, = [s for s in server.sessions if s.current is not None and s.current_seq ==
                info["seq"] and s.current.design["vsofc.lam"] == 0.61]
    t = next(t for t in session.timings if t["seq"] == info["seq"])
    assert t["sources_sent"] == ["series"]
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('vsofc.lam_text').value"
                           " === '0.61'", timeout=30_000)
    sens0 = np.asarray(source_data(page, "B.sens")["y"])
    page.evaluate("() => { Bokeh.documents[0].get_model_by_name('shaper').value = 'zv' }")
    info = _wait_run_after(page, info["seq"])
    t = next(t for t in session.timings if t["seq"] == info["seq"])
    assert set(t["sources_sent"]) == {"sens", "series"}
    assert not np.array_equal(np.asarray(source_data(page, "B.sens")["y"]), sens0)
    assert _seq(page) == info["seq"]              # no run of a field's own update followed
    assert page.problems == [], page.problems


#: page check: design WHO's modal tables are on the page, with data (its source ``WHO.modes``)
_MODES_TABLES = ("() => { const m = Bokeh.documents[0].get_model_by_name('WHO.modes');"
                 " if (m === null) return false; const d = m.data;"
                 " const x = d instanceof Map ? d.get('q1_x') : d.q1_x;"
                 " return Number.isFinite(x[0]) }")


def test_one_secondary_view_at_a_time(page, server):
    # truth: the page builds (so paints at each run) the hub angle and the chosen view only;
    # a view chosen is drawn from the data the page already holds
    assert sorted(page.evaluate(_FIGURE_VIEWS)) == ["plot_angle", "plot_torque"]
    # the page's style-sheet writes skip an unchanged text (docs/explore.md, "Latency"),
    # wherever the installed BokehJS has the method the script wraps (None: it has not)
    patched = page.evaluate("() => { const d = Bokeh.require('core/dom');"
                            " const S = d ? d.InlineStyleSheet : null;"
                            " const f = S ? S.prototype._update : null;"
                            " return typeof f === 'function' ? f.__fs_changed_only === true"
                            " : null }")
    assert patched is not False
    page.get_by_text("vibration energy", exact=True).click()
    page.wait_for_function(f"() => {{ const n = ({_FIGURE_VIEWS})(); return n.length === 2 &&"
                           " n.includes('plot_angle') && n.includes('plot_energy') }",
                           timeout=30_000)
    page.wait_for_function("() => Bokeh.index.query_one((v) => v.model.name === 'plot_energy')"
                           ".is_displayed", timeout=30_000)
    seq = _seq(page)
    page.evaluate("() => { Bokeh.documents[0].get_model_by_name('vsofc.lam').value = 0.66 }")
    info = _wait_run_after(page, seq)
    assert info["design"]["vsofc.lam"] == 0.66
    page.get_by_text("shaper sensitivity", exact=True).click()
    page.wait_for_function(f"() => {{ const n = ({_FIGURE_VIEWS})(); return n.length === 2 &&"
                           " n.includes('plot_sensitivity') }", timeout=30_000)
    # the modal displacements are computed and sent only while their view is on screen (their
    # source is not even in the page before): choosing it sends the run's tables, every
    # column's extremes kept
    assert page.evaluate("() => Bokeh.documents[0].get_model_by_name('B.modes') === null")
    page.get_by_text("modal displacements", exact=True).click()
    page.wait_for_function(_MODES_TABLES.replace("WHO", "B"), timeout=30_000)
    page.wait_for_function(f"() => ({_FIGURE_VIEWS})().includes('plot_modes')", timeout=30_000)
    session, = [s for s in server.sessions if s.current is not None
                and s.current_seq == info["seq"] and s._modes_shown]
    q = session.current.result.q
    for i in range(q.shape[1]):
        y = np.asarray(series_table(page, "B", f"q{i + 1}")["y"])
        assert y.max() == q[:, i].max() and y.min() == q[:, i].min()
    assert page.problems == [], page.problems


def test_a_design_pinned_while_the_modes_are_hidden_gets_its_modal_tables(page, server):
    # truth: A pinned with the modal view hidden has no modal tables yet, even when B's are
    # on the page; choosing the view computes them for A (the run on screen here: B's tables)
    page.get_by_text("modal displacements", exact=True).click()
    page.wait_for_function(f"() => ({_FIGURE_VIEWS})().includes('plot_modes')", timeout=30_000)
    page.get_by_text("torque", exact=True).click()
    page.wait_for_function(f"() => ({_FIGURE_VIEWS})().includes('plot_torque')", timeout=30_000)
    page.locator("button:has-text('pin current as A')").click()
    page.wait_for_function(_A_DRAWN.replace("OP", ">"), timeout=30_000)
    page.get_by_text("modal displacements", exact=True).click()
    page.wait_for_function(_MODES_TABLES.replace("WHO", "A"), timeout=30_000)
    seq = _seq(page)
    session, = [s for s in server.sessions if s.pinned is not None and s.current_seq == seq]
    q = session.pinned.result.q
    for i in range(q.shape[1]):
        a = series_table(page, "A", f"q{i + 1}")
        assert np.array_equal(a["y"], series_table(page, "B", f"q{i + 1}")["y"])
        assert a["y"].max() == q[:, i].max() and a["y"].min() == q[:, i].min()
    page.locator("button:has-text('clear A')").click()
    assert page.problems == [], page.problems
