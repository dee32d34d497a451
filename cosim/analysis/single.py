"""One FMI 2.0 co-simulation FMU on its own, as fmpy's simulate_fmu runs it
(``cosim run FILE.fmu``): the DefaultExperiment's start, stop and step unless
given, inputs from a CSV in the FMI Cross-Check ``_in.csv`` format, every
output of every type recorded (integers as integers, booleans 0/1, strings
quoted).

Input interpolation follows the cross-check rules: a continuous Real input is
interpolated linearly between rows; a discrete variable (Integer, Boolean,
String, discrete Real) holds the value of the last row at or before the
communication point, the later of two rows with the same time (an event).
"""

import csv
import ctypes
import io
import math
import time
from pathlib import Path

from ..engine import files
from ..engine.instance import FmuError, FmuInstance, TypedPort, load, typed_value
from ..errors import UsageError


def experiment(md, stop_time=None, step=None):
    """(start, stop, step) from the arguments, else the DefaultExperiment, else
    fmpy's defaults (stop 1 s, step 10^(round(log10(stop - start)) - 3))."""
    de = md.defaultExperiment
    start = float(de.startTime) if de and de.startTime is not None else 0.0
    stop = stop_time if stop_time is not None else (
        float(de.stopTime) if de and de.stopTime is not None else start + 1.0)
    if stop <= start:
        raise UsageError(f"stop time {stop:g} is not after the start time {start:g}")
    if step is None:
        step = float(de.stepSize) if de and de.stepSize is not None else \
            10 ** (round(math.log10(stop - start)) - 3)
    if not step > 0:
        raise UsageError(f"--step must be > 0, got {step:g}")
    return start, stop, step


class Inputs:
    """The rows of an ``_in.csv`` file for the FMU's input variables."""

    def __init__(self, path, md):
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        if len(rows) < 2:
            raise UsageError(f"{path}: an input file needs a header and at least one row")
        header = [h.strip().strip('"') for h in rows[0]]
        by_name = {v.name: v for v in md.modelVariables if v.causality == "input"}
        unknown = [h for h in header[1:] if h not in by_name]
        if unknown:
            raise UsageError(f"{path}: not inputs of {md.modelName}: {', '.join(unknown)}")
        self.variables = [by_name[h] for h in header[1:]]
        try:
            self.times = [float(r[0]) for r in rows[1:]]
            self.values = [[typed_value(v, cell)
                            for v, cell in zip(self.variables, r[1:], strict=False)]
                           for r in rows[1:]]
        except (ValueError, IndexError, FmuError) as exc:
            raise UsageError(f"{path}: {exc}") from None
        if any(b < a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise UsageError(f"{path}: the times must not decrease")

    def at(self, t):
        """The input values at time t (the rules in the module docstring)."""
        times = self.times
        k = max((i for i, ti in enumerate(times) if ti <= t + 1e-12 * max(1.0, abs(t))),
                default=0)
        out = []
        for j, v in enumerate(self.variables):
            here = self.values[k][j]
            continuous = v.type == "Real" and v.variability == "continuous"
            if continuous and k + 1 < len(times) and times[k + 1] > times[k] and t > times[k]:
                nxt = self.values[k + 1][j]
                here = here + (nxt - here) * (t - times[k]) / (times[k + 1] - times[k])
            out.append(here)
        return out


def cell(value):
    """A CSV cell: reals as repr, integers as integers, booleans 0/1, strings quoted."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, str):
        return '"' + value.replace('"', '""') + '"'
    return repr(value)


def parse_sets(md, sets):
    """{variable: value} of ``--set NAME=VALUE`` (or INSTANCE.NAME=VALUE) by the variable's type."""
    by_name = {v.name: v for v in md.modelVariables}
    out = {}
    for item in sets:
        name, eq, text = item.partition("=")
        if not eq:
            raise UsageError(f"--set {item!r}: expected NAME=VALUE")
        if name not in by_name and "." in name and name.split(".", 1)[1] in by_name:
            name = name.split(".", 1)[1]
        if name not in by_name:
            raise UsageError(f"--set {item!r}: {md.modelName} has no variable {name!r}")
        v = by_name[name]
        if v.causality not in ("parameter", "input") and v.initial not in ("exact", "approx"):
            raise UsageError(f"--set {item!r}: {name} has causality {v.causality}")
        out[v.name] = (v, typed_value(v, text))
    return out


def simulate(path, out_csv, stop_time=None, step=None, input_csv=None, sets=()):
    """Run the FMU and write ``out_csv``; (status, reason, steps, wall time)."""
    md, _ = load(path)
    start, stop, h = experiment(md, stop_time, step)
    inputs = Inputs(input_csv, md) if input_csv else None
    values = parse_sets(md, sets)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    inst = FmuInstance(md.modelName, path)
    t0 = time.perf_counter()
    n = round((stop - start) / h)
    status, reason, done = "ok", "", 0
    buf = io.StringIO()
    buf.write(",".join(["time"] + [f'"{v.name}"' for v in outputs]) + "\n")
    try:
        typed = [([v for v, _ in values.values()], [x for _, x in values.values()])]
        if inputs:
            typed.append((inputs.variables, inputs.at(start)))
        inst.initialize(start, stop, {}, typed=typed)
        oport = TypedPort(inst, outputs)
        iport = TypedPort(inst, inputs.variables) if inputs else None
        buf.write(",".join([repr(start)] + [cell(x) for x in oport.get()]) + "\n")
        for k in range(n):
            t = start + k * h
            if iport:
                iport.set(inputs.at(t))
            step_status = inst._doStep(inst._component, ctypes.c_double(t),
                                       ctypes.c_double(start + (k + 1) * h - t), 1)
            if step_status == DISCARD:        # the FMU ends the simulation (FMI 2.0 4.2.3)
                last = _last_successful_time(inst)
                if last is not None and last > t:     # what it computed up to then is valid
                    done = k + 1
                    buf.write(",".join([repr(last)] + [cell(x) for x in oport.get()]) + "\n")
                reason = f"the FMU ended the simulation at t = {last if last else t:g} s " \
                    "(fmi2Discard)"
                break
            inst.check(f"fmi2DoStep at t = {t:g} s", "fmi2DoStep", step_status)
            done = k + 1
            buf.write(",".join([repr(start + done * h)] + [cell(x) for x in oport.get()]) + "\n")
    except FmuError as exc:
        status, reason = "failed", str(exc)
    finally:
        inst.close()
    _write(out_csv, buf.getvalue())
    return status, reason, done, time.perf_counter() - t0


DISCARD, LAST_SUCCESSFUL_TIME = 2, 2     # fmi2Discard, fmi2LastSuccessfulTime


def _last_successful_time(inst):
    """fmi2GetRealStatus(fmi2LastSuccessfulTime), or None if the FMU cannot say."""
    value = ctypes.c_double()
    fn = inst._raw("fmi2GetRealStatus")
    status = fn(inst._component, LAST_SUCCESSFUL_TIME, ctypes.byref(value))
    return value.value if status == 0 else None


def _write(path, text):
    """The trace, whole or not at all (cosim.engine.files)."""
    files.write_text(files.mkdir(Path(path).parent) / Path(path).name, text)
