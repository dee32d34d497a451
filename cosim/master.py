"""Fixed-step co-simulation master over FMI 2.0 CS FMUs (fmpy).

Row k of the trace holds, at t_k = t_0 + k h, the master's sources at t_k and
every FMU output readable at t_k (after the doStep that ended there), which
is the usual FMI master convention: a sampled controller's ``u`` in row k is
the duty the plant held over [t_{k-1}, t_k].

Orders:
- gauss-seidel: components step in system order, each reading the outputs
  its predecessors just produced (controller then plant: the duty computed
  from the samples at t_k drives the plant over [t_k, t_{k+1}]);
- jacobi: every component reads the values of t_k, then all step.
"""

import math
import operator
import sys
import time

from .fmu_instance import FmuError, FmuInstance
from .scenario import SOURCE_SIGNALS

ALGORITHMS = ("gauss-seidel", "jacobi")


class MasterError(ValueError):
    """The run cannot start: bad step, time, parameter or connection."""


class RunResult:
    def __init__(self):
        self.status = "not started"
        self.reason = None
        self.steps_done = 0
        self.wall_time = 0.0       # s, initialization included
        self.stepping_time = 0.0   # s, the stepping loop only
        self.stepping_cpu_time = 0.0   # s of this process's CPU in the loop (load-robust)
        self.guids = {}
        self.parameters = {}
        self.realtime = None   # pacing report of a --realtime run


def _gather(idx):
    """vals -> the values at the indices idx, as a tuple (itemgetter of one index
    would return a bare value)."""
    if len(idx) == 1:
        i = idx[0]
        return lambda vals: (vals[i],)
    return operator.itemgetter(*idx)


def steps_for(start, stop, h):
    if not (h > 0 and math.isfinite(h)):
        raise MasterError(f"step must be a positive number of seconds, got {h!r}")
    if not stop > start:
        raise MasterError(f"stop time {stop!r} must be after the start time {start!r}")
    n = round((stop - start) / h)
    if abs(n * h - (stop - start)) > 1e-9 * max(1.0, stop):
        raise MasterError(f"stop time {stop!r} is not a whole number of steps of {h!r} s")
    return n


