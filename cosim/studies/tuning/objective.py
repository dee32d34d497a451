"""The co-simulation objective of ``cosim tune``: a batch of gain sets in, one
metrics dict per gain set out, computed from Monte Carlo studies
(cosim.studies.study) of the controller on M seeded plant variants.

Each gain set runs on every variant four times: with and without one sample
of delay (``gauss-seidel``, ``jacobi``), and without and with a constant load
of LOAD_FORCE on the fork from t = 0 (the scenario's own disturbance, if any,
gives way to it). The runs of a batch form two studies (one per algorithm)
whose samples are (gain set, variant, load) rows, run together
(cosim.studies.study.execute_many) and stored under DIR/evals, so a rerun
reuses every run that finished.
"""

import hashlib
import json
import math

import numpy as np
import pandas as pd

from ...analysis import metrics as metrics_mod
from ...errors import UsageError
from ...setup.scenario import Scenario
from ..study import Study, execute_many
from .engine import Constraint

LOAD_FORCE = 100.0          # N, the load of the steady-error constraint
STEADY_ERROR = 0.1e-3       # m, its default bound (cosim tune --max-steady-error)
ALGORITHMS = ("gauss-seidel", "jacobi")   # no delay; one sample of delay
OBJECTIVE = "settling_mean"

# The hard constraints, on every variant (metrics of aggregate()).
CONSTRAINTS = (
    Constraint("overshoot", "overshoot_max", 0.5e-3),          # m, without load
    Constraint("hold_at_limit", "hold_at_limit_max", 0.01, strict=True),  # every run
    Constraint("steady_error", "steady_error_max", STEADY_ERROR),   # m, under LOAD_FORCE
    Constraint("bad_runs", "bad_runs", 0.0),   # failed runs and shifts that never settle
)
# Optional shift-quality constraints (cosim.analysis.shift), on every shift of
# every run without the load, with and without the delay: name -> (metric, unit).
SHIFT_CONSTRAINTS = {"engage_speed": ("engage_speed_max", "m/s"),
                     "peak_force": ("peak_force_max", "N"), "energy": ("energy_max", "J")}


def constraints(steady_error=None, **bounds):
    """CONSTRAINTS, the steady error's bound ``steady_error`` (m) if given, plus
    a shift-quality Constraint for each of SHIFT_CONSTRAINTS given a bound
    (keyword = name, value in SI units; None: not constrained)."""
    unknown = set(bounds) - set(SHIFT_CONSTRAINTS)
    if unknown:
        raise ValueError(f"no shift-quality constraint {sorted(unknown)}")
    base = tuple(Constraint(c.name, c.metric, steady_error, c.strict)
                 if c.name == "steady_error" and steady_error is not None else c
                 for c in CONSTRAINTS)
    return base + tuple(Constraint(name, SHIFT_CONSTRAINTS[name][0], bound)
                        for name, bound in bounds.items() if bound is not None)


def check_scenario(scenario, stop_time):
    """Refuse a scenario whose steps are too short to measure a hold phase and
    a steady error, which would make every trial infeasible."""
    h = scenario.step
    edges = scenario.reference.edges(stop_time)
    need = max(2 * metrics_mod.SS_WINDOW, metrics_mod.HOLD_DELAY + 2 * h)
    longest = max((b - a for a, b in zip(edges, edges[1:] + [stop_time], strict=False)),
                  default=0.0)
    if longest < need:
        raise UsageError(f"scenario {scenario.name} up to {stop_time:g} s has no step that "
                         f"holds for {need:g} s (longest: {longest:g} s): hold chatter and "
                         "steady error cannot be measured; give a longer --stop-time")


