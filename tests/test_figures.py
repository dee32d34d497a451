"""The figures hide no data under their legends, and count runs in whole
numbers: checked on the laid-out figures (matplotlib, Agg), before saving."""

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("matplotlib")

from cosim.analysis import comparison, figures  # noqa: E402
from cosim.engine import files  # noqa: E402
from cosim.setup import scenario as scenario_mod  # noqa: E402
from cosim.studies import report as study_report  # noqa: E402
from cosim.studies.tuning import outputs  # noqa: E402


@pytest.fixture
def kept(monkeypatch):
    """The figures the code under test saves, kept open instead of written."""
    out = []
    monkeypatch.setattr(files, "save_figure", lambda fig, path, **kw: out.append(fig) or path)
    return out


def _clear_of_the_plots(fig, legend):
    fig.canvas.draw()
    box = legend.get_window_extent()
    return not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)


def _run(label, shift):
    t = np.arange(0.0, 6.0, 0.001)
    x = 0.0164 + 0.0302 / (1.0 + np.exp(-(t - 5.05 - shift) * 60.0))
    frame = pd.DataFrame({"time": t, "plant.x": x, "reference.x_ref": np.where(
        t >= 5.0, 0.0466, 0.0164), "controller.u": np.gradient(x)})
    return comparison.Run(label, "ftac", scenario_mod.load("bench"), frame, {}, "ok", None)


def test_trace_legends_sit_under_the_plots():
    runs = [_run(f"controller {k} with a long label", 0.01 * k) for k in range(5)]
    fig = figures.tracking(runs, "tracking", [(4.95, 5.4)])
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
    assert len(fig.legends[0].get_texts()) == 6          # the reference and five runs
    assert _clear_of_the_plots(fig, fig.legends[0])


def _lines(ax):
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def test_identical_traces_stay_visible_under_each_other():
    """Runs that follow each other exactly (ftac-paper and adaptive-paper on a
    shift): each is drawn with a dash pattern of its own and thinner than the
    one before, so the one beneath shows on both sides."""
    runs = [_run(name, 0.0) for name in ("ftac", "adaptive", "pid", "ftac-paper",
                                         "adaptive-paper")]
    fig = figures.tracking(runs, "tracking", [(4.95, 5.4)])
    for ax in fig.axes:
        drawn = [ln for ln in _lines(ax) if ln.get_label() != "reference"]
        assert [ln.get_label() for ln in drawn] == [r.label for r in runs]
        widths = [ln.get_linewidth() for ln in drawn]
        assert all(a > b for a, b in zip(widths, widths[1:], strict=False)), widths
        dashes = [str(ln.get_linestyle()) + str(ln._dash_pattern) for ln in drawn[:4]]
        assert len(set(dashes)) == 4


def test_a_chattering_duty_gets_a_plot_per_run():
    """Two duties chattering between -1 and +1 fill the same band: each run
    has its own row, and the legend still names every run."""
    runs = [_run(name, 0.0) for name in ("ftac-paper", "adaptive-paper", "pid-paper")]
    fig = figures.duty(runs, "duty", [(4.95, 5.4)])
    assert len(fig.axes) == 2 * len(runs)
    for k, run in enumerate(runs):
        for ax in fig.axes[2 * k:2 * k + 2]:
            assert [ln.get_label() for ln in _lines(ax)] == [run.label]
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [r.label for r in runs]


def test_the_reference_ends_where_the_response_does():
    """The bench's fifth edge lands on its last sample (t = 25 s): no figure
    draws that step, in the reference or in the error."""
    t = np.arange(0.0, 25.0005, 0.001)
    scen = scenario_mod.load("bench")
    xr = np.array([scen.reference(v)[0] for v in t])
    assert xr[-1] != xr[-2]                           # the phantom edge is in the trace
    frame = pd.DataFrame({"time": t, "plant.x": xr, "reference.x_ref": xr,
                          "controller.u": np.zeros_like(t)})
    run = comparison.Run("ftac", "ftac", scen, frame, {}, "ok", None)
    fig = figures.tracking([run], "tracking")
    ref, = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "reference"]
    assert ref.get_xdata()[-1] < 25.0 and ref.get_ydata()[-1] == pytest.approx(16.4)
    err = figures.tracking_error([run], "error")
    assert np.max(np.abs(_lines(err.axes[0])[0].get_ydata())) == 0.0


def test_histograms_count_whole_runs_with_legends_off_the_bars(kept, tmp_path):
    rng = np.random.default_rng(0)
    table = pd.DataFrame([dict(controller=c, status="ok", **{
        col: abs(rng.normal(0.15, 0.02)) for col, _, _ in study_report.HEADLINE})
        for c in ("ftac", "adaptive", "pid") for _ in range(7)])
    study_report.plots(table, tmp_path, [])
    fig, = kept
    counted = [ax for ax in fig.axes if ax.get_ylabel() == "runs"]
    assert len(counted) == 4
    for ax in counted:
        ticks = ax.get_yticks()
        assert np.array_equal(ticks, np.round(ticks)), ticks
        fig.canvas.draw()
        assert not ax.get_legend().get_window_extent().overlaps(ax.get_window_extent())


def test_the_sensitivity_grid_keeps_its_labels_apart(kept, tmp_path):
    """The grid laid out in inches (report.SENSITIVITY_MARGINS): no plot's tick labels,
    axis label or title reach into another plot, and the legend clears them all,
    with parameters whose values need an offset (J_equ ~ 1e-5)."""
    rng = np.random.default_rng(1)
    params = {"plant.R_a": 0.4933, "plant.J_equ": 2.5e-5, "plant.V_bat": 27.0}
    table = pd.DataFrame([dict(controller=c, status="ok", **{
        p: v * rng.uniform(0.8, 1.2) for p, v in params.items()}, **{
        col: abs(rng.normal(0.15, 0.02)) for col, _, _ in study_report.HEADLINE})
        for c in ("ftac", "pid") for _ in range(9)])
    study_report.plots(table, tmp_path, list(params))
    _, fig = kept
    assert len(fig.axes) == len(params) * len(study_report.HEADLINE)
    assert _clear_of_the_plots(fig, fig.legends[0])
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    for i, ax in enumerate(fig.axes):
        for j, box in enumerate(boxes):
            assert i == j or not box.overlaps(ax.get_window_extent()), (i, j)


def test_the_convergence_legend_is_off_the_trials(kept, tmp_path):
    records = [dict(trial=k, state="COMPLETE", objective=0.13 + 0.01 * (k % 7),
                    feasible=k % 3 == 0) for k in range(40)]
    outputs.plot_convergence(records, tmp_path, "tune")
    fig, = kept
    assert len(fig.legends) == 1 and _clear_of_the_plots(fig, fig.legends[0])