class CoSimulation:
    """Instantiated components, wired per the system, ready to step."""

    def __init__(self, system, fmu_paths, scenario, parameters, algorithm="gauss-seidel"):
        if algorithm not in ALGORITHMS:
            raise MasterError(f"unknown algorithm {algorithm!r} (have: {', '.join(ALGORITHMS)})")
        self.algorithm = algorithm
        self.scenario = scenario
        self.instances = {}
        try:
            for inst, fmu in system.components.items():
                self.instances[inst] = FmuInstance(inst, fmu_paths[fmu])
            self._wire(system)
            self.parameters = self._parameters(parameters)
        except Exception:
            self.close()
            raise

    def _wire(self, system):
        # Every signal gets a slot in one flat list: sources first, then each
        # component's outputs; inputs are read from slots by index.
        self.columns = list(SOURCE_SIGNALS)
        self.out_ports = []
        for inst, fi in self.instances.items():
            outs = fi.names("output")
            self.out_ports.append((fi, fi.port(outs), len(self.columns)))
            self.columns += [f"{inst}.{n}" for n in outs]
        slot = {c: i for i, c in enumerate(self.columns)}
        wiring = {inst: ([], []) for inst in self.instances}
        for src, dst in system.connections:
            if src not in slot:
                inst, var = src.split(".", 1)
                self.instances[inst].vr(var, ("output",))
                raise MasterError(f"{src} is not an output")
            inst, var = dst.split(".", 1)
            if inst not in self.instances:
                raise MasterError(f"connection target {dst!r} is not a component input")
            self.instances[inst].vr(var, ("input",))
            wiring[inst][0].append(var)
            wiring[inst][1].append(slot[src])
        self.in_ports = [(fi, fi.port(wiring[inst][0]) if wiring[inst][0] else None,
                          wiring[inst][1]) for inst, fi in self.instances.items()]

    def _parameters(self, parameters):
        """Full parameter set per instance: FMU defaults overridden by the run's values."""
        unknown = set(parameters) - set(self.instances)
        if unknown:
            raise MasterError(f"parameters for unknown instance(s): {', '.join(sorted(unknown))}")
        full = {}
        for inst, fi in self.instances.items():
            given = parameters.get(inst, {})
            for name in given:
                fi.vr(name, ("parameter",))
            full[inst] = dict(fi.start_values("parameter"), **given)
        return full

    def close(self):
        for fi in self.instances.values():
            fi.close()

    def run(self, stop_time, step, recorder, start_time=0.0, progress=False, pacer=None):
        """Step from start to stop; the recorder gets each row. Never raises on an
        FMU failure mid-run: the result says where and why it stopped. A pacer
        (cosim.realtime.Pacer) holds each row back until its wall-clock deadline."""
        n = steps_for(start_time, stop_time, step)
        res = RunResult()
        res.guids = {inst: fi.guid for inst, fi in self.instances.items()}
        res.parameters = self.parameters
        t_wall = time.perf_counter()
        try:
            for inst, fi in self.instances.items():
                fi.initialize(start_time, stop_time, self.parameters[inst])
        except FmuError as exc:
            res.status, res.reason = "failed", f"initialization: {exc}"
            res.wall_time = time.perf_counter() - t_wall
            return res
        vals = [0.0] * len(self.columns)
        sources = self.scenario.sources
        nsrc = len(SOURCE_SIGNALS)
        vals[:nsrc] = sources(start_time).values()
        for fi, port, base in self.out_ports:
            vals[base:base + port.n] = port.get()
        recorder.add(start_time, vals)
        jacobi = self.algorithm == "jacobi"
        # Gauss-Seidel stages, bound once: (set inputs, gather them, step, get outputs, slots)
        stages = [(iport.set if iport else None, _gather(idx) if idx else None, fi.do_step,
                   oport.get, base, base + oport.n)
                  for (fi, iport, idx), (_, oport, base) in zip(self.in_ports, self.out_ports)]
        add = recorder.add
        report_every = max(1, n // 50)
        res.status = "running"
        if pacer:
            pacer.start(start_time, step)
        t_loop, cpu_loop = time.perf_counter(), time.process_time()
        try:
            for k in range(n):
                t = start_time + k * step
                if jacobi:
                    snapshot = list(vals)
                    for fi, port, idx in self.in_ports:
                        if port:
                            port.set([snapshot[i] for i in idx])
                    for fi, port, base in self.out_ports:
                        fi.do_step(t, step)
                    for fi, port, base in self.out_ports:
                        vals[base:base + port.n] = port.get()
                else:
                    for set_in, gather, do_step, get_out, lo, hi in stages:
                        if set_in:
                            set_in(gather(vals))
                        do_step(t, step)
                        vals[lo:hi] = get_out()
                t_next = start_time + (k + 1) * step
                vals[:nsrc] = sources(t_next).values()
                add(t_next, vals)
                res.steps_done = k + 1
                if pacer:
                    pacer.wait(t_next)
                if progress and (k + 1) % report_every == 0:
                    print(f"\r  {100 * (k + 1) // n:3d}%  t = {t_next:8.3f} s", end="",
                          file=sys.stderr, flush=True)
            res.status = "ok"
        except FmuError as exc:
            res.status, res.reason = "failed", str(exc)
        except KeyboardInterrupt:
            res.status, res.reason = "interrupted", "interrupted by the user"
        finally:
            if progress:
                print("\r" + " " * 40 + "\r", end="", file=sys.stderr, flush=True)
            res.stepping_time = time.perf_counter() - t_loop
            res.stepping_cpu_time = time.process_time() - cpu_loop
            res.wall_time = time.perf_counter() - t_wall
            if pacer:
                res.realtime = pacer.report()
        return res
