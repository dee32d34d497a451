"""The results report: every controller on the paper's three scenarios, the
beta and s1 sweeps, the paper's figures, metrics tables and a claims table
(paper vs measured), as one self-contained HTML page."""

import base64
import html
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..engine import files, interrupts
from ..setup import scenario as scenario_mod
from ..setup.actuator import Actuator
from ..setup.registry import registry
from . import bound_limits, comparison, figures, metrics, traces_page
from .exact_sum import integral

SCENARIOS = ("slope", "square", "bench")
# The scenarios whose references step (a bound is a step's; slope is a ramp).
BOUND_SCENARIOS = ("square", "bench")
SWEEP_SCENARIO = "square"
SWEEP_STOP = 9.5           # s: one step up, one down, the disturbance from 6 s
BETAS = (0.85, 0.9, 0.95)
S1S = (1.0, 3.0, 5.0)
# (name, FTAC controller, conventional controller) for each parameter set
# (comparison.PRESET_SETS): the claims are judged on each; equal-effort tuning
# (cosim tune, docs/tuning.md) is the fair one. The controllers are the
# registry's (cosim.setup.registry): the paper's proposed and conventional ones.
_REG = registry()
PRESETS = tuple((label, _REG.proposed().base + suffix, _REG.conventional().base + suffix)
                for suffix, label, _ in comparison.PRESET_SETS)
# Figure-name suffix and the duty figure's controllers of each entry of PRESETS.
PRESET_FIGURES = tuple((tag, _REG.preset_sets(suffix))
                       for suffix, _, tag in comparison.PRESET_SETS)
# The FTAC on the bench's first shift and 2 s holding gear 2, sensing ideal vs
# position and loads off vs on, side by side (and the real actuator with one
# sample of delay).
ACTUATORS = ((Actuator(), "gauss-seidel"), (Actuator("position", "ideal"), "gauss-seidel"),
             (Actuator("ideal", "real"), "gauss-seidel"),
             (Actuator("position", "real"), "gauss-seidel"),
             (Actuator("position", "real"), "jacobi"))
ACTUATOR_STOP = 8.0
# The real actuator over the whole bench, for the interactive traces page: the
# synchroniser's blocking phase of every shift, inside the 25 s run.
WHOLE = Actuator("position", "real")


# The verdict's actuator (the README's): the tuned set made for its plant, on the bench.
VERDICT = Actuator("position", "real", plant="catalogue")
VERDICT_COLS = ["settling_mean", "settling_above_bound", "shift_time_mean", "engage_speed_max",
                "peak_force_max", "energy_mean", "hold_at_limit_share"]


class Data:
    """All runs of a report: runs[scenario] (one per controller); beta and s1
    sweeps of the FTAC, one list of runs per entry of PRESETS."""

    def __init__(self, runs, beta, s1, stop_time, actuators=(), whole=(), loads="ideal",
                 flavour=None, verdict=()):
        self.runs, self.beta, self.s1, self.stop_time = runs, beta, s1, stop_time
        self.actuators = list(actuators)   # one FTAC run per entry of ACTUATORS
        self.whole = list(whole)           # the FTAC on WHOLE (collect_whole)
        self.verdict = list(verdict)       # the tuned set on VERDICT (collect_verdict)
        self.verdict_bounds = comparison.bounds_of(
            [r for r in self.verdict if r.metrics], bound_limits.limits_for(VERDICT.loads),
            flavour) if self.verdict else []
        # the time-optimal bounds' rows of each stepping scenario (comparison.bounds_of),
        # within the limits of the runs' loads
        self.bounds = {name: comparison.bounds_of(runs[name], bound_limits.limits_for(loads),
                                                  flavour)
                       for name in BOUND_SCENARIOS if name in runs}

    def by(self, scenario, label):
        return next(r for r in self.runs[scenario] if r.label == label)


def _stop(scen, stop_time, cap=None):
    stop = scen.stop_time if stop_time is None else min(stop_time, scen.stop_time)
    return stop if cap is None else min(stop, cap)


