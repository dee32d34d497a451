"""Run several controllers (or parameter variants) on one scenario and
tabulate their metrics: the engine behind ``cosim compare`` and ``cosim report``."""

import copy
import csv
import math
import sys

from ..engine import files, interrupts
from ..errors import UsageError
from ..setup import scenario as scenario_mod
from ..setup.registry import registry
from . import bound as bound_mod, bound_limits, metrics, shift
from .runs import run_scenario

# The preset sets compared, in this order: (the suffix of the preset names after
# each controller's base preset, the set's label, its figures' name suffix). The
# equal-effort tuned presets first, then the shipped defaults, the paper's set last.
PRESET_SETS = (("-tuned", "equal-effort tuning", "_tuned"), ("", "shipped defaults", ""),
               ("-paper", "paper's set", "_paperset"))


REAL_SET = "-tuned-real"   # the tuned set of the real actuator (cosim tune --loads real ...)


def tuned_set(actuator):
    """The tuned presets made for ``actuator``'s plant, in rank order: REAL_SET's,
    else the idealised set's (a real actuator's loads and sensing on a plant that
    only has those)."""
    reg = registry()

    def own(suffix):
        return [n for n in reg.preset_sets(suffix) if reg.presets[n].plant == actuator.plant]
    return own(REAL_SET) or own("-tuned")


def default_controllers(actuator=None):
    """The presets ``cosim compare`` runs by default: each set of PRESET_SETS,
    the controllers of the registry in rank order, the presets that exist. On
    a real actuator (not the idealised bench) the tuned set is the one made for
    its plant, REAL_SET (else the idealised set, if made for that plant), and
    the paper's set runs only on the paper's plant: a parameter set belongs to
    the plant it was tuned on."""
    reg = registry()
    if actuator is None or actuator.ideal:
        return tuple(name for suffix, _, _ in PRESET_SETS for name in reg.preset_sets(suffix))
    names = tuned_set(actuator)
    for suffix, _, _ in PRESET_SETS[1:]:
        names += [n for n in reg.preset_sets(suffix)
                  if suffix != "-paper" or actuator.plant == "paper"]
    return tuple(names)


class Run:
    """One finished simulation: label, controller, trace, parameters, metrics."""

    def __init__(self, label, controller, scen, frame, parameters, status, summary):
        self.label, self.controller, self.scenario = label, controller, scen
        self.frame, self.parameters, self.status = frame, parameters, status
        self.metrics = summary if frame is not None and len(frame) > 2 else None

    def col(self, name):
        return self.frame[name].to_numpy()

    def between(self, t0, t1):
        """A copy of this run whose trace holds t0 <= t < t1 only."""
        t = self.frame["time"]
        part = copy.copy(self)
        part.frame = self.frame[(t >= t0 - 1e-9) & (t < t1 - 1e-9)]
        return part


def run_cases(scenario, cases, stop_time=None, step=None, log=None, flavour=None,
              actuator=None, algorithm="gauss-seidel"):
    """cases: [(label, controller, {param: value})]; returns [Run] in order.
    ``flavour``: of the FMUs (cosim.setup.flavours); ``actuator``
    (cosim.setup.actuator.Actuator) is the same for every case. Progress goes to
    ``log`` (default: the sys.stderr of the call, not of the import)."""
    log = sys.stderr if log is None else log
    # a run's own progress line on a terminal: a 25 s run of slow FMUs, or on a busy
    # machine, would otherwise leave it silent for longer than the 15 s a report allows
    tty = bool(getattr(log, "isatty", lambda: False)())
    scen = scenario if isinstance(scenario, scenario_mod.Scenario) else scenario_mod.load(scenario)
    runs = []
    for label, controller, params in cases:
        if log:
            print(f"  {scen.name}: {label} ...", file=log, flush=True)
        result, frame, summary, _ = run_scenario(scen, controller=controller, stop_time=stop_time,
                                           step=step, overrides={"controller": params}
                                           if params else None, flavour=flavour,
                                           actuator=actuator, algorithm=algorithm,
                                           progress=tty)
        interrupts.check()   # stopped by a signal: nothing half-done is written
        runs.append(Run(label, controller, scen, frame, result.parameters,
                        result.status if not result.reason else
                        f"{result.status}: {result.reason}", summary))
    return runs


def controller_cases(names=None):
    names = default_controllers() if names is None else names
    known = registry().presets
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"unknown controller(s) {', '.join(unknown)} "
                         f"(have: {', '.join(known)})")
    return [(n, n, {}) for n in names]


