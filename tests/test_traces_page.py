"""The report's interactive traces page: every sample around a shift, the
envelope elsewhere, and a page that draws its plots offline in a browser."""

import html
import json
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("matplotlib")

from cosim.analysis import comparison, report, traces_page  # noqa: E402
from cosim.setup import scenario as scenario_mod  # noqa: E402

STEP = 0.001
BLOCK = (5.142, 5.188)     # s: a 46 ms synchroniser blocking phase of the first shift


def _bench_run(label, seed):
    """A 25 s bench trace: the fork stalls at the blocker for 46 ms in each
    upshift, and the duty chatters by a seeded noise while holding."""
    scen = scenario_mod.load("bench")
    t = np.round(np.arange(0.0, 25.0 + STEP / 2, STEP), 9)
    xr = np.array([scen.reference(v)[0] for v in t])
    rng = np.random.default_rng(seed)
    x = np.convolve(np.r_[np.full(99, xr[0]), xr], np.ones(100) / 100, "valid")
    stalled = (t >= BLOCK[0]) & (t < BLOCK[1])
    x[stalled] = 0.030 + 1e-6 * (t[stalled] - BLOCK[0])
    frame = pd.DataFrame({"time": t, "plant.x": x, "reference.x_ref": xr,
                          "controller.u": 0.01 * rng.standard_normal(t.size),
                          "plant.F_fork": np.where(stalled, 800.0, 20.0)})
    return comparison.Run(label, "ftac", scen, frame, {}, "ok", None)


def test_kept_keeps_every_sample_of_a_shift_and_each_buckets_extremes():
    t = np.round(np.arange(0.0, 25.0, STEP), 9)
    y = np.random.default_rng(0).standard_normal(t.size)
    idx = traces_page.kept(t, y, [(4.95, 5.6)])
    inside = np.flatnonzero((t >= 4.95) & (t <= 5.6))
    assert np.isin(inside, idx).all()
    assert idx.size < 0.15 * t.size
    # outside the window each 20 ms stretch keeps its smallest and largest sample
    for a in (0, 1000, 24980):
        seg = slice(a, a + 20)
        assert {a + int(np.argmin(y[seg])), a + int(np.argmax(y[seg]))} <= set(idx.tolist())
    assert idx[0] == 0 and idx[-1] == t.size - 1


def test_the_blocking_phase_keeps_its_1_ms_samples_in_a_25_s_run():
    fig = traces_page.figure([_bench_run("ftac", 0), _bench_run("pid", 1)], "bench")
    ref = fig["data"][0]
    assert ref["name"] == "reference" and ref["x"][-1] < 25.0    # no step at the last sample
    position = [tr for tr in fig["data"] if tr["name"] == "ftac" and tr["yaxis"] == "y"][0]
    x = np.array(position["x"])
    block = x[(x >= BLOCK[0] - 1e-9) & (x < BLOCK[1] - 1e-9)]
    assert block.size == 46 and np.allclose(np.diff(block), STEP)
    assert x.size < 0.3 * 25_000                                   # decimated elsewhere
    # one legend entry per run, shared by its three rows; dash patterns differ
    runs = [tr for tr in fig["data"][1:]]
    assert [tr["name"] for tr in runs if tr["showlegend"]] == ["ftac", "pid"]
    assert {tr["yaxis"] for tr in runs} == {"y", "y2", "y3"}
    assert len({tr["line"]["dash"] for tr in runs if tr["showlegend"]}) == 2
    # a run has one colour in all its rows, each run its own
    colours = {name: {tr["line"]["color"] for tr in runs if tr["name"] == name}
               for name in ("ftac", "pid")}
    assert all(len(c) == 1 for c in colours.values()) and colours["ftac"] != colours["pid"]
    labels = [b["label"] for b in fig["layout"]["updatemenus"][0]["buttons"]]
    assert labels == ["whole run"] + [f"shift {k} ({e:g} s)" for k, e in
                                      enumerate((5.0, 10.0, 15.0, 20.0), 1)]


def test_without_plotly_no_page_and_the_report_says_so(tmp_path, monkeypatch):
    monkeypatch.setattr(traces_page, "plotly_js", lambda: None)
    assert traces_page.write(tmp_path / "traces.html", []) is None
    assert not (tmp_path / "traces.html").exists()
    note = report.traces_note(None)
    assert "not written, plotly is not installed" in note and "href=" not in note
    assert "<a href='traces.html'>" in report.traces_note("traces.html")


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Appended to a copy of the page: after load, per plot the number of drawn
# trace lines (SVG paths with a shape), where --dump-dom shows it.
PROBE = """<script>window.addEventListener('load', () => setTimeout(() => {
  const plots = [...document.querySelectorAll('.js-plotly-plot')];
  document.body.setAttribute('data-probe', JSON.stringify(plots.map(p =>
    [...p.querySelectorAll('.scatterlayer path.js-line')]
      .filter(l => (l.getAttribute('d') || '').length > 20).length)));
}, 500));</script>"""


def _open(path):
    """(the DOM after load, the console messages) of ``path`` in headless Chromium."""
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                           "--window-size=1400,1000", "--virtual-time-budget=10000",
                           "--enable-logging=stderr", "--v=0", "--dump-dom", path.as_uri()],
                          capture_output=True, text=True, timeout=120)
    return proc.stdout, re.findall(r":CONSOLE[^\]]*\] (.*)", proc.stderr)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium (Debian: apt-get install "
                    "chromium)")
def test_the_page_draws_its_plots_offline_without_a_console_error(tmp_path):
    pytest.importorskip("plotly")
    runs = [_bench_run(name, k) for k, name in enumerate(("ftac", "adaptive", "pid"))]
    page = traces_page.write(tmp_path / "traces.html", [
        ("Bench", "three runs", traces_page.figure(runs, "bench")),
        ("Two of them", "", traces_page.figure(runs[:2], "bench"))])
    text = page.read_text()
    # nothing fetched: no element with a source or a link outside the page
    ours = text.replace(traces_page.plotly_js(), "")
    assert "<script>" in ours and not re.search(r"\b(src|href)=", ours)
    probe = tmp_path / "probe.html"
    probe.write_text(text.replace("</body>", PROBE + "</body>"))
    dom, console = _open(probe)
    assert console == []
    found = re.search(r'data-probe="([^"]*)"', dom)
    assert found, "Chromium ran no probe"
    # per plot: the reference and three rows per run, each a drawn line
    assert json.loads(html.unescape(found.group(1))) == [1 + 3 * 3, 1 + 3 * 2]
    # the same probe sees an error the page would raise
    broken = tmp_path / "broken.html"
    broken.write_text(text.replace("</body>", "<script>no_such_function()</script></body>"))
    assert any("no_such_function" in m for m in _open(broken)[1])