def collect(stop_time=None, log=None, flavour=None, plant="paper"):
    """Every run of the page, on the plant parameter set ``plant`` (--plant)."""
    base = Actuator(plant=plant)
    runs = {}
    for name in SCENARIOS:
        scen = scenario_mod.load(name)
        runs[name] = comparison.run_cases(scen, comparison.controller_cases(),
                                          stop_time=_stop(scen, stop_time), log=log,
                                          flavour=flavour, actuator=base)
    sweep = scenario_mod.load(SWEEP_SCENARIO)
    stop = _stop(sweep, stop_time, SWEEP_STOP)
    beta = [comparison.run_cases(sweep, [(f"beta = {b:g}", ftac, {"beta": b}) for b in BETAS],
                                 stop_time=stop, log=log, flavour=flavour, actuator=base)
            for _, ftac, _ in PRESETS]
    s1 = [comparison.run_cases(sweep, [(f"s1 = {v:g}", ftac, {"s1": v}) for v in S1S],
                               stop_time=stop, log=log, flavour=flavour, actuator=base)
          for _, ftac, _ in PRESETS]
    return Data(runs, beta, s1, stop_time, collect_actuators(stop_time, log, flavour, plant),
                collect_whole(stop_time, log, flavour, plant), base.loads, flavour,
                collect_verdict(stop_time, log, flavour))


def verdict_presets():
    """The tuned set made for VERDICT's plant, in rank order."""
    return comparison.tuned_set(VERDICT)


def collect_verdict(stop_time=None, log=None, flavour=None):
    """Each preset of verdict_presets() on the bench on VERDICT (the README's verdict)."""
    bench = scenario_mod.load("bench")
    return comparison.run_cases(bench, comparison.controller_cases(verdict_presets()),
                                stop_time=_stop(bench, stop_time), log=log, flavour=flavour,
                                actuator=VERDICT)


def actuator_label(actuator, algorithm):
    return actuator.label() + (", one sample of delay" if algorithm == "jacobi" else "")


def collect_actuators(stop_time=None, log=None, flavour=None, plant="paper"):
    """The FTAC on each entry of ACTUATORS (bench, first ACTUATOR_STOP seconds)."""
    bench = scenario_mod.load("bench")
    stop = _stop(bench, stop_time, ACTUATOR_STOP)
    return [run for actuator, algorithm in ACTUATORS for run in comparison.run_cases(
        bench, [(actuator_label(replace(actuator, plant=plant), algorithm), ADAPTIVE[0], {})],
        stop_time=stop, log=log, flavour=flavour, actuator=replace(actuator, plant=plant),
        algorithm=algorithm)]


def collect_whole(stop_time=None, log=None, flavour=None, plant="paper"):
    """The FTAC on WHOLE over the whole bench (capped at ``stop_time``)."""
    bench = scenario_mod.load("bench")
    actuator = replace(WHOLE, plant=plant)
    return comparison.run_cases(bench, [(actuator_label(actuator, "gauss-seidel"), ADAPTIVE[0],
                                         {})], stop_time=_stop(bench, stop_time), log=log,
                                flavour=flavour, actuator=actuator)


# ---------------------------------------------------------------- claims
TOL = 0.25   # relative: a measured time "matches" the paper's within 25 %
NEGLIGIBLE = 1e-3  # overshoot differences below 0.1 % of the step count as equal


def _smaller(a, b, step):
    return a < b - NEGLIGIBLE * abs(step)


def _step_size(run):
    steps = run.metrics["steps"]
    return steps[0]["to"] - steps[0]["from"] if steps else 0.0


def _row(run):
    return comparison.summary_row(run)


def window(run, t0, t1):
    """IAE and max |e| of a run over [t0, t1)."""
    t = run.col("time")
    sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
    x = run.col(metrics.position_column(run.frame))
    ae = np.abs(x[sel] - run.col("reference.x_ref")[sel])
    return integral(ae, t[sel]), float(np.max(ae))


def _times_claim(fast, slow, paper_fast, paper_slow):
    """Verdict on 'FTAC settles in paper_fast, conventional in paper_slow'."""
    if math.isnan(fast) or math.isnan(slow):
        return "not reproduced", "a controller does not settle within the 2 % band"
    close = (abs(fast - paper_fast) <= TOL * paper_fast
             and abs(slow - paper_slow) <= TOL * paper_slow)
    ratio = slow / fast
    if close and ratio > 1.0:
        return "reproduced", f"both within {TOL:.0%} of the paper's times; ratio {ratio:.2f}"
    if ratio >= 1.4:
        return "partly", (f"FTAC {ratio:.2f}x faster, but the times differ from the paper's by "
                          f"more than {TOL:.0%}")
    return "not reproduced", f"ratio conventional/FTAC = {ratio:.2f}"


