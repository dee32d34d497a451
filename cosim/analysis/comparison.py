"""Run several controllers (or parameter variants) on one scenario and
tabulate their metrics: the engine behind ``cosim compare`` and ``cosim report``."""

import csv
import math
import sys

from ..engine import files
from ..engine import interrupts
from ..errors import UsageError
from ..setup import scenario as scenario_mod
from ..setup.system import CONTROLLERS
from .runs import run_scenario

# The equal-effort tuned presets first, then the shipped defaults, the paper's set last.
DEFAULT_CONTROLLERS = ("ftac-tuned", "adaptive-tuned", "pid-tuned", "ftac", "adaptive", "pid",
                       "ftac-paper", "adaptive-paper")


class Run:
    """One finished simulation: label, controller, trace, parameters, metrics."""

    def __init__(self, label, controller, scen, frame, parameters, status, summary):
        self.label, self.controller, self.scenario = label, controller, scen
        self.frame, self.parameters, self.status = frame, parameters, status
        self.metrics = summary if frame is not None and len(frame) > 2 else None

    def col(self, name):
        return self.frame[name].to_numpy()


def run_cases(scenario, cases, stop_time=None, step=None, log=None, flavour=None,
              actuator=None, algorithm="gauss-seidel"):
    """cases: [(label, controller, {param: value})]; returns [Run] in order.
    ``flavour``: of the FMUs (cosim.setup.flavours); ``actuator``
    (cosim.setup.actuator.Actuator) is the same for every case. Progress goes to
    ``log`` (default: the sys.stderr of the call, not of the import)."""
    log = sys.stderr if log is None else log
    scen = scenario if isinstance(scenario, scenario_mod.Scenario) else scenario_mod.load(scenario)
    runs = []
    for label, controller, params in cases:
        if log:
            print(f"  {scen.name}: {label} ...", file=log, flush=True)
        result, frame, summary, _ = run_scenario(scen, controller=controller, stop_time=stop_time,
                                           step=step, overrides={"controller": params}
                                           if params else None, flavour=flavour,
                                           actuator=actuator, algorithm=algorithm)
        interrupts.check()   # stopped by a signal: nothing half-done is written
        runs.append(Run(label, controller, scen, frame, result.parameters,
                        result.status if not result.reason else
                        f"{result.status}: {result.reason}", summary))
    return runs


def controller_cases(names=DEFAULT_CONTROLLERS):
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        raise UsageError(f"unknown controller(s) {', '.join(unknown)} "
                         f"(have: {', '.join(CONTROLLERS)})")
    return [(n, n, {}) for n in names]


def _nanmean(values):
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if len(vals) == len(values) and vals else float("nan")


def _nanmax(values):
    return max(values) if values and not any(math.isnan(v) for v in values) else float("nan")


# (column, unit, scale, description); the table's columns in order.
COLUMNS = [
    ("settling_mean", "s", 1.0, "mean 2 % settling time per step (NaN if one never settles)"),
    ("settling_max", "s", 1.0, "largest 2 % settling time"),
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
]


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
    }
    row.update(m["run"])
    return row


def table(runs):
    """[(label, {column: value in display units})] for finished runs."""
    out = []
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
