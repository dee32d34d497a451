"""The report's interactive traces page (OUT/traces.html): the bench runs and
the real actuator's, position, duty and fork force over the whole run, to
zoom from 25 s down to one synchroniser phase of a few tens of ms.

One self-contained HTML file that works offline: plotly.js is inlined from
the plotly package (the report extra ships it inside its wheel), the traces
are inline JSON. Without plotly the report says so in one line and writes no
page. Each trace keeps every 1 ms sample around every shift, where the
blocking and engagement happen, and the smallest and largest sample of each
BUCKET elsewhere, so a hold's ripple and chatter keep their envelope at a
fraction of the size.
"""

import html
import json

import numpy as np

from ..engine import files
from . import figures

# s before and after each reference edge kept at full resolution: the shift,
# its synchroniser phases and the settling
SHIFT_BEFORE, SHIFT_AFTER = 0.05, 0.6
BUCKET = 0.02      # s: elsewhere, the min and max sample of each such stretch
NAME = "traces.html"
# plotly's dash patterns for figures.DASHES, in the same order, and the
# figures' colours (matplotlib's C0-C9): a run looks the same in every row
DASHES = ("solid", "6px,2px", "4px,1.5px,1px,1.5px", "1.5px,1.5px")
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")
# (row title, signal: run -> array in display units)
ROWS = (("fork position x [mm]", figures.position), ("duty u [1]", lambda r: r.col("controller.u")),
        ("fork force F_fork [N]", lambda r: r.col("plant.F_fork")))


def plotly_js():
    """plotly.js's source from the plotly package, or None without it."""
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        return None
    return get_plotlyjs()


def shift_windows(run):
    """[(t0, t1)] kept at full resolution: around each reference edge."""
    t = run.col("time")
    return [(e - SHIFT_BEFORE, e + SHIFT_AFTER) for e in run.scenario.reference.edges(t[-1])]


