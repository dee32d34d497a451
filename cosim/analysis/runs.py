"""One run of a scenario: prepare it (cosim.setup.experiment), step it with
the observers it asks for, summarise the trace (cosim.analysis.metrics) and
write CSV + JSON. Shared by every command that simulates.

The run itself (instantiation to the files in place) is deferred against
SIGINT/SIGTERM (cosim.engine.interrupts): a signal stops the loop at a step
boundary, the trace so far and a JSON saying ``interrupted`` are published,
and the caller decides when to raise (``interrupts.check()``).
"""

import math
import os
from pathlib import Path

from ..engine import interrupts
from ..engine.progress import Progress
from ..engine.recording import CSV_BYTES_PER_VALUE, Recorder, discard, publish, write_sidecar
from ..errors import UsageError
from ..setup.experiment import prepare
from .metrics import SUMMARY_COLUMNS, summarise

MAX_STEPS = 10 ** 8            # more steps than this need force=True (--force)
MAX_CSV_BYTES = 2 * 10 ** 9    # a larger estimated CSV needs force or decimate (--decimate)


def _size(nbytes):
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 1e3:.3g} kB"


def check_size(exp, n_columns, decimate=1, force=False, writes_csv=True):
    """Refuse (UsageError) a run of more than MAX_STEPS steps, or whose CSV
    would exceed MAX_CSV_BYTES, unless ``force``; the message gives the size."""
    if not (isinstance(decimate, int) and decimate >= 1):
        raise UsageError(f"--decimate must be a whole number >= 1, got {decimate!r}")
    rows = exp.steps // decimate + 1
    csv = rows * n_columns * CSV_BYTES_PER_VALUE
    if force:
        return
    what = f"{exp.steps:.3g} steps of {exp.step:g} s to {exp.stop_time:g} s"
    if exp.steps > MAX_STEPS:
        raise UsageError(f"{what} is more than {MAX_STEPS:.0e} steps"
                         + (f" (CSV about {_size(csv)})" if writes_csv else "")
                         + ": give --force to run it anyway")
    if writes_csv and csv > MAX_CSV_BYTES:
        raise UsageError(f"{what}: the CSV would be about {_size(csv)} (limit "
                         f"{_size(MAX_CSV_BYTES)}): give --decimate N to keep every Nth row, "
                         "or --force")


def check_out_dir(out_dir):
    """A folder the results can be written to, created if needed (UsageError if not)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".cosim-write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})") from None
    return out_dir


def run_scenario(scenario, controller="ftac", stop_time=None, step=None,
                 algorithm="gauss-seidel", overrides=None, out_dir=None, system_file=None,
                 keep=True, progress=False, fmu_paths=None, pacer=None, decimate=1,
                 force=False, flavour=None, actuator=None):
    """Simulate; returns (RunResult, DataFrame or None, summary dict or None, files).

    The arguments are those of cosim.setup.experiment.prepare, plus: ``out_dir``
    for CSV + JSON, ``keep`` the whole trace in memory (the DataFrame; without
    it only the columns the summary needs are kept), ``progress`` on stderr,
    a ``pacer`` (cosim.engine.pacing.Pacer) to run against the wall clock,
    ``decimate`` (record every Nth row) and ``force`` (past the size limits).
    ``result.nonfinite`` lists the columns that recorded a NaN or inf.
    """
    exp = prepare(scenario, controller, system_file, overrides, stop_time, step, algorithm,
                  fmu_paths, flavour, actuator)
    scen = exp.scenario
    files = {}
    if out_dir:
        out_dir = check_out_dir(out_dir)
        files = {"csv": out_dir / f"{scen.name}.csv", "json": out_dir / f"{scen.name}.json"}
    with interrupts.deferred():
        sim = exp.simulation()
        rec = None
        try:
            check_size(exp, len(sim.columns) + 1, decimate, force, writes_csv=bool(out_dir))
            # Paced runs write the CSV at the end (or on Ctrl-C): a chunk of disk
            # output would otherwise stall the schedule by far more than one step.
            chunk = {"chunk": math.inf} if pacer else {}
            rec = Recorder(sim.columns, files.get("csv"),
                           keep=True if keep else SUMMARY_COLUMNS, decimate=decimate, **chunk)
            observers = [rec] + [o for o in (pacer, Progress() if progress else None) if o]
            result = sim.run(exp.stop_time, exp.step, observers)
        except BaseException:
            if rec:
                rec.close()
            discard(*files.values())
            raise
        finally:
            sim.close()
        rec.close()
        result.nonfinite = rec.nonfinite
        if pacer:
            result.realtime = pacer.report()
        frame = rec.frame()
        summary = None
        if len(frame) > 1 and "plant.x" in frame and "reference.x_ref" in frame:
            summary = summarise(frame, scen, result.parameters)
        if not keep:
            frame = None
        if out_dir:
            write_sidecar(files["json"], result, scenario=scen.name, scenario_file=scen.source,
                          controller=exp.controller, fmus=exp.flavour,
                          actuator=exp.actuator.record() if exp.actuator else None,
                          system_file=exp.system.source,
                          components=exp.system.components,
                          connections=exp.system.connections, algorithm=algorithm,
                          step=exp.step, stop_time=exp.stop_time, rows=rec.rows,
                          columns=rec.columns,
                          **({"decimate": decimate} if decimate != 1 else {}),
                          summary=summary,
                          **({"realtime": result.realtime} if result.realtime else {}))
            publish(files["csv"], files["json"])
    return result, frame, summary, files
