"""Figures of the paper's results section (matplotlib, Agg): overlaid traces of
several runs, each saved as PNG (for the HTML report) and SVG (for print).
Positions in mm, time in s."""


import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..engine import files  # noqa: E402
from .metrics import position_column  # noqa: E402

MM = 1e3


def zoom_windows(scen, stop):
    """A zoom on the first reference edge after t = 0 (the end of a ramp that
    starts at 0), where the controllers differ most."""
    edges = [e for e in scen.reference.edges(stop) if e + 0.05 < stop]
    later = [e for e in edges if e > 0.0]
    edge = later[0] if later else (edges[0] if edges else None)
    return [] if edge is None else [(max(0.0, edge - 0.05), min(stop, edge + 0.6))]


def _axes(windows, nrows=1, height=2.6):
    """A figure with one column for the whole run and one per zoom window."""
    ncols = 1 + len(windows)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(9.0, 4.2 * ncols), height * nrows + 0.6),
                             squeeze=False, gridspec_kw={"width_ratios": [2] + [1] * len(windows)})
    return fig, axes


def _zoom(axes_row, windows):
    for ax, (t0, t1) in zip(axes_row[1:], windows, strict=True):
        ax.set_xlim(t0, t1)
        ax.set_title(f"zoom {t0:g}-{t1:g} s", fontsize=9)


def _finish(fig, axes, title, ylabels, panels=False):
    for r, label in enumerate(ylabels):
        axes[r][0].set_ylabel(label)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for row in axes:
        for ax in row:
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)
    fig.suptitle(title, fontsize=11)
    legend_below(fig, *[row[0] for row in axes] if panels else [axes[0][0]])
    return fig


def _handles(*axes):
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    return handles, labels, min(len(labels), 3)


def legend_below(fig, ax, *more, fontsize=8, inches=None):
    """Lay the figure out with ``ax``'s legend in a band of its own under
    every plot, so that it hides no data (``loc="best"`` still sits on curves
    when every corner has some).

    ``inches``: the margins of ``ax``'s grid (left, right, top, bottom and the
    gaps wspace, hspace, in inches) instead of tight_layout, which measures
    every tick label of every plot: half the cost of a grid of 50 plots.
    ``more``: other plots whose lines the legend lists too."""
    handles, labels, ncol = _handles(ax, *more)
    legend = None
    if handles:
        legend = fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0),
                            ncol=ncol, fontsize=fontsize, frameon=False)
    # the legend's own layout gives its height: no need to draw the whole figure for it
    band = 0.0 if legend is None else \
        legend.get_window_extent(fig.canvas.get_renderer()).height / fig.bbox.height
    if inches is None:
        fig.tight_layout(rect=(0.0, band, 1.0, 1.0))
    else:
        _grid_in_inches(fig, ax, band, **inches)


def _grid_in_inches(fig, ax, band, left, right, top, bottom, wspace, hspace):
    nrows, ncols = ax.get_subplotspec().get_gridspec().get_geometry()
    width, height = fig.get_size_inches()
    bottom += band * height
    cell_w = (width - left - right - (ncols - 1) * wspace) / ncols
    cell_h = (height - top - bottom - (nrows - 1) * hspace) / nrows
    fig.subplots_adjust(left=left / width, right=1.0 - right / width, top=1.0 - top / height,
                        bottom=bottom / height, wspace=wspace / cell_w, hspace=hspace / cell_h)


def legend_above(ax, fontsize=8):
    """``ax``'s legend just above its plot, outside the data (for figures whose
    plots each have their own legend); tight_layout makes room for it."""
    handles, labels, ncol = _handles(ax)
    if handles:
        ax.legend(handles, labels, fontsize=fontsize, loc="lower left",
                  bbox_to_anchor=(0.0, 1.01), borderaxespad=0.0, frameon=False, ncol=ncol)


def _autoscale_y(ax, t, ys, t0, t1, pad=0.08):
    """Fit the y range to the data in [t0, t1], but to no less than a
    thousandth of the whole run's range: a hold's duty of 3e-14 is zero."""
    lo = hi = None
    whole = max((float(y.max() - y.min()) for y in ys if y.size), default=0.0)
    for y in ys:
        sel = y[(t >= t0) & (t <= t1)]
        if sel.size:
            lo = sel.min() if lo is None else min(lo, sel.min())
            hi = sel.max() if hi is None else max(hi, sel.max())
    if lo is not None:
        span = max(hi - lo, 1e-3 * whole) or max(abs(hi), 1e-9)
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - (0.5 + pad) * span, mid + (0.5 + pad) * span)


# Each run's dash pattern, in turn; with the widths of style() a trace that
# follows another exactly leaves the one beneath visible on both of its sides.
DASHES = ("-", (0, (6, 2)), (0, (4, 1.5, 1, 1.5)), (0, (1.5, 1.5)))


def style(i):
    """Line style of the i-th run of a plot: a dash pattern of its own and a
    line thinner than the one drawn before it, so no trace hides another."""
    return {"linestyle": DASHES[i % len(DASHES)], "lw": max(0.7, 2.8 - 0.35 * i)}


