"""What a study's table says: the tidy files, a per-controller robustness
summary (percentiles, share meeting a spec, paired differences) and plots."""

import numpy as np
import pandas as pd

from ..engine import files

HEADLINE = (("settling_time_max", "settle [s]", 1.0),
            ("overshoot_max", "overshoot [mm]", 1e3),
            ("rms_error", "RMS error [mm]", 1e3),
            ("hold_at_limit_max", "hold duty at limit [%]", 1e2),
            ("hold_ripple_max", "hold ripple [mm]", 1e3))
SPEC_SETTLE = 0.3        # s
# the sensitivity grid's margins and gaps in inches (cosim.analysis.figures.legend_below):
# room for 7 pt tick labels, an 8 pt axis label under each plot and 9 pt column titles
SENSITIVITY_MARGINS = {"left": 0.55, "right": 0.15, "top": 0.35, "bottom": 0.45,
                       "wspace": 0.55, "hspace": 0.5}
# The files ``write`` adds to a study folder (cosim.studies.study has the others).
RESULTS, RESULTS_CSV = "results.parquet", "results.csv"   # one row per run
SUMMARY_MD, SUMMARY_CSV, PAIRED_CSV = "summary.md", "summary.csv", "paired.csv"
HISTOGRAMS, SENSITIVITY = "histograms.png", "sensitivity.png"
SPEC_OVERSHOOT = 0.5e-3  # m


def quantile(values, q):
    """Empirical quantile that is always one of the values (inf-safe: an
    unsettled run is +inf and interpolating towards it would give nan)."""
    v = np.asarray(values, float)
    return float(np.quantile(v, q, method="inverted_cdf")) if v.size else float("nan")


def meets_spec(table, settle=SPEC_SETTLE, overshoot=SPEC_OVERSHOOT):
    return (table["status"] == "ok") & (table["settling_time_max"] <= settle) & \
        (table["overshoot_max"] <= overshoot)


def summary(table, settle=SPEC_SETTLE, overshoot=SPEC_OVERSHOOT):
    """One row per controller: run counts, p50/p95/max of the headline metrics
    over its ok runs (display units), and the share of all its runs meeting the spec."""
    rows = []
    for c, g in table.groupby("controller", sort=False):
        ok = g[g["status"] == "ok"]
        row = {"controller": c, "runs": len(g), "ok": len(ok), "not ok": len(g) - len(ok)}
        for col, label, scale in HEADLINE:
            for name, q in (("p50", 0.5), ("p95", 0.95), ("max", 1.0)):
                row[f"{label} {name}"] = quantile(ok[col], q) * scale
        row["meets spec [%]"] = 100.0 * float(meets_spec(g, settle, overshoot).mean())
        rows.append(row)
    return pd.DataFrame(rows)


