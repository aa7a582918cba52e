"""The explorer's page: one Bokeh document per browser session.

Every control's ``on_change`` only records the new value and hands the whole design to a
:class:`~flexslew.explore.coalesce.Coalescer`; its worker simulates the newest design, decimates
the series for the plots' pixel width (:func:`~flexslew.explore.decimate.minmax_indices`) and
schedules one batched document update on the server's event loop. Values typed into a field are
parsed as numbers and validated by the scenario loader before they touch the design; an invalid
one gives a message on the page and changes nothing. Nothing the page sends is evaluated.
"""

from __future__ import annotations

import html
import json
import logging
import math
import threading
import time
from collections import deque
from functools import partial

import numpy as np

from ..errors import FlexslewError
from ..metrics import METRIC_KEYS
from .coalesce import Coalescer
from .decimate import column_runs, minmax_indices
from .state import ExplorerState

log = logging.getLogger("flexslew.explore")

#: Plot frame width in pixels: the number of decimation columns.
FRAME_WIDTH = 520
FRAME_HEIGHT = 190
#: Floor of the log-scale energy plot, relative to the run's peak (E = 0 before the slew).
ENERGY_RANGE = 1e-9
SENS_POINTS = 1200
#: Canvas: WebGL in a browser without a GPU (software rendering) drew 3x slower here.
OUTPUT_BACKEND = "canvas"
MODE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf")
A_COLOR = "#999999"

_CSS = """
:host { font-family: sans-serif; font-size: 13px; }
"""


def _fmt(key, v) -> str:
    if v is None:
        return ""
    if isinstance(v, float) and math.isnan(v):
        return "never" if key == "settling_time_s" else "nan"
    return f"{v:.6g}"


def metrics_html(b: dict | None, a: dict | None, head: str = "") -> str:
    """The run panel: a line on the run (``head``, HTML), then the metrics table, the current
    design B beside the pinned design A. Styled inline (no style sheet to re-adopt when the
    page renders the new text: one of the few DOM changes of a run)."""
    td = 'style="padding:1px 8px;border-bottom:1px solid #ddd;text-align:right"'
    tk = 'style="padding:1px 8px;border-bottom:1px solid #ddd;text-align:left"'
    rows = []
    for k in METRIC_KEYS:
        vb = "" if b is None else _fmt(k, b[k])
        va = "" if a is None else _fmt(k, a[k])
        rows.append(f'<tr><td class="k" {tk}>{html.escape(k)}</td>'
                    f'<td {td} class="b" data-key="{k}">{vb}</td>'
                    f'<td {td} class="a" data-key="{k}">{va}</td></tr>')
    return (f'<div style="font-family:sans-serif;font-size:13px">{head}'
            f'<table class="m" style="border-collapse:collapse"><thead><tr>'
            f'<th class="k" {tk}>metric</th><th {td}>B (tuning)</th><th {td}>A (pinned)</th>'
            '</tr></thead><tbody>' + "".join(rows) + "</tbody></table></div>")


def _msg(text: str, kind: str = "info") -> str:
    color = {"info": "#333", "error": "#b00020", "ok": "#1b5e20"}[kind]
    body = html.escape(text).replace("\n", "<br>")
    return f'<div style="color:{color}; white-space:normal; max-width:1050px">{body}</div>'


_NO_MESSAGE = _msg("")


