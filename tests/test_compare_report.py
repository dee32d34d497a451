"""cosim compare / cosim report end to end, on short runs."""

import csv
import html
import importlib.util
import json
import math
import re
import shutil
import subprocess

import pandas as pd
import pytest

from cosim import cli
from cosim.analysis import bound, bound_limits, comparison, report
from cosim.analysis.report import PRESETS
from cosim.analysis.streamed import summarise
from cosim.setup import scenario


def _table(path):
    with open(path) as fh:
        return {row["controller"]: row for row in csv.DictReader(fh)}


def test_compare_tabulates_each_controller_like_its_own_run(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert cli.main(["compare", "bench", "--stop-time", "5.4", "--controllers",
                     "ftac,adaptive,pid", "--no-scorecard", "--out", str(out)]) == 0
    table = _table(out / "metrics.csv")
    # the physical limits first, every controller's settling measured against the one
    # within the tuning's limits (the idealised bench's: the overshoot bound)
    assert list(table) == [comparison.BOUND_LABEL, comparison.WITHIN_LABEL, "ftac", "adaptive",
                           "pid"]
    free = bound.shift_bound({}, 0.0164, 0.0466)["settling_time"]
    assert float(table.pop(comparison.BOUND_LABEL)["settling_mean [s]"]) == free
    within = bound_limits.shift_bound({}, 0.0164, 0.0466, bound_limits.limits_for("ideal"),
                                      free / 1e-3)
    row = table.pop(comparison.WITHIN_LABEL)
    assert float(row["settling_mean [s]"]) == within["settling_time"] >= free
    assert float(row["peak_force_max [N]"]) == within["peak_force"]
    assert float(row["overshoot_max [mm]"]) == pytest.approx(1e3 * within["overshoot"])
    assert within["overshoot"] <= bound_limits.OVERSHOOT
    for row in table.values():
        assert float(row["settling_above_bound [%]"]) == pytest.approx(
            100 * (float(row["settling_mean [s]"]) / within["settling_time"] - 1))
    assert "| ftac |" in capsys.readouterr().out
    md = (out / "metrics.md").read_text()
    assert md.count("\n| ") >= 3 and "settling_mean [s]" in md
    for stem in ("tracking", "error", "duty", "force_torque"):
        assert (out / f"{stem}.png").stat().st_size > 10_000
        assert (out / f"{stem}.svg").read_text().lstrip().startswith("<?xml")
    # the table row of a controller = metrics of a separate `cosim run` of it
    scen = scenario.load("bench")
    for name in ("adaptive", "pid"):
        assert cli.main(["run", "bench", "--controller", name, "--stop-time", "5.4", "--quiet",
                         "--out", str(tmp_path / name)]) == 0
        f = pd.read_csv(tmp_path / name / "bench.csv")
        summary = summarise(f, scen, {"plant": {"x0": 0.0164, "V_bat": 24.0}})
        (step,), run = summary["steps"], summary["run"]
        row = table[name]
        assert float(row["settling_mean [s]"]) == pytest.approx(step["settling_time"])
        assert float(row["overshoot_max [mm]"]) == pytest.approx(1e3 * step["overshoot"])
        assert float(row["IAE [mm.s]"]) == pytest.approx(1e3 * run["IAE"])
        assert float(row["electrical_energy [J]"]) == pytest.approx(run["electrical_energy"])
    # different controllers really ran: the three settling times differ
    assert len({table[n]["settling_mean [s]"] for n in table}) == 3


def test_the_reports_reading_notes_state_both_bounds(fmu_paths):
    from cosim.analysis import report
    scen = scenario.load("bench")
    names = report.PRESET_FIGURES[0][1]
    runs = comparison.run_cases(scen, [(n, n, {}) for n in names], stop_time=5.4, log=False)
    data = report.Data({"bench": runs}, [], [], 5.4)
    (free, within) = data.bounds["bench"]
    assert (free[0], within[0]) == (comparison.BOUND_LABEL, comparison.WITHIN_LABEL)
    text = report.notes(data).split("</p>")[0]
    assert f"{free[1]['settling_mean']:.4g} s;" in text
    assert f"overshoot &lt;= 0.5 mm) takes {within[1]['settling_mean']:.4g} s" in text
    for run in runs:   # each percentage or tie is against the bound within limits
        v = comparison.summary_row(run)["settling_mean"]
        if v - within[1]["settling_mean"] >= comparison.TIE_STEPS * 1e-3:
            assert f"{100 * (v / within[1]['settling_mean'] - 1):.3g} % above" in text
        else:
            assert f"{run.label} ties with it" in text


def test_compare_rejects_an_unknown_controller(tmp_path, capsys):
    assert cli.main(["compare", "bench", "--controllers", "ftac,nope", "--stop-time", "0.01",
                     "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]


@pytest.fixture(scope="module")
def python_report(tmp_path_factory):
    """The folder of one short report over the Python FMUs, which both report
    tests read (it is the module's longest run)."""
    out = tmp_path_factory.mktemp("report") / "python"
    assert cli.main(["report", "--stop-time", "0.3", "--samples", "2", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_report_is_one_self_contained_page(python_report):
    out = python_report
    page = (out / "report.html").read_text()
    srcs = re.findall(r"src='([^']*)'", page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    # nothing external: the one link is to the traces page beside it
    assert re.findall(r"href=['\"]?([^'\" >]*)", page) == (
        ["traces.html"] if (out / "traces.html").exists() else [])
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    # Figs. 3-8, 14, 15 for the tuned presets beside the shipped defaults
    assert len(srcs) == len(pngs) == 34
    assert {"fig14_bench_tracking_tuned.png", "fig14_bench_tracking.png"} <= set(pngs)
    # the scorecard: every bench controller, tuned ones first, and the best per column
    card = page.split("<h2>Side by side: disturbance, delay, robustness</h2>")[1].split("<h2>")[0]
    assert re.findall(r"<tr><td>([a-z-]+)</td>", card.split("Best per column")[0]) == \
        list(comparison.default_controllers())
    assert "<code>mc_meets_spec</code>" in card
    # the real actuator side by side: one row per sensing x loads (+ delay), three figures
    actuator = page.split("The real actuator: position sensing and real loads")[1]
    for label in ("exact x, v, a, ideal loads", "position (kalman), ideal loads",
                  "exact x, v, a, real loads", "position (kalman), real loads",
                  "position (kalman), real loads, one sample of delay"):
        assert f"<td>{label}</td>" in actuator
    assert {"actuator_tracking.png", "actuator_hold_ripple.png", "actuator_duty.png"} <= set(pngs)
    assert all((out / "figures" / p.replace(".png", ".svg")).exists() for p in pngs)
    # the verdict: the tuned set made for the catalogue plant, with its records
    verdict = page.split("<h2>The verdict: the tuned laws on the real actuator</h2>")[1]
    verdict = verdict.split("<h2>")[0]
    for name in report.verdict_presets():
        assert verdict.count(f"<td>{name}</td>") == 2, name   # runs' table, records' table
    assert len(report.verdict_presets()) == 4
    claims = page.split("<h2>Claims</h2>")[1].split("</table>")[0]
    verdicts = re.findall(r"<b>(reproduced|partly|not reproduced)</b>", claims)
    assert len(verdicts) == 7 * len(PRESETS)
    # 0.3 s ends before the bench's first shift: its claims cannot be reproduced
    bench = claims.split("Bench (Fig. 14)")[1].split("</tr>")[0]
    assert re.findall(r"<b>([a-z ]+)</b>", bench) == ["not reproduced"] * len(PRESETS)


@pytest.mark.slow
def test_report_writes_the_traces_page_beside_it(python_report):
    """With plotly: traces.html beside the page, the bench's nine controllers and
    the real actuator, each run in three rows; without it, one line says so."""
    page = python_report / "traces.html"
    if importlib.util.find_spec("plotly") is None:
        assert not page.exists()
        assert "plotly is not installed" in (python_report / "report.html").read_text()
        return
    text = page.read_text()
    assert re.findall(r"<h2>([^<]*)</h2>", text) == [
        "Bench: every controller", "The real actuator over the whole bench",
        "The real actuator: the shipped FTAC, sensing and loads"]
    spec = json.loads(re.search(r"<script type='application/json' id='traces'>(.*?)</script>",
                                text, re.S).group(1))
    names = [[tr["name"] for tr in fig["data"] if tr["showlegend"]] for fig in spec]
    assert names[0] == ["reference", *comparison.default_controllers()]
    assert len(names[1]) == 2 and len(names[2]) == 1 + 5
    assert all(len(fig["data"]) == 1 + 3 * (len(n) - 1) for fig, n in zip(spec, names,
                                                                         strict=True))


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Appended to a copy of the page: after layout, the page's and each scroll box's
# content width against its visible width, written where --dump-dom shows it.
PROBE = """<script>window.addEventListener('load', () => {
  const page = document.documentElement;
  const boxes = [...document.querySelectorAll('.scroll')];
  document.body.setAttribute('data-probe', JSON.stringify({
    page: [page.scrollWidth, page.clientWidth],
    boxes: boxes.map(b => [b.scrollWidth, b.clientWidth]),
    tables: document.querySelectorAll('table').length}));
});</script>"""


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium (Debian: apt-get install "
                    "chromium)")
def test_report_fits_a_1400_px_window(python_report, tmp_path):
    """Laid out by headless Chromium in a 1400 px window, the page is no wider
    than the window: every table sits in a box that scrolls sideways, and the
    widest ones do scroll there."""
    page = (python_report / "report.html").read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>"))
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                          "--window-size=1400,1000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'data-probe="([^"]*)"', dom)
    assert found, "Chromium laid out no page"
    layout = json.loads(html.unescape(found.group(1)))
    width, window = layout["page"]
    assert 1300 < window <= 1400 and width <= window
    assert len(layout["boxes"]) == layout["tables"]
    assert any(content > visible for content, visible in layout["boxes"])


@pytest.mark.slow
def test_report_speaks_to_its_reader(python_report):
    """No project-internal words (issue numbers, work items) on the page."""
    text = re.sub(r"<[^>]+>", " ", (python_report / "report.html").read_text())
    assert not re.search(r"\b(issue|session|helper)s?\b", text, re.I)


def test_claim_verdict_rules():
    from cosim.analysis import report
    assert report._times_claim(0.16, 0.31, 0.15, 0.3)[0] == "reproduced"
    assert report._times_claim(0.08, 0.32, 0.15, 0.3)[0] == "partly"       # ratio holds only
    assert report._times_claim(0.30, 0.31, 0.15, 0.3)[0] == "not reproduced"
    assert report._times_claim(0.15, math.nan, 0.15, 0.3)[0] == "not reproduced"
    b = (0.85, 0.9, 0.95)
    # the best value wins both -> reproduced; a faster value that chatters -> partly
    assert report._best_of(b, 1, [2, 1, 3], [2, 1, 3], [0, 0, 0], "beta")[0] == "reproduced"
    v, why = report._best_of(b, 1, [1, 2, 3], [1, 2, 3], [0.7, 0, 0], "beta")
    assert v == "partly" and "beta = 0.85: 70 %" in why
    assert report._best_of(b, 1, [1, 2, 3], [1, 2, 3], [0, 0, 0], "beta")[0] == "not reproduced"
    assert report._smaller(1e-3, 2e-3, 0.03) and not report._smaller(1e-6, 2e-6, 0.03)


@pytest.mark.slow
def test_report_over_the_native_fmus_is_the_same_page(tmp_path, python_report):
    out = tmp_path / "native"
    assert cli.main(["report", "--stop-time", "0.3", "--fmus", "native", "--samples", "2",
                     "--out", str(out)]) == 0
    pages = {"python": (python_report / "report.html").read_text(),
             "native": (out / "report.html").read_text()}
    assert "cosim report --stop-time 0.3 --fmus native --samples 2" in pages["native"]
    same = {f: re.sub(r"<code>cosim report[^<]*</code>", "", p) for f, p in pages.items()}
    assert same["native"] == same["python"]


def test_compare_runs_by_default_the_sets_made_for_the_actuators_plant():
    """A parameter set belongs to the plant it was tuned on: on a real actuator
    compare's default is the -tuned-real set made for its plant (else the
    idealised set, if made for it), the shipped defaults, and the paper's set
    only on the paper's plant; the idealised bench keeps its default."""
    from cosim.setup.actuator import Actuator
    from cosim.setup.registry import registry
    reg = registry()
    assert comparison.default_controllers(Actuator()) == comparison.default_controllers()
    defaults = list(reg.preset_sets(""))
    for plant in ("catalogue", "ironless", "paper"):
        names = list(comparison.default_controllers(
            Actuator(sensing="position", loads="real", plant=plant)))
        real = [n for n in reg.preset_sets(comparison.REAL_SET) if reg.presets[n].plant == plant]
        ideal = [n for n in reg.preset_sets("-tuned") if reg.presets[n].plant == plant]
        paper = list(reg.preset_sets("-paper")) if plant == "paper" else []
        assert names == (real or ideal) + defaults + paper, plant
        assert all(reg.presets[n].plant == plant for n in real or ideal)
    # (the catalogue plant has its own tuned set, four laws; the paper's real actuator none)
    catalogue = comparison.default_controllers(Actuator(loads="real", plant="catalogue"))
    assert sum(n.endswith(comparison.REAL_SET) for n in catalogue) == 4
    assert "ftac-tuned" in comparison.default_controllers(Actuator(loads="real"))


def test_the_reports_verdict_rows_say_who_is_slower_beyond_the_tie_rule():
    """searches.verdict_rows: a preset is slower than another only by a gap beyond
    both seed spreads and two steps (searches.tied)."""
    from cosim.studies.tuning import searches

    def rec(objective, bests):
        return {"settling_mean": objective, "seed_best": bests, "stopped": "converged",
                "settling_max_ideal": objective + 0.02, "peak_force_max": 2000.0,
                "energy_max": 30.0, "engage_speed_max": 0.1}
    records = {"a": rec(0.184, [0.184, 0.185, 0.290]), "b": rec(0.185, [0.185, 0.202]),
               "c": rec(0.206, [0.206, 0.2165]), "d": rec(0.188, [0.188, 0.1925])}
    rows = {r[0]: r for r in searches.verdict_rows(records, 1e-3)}
    assert [rows[n][-1] for n in "abcd"] == ["none", "none", "b, d", "none"]
    assert rows["a"][1:5] == ("184.00", "184.00 / 185.00 / 290.00", "106.00", "converged")