def shown(run):
    """``run`` as the figures draw it: without the samples from a reference
    edge that falls on the run's last samples (the bench's fifth edge lands on
    its stop time), which would show a step that no response follows."""
    t = run.col("time")
    if len(t) < 2:
        return run
    listed = run.scenario.reference.edges(t[-1])
    late = [e for e in run.scenario.reference.edges(t[-1] + 2 * (t[1] - t[0]))
            if not listed or e > listed[-1]]
    return run.between(t[0], late[0]) if late else run


def traces(runs, signals, ylabels, title, windows=(), reference=None, held=False, panels=False):
    """Rows of overlaid signals; ``signals`` are functions run -> array (display
    units); ``reference`` (run -> array) is drawn dashed in the first row;
    ``held`` draws row k's value over [t_{k-1}, t_k] (a sampled duty);
    ``panels`` gives each run rows of its own (for signals such as a
    chattering duty, where overlaid runs would fill the same band)."""
    runs = [shown(r) for r in runs]
    groups = [[run] for run in runs] if panels else [runs]
    rows = [(sig, group, label, g) for g, group in enumerate(groups)
            for sig, label in zip(signals, ylabels, strict=True)]
    fig, axes = _axes(windows, nrows=len(rows), height=1.5 if panels else 2.6)
    t = runs[0].col("time")
    for r, (sig, group, _, g) in enumerate(rows):
        for ax_i, ax in enumerate(axes[r]):
            ys = []
            if reference is not None and r == 0:
                ref = reference(runs[0])
                ax.plot(t, ref, color="k", ls=(0, (2, 2)), lw=0.9, label="reference", zorder=3)
                ys.append(ref)
            for k, run in enumerate(group):
                y = sig(run)
                ax.plot(run.col("time"), y, color=f"C{(g + k) % 10}", label=run.label,
                        drawstyle="steps-pre" if held else "default",
                        **({"lw": 0.9} if panels else style(k)))
                ys.append(y)
            if ax_i > 0:
                _autoscale_y(ax, t, ys, *windows[ax_i - 1])
        _zoom(axes[r], windows)
    if panels:   # each run's name over its first plot
        for r, (_, group, _, _) in enumerate(rows):
            axes[r][0].set_title(group[0].label, loc="left", fontsize=8)
    return _finish(fig, axes, title, [label for _, _, label, _ in rows], panels)


def position(run):
    return run.col(position_column(run.frame)) * MM


def reference(run):
    return run.col("reference.x_ref") * MM


def error(run):
    return (run.col(position_column(run.frame)) - run.col("reference.x_ref")) * MM


def tracking(runs, title, windows=()):
    return traces(runs, [position], ["position x [mm]"], title, windows, reference)


def tracking_error(runs, title, windows=()):
    return traces(runs, [error], ["error x - x_ref [mm]"], title, windows)


def duty(runs, title, windows=()):
    return traces(runs, [lambda r: r.col("controller.u")], ["duty u [1]"], title, windows,
                  held=True, panels=True)


def alpha1_and_velocity(runs, title, windows=()):
    """Paper Fig. 5: the virtual velocity command alpha1 against the fork velocity x2."""
    runs = [shown(r) for r in runs]
    fig, axes = _axes(windows)
    for ax in axes[0]:
        for k, run in enumerate(runs):
            ax.plot(run.col("time"), run.col("plant.v") * MM, color=f"C{k}",
                    label=f"{run.label}: x2", **style(2 * k))
            ax.plot(run.col("time"), run.col("controller.alpha1") * MM, color=f"C{k}",
                    label=f"{run.label}: alpha1", **style(2 * k + 1))
    _zoom(axes[0], windows)
    return _finish(fig, axes, title, ["velocity [mm/s]"])


def estimates(runs, title):
    """Paper Fig. 6: a1_hat, a2_hat, kappa_hat over time."""
    rows = [("controller.a1_hat", "a1_hat [1/s2]"), ("controller.a2_hat", "a2_hat [1/s]"),
            ("controller.kappa_hat", "kappa_hat [s3/m]")]
    return traces(runs, [lambda r, c=c: r.col(c) for c, _ in rows], [y for _, y in rows], title)


def force_and_torque(runs, title, windows=()):
    """Paper Fig. 15: axial fork load and motor torque K_t i."""
    def torque(run):
        return run.parameters["plant"]["K_t"] * run.col("plant.i")
    return traces(runs, [lambda r: r.col("plant.F_fork"), torque],
                  ["fork force F_fork [N]", "motor torque K_t i [N m]"], title, windows)


def save(fig, out_dir, stem):
    """Write stem.png and stem.svg; returns the PNG path."""
    out_dir = files.mkdir(out_dir)
    png = files.save_figure(fig, out_dir / f"{stem}.png", keep_open=True, dpi=110)
    files.save_figure(fig, out_dir / f"{stem}.svg")
    return png