def _both(a_ok, b_ok, a_text, b_text):
    if a_ok and b_ok:
        return "reproduced", f"{a_text} and {b_text}"
    if a_ok or b_ok:
        return "partly", f"{a_text if a_ok else b_text}, but not {b_text if a_ok else a_text}"
    return "not reproduced", f"neither {a_text} nor {b_text}"


def _s(v):
    return "n/a" if math.isnan(v) else f"{v:.3f} s"


def claims(data):
    """[(claim, paper, [(measured, verdict, reason) per preset])]."""
    out = []
    stop_sq = _stop(scenario_mod.load("square"), data.stop_time)

    def per_preset(fn):
        return [fn(fast, slow) for _, fast, slow in PRESETS]

    def slope(f, c):
        rf, rc = _row(data.by("slope", f)), _row(data.by("slope", c))
        text = (f"IAE {rf['IAE'] * 1e3:.3f} vs {rc['IAE'] * 1e3:.3f} mm.s; overshoot after the "
                f"ramp {rf['overshoot_max'] * 1e3:.4f} vs {rc['overshoot_max'] * 1e3:.4f} mm")
        return (text,) + _both(rf["IAE"] < rc["IAE"], _smaller(
            rf["overshoot_max"], rc["overshoot_max"], _step_size(data.by("slope", f))),
            "smaller IAE (faster convergence)", "smaller overshoot")
    out.append(("Slope (Figs. 3-4): both track; FTAC converges faster, smaller overshoot",
                "qualitative", per_preset(slope)))

    def times(scen, pf, ps, first_only):
        def settle(name):
            if first_only:
                steps = data.by(scen, name).metrics["steps"]
                return steps[0]["settling_time"] if steps else float("nan")
            return _row(data.by(scen, name))["settling_mean"]

        def fn(f, c):
            tf, tc = settle(f), settle(c)
            what = "first step, before the disturbance" if first_only else "mean per shift"
            return (f"FTAC {_s(tf)}, conventional {_s(tc)} (2 % settling, {what})",) + \
                _times_claim(tf, tc, pf, ps)
        return fn
    out.append(("Square wave (Figs. 7-8): conventional settles in ~0.3 s, FTAC in ~0.15 s",
                "0.15 s vs 0.3 s", per_preset(times("square", 0.15, 0.3, True))))

    def disturbance(f, c):
        if stop_sq <= 6.0:
            return ("run too short for the disturbance at 6 s", "not reproduced", "not measured")
        (iae_f, max_f), (iae_c, max_c) = (window(data.by("square", n), 6.0, min(stop_sq, 10.0))
                                          for n in (f, c))
        text = (f"after 6 s: max |e| {max_f * 1e3:.4f} vs {max_c * 1e3:.4f} mm, IAE "
                f"{iae_f * 1e3:.4f} vs {iae_c * 1e3:.4f} mm.s")
        return (text,) + _both(max_f < max_c, iae_f < iae_c, "smaller peak error",
                               "smaller integrated error")
    out.append(("Square wave: under the disturbance at 6 s FTAC has smaller overshoot and error",
                "qualitative (amplitude not given; ours: 100 N step)", per_preset(disturbance)))

    def sweep(runs_by_preset, values, name):
        res = []
        for runs in runs_by_preset:
            rows = [_row(r) for r in runs]
            iae = [r["IAE"] for r in rows]
            st = [r["settling_mean"] for r in rows]
            over = [r["overshoot_max"] for r in rows]
            text = "; ".join(f"{name} = {v:g}: settle {_s(s)}, IAE {i * 1e3:.3f} mm.s, "
                             f"overshoot {o * 1e3:.4f} mm"
                             for v, s, i, o in zip(values, st, iae, over, strict=True))
            res.append((text, iae, st, over, [r.get("hold_at_limit_share", 0.0) for r in rows]))
        return res

    beta = sweep(data.beta, BETAS, "beta")
    out.append(("beta = 0.9 gives the best accuracy and convergence of {0.85, 0.9, 0.95} "
                "(Figs. 9-10)", "qualitative", [(text,) + _best_of(BETAS, 1, iae, st, chat, "beta")
                                                for text, iae, st, _, chat in beta]))
    s1 = sweep(data.s1, S1S, "s1")
    out.append(("s1 = 1 best of {1, 3, 5}; overshoot grows with s1 (Figs. 11-12)",
                "qualitative", [
                    (text,) + _both(_smaller(over[0], over[1], _step_size(runs[0]))
                                    and _smaller(over[1], over[2], _step_size(runs[0])),
                                    min(iae) == iae[0],
                                    "overshoot grows with s1", "s1 = 1 has the smallest IAE")
                    for (text, iae, _, over, _), runs in zip(s1, data.s1, strict=True)]))
    out.append(("Bench (Fig. 14): conventional ~0.3 s per shift, FTAC ~0.2 s",
                "0.2 s vs 0.3 s", per_preset(times("bench", 0.2, 0.3, False))))

    def target(f, c):
        rf, rc = _row(data.by("bench", f)), _row(data.by("bench", c))
        pairs = zip(data.by("bench", f).metrics["steps"], data.by("bench", c).metrics["steps"],
                    strict=True)
        ratio = min((b["settling_time"] / a["settling_time"] for a, b in pairs), default=math.nan)
        hold = rf.get("hold_at_limit_share", float("nan"))
        text = (f"smallest per-shift ratio {ratio:.2f}; "
                f"overshoot {rf['overshoot_max'] * 1e3:.4f} vs "
                f"{rc['overshoot_max'] * 1e3:.4f} mm; FTAC hold samples at the limit "
                f"{100 * hold:.1f} %")
        ok = [ratio >= 1.4, not _smaller(rc["overshoot_max"], rf["overshoot_max"],
                                         _step_size(data.by("bench", f))),
              hold == 0.0]
        if all(ok):
            return text, "reproduced", "all three hold"
        failed = [n for n, k in zip(("1.4x faster", "no more overshoot", "no hold chatter"), ok,
                                    strict=True) if not k]
        return text, "partly" if any(ok) else "not reproduced", "fails: " + ", ".join(failed)
    out.append(("Acceptance target on the bench: FTAC settles each shift >= 1.4x faster than the "
                "conventional controller, no more overshoot, no chatter while holding",
                ">= 1.4x, no chatter", per_preset(target)))
    return out