class ExplorerSession:
    """The widgets, plots and run machinery of one browser session."""

    def __init__(self, doc, state: ExplorerState, out, *, registry=None):
        self.doc = doc
        self.state = state
        self.out = out
        self.design = state.initial_design()
        self.current = None       # RunOutput shown as B
        self.current_seq = 0
        self.pinned = None        # RunOutput pinned as A
        self._applied_seq = 0
        self._syncing = False
        self._window = None
        #: whether the modal-displacement view is on screen: only then does a run read
        #: ``SimResult.q`` (computed on first read) and send its tables
        self._modes_shown = False
        self._campaign_thread = None
        self._closed = False
        self._received = {}       # seq -> time.time() the change reached the server
        self._echo = {}           # control -> the text _sync_texts gave its field
        #: per drawn run: its stages' wall-clock stamps (time.time(), s), newest last
        self.timings = deque(maxlen=200)
        # run 1 is the file's design, drawn with the page; changes are runs 2, 3, ...
        self.runner = Coalescer(self._compute, self._done, name="flexslew-explore-run",
                                first_seq=2)
        self.redraw = Coalescer(self._compute_window, self._done_window,
                                name="flexslew-explore-redraw")
        if registry is not None:
            registry.add(self)
        self._build()
        first = state.initial_output()          # the file's design, run once per server
        self._apply(1, first.design, (first, self._draw(first, None)), None)

    # -- layout -----------------------------------------------------------------------------
    def _build(self):
        from bokeh.layouts import column, row
        from bokeh.models import (Button, Checkbox, CheckboxGroup, ColumnDataSource, Div,
                                  InlineStyleSheet, RadioButtonGroup, Range1d, Select, Slider,
                                  Span, TextInput)
        from bokeh.plotting import figure

        st = self.state
        sheet = InlineStyleSheet(css=_CSS)
        dur = float(st.base.duration_s)
        self.x_range = Range1d(0.0, dur, bounds=(0.0, dur), name="x_range")
        self.sliders, self.texts = {}, {}

        def numeric(p):
            s = Slider(name=p.name, title=f"{p.label}" + (f" [{p.unit}]" if p.unit else ""),
                       start=p.start, end=p.end, step=p.step, value=self.design[p.name],
                       width=250, format="0[.]0000", css_classes=[_css_name("s", p.name)])
            t = TextInput(name=f"{p.name}_text", value=repr(float(self.design[p.name])),
                          width=90, title="type", css_classes=[_css_name("t", p.name)])
            s.on_change("value", partial(self._on_slider, p.name))
            t.on_change("value", partial(self._on_text, p.name))
            self.sliders[p.name], self.texts[p.name] = s, t
            return row(s, t)

        # shaper
        self.w_shaper = Select(name="shaper", title="input shaper", value=self.design["shaper"],
                               options=list(st.shaper_choices), width=160)
        self.w_shaper.on_change("value", self._on_shaper)
        labels = [f"mode {i + 1} ({float(st.plant.frequencies[i]):.4g} rad/s)"
                  for i in range(st.n_modes)]
        self.w_modes = CheckboxGroup(name="shaper_modes", labels=labels,
                                     active=[m - 1 for m in self.design["shaper_modes"]])
        self.w_modes.on_change("active", self._on_modes)
        # controller
        self.w_ctrl = Select(name="controller", title="controller",
                             value=self.design["controller"], options=list(st.kinds), width=160)
        self.w_ctrl.on_change("value", self._on_controller)
        self.gain_boxes = {}
        for kind in st.kinds:
            items = [numeric(p) for p in st.params if p.kind == kind]
            for name, spec in st.options.get(kind, ()):
                key = f"{kind}.{name}"
                if key not in self.design:
                    continue
                if spec is bool:
                    w = Checkbox(name=key, label=name, active=bool(self.design[key]))
                    w.on_change("active", partial(self._on_option, key))
                else:
                    w = Select(name=key, title=name, value=str(self.design[key]),
                               options=list(spec), width=120)
                    w.on_change("value", partial(self._on_option, key))
                items.append(w)
            if not items:         # e.g. an LTI controller: its system is the scenario file's
                items.append(Div(text="(no gains to tune here: the scenario file's values)"))
            self.gain_boxes[kind] = column(*items, visible=(kind == self.design["controller"]))
        groups = {}
        for p in st.params:
            if not p.kind:
                groups.setdefault(p.group, []).append(numeric(p))

        def head(text):
            return Div(text=f"<b>{html.escape(text)}</b>", stylesheets=[sheet])

        controls = column(
            head("shaper"), self.w_shaper, self.w_modes, *groups["shaper"],
            head("controller"), self.w_ctrl, *self.gain_boxes.values(),
            head("reference"), *groups["reference"],
            head("plant, actuator, disturbance"), *groups["plant"],
            head("true plant: frequency error per mode (Eq. 47)"), *groups["uncertainty"],
            width=370)

        # plots
        def fig(title, y_label, **kw):
            f = figure(title=title, frame_width=FRAME_WIDTH, frame_height=FRAME_HEIGHT,
                       tools="xpan,xwheel_zoom,box_zoom,reset,save", toolbar_location="right",
                       output_backend=OUTPUT_BACKEND, **kw)
            f.yaxis.axis_label = y_label
            return f

        n = st.n_modes
        # The time plots of a design draw from ONE source ("B.series", "A.series"), one pair of
        # columns per table ("angle_x", "angle_theta", ...; the tables padded with NaN to one
        # length): Bokeh sends one message per changed property, so a run's data is one
        # message, and the page paints once (see docs/explore.md, "Latency"). The modal
        # displacements have their own ("B.modes", "A.modes"), set only while their view is
        # on screen (a run then sends two data messages).
        self.tables = {"angle": ("theta", "theta_ref"), "torque": ("command", "applied"),
                       "energy": ("y",)}
        self.mode_tables = {f"q{i + 1}": ("y",) for i in range(n)}
        self.sources = {}
        for ab in ("A", "B"):
            self.sources[f"{ab}.series"] = ColumnDataSource(data=_pack(self._no_tables()),
                                                            name=f"{ab}.series")
            self.sources[f"{ab}.modes"] = ColumnDataSource(
                data=_pack(self._no_tables(self.mode_tables)), name=f"{ab}.modes")
            self.sources[f"{ab}.sens"] = ColumnDataSource(
                data={"x": np.zeros(0), "y": np.zeros(0)}, name=f"{ab}.sens")
        f1 = fig("hub angle", "deg", x_range=self.x_range)
        f2 = fig("torque", "N m", x_range=self.x_range)
        f3 = fig("modal displacements q", "q", x_range=self.x_range)
        f4 = fig("vibration energy E", "E", x_range=self.x_range, y_axis_type="log")
        f5 = fig("shaper sensitivity |V(ω)|, true modes in red", "V")
        for f, name in ((f1, "angle"), (f2, "torque"), (f3, "modes"), (f4, "energy")):
            f.xaxis.axis_label = "t [s]"
            f.name = f"plot_{name}"
        f5.xaxis.axis_label = "ω [rad/s]"
        f5.name = "plot_sensitivity"
        S = self.sources
        kwA = dict(color=A_COLOR, line_dash="dashed", line_width=1.2)

        def line(f, ab, table, col, **kw):
            src = S[f"{ab}.modes" if table in self.mode_tables else f"{ab}.series"]
            return f.line(f"{table}_x", f"{table}_{col}", source=src, **kw)

        a_lines = {f1: [line(f1, "A", "angle", "theta", **kwA)]}
        line(f1, "B", "angle", "theta_ref", color="#ff7f0e", line_dash="dotted",
             legend_label="reference")
        line(f1, "B", "angle", "theta", color="#1f77b4", legend_label="θ")
        self.target_span = Span(location=float(st.base.reference.target_deg),
                                dimension="width", line_color="#2ca02c", line_dash="dashed",
                                name="target")
        f1.add_layout(self.target_span)
        a_lines[f2] = [line(f2, "A", "torque", "applied", **kwA)]
        line(f2, "B", "torque", "command", color="#ff7f0e", alpha=0.7, legend_label="command")
        line(f2, "B", "torque", "applied", color="#1f77b4", legend_label="applied")
        a_lines[f3] = [line(f3, "A", f"q{i + 1}", "y", color=A_COLOR, line_width=0.8)
                       for i in range(n)]
        for i in range(n):
            line(f3, "B", f"q{i + 1}", "y", color=MODE_COLORS[i % 10], legend_label=f"q{i + 1}")
        a_lines[f4] = [line(f4, "A", "energy", "y", **kwA)]
        line(f4, "B", "energy", "y", color="#1f77b4", legend_label="B")
        a_lines[f5] = [f5.line("x", "y", source=S["A.sens"], **kwA)]
        f5.line("x", "y", source=S["B.sens"], color="#1f77b4", legend_label="B")
        # The pinned design's lines are in the plots only while a design is pinned: BokehJS
        # paints every renderer of a plot at each repaint, an empty one too (and each paint
        # of a renderer re-sets its position style, which makes the next one recompute
        # styles): 10 renderers fewer per run while nothing is pinned (docs/explore.md).
        from bokeh.models import LegendItem
        self._a_layers = []
        for f, rs in a_lines.items():
            for r in rs:
                f.renderers.remove(r)
            label = None if f is f3 else "A (pinned)"
            item = None if label is None else LegendItem(label=label, renderers=rs)
            self._a_layers.append((f, rs, item))
        for f in (f1, f2, f3, f4, f5):
            # the page computes the auto ranges; sending each one back to the server after
            # every redraw (4 to 5 messages per run) would only load both sides
            f.y_range.syncable = False
        self.modes_src = ColumnDataSource(data={"x": [], "y0": [], "y1": []}, name="true_modes")
        self.nominal_src = ColumnDataSource(data={"x": [], "y0": [], "y1": []},
                                            name="nominal_modes")
        f5.segment("x", "y0", "x", "y1", source=self.nominal_src, color="#555555",
                   line_dash="dotted", legend_label="nominal modes")
        f5.segment("x", "y0", "x", "y1", source=self.modes_src, color="#d62728", line_width=2,
                   legend_label="true modes")
        f5.add_layout(Span(location=st.vtol, dimension="width", line_color="#2ca02c",
                           line_dash="dashed"))
        for f in (f1, f2, f3, f4, f5):
            f.legend.location = "top_right"
            f.legend.click_policy = "hide"
            f.legend.label_text_font_size = "9pt"
            f.legend.background_fill_alpha = 0.6
        self.x_range.on_change("start", self._on_window)
        self.x_range.on_change("end", self._on_window)

        # outputs and actions
        # fixed sizes: a new text does not make the browser lay the page out again
        self.status = Div(name="status", text=_msg("simulating ..."), width=1050, height=40,
                          stylesheets=[sheet])
        self._run_line = ""
        self.metrics = Div(name="metrics", text=metrics_html(None, None), width=430,
                           height=290)
        # the last drawn run, for scripts (tests, benchmark): a model no view draws
        self.run_info = ColumnDataSource(name="run_info", data={}, tags=[""])
        b_pin = Button(name="pin", label="pin current as A", width=140)
        b_unpin = Button(name="unpin", label="clear A", width=80)
        b_pin.on_click(self._on_pin)
        b_unpin.on_click(self._on_unpin)
        self.w_save_name = TextInput(name="save_name", value=f"{st.base.name or 'design'}-explore",
                                     title="scenario file name", width=200)
        b_save = Button(name="save", label="save as scenario TOML", width=170)
        b_save.on_click(self._on_save)
        self.save_msg = Div(name="save_msg", text="", width=520, stylesheets=[sheet])
        self.w_samples = TextInput(name="campaign_samples", value="200", title="samples",
                                   width=80)
        self.b_campaign = Button(name="campaign", label="run a small campaign", width=170)
        self.b_campaign.on_click(self._on_campaign)
        self.campaign_msg = Div(name="campaign_msg", text="", width=520, stylesheets=[sheet])
        actions = column(
            row(b_pin, b_unpin),
            row(self.w_save_name, column(Div(text="&nbsp;"), b_save)), self.save_msg,
            row(self.w_samples, column(Div(text="&nbsp;"), self.b_campaign)), self.campaign_msg,
        )
        header = Div(text=f"<b>flexslew explore</b>: {html.escape(st.base.name or 'scenario')} "
                          f"&mdash; {html.escape(st.base.description)}", width=1050,
                     stylesheets=[sheet])
        # beside the hub angle, one of the other views at a time, chosen by the buttons above
        # it: only the plots on screen are in the page, so a run paints (and lays out) two
        # plots, not five (docs/explore.md, "Latency"). The others' data is set all the same
        # (but the modal displacements', computed only while shown); a view chosen is put in
        # the slot by the server, with its data. (Bokeh's Tabs hide the other panels with
        # `visibility: hidden`: still painted at every run, and a hidden plot made its tabs
        # lay themselves out again at every run.)
        self._view_plots = [f2, f3, f4, f5]
        self.w_view = RadioButtonGroup(name="view", labels=[
            "torque", "modal displacements", "vibration energy", "shaper sensitivity"],
            active=0)
        self.view_slot = column(f2, name="view_slot")
        self.views = column(self.w_view, self.view_slot)
        self.w_view.on_change("active", self._on_view)
        #: per design: whether the page's modal tables are those of the run it shows
        self._has_modes = {"A": True, "B": False}
        # separate roots, placed by the page template: a change that makes one of them lay
        # itself out again (a plot whose axis labels grew, a new text) leaves the others be
        roots = {"controls": controls, "header": column(header, self.status),
                 "plots": row(f1, self.views), "panel": column(self.metrics, actions)}
        for name, model in roots.items():
            model.name = f"root_{name}"
            self.doc.add_root(model)
        self.doc.template = _page_template()
        self.doc.add_root(self.run_info)
        self.doc.title = f"flexslew explore: {st.base.name}"
        self.doc.on_session_destroyed(lambda ctx: self.close())

    # -- events (event loop) ----------------------------------------------------------------
    def _submit(self):
        t = time.time()
        seq = self.runner.submit(dict(self.design))
        self._received[seq] = t
        if len(self._received) > 1000:          # stale entries of coalesced-away values
            for k in sorted(self._received)[:-100]:
                del self._received[k]

    def _on_slider(self, name, attr, old, new):
        if self._syncing:
            return
        # the typed field beside the slider follows with the run's update (_sync_texts): one
        # change fewer for the page to render while the run is computed
        self.design[name] = float(new)
        self._submit()

    def _sync_texts(self, design):
        """Each typed field shows its control's value in ``design`` (the run being shown).

        Called inside the run's held update, whose Python callbacks Bokeh runs when the hold
        is released: each field's own callback then finds its text in ``_echo`` and ignores it
        (one marker per change, consumed by that callback)."""
        for name, t in self.texts.items():
            if name in design:
                text = repr(float(design[name]))
                if t.value != text:
                    self._echo[name] = text
                    t.value = text

    def _on_text(self, name, attr, old, new):
        if self._syncing:
            return
        if name in self._echo and self._echo.pop(name) == new:
            return                                  # the page showing a run's value
        try:
            v = self.state.parse_value(name, new)
            trial = dict(self.design)
            trial[name] = v
            self.state.scenario_for(trial)          # validated before it touches the design
        except FlexslewError as exc:
            self.status.text = _msg(f"not applied: {exc}", "error")
            return
        except Exception as exc:                    # a bug: say so on the page, log it
            log.error("explore: checking %s = %r failed", name, new, exc_info=exc)
            self.status.text = _msg(f"not applied: internal error ({type(exc).__name__}): "
                                    f"{exc}", "error")
            return
        s = self.sliders[name]
        self._syncing = True
        try:
            if v < s.start:
                s.start = v
            if v > s.end:
                s.end = v
            s.value = v
        finally:
            self._syncing = False
        self.design[name] = v
        self._submit()

    def _on_shaper(self, attr, old, new):
        self.design["shaper"] = str(new)
        self._submit()

    def _on_modes(self, attr, old, new):
        self.design["shaper_modes"] = tuple(sorted(int(i) + 1 for i in new))
        self._submit()

    def _on_controller(self, attr, old, new):
        for kind, box in self.gain_boxes.items():
            box.visible = kind == new
        self.design["controller"] = str(new)
        self._submit()

    def _on_option(self, key, attr, old, new):
        self.design[key] = bool(new) if attr == "active" else str(new)
        self._submit()

    # -- runs (worker thread) -----------------------------------------------------------------
    def _compute(self, design):
        t0, c0 = time.time(), time.perf_counter()
        out = self.state.run(design)
        c1 = time.perf_counter()
        draw = self._draw(out, self._window)
        c2 = time.perf_counter()
        out.extra["draw_s"] = c2 - c1
        out.extra["compute_s"] = c2 - c0
        out.extra["t_start"], out.extra["t_end"] = t0, t0 + (c2 - c0)
        return out, draw

    def _draw(self, out, window) -> dict:
        """A run's data for the page: ``{"series": the time plots' tables (over ``window``)
        packed into one source's columns, "sens": the sensitivity curve, "modes": the modal
        displacements' tables, packed, only while their view is on screen}``."""
        modes = self._modes_shown
        r = out.result
        t = r.t
        cols = FRAME_WIDTH
        runs = column_runs(t, cols, x_range=window)     # the same columns for every table

        def table(**series):
            idx = minmax_indices(t, list(series.values()), cols, x_range=window, runs=runs)
            return {"x": t[idx], **{k: np.ascontiguousarray(v[idx]) for k, v in series.items()}}

        e = np.asarray(r.energy, dtype=float)
        top = float(np.nanmax(e)) if e.size and np.isfinite(e).any() else 1.0
        d = {"angle": table(theta=np.degrees(r.theta), theta_ref=np.degrees(r.theta_ref)),
             "torque": table(command=r.torque_command, applied=r.torque)}
        # one table per mode: a shared one would carry the union of five modes' extremes
        # into each of five lines (5x the points the browser maps)
        d["energy"] = table(y=np.maximum(e, max(top * ENERGY_RANGE, 1e-300)))
        # sent in this order: the sensitivity curve (when it changed), the time plots, the
        # modal displacements (only while shown: "modes" absent otherwise)
        draw = {"sens": self._sensitivity(out), "series": _pack(d)}
        if modes:
            q = np.ascontiguousarray(r.q.T)  # one pass; then each mode's scan is sequential
            draw["modes"] = _pack({f"q{i + 1}": table(y=q[i]) for i in range(q.shape[0])})
        return draw

    def _no_tables(self, tables=None) -> dict:
        return {key: {"x": np.zeros(0), **{c: np.zeros(0) for c in cols}}
                for key, cols in (self.tables if tables is None else tables).items()}

    def _sensitivity(self, out) -> dict:
        from ..shaping import sensitivity
        w_true = np.asarray(out.result.true_plant.frequencies, dtype=float)
        w_nom = np.asarray(self.state.plant.frequencies, dtype=float)
        top = 1.15 * max(float(w_true.max()), float(w_nom.max()))
        om = np.linspace(top / SENS_POINTS, top, SENS_POINTS)
        if out.shaper is None:
            v = np.ones_like(om)
        else:
            v = sensitivity(out.shaper, om, float(self.state.plant.damping[0]))
        return {"x": om, "y": v}

    def _done(self, seq, design, result, error):
        if self._closed:
            return
        self.doc.add_next_tick_callback(partial(self._apply, seq, design, result, error))

    def _apply(self, seq, design, result, error):
        if seq <= self._applied_seq:
            return
        self._applied_seq = seq
        if error is not None:
            self._sync_texts(design)
            if isinstance(error, FlexslewError):
                self.status.text = _msg(f"not simulated: {error}", "error")
            else:
                log.error("explore: internal error on design %s", design, exc_info=error)
                self.status.text = _msg(f"internal error ({type(error).__name__}): {error}; the "
                                        "plots show the last good run", "error")
            return
        out, draw = result
        a0 = time.time()
        self.doc.hold("combine")
        try:
            # Bokeh sends one message per property, in this order: the plots' data (the big
            # one), then the small ones right behind it (so that the page renders them in the
            # same frame as the plots), and last the run record (what scripts wait for): the
            # page holds everything of the run once the record arrives
            self.current, self.current_seq = out, seq
            target = math.degrees(out.result.hold)      # what the step metrics measure against
            if self.target_span.location != target:
                self.target_span.location = target
            w_true = np.asarray(out.result.true_plant.frequencies, dtype=float)
            if not np.array_equal(self.modes_src.data["x"], w_true):
                self.modes_src.data = {"x": w_true, "y0": np.zeros_like(w_true),
                                       "y1": np.ones_like(w_true)}
            if len(self.nominal_src.data["x"]) == 0:
                w_nom = np.asarray(self.state.plant.frequencies, dtype=float)
                self.nominal_src.data = {"x": w_nom, "y0": np.zeros_like(w_nom),
                                         "y1": np.full_like(w_nom, 0.5)}
            sent = self._set_draw("B", draw)
            self._place_view()
            # the run's line is the panel's head (one text for the page to render, not two);
            # the status line above the plots keeps messages, and is cleared by a good run
            self._run_line = _msg(f"run {seq}: simulated {out.scenario.duration_s:g} s in "
                                  f"{1e3 * out.sim_s:.0f} ms; shaper: {out.shaper_note}", "ok")
            self._show_metrics()
            self.status.text = _NO_MESSAGE
            self._sync_texts(design)
            ex = out.extra
            info = {"seq": seq, "design": _jsonable(design), "sim_ms": 1e3 * out.sim_s,
                    "compute_ms": 1e3 * ex.get("compute_s", out.sim_s),
                    "metrics": out.metrics}
            self.run_info.tags = [json.dumps(_finite(info), allow_nan=False)]
        finally:
            a1 = time.time()
            self.doc.unhold()
        a2 = time.time()
        self.timings.append({
            "seq": seq, "received": self._received.pop(seq, None),
            "compute_start": ex.get("t_start"), "compute_end": ex.get("t_end"),
            **{k: ex[k] for k in ("scenario_s", "build_s", "simulate_s", "metrics_s", "draw_s")
               if k in ex},
            "apply_start": a0, "apply_end": a1, "sent": a2, "sources_sent": sent,
            "values_sent": sum(int(np.isfinite(np.asarray(v)).sum()) for k in sent
                               for v in self.sources[f"B.{k}"].data.values())})

    def _show_metrics(self):
        self.metrics.text = metrics_html(None if self.current is None else self.current.metrics,
                                         None if self.pinned is None else self.pinned.metrics,
                                         self._run_line)

    def _set_draw(self, ab, draw) -> list:
        """Give the sources of ``ab`` their new tables; a table equal to the one the page holds
        (the sensitivity curve while only a gain moves) is not sent again. The keys sent."""
        sent = []
        self._has_modes[ab] = "modes" in draw
        for key, data in draw.items():
            src = self.sources[f"{ab}.{key}"]
            if not _same_table(src.data, data):
                src.data = data
                sent.append(key)
        return sent

    # -- the view beside the hub angle --------------------------------------------------------
    _MODES_VIEW = 1          # index of "modal displacements" among the view buttons

    def _on_view(self, attr, old, new):
        self._modes_shown = new == self._MODES_VIEW
        self._place_view()

    def _place_view(self):
        """Put the chosen view in the slot; the modal displacements only with their tables
        (computed now for the runs on screen when the page has none: the plot is shown when
        they arrive, never empty)."""
        want = self.w_view.active
        stale = not self._has_modes["B"] or (self.pinned is not None
                                             and not self._has_modes["A"])
        if want == self._MODES_VIEW and stale and self.current is not None:
            self._redraw()
            return
        plot = self._view_plots[want]
        if self.view_slot.children[0] is not plot:
            self.view_slot.children = [plot]

    def _redraw(self):
        self.redraw.submit((self._window, self.current, self.pinned, self.current_seq))

    # -- zoom: re-decimate the visible window -------------------------------------------------
    def _on_window(self, attr, old, new):
        lo, hi = self.x_range.start, self.x_range.end
        if lo is None or hi is None or not hi > lo:
            return
        dur = float(self.state.base.duration_s)
        self._window = None if (lo <= 0 and hi >= dur) else (float(lo), float(hi))
        self._redraw()

    def _compute_window(self, value):
        window, cur, pin, seq = value
        return ({} if cur is None else self._draw(cur, window),
                {} if pin is None else self._draw(pin, window), seq)

    def _done_window(self, seq, value, result, error):
        if self._closed or error is not None:
            return
        self.doc.add_next_tick_callback(partial(self._apply_window, result))

    def _apply_window(self, result):
        b, a, seq = result
        self.doc.hold("combine")
        try:
            if b and seq == self.current_seq:
                self._set_draw("B", b)
            if a:
                self._set_draw("A", a)
            if b and seq == self.current_seq:
                self._place_view()
        finally:
            self.doc.unhold()

    # -- actions ------------------------------------------------------------------------------
    def _on_pin(self):
        if self.current is None:
            self.status.text = _msg("nothing to pin yet: wait for the first run", "error")
            return
        self.pinned = self.current
        draw = self._draw(self.pinned, self._window)
        self.doc.hold("combine")
        try:
            self._set_draw("A", draw)
            self._show_a(True)
            self._show_metrics()
        finally:
            self.doc.unhold()

    def _show_a(self, on: bool):
        """Put the pinned design's lines (beneath the others) and legend items into the plots,
        or take them out. Their sources ("A.series", "A.sens") are in the page's document only
        while they are in."""
        for f, rs, item in self._a_layers:
            present = rs[0] in f.renderers
            if on and not present:
                f.renderers = list(rs) + list(f.renderers)
                if item is not None:
                    f.legend[0].items = [item] + list(f.legend[0].items)
            elif not on and present:
                f.renderers = [r for r in f.renderers if r not in rs]
                if item is not None:
                    f.legend[0].items = [i for i in f.legend[0].items if i is not item]

    def _on_unpin(self):
        self.pinned = None
        self.doc.hold("combine")
        try:
            self._set_draw("A", {"series": _pack(self._no_tables()),
                                 "modes": _pack(self._no_tables(self.mode_tables)),
                                 "sens": {"x": np.zeros(0), "y": np.zeros(0)}})
            self._show_a(False)
            self._show_metrics()
        finally:
            self.doc.unhold()

    def _on_save(self):
        if self.current is None:
            self.save_msg.text = _msg("nothing to save yet: wait for the first run", "error")
            return
        out, seq = self.current, self.current_seq
        try:
            path = self.state.save(out.scenario, self.w_save_name.value, self.out,
                                   header=_save_header(self.state, out, seq))
        except FlexslewError as exc:
            self.save_msg.text = _msg(f"not saved: {exc}", "error")
            return
        except Exception as exc:
            log.error("explore: saving failed", exc_info=exc)
            self.save_msg.text = _msg(f"not saved: internal error ({type(exc).__name__}): "
                                      f"{exc}", "error")
            return
        self.save_msg.tags = [str(path)]
        self.save_msg.text = _msg(f"saved {path} (the design of run {seq}); "
                                  f"`flexslew simulate {path}` repeats it exactly", "ok")

    def _on_campaign(self):
        if self.current is None:
            self.campaign_msg.text = _msg("wait for the first run", "error")
            return
        if self._campaign_thread is not None and self._campaign_thread.is_alive():
            self.campaign_msg.text = _msg("a campaign is already running", "error")
            return
        try:
            from .._validate import as_int
            text = self.w_samples.value.strip()
            n = as_int("samples", int(text) if text.lstrip("-").isdigit() else text, lo=1,
                       hi=5000, hint="type a whole number of samples, e.g. 200")
        except FlexslewError as exc:
            self.campaign_msg.text = _msg(f"not run: {exc}", "error")
            return
        out, seq = self.current, self.current_seq
        self.b_campaign.disabled = True
        self.campaign_msg.text = _msg(f"running {n} samples on the design of run {seq} ...")

        def work():
            try:
                res, err = self.state.campaign(out.scenario, n), None
            except Exception as exc:
                res, err = None, exc
            if not self._closed:
                self.doc.add_next_tick_callback(partial(self._campaign_done, seq, res, err))

        self._campaign_thread = threading.Thread(target=work, name="flexslew-explore-campaign",
                                                 daemon=True)
        self._campaign_thread.start()

    def _campaign_done(self, seq, res, err):
        self.b_campaign.disabled = False
        if err is not None:
            if not isinstance(err, FlexslewError):
                log.error("explore: campaign failed", exc_info=err)
            self.campaign_msg.text = _msg(f"campaign not run: {type(err).__name__}: {err}",
                                          "error")
            return
        lo, hi = res["interval"]
        stale = "" if seq == self.current_seq else " (the design has changed since)"
        self.campaign_msg.tags = [json.dumps(_finite(res), allow_nan=False)]
        self.campaign_msg.text = _msg(
            f"pass rate {100 * res['pass_rate']:.1f} % ({res['passed']}/{res['samples']}; 95 % "
            f"Wilson interval {100 * lo:.1f}-{100 * hi:.1f} %) on the design of run {seq}{stale};"
            f" requirements: {', '.join(res['requirements'])}; dispersed: "
            f"{', '.join(res['dispersions'])}; seed {res['seed']}; {res['errors']} failed runs; "
            f"{res['elapsed_s']:.1f} s", "ok")

    def close(self):
        self._closed = True
        self.runner.close(timeout=2.0)
        self.redraw.close(timeout=2.0)


