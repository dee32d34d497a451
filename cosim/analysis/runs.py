"""One run of a scenario: prepare it (cosim.setup.experiment), step it with
the observers it asks for, summarise the trace (cosim.analysis.metrics) and
write CSV + JSON. Shared by every command that simulates."""

import math
from pathlib import Path

from ..engine.progress import Progress
from ..engine.recording import Recorder, write_sidecar
from ..setup.experiment import prepare
from .metrics import summarise


def run_scenario(scenario, controller="ftac", stop_time=None, step=None,
                 algorithm="gauss-seidel", overrides=None, out_dir=None, system_file=None,
                 keep=True, progress=False, fmu_paths=None, pacer=None, flavour=None,
                 actuator=None):
    """Simulate; returns (RunResult, DataFrame or None, summary dict or None, files).

    The arguments are those of cosim.setup.experiment.prepare, plus: ``out_dir``
    for CSV + JSON, ``keep`` the trace in memory (the DataFrame and summary),
    ``progress`` on stderr, and a ``pacer`` (cosim.engine.pacing.Pacer) to run
    against the wall clock.
    """
    exp = prepare(scenario, controller, system_file, overrides, stop_time, step, algorithm,
                  fmu_paths, flavour, actuator)
    scen = exp.scenario
    sim = exp.simulation()
    files = {}
    if out_dir:
        out_dir = Path(out_dir)
        files = {"csv": out_dir / f"{scen.name}.csv", "json": out_dir / f"{scen.name}.json"}
    # Paced runs write the CSV at the end (or on Ctrl-C): a chunk of disk output
    # would otherwise stall the schedule by far more than one step.
    chunk = {"chunk": math.inf} if pacer else {}
    rec = Recorder(sim.columns, files.get("csv"), keep=keep, **chunk)
    observers = [rec] + [o for o in (pacer, Progress() if progress else None) if o]
    try:
        result = sim.run(exp.stop_time, exp.step, observers)
    finally:
        rec.close()
        sim.close()
    if pacer:
        result.realtime = pacer.report()
    frame = rec.frame() if keep else None
    summary = None
    if frame is not None and len(frame) > 1 and "plant.x" in frame:
        summary = summarise(frame, scen, result.parameters)
    if out_dir:
        write_sidecar(files["json"], result, scenario=scen.name, scenario_file=scen.source,
                      controller=exp.controller, fmus=exp.flavour,
                      actuator=exp.actuator.record() if exp.actuator else None,
                      system_file=exp.system.source,
                      components=exp.system.components, connections=exp.system.connections,
                      algorithm=algorithm, step=exp.step, stop_time=exp.stop_time, rows=rec.rows,
                      columns=rec.columns, summary=summary,
                      **({"realtime": result.realtime} if result.realtime else {}))
    return result, frame, summary, files