def _best_of(values, k, iae, st, chat, name):
    """Verdict on 'values[k] is best': smallest IAE and settling time; a value
    that chatters (hold samples at the duty limit) cannot be the best."""
    verdict = _both(_argmin(iae) == k, _argmin(st) == k, f"{name} = {values[k]:g} has the "
                    "smallest IAE", f"{name} = {values[k]:g} settles fastest")
    if verdict[0] == "reproduced" or chat[k] > 0:
        return verdict
    clean = [j for j in range(len(values)) if chat[j] == 0]
    noisy = [f"{name} = {values[j]:g}: {100 * chat[j]:.0f} %" for j in range(len(values))
             if chat[j] > 0]
    if noisy and all(iae[k] <= iae[j] and st[k] <= st[j] for j in clean):
        return "partly", (f"faster values chatter while holding (hold samples at the duty "
                          f"limit: {'; '.join(noisy)}); of the chatter-free ones {name} = "
                          f"{values[k]:g} is best")
    return verdict


def _argmin(values):
    vals = [math.inf if math.isnan(v) else v for v in values]
    return vals.index(min(vals))


# ---------------------------------------------------------------- figures
ADAPTIVE = (_REG.proposed().base, _REG.conventional().base)


def _pick(data, scenario, labels):
    return [data.by(scenario, n) for n in labels]