#: BokehJS 3.x rewrites the position style sheet of every renderer at each paint
#: (``InlineStyleSheet._update`` sets the ``<style>`` element's text, unchanged or not): each
#: write makes the browser parse the sheet and, at the next CSS read of the paint (BokehJS reads
#: the ``--bk-*`` variables of every visual), recompute styles. Writing only a changed text is
#: the same DOM; the page gets it from this script, applied only where BokehJS has that method
#: (``tests/test_explore_browser.py`` checks it is active on the installed Bokeh).
_SAME_STYLE_JS = """
(() => {
  const dom = window.Bokeh && Bokeh.require ? Bokeh.require("core/dom") : null;
  const S = dom ? dom.InlineStyleSheet : null;
  const write = S ? S.prototype._update : null;
  if (typeof write !== "function" || write.__fs_changed_only) return;
  const changed_only = function (css) {
    if (this.el === undefined || this.el.textContent !== css) write.call(this, css);
  };
  changed_only.__fs_changed_only = true;
  S.prototype._update = changed_only;
})();
"""

_TEMPLATE = """{% extends base %}
{% block contents %}
<script>""" + _SAME_STYLE_JS + """</script>
<div style="display: flex; flex-direction: row; gap: 8px;">
  <div>{{ embed(roots.root_controls) }}</div>
  <div>
    {{ embed(roots.root_header) }}
    {{ embed(roots.root_plots) }}
    {{ embed(roots.root_panel) }}
  </div>
</div>
<div style="display: none;">{{ embed(roots.run_info) }}</div>
{% endblock %}
"""