def _nanmean(values):
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if len(vals) == len(values) and vals else float("nan")


def _nanmax(values):
    return max(values) if values and not any(math.isnan(v) for v in values) else float("nan")


TIE_STEPS = 2   # settling differences under this many communication steps are ties
SETTLE_DIGITS = 9   # settling times compared to the bound's to 1 ns

# (column, unit, scale, description); the table's columns in order.
COLUMNS = [
    ("settling_mean", "s", 1.0, "mean 2 % settling time per step (NaN if one never settles)"),
    ("settling_max", "s", 1.0, "largest 2 % settling time"),
    ("settling_above_bound", "%", 1.0, "mean settling time above the time-optimal bound "
     "within limits (cosim.analysis.bound_limits; without one, the unconstrained bound of "
     f"cosim.analysis.bound); differences under {TIE_STEPS} communication steps are ties"),
    ("rise_mean", "s", 1.0, "mean 10-90 % rise time"),
    ("overshoot_max", "mm", 1e3, "largest overshoot"),
    ("overshoot_pct_max", "%", 1.0, "largest overshoot, % of the step"),
    ("ss_error_max", "mm", 1e3, "largest |steady-state error| (mean e over a step's last "
     "0.5 s; steps shorter than 1 s have none)"),
    ("IAE", "mm.s", 1e3, "integral of |e|"),
    ("ISE", "mm2.s", 1e6, "integral of e^2"),
    ("ITAE", "mm.s2", 1e3, "integral of (t - t_edge)|e|"),
    ("rms_error", "mm", 1e3, "RMS of e"),
    ("max_abs_error", "mm", 1e3, "max |e| (includes the reference jumps)"),
    ("control_effort", "s", 1.0, "integral of u^2"),
    ("saturated_fraction", "%", 100.0, "time at the duty limit"),
    ("electrical_energy", "J", 1.0, "integral of V_bat u i"),
    ("u_tv_per_s", "1/s", 1.0, "total variation of u per second"),
    ("hold_at_limit_share", "%", 100.0, "hold-phase samples at the duty limit"),
    ("hold_u_std_max", "1", 1.0, "largest std(u) of a hold phase"),
    ("hold_ripple_max", "mm", 1e3, "largest peak-to-peak fork position of a hold phase"),
    ("hold_rattle_max", "mm", 1e3, "largest peak to peak of the nut's position relative to "
     "the fork's (plant.x - plant.x_fork: its rattle across the backlash) of a hold phase"),
    ("shift_time_mean", "s", 1.0, "mean time from the reference edge to engagement (the fork "
     f"within {shift.ENGAGE_DIST * 1e3:g} mm of the gear; cosim.analysis.shift)"),
    ("engage_speed_max", "m/s", 1.0, "largest sleeve (fork) speed at engagement"),
    ("peak_force_max", "N", 1.0, "largest |axial force| on nut or fork in a shift phase"),
    ("second_bump_ratio_max", "1", 1.0, "largest peak force after synchronisation over the "
     "synchronising force's peak"),
    ("energy_mean", "J", 1.0, "mean electrical energy from the supply per shift phase"),
    ("copper_loss_mean", "J", 1.0, "mean winding (copper) loss per shift phase"),
    ("peak_current_max", "A", 1.0, "largest |armature current| in a shift phase"),
    ("temp_rise_max", "K", 1.0, "largest winding temperature rise in a shift phase (n/a: the "
     "plant has no thermal model)"),
]
# Per-shift metrics (cosim.analysis.shift.KEYS) -> (table column, aggregate over the shifts).
SHIFT_COLUMNS = {"shift_time": ("shift_time_mean", "mean"), "engage_speed": ("engage_speed_max",
                 "max"), "peak_force": ("peak_force_max", "max"),
                 "second_bump_ratio": ("second_bump_ratio_max", "max"),
                 "energy": ("energy_mean", "mean"), "copper_loss": ("copper_loss_mean", "mean"),
                 "peak_current": ("peak_current_max", "max"), "temp_rise": ("temp_rise_max", "max")}
BOUND_LABEL = "time-optimal bound"
WITHIN_LABEL = "time-optimal bound within limits"