def make_figures(data, fig_dir, log=None):
    """[(section, caption, png)] for the paper's Figs. 3-15 and the chatter views;
    a line on ``log`` per figure (drawing them all takes seconds)."""
    out = []

    def add(section, caption, fig, stem):
        out.append((section, caption, figures.save(fig, fig_dir, stem)))
        if log:
            print(f"  figure {len(out)}: {stem}", file=log, flush=True)

    def stop(name):
        return _stop(scenario_mod.load(name), data.stop_time)

    def both(section, caption, plot, scenario, stem, pair=False):
        """The figure for the equal-effort tuned presets, then the same for
        the shipped defaults beside it (the README leads with the tuned
        comparison; the paper's figures are of the defaults)."""
        for (preset, ftac, conv), (tag, labels) in zip(PRESETS[:2], PRESET_FIGURES[:2],
                                                       strict=True):
            runs = _pick(data, scenario, (ftac, conv) if pair else labels)
            add(section, f"{caption} ({preset})", plot(runs, f"{caption} ({preset})"),
                stem + tag)

    win = figures.zoom_windows(scenario_mod.load("slope"), stop("slope"))
    both("slope", "Fig. 3: slope, tracking", lambda r, t: figures.tracking(r, t, win), "slope",
         "fig03_slope_tracking")
    both("slope", "Fig. 4: slope, error", lambda r, t: figures.tracking_error(r, t, win),
         "slope", "fig04_slope_error")
    both("slope", "Fig. 5: slope, virtual control alpha1 and fork velocity x2",
         lambda r, t: figures.alpha1_and_velocity(r, t, win), "slope", "fig05_slope_alpha1",
         pair=True)
    both("slope", "Fig. 6: slope, estimates a1_hat, a2_hat, kappa_hat", figures.estimates,
         "slope", "fig06_slope_estimates", pair=True)
    s_stop = stop("square")
    win = [w for w in (figures.zoom_windows(scenario_mod.load("square"), s_stop) + [(5.9, 6.5)])
           if w[0] < s_stop]
    both("square", "Fig. 7: square wave with the disturbance at 6 s, tracking",
         lambda r, t: figures.tracking(r, t, win), "square", "fig07_square_tracking")
    both("square", "Fig. 8: square wave, tracking error",
         lambda r, t: figures.tracking_error(r, t, win), "square", "fig08_square_error")
    sw = scenario_mod.load(SWEEP_SCENARIO)
    win = figures.zoom_windows(sw, _stop(sw, data.stop_time, SWEEP_STOP))
    for (preset, _, _), (tag, _), beta, s1 in zip(PRESETS, PRESET_FIGURES, data.beta, data.s1,
                                                  strict=True):
        add("sweeps", f"Fig. 9: beta sweep, tracking ({preset})",
            figures.tracking(beta, f"Fig. 9: beta sweep ({preset})", win),
            f"fig09_beta_tracking{tag}")
        add("sweeps", f"Fig. 10: beta sweep, error ({preset})",
            figures.tracking_error(beta, f"Fig. 10: beta sweep ({preset})", win),
            f"fig10_beta_error{tag}")
        add("sweeps", f"Fig. 11: s1 sweep, tracking ({preset})",
            figures.tracking(s1, f"Fig. 11: s1 sweep ({preset})", win), f"fig11_s1_tracking{tag}")
        add("sweeps", f"Fig. 12: s1 sweep, error ({preset})",
            figures.tracking_error(s1, f"Fig. 12: s1 sweep ({preset})", win),
            f"fig12_s1_error{tag}")
    b_stop = stop("bench")
    win = figures.zoom_windows(scenario_mod.load("bench"), b_stop)
    both("bench", "Fig. 14: bench, fork displacement over four shifts",
         lambda r, t: figures.tracking(r, t, win), "bench", "fig14_bench_tracking")
    both("bench", "Fig. 15: bench, fork force and motor torque",
         lambda r, t: figures.force_and_torque(r, t, win), "bench", "fig15_bench_force_torque")
    hold = win + ([(8.0, 8.05)] if b_stop > 8.05 else [])
    for (preset, ftac, _), (_, labels) in zip(PRESETS, PRESET_FIGURES, strict=True):
        add("chatter", f"Duty on the bench ({preset}); zooms: the first shift, and 50 ms "
            "holding gear 2", figures.duty(_pick(data, "bench", labels),
                                           f"bench: duty u ({preset})", hold),
            f"bench_duty_{ftac}")
    if data.actuators:
        for caption, fig, stem in actuator_figures(data.actuators, data.stop_time):
            add("actuator", caption, fig, stem)
    return out


def actuator_figures(runs, stop_time=None):
    """[(caption, figure, stem)] of the collect_actuators() runs (docs/figures
    has them: ``figures.save(fig, "docs/figures", stem)`` for each)."""
    a_stop = _stop(scenario_mod.load("bench"), stop_time, ACTUATOR_STOP)
    shift = [w for w in ((4.95, 5.4),) if w[0] < a_stop]
    held = [(max(a_stop - 1.0, 0.0), a_stop)]
    return [("The first shift: sensing ideal vs position, loads off vs on",
             figures.tracking(runs, "bench: fork position, sensing and loads", shift),
             "actuator_tracking"),
            ("Holding gear 2: fork position error (the hold ripple), last second",
             figures.tracking_error(runs, "bench: hold ripple of the fork", held),
             "actuator_hold_ripple"),
            ("Duty: the shift and the last second of holding",
             figures.duty(runs, "bench: duty u, sensing and loads", shift + held),
             "actuator_duty")]


# ---------------------------------------------------------------- HTML
CHATTER_COLS = ("hold_at_limit_share", "hold_u_std_max", "u_tv_per_s", "saturated_fraction",
                "control_effort", "electrical_energy")