def paired(table):
    """Each controller against the first on the samples where both ran ok:
    median difference of each headline metric and the share it does better."""
    controllers = list(dict.fromkeys(table["controller"]))
    ok = table[table["status"] == "ok"].set_index(["sample", "controller"])
    rows = []
    for c in controllers[1:]:
        base, other = controllers[0], c
        idx = sorted(set(ok.xs(base, level="controller").index) &
                     set(ok.xs(other, level="controller").index))
        row = {"controller": f"{other} vs {base}", "paired samples": len(idx)}
        for col, label, scale in HEADLINE:
            a = ok.xs(base, level="controller").loc[idx, col].to_numpy(float)
            b = ok.xs(other, level="controller").loc[idx, col].to_numpy(float)
            with np.errstate(invalid="ignore"):
                d = b - a
            d = d[~np.isnan(d)]
            row[f"{label} median diff"] = quantile(d, 0.5) * scale
            row[f"{label} better [%]"] = 100.0 * float(np.mean(b < a)) if idx else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def markdown(frame, digits=4):
    """A DataFrame as a GitHub Markdown table (no extra dependency)."""
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.{digits}g}"
        return str(v)
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |",
             "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |"
              for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def write(table, out_dir, parameters, title, settle=SPEC_SETTLE, overshoot=SPEC_OVERSHOOT,
          best=0):
    """results.parquet/.csv, summary.md/.csv, paired.csv and the plots; returns
    the Markdown summary (with the ``best`` runs by worst settling time listed)."""
    with files.replacing(out_dir / RESULTS) as fh:
        table.to_parquet(fh, index=False)
    _csv(table, out_dir / RESULTS_CSV)
    summ = summary(table, settle, overshoot)
    _csv(summ, out_dir / SUMMARY_CSV)
    text = [f"# {title}", "",
            f"Spec: settling (2 % band, worst shift) <= {settle:g} s and overshoot <= "
            f"{overshoot * 1e3:g} mm. Percentiles over the runs with status ok; an unsettled "
            "shift counts as an infinite settling time.", "", markdown(summ)]
    pair = paired(table)
    if len(pair):
        _csv(pair, out_dir / PAIRED_CSV)
        text += ["", "Paired comparison on the same samples (negative difference = better "
                 "than the first controller):", "", markdown(pair)]
    if best:
        ok = table[table["status"] == "ok"]
        cols = ["sample", "controller"] + parameters + [c for c, _, _ in HEADLINE]
        top = ok.sort_values(["settling_time_max", "overshoot_max"]).head(best)[cols]
        text += ["", f"Best {len(top)} of {len(ok)} ok runs by worst settling time (SI units):",
                 "", markdown(top)]
    bad = table[table["status"] != "ok"]
    if len(bad):
        text += ["", f"Runs not ok ({len(bad)}):", "",
                 markdown(bad[["sample", "controller", "status", "error"]].head(20))]
    md = "\n".join(text) + "\n"
    files.write_text(out_dir / SUMMARY_MD, md)
    plots(table, out_dir, parameters)
    return md


def _csv(frame, path):
    with files.replacing(path, "w", newline="") as fh:
        frame.to_csv(fh, index=False)


def plots(table, out_dir, parameters):
    """histograms.png (headline metrics per controller) and sensitivity.png
    (each headline metric against each varied parameter)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from ..analysis import figures
    ok = table[table["status"] == "ok"]
    groups = list(ok.groupby("controller", sort=False))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    # strict=False: the 2x2 grid shows the first four of the five HEADLINE metrics
    for ax, (col, label, scale) in zip(axes.flat, HEADLINE, strict=False):
        finite = ok[col][np.isfinite(ok[col])] * scale
        bins = np.histogram_bin_edges(finite, bins=30) if len(finite) else 10
        for c, g in groups:
            v = g[col].to_numpy(float) * scale
            unsettled = int(np.sum(np.isinf(v)))
            ax.hist(v[np.isfinite(v)], bins=bins, alpha=0.55,
                    label=c + (f" ({unsettled} unsettled)" if unsettled else ""))
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))   # a count of runs
        figures.legend_above(ax)
    n_bad = int((table["status"] != "ok").sum())
    fig.suptitle(f"{len(table)} runs, {n_bad} not ok")
    fig.tight_layout()
    files.save_figure(fig, out_dir / HISTOGRAMS, dpi=110)
    if not parameters:
        return
    # one row per parameter, one column per metric: stays readable for many parameters
    fig, axes = plt.subplots(len(parameters), len(HEADLINE), squeeze=False, sharex="row",
                             sharey="col",
                             figsize=(3.3 * len(HEADLINE), 2.0 * len(parameters) + 0.6))
    for i, p in enumerate(parameters):
        for j, (col, label, scale) in enumerate(HEADLINE):
            ax = axes[i][j]
            for c, g in groups:
                y = g[col].to_numpy(float) * scale
                keep = np.isfinite(y)
                ax.plot(g[p].to_numpy(float)[keep], y[keep], ".", ms=4, alpha=0.7, label=c)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.tick_params(labelsize=7)
            ax.set_xlabel(p, fontsize=8, labelpad=1)
            if i == 0:
                ax.set_title(label, fontsize=9)
    figures.legend_below(fig, axes[0][0], fontsize=7, inches=SENSITIVITY_MARGINS)
    files.save_figure(fig, out_dir / SENSITIVITY, dpi=100)