def summary_row(run):
    """One table row (SI values) of a run's metrics."""
    m = run.metrics
    steps = m["steps"]
    row = {
        "settling_mean": _nanmean([s["settling_time"] for s in steps]),
        "settling_max": _nanmax([s["settling_time"] for s in steps]),
        "rise_mean": _nanmean([s["rise_time"] for s in steps]),
        "overshoot_max": max((s["overshoot"] for s in steps), default=float("nan")),
        "overshoot_pct_max": max((s["overshoot_pct"] for s in steps), default=float("nan")),
        "ss_error_max": max((abs(s["steady_state_error"]) for s in steps
                             if not math.isnan(s["steady_state_error"])), default=float("nan")),
        "hold_u_std_max": max((h["u_std"] for h in m["hold"]), default=float("nan")),
        "hold_ripple_max": max((h["ripple"] for h in m["hold"]), default=float("nan")),
        "hold_rattle_max": max((h.get("rattle", float("nan")) for h in m["hold"]),
                               default=float("nan")),
    }
    for key, (column, how) in SHIFT_COLUMNS.items():
        values = [s.get(key, float("nan")) for s in steps]
        row[column] = _nanmean(values) if how == "mean" else _nanmax(values)
    # against the bound within limits, or the unconstrained one where the search found no
    # profile within them (its settling inf: "% above" it would read -100)
    within = m.get("bound_within")
    ref = within if within is not None and math.isfinite(within["settling_mean"]) else \
        m.get("bound")
    if ref is not None:   # to the ns: a run's settling times carry its edge times' rounding
        row["settling_above_bound"] = 100.0 * (round(row["settling_mean"], SETTLE_DIGITS)
                                               / round(ref["settling_mean"], SETTLE_DIGITS) - 1.0)
    row.update(m["run"])
    return row


def add_bound(runs):
    """Attach the time-optimal bound (cosim.analysis.bound) of the runs' plant
    and shifts to each run's metrics (the runs share plant and scenario, as
    compare's do); returns the bound's table row (label, SI values), or None."""
    done = [r for r in runs if r.metrics and r.metrics["steps"]]
    if not done:
        return None
    first = done[0]
    t = first.col("time")
    per_step = bound_mod.bounds(first.parameters.get("plant", {}), first.metrics["steps"],
                                step=float(t[1] - t[0]))
    settle = [b["settling_time"] for b in per_step]
    summary = {"settling_mean": sum(settle) / len(settle), "settling_max": max(settle),
               "per_step": per_step}
    for r in done:
        r.metrics["bound"] = summary
    return (BOUND_LABEL, {"settling_mean": summary["settling_mean"],
                          "settling_max": summary["settling_max"], "settling_above_bound": 0.0})


def add_bound_within(runs, limits, flavour=None, cache=None):
    """Attach the time-optimal bound within ``limits`` (cosim.analysis.bound_limits)
    of the runs' plant and shifts to each run's metrics, after add_bound (whose
    settling time scales its search); returns its table row (label, SI
    values: its own settling, engagement speed, force and energy), or None."""
    done = [r for r in runs if r.metrics and "bound" in r.metrics]
    if not done:
        return None
    first = done[0]
    t = first.col("time")
    h = float(t[1] - t[0])
    plant = first.parameters.get("plant", {})
    limits = bound_limits.with_current(limits, plant)
    edges = first.scenario.reference.edges(float(t[-1]) + 0.5 * h)
    memo = {}
    per_step = []
    for s, ub in zip(first.metrics["steps"], first.metrics["bound"]["per_step"], strict=True):
        phase = metrics.shift_end(s, edges) - s["t_edge"]
        key = (s["from"], s["to"], phase)
        if key not in memo:
            memo[key] = bound_limits.shift_bound(
                plant, s["from"], s["to"], limits, ub["settling_time"] / h, phase, h,
                flavour=flavour, cache=cache)
        per_step.append(memo[key])
    settle = [b["settling_time"] for b in per_step]
    summary = {"settling_mean": sum(settle) / len(settle), "settling_max": max(settle),
               "per_step": per_step, "limits": dict(limits)}
    for r in done:
        r.metrics["bound_within"] = summary
    row = {"settling_mean": summary["settling_mean"], "settling_max": summary["settling_max"],
           "settling_above_bound": 0.0,
           "overshoot_max": _nanmax([b.get("overshoot", math.nan) for b in per_step])}
    for key, (column, how) in SHIFT_COLUMNS.items():
        values = [b.get(key, math.nan) for b in per_step]
        row[column] = _nanmean(values) if how == "mean" else _nanmax(values)
    return WITHIN_LABEL, row


