"""Is a preset robust to the host's coupling? An FMI host that couples as
libcosim does (Jacobi: every FMU steps on the others' outputs of the step
before) puts one communication step of delay in the loop, which our
Gauss-Seidel master does not. This check runs a preset on its own plant (the
actuator and scenario its tuning record names; the idealised bench for a
preset no tuning run wrote), nominal, with and without the tuning's 100 N
load, both couplings, and judges it by its own tuning limits (cosim tune's
constraints, with the --max-* bounds of its Reproduce line) on the Jacobi
runs: overshoot, steady error under the load, shift quality, and fewer than
1 % of each hold's samples at the duty limit; a failed run or an unsettled
shift of either coupling fails it too.

The tuning judges the same limits on its variants with and without the
delay; this check is the nominal plant alone, for every shipped preset, so a
preset shipped without tuning (a default, the paper's set) is judged too."""

import math
from contextlib import ExitStack

import pandas as pd

from ..setup import scenario as scenario_mod
from ..setup.actuator import Actuator
from .study import dask_client
from .tuning import objective, variants as variants_mod

JACOBI = "_delay"   # the tag of objective.aggregate's Jacobi metrics


def own_setting(name):
    """(Actuator, scenario name, stop time or None, constraints) a preset is
    judged on: its tuning record's and its Reproduce line's limits, else the
    idealised bench and cosim tune's default limits."""
    rec, words = variants_mod.record(name), variants_mod.command(name) or []
    bounds = {key: float(variants_mod.option(words, f"--max-{key.replace('_', '-')}"))
              for key in ("steady_error", *objective.SHIFT_CONSTRAINTS)
              if variants_mod.option(words, f"--max-{key.replace('_', '-')}") is not None}
    actuator = Actuator.from_record({k: rec[k] for k in ("sensing", "loads", "estimator",
                                                         "plant") if k in rec})
    limits = objective.constraints(bounds.pop("steady_error", None), **bounds)
    return actuator, rec.get("scenario", "bench"), rec.get("stop_time"), limits


def check(name, out_dir, stop_time=None, flavour=None, workers=None, scheduler=None,
          actuator=None, client=None):
    """{"preset", "actuator", "passed", "violated": [constraint names], and the
    Jacobi metrics (SI)} of one preset on its own nominal plant; the runs are
    stored under ``out_dir``/NAME (a rerun reuses them). ``stop_time`` caps the
    scenario (default: the tuning record's, else the scenario's). ``actuator``
    judges it on another actuator by the same limits (an untuned default on the
    real loads the docs offer it for); its runs go under ``out_dir``/NAME-SUFFIX.
    ``client``: a Dask client to run on (one for many checks: a cluster's start
    costs more than a check's runs), else one of ``workers`` for this check."""
    own, scen_name, recorded, limits = own_setting(name)
    folder = str(name) if actuator is None else f"{name}{actuator.suffix()}"
    actuator = own if actuator is None else actuator
    scen = scenario_mod.load(scen_name)
    stop = stop_time or recorded or scen.stop_time
    objective.check_scenario(scen, stop)
    nominal = pd.DataFrame([{}], index=pd.RangeIndex(1, name="sample"))
    with ExitStack() as held:
        if client is None:
            client = held.enter_context(dask_client(workers, scheduler))
        obj = objective.CosimObjective(name, scen, nominal, out_dir / folder, client,
                                       stop_time=stop,
                                       flavour=flavour, actuator=actuator)
        metrics = obj.evaluate_many([{}])[0]
    judged = {c.metric: metrics.get(c.metric + JACOBI, metrics.get(c.metric, math.nan))
              for c in limits}
    violated = [c.name for c in limits if c.violation(judged) > 0]
    return {"preset": str(name), "actuator": actuator.label(), "passed": not violated,
            "violated": violated, "settling_mean": metrics["settling_mean" + JACOBI],
            **judged}


def table(results):
    """A Markdown table of check() results, display units."""
    head = ("| preset | actuator | passes | settling [s] | overshoot [mm] | hold at limit [%] "
            "| steady error [mm] | violated |")
    lines = [head, "|" + "---|" * 8]
    for r in results:
        lines.append(f"| {r['preset']} | {r['actuator']} | {'yes' if r['passed'] else 'no'} | "
                     f"{r['settling_mean']:.4g} | {r['overshoot_max'] * 1e3:.4g} | "
                     f"{r['hold_at_limit_max'] * 100:.3g} | {r['steady_error_max'] * 1e3:.4g} | "
                     f"{', '.join(r['violated']) or '-'} |")
    return "\n".join(lines)