BENCH_COLS = ("settling_mean", "settling_max", "settling_above_bound", "overshoot_max",
              "ss_error_max", "IAE", "shift_time_mean", "engage_speed_max", "peak_force_max",
              "second_bump_ratio_max", "energy_mean", "copper_loss_mean", "peak_current_max",
              "temp_rise_max")
ACTUATOR_COLS = ("settling_max", "overshoot_max", "hold_at_limit_share", "hold_u_std_max",
                 "hold_ripple_max", "u_tv_per_s")
ACTUATOR_NOTES = f"""<p>The shipped FTAC on the bench's first shift and the hold after it
(first {ACTUATOR_STOP:g} s), with the controller reading the plant's exact x, v, a or
only the fork position sensor (10 um resolution, 5 um noise) through the StateEstimator's
Kalman filter (<code>--sensing position</code>), on the idealised plant or with the real loads
(stiction, detents, 0.2 mm nut-fork backlash, synchroniser blocking, back-driving, stiff stops,
30 A current limit: <code>--loads real</code>); the last row adds one sample of delay
(Jacobi). Positions are the fork's. The targets on the real actuator: 2 % settling
within 0.25 s, overshoot below 0.5 mm, fewer than 1 % of hold samples at the duty limit,
hold ripple below 0.05 mm. docs/studies.md has the Monte Carlo figures.</p>"""
VERDICT_COLOUR = {"reproduced": "#d7f5d7", "partly": "#fff1c2", "not reproduced": "#f8d0d0"}
STYLE = """body{font-family:sans-serif;max-width:1300px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}td,th{border:1px solid #bbb;
padding:3px 6px;vertical-align:top}th{background:#eee}img{max-width:100%;border:1px solid #ddd}
figure{margin:1em 0}figcaption{font-size:13px;color:#444}code{background:#f3f3f3}
.scroll{overflow-x:auto;max-width:100%}"""


def scroll_box(table):
    """A table in a box that scrolls sideways: the widest tables (15-18 columns)
    are wider than a window, and the page itself must not be."""
    return f"<div class='scroll'>{table}</div>"


def html_table(rows, columns=None, spec=comparison.COLUMNS):
    cols = [c for c in spec if columns is None or c[0] in columns]
    head = "".join(f"<th>{html.escape(c)} [{html.escape(u)}]</th>" for c, u, _, _ in cols)
    body = "".join("<tr><td>" + html.escape(label) + "</td>" + "".join(
        f"<td>{comparison.fmt(vals[c])}</td>" for c, _, _, _ in cols) + "</tr>"
        for label, vals in rows)
    return scroll_box(f"<table><tr><th>controller</th>{head}</tr>{body}</table>")


def claims_table(rows):
    head = "<tr><th>paper's claim</th><th>paper</th>" + "".join(
        f"<th>measured: {html.escape(p)}</th><th>verdict</th>" for p, _, _ in PRESETS) + "</tr>"
    body = []
    for claim, paper, results in rows:
        cells = "".join(
            f"<td>{html.escape(text)}</td><td style='background:{VERDICT_COLOUR[v]}'>"
            f"<b>{v}</b><br>{html.escape(reason)}</td>" for text, v, reason in results)
        body.append(f"<tr><td>{html.escape(claim)}</td><td>{html.escape(paper)}</td>{cells}</tr>")
    return scroll_box(f"<table>{head}{''.join(body)}</table>")


def _with_bound(data, scenario):
    """The scenario's table, the time-optimal bound first where it has one."""
    return comparison.table(data.runs[scenario], data.bounds.get(scenario))


def _img(png):
    data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
    return f"<img src='data:image/png;base64,{data}' alt='{html.escape(Path(png).stem)}'>"


def traces_note(traces):
    """The line that links the interactive traces page (file name ``traces``),
    or says why there is none."""
    if not traces:
        return f"<p>{html.escape(traces_page.ABSENT)}</p>"
    return (f"<p><a href='{html.escape(traces)}'>Interactive traces</a> (beside this page): "
            "the bench's runs and the real actuator's, to zoom from the whole run into one "
            "shift.</p>")