def _with_step_disturbance(scenario):
    """The scenario with its disturbance as a step table (a 0 N step if it had
    none, which is the same signal), so that a sample can set time and force."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scenario.data.items()}
    dist = data.get("disturbance", {"type": "none"})
    if dist.get("type") == "none":
        data["disturbance"] = {"type": "step", "time": 0.0, "force": 0.0}
    return Scenario(data, scenario.source)


class CosimObjective:
    def __init__(self, controller, scenario, variants, out_dir, client, stop_time=None,
                 system_file=None, on_row=None, flavour=None, actuator=None, meter=None):
        self.controller, self.variants, self.client = controller, variants, client
        self.flavour, self.actuator = flavour, actuator
        self.stop_time, self.system_file, self.on_row = stop_time, system_file, on_row
        self.meter = meter   # the tuning run's progress (cosim.engine.progress.Meter)
        self.scenario = _with_step_disturbance(scenario)
        self.evals = out_dir / "evals"
        self.runs_per_trial = 2 * len(ALGORITHMS) * len(variants)
        self._first = None   # the first Study: its FMU files serve every later one

    def _samples(self, batch):
        """Rows (gain set i, variant j, load l) with id (i M + j) 2 + l."""
        base = self.scenario.data["disturbance"]
        rows = []
        for gains in batch:
            for values in self.variants.to_dict("records"):
                for load in (False, True):
                    row = dict(values, **{f"controller.{k}": v for k, v in gains.items()})
                    row["disturbance.time"] = 0.0 if load else float(base["time"])
                    row["disturbance.force"] = LOAD_FORCE if load else \
                        float(values.get("disturbance.force", base["force"]))
                    rows.append(row)
        return pd.DataFrame(rows, index=pd.RangeIndex(len(rows), name="sample"))

    def evaluate_many(self, batch):
        samples = self._samples(batch)
        key = hashlib.sha256(json.dumps(batch, sort_keys=True).encode()).hexdigest()[:16]
        studies = []
        for algorithm in ALGORITHMS:
            study = Study("tune", self.scenario, [self.controller], samples, {"gains": batch},
                          stop_time=self.stop_time, algorithm=algorithm,
                          system_file=self.system_file, flavour=self.flavour,
                          actuator=self.actuator, like=self._first)
            self._first = self._first or study
            studies.append((study, self.evals / f"{key}-{algorithm}"))
        # both algorithms' runs on the cluster together (no idle worker between them)
        tables = dict(zip(ALGORITHMS, execute_many(studies, client=self.client, progress=False,
                                                   on_row=self.on_row, meter=self.meter),
                          strict=True))
        per = 2 * len(self.variants)
        return [aggregate({a: t[(t["sample"] // per) == i] for a, t in tables.items()})
                for i in range(len(batch))]


def _max(values):
    v = np.asarray(values, float)
    v = v[~np.isnan(v)]
    return float(v.max()) if v.size else float("nan")


def aggregate(tables):
    """Metrics of one gain set from its rows ({algorithm: rows}); a run that
    failed, or a shift that never settled, counts in ``bad_runs`` and makes
    the settling means infinite."""
    out = {}
    bad = 0
    for algorithm, rows in tables.items():
        load = (rows["sample"] % 2).astype(bool)
        ok = rows["status"] == "ok"
        bad += int((~ok).sum() + (rows["n_unsettled"].fillna(0) > 0).sum())
        settle = rows.loc[~load, "settling_time_max"].where(ok[~load], math.inf)
        tag = "_ideal" if algorithm == ALGORITHMS[0] else "_delay"
        out[f"settling_mean{tag}"] = float(settle.mean()) if len(settle) else math.nan
        out[f"settling_max{tag}"] = float(settle.max()) if len(settle) else math.nan
        out[f"overshoot_max{tag}"] = _max(rows.loc[~load, "overshoot_max"])
        out[f"hold_at_limit_max{tag}"] = _max(rows["hold_at_limit_max"])
        out[f"steady_error_max{tag}"] = _max(rows.loc[load, "steady_error_max"])
        for metric, _ in SHIFT_CONSTRAINTS.values():
            out[f"{metric}{tag}"] = _max(rows.loc[~load, metric]) if metric in rows else math.nan
        out[f"run_wall_time_mean{tag}"] = float(rows["wall_time"].mean())
    out[OBJECTIVE] = out["settling_mean_ideal"]
    for name in ("overshoot_max", "hold_at_limit_max", "steady_error_max") + tuple(
            m for m, _ in SHIFT_CONSTRAINTS.values()):
        out[name] = _max([out[f"{name}_ideal"], out[f"{name}_delay"]])
    out["bad_runs"] = float(bad)
    return out
