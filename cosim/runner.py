"""Run one scenario with one controller: build FMUs if needed, apply
parameters, step, record, summarise. Shared by every command that simulates."""

from pathlib import Path

from . import fmus, metrics, scenario as scenario_mod, system as system_mod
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


def summarise(frame, scen, u_max=1.0):
    """Per-shift settling/overshoot and hold-phase duty statistics."""
    t = frame["time"].to_numpy()
    x = frame["plant.x"].to_numpy()
    xr = frame["reference.x_ref"].to_numpy()
    edges = scen.reference.edges(t[-1])
    x0 = scen.parameters.get("plant", {}).get("x0", x[0])
    summary = {"steps": metrics.step_metrics(t, x, xr, edges, x_initial=x0)}
    if "controller.u" in frame:
        summary["hold"] = metrics.hold_metrics(t, frame["controller.u"].to_numpy(), edges,
                                               t[-1], u_max=u_max)
    return summary


def run_scenario(scenario, controller="ftac", stop_time=None, step=None,
                 algorithm="gauss-seidel", overrides=None, out_dir=None, system_file=None,
                 keep=True, progress=False):
    """Simulate; returns (RunResult, DataFrame or None, summary dict or None, files)."""
    scen = scenario if isinstance(scenario, scenario_mod.Scenario) else scenario_mod.load(scenario)
    system = system_mod.load(system_file, controller)
    preset = {"controller": system_mod.CONTROLLERS[controller][1]} \
        if "controller" in system.components else {}
    params = merge(preset, scen.parameters, overrides or {})
    stop = scen.stop_time if stop_time is None else float(stop_time)
    h = scen.step if step is None else float(step)
    paths = resolve_fmus(system)
    sim = CoSimulation(system, paths, scen, params, algorithm)
    files = {}
    if out_dir:
        out_dir = Path(out_dir)
        files = {"csv": out_dir / f"{scen.name}.csv", "json": out_dir / f"{scen.name}.json"}
    rec = Recorder(sim.columns, files.get("csv"), keep=keep)
    try:
        result = sim.run(stop, h, rec, progress=progress)
    finally:
        rec.close()
        sim.close()
    frame = rec.frame() if keep else None
    summary = None
    if frame is not None and len(frame) > 1 and "plant.x" in frame:
        u_max = result.parameters.get("controller", {}).get("u_max", 1.0)
        summary = summarise(frame, scen, u_max)
    if out_dir:
        write_sidecar(files["json"], result, scenario=scen.name, scenario_file=scen.source,
                      controller=controller, system_file=system.source,
                      components=system.components, connections=system.connections,
                      algorithm=algorithm, step=h, stop_time=stop, rows=rec.rows,
                      columns=rec.columns, summary=summary)
    return result, frame, summary, files