def render(data, figs, command, notes_html="", scorecard_html="", traces=None, verdict_html=""):
    """The page; ``traces``: the file name of the interactive traces page
    beside it, None when it could not be written (traces_page.ABSENT)."""
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>FTAC paper "
             f"reproduction report</title><style>{STYLE}</style></head><body>",
             "<h1>Finite-time adaptive shift control: paper vs measured</h1>",
             f"<p>Generated by <code>{html.escape(command)}</code>. Every run: FMI 2.0 "
             "co-simulation (plant and controller FMUs, fmpy master, Gauss-Seidel, 1 ms "
             "communication step; the controller's duty is held over each step).</p>",
             traces_note(traces),
             "<h2>Bench: settling / overshoot / IAE</h2>",
             html_table(_with_bound(data, "bench"), BENCH_COLS),
             scorecard_html,
             verdict_html,
             "<h2>Claims</h2>", claims_table(claims(data)),
             "<p>Thresholds: a time matches the paper's when within "
             f"{TOL:.0%}; 'partly' when the ordering holds but a number or a second part "
             "does not. Sweeps vary one FTAC parameter on the square wave (first "
             f"{SWEEP_STOP:g} s), everything else as in the preset.</p>",
             "<h2>Chatter: what each parameter set does at 1 ms</h2>"]
    for name in ("bench", "square"):
        parts += [f"<h3>{name}</h3>", html_table(comparison.table(data.runs[name]), CHATTER_COLS)]
    parts.append(notes_html)
    sections = {"slope": "Slope (Figs. 3-6)", "square": "Square wave with disturbance "
                "(Figs. 7-8)", "sweeps": "Sensitivity to beta and s1 (Figs. 9-12)",
                "bench": "Bench scenario (Figs. 14-15)", "chatter": "Duty cycles",
                "actuator": "The real actuator: position sensing and real loads"}
    for key, title in sections.items():
        parts.append(f"<h2>{title}</h2>")
        if key == "actuator":
            parts += [ACTUATOR_NOTES, html_table(comparison.table(data.actuators), ACTUATOR_COLS)]
        if key in data.runs:
            parts.append(html_table(_with_bound(data, key)))
        if key == "sweeps":
            for (preset, _, _), beta, s1 in zip(PRESETS, data.beta, data.s1, strict=True):
                parts += [f"<h3>{html.escape(preset)}</h3>",
                          html_table(comparison.table(beta) + comparison.table(s1))]
        parts += [f"<figure>{_img(png)}<figcaption>{html.escape(cap)}</figcaption></figure>"
                  for sec, cap, png in figs if sec == key]
    parts += ["<h2>Metric definitions</h2><ul>"] + [
        f"<li><code>{html.escape(c)}</code> [{html.escape(u)}]: {html.escape(d)}</li>"
        for c, u, _, d in comparison.COLUMNS] + ["</ul></body></html>"]
    return "\n".join(parts)


VERDICT_HEAD = ("preset", "tuning objective [ms]", "best of each search [ms]", "spread [ms]",
                "stopped", "worst variant: settling [ms]", "worst: peak force [N]",
                "worst: energy [J]", "worst: engagement speed [m/s]", "slower than")


def verdict_section(data, records=()):
    """The README's verdict as measured here: the tuned set on VERDICT beside the
    bounds, then ``records``: one row of VERDICT_HEAD per preset from its
    [tuning] record (cosim.studies.tuning.searches.verdict_rows)."""
    if not data.verdict:
        return ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in VERDICT_HEAD)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
                   for row in records)
    return (f"<h2>The verdict: the tuned laws on the real actuator</h2><p>The presets tuned "
            f"for the {html.escape(VERDICT.label())} with equal effort (three searches each, "
            "docs/tuning.md) on the whole bench, beside the time-optimal bound and the bound "
            "within the same limits (the percentages are against it); then each preset's own "
            "tuning record: the searches' bests, the worst over the variants and corners it "
            "was tuned on (with and without one step of delay), and the laws it is slower "
            "than by more than both seed spreads and two communication steps (otherwise a "
            "tie).</p>"
            + html_table(comparison.table(data.verdict, data.verdict_bounds), VERDICT_COLS)
            + (scroll_box(f"<table><tr>{head}</tr>{body}</table>") if records else ""))


def write(out_dir, data, command="cosim report", scorecard_html="", log=None, records=()):
    """OUT/figures/*.png|svg and OUT/report.html of ``data`` (collect());
    returns the page's path. ``log``: a line per figure; ``records``: the
    verdict's rows of the tuned presets' records (verdict_section)."""
    out_dir = Path(out_dir)
    with interrupts.deferred():   # a signal now waits for the page to be complete
        figs = make_figures(data, out_dir / "figures", log)
        traces = traces_page.write(out_dir / traces_page.NAME, trace_sections(data), command)
        if traces is None:   # no stale page from an install that had plotly
            files.remove(out_dir / traces_page.NAME)
        page = out_dir / "report.html"
        files.write_text(page, render(data, figs, command, notes(data), scorecard_html,
                                      traces and traces.name, verdict_section(data, records)))
    interrupts.check()
    return page


