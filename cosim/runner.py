"""Run one scenario with one controller: build FMUs if needed, apply
parameters, step, record, summarise. Shared by every command that simulates."""

import math
from pathlib import Path

from . import fmus, metrics, scenario as scenario_mod, ssp, system as system_mod
from .errors import UsageError
from .master import CoSimulation
from .results import Recorder, write_sidecar


def parse_set(items):
    """['controller.k2=150', ...] -> {'controller': {'k2': 150.0}}."""
    out = {}
    for item in items or []:
        target, sep, value = item.partition("=")
        inst, dot, name = target.partition(".")
        if not sep or not dot or not inst or not name:
            raise UsageError(f"--set expects instance.parameter=VALUE, got {item!r}")
        try:
            out.setdefault(inst, {})[name] = float(value)
        except ValueError:
            raise UsageError(f"--set {target}: {value!r} is not a number") from None
    return out


def merge(*layers):
    out = {}
    for layer in layers:
        for inst, params in layer.items():
            out.setdefault(inst, {}).update(params)
    return out


def resolve_fmus(system):
    """FMU name -> file: a value ending in .fmu is a file (relative to the system
    file's folder), used as it is; any other is one of ours, built if needed."""
    names = sorted(set(system.components.values()))
    ours = [n for n in names if not n.endswith(".fmu")]
    paths = fmus.ensure(ours)
    base = Path(system.source).parent
    paths.update({n: base / n for n in names if n.endswith(".fmu")})
    return paths


def summarise(frame, scen, parameters):
    """Per-step, hold-phase and whole-run metrics of a trace (cosim.metrics)."""
    t = frame["time"].to_numpy()
    x = frame["plant.x"].to_numpy()
    xr = frame["reference.x_ref"].to_numpy()
    # an edge exactly at the last sample still ends the segment before it
    edges = scen.reference.edges(t[-1] + 0.5 * (t[1] - t[0]))
    plant = parameters.get("plant", {})
    u_max = parameters.get("controller", {}).get("u_max", 1.0)
    summary = {"steps": metrics.step_metrics(t, x, xr, edges, x_initial=plant.get("x0", x[0]))}
    if "controller.u" in frame:
        u = frame["controller.u"].to_numpy()
        summary["hold"] = metrics.hold_metrics(t, u, edges, u_max=u_max)
        summary["run"] = metrics.run_metrics(
            t, x, xr, edges, u=u, i=frame["plant.i"].to_numpy() if "plant.i" in frame else None,
            V_bat=plant.get("V_bat"), u_max=u_max)
    return summary


def run_scenario(scenario, controller="ftac", stop_time=None, step=None,
                 algorithm="gauss-seidel", overrides=None, out_dir=None, system_file=None,
                 keep=True, progress=False, fmu_paths=None, pacer=None):
    """Simulate; returns (RunResult, DataFrame or None, summary dict or None, files).

    ``scenario`` may be an .ssp package (its system, parameters, reference and
    default experiment); ``system_file`` may be one (its system and parameters,
    with the scenario's reference, timing and parameters on top). With a
    package, ``controller`` is not used: the package names its controller.
    ``fmu_paths`` ({FMU name: path}) skips the build check (study workers).
    A pacer (cosim.realtime.Pacer) runs it against the wall clock.
    """
    if ssp.is_ssp(scenario) and system_file:
        raise UsageError("an .ssp package is the whole experiment: give no --system with it")
    package = ssp.SspSystem(scenario if ssp.is_ssp(scenario) else system_file) \
        if ssp.is_ssp(scenario) or ssp.is_ssp(system_file) else None
    if isinstance(scenario, scenario_mod.Scenario):
        scen = scenario
    else:
        scen = package.scenario() if ssp.is_ssp(scenario) else scenario_mod.load(scenario)
    if package:  # the package's FMUs and parameter values, no controller preset
        system, paths = package.system()
        preset = package.component_parameters()
    else:
        system = system_mod.load(system_file, controller)
        preset = {"controller": system_mod.CONTROLLERS[controller][1]} \
            if "controller" in system.components else {}
        paths = fmu_paths or resolve_fmus(system)
    params = merge(preset, scen.parameters, overrides or {})
    stop = scen.stop_time if stop_time is None else float(stop_time)
    h = scen.step if step is None else float(step)
    sim = CoSimulation(system, paths, scen, params, algorithm)
    files = {}
    if out_dir:
        out_dir = Path(out_dir)
        files = {"csv": out_dir / f"{scen.name}.csv", "json": out_dir / f"{scen.name}.json"}
    # Paced runs write the CSV at the end (or on Ctrl-C): a chunk of disk output
    # would otherwise stall the schedule by far more than one step.
    chunk = {"chunk": math.inf} if pacer else {}
    rec = Recorder(sim.columns, files.get("csv"), keep=keep, **chunk)
    try:
        result = sim.run(stop, h, rec, progress=progress, pacer=pacer)
    finally:
        rec.close()
        sim.close()
    frame = rec.frame() if keep else None
    summary = None
    if frame is not None and len(frame) > 1 and "plant.x" in frame:
        summary = summarise(frame, scen, result.parameters)
    if out_dir:
        write_sidecar(files["json"], result, scenario=scen.name, scenario_file=scen.source,
                      controller=controller, system_file=system.source,
                      components=system.components, connections=system.connections,
                      algorithm=algorithm, step=h, stop_time=stop, rows=rec.rows,
                      columns=rec.columns, summary=summary,
                      **({"realtime": result.realtime} if result.realtime else {}))
    return result, frame, summary, files
