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
    info.properties.tags.change.connect(() => {
      if (shows()) { clearTimeout(timer); resolve(); }
    });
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