def trace_sections(data):
    """The interactive page's sections (traces_page.render): the bench's runs
    and the real actuator's, those that finished."""
    out = []
    bench = [r for r in data.runs.get("bench", []) if r.metrics]
    if bench:
        paper = PRESET_FIGURES[-1][1]
        out.append(("Bench: every controller", "Four shifts 16.4 <-> 46.6 mm; the idealised "
                    "plant with exact x, v, a (the tables' runs). The paper's set starts "
                    f"hidden, its duty chattering between -1 and +1: {', '.join(paper)} in the "
                    "legend show it.", traces_page.figure(bench, "bench: every controller",
                                                          hidden=paper)))
    whole = [r for r in data.whole if r.metrics]
    if whole:
        out.append(("The real actuator over the whole bench", "The shipped FTAC with the "
                    "position sensor and the real loads. Zoom into a shift: the synchroniser "
                    "holds the sleeve at the blocker (the fork stands still while its force "
                    "rises) for some tens of ms, drawn at every 1 ms sample.",
                    traces_page.figure(whole, "bench: the real actuator, 25 s")))
    real = [r for r in data.actuators if r.metrics]
    if real:
        out.append(("The real actuator: the shipped FTAC, sensing and loads", "The first "
                    f"{ACTUATOR_STOP:g} s of the bench: exact state or the position sensor "
                    "through the Kalman filter, idealised or real loads (stiction, detents, "
                    "backlash, synchroniser blocking), and one sample of delay.",
                    traces_page.figure(real, "bench: the real actuator")))
    return out


def notes(data):
    """The "How to read this" section, from the runs' numbers: the bound, each
    tuned controller's distance to it, and what the presets are."""
    bench = dict(data.bounds.get("bench") or [])
    tie = comparison.TIE_STEPS
    if comparison.BOUND_LABEL not in bench:
        where = "<p>No bench shift settled: no time-optimal bound.</p>"
    else:
        free = bench[comparison.BOUND_LABEL]["settling_mean"]
        ref = bench.get(comparison.WITHIN_LABEL, bench[comparison.BOUND_LABEL])["settling_mean"]
        rows = {label: v for label, v in comparison.table(data.runs["bench"])}
        parts = []
        for name in PRESET_FIGURES[0][1]:
            v = rows.get(name, {}).get("settling_mean", math.nan)
            if math.isnan(v):
                parts.append(f"{html.escape(name)} does not settle every shift")
            elif v - ref < tie * 1e-3:
                parts.append(f"{html.escape(name)} ties with it ({v:.4g} s)")
            else:
                parts.append(f"{html.escape(name)} {v:.4g} s ({100 * (v / ref - 1):.3g} % above)")
        within = "" if comparison.WITHIN_LABEL not in bench else (
            "the fastest shift found that also meets the tuning's limits (the time-optimal "
            f"bound within limits: "
            f"{html.escape(', '.join(comparison.bounds_text(data.runs['bench'])))}) takes "
            f"{ref:.4g} s, and the percentages are against it: ")
        where = (f"<p>On the bench the fastest any law with |u| &lt;= 1 can settle a shift "
                 f"(full duty, one reversal, the plant's own limits) is {free:.4g} s; "
                 + within + "; ".join(parts) + f". Settling differences under {tie} communication "
                 "steps are ties.</p>")
    return ("<h2>How to read this</h2>" + where + "<ul>"
            "<li><b>Equal-effort tuning</b> (the <code>-tuned</code> presets): each "
            "controller's declared gains searched by <code>cosim tune</code> with the same "
            "method, budget, seed, plant variants and hard constraints; the preset files in "
            "<code>cosim/presets/</code> state how. This is the fair comparison; the shipped "
            "defaults and the paper's set are shown for the record (docs/tuning.md).</li>"
            "<li><b>The conventional adaptive controller</b> is the FTAC law with beta = 1 "
            "(one implementation, shiftact.ftac.FTACLaw), so the FTAC's search space "
            "contains it.</li>"
            "<li><b>Shift quality</b> (shift time, engagement speed, peak force, second bump, "
            "energy, copper loss, peak current, temperature rise): per shift phase, defined "
            "in cosim.analysis.shift and the metric definitions below.</li>"
            "<li><b>Overshoot</b> differences below 0.1 % of the step are treated as equal."
            "</li></ul>")