def kept(t, y, windows, bucket=BUCKET):
    """Sorted indices of the samples of (t, y) to draw: every one inside a
    window, the first and last, and the min and max of each ``bucket`` of
    the rest."""
    inside = np.zeros(len(t), bool)
    for t0, t1 in windows:
        inside |= (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    rest = np.flatnonzero(~inside)
    keep = [np.flatnonzero(inside), [0, len(t) - 1]]
    if rest.size:
        n = max(1, int(round(bucket / (t[1] - t[0])))) if len(t) > 1 else 1
        groups = rest // n
        # a group split by a window becomes two: each must be contiguous
        starts = np.flatnonzero(np.r_[True, (np.diff(groups) != 0) | (np.diff(rest) != 1)])
        ends = np.r_[starts[1:], rest.size]
        vals = y[rest]
        for a, b in zip(starts, ends, strict=True):
            seg = vals[a:b]
            keep.append(rest[a + np.array([np.argmin(seg), np.argmax(seg)])])
    return np.unique(np.concatenate([np.asarray(k, int) for k in keep]))


def _numbers(values):
    """JSON-ready floats with 6 significant digits (the page's size)."""
    return [float(f"{v:.6g}") for v in values]


def _trace(t, y, windows, row, name, i, reference=False, hidden=False):
    idx = kept(t, y, windows)
    line = ({"color": "black", "dash": "2px,2px", "width": 1} if reference else
            {"color": COLOURS[i % len(COLOURS)], "dash": DASHES[i % len(DASHES)],
             "width": figures.style(i)["lw"],
             "shape": "hv" if row == 1 else "linear"})
    return {"type": "scatter", "mode": "lines", "name": name, "legendgroup": name,
            "visible": "legendonly" if hidden else True,
            "showlegend": row == 0, "x": _numbers(t[idx]), "y": _numbers(y[idx]),
            "xaxis": "x", "yaxis": "y" if row == 0 else f"y{row + 1}", "line": line}


def figure(runs, title, hidden=()):
    """One plotly figure (data, layout) of ``runs``: ROWS stacked on one
    time axis, the reference in the first, one legend entry per run that
    shows or hides it in every row, buttons that zoom to each shift. The runs
    labelled in ``hidden`` start hidden (a chattering duty fills the row)."""
    runs = [figures.shown(r) for r in runs]
    first = runs[0]
    windows = shift_windows(first)
    data = [_trace(first.col("time"), figures.reference(first), windows, 0, "reference", 0,
                   reference=True)]
    for i, run in enumerate(runs):
        t, wins = run.col("time"), shift_windows(run)
        data += [_trace(t, signal(run), wins, row, run.label, i, hidden=run.label in hidden)
                 for row, (_, signal) in enumerate(ROWS)]
    gap, n = 0.04, len(ROWS)
    height = (1.0 - gap * (n - 1)) / n
    layout = {"title": {"text": title}, "height": 760, "hovermode": "x unified",
              "legend": {"orientation": "h", "y": -0.08},
              "margin": {"l": 70, "r": 20, "t": 70, "b": 40},
              "xaxis": {"title": {"text": "time [s]"}, "anchor": f"y{n}", "showgrid": True}}
    for row, (label, _) in enumerate(ROWS):
        top = 1.0 - row * (height + gap)
        layout["yaxis" if row == 0 else f"yaxis{row + 1}"] = {
            "title": {"text": label}, "domain": [top - height, top], "anchor": "x"}
    t = first.col("time")
    whole = [float(t[0]), float(t[-1])]
    buttons = [{"label": "whole run", "method": "relayout", "args": [{"xaxis.range": whole}]}]
    buttons += [{"label": f"shift {k + 1} ({t0 + SHIFT_BEFORE:g} s)", "method": "relayout",
                 "args": [{"xaxis.range": [t0, t1]}]} for k, (t0, t1) in enumerate(windows)]
    layout["updatemenus"] = [{"type": "buttons", "direction": "right", "x": 0.0, "y": 1.09,
                              "xanchor": "left", "yanchor": "bottom", "buttons": buttons}]
    return {"data": data, "layout": layout}


SCRIPT = """const spec = JSON.parse(document.getElementById('traces').textContent);
spec.forEach((fig, k) => Plotly.newPlot('plot' + k, fig.data, fig.layout,
  {displaylogo: false, responsive: true}));"""


def render(sections, js, command="cosim report"):
    """The page: ``sections`` is [(heading, note, figure())]."""
    # "</" inside the JSON would end its script element early
    payload = json.dumps([fig for _, _, fig in sections], separators=(",", ":")).replace(
        "</", "<\\/")
    body = "".join(f"<h2>{html.escape(head)}</h2><p>{html.escape(note)}</p>"
                   f"<div id='plot{k}'></div>" for k, (head, note, _) in enumerate(sections))
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>Traces: "
            "shift actuator co-simulation</title><style>body{font-family:sans-serif;"
            "max-width:1300px;margin:1em auto;padding:0 1em;color:#222}</style>"
            f"<script>{js}</script></head><body><h1>Traces</h1><p>Generated by "
            f"<code>{html.escape(command)}</code>. Drag across a plot to zoom into it (every "
            "row follows), double-click to zoom out; the buttons zoom to each shift; a click "
            "on a legend entry hides or shows that run. Around each shift every 1 ms sample "
            f"is drawn; elsewhere the smallest and largest of each {BUCKET * 1e3:g} ms.</p>"
            f"{body}<script type='application/json' id='traces'>"
            f"{payload}</script><script>{SCRIPT}</script>"
            "</body></html>")


def write(path, sections, command="cosim report"):
    """Write the page to ``path``; returns the path, or None (nothing
    written) without plotly."""
    js = plotly_js()
    if js is None:
        return None
    files.write_text(path, render(sections, js, command))
    return path


ABSENT = ("Interactive traces: not written, plotly is not installed (pip install "
          "'shift-actuator-cosim[report]').")