def bounds_of(runs, limits, flavour=None, cache=None):
    """The bound rows of the runs, unconstrained first: [(label, SI values)]."""
    rows = [add_bound(runs)]
    rows.append(add_bound_within(runs, limits, flavour, cache) if rows[0] else None)
    return [r for r in rows if r is not None]


def bound_note(rows, runs):
    """One line: which controllers settle within TIE_STEPS communication steps
    of the bound within limits (else the unconstrained one), which tie with
    it, and the nearest one otherwise."""
    bounds = {label: v for label, v in rows if label in (BOUND_LABEL, WITHIN_LABEL)}
    if not bounds:
        return "No time-optimal bound: no run settled a shift."
    label = WITHIN_LABEL if WITHIN_LABEL in bounds else BOUND_LABEL
    ref = bounds[label]["settling_mean"]
    tie = tie_step(runs)
    others = [(name, v["settling_mean"]) for name, v in rows
              if name not in bounds and not math.isnan(v["settling_mean"])]
    tied = [name for name, v in others if v - ref < tie]
    text = (f"Time-optimal bound (full duty, one reversal, this plant): "
            f"{bounds[BOUND_LABEL]['settling_mean']:.4g} s mean settling per shift")
    if label == WITHIN_LABEL:
        text += (f"; within the limits ({', '.join(bounds_text(runs))}): {ref:.4g} s, "
                 "against which the percentages are stated")
    text += (f"; ties (within {TIE_STEPS} communication steps, "
             f"{tie * 1e3:g} ms): {', '.join(tied) or 'none'}")
    if others and not tied:
        name, v = min(others, key=lambda lv: lv[1])
        text += f"; nearest: {name}, {v - ref:.4g} s ({100 * (v / ref - 1):.3g} %) above it"
    return text + "."


LIMIT_TEXT = {"overshoot": ("overshoot", 1e3, "mm"), "engage_speed": ("engagement", 1.0, "m/s"),
              "peak_force": ("force", 1e-3, "kN"), "energy": ("energy", 1.0, "J"),
              "current": ("current", 1.0, "A"), "hold": ("hold at the duty limit", 100.0, "%")}


def bounds_text(runs):
    """The limits of the runs' bound within limits, as short text items."""
    limits = next(r.metrics["bound_within"]["limits"] for r in runs
                  if r.metrics and "bound_within" in r.metrics)
    return [f"{LIMIT_TEXT[k][0]} <= {v * LIMIT_TEXT[k][1]:g} {LIMIT_TEXT[k][2]}"
            for k, v in limits.items()]


def tie_step(runs):
    """TIE_STEPS communication steps of the runs, in s."""
    t = next(r for r in runs if r.metrics).col("time")
    return TIE_STEPS * float(t[1] - t[0])


def table(runs, bound=None):
    """[(label, {column: value in display units})] for finished runs, after the
    ``bound`` row (add_bound) or rows (bounds_of) if given."""
    rows = [] if not bound else [bound] if isinstance(bound[0], str) else list(bound)
    out = [(label, {c: values.get(c, float("nan")) * scale for c, _, scale, _ in COLUMNS})
           for label, values in rows]
    for run in runs:
        row = summary_row(run) if run.metrics else {}
        out.append((run.label, {c: row.get(c, float("nan")) * scale
                                for c, _, scale, _ in COLUMNS}))
    return out


def fmt(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.4g}"


def write_csv(rows, path, spec=COLUMNS):
    """``rows`` as CSV, one column per entry of ``spec`` (COLUMNS' layout)."""
    with files.replacing(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller"] + [f"{c} [{u}]" for c, u, _, _ in spec])
        for label, vals in rows:
            w.writerow([label] + [repr(float(vals[c])) for c, _, _, _ in spec])


def markdown(rows, columns=None, spec=COLUMNS):
    """A Markdown table of ``rows`` (every column of ``spec`` unless ``columns``
    names some)."""
    cols = [c for c in spec if columns is None or c[0] in columns]
    head = "| controller | " + " | ".join(f"{c} [{u}]" for c, u, _, _ in cols) + " |"
    rule = "|" + "---|" * (len(cols) + 1)
    body = ["| " + label + " | " + " | ".join(fmt(vals[c]) for c, _, _, _ in cols) + " |"
            for label, vals in rows]
    return "\n".join([head, rule] + body)


def legend(spec=COLUMNS):
    return "\n".join(f"- `{c}` [{u}]: {d}" for c, u, _, d in spec)