def _page_template():
    from jinja2 import Template
    return Template(_TEMPLATE)


def _css_name(prefix, name) -> str:
    """A CSS class for a control (``fs-s-vsofc-lam``: the slider of ``vsofc.lam``)."""
    return f"fs-{prefix}-" + "".join(c if c.isalnum() else "-" for c in name)


def _pack(tables: dict) -> dict:
    """Tables ``{name: {column: array}}`` as one source's columns ``NAME_COLUMN``, each table
    padded at its end with NaN to the longest one's length (a line ends at its first NaN: the
    padding draws nothing)."""
    n = max((len(t["x"]) for t in tables.values()), default=0)
    out = {}
    for name, t in tables.items():
        for col, v in t.items():
            v = np.asarray(v, dtype=float)
            if v.size < n:
                v = np.concatenate([v, np.full(n - v.size, np.nan)])
            out[f"{name}_{col}"] = v
    return out


def unpack(data: dict, name: str) -> dict:
    """Table ``name`` of a source packed by :func:`_pack`, without its padding."""
    cols = {k[len(name) + 1:]: np.asarray(v, dtype=float) for k, v in data.items()
            if k.startswith(name + "_")}
    x = cols["x"]
    n = int(np.flatnonzero(np.isfinite(x))[-1]) + 1 if np.isfinite(x).any() else 0
    return {k: v[:n] for k, v in cols.items()}


def _same_table(old, new) -> bool:
    """Whether two ColumnDataSource tables hold the same columns and values (NaN equal)."""
    if old.keys() != new.keys():
        return False
    for k, v in new.items():
        a, b = np.asarray(old[k]), np.asarray(v)
        if a.shape != b.shape or a.dtype != b.dtype or not np.array_equal(a, b, equal_nan=True):
            return False
    return True


def _finite(obj):
    """NaN and infinities as None (JSON has neither), recursively."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _jsonable(design: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in design.items()}


def _save_header(state, out, seq) -> str:
    init = state.initial_design()
    changed = [f"{k} = {out.design[k]!r}" for k in sorted(out.design)
               if out.design[k] != init.get(k)]
    return ("# Saved by `flexslew explore` (run " + str(seq) + ") from "
            + (state.base.name or "scenario") + "; controls changed: "
            + (", ".join(changed) if changed else "none") + ".\n")


def make_document(doc, *, state: ExplorerState, out, registry=None):
    """Bokeh application entry: build one session's page into ``doc``."""
    ExplorerSession(doc, state, out, registry=registry)
