"""Driving the explorer's page from a headless Chromium (the browser tests and the benchmark).

Uses the system Chromium through Playwright (no browser download). A control is changed the way
the page itself changes it, by setting the widget model's value in BokehJS (which syncs it to
the server exactly as a drag does); the change counts as drawn when the server's ``run_info``
reports a run of that value and two animation frames have passed (the frame after the data
arrived has been painted).
"""

from __future__ import annotations

import shutil
from pathlib import Path

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def chromium() -> str | None:
    """Path of a system Chromium, or None."""
    for c in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if c and Path(c).exists():
            return c
    return None


#: JS: resolves once the page holds its first run.
READY = ("() => window.Bokeh !== undefined && Bokeh.documents.length > 0 && "
         "Bokeh.documents[0].get_model_by_name('run_info') !== null && "
         "Bokeh.documents[0].get_model_by_name('run_info').tags.length > 0 && "
         "Bokeh.documents[0].get_model_by_name('run_info').tags[0] !== ''")

#: JS: the last drawn run's record (seq, design, metrics, timings).
RUN_INFO = "() => JSON.parse(Bokeh.documents[0].get_model_by_name('run_info').tags[0])"

#: JS: set control ``name`` to ``value``; milliseconds until the run of that value is drawn.
CHANGE_AND_WAIT = """
async ([name, value, timeout_ms]) => {
  const doc = Bokeh.documents[0];
  const info = doc.get_model_by_name('run_info');
  const widget = doc.get_model_by_name(name);
  const shows = () => {
    const s = info.tags[0];
    return s ? JSON.parse(s).design[name] === value : false;
  };
  const t0 = performance.now();
  const drawn = new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no run of ' + name + ' = ' + value)),
                             timeout_ms);
    const slot = () => {
      if (shows()) {
        clearTimeout(timer);
        info.properties.tags.change.disconnect(slot);
        resolve();
      }
    };
    info.properties.tags.change.connect(slot);
  });
  widget.value = value;
  await drawn;
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  return performance.now() - t0;
}
"""

#: JS: set ``name`` to each of ``values`` ``gap_ms`` apart (a drag); returns the milliseconds
#: from the last change until its run is drawn, and the number of runs drawn meanwhile (with
#: coalescing, fewer than the values).
DRAG_AND_WAIT = """
async ([name, values, gap_ms, timeout_ms]) => {
  const doc = Bokeh.documents[0];
  const info = doc.get_model_by_name('run_info');
  const widget = doc.get_model_by_name(name);
  const last = values[values.length - 1];
  const shows = () => JSON.parse(info.tags[0]).design[name] === last;
  let runs = 0;
  let t_last = null;
  let resolve_drawn = null;
  const drawn = new Promise((resolve) => { resolve_drawn = resolve; });
  info.properties.tags.change.connect(() => {
    runs += 1;
    if (t_last !== null && shows()) resolve_drawn();
  });
  for (const v of values) {
    widget.value = v;
    await new Promise(r => setTimeout(r, gap_ms));
  }
  t_last = performance.now() - gap_ms;
  if (!shows()) {
    const timer = new Promise((_, reject) =>
      setTimeout(() => reject(new Error('drag not drawn')), timeout_ms));
    await Promise.race([drawn, timer]);
  }
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  return [performance.now() - t_last, runs];
}
"""


def source_data(page, name: str) -> dict:
    """The columns of the page's ColumnDataSource ``name``, as lists."""
    return page.evaluate(
        "(n) => { const d = Bokeh.documents[0].get_model_by_name(n).data; const out = {};"
        " const m = d instanceof Map ? d : new Map(Object.entries(d));"
        " for (const [k, v] of m) out[k] = Array.from(v); return out; }", name)


def model_text(page, name: str) -> str:
    return page.evaluate("(n) => Bokeh.documents[0].get_model_by_name(n).text", name)


#: JS for ``page.add_init_script`` (before the page's own scripts): stamps every websocket
#: frame the page sends or receives (``performance.timeOrigin + performance.now()``, ms since
#: the epoch, and its size) in ``window.__fs_ws``, for the latency breakdown of the benchmark.
WS_STAMPS = """
(() => {
  const Orig = window.WebSocket;
  window.__fs_ws = [];
  const now = () => performance.timeOrigin + performance.now();
  const size = (d) => (d && (d.byteLength !== undefined ? d.byteLength :
                             d.size !== undefined ? d.size : d.length)) || 0;
  class Stamped extends Orig {
    constructor(...args) {
      super(...args);
      this.addEventListener('message', (e) => {
        window.__fs_ws.push(['in', now(), size(e.data)]);
        if (window.__fs_ws.length > 5000) window.__fs_ws.splice(0, 1000);
      });
    }
    send(data) {
      window.__fs_ws.push(['out', now(), size(data)]);
      return super.send(data);
    }
  }
  window.WebSocket = Stamped;
})();
"""

#: JS: as CHANGE_AND_WAIT, but returns the stamps (ms since the epoch) of the change (``set``),
#: of the frames sent and received meanwhile (``ws``), of the run's data in the document
#: (``data_applied``: the time plots' source changed; null when the data equalled the last run's)
#: and of the run's arrival (``applied``: the ``run_info`` change, the last property of the
#: run's update) and of the two
#: animation frames after it (``frame1``: the start of the next frame, after BokehJS painted
#: in it; ``frame2``: the one after, when the first has been shown).
CHANGE_AND_STAMP = """
async ([name, value, timeout_ms]) => {
  const now = () => performance.timeOrigin + performance.now();
  const doc = Bokeh.documents[0];
  const info = doc.get_model_by_name('run_info');
  const widget = doc.get_model_by_name(name);
  const shows = () => {
    const s = info.tags[0];
    return s ? JSON.parse(s).design[name] === value : false;
  };
  let applied = null;
  const drawn = new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no run of ' + name + ' = ' + value)),
                             timeout_ms);
    const slot = () => {
      if (applied === null && shows()) {
        applied = now();
        clearTimeout(timer);
        info.properties.tags.change.disconnect(slot);
        resolve();
      }
    };
    info.properties.tags.change.connect(slot);
  });
  // the run's data: the time plots' source (the first property of the run's update)
  const series = doc.get_model_by_name('B.series');
  let data_applied = null;
  const on_data = () => { if (applied === null) data_applied = now(); };
  series.properties.data.change.connect(on_data);
  const n0 = window.__fs_ws.length;
  const set = now();
  widget.value = value;
  await drawn;
  series.properties.data.change.disconnect(on_data);
  let frame1 = null;
  await new Promise(r => requestAnimationFrame(() => { frame1 = now();
                                                       requestAnimationFrame(r); }));
  const frame2 = now();
  return {set, data_applied, applied, frame1, frame2, ws: window.__fs_ws.slice(n0)};
}
"""


def series_table(page, design: str, table: str) -> dict:
    """Table ``table`` (``angle``, ``torque``, ``q1``, ..., ``energy``) of the time plots of
    ``design`` (``"A"`` or ``"B"``) as the page holds it, without the source's padding (the
    modal tables ``qI`` are in the source ``DESIGN.modes``, the others in ``DESIGN.series``)."""
    from .app import unpack
    kind = "modes" if table[:1] == "q" and table[1:].isdigit() else "series"
    return unpack(source_data(page, f"{design}.{kind}"), table)
